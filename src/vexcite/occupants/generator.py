"""A seeded generator of household profiles (internal gains, window openings), like the weather's.

A generated household of a given type is an occupancy frame (:mod:`vexcite.occupants.profiles`)
drawn from that type's figures (``vexcite/data/households``: the hourly mean gains on workdays and at
weekends, the night base load and the openings per day of BuilDa's household of that type) and the
variability below, measured on the same three households:

- the gain is ``m(day type, hour) x exp(d + e - c)``: ``m`` the type's hourly mean, ``d`` a day's
  level (AR(1) from day to day, sd :data:`DAY_SD`, correlation :data:`DAY_RHO`), ``e`` the 5-min
  fluctuation around it (AR(1), sd :data:`RESIDUAL_SD`, correlation :data:`RESIDUAL_RHO` from one
  5-min row to the next), and ``c`` the correction that keeps the mean at ``m``. BuilDa's
  households show a day-level sd of 0.31-0.33 (with their holidays; about 0.2 without) and a 5-min
  sd of 0.62-0.65 with a lag-one correlation of 0.81-0.89 in the logarithm;
- one holiday of :data:`AWAY_DAYS` days between March and October (BuilDa's households are away
  10-35 days, in spring or autumn), at the type's night base load with the windows closed;
- window openings as a Poisson process at the type's rate (about 1.1 a day), starting at any 5-min
  row with equal chance (BuilDa's openings are spread evenly over the day), each lasting 5 to 30 min
  with equal chance (as BuilDa's do; mean 17.5 min).

The same type, seed and year give the same frame on every machine (NumPy's PCG64).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pandas as pd

from vexcite.checks import integer
from vexcite.occupants.profiles import GAIN_MAX_W, PROFILE_STEP_S, check_occupancy_frame, profile_index
from vexcite.weather.frames import REFERENCE_YEAR

__all__ = ["HOUSEHOLD_TYPES", "HouseholdType", "household_type", "generate_household", "DAY_SD", "DAY_RHO",
           "RESIDUAL_SD", "RESIDUAL_RHO", "AWAY_DAYS", "OPENING_MINUTES"]

#: sd and day-to-day correlation of a day's log level
DAY_SD, DAY_RHO = 0.2, 0.3
#: sd and 5-min lag-one correlation of the log fluctuation within a day
RESIDUAL_SD, RESIDUAL_RHO = 0.64, 0.87
#: length of the yearly holiday [days]
AWAY_DAYS = 14
#: lengths an opening can have, equally likely [min]
OPENING_MINUTES = (5, 10, 15, 20, 25, 30)
_ROWS_PER_DAY = 86400 // PROFILE_STEP_S


@dataclass(frozen=True)
class HouseholdType:
    """The figures of one household type (see the module docstring)."""

    #: the type's name, e.g. "family_two_children"
    name: str
    #: the BuilDa household the figures describe
    builda_household: str
    #: mean gain of each hour of the day on workdays and at weekends [W], 24 values each
    workday_W: tuple[float, ...]
    weekend_W: tuple[float, ...]
    #: night base load, the level while away [W]
    base_W: float
    #: window openings per day
    openings_per_day: float


@functools.lru_cache(maxsize=1)
def _types() -> dict[str, HouseholdType]:
    root = resources.files("vexcite") / "data" / "households"
    hourly = pd.read_csv(root / "hourly_gains.csv")
    types = pd.read_csv(root / "types.csv").set_index("type")
    out = {}
    for name, row in types.iterrows():
        h = hourly[hourly["type"] == name].sort_values("hour")
        out[name] = HouseholdType(name, row.builda_household, tuple(h.workday_W), tuple(h.weekend_W),
                                  float(row.base_W), float(row.openings_per_day))
    return out


#: the household types the generator knows
HOUSEHOLD_TYPES = ("couple_at_work", "family_two_children", "students_flatshare")


def household_type(name: str, parameter: str = "name") -> HouseholdType:
    """The figures of household type ``name`` (one of :data:`HOUSEHOLD_TYPES`); ``parameter`` is how
    an error names the argument."""
    types = _types()
    if name not in types:
        raise ValueError(f"{parameter} must be a household type, one of {sorted(types)}, got {name!r}")
    return types[name]


def _ar1(rng: np.random.Generator, n: int, sd: float, rho: float) -> np.ndarray:
    """A stationary AR(1) series of length n with marginal sd ``sd`` and lag-one correlation ``rho``."""
    from scipy.signal import lfilter

    eps = rng.standard_normal(n) * sd * np.sqrt(1.0 - rho * rho)
    eps[0] = rng.standard_normal() * sd
    return lfilter([1.0], [1.0, -rho], eps)


def generate_household(kind: str, seed: int = 0, year: int = REFERENCE_YEAR) -> pd.DataFrame:
    """A year of a generated household of type ``kind`` as an occupancy frame.

    Parameters
    ----------
    kind : str
        One of :data:`HOUSEHOLD_TYPES`.
    seed : int
        Seed of the draw (>= 0).
    year : int
        The (non-leap) calendar year of the index; weekends follow its calendar.

    Returns
    -------
    DataFrame
        105,120 rows of ``Q_int`` [W] and ``window`` [-] (0 or 1); ``attrs``: ``household`` (the
        type), ``seed``, ``away`` (the holiday's first day, ``YYYY-MM-DD``).
    """
    t = household_type(kind, "kind")
    seed = integer("seed", seed, lo=0)
    year = integer("year", year, lo=1900, hi=2200)
    idx = profile_index(year)
    rng = np.random.default_rng([seed, HOUSEHOLD_TYPES.index(kind), 20261216])
    n_days = len(idx) // _ROWS_PER_DAY
    weekend = (idx.day_of_week >= 5)
    hour = idx.hour
    m = np.where(weekend, np.asarray(t.weekend_W)[hour], np.asarray(t.workday_W)[hour])
    d = np.repeat(_ar1(rng, n_days, DAY_SD, DAY_RHO), _ROWS_PER_DAY)
    e = _ar1(rng, len(idx), RESIDUAL_SD, RESIDUAL_RHO)
    gains = m * np.exp(d + e - 0.5 * (DAY_SD ** 2 + RESIDUAL_SD ** 2))
    # the holiday: a start day between 1 March and the last day that ends it by 31 October
    first = pd.Timestamp(year=year, month=3, day=1).day_of_year - 1
    last = pd.Timestamp(year=year, month=10, day=31).day_of_year - AWAY_DAYS
    away0 = int(rng.integers(first, last + 1))
    away = np.zeros(len(idx), bool)
    away[away0 * _ROWS_PER_DAY:(away0 + AWAY_DAYS) * _ROWS_PER_DAY] = True
    gains[away] = t.base_W
    window = np.zeros(len(idx))
    n_open = rng.poisson(t.openings_per_day * n_days)
    starts = rng.integers(0, len(idx), size=n_open)
    lengths = rng.choice(np.asarray(OPENING_MINUTES) * 60 // PROFILE_STEP_S, size=n_open)
    for s, L in zip(starts, lengths):
        window[s:s + L] = 1.0
    window[away] = 0.0
    df = pd.DataFrame({"Q_int": np.minimum(gains, GAIN_MAX_W), "window": window}, index=idx)
    df.attrs.update(household=kind, seed=seed, away=str((idx[0] + pd.Timedelta(days=away0)).date()))
    check_occupancy_frame(df, f"generated household {kind!r}")
    return df
