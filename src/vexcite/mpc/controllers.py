"""The controllers of a closed loop, and the protocol by which they tell the loop what they need.

A controller of :func:`vexcite.mpc.loop.run_closed_loop` is one of two kinds
(:class:`ControllerKind`), and says so in its ``kind`` attribute:

- :attr:`ControllerKind.SUBSTEP` (:class:`SubstepController`): it hands the loop a control law
  (:class:`vexcite.control.ControlLaw`) that acts every sub-step (90 s) on the measured air
  temperature, as BuilDa's P and PI controllers do. ``law(warmup)`` returns that law; ``warmup`` is
  the law of the warm-up (standard operation on the targets' own schedules), which a controller may
  continue (:class:`StandardOperationBaseline`).
- :attr:`ControllerKind.MPC` (:class:`MPCController`): every 15 min ``step(context)`` plans the
  heating signal over the horizon from what the loop logged (:class:`StepContext`); the loop applies
  the plan's first value, held over the step (receding horizon, paper §2.2), and logs the predicted
  horizon of every applied plan.
- :attr:`ControllerKind.CASCADE` (:class:`vexcite.mpc.cascade.CascadeMPC`): an MPC's ``step`` every
  15 min, then ``follow(u_first, T_hat_first, context)`` hands the plan to its ``inner_law``, which the
  loop runs every sub-step in place of holding the first value.

Every controller also has a ``name`` (the label of its results) and ``warmup_steps(settings)``: how
many 15-min steps of logged history before the evaluation period it reads at its first step (the
lookback of a neural model, the fit window of the online linear model); the loop refuses a warm-up
shorter than that.

Controllers (all batched over the targets), see the book's Methods page, *MPC*:

- :class:`PIBaseline` — BuilDa's PI at its 90 s step, set point = the band's lower bound (paper §2.4);
- :class:`StandardOperationBaseline` — standard operation through the evaluation period (the MAE
  test set (1), paper §2.4; see the book's Methods page, *Evaluation*);
- :class:`StandardOperationWarmup` — the warm-up: P control on each target's own random schedule
  (paper §2.3.1), drawn from the loop's ``schedule_seed``;
- :class:`OracleMPC` — the plant's own model, perfect forecast, exact QP (the lower bound);
- :class:`LinearMPC` — the online ARX model refitted at every midnight on the last 12 days, QP
  (paper §2.4);
- :class:`NeuralMPC` — gradient MPC through a generalized model (:mod:`vexcite.mpc.gradient`,
  paper §2.3.3).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from vexcite.checks import integer, real_number
from vexcite.control import SUBSTEP_S, ControlLaw, PILaw, PLaw, StandardSchedule, draw_standard_schedules
from vexcite.devices import resolve_device
from vexcite.models.linear import ARXModel, fit_arx
from vexcite.mpc.gradient import GradientMPC, GradientSettings
from vexcite.mpc.objective import Weights, horizon_band
from vexcite.mpc.plant import PlantModel
from vexcite.mpc.qp import QPMPC
from vexcite.weather import STEP_S

if TYPE_CHECKING:
    from vexcite.forecasts import Forecast
    from vexcite.mpc.loop import LoopSettings
    from vexcite.sim import Simulator

__all__ = ["ControllerKind", "LoopController", "SubstepController", "MPCController", "MPCStep", "StepContext",
           "LoopHistory", "StandardOperationWarmup", "StandardOperationBaseline", "PIBaseline", "OracleMPC",
           "LinearMPC", "NeuralMPC", "STEPS_PER_DAY"]

#: 15-min steps per day (96)
STEPS_PER_DAY = 86400 // STEP_S


class ControllerKind(Enum):
    """How a controller acts in the closed loop (see the module docstring)."""

    #: a control law acting every sub-step (90 s) on the measured air temperature
    SUBSTEP = "substep"
    #: a plan over the horizon every 15-min step, its first value applied (receding horizon)
    MPC = "mpc"
    #: a plan every 15-min step as ``MPC``, its first value corrected every sub-step by an inner loop
    #: on the measured air temperature (:class:`vexcite.mpc.cascade.CascadeMPC`)
    CASCADE = "cascade"


class LoopController(Protocol):
    """What the closed loop asks of every controller."""

    #: label of the controller's results (``LoopResult.controller``)
    name: str
    #: how it acts in the loop
    kind: ControllerKind

    def warmup_steps(self, settings: LoopSettings) -> int:
        """15-min steps of logged history before the evaluation period that the controller reads at
        its first step (0: none)."""
        ...


class SubstepController(LoopController, Protocol):
    """A controller of kind :attr:`ControllerKind.SUBSTEP`."""

    def law(self, warmup: ControlLaw) -> ControlLaw:
        """The control law the loop runs every sub-step from the start of the evaluation period.

        Parameters
        ----------
        warmup : ControlLaw
            The law of the warm-up (standard operation on the targets' own schedules).
        """
        ...


class MPCStep(NamedTuple):
    """What an MPC controller returns at one step."""

    #: planned heating signal over the horizon (N, H) [-]; the loop applies ``plan[:, 0]``
    plan: np.ndarray
    #: predicted air temperature at the end of each horizon interval under the plan (N, H) [degC]
    T_hat: np.ndarray
    #: solver information; ``info["fallback"]`` (bool or (N,) bool), where present, marks the rows
    #: that fell back to a default plan (the loop counts them per target, and also holds the
    #: previous heating signal, counted the same way, wherever ``plan[:, 0]`` is not finite)
    info: dict


class MPCController(LoopController, Protocol):
    """A controller of kind :attr:`ControllerKind.MPC`."""

    def step(self, context: StepContext) -> MPCStep:
        """Plan the horizon for all targets at one 15-min step."""
        ...


class LoopHistory:
    """Logged 15-min series of the whole run (N, K_total), filled as the loop advances.

    ``T`` [degC] (the air temperature at the end of each interval), ``u`` [-] (its mean over the
    interval), ``u2`` (the interval mean of u^2), and the weather interval means ``T_out`` [degC],
    ``Q_dir``, ``Q_dif`` [W/m2] of the whole period (the controllers' perfect forecast).
    """

    def __init__(self, sim: Simulator, measured: bool = False):
        N, K = sim.n, sim.n_steps
        self.T = np.full((N, K), np.nan)
        #: the thermometer's readings the controllers get (``T`` itself unless the loop has sensor noise)
        self.T_measured = np.full((N, K), np.nan) if measured else self.T
        self.u = np.full((N, K), np.nan)
        self.u2 = np.full((N, K), np.nan)
        self.T_out, self.Q_dir, self.Q_dif = (sim.weather[k] for k in ("T_out", "Q_dir", "Q_dif"))

    def series(self, end: int) -> dict:
        """The logged series of the intervals before ``end``: ``{"T", "u", "T_out", "Q_dir", "Q_dif"}``
        (``T`` as the thermometer read it)."""
        return {"T": self.T_measured[:, :end], "u": self.u[:, :end], "T_out": self.T_out[:, :end],
                "Q_dir": self.Q_dir[:, :end], "Q_dif": self.Q_dif[:, :end]}

    def lookback(self, k: int, lb: int) -> np.ndarray:
        """The ``lb`` intervals before ``k`` as a model's lookback (N, lb, 5): T (as read), T_out,
        Q_dir, Q_dif, u."""
        s = slice(k - lb, k)
        return np.stack([self.T_measured[:, s], self.T_out[:, s], self.Q_dir[:, s], self.Q_dif[:, s], self.u[:, s]],
                        axis=2)

    def future_weather(self, k: int, H: int) -> np.ndarray:
        """The weather of the ``H`` intervals from ``k`` (N, H, 3): T_out, Q_dir, Q_dif."""
        s = slice(k, k + H)
        return np.stack([self.T_out[:, s], self.Q_dir[:, s], self.Q_dif[:, s]], axis=2)


@dataclass
class StepContext:
    """What an MPC controller sees at one step."""

    #: index of the interval about to start
    k: int
    #: its start [s since 1970-01-01 00:00 local standard time]
    t: float
    #: the plant (the simulator interface, see :mod:`vexcite.sim.plant`)
    sim: Simulator
    #: what the loop logged so far
    hist: LoopHistory
    settings: LoopSettings
    #: last applied heating signal (N,) [-]
    u_prev: np.ndarray
    #: the forecasts the controllers get (None: perfect, :class:`vexcite.forecasts.Forecast`)
    forecast: Forecast | None = None

    def future_weather(self, H: int) -> np.ndarray:
        """The forecast weather of the ``H`` intervals from ``k`` (N, H, 3): T_out, Q_dir, Q_dif."""
        fw = self.hist.future_weather(self.k, H)
        return fw if self.forecast is None else self.forecast.weather(fw, self.k)

    def future_inputs(self, H: int) -> np.ndarray:
        """The forecast exogenous inputs of the plant's model for the ``H`` intervals from ``k``
        (N, H, 16; see :class:`vexcite.sim.Simulator`), for a model-based MPC."""
        w = self.sim.w[:, self.k:self.k + H]
        return w if self.forecast is None else self.forecast.inputs(w, self.k)


# ---------------------------------------------------------------------------------------------
# Sub-step controllers
# ---------------------------------------------------------------------------------------------
class StandardOperationWarmup:
    """The warm-up of a closed loop: P control on each target's own random schedule (paper §2.3.1).

    Parameters
    ----------
    n : int
        Number of targets.
    seed : int
        Seed of the schedules (``LoopSettings.schedule_seed``).
    copies : int
        Copies of the targets in the batch (see ``copies`` of :func:`vexcite.mpc.loop.run_closed_loop`):
        the ``n`` schedules are repeated, so that every copy of a target runs its schedule.
    """

    name = "standard operation (warm-up)"
    kind = ControllerKind.SUBSTEP

    def __init__(self, n: int, seed: int, copies: int = 1):
        schedule = draw_standard_schedules(n, np.random.default_rng([seed, 7]))
        if copies > 1:
            schedule = StandardSchedule(np.tile(schedule.day_setpoint, copies), np.tile(schedule.setback, copies))
        #: the schedules (n * copies rows)
        self.schedule: StandardSchedule = schedule
        #: the P law on them
        self.p_law = PLaw(self.schedule)

    def warmup_steps(self, settings: LoopSettings) -> int:
        return 0

    def law(self, warmup: ControlLaw) -> ControlLaw:
        return self.p_law


class StandardOperationBaseline:
    """Standard operation through the evaluation period too (the MAE test set (1), paper §2.4): the
    same P control and schedules as in the warm-up."""

    name = "standard operation"
    kind = ControllerKind.SUBSTEP

    def warmup_steps(self, settings: LoopSettings) -> int:
        return 0

    def law(self, warmup: ControlLaw) -> ControlLaw:
        return warmup


class PIBaseline:
    """BuilDa's PI at its 90 s sub-step; set point = lower comfort bound at each sub-step (paper §2.4).

    Parameters
    ----------
    kp, ki, dt : float
        Gains [1/K], [1/(K s)] and sub-step [s] of the :class:`~vexcite.control.PILaw`.
    """

    name = "PI"
    kind = ControllerKind.SUBSTEP

    def __init__(self, kp: float = 0.5, ki: float = 0.001, dt: float = SUBSTEP_S):
        self.pi_law = PILaw(kp=kp, ki=ki, dt=dt)

    def warmup_steps(self, settings: LoopSettings) -> int:
        return 0

    def law(self, warmup: ControlLaw) -> ControlLaw:
        """The PI law (the same object at every call: its integral carries on)."""
        return self.pi_law


# ---------------------------------------------------------------------------------------------
# MPC controllers
# ---------------------------------------------------------------------------------------------
def _weights(weights) -> Weights | None:
    if weights is not None and not isinstance(weights, Weights):
        raise TypeError(f"weights must be a Weights or None (the loop's settings.weights), got {type(weights).__name__}")
    return weights


class OracleMPC:
    """Perfect model and forecast: the plant's affine prediction in an exact QP; ``weights``
    (None: the loop's ``settings.weights``) are its objective weights.

    In an inhabited house the oracle, like every controller, is not told of the occupants, unless
    ``knows_occupants``: then it plans with their internal gains of the horizon as the plant holds
    them (perfect information; the windows' airing, nonlinear, stays outside its linear model)."""

    name = "oracle MPC"
    kind = ControllerKind.MPC

    def __init__(self, weights: Weights | None = None, knows_occupants: bool = False, rows_per_solve: int | None = None):
        #: objective weights; None: the loop's ``settings.weights``
        self.weights = _weights(weights)
        #: buildings per OSQP problem (None: all in one; see :class:`vexcite.mpc.qp.QPMPC`)
        self.rows_per_solve = None if rows_per_solve is None else integer("rows_per_solve", rows_per_solve, lo=1)
        if not isinstance(knows_occupants, bool):
            raise TypeError(f"knows_occupants must be True or False, got {knows_occupants!r}")
        self.knows_occupants = knows_occupants
        self.qp = None
        self.plant = None

    def warmup_steps(self, settings: LoopSettings) -> int:
        return 0

    def step(self, c: StepContext) -> MPCStep:
        if self.qp is None:
            self.plant = PlantModel(c.sim, c.settings.horizon)
            if self.knows_occupants and self.plant.b_gain is None:
                raise ValueError("OracleMPC(knows_occupants=True) plans with the occupants' gains, but the closed "
                                 "loop has no occupants: give run_closed_loop(..., occupants=...), or "
                                 "knows_occupants=False")
            self.qp = QPMPC(c.sim.n, c.settings.horizon, self.weights or c.settings.weights,
                            rows_per_solve=self.rows_per_solve)
        H = c.settings.horizon
        gains = c.sim.held_gains(c.k, H) if self.knows_occupants else None
        G, cc = self.plant.affine(c.sim.x, c.future_inputs(H), gains)
        lo, hi = horizon_band(c.t, H)
        plan, info = self.qp.solve(G, cc, lo, hi, c.u_prev)
        return MPCStep(plan, np.einsum("nij,nj->ni", G, plan) + cc, info)


class LinearMPC:
    """The paper's online linear model (ARX, 12 days, refit daily at midnight) in a QP (paper §2.4).

    Parameters
    ----------
    weights : Weights or None
        Objective weights; None (default): the loop's ``settings.weights``.
    fit_days : int
        Days of logged history each fit uses [days].
    """

    name = "linear MPC"
    kind = ControllerKind.MPC

    def __init__(self, weights: Weights | None = None, fit_days: int = 12, rows_per_solve: int | None = None):
        #: objective weights; None: the loop's ``settings.weights``
        self.weights = _weights(weights)
        self.fit_days = integer("fit_days", fit_days, lo=1)
        #: buildings per OSQP problem (None: all in one; see :class:`vexcite.mpc.qp.QPMPC`)
        self.rows_per_solve = None if rows_per_solve is None else integer("rows_per_solve", rows_per_solve, lo=1)
        self.qp = None
        self.model: ARXModel | None = None
        self.thetas: dict[int, np.ndarray] = {}  # step index of each fit -> coefficients

    def warmup_steps(self, settings: LoopSettings) -> int:
        """The fit window and the model's 8 lags before the first step."""
        return self.fit_days * STEPS_PER_DAY + 8

    def step(self, c: StepContext) -> MPCStep:
        H = c.settings.horizon
        if self.qp is None:
            self.qp = QPMPC(c.sim.n, H, self.weights or c.settings.weights, rows_per_solve=self.rows_per_solve)
        if self.model is None or (c.t % 86400.0) == 0.0:
            self.model = fit_arx(c.hist.series(c.k), c.k, self.fit_days * STEPS_PER_DAY)
            self.thetas[c.k] = self.model.theta.copy()
        past = {k: v[:, c.k - 8:c.k] for k, v in c.hist.series(c.k).items()}
        fw = c.future_weather(H)
        fut = {"T_out": fw[:, :, 0], "Q_dir": fw[:, :, 1], "Q_dif": fw[:, :, 2]}
        G, cc = self.model.rollout_matrices(past, fut, H)
        lo, hi = horizon_band(c.t, H)
        plan, info = self.qp.solve(G, cc, lo, hi, c.u_prev)
        return MPCStep(plan, np.einsum("nij,nj->ni", G, plan) + cc, info)


class NeuralMPC:
    """Gradient MPC through a generalized model (one predictor for all targets, paper §2.3.3).

    Parameters
    ----------
    predictor : Predictor
        Any predictor of :mod:`vexcite.models` (or an object with ``encode``/``predict``).
    weights : Weights or None
        Objective weights; None (default): the loop's ``settings.weights``.
    settings : GradientSettings
        The optimiser's settings (paper defaults).
    name : str
        Label of the results.
    row_weights : array (B, 3) or None
        Objective weights (w0, w1, w2) per row of the batch instead of ``weights`` (weight sweeps).
    trust_rows : array (B, 3) or None
        Trust region (weight, lo, hi) per row on the plan's horizon mean (see :mod:`vexcite.mpc.gradient`).
    device : str
        Where the optimisation runs: "auto" (default: CUDA where it is available, else the CPU),
        "cpu" or "cuda" (:func:`vexcite.devices.resolve_device`). A predictor on another device is
        copied there (the caller's model stays where it is); plans and predictions come back as
        NumPy arrays either way. On CUDA the plans equal the CPU's to float rounding, which a closed
        loop can amplify over many steps.
    observer_gain : float
        A disturbance observer (0, default: none): each step the model's 15-min prediction error on
        the reading, ``e = T_measured - T_hat``, is filtered, ``d <- (1 - gain) d + gain e``, and the
        plan optimises the predictions shifted by ``d`` [K] (offset-free MPC: an unknown heat source,
        e.g. occupants' gains, seen as a persistent error). In [0, 1].
    """

    kind = ControllerKind.MPC

    def __init__(self, predictor, weights: Weights | None = None, settings: GradientSettings = GradientSettings(),
                 name: str = "neural MPC", row_weights=None, trust_rows=None, device: str = "auto",
                 observer_gain: float = 0.0):
        self.name = name
        #: the disturbance observer's filter gain (0: none) and its state [K] (None before the first step)
        self.observer_gain = real_number("observer_gain", observer_gain, lo=0.0, hi=1.0)
        self.disturbance: np.ndarray | None = None
        self._last_first: np.ndarray | None = None
        #: objective weights; None: the loop's ``settings.weights`` (taken at the first step)
        self.weights = _weights(weights)
        #: the torch device the optimisation runs on
        self.device = resolve_device(device)
        params = list(predictor.parameters()) if hasattr(predictor, "parameters") else []
        if params and params[0].device != self.device:
            predictor = copy.deepcopy(predictor)  # GradientMPC moves its predictor: leave the caller's alone
        self.mpc = GradientMPC(predictor, self.weights or Weights(), settings, row_weights=row_weights,
                               trust_rows=trust_rows, device=str(self.device))
        self.predictor = predictor

    def warmup_steps(self, settings: LoopSettings) -> int:
        own = getattr(getattr(self.predictor, "settings", None), "lookback", None)
        if settings.horizon != self.mpc.H or (own is not None and own != settings.lookback):
            raise ValueError(f"{self.name}: the loop's horizon {settings.horizon} and lookback {settings.lookback} "
                             f"must be the predictor's ({self.mpc.H}, {own})")
        return settings.lookback

    def step(self, c: StepContext) -> MPCStep:
        H = c.settings.horizon
        if self.weights is None:
            self.mpc.w = c.settings.weights
        lb = c.hist.lookback(c.k, c.settings.lookback)
        fw = c.future_weather(H)
        lo, hi = horizon_band(c.t, H)
        if not self.observer_gain:
            plan, info = self.mpc.plan(lb, fw, lo, hi, c.u_prev)
            return MPCStep(plan, info["T_hat"], info)
        d = self._observe(c)
        plan, info = self.mpc.plan(lb, fw, lo[None, :] - d[:, None], hi[None, :] - d[:, None], c.u_prev)
        T_hat = np.asarray(info["T_hat"]) + d[:, None]
        self._last_first = T_hat[:, 0].copy()
        return MPCStep(plan, T_hat, {**info, "T_hat": T_hat, "disturbance": d.copy()})

    def _observe(self, c: StepContext) -> np.ndarray:
        """The filtered 15-min prediction error (N,) [K] after the reading that starts step ``c.k``."""
        n = c.hist.T_measured.shape[0]
        if self.disturbance is None:
            self.disturbance = np.zeros(n)
        if self._last_first is not None:
            e = c.hist.T_measured[:, c.k - 1] - self._last_first
            e = np.where(np.isfinite(e), e, 0.0)  # a failed plan predicts nothing: no update
            self.disturbance = (1.0 - self.observer_gain) * self.disturbance + self.observer_gain * e
        return self.disturbance
