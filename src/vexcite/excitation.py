"""Excitation schemes for the source data (paper §2.3.1).

See the book's Methods page, *Excitation signals*, for the choices the paper leaves open.

Every generator is a pure function of (length, rng) and returns the heating signal u in [0, 1]:

1. **standard operation** — not an open-loop signal but BuilDa's P controller on a random
   schedule: :func:`standard_schedules` draws the schedules (a re-export of
   :func:`vexcite.control.draw_standard_schedules`);
2. **PRBS** — :func:`prbs`: two maximum-length LFSR sequences (short n=6, lambda=20 min; long n=5,
   lambda=210 min, after Bacher & Madsen 2011) combined to a binary signal, defined in continuous
   time (bit j holds on [j lambda, (j+1) lambda)) and sampled on the 90 s sub-step grid;
3. **ramp** — :func:`ramp`: alternating holds at 0 and 1 (1-8 steps) and linear transitions
   (2-16 steps), one value per 15-min step;
4. **random walk** — :func:`random_walk`: increments N(0, 0.01^2), clipped to [0, 1], reset to a
   fresh U[0, 1] draw every 4-96 steps, one value per 15-min step.
"""

from __future__ import annotations

import numpy as np

from vexcite.checks import integer, real_number
from vexcite.control import StandardSchedule, draw_standard_schedules

__all__ = ["SCHEMES", "lfsr", "prbs", "ramp", "random_walk", "standard_schedules",
           "check_scheme", "COMBINERS"]

#: The four schemes in the paper's order.
SCHEMES = ("standard", "prbs", "ramp", "random_walk")

#: maximal-length feedback taps (Fibonacci LFSR, polynomial exponents)
_TAPS = {2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
         9: (9, 5), 10: (10, 7), 11: (11, 9)}

#: How the two PRBS are combined into one binary signal. ``xor`` (default) switches whenever
#: either sequence switches, so both time scales are present; ``or``/``and`` bias the duty cycle.
COMBINERS = {
    "xor": np.logical_xor,
    "or": np.logical_or,
    "and": np.logical_and,
}


def check_scheme(scheme: str) -> str:
    """``scheme`` itself if it names one of :data:`SCHEMES`, else ``ValueError`` listing them.

    Parameters
    ----------
    scheme : str
        ``"standard"``, ``"prbs"``, ``"ramp"`` or ``"random_walk"``.

    Returns
    -------
    str
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {list(SCHEMES)}, got {scheme!r}")
    return scheme


def _check_rng(rng) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def _check_len(n, name="length") -> int:
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{name} must be a positive integer, got {n!r}")
    return int(n)


def _int_range(name: str, pair, lo: int = 1) -> tuple[int, int]:
    """``pair`` as ``(a, b)``, integers with ``lo <= a <= b`` (an inclusive range of durations)."""
    if not isinstance(pair, (tuple, list)) or len(pair) != 2:
        raise ValueError(f"{name} must be a pair (min, max) of integers, got {pair!r}")
    a, b = (integer(f"{name}[{i}]", v, lo=lo) for i, v in enumerate(pair))
    if a > b:
        raise ValueError(f"{name} must satisfy min <= max, got {pair!r}")
    return a, b


def standard_schedules(n: int, rng: np.random.Generator) -> StandardSchedule:
    """Schedules of standard operation for ``n`` buildings (paper §2.3.1).

    Parameters
    ----------
    n : int
        Number of buildings, >= 1.
    rng : numpy.random.Generator
        Draws the schedules.

    Returns
    -------
    vexcite.control.StandardSchedule
        Day set point [degC] uniform on {20.0, 20.5, ..., 24.0}; with probability 0.7 a night
        setback [K] uniform on {0.5, 1.0, ..., 4.0} from 22:00 to 06:00, else 0
        (:func:`vexcite.control.draw_standard_schedules`). BuilDa's P controller
        (:class:`vexcite.control.PLaw`) tracks it every 90 s.
    """
    return draw_standard_schedules(n, rng)


def lfsr(n: int, length: int, state: int = 1) -> np.ndarray:
    """Bits of a maximum-length Fibonacci LFSR of order ``n`` (period ``2**n - 1``).

    Parameters
    ----------
    n : int
        Register length, 2-11 (feedback taps of a maximal-length sequence for each).
    length : int
        Number of bits to return, >= 1.
    state : int
        Initial register content, a nonzero ``n``-bit integer in [1, 2**n - 1] (default 1); it sets
        the sequence's phase.

    Returns
    -------
    numpy.ndarray of int8, shape (length,)
        The bits (0 or 1), periodic with period ``2**n - 1``.
    """
    if n not in _TAPS:
        raise ValueError(f"LFSR order n must be one of {sorted(_TAPS)}, got {n!r}")
    length = _check_len(length)
    reg = integer("state", state, lo=1, hi=2**n - 1)  # a nonzero n-bit register
    taps = _TAPS[n]
    out = np.empty(length, dtype=np.int8)
    for i in range(length):
        out[i] = reg & 1
        fb = 0
        for t in taps:
            fb ^= (reg >> (n - t)) & 1
        reg = (reg >> 1) | (fb << (n - 1))
    return out


def prbs(n_substeps: int, rng: np.random.Generator, *, dt: float = 90.0, t0: float = 0.0,
         short: tuple[int, float] = (6, 1200.0), long: tuple[int, float] = (5, 12600.0),
         combiner: str = "xor") -> np.ndarray:
    """Two-scale PRBS sampled at ``t0 + i dt`` (i < n_substeps), values in {0, 1}.

    Each sequence is defined in continuous time: bit ``m`` holds on ``[m lambda, (m+1) lambda)``
    from the PRBS origin, so transitions fall on multiples of lambda and a 15-min interval mean of
    the sampled signal may lie between 0 and 1.

    Parameters
    ----------
    n_substeps : int
        Number of sub-step samples.
    rng : numpy.random.Generator
        Draws the two LFSRs' nonzero initial states (their phases).
    dt : float
        Sampling step [s] (90, BuilDa's controller step).
    t0 : float
        Time of the first sample [s] relative to the PRBS origin.
    short, long : (order n, bit duration lambda [s])
        Default n=6, lambda=20 min and n=5, lambda=210 min (Bacher & Madsen 2011).
    combiner : {"xor", "or", "and"}
        How the two binary sequences are combined (default ``xor``, see :data:`COMBINERS`).

    Returns
    -------
    numpy.ndarray of float, shape (n_substeps,)
        The heating signal u [-], 0.0 or 1.0 at each sample.
    """
    _check_rng(rng)
    n_substeps = _check_len(n_substeps, "n_substeps")
    if combiner not in COMBINERS:
        raise ValueError(f"combiner must be one of {sorted(COMBINERS)}, got {combiner!r}")
    dt = real_number("dt", dt, lo=0.0, lo_open=True)
    t0 = real_number("t0", t0)
    scales = []
    for name, pair in (("short", short), ("long", long)):
        if not isinstance(pair, (tuple, list)) or len(pair) != 2:
            raise ValueError(f"{name} must be a pair (LFSR order, bit duration [s]), got {pair!r}")
        scales.append((integer(f"{name}[0] (LFSR order)", pair[0], lo=1),
                       real_number(f"{name}[1] (bit duration lambda [s])", pair[1], lo=0.0, lo_open=True)))
    t = t0 + dt * np.arange(n_substeps)
    bits = []
    for order, lam in scales:
        idx = np.floor(t / lam + 1e-9).astype(np.int64)
        period = 2**order - 1
        seq = lfsr(order, period, state=int(rng.integers(1, 2**order)))
        bits.append(seq[np.mod(idx, period)].astype(bool))
    return COMBINERS[combiner](bits[0], bits[1]).astype(float)


def ramp(n_steps: int, rng: np.random.Generator, *, hold: tuple[int, int] = (1, 8),
         transition: tuple[int, int] = (2, 16)) -> np.ndarray:
    """Ramp excitation, one value per 15-min step (paper §2.3.1).

    Starts with a hold at 0 or 1 (drawn); then alternates transitions to the other extreme and
    holds. A hold lasts a uniform draw from ``hold`` steps (inclusive); a transition over D steps
    (D uniform in ``transition``) takes the values ``a + (b - a)(i + 0.5)/D``, i = 0..D-1, so its
    slope is 1/D per step.

    Parameters
    ----------
    n_steps : int
        Number of 15-min steps, >= 1.
    rng : numpy.random.Generator
        Draws the first level and the durations.
    hold : (int, int)
        Inclusive range of a hold's duration [15-min steps], integers >= 1 (paper: 1-8).
    transition : (int, int)
        Inclusive range of a transition's duration [15-min steps], integers >= 1 (paper: 2-16).

    Returns
    -------
    numpy.ndarray of float, shape (n_steps,)
        The heating signal u [-] in [0, 1], held over each 15-min step.
    """
    _check_rng(rng)
    n_steps = _check_len(n_steps, "n_steps")
    hold, transition = _int_range("hold", hold), _int_range("transition", transition)
    out = np.empty(n_steps)
    level = float(rng.integers(0, 2))
    k = 0
    while k < n_steps:
        h = int(rng.integers(hold[0], hold[1] + 1))
        out[k:k + h] = level
        k += h
        if k >= n_steps:
            break
        d = int(rng.integers(transition[0], transition[1] + 1))
        target = 1.0 - level
        vals = level + (target - level) * (np.arange(d) + 0.5) / d
        out[k:k + d] = vals[: max(0, min(d, n_steps - k))]
        k += d
        level = target
    return out


def random_walk(n_steps: int, rng: np.random.Generator, *, sigma: float = 0.01,
                reset: tuple[int, int] = (4, 96)) -> np.ndarray:
    """Random-walk excitation, one value per 15-min step (paper §2.3.1).

    Starts at U[0, 1]; each step adds N(0, sigma^2) and clips to [0, 1]; after a duration drawn
    uniformly from ``reset`` steps (inclusive) it restarts from a fresh U[0, 1] draw.

    Parameters
    ----------
    n_steps : int
        Number of 15-min steps, >= 1.
    rng : numpy.random.Generator
        Draws the starting values, increments and segment durations.
    sigma : float
        Standard deviation of an increment [-], >= 0 (paper: 0.01).
    reset : (int, int)
        Inclusive range of a segment's duration before the restart [15-min steps], integers >= 1
        (paper: 4-96).

    Returns
    -------
    numpy.ndarray of float, shape (n_steps,)
        The heating signal u [-] in [0, 1], held over each 15-min step.
    """
    _check_rng(rng)
    n_steps = _check_len(n_steps, "n_steps")
    sigma = real_number("sigma", sigma, lo=0.0)
    reset = _int_range("reset", reset)
    out = np.empty(n_steps)
    k = 0
    while k < n_steps:
        seg = int(rng.integers(reset[0], reset[1] + 1))
        m = min(seg, n_steps - k)
        x = rng.uniform()
        steps = rng.normal(0.0, sigma, size=m)
        for i in range(m):
            if i:
                x = min(1.0, max(0.0, x + steps[i]))
            out[k + i] = x
        k += m
    return out
