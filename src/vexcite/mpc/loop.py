"""The closed loop over a target population (paper §2.4, SPEC §6, §7).

From ``warmup_start`` (1 December; every state at 20 degC) the targets run under standard
operation (BuilDa's P controller on each target's own random schedule, 90 s), so the first lookback
and the linear model's first 12 days are standard-operation data. From ``start`` (1 January) the
controller acts every 15 min until ``end``; all targets advance together in one simulator.
Everything is logged: T, u (and the 90 s mean of u^2 for the PI), the band, the predicted horizon
of each applied plan, and the solve time per step.

Controllers (all batched over the targets):

- :class:`PIControl` — BuilDa's PI at its 90 s step, set point = the band's lower bound;
- :class:`OracleMPC` — the plant's own model, perfect forecast, exact QP (the lower bound);
- :class:`LinearMPC` — the online ARX model refitted at every midnight on the last 12 days, QP;
- :class:`NeuralMPC` — gradient MPC through a generalized model (:mod:`vexcite.mpc.gradient`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from vexcite.buildings import buildings_from_frame
from vexcite.control import PController, PIController, comfort_band_seconds, draw_standard_schedules, epoch_seconds
from vexcite.models.linear import ARXModel, fit_arx
from vexcite.mpc.gradient import GradientMPC, GradientSettings
from vexcite.mpc.objective import Weights, horizon_band
from vexcite.mpc.plant import PlantModel
from vexcite.mpc.qp import QPMPC
from vexcite.sim import Simulator
from vexcite.sim.plant import BuiltInPlant, FMUPlant

__all__ = ["LoopSettings", "LoopResult", "run_closed_loop", "PIControl", "OracleMPC", "LinearMPC",
           "NeuralMPC", "StandardOperation", "StandardControl", "save_loop", "load_loop", "split_copies"]

STEP = 900.0


@dataclass(frozen=True)
class LoopSettings:
    """Period and protocol of a closed-loop experiment (SPEC §6, §7)."""

    warmup_start: str = "2024-12-01"
    start: str = "2025-01-01"
    end: str = "2025-02-01"
    horizon: int = 48
    lookback: int = 96
    substeps: int = 10
    #: seed of the targets' standard-operation schedules (December)
    schedule_seed: int = 1
    weights: Weights = field(default_factory=Weights)

    def to_dict(self) -> dict:
        return asdict(self)


class _History:
    """Logged 15-min series of the whole run (N, K_total), filled as the loop advances."""

    def __init__(self, sim: Simulator):
        N, K = sim.n, sim.n_steps
        self.T = np.full((N, K), np.nan)
        self.u = np.full((N, K), np.nan)
        self.u2 = np.full((N, K), np.nan)
        self.T_out, self.Q_dir, self.Q_dif = (sim.weather[k] for k in ("T_out", "Q_dir", "Q_dif"))

    def series(self, end: int) -> dict:
        return {"T": self.T[:, :end], "u": self.u[:, :end], "T_out": self.T_out[:, :end],
                "Q_dir": self.Q_dir[:, :end], "Q_dif": self.Q_dif[:, :end]}

    def lookback(self, k: int, lb: int) -> np.ndarray:
        s = slice(k - lb, k)
        return np.stack([self.T[:, s], self.T_out[:, s], self.Q_dir[:, s], self.Q_dif[:, s], self.u[:, s]], axis=2)

    def future_weather(self, k: int, H: int) -> np.ndarray:
        s = slice(k, k + H)
        return np.stack([self.T_out[:, s], self.Q_dir[:, s], self.Q_dif[:, s]], axis=2)


@dataclass
class StepContext:
    """What a controller sees at one MPC step."""

    k: int                  # index of the interval about to start
    t: float                # its start [s since 1970]
    sim: Simulator
    hist: _History
    settings: LoopSettings
    u_prev: np.ndarray      # last applied u (N,)


class StandardOperation:
    """P control on random schedules (used for December, and as a controller of its own)."""

    kind = "substep"

    def __init__(self, n: int, seed: int):
        self.schedule = draw_standard_schedules(n, np.random.default_rng([seed, 7]))
        self.ctrl = PController(self.schedule)

    def substep_controller(self):
        return self.ctrl


class StandardControl:
    """Standard operation through the evaluation period too (the MAE test set (1), SPEC §7): the
    same P controller and schedules as in December."""

    kind = "substep"
    name = "standard operation"

    def __init__(self):
        self.ctrl = None

    def substep_controller(self):
        return self.ctrl


class PIControl:
    """BuilDa's PI at 90 s; set point = lower comfort bound at each sub-step."""

    kind = "substep"
    name = "PI"

    def __init__(self, kp: float = 0.5, ki: float = 0.001, dt: float = 90.0):
        self.ctrl = PIController(kp=kp, ki=ki, dt=dt)

    def substep_controller(self):
        return self.ctrl


class OracleMPC:
    """Perfect model and forecast: the plant's affine prediction in an exact QP."""

    kind = "mpc"
    name = "oracle MPC"

    def __init__(self, weights: Weights = Weights()):
        self.weights = weights
        self.qp = None
        self.plant = None

    def step(self, c: StepContext):
        if self.qp is None:
            self.plant = PlantModel(c.sim, c.settings.horizon)
            self.qp = QPMPC(c.sim.n, c.settings.horizon, self.weights)
        H = c.settings.horizon
        G, cc = self.plant.affine(c.sim.x, c.sim.w[:, c.k:c.k + H])
        lo, hi = horizon_band(c.t, H)
        plan, info = self.qp.solve(G, cc, lo, hi, c.u_prev)
        return plan, np.einsum("nij,nj->ni", G, plan) + cc, info


class LinearMPC:
    """The paper's online linear model (ARX, 12 days, refit daily at midnight) in a QP."""

    kind = "mpc"
    name = "linear MPC"

    def __init__(self, weights: Weights = Weights(), fit_days: int = 12):
        self.weights = weights
        self.fit_days = int(fit_days)
        self.qp = None
        self.model: ARXModel | None = None
        self.thetas: dict[int, np.ndarray] = {}  # step index of each fit -> coefficients

    def step(self, c: StepContext):
        H = c.settings.horizon
        if self.qp is None:
            self.qp = QPMPC(c.sim.n, H, self.weights)
        if self.model is None or (c.t % 86400.0) == 0.0:
            self.model = fit_arx(c.hist.series(c.k), c.k, self.fit_days * 96)
            self.thetas[c.k] = self.model.theta.copy()
        past = {k: v[:, c.k - 8:c.k] for k, v in c.hist.series(c.k).items()}
        fw = c.hist.future_weather(c.k, H)
        fut = {"T_out": fw[:, :, 0], "Q_dir": fw[:, :, 1], "Q_dif": fw[:, :, 2]}
        G, cc = self.model.rollout_matrices(past, fut, H)
        lo, hi = horizon_band(c.t, H)
        plan, info = self.qp.solve(G, cc, lo, hi, c.u_prev)
        return plan, np.einsum("nij,nj->ni", G, plan) + cc, info


class NeuralMPC:
    """Gradient MPC through a generalized model (one predictor for all targets)."""

    kind = "mpc"

    def __init__(self, predictor, weights: Weights = Weights(), settings: GradientSettings = GradientSettings(),
                 name: str = "neural MPC"):
        self.name = name
        self.mpc = GradientMPC(predictor, weights, settings)
        self.predictor = predictor

    def step(self, c: StepContext):
        H = c.settings.horizon
        lb = c.hist.lookback(c.k, c.settings.lookback)
        fw = c.hist.future_weather(c.k, H)
        lo, hi = horizon_band(c.t, H)
        plan, info = self.mpc.plan(lb, fw, lo, hi, c.u_prev)
        return plan, info["T_hat"], info


@dataclass
class LoopResult:
    """Log of the evaluation period (arrays (N, K) over the K steps of [start, end))."""

    controller: str
    ids: list[str]
    index: pd.DatetimeIndex
    T: np.ndarray
    u: np.ndarray
    u2: np.ndarray
    T_low: np.ndarray
    T_up: np.ndarray
    predictions: np.ndarray | None   # (N, K, H) predicted T of each applied plan
    seconds: np.ndarray              # (K,) solve time of each step for all targets
    fallbacks: int
    history: dict = field(repr=False, default=None)
    k0: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def seconds_per_building_step(self) -> float:
        return float(self.seconds.mean() / len(self.ids))


def run_closed_loop(targets, weather, controller, settings: LoopSettings = LoopSettings(),
                    progress: bool = False, copies: int = 1,
                    plant: BuiltInPlant | FMUPlant | None = None) -> LoopResult:
    """Run ``controller`` in closed loop on all ``targets`` (population frame or Buildings).

    Parameters
    ----------
    targets : population frame or list of Building
    weather : weather frame, ``{city: frame}`` or list of frames
        What the plant and the controllers see (measurements and the perfect forecast).
    controller : PIControl, OracleMPC, LinearMPC, NeuralMPC, StandardControl or StandardOperation
    settings : LoopSettings
        Period, horizon, lookback, sub-steps, December schedules, weights.
    progress : bool
        Show a progress bar over the steps.
    copies : int
        Simulate ``copies`` independent copies of the targets in one batch (row ``c * n + i`` is
        copy c of target i, with target i's schedule and weather), e.g. one copy per model of a
        stacked predictor; :func:`split_copies` separates the result.
    plant : BuiltInPlant, FMUPlant or None
        The plant: the built-in simulator (None, the default) or a building FMU, e.g. the paper's
        reference FMU (:class:`vexcite.sim.plant.FMUPlant`). Every controller runs on either; on an
        FMU plant the oracle MPC predicts with the built-in model of the same buildings, from the
        FMU's state (see :class:`vexcite.sim.plant.CoupledFMU`). ``extra["plant"]`` of the result
        names it.
    """
    plant = BuiltInPlant() if plant is None else plant
    if not isinstance(plant, (BuiltInPlant, FMUPlant)):
        raise TypeError(f"plant must be a BuiltInPlant or an FMUPlant, got {type(plant).__name__}")
    blds = buildings_from_frame(targets) if isinstance(targets, pd.DataFrame) else list(targets)
    n_base = len(blds)
    if not isinstance(copies, (int, np.integer)) or copies < 1:
        raise ValueError(f"copies must be an integer >= 1, got {copies!r}")
    blds = blds * int(copies)
    s = settings
    start, end = pd.Timestamp(s.start), pd.Timestamp(s.end)
    w0 = pd.Timestamp(s.warmup_start)
    if not (w0 <= start < end):
        raise ValueError(f"need warmup_start <= start < end, got {w0}, {start}, {end}")
    sim_end = end + pd.Timedelta(minutes=15 * s.horizon)
    with plant.open(blds, weather, w0, sim_end, substeps=s.substeps) as sim:
        return _run(sim, blds, n_base, int(copies), controller, s, start, end, progress, plant.name)


def _run(sim, blds, n_base, copies, controller, s, start, end, progress, plant_name) -> LoopResult:
    """The loop itself, on an opened plant (see :func:`run_closed_loop`)."""
    hist = _History(sim)
    k0 = sim.step_index(start)
    k1 = sim.step_index(end)
    if k0 < s.lookback or (isinstance(controller, LinearMPC) and k0 < controller.fit_days * 96 + 8):
        raise ValueError("the warm-up before start is too short for the lookback / the linear model's fit window")
    # December: standard operation, each target on its own schedule (the same in every copy)
    std = StandardOperation(n_base, s.schedule_seed)
    if copies > 1:
        sch = std.schedule
        std.schedule = type(sch)(np.tile(sch.day_setpoint, copies), np.tile(sch.setback, copies))
        std.ctrl = PController(std.schedule)
    if isinstance(controller, StandardControl):
        controller.ctrl = std.substep_controller()
    for k in range(k0):
        T, um, u2 = sim.step_controller(std.substep_controller())
        hist.T[:, k], hist.u[:, k], hist.u2[:, k] = T, um, u2
    K = k1 - k0
    H = s.horizon
    preds = np.full((sim.n, K, H), np.nan, dtype=np.float32) if controller.kind == "mpc" else None
    secs = np.zeros(K)
    fallbacks = 0
    fb_rows = np.zeros(sim.n, dtype=np.int64)
    it = range(k0, k1)
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc=getattr(controller, "name", "controller"), unit="step")
    for k in it:
        t = epoch_seconds(sim.time)
        if controller.kind == "substep":
            t0 = time.perf_counter()
            T, um, u2 = sim.step_controller(controller.substep_controller())
            secs[k - k0] = time.perf_counter() - t0
        else:
            ctx = StepContext(k=k, t=t, sim=sim, hist=hist, settings=s, u_prev=hist.u[:, k - 1])
            t0 = time.perf_counter()
            plan, T_hat, info = controller.step(ctx)
            secs[k - k0] = time.perf_counter() - t0
            fb = info.get("fallback")
            if fb is not None:
                fb = np.broadcast_to(np.asarray(fb, bool), (sim.n,))
                fallbacks += int(fb.sum())
                fb_rows += fb
            preds[:, k - k0] = T_hat
            um = np.clip(plan[:, 0], 0.0, 1.0)
            T = sim.step(um)
            u2 = um * um
        hist.T[:, k], hist.u[:, k], hist.u2[:, k] = T, um, u2
    idx = sim.index[k0:k1]
    lo, hi = comfort_band_seconds(epoch_seconds(idx) + STEP)
    return LoopResult(controller=getattr(controller, "name", type(controller).__name__),
                      ids=[b.id for b in blds], index=idx, T=hist.T[:, k0:k1], u=hist.u[:, k0:k1],
                      u2=hist.u2[:, k0:k1], T_low=np.asarray(lo, float), T_up=np.asarray(hi, float),
                      predictions=preds, seconds=secs, fallbacks=fallbacks,
                      history={"T": hist.T, "u": hist.u, "T_out": hist.T_out, "Q_dir": hist.Q_dir,
                               "Q_dif": hist.Q_dif, "index": sim.index,
                               "schedule": std.schedule},
                      k0=k0, extra={"thetas": getattr(controller, "thetas", None), "fallback_rows": fb_rows,
                                    "plant": plant_name})


def save_loop(result: LoopResult, path) -> "Path":
    """Write a LoopResult as a compressed .npz atomically (predictions in float32)."""
    import io as _io
    import json

    from vexcite.io import atomic_write

    h = result.history or {}
    sched = h.get("schedule")
    arrays = {
        "T": result.T, "u": result.u, "u2": result.u2, "T_low": result.T_low, "T_up": result.T_up,
        "seconds": result.seconds,
        "index": pd.DatetimeIndex(result.index).as_unit("ns").asi8,
        "h_T": h.get("T"), "h_u": h.get("u"), "h_T_out": h.get("T_out"), "h_Q_dir": h.get("Q_dir"),
        "h_Q_dif": h.get("Q_dif"),
        "h_index": pd.DatetimeIndex(h["index"]).as_unit("ns").asi8 if "index" in h else None,
        "sched_day": None if sched is None else sched.day_setpoint,
        "sched_setback": None if sched is None else sched.setback,
    }
    if result.predictions is not None:
        arrays["predictions"] = result.predictions.astype(np.float32)
    thetas = (result.extra or {}).get("thetas")
    if thetas:
        arrays["theta_steps"] = np.array(sorted(thetas))
        arrays["thetas"] = np.stack([thetas[k] for k in sorted(thetas)])
    meta = {"controller": result.controller, "ids": list(result.ids), "fallbacks": int(result.fallbacks),
            "k0": int(result.k0), "format": "vexcite-loop-1",
            "extra": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                      for k, v in (result.extra or {}).items() if k != "thetas"}}
    arrays = {k: v for k, v in arrays.items() if v is not None}

    def write(p):
        buf = _io.BytesIO()
        np.savez_compressed(buf, meta=np.frombuffer(json.dumps(meta, default=str).encode(), dtype=np.uint8), **arrays)
        p.write_bytes(buf.getvalue())

    return atomic_write(path, write)


def load_loop(path) -> LoopResult:
    """Read a LoopResult written by :func:`save_loop`; a foreign or incomplete file raises."""
    import json
    from pathlib import Path

    from vexcite.control import StandardSchedule

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"closed-loop result not found: {str(path)!r}")
    try:
        z = np.load(path, allow_pickle=False)
        meta = json.loads(bytes(z["meta"]).decode())
    except Exception as e:
        raise ValueError(f"{path.name} is not a complete closed-loop result ({e})") from None
    if meta.get("format") != "vexcite-loop-1":
        raise ValueError(f"{path.name} is not a vexcite closed-loop result")
    hist = {k[2:]: z[k] for k in ("h_T", "h_u", "h_T_out", "h_Q_dir", "h_Q_dif") if k in z}
    if "h_index" in z:
        hist["index"] = pd.DatetimeIndex(z["h_index"].astype("datetime64[ns]"))
    if "sched_day" in z:
        hist["schedule"] = StandardSchedule(z["sched_day"], z["sched_setback"])
    extra = dict(meta.get("extra") or {})
    if "thetas" in z:
        extra["thetas"] = {int(k): t for k, t in zip(z["theta_steps"], z["thetas"])}
    return LoopResult(controller=meta["controller"], ids=meta["ids"],
                      index=pd.DatetimeIndex(z["index"].astype("datetime64[ns]")), T=z["T"], u=z["u"],
                      u2=z["u2"], T_low=z["T_low"], T_up=z["T_up"],
                      predictions=z["predictions"] if "predictions" in z else None, seconds=z["seconds"],
                      fallbacks=meta["fallbacks"], history=hist, k0=meta["k0"], extra=extra)


def split_copies(result: LoopResult, copies: int, names: list[str] | None = None) -> list[LoopResult]:
    """Split a batched run (see ``copies`` of :func:`run_closed_loop`) into one result per copy.

    Each part keeps the batch's solve time per step (``extra["batch_rows"]`` says how many rows the
    batch had), so per-building times are ``seconds / batch_rows``.
    """
    N = len(result.ids)
    if N % copies:
        raise ValueError(f"{N} rows cannot be split into {copies} copies")
    n = N // copies
    out = []
    for c in range(copies):
        sl = slice(c * n, (c + 1) * n)
        h = dict(result.history)
        for k in ("T", "u", "T_out", "Q_dir", "Q_dif"):
            h[k] = result.history[k][sl]
        sch = result.history.get("schedule")
        if sch is not None:
            h["schedule"] = type(sch)(sch.day_setpoint[sl], sch.setback[sl])
        out.append(LoopResult(
            controller=names[c] if names else result.controller, ids=result.ids[sl], index=result.index,
            T=result.T[sl], u=result.u[sl], u2=result.u2[sl], T_low=result.T_low, T_up=result.T_up,
            predictions=None if result.predictions is None else result.predictions[sl],
            seconds=result.seconds, fallbacks=int(np.asarray(result.extra.get("fallback_rows", np.zeros(N)))[sl].sum())
            if "fallback_rows" in result.extra else result.fallbacks,
            history=h, k0=result.k0,
            extra={"batch_rows": N, "copies": copies, "plant": result.extra.get("plant", "built-in simulator")}))
    return out
