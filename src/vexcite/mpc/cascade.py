"""A fast inner loop under a 15-min plan: the cascade of a real building's controls.

The paper's MPCs act every 15 min and hold the first value of their plan over the step
(:mod:`vexcite.mpc.loop`). A real building answers a disturbance within minutes: a radiator valve or a
heat pump's own controller tracks a target at its own short step, while the supervisory plan shapes
the day. :class:`CascadeMPC` gives any MPC controller such an inner loop (:class:`InnerLoop`): every
sub-step (90 s) the heating signal is the plan's first value corrected by a proportional term on
the thermometer's reading,

``u(t) = clip(u_plan + kp d(e(t)), 0, 1)``,  ``d(e) = sign(e) max(|e| - deadband, 0)``,

with the error ``e(t)`` one of (:class:`InnerReference`):

- ``PLAN``: ``T_ref(t) - T(t)``, the plan's own predicted temperature over the step (linear from the
  reading at the step's start to the plan's prediction at its end): the inner loop holds the room
  on the trajectory the plan expects, both ways (less heat where occupants' gains warm it, more
  where an open window cools it);
- ``PLAN_BELOW``: the same error where the room is colder than the plan expects, else 0;
- ``BAND_FLOOR``: ``T_low(t) + margin - T(t)`` where positive, else 0: heat added only where the room
  falls below the comfort band's lower bound, as the PI baseline does.

The deadband leaves the plan alone where it is right: the reading's noise and the difference between
the straight line and the room's own curve over a step are a few tenths of a kelvin, an open window
takes kelvins off within minutes. The plan is left as it is: the model is the paper's zero-shot one, planning every 15 min on what the
loop logged (the inner loop's mean heating of each step, as it was applied).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from vexcite.checks import real_number
from vexcite.control import comfort_band_seconds
from vexcite.mpc.controllers import ControllerKind, MPCStep, StepContext
from vexcite.weather import STEP_S

if TYPE_CHECKING:
    from vexcite.mpc.controllers import MPCController
    from vexcite.mpc.loop import LoopSettings

__all__ = ["InnerReference", "InnerLoop", "InnerLaw", "CascadeMPC"]


class InnerReference(Enum):
    """What the inner loop of a :class:`CascadeMPC` holds the room to (see the module docstring)."""

    #: the plan's predicted temperature over the step, both ways
    PLAN = "plan"
    #: the plan's predicted temperature, only where the room is colder
    PLAN_BELOW = "plan_below"
    #: the comfort band's lower bound (plus a margin), only where the room is colder
    BAND_FLOOR = "band_floor"


@dataclass(frozen=True)
class InnerLoop:
    """Settings of the inner loop of a :class:`CascadeMPC`.

    Checked on construction (``ValueError``/``TypeError`` naming the field).
    """

    #: what the inner loop holds the room to
    reference: InnerReference = InnerReference.PLAN
    #: proportional gain [1/K] (the PI baseline's is 0.5)
    kp: float = 0.5
    #: margin above the band's lower bound [K] (``BAND_FLOOR`` only)
    margin: float = 0.0
    #: errors within this of zero are left alone, larger ones reduced by it [K]
    deadband: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.reference, InnerReference):
            raise TypeError(f"reference must be an InnerReference ({', '.join(r.name for r in InnerReference)}), "
                            f"got {self.reference!r}")
        object.__setattr__(self, "kp", real_number("kp", self.kp, lo=0.0, lo_open=True, hi=100.0))
        object.__setattr__(self, "margin", real_number("margin", self.margin, lo=-2.0, hi=2.0))
        object.__setattr__(self, "deadband", real_number("deadband", self.deadband, lo=0.0, hi=5.0))
        if self.margin != 0.0 and self.reference is not InnerReference.BAND_FLOOR:
            raise ValueError(f"margin is a setting of the BAND_FLOOR reference only, got margin={self.margin} with "
                             f"reference {self.reference.name}")

    def to_dict(self) -> dict:
        """The settings as plain values (an artifact key's part)."""
        return {"reference": self.reference.value, "kp": self.kp, "margin": self.margin, "deadband": self.deadband}


class InnerLaw:
    """The inner loop's control law (:class:`vexcite.control.ControlLaw`), one object for the whole run:
    :meth:`follow` gives it the plan of each 15-min step, the simulator calls it every sub-step."""

    def __init__(self, inner: InnerLoop):
        self.inner = inner
        self.u_plan: np.ndarray | None = None
        self.T_start: np.ndarray | None = None
        self.T_end: np.ndarray | None = None
        self.t0 = 0.0

    def follow(self, u_plan: np.ndarray, T_start: np.ndarray, T_end: np.ndarray, t0: float) -> None:
        """The step's plan: its first value ``u_plan`` (N,) [-], the reading ``T_start`` (N,) [degC] at
        the step's start ``t0`` [s since 1970-01-01 local standard time] and the plan's predicted
        temperature ``T_end`` (N,) [degC] at its end."""
        self.u_plan, self.T_start, self.t0 = np.asarray(u_plan, float), np.asarray(T_start, float), float(t0)
        T_end = np.asarray(T_end, float)
        self.T_end = np.where(np.isfinite(T_end), T_end, self.T_start)  # a failed plan: hold the reading

    def __call__(self, T, t) -> np.ndarray:
        if self.u_plan is None:
            raise RuntimeError("InnerLaw called before its first plan (follow)")
        ref = self.inner.reference
        if ref is InnerReference.BAND_FLOOR:
            e = np.maximum(comfort_band_seconds(t)[0] + self.inner.margin - T, 0.0)
        else:
            frac = (float(t) - self.t0) / STEP_S
            e = self.T_start + frac * (self.T_end - self.T_start) - T
            if ref is InnerReference.PLAN_BELOW:
                e = np.maximum(e, 0.0)
        db = self.inner.deadband
        if db:
            e = np.sign(e) * np.maximum(np.abs(e) - db, 0.0)
        return np.clip(self.u_plan + self.inner.kp * e, 0.0, 1.0)

    def reset(self) -> None:
        self.u_plan = None

    def get_state(self) -> dict:
        return {}

    def set_state(self, state: dict) -> None:
        pass


class CascadeMPC:
    """An MPC controller with a fast inner loop (:class:`InnerLoop`) under its plan.

    Every 15 min the wrapped controller plans as it would alone; over the step the loop runs
    :attr:`inner_law` every sub-step on the thermometer's reading instead of holding the plan's first
    value (:attr:`ControllerKind.CASCADE`). Wrap the oracle MPC too, so that a gap to the oracle
    compares controllers with the same inner loop.

    Parameters
    ----------
    mpc : MPCController
        Any controller of kind :attr:`ControllerKind.MPC` (:class:`~vexcite.mpc.controllers.NeuralMPC`,
        :class:`~vexcite.mpc.controllers.OracleMPC`, :class:`~vexcite.mpc.controllers.LinearMPC`).
    inner : InnerLoop
        The inner loop's settings.
    name : str or None
        Label of the results (default: the wrapped controller's name and the inner loop's reference).
    """

    kind = ControllerKind.CASCADE

    def __init__(self, mpc: MPCController, inner: InnerLoop = InnerLoop(), name: str | None = None):
        if getattr(mpc, "kind", None) is not ControllerKind.MPC:
            raise TypeError(f"mpc must be an MPC controller (kind ControllerKind.MPC), got {type(mpc).__name__}")
        if not isinstance(inner, InnerLoop):
            raise TypeError(f"inner must be an InnerLoop, got {type(inner).__name__}")
        self.mpc, self.inner = mpc, inner
        self.name = name if name is not None else f"{mpc.name} + inner loop ({inner.reference.value})"
        #: the inner loop's law (one object: :meth:`follow` sets each step's plan)
        self.inner_law = InnerLaw(inner)

    @property
    def thetas(self):
        """The wrapped controller's fits, where it has them (the linear MPC's)."""
        return getattr(self.mpc, "thetas", None)

    def warmup_steps(self, settings: LoopSettings) -> int:
        return self.mpc.warmup_steps(settings)

    def step(self, context: StepContext) -> MPCStep:
        return self.mpc.step(context)

    def follow(self, u_first: np.ndarray, T_hat_first: np.ndarray, context: StepContext) -> None:
        """Set the inner loop's plan for the coming step: the applied first value ``u_first`` (N,) [-] and
        the plan's predicted temperature ``T_hat_first`` (N,) [degC] at the step's end."""
        self.inner_law.follow(u_first, context.hist.T_measured[:, context.k - 1], T_hat_first, context.t)
