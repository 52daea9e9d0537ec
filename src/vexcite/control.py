"""Comfort band, BuilDa's P and PI control laws (batched), and what a control law is.

A *control law* (:class:`ControlLaw`) is a callable ``law(T, t) -> u`` taking the indoor air
temperature of N buildings (N,) [degC] and the time ``t`` [s since 1970-01-01 00:00 local standard
time, see :func:`epoch_seconds`], returning the heating signal u (N,) in [0, 1]. The simulator calls
it at every sub-step (:data:`SUBSTEP_S` = 90 s for BuilDa's laws, ``substeps`` = 10 per 15-min
step), so a law may keep state between calls (the PI's integral); the laws here also offer
``reset()``, ``get_state()`` and ``set_state()`` to clear, save and restore it. A plain function
``(T, t) -> u`` is a law too.

A law is one piece of a closed loop, not the loop's controller: the controllers of
:mod:`vexcite.mpc.controllers` (the PI baseline, standard operation, the MPCs) say what runs at each
step of the closed loop, and the sub-step ones among them hand the loop a law.

- :class:`PLaw`: standard operation's P control on a :class:`StandardSchedule` (paper §2.3.1;
  see the book's Methods page, *Excitation signals*);
- :class:`PILaw`: BuilDa's PI control with anti-windup (the paper's PI baseline, paper §2.4; see the
  book's Methods page, *MPC*);
- :class:`SignalLaw`: an open-loop law replaying a precomputed sub-step signal (the excitation).

The simulator evaluates a :class:`PLaw` or :class:`PILaw` whose set point is not a function of
time without calling it (:mod:`vexcite.sim.fused`: the same operations, from the laws' public
attributes ``k``, ``kp``, ``ki``, ``dt``, ``setpoint`` and ``integral``); a change to their
``__call__`` must be made there too (``tests/test_sim_fused.py`` compares the two to the bit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd

from vexcite.checks import finite_array, integer, real_number
from vexcite.weather import STEP_S, check_timestamp, check_timestamps

__all__ = [
    "SUBSTEP_S",
    "epoch_seconds",
    "comfort_band",
    "comfort_band_seconds",
    "StandardSchedule",
    "split_law",
    "join_law",
    "draw_standard_schedules",
    "ControlLaw",
    "PLaw",
    "PILaw",
    "COMFORT_BAND",
    "SignalLaw",
    "T_SET_RANGE",
]

#: Sub-step of BuilDa's control laws [s]: a tenth of the 15-min step (:data:`vexcite.weather.STEP_S`)
SUBSTEP_S = STEP_S / 10

#: Table 2 of the paper: (weekday occupied hours, other times) [degC]
COMFORT_BAND = {
    "weekday_day": (17.0, 24.0),   # Mon-Fri 06:00-18:00
    "other": (20.0, 21.0),         # Mon-Fri 18:00-06:00, Sat-Sun all day
}
#: Set points a schedule may hold [degC] (standard operation draws 20-24)
T_SET_RANGE = (5.0, 35.0)
_EPOCH = pd.Timestamp("1970-01-01")


def epoch_seconds(time) -> float | np.ndarray:
    """Seconds since 1970-01-01 00:00 of a naive local-standard-time timestamp (or index).

    Raises
    ------
    ValueError
        If ``time`` is not a timestamp (numbers are refused: they would be read as nanoseconds),
        is NaT or has a time zone.
    """
    if isinstance(time, (pd.DatetimeIndex, np.ndarray, list)):
        idx = check_timestamps("time", time)
        return ((idx - _EPOCH) / pd.Timedelta(seconds=1)).to_numpy(float)
    ts = check_timestamp("time", time)
    return float((ts - _EPOCH) / pd.Timedelta(seconds=1))


def _seconds(t) -> np.ndarray:
    """``t`` as finite float seconds since 1970 (timestamps are refused: they would be read as ns)."""
    if type(t) is float:  # the control laws' per-sub-step call: a plain float, checked cheaply
        if t - t != 0.0:  # inf or NaN
            raise ValueError(f"t must be finite seconds since 1970-01-01, got {t!r}")
        return np.asarray(t)
    a = np.asarray(t)
    if a.dtype.kind in "mMOUS":
        raise TypeError(f"t must be seconds since 1970-01-01 (local standard time) as numbers, got dtype {a.dtype}; "
                        "convert timestamps with vexcite.control.epoch_seconds")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"t must be finite seconds since 1970-01-01, got {int((~np.isfinite(a)).sum())} non-finite")
    return a


def comfort_band_seconds(t) -> tuple[np.ndarray, np.ndarray]:
    """Comfort band (Table 2) at times ``t`` [s since 1970-01-01, local standard time].

    Mon-Fri 06:00-18:00: [17, 24] degC; Mon-Fri 18:00-06:00 and Sat-Sun: [20, 21] degC.
    The band at an instant belongs to the interval that starts there (06:00 is already [17, 24]).
    """
    t = _seconds(t)
    day = np.floor(t / 86400.0)
    weekday = (day + 3) % 7  # 1970-01-01 was a Thursday; Monday = 0
    hour = (t - day * 86400.0) / 3600.0
    wide = (weekday < 5) & (hour >= 6.0) & (hour < 18.0)
    lo = np.where(wide, COMFORT_BAND["weekday_day"][0], COMFORT_BAND["other"][0])
    hi = np.where(wide, COMFORT_BAND["weekday_day"][1], COMFORT_BAND["other"][1])
    return lo, hi


def comfort_band(times) -> pd.DataFrame:
    """Comfort band (Table 2) at the given timestamps: DataFrame with ``T_low``, ``T_up`` [degC]."""
    idx = pd.DatetimeIndex(times)
    lo, hi = comfort_band_seconds(epoch_seconds(idx))
    return pd.DataFrame({"T_low": lo, "T_up": hi}, index=idx)


# ---------------------------------------------------------------------------------------------
# Standard operation: P control on a random schedule (paper §2.3.1)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StandardSchedule:
    """Per-building schedules of standard operation.

    ``day_setpoint`` (N,) [degC] from {20.0, 20.5, ..., 24.0}; ``setback`` (N,) [K], 0 or one of
    {0.5, ..., 4.0}, applied 22:00-06:00 every day. Checked on construction: finite set points
    within :data:`T_SET_RANGE`, setbacks >= 0 of the same length, night hours in [0, 24).
    """

    day_setpoint: np.ndarray
    setback: np.ndarray
    night_start_h: float = 22.0
    night_end_h: float = 6.0

    def __post_init__(self) -> None:
        day = finite_array("day_setpoint", self.day_setpoint, ndim=1, lo=T_SET_RANGE[0], hi=T_SET_RANGE[1])
        back = finite_array("setback", self.setback, shape=(len(day),), lo=0.0, hi=T_SET_RANGE[1] - T_SET_RANGE[0])
        object.__setattr__(self, "day_setpoint", day)
        object.__setattr__(self, "setback", back)
        for name in ("night_start_h", "night_end_h"):
            object.__setattr__(self, name, real_number(name, getattr(self, name), lo=0.0, hi=24.0, hi_open=True))

    def setpoint(self, t) -> np.ndarray:
        """Set point (N,) [degC] at time ``t`` [s since 1970-01-01, local standard time]."""
        if np.ndim(t) == 0:  # the simulator's per-sub-step call: scalar time, cheap path
            hour = (float(t) % 86400.0) / 3600.0
            night = hour >= self.night_start_h or hour < self.night_end_h
            return self.day_setpoint - self.setback if night else self.day_setpoint
        hour = np.mod(np.asarray(t, float), 86400.0) / 3600.0
        night = (hour >= self.night_start_h) | (hour < self.night_end_h)
        return self.day_setpoint[..., None] - np.where(night, self.setback[..., None], 0.0)

    def rows(self, index) -> "StandardSchedule":
        """The schedules of the buildings ``index`` (a slice or an array of indices)."""
        return StandardSchedule(self.day_setpoint[index], self.setback[index], self.night_start_h, self.night_end_h)

    def to_frame(self, ids=None) -> pd.DataFrame:
        return pd.DataFrame({"day_setpoint": self.day_setpoint, "night_setback": self.setback},
                            index=ids)


def draw_standard_schedules(n: int, rng: np.random.Generator, p_setback: float = 0.7) -> StandardSchedule:
    """Draw ``n`` standard-operation schedules (paper §2.3.1; see the book's Methods page,
    *Excitation signals*).

    Day set point uniform on {20.0, 20.5, ..., 24.0} degC; with probability ``p_setback`` (0.7) a
    night setback uniform on {0.5, 1.0, ..., 4.0} K applied 22:00-06:00, else none.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n = integer("n", n, lo=1)
    p_setback = real_number("p_setback", p_setback, lo=0.0, hi=1.0)
    day = 20.0 + 0.5 * rng.integers(0, 9, size=n)
    has = rng.random(n) < p_setback
    depth = 0.5 * rng.integers(1, 9, size=n)
    return StandardSchedule(day_setpoint=day, setback=np.where(has, depth, 0.0))


class ControlLaw(Protocol):
    """A control law: the heating signal of every building at one sub-step, from its air temperature.

    Called by the simulator (:meth:`vexcite.sim.Simulator.step_controller`) at the start of every
    sub-step (:data:`SUBSTEP_S` = 90 s with the default 10 sub-steps per 15 min).
    """

    def __call__(self, T: np.ndarray, t: float) -> np.ndarray:
        """Heating signal u (N,) in [0, 1] for the air temperatures ``T`` (N,) [degC] at time ``t``
        [s since 1970-01-01 00:00 local standard time]."""
        ...


class _Stateless:
    """Control law without internal state: reset/get_state/set_state do nothing."""

    def reset(self) -> None:
        pass

    def get_state(self) -> dict:
        return {}

    def set_state(self, state: dict) -> None:
        pass


class PLaw(_Stateless):
    """BuilDa's P control law of standard operation: ``u = clip(k (T_set(t) - T), 0, 1)``.

    Paper §2.3.1 (standard operation); see the book's Methods page, *Excitation signals*.

    Parameters
    ----------
    setpoint : StandardSchedule, callable ``t -> (N,)`` or array (N,) / float [degC]
    k : float
        Gain [1/K] (1.0).
    """

    def __init__(self, setpoint, k: float = 1.0):
        self.k = real_number("k", k, lo=0.0, lo_open=True)
        self._sp = _setpoint_fn(setpoint)
        self._setpoint = setpoint

    @property
    def setpoint(self):
        """The set point as given (read-only: a law's set point is checked once, when it is built)."""
        return self._setpoint

    def rows(self, index) -> "PLaw | None":
        """The same law for the buildings ``index`` (a slice or an array of indices), or None where the set point is a
        function of time (which cannot be split by buildings)."""
        if isinstance(self.setpoint, StandardSchedule):
            return PLaw(self.setpoint.rows(index), self.k)
        if callable(self.setpoint):
            return None
        sp = np.asarray(self.setpoint, float)
        return PLaw(sp if sp.ndim == 0 else sp[index], self.k)

    def __call__(self, T, t) -> np.ndarray:
        return np.clip(self.k * (_setpoint_at(self._sp, t, T) - T), 0.0, 1.0)


class PILaw:
    """BuilDa's PI control law: P = 0.5 /K, I = 0.001 /(K s), clamping anti-windup.

    The paper's PI baseline (paper §2.4; see the book's Methods page, *MPC*).
    At each call (every sub-step of ``dt`` seconds): ``e = T_set(t) - T``,
    ``u = clip(kp e + ki I, 0, 1)``; the integral ``I`` (K s) then grows by ``e dt`` unless the
    output is saturated and ``e`` would drive it further into saturation (clamping).
    The default set point is the lower comfort bound ``T_low`` of Table 2 at the call's time.

    Parameters
    ----------
    setpoint : None, StandardSchedule, callable ``t -> (N,)`` or array (N,) / float [degC]
        None: the lower bound of the comfort band (:func:`comfort_band_seconds`).
    kp : float
        Proportional gain [1/K].
    ki : float
        Integral gain [1/(K s)].
    dt : float
        Time between calls [s] (:data:`SUBSTEP_S`).
    n : int or None
        Number of buildings, to allocate the integral now (else at the first call).
    """

    def __init__(self, setpoint=None, kp: float = 0.5, ki: float = 0.001, dt: float = SUBSTEP_S,
                 n: int | None = None):
        self.kp, self.ki = real_number("kp", kp, lo=0.0), real_number("ki", ki, lo=0.0)
        self.dt = real_number("dt", dt, lo=0.0, lo_open=True)
        self._sp = _lower_band if setpoint is None else _setpoint_fn(setpoint)
        self._setpoint = setpoint
        self.integral = None if n is None else np.zeros(integer("n", n, lo=1))

    @property
    def setpoint(self):
        """The set point as given, None for the comfort band's lower bound (read-only: a law's set
        point is checked once, when it is built)."""
        return self._setpoint

    def rows(self, index) -> "PILaw":
        """The same law for the buildings ``index`` (an array of indices), with their rows of the
        integral; its set point must be None or fixed values (see :func:`split_law`)."""
        sp = self.setpoint
        if isinstance(sp, StandardSchedule):
            sp = sp.rows(index)
        elif sp is not None:
            sp = np.asarray(sp, float)
            sp = sp if sp.ndim == 0 else sp[index]
        part = PILaw(sp, self.kp, self.ki, self.dt)
        part.integral = None if self.integral is None else self.integral[index].copy()
        return part

    def __call__(self, T, t) -> np.ndarray:
        T = np.asarray(T, float)
        if self.integral is None or self.integral.shape != T.shape:
            self.integral = np.zeros_like(T)
        e = _setpoint_at(self._sp, t, T) - T
        v = self.kp * e + self.ki * self.integral
        u = np.clip(v, 0.0, 1.0)
        clamp = ((v > 1.0) & (e > 0)) | ((v < 0.0) & (e < 0))
        self.integral = np.where(clamp, self.integral, self.integral + e * self.dt)
        return u

    def reset(self) -> None:
        self.integral = None

    def get_state(self) -> dict:
        return {"integral": None if self.integral is None else self.integral.copy()}

    def set_state(self, state: dict) -> None:
        i = state.get("integral")
        self.integral = None if i is None else np.asarray(i, float).copy()


def split_law(law, blocks: list) -> list | None:
    """The laws of ``blocks`` of buildings (index arrays of the rows), each to run on its own for a
    while (e.g. a 15-min step in an FMU worker process, :mod:`vexcite.sim.fmu_workers`), or None
    where ``law`` cannot be split. A :class:`PLaw` on a schedule or on fixed set points and a
    :class:`PILaw` on the comfort band or on fixed set points can: every building's signal depends
    on that building alone. A PI law's parts carry the rows of its integral; :func:`join_law` writes
    what they reached back. Any other law (a set point that is a function of time, a wrapper such as
    a noisy thermometer, a law of the user's) stays whole."""
    if type(law) is PLaw:
        parts = [law.rows(b) for b in blocks]
        return None if any(part is None for part in parts) else parts
    if type(law) is PILaw and not callable(law.setpoint):  # None, a schedule or fixed values
        return [law.rows(b) for b in blocks]
    return None


def join_law(law, blocks: list, parts: list) -> None:
    """Write the state that the ``parts`` of :func:`split_law` reached back into ``law`` (a PI
    law's integral; a P law has none)."""
    if type(law) is PILaw:
        n = sum(len(b) for b in blocks)
        if law.integral is None or law.integral.shape != (n,):
            law.integral = np.zeros(n)
        for b, part in zip(blocks, parts):
            if part.integral is not None:
                law.integral[b] = part.integral


def _lower_band(t):
    return comfort_band_seconds(t)[0]


def _setpoint_fn(setpoint):
    if isinstance(setpoint, StandardSchedule):
        return setpoint.setpoint
    if callable(setpoint):
        return setpoint
    return _FixedSetpoint(finite_array("setpoint", setpoint, ndim=(0, 1), lo=T_SET_RANGE[0], hi=T_SET_RANGE[1]))


class _FixedSetpoint:
    """A set point that does not change with time (a class, not a closure, so that a law can be
    pickled to another process)."""

    def __init__(self, value: np.ndarray):
        self.value = value

    def __call__(self, t) -> np.ndarray:
        return self.value


def _setpoint_at(sp_fn, t, T) -> np.ndarray:
    """The set point at ``t``, checked to be one value or one per building of ``T``."""
    sp = sp_fn(t)
    shape = getattr(sp, "shape", ())  # attribute lookups only: this runs every sub-step
    if shape != () and shape != getattr(T, "shape", None):
        raise ValueError(f"the set point has shape {np.shape(sp)}, the buildings' temperatures {np.shape(T)}: give "
                         "one set point, or one per building")
    return sp


class SignalLaw(_Stateless):
    """Open-loop control law replaying a precomputed sub-step signal (e.g. the PRBS excitation).

    ``u`` (N, n_substeps) holds the value for each sub-step starting at ``t0 + i dt``
    [s since 1970-01-01]; calls at other times raise, so a signal can never be replayed
    misaligned.

    Parameters
    ----------
    u : ndarray (N, n_substeps)
        Heating signal [-] in [0, 1] of each sub-step.
    t0 : float
        Start of the first sub-step [s since 1970-01-01 00:00 local standard time].
    dt : float
        Sub-step [s] (:data:`SUBSTEP_S`).
    """

    def __init__(self, u: np.ndarray, t0: float, dt: float = SUBSTEP_S):
        u = finite_array("u", u, ndim=2, lo=0.0, hi=1.0)
        if u.size == 0:
            raise ValueError(f"u must hold at least one sample per building, got shape {u.shape}")
        self.u, self.t0 = u, real_number("t0", t0)
        self.dt = real_number("dt", dt, lo=0.0, lo_open=True)

    def __call__(self, T, t) -> np.ndarray:
        i = (float(t) - self.t0) / self.dt
        j = int(round(i))
        if abs(i - j) > 1e-6 or not 0 <= j < self.u.shape[1]:
            raise ValueError(f"SignalLaw has no sample for t={t} (t0={self.t0}, dt={self.dt}, "
                             f"{self.u.shape[1]} samples)")
        return self.u[:, j]

