"""Argument checks shared by the public entry points: numbers, arrays, ranges.

Each concept checks its own inputs where it lives (a :class:`~vexcite.buildings.Building` on
construction, a weather frame in :func:`vexcite.weather.check_weather_frame`, a period in
:func:`vexcite.weather.check_period`, a dataset in :mod:`vexcite.windows`, an MPC's inputs in
:mod:`vexcite.mpc`); these helpers give them one wording: every error names the parameter, the
value it got and what is allowed, and is a ``TypeError`` (wrong kind of value) or ``ValueError``
(right kind, wrong value), never an exception from deep inside numpy or torch.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["real_number", "integer", "some_of", "finite_array", "check_memory", "available_memory"]


def _interval(lo, hi, lo_open, hi_open) -> str:
    if lo is None and hi is None:
        return "finite"
    if hi is None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def real_number(name: str, value, *, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False) -> float:
    """``value`` as a float, checked: a real number (not a bool or a string), finite, within the bounds.

    Parameters
    ----------
    name : str
        The parameter's name, for the messages.
    value : object
        The value to check.
    lo, hi : float, optional
        Bounds (inclusive unless ``lo_open`` / ``hi_open``).

    Returns
    -------
    float

    Raises
    ------
    TypeError
        If ``value`` is not a real number (strings and bools are refused, not converted).
    ValueError
        If it is not finite or out of bounds.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    ok = math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        raise ValueError(f"{name} must be a finite number {_interval(lo, hi, lo_open, hi_open)}, got {value!r}")
    return v


def integer(name: str, value, *, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int, checked: an integer (``2.0`` is accepted, ``2.5``, bools and strings are
    not), within ``[lo, hi]``.

    Raises
    ------
    TypeError
        If ``value`` is not an integral number.
    ValueError
        If it is out of bounds.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    if not (math.isfinite(float(value)) and float(value) == int(value)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"{name} must be an integer {_interval(lo, hi, False, False)}, got {value!r}")
    return v


def some_of(name: str, value, allowed, what: str) -> list:
    """``value``, a non-empty sequence of some of ``allowed``, as a list in its order without repeats.

    Parameters
    ----------
    name : str
        The parameter's name (for the message).
    value : sequence
        The values given (a string is not a sequence of names here).
    allowed : sequence
        What may be chosen (bools are never taken for the integers 0 and 1).
    what : str
        What ``allowed`` are, e.g. ``"profile 'paper-mlp''s levers"``.

    Raises
    ------
    TypeError
        If ``value`` is a string or not iterable.
    ValueError
        If it is empty or holds a value that is not allowed (the message lists ``allowed``).
    """
    allowed = list(allowed)
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise TypeError(f"{name} must be a sequence of {what} {allowed}, got {value!r}")
    given = list(value)
    bad = [v for v in given if isinstance(v, (bool, np.bool_)) or v not in allowed]
    if bad or not given:
        raise ValueError(f"{name} must be some of {what} {allowed}, got {given!r}")
    return list(dict.fromkeys(given))


def finite_array(name: str, value, *, ndim: int | tuple[int, ...] | None = None, shape: tuple | None = None,
                 lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """``value`` as a float array, checked: numeric, the number of dimensions and shape asked for
    (``None`` in ``shape`` matches any length), finite, within ``[lo, hi]``.

    Raises
    ------
    TypeError
        If ``value`` is not numeric.
    ValueError
        If the dimensions or shape differ, or a value is not finite or out of bounds (the message
        names the first such element).
    """
    if isinstance(value, (str, bytes)) or np.asarray(value).dtype.kind in "USOb" and not _numeric_objects(value):
        raise TypeError(f"{name} must be a numeric array, got {type(value).__name__} {_short(value)}")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array, got {type(value).__name__}") from None
    if ndim is not None and a.ndim not in ((ndim,) if isinstance(ndim, int) else ndim):
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {a.shape}")
    if shape is not None and (a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape))):
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    bad = ~np.isfinite(a)
    if lo is not None:
        bad |= a < lo
    if hi is not None:
        bad |= a > hi
    if bad.any():
        i = np.unravel_index(int(np.argmax(bad)), a.shape) if a.ndim else ()
        within = "" if lo is None and hi is None else f" and {_interval(lo, hi, False, False)}"
        raise ValueError(f"{name} must be finite{within}; it holds {int(bad.sum())} "
                         f"value(s) that are not, the first {float(a[i])!r} at index {tuple(int(j) for j in i)}")
    return a


def _numeric_objects(value) -> bool:
    """True for an object array of numbers (e.g. a pandas column of Python floats)."""
    a = np.asarray(value)
    return a.dtype.kind == "O" and all(isinstance(x, (numbers.Real, np.number)) and not isinstance(x, bool)
                                       for x in a.ravel()[:1000])


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_memory(what: str, n_bytes: float, *, limit_bytes: float | None = None) -> None:
    """Refuse, before allocating, an array or batch that would need more memory than is available.

    Parameters
    ----------
    what : str
        What would be allocated (e.g. ``"the period's weather inputs (100 x 3504000 x 16)"``).
    n_bytes : float
        Bytes it would need.
    limit_bytes : float, optional
        The allowance; default: the machine's available memory (``/proc/meminfo``'s MemAvailable,
        else total physical memory).

    Raises
    ------
    MemoryError
        If ``n_bytes`` exceeds the allowance; the message gives both sizes.
    """
    if limit_bytes is None:
        limit_bytes = available_memory()
    if n_bytes > limit_bytes:
        raise MemoryError(f"{what} would need {n_bytes / 2**30:.1f} GiB, more than the {limit_bytes / 2**30:.1f} GiB "
                          "available; use a shorter period or fewer buildings per call")


def available_memory() -> float:
    """Bytes of memory available to a new allocation (MemAvailable on Linux, else physical memory)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    import os

    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")
