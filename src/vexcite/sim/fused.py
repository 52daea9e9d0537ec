"""Fused evaluation of the known control laws inside the simulator's sub-step loop.

:meth:`vexcite.sim.Simulator.step_controller` calls a control law at every sub-step (10 per 15-min
step). For a law of any kind that is a Python call with its checks (the set point's shape, the
returned u's shape) and a few fresh arrays: with 128 buildings about 7 us of the 22 us of a
sub-step, whose physics, the batched matrix product, takes about 8 us. For the laws it knows,
:func:`fused_law` gives a *kernel* instead: the law's arithmetic, element for element the same
operations in the same order, written into the simulator's buffers without allocating, with the
set points of a whole 15-min step worked out once at its start.

- :class:`vexcite.control.PLaw` on a :class:`~vexcite.control.StandardSchedule` or on fixed set
  points: :class:`PKernel`;
- :class:`vexcite.control.PILaw` on the comfort band (``setpoint=None``), a schedule or fixed set
  points: :class:`PIKernel` (the integral is read from the law at the step's start and written
  back at its end, so the law's ``get_state``/``set_state``/``reset`` keep working).

Any other law (a set point that is a function of time, a subclass with its own ``__call__``, a
wrapper such as a noisy thermometer, a plain function) gets None and is called as before.

Why not more. The sub-steps' physics stays the simulator's own batched matrix product, shared by
both paths: under BuilDa's P law (gain 1 /K) the sub-step loop gain of about half of the source
buildings exceeds 2 (u = 1 heats their air by 0.6-4.3 K in 90 s), so their closed loop is chaotic
between the clip's bounds, and any change in the order of the floating-point operations (a
composed multi-sub-step matrix, another matrix-product kernel, a compiled loop) grows from 1e-15
to kelvins within days. Sharing the product keeps the fused path's trajectories identical, bit for
bit, to those of the law called as a function.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vexcite.control import PILaw, PLaw, StandardSchedule, comfort_band_seconds

__all__ = ["ScheduleSetpoint", "FixedSetpoint", "ComfortBandSetpoint", "PKernel", "PIKernel", "fused_law"]


@dataclass(frozen=True)
class ScheduleSetpoint:
    """A :class:`~vexcite.control.StandardSchedule`'s set points: ``day`` (N,) [degC] and ``night``
    (N,) (the day set point less the setback) between ``night_start_h`` and ``night_end_h``."""

    day: np.ndarray
    night: np.ndarray
    night_start_h: float
    night_end_h: float

    @classmethod
    def of(cls, schedule: StandardSchedule) -> "ScheduleSetpoint":
        """The set points of ``schedule`` (computed as :meth:`StandardSchedule.setpoint` does)."""
        return cls(schedule.day_setpoint, schedule.day_setpoint - schedule.setback, schedule.night_start_h,
                   schedule.night_end_h)

    def at(self, times: list[float]) -> list[np.ndarray]:
        """The set point (N,) at each of ``times`` [s since 1970-01-01, local standard time]."""
        out = []
        for t in times:
            hour = (float(t) % 86400.0) / 3600.0  # as StandardSchedule.setpoint at a scalar time
            out.append(self.night if hour >= self.night_start_h or hour < self.night_end_h else self.day)
        return out


@dataclass(frozen=True)
class FixedSetpoint:
    """Set points that do not change with time: one value [degC] or one per building (N,)."""

    value: np.ndarray

    def at(self, times: list[float]) -> list[np.ndarray]:
        """The set point at each of ``times``: always ``value``."""
        return [self.value] * len(times)


@dataclass(frozen=True)
class ComfortBandSetpoint:
    """The lower bound of the comfort band (:func:`vexcite.control.comfort_band_seconds`), the PI
    law's default set point."""

    def at(self, times: list[float]) -> list[np.ndarray]:
        """The lower bound at each of ``times`` (one value for all buildings)."""
        return list(comfort_band_seconds(np.asarray(times, float))[0])


def _setpoint_plan(setpoint, n: int):
    """The set-point plan of a law's ``setpoint`` as given, or None where the law must be called (a
    function of time, or a shape that the law itself refuses with its own error)."""
    if isinstance(setpoint, StandardSchedule):
        return ScheduleSetpoint.of(setpoint) if setpoint.day_setpoint.shape == (n,) else None
    if callable(setpoint):
        return None
    value = np.asarray(setpoint, float)
    return FixedSetpoint(value) if value.shape in ((), (n,)) else None


class PKernel:
    """:class:`vexcite.control.PLaw` fused: ``u = clip(k (T_set - T), 0, 1)``.

    Parameters
    ----------
    k : float
        The law's gain [1/K].
    setpoint : ScheduleSetpoint or FixedSetpoint
        Its set points.
    n : int
        Number of buildings.
    """

    def __init__(self, k: float, setpoint, n: int):
        self.k, self.setpoint = k, setpoint
        self._e = np.empty(n)
        self._sp: list = []

    def begin(self, times: list[float]) -> None:
        """Start a 15-min step whose sub-steps start at ``times`` [s since 1970-01-01]."""
        self._sp = self.setpoint.at(times)

    def signal(self, s: int, T: np.ndarray, out: np.ndarray) -> None:
        """Write the heating signal of sub-step ``s`` for the air temperatures ``T`` (N,) into ``out``."""
        e = self._e
        np.subtract(self._sp[s], T, out=e)
        if self.k != 1.0:  # 1.0 e is e, to the bit
            np.multiply(self.k, e, out=e)
        np.clip(e, 0.0, 1.0, out=out)  # the law's own operation (also for -0.0 and NaN)

    def end(self) -> None:
        """End the step (a P law has no state)."""


class PIKernel:
    """:class:`vexcite.control.PILaw` fused: its integral and clamping anti-windup, operation for
    operation.

    Parameters
    ----------
    law : PILaw
        The law; its ``integral`` is read at :meth:`begin` and written back at :meth:`end`.
    setpoint : ComfortBandSetpoint, ScheduleSetpoint or FixedSetpoint
        Its set points.
    n : int
        Number of buildings.
    """

    def __init__(self, law: PILaw, setpoint, n: int):
        self.law, self.setpoint, self.n = law, setpoint, n
        self._sp: list = []
        self._I = np.zeros(n)
        self._e, self._v, self._a = np.empty(n), np.empty(n), np.empty(n)
        self._hi, self._lo, self._b = np.empty(n, bool), np.empty(n, bool), np.empty(n, bool)

    def begin(self, times: list[float]) -> None:
        """Start a 15-min step whose sub-steps start at ``times``; take the law's integral (zeros if
        it has none for N buildings, as the law does)."""
        self._sp = self.setpoint.at(times)
        i = self.law.integral
        self._I = np.zeros(self.n) if i is None or i.shape != (self.n,) else i

    def signal(self, s: int, T: np.ndarray, out: np.ndarray) -> None:
        """Write the heating signal of sub-step ``s`` for ``T`` (N,) into ``out`` and advance the
        integral."""
        law, I, e, v, a = self.law, self._I, self._e, self._v, self._a
        hi, lo, b = self._hi, self._lo, self._b
        np.subtract(self._sp[s], T, out=e)
        np.multiply(law.kp, e, out=v)
        np.multiply(law.ki, I, out=a)
        np.add(v, a, out=v)  # v = kp e + ki I
        np.clip(v, 0.0, 1.0, out=out)  # the law's own operation (also for -0.0 and NaN)
        # clamp = ((v > 1) & (e > 0)) | ((v < 0) & (e < 0)): keep I where clamped, else I + e dt
        np.logical_and(np.greater(v, 1.0, out=hi), np.greater(e, 0.0, out=b), out=hi)
        np.logical_and(np.less(v, 0.0, out=lo), np.less(e, 0.0, out=b), out=lo)
        np.logical_or(hi, lo, out=hi)
        np.multiply(e, law.dt, out=a)
        self._I = np.where(hi, I, np.add(I, a, out=a))

    def end(self) -> None:
        """End the step: the law's integral is the one reached."""
        self.law.integral = self._I


def fused_law(controller, n: int) -> PKernel | PIKernel | None:
    """The fused kernel of ``controller`` for ``n`` buildings, or None where it must be called.

    Parameters
    ----------
    controller : object
        What :meth:`vexcite.sim.Simulator.step_controller` was given.
    n : int
        Number of buildings.

    Returns
    -------
    PKernel, PIKernel or None
        A kernel for a :class:`~vexcite.control.PLaw` or :class:`~vexcite.control.PILaw` (or a
        subclass that keeps their ``__call__``) with scalar gains whose set point is not a function
        of time and has a shape the law accepts; None for anything else.
    """
    if isinstance(controller, PLaw) and type(controller).__call__ is PLaw.__call__ and np.ndim(controller.k) == 0:
        plan = _setpoint_plan(controller.setpoint, n)
        return None if plan is None else PKernel(controller.k, plan, n)
    if (isinstance(controller, PILaw) and type(controller).__call__ is PILaw.__call__
            and all(np.ndim(g) == 0 for g in (controller.kp, controller.ki, controller.dt))):
        plan = ComfortBandSetpoint() if controller.setpoint is None else _setpoint_plan(controller.setpoint, n)
        return None if plan is None else PIKernel(controller, plan, n)
    return None
