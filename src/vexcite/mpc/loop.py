"""The closed loop over a target population (paper §2.4; see the book's Methods page, *MPC* and
*Evaluation*).

From ``warmup_start`` (1 December; every state at 20 degC) the targets run under standard
operation (BuilDa's P control on each target's own random schedule, 90 s,
:class:`~vexcite.mpc.controllers.StandardOperationWarmup`), so the first lookback and the linear
model's first 12 days are standard-operation data. From ``start`` (1 January) the controller acts
every 15 min until ``end``; all targets advance together in one simulator. Everything is logged: T,
u (and the 90 s mean of u^2 for the sub-step laws), the band, the predicted horizon of each applied
plan, and the solve time per step.

The controllers and the protocol by which they tell the loop what they need live in
:mod:`vexcite.mpc.controllers`, the result and its file in :mod:`vexcite.mpc.results`; both are
imported here too, so ``from vexcite.mpc.loop import PIBaseline, run_closed_loop, save_loop`` works.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from vexcite import progress as progress_bars
from vexcite.control import comfort_band_seconds, epoch_seconds
from vexcite.forecasts import Forecast, Information, NoisyThermometer, information_record, information_rows
from vexcite.io import optional_field
from vexcite.mpc.controllers import (ControllerKind, LinearMPC, LoopController, LoopHistory, NeuralMPC, OracleMPC,
                                     PIBaseline, StandardOperationBaseline, StandardOperationWarmup, StepContext)
from vexcite.mpc.objective import Weights
from vexcite.checks import check_memory, integer
from vexcite.mpc.results import LoopResult, load_loop, save_loop, split_copies
from vexcite.sim.checks import as_buildings
from vexcite.sim.plant import BuiltInPlant, Plant
from vexcite.weather import STEP_S, check_period

__all__ = ["LoopSettings", "run_closed_loop",
           # from vexcite.mpc.controllers and vexcite.mpc.results
           "LoopResult", "PIBaseline", "OracleMPC", "LinearMPC", "NeuralMPC", "StandardOperationWarmup",
           "StandardOperationBaseline", "save_loop", "load_loop", "split_copies"]


@dataclass(frozen=True)
class LoopSettings:
    """Period and protocol of a closed-loop experiment (paper §2.2, §2.4; see the book's Methods page,
    *MPC* and *Evaluation*).

    Checked on construction: the three times are timestamps on the 15-min grid with
    ``warmup_start <= start < end``, the step counts integers >= 1 (``ValueError``/``TypeError``
    naming the field otherwise)."""

    #: start of the warm-up under standard operation, every state at 20 degC (local standard time)
    warmup_start: str = "2024-12-01"
    #: start of the evaluation period, from which the controller acts
    start: str = "2025-01-01"
    #: end of the evaluation period (exclusive)
    end: str = "2025-02-01"
    #: MPC horizon [15-min steps] (12 h)
    horizon: int = 48
    #: lookback of the generalized models [15-min steps] (24 h)
    lookback: int = 96
    #: sub-steps per 15-min step of the sub-step control laws (10: 90 s)
    substeps: int = 10
    #: seed of the targets' standard-operation schedules (December)
    schedule_seed: int = 1
    #: objective weights of the MPCs that are given none of their own (``OracleMPC()``, ...), and of
    #: the experiments' costs
    weights: Weights = field(default_factory=Weights)
    #: what the controllers are told: forecast errors and sensor noise (default: perfect, the paper's;
    #: :mod:`vexcite.forecasts`)
    information: Information = optional_field(Information())

    def __post_init__(self) -> None:
        start, end = check_period(self.start, self.end)
        w0, _ = check_period(self.warmup_start, end)
        if w0 > start:
            raise ValueError(f"warmup_start must not be after start, got warmup_start={w0}, start={start}")
        for name, lo in (("horizon", 1), ("lookback", 1), ("substeps", 1), ("schedule_seed", 0)):
            object.__setattr__(self, name, integer(name, getattr(self, name), lo=lo))
        if not isinstance(self.weights, Weights):
            raise TypeError(f"weights must be a Weights, got {type(self.weights).__name__}")
        if not isinstance(self.information, Information):
            raise TypeError(f"information must be an Information, got {type(self.information).__name__}")

    def to_dict(self) -> dict:
        return asdict(self)


def run_closed_loop(targets, weather, controller: LoopController, settings: LoopSettings = LoopSettings(),
                    progress: bool = False, copies: int = 1,
                    plant: Plant | None = None, occupants=None,
                    information=None) -> LoopResult:
    """Run ``controller`` in closed loop on all ``targets`` (paper §2.4).

    The targets warm up under standard operation from ``settings.warmup_start`` (every state at
    20 degC); from ``settings.start`` to ``settings.end`` the controller acts: a sub-step controller's
    law every sub-step (90 s), an MPC controller every 15 min (the first value of its plan held over
    the step, receding horizon, paper §2.2), a cascade's MPC every 15 min with its inner loop
    correcting that value every sub-step (:class:`vexcite.mpc.cascade.CascadeMPC`).

    Parameters
    ----------
    targets : population frame or list of Building
        The buildings, all simulated together.
    weather : weather frame, ``{city: frame}`` or list of frames
        What the plant and the controllers see: the measurements and the perfect forecast
        (``T_out`` [degC], ``Q_dir``, ``Q_dif`` [W/m2]).
    controller : LoopController
        :class:`PIBaseline`, :class:`OracleMPC`, :class:`LinearMPC`, :class:`NeuralMPC`,
        :class:`StandardOperationBaseline`, :class:`vexcite.mpc.cascade.CascadeMPC`, or any object that follows the protocol of
        :mod:`vexcite.mpc.controllers` (``name``, ``kind``, ``warmup_steps`` and ``law`` or ``step``).
    settings : LoopSettings
        Period, horizon and lookback [15-min steps], sub-steps, warm-up schedules, weights.
    progress : bool
        Show a progress bar over the steps.
    copies : int
        Simulate ``copies`` independent copies of the targets in one batch (row ``c * n + i`` is
        copy c of target i, with target i's schedule and weather), e.g. one copy per model of a
        stacked predictor; :func:`split_copies` separates the result.
    plant : Plant or None
        The plant: the built-in simulator (None, the default), a building FMU, e.g. the paper's
        reference FMU (:class:`vexcite.sim.plant.FMUPlant`), or any object of the
        :class:`vexcite.sim.plant.Plant` protocol. Every controller runs on each; on an
        FMU plant the oracle MPC predicts with the built-in model of the same buildings, from the
        FMU's state (see :class:`vexcite.sim.plant.CoupledFMU`). ``extra["plant"]`` of the result
        names it.
    occupants : occupancy frame, list of them (one per target, or one per row of the batch) or None
        The households living in the targets (:mod:`vexcite.occupants`): their internal gains and
        window openings act on the plant; no controller is told of them (the controllers'
        measurements and the oracle's state see their effect), except an
        ``OracleMPC(knows_occupants=True)``, which plans with the gains of its horizon.
    information : list of Information, optional
        What the controllers are told, in place of ``settings.information``: one per target (every
        copy the same) or one per row (each copy its own: scenarios of several forecast levels in one
        batch). The random parts (forecast errors, thermometer noise, like the December schedules)
        are drawn per target, so every copy of a target sees the same draws, scaled by its row's level.
        None: empty houses with closed windows, the paper's setting. A list of one per target gives
        every copy the same households; a list of one per row (``copies`` x targets, copy-major)
        gives each copy its own (scenarios of one target population in one batch).

    Returns
    -------
    LoopResult
        The log of the evaluation period (N * copies rows): ``T`` [degC], ``u``, ``u2`` [-], the band
        [degC], the predictions [degC] of an MPC, the solve time per step [s] and the whole run in
        ``history``.

    Raises
    ------
    TypeError
        If ``plant`` is not a plant, or ``controller`` has no :class:`ControllerKind`.
    ValueError
        If ``copies`` is not an integer >= 1, the period is not ``warmup_start <= start < end``, or
        the warm-up is shorter than the lookback or than the controller's ``warmup_steps``.

    Notes
    -----
    Row k of the log is the interval ``[t_k, t_k + 15 min)``; ``T[:, k]`` and the band are taken at
    its end ``t_k + 15 min``, where the paper's cost counts them (see the book's Methods page,
    *Evaluation*).
    """
    plant = BuiltInPlant() if plant is None else plant
    if not isinstance(plant, Plant):
        raise TypeError(f"plant must be a Plant (a name and open(buildings, weather, start, end, *, substeps, "
                        f"occupants), as BuiltInPlant and FMUPlant have them), got {type(plant).__name__}")
    if isinstance(controller, type):
        raise TypeError(f"controller must be an instance, e.g. {controller.__name__}(), got the class")
    if not isinstance(getattr(controller, "kind", None), ControllerKind):
        raise TypeError(f"controller must follow the controller protocol of vexcite.mpc.controllers (a 'kind' "
                        f"that is a ControllerKind), got {type(controller).__name__}")
    if not isinstance(settings, LoopSettings):
        raise TypeError(f"settings must be a LoopSettings, got {type(settings).__name__}")
    blds = as_buildings(targets)
    n_base = len(blds)
    if not isinstance(copies, (int, np.integer)) or copies < 1:
        raise ValueError(f"copies must be an integer >= 1, got {copies!r}")
    blds = blds * int(copies)
    s = settings
    start, end = pd.Timestamp(s.start), pd.Timestamp(s.end)
    w0 = pd.Timestamp(s.warmup_start)
    if not (w0 <= start < end):
        raise ValueError(f"need warmup_start <= start < end, got {w0}, {start}, {end}")
    sim_end = end + pd.Timedelta(seconds=STEP_S * s.horizon)
    if isinstance(occupants, (list, tuple)):
        if len(occupants) not in (n_base, n_base * copies):
            raise ValueError(f"occupants must be one occupancy frame or a list of one per target ({n_base}) or per "
                             f"row ({n_base * copies}), got a list of {len(occupants)}")
        occupants = list(occupants) * (int(copies) if len(occupants) == n_base else 1)
    if information is not None:
        information = list(information) if isinstance(information, (list, tuple)) else information
        if isinstance(information, list) and len(information) == n_base and copies > 1:
            information = information * int(copies)
        information = information_rows(information, n_base * int(copies))
    with plant.open(blds, weather, w0, sim_end, substeps=s.substeps, occupants=occupants) as sim:
        return _run(sim, blds, n_base, int(copies), controller, s, start, end, progress, plant.name,
                    information or information_rows(s.information, n_base * int(copies)))


def _run(sim, blds, n_base, copies, controller: LoopController, s: LoopSettings, start, end, progress,
         plant_name, told: list[Information]) -> LoopResult:
    """The loop itself, on an opened plant (see :func:`run_closed_loop`)."""
    # what the controllers are told about each row (drawn per target, scaled per row)
    noise_sd = np.array([i.sensor_noise_K for i in told])
    noisy_sensor, seed = bool(noise_sd.max() > 0), told[0].seed
    hist = LoopHistory(sim, measured=noisy_sensor)
    forecast = None if all(i.forecast == "none" for i in told) else Forecast(told, n_base, copies)

    def read(T, k):  # the thermometer's reading at the end of step k, for the controllers' history
        if noisy_sensor:
            e = np.random.default_rng([seed, int(k), 13]).standard_normal(n_base)
            hist.T_measured[:, k] = T + np.tile(e, copies) * noise_sd
    k0 = sim.step_index(start)
    k1 = sim.step_index(end)
    need = max(s.lookback, controller.warmup_steps(s))
    if k0 < need:
        raise ValueError(f"the warm-up before start has {k0} 15-min steps, {controller.name!r} reads {need} "
                         f"(lookback {s.lookback}, the controller's {controller.warmup_steps(s)}): start the warm-up "
                         f"at {start - pd.Timedelta(seconds=STEP_S * need)} or earlier")
    # December: standard operation, each target on its own schedule (the same in every copy)
    std = StandardOperationWarmup(n_base, s.schedule_seed, copies)
    def noisy(law, stream):
        return NoisyThermometer(law, noise_sd, seed, n_base, copies, stream) if noisy_sensor else law

    warmup_law = noisy(std.p_law, 0)
    for k in range(k0):
        T, um, u2 = sim.step_controller(warmup_law)
        hist.T[:, k], hist.u[:, k], hist.u2[:, k] = T, um, u2
        read(T, k)
    K = k1 - k0
    H = s.horizon
    is_mpc = controller.kind in (ControllerKind.MPC, ControllerKind.CASCADE)
    cascade = controller.kind is ControllerKind.CASCADE
    law = None if is_mpc else noisy(controller.law(std.p_law), 1)
    inner = noisy(controller.inner_law, 2) if cascade else None
    if is_mpc:
        check_memory(f"the logged predictions of {sim.n} rows x {K} steps x {H} horizon steps", 4.0 * sim.n * K * H)
    preds = np.full((sim.n, K, H), np.nan, dtype=np.float32) if is_mpc else None
    secs = np.zeros(K)
    fallbacks = 0
    fb_rows = np.zeros(sim.n, dtype=np.int64)
    it = range(k0, k1)
    if progress:
        it = progress_bars.bar(it, desc=controller.name, unit="step")
    for k in it:
        t = epoch_seconds(sim.time)
        if not is_mpc:
            t0 = time.perf_counter()
            T, um, u2 = sim.step_controller(law)
            secs[k - k0] = time.perf_counter() - t0
        else:
            ctx = StepContext(k=k, t=t, sim=sim, hist=hist, settings=s, u_prev=hist.u[:, k - 1], forecast=forecast)
            t0 = time.perf_counter()
            plan, T_hat, info = controller.step(ctx)
            secs[k - k0] = time.perf_counter() - t0
            plan = np.asarray(plan, float)
            if plan.ndim != 2 or plan.shape[0] != sim.n:
                raise ValueError(f"controller {controller.name!r} returned a plan of shape {plan.shape}, "
                                 f"expected ({sim.n}, horizon)")
            fb = np.broadcast_to(np.asarray(info.get("fallback", False), bool), (sim.n,)).copy()
            # last line of defence: a non-finite first value holds the previous heating signal
            broken = ~np.isfinite(plan[:, 0])
            fb |= broken
            fallbacks += int(fb.sum())
            fb_rows += fb
            preds[:, k - k0] = T_hat
            um = np.clip(np.where(broken, ctx.u_prev, plan[:, 0]), 0.0, 1.0)
            if cascade:  # the inner loop corrects the first value every sub-step
                controller.follow(um, np.asarray(T_hat)[:, 0], ctx)
                T, um, u2 = sim.step_controller(inner)
            else:
                T = sim.step(um)
                u2 = um * um
        hist.T[:, k], hist.u[:, k], hist.u2[:, k] = T, um, u2
        read(T, k)
    idx = sim.index[k0:k1]
    lo, hi = comfort_band_seconds(epoch_seconds(idx) + STEP_S)
    return LoopResult(controller=controller.name,
                      ids=[b.id for b in blds], index=idx, T=hist.T[:, k0:k1], u=hist.u[:, k0:k1],
                      u2=hist.u2[:, k0:k1], T_low=np.asarray(lo, float), T_up=np.asarray(hi, float),
                      predictions=preds, seconds=secs, fallbacks=fallbacks,
                      history={"T": hist.T, "u": hist.u, "T_out": hist.T_out, "Q_dir": hist.Q_dir,
                               "Q_dif": hist.Q_dif, "index": sim.index,
                               "schedule": std.schedule},
                      k0=k0, extra={"thetas": getattr(controller, "thetas", None), "fallback_rows": fb_rows,
                                    "plant": plant_name, **information_record(told)})
