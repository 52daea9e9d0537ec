"""Occupancy profiles: a household's internal gains and window openings over a year, every 5 min.

An *occupancy frame* holds one row per 5-min interval of the reference year (105,120 rows, indexed
by the interval's start, like a weather frame on its 15-min grid) with two columns:

- ``Q_int`` [W]: the household's internal heat gain (appliances, lighting and the occupants' own
  heat), held over the interval;
- ``window`` [-]: the fraction of the interval a window is open for airing, in [0, 1] (BuilDa's
  profiles are 0 or 1).

This is the resolution of BuilDa's household profiles (``resources/internalGainProfiles`` and
``resources/hygienicalWindowOpeningProfiles`` of a BuilDa clone, 5-min tables in minutes of the
year), which :func:`read_builda_household` reads. The reference FMU holds each table row until the
next one (piecewise constant), and so does the simulator (:mod:`vexcite.sim.occupancy`).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.occupants.tables import read_modelica_table
from vexcite.weather.frames import REFERENCE_YEAR, SECONDS_PER_YEAR, check_timestamps

__all__ = ["PROFILE_STEP_S", "PROFILE_STEPS_PER_YEAR", "OCCUPANCY_COLUMNS", "GAIN_MAX_W", "profile_index",
           "check_occupancy_frame", "empty_household", "read_builda_household", "builda_households",
           "GAINS_DIR", "WINDOWS_DIR"]

#: The profiles' step, 5 min [s].
PROFILE_STEP_S = 300
#: Rows of an occupancy frame (one year of 5-min intervals).
PROFILE_STEPS_PER_YEAR = SECONDS_PER_YEAR // PROFILE_STEP_S
#: Columns of an occupancy frame: internal gain [W] and the window-open fraction [-].
OCCUPANCY_COLUMNS = ("Q_int", "window")
#: Largest internal gain an occupancy frame may hold [W]: a household's peak (an oven, a kettle and
#: a shower heater at once) is about 10 kW; this only refuses nonsense such as a profile in mW.
GAIN_MAX_W = 50_000.0
#: BuilDa's folders of the two profile tables (inside a BuilDa clone)
GAINS_DIR = "resources/internalGainProfiles"
WINDOWS_DIR = "resources/hygienicalWindowOpeningProfiles"
_GAIN_SUFFIX = "_power_with_human_heat.txt"
_WINDOW_SUFFIX = "_window_opening.txt"


def profile_index(year: int = REFERENCE_YEAR) -> pd.DatetimeIndex:
    """The 5-min interval starts of a (non-leap) year: 105,120 timestamps from 1 Jan 00:00."""
    return _profile_index(int(year))


@functools.lru_cache(maxsize=4)
def _profile_index(year: int) -> pd.DatetimeIndex:
    start = pd.Timestamp(year=year, month=1, day=1)
    if start.is_leap_year:
        raise ValueError(f"year must be a non-leap year, got {year}")
    return pd.date_range(start, periods=PROFILE_STEPS_PER_YEAR, freq=f"{PROFILE_STEP_S}s")


def check_occupancy_frame(frame, name: str = "occupants") -> None:
    """Raise unless ``frame`` is an occupancy frame the simulator can use.

    Parameters
    ----------
    frame : object
        The frame to check: a DataFrame of :data:`PROFILE_STEPS_PER_YEAR` rows indexed by
        :func:`profile_index` of its year, with the columns :data:`OCCUPANCY_COLUMNS`, ``Q_int``
        finite in [0, :data:`GAIN_MAX_W`] W and ``window`` finite in [0, 1].
    name : str
        How the messages name it.

    Raises
    ------
    TypeError
        If ``frame`` is not a DataFrame.
    ValueError
        If a column is missing, the length or the index is not a year of 5-min rows, or a value is
        not finite or out of range (the message names the column, the first bad row and its value).
    """
    if not isinstance(frame, pd.DataFrame):
        raise TypeError(f"{name} must be an occupancy frame (pandas DataFrame), got {type(frame).__name__}")
    missing = [c for c in OCCUPANCY_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"{name} lacks the columns {missing}; an occupancy frame has {list(OCCUPANCY_COLUMNS)}")
    if len(frame) != PROFILE_STEPS_PER_YEAR:
        raise ValueError(f"{name} must hold one year of 5-min rows ({PROFILE_STEPS_PER_YEAR}), got {len(frame)}")
    idx = check_timestamps(f"{name}.index", frame.index)
    year = int(idx[0].year)
    if pd.Timestamp(year=year, month=1, day=1).is_leap_year or not idx.equals(profile_index(year)):
        raise ValueError(f"{name} must be indexed by the 5-min interval starts of one non-leap year "
                         f"(vexcite.occupants.profile_index), from 1 Jan 00:00 in order")
    for col, lo, hi, unit in (("Q_int", 0.0, GAIN_MAX_W, "W"), ("window", 0.0, 1.0, "-")):
        v = frame[col].to_numpy()
        if v.dtype.kind not in "fiu":
            raise TypeError(f"{name}[{col!r}] must be numeric, got dtype {v.dtype}")
        bad = ~(np.isfinite(v) & (v >= lo) & (v <= hi))
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"{name}[{col!r}] must be finite and in [{lo:g}, {hi:g}] {unit}; row {i} "
                             f"({frame.index[i]}) holds {v[i]!r}")


def empty_household(year: int = REFERENCE_YEAR) -> pd.DataFrame:
    """The occupancy frame of an empty house with closed windows (the paper's setting)."""
    idx = profile_index(year)
    df = pd.DataFrame({"Q_int": np.zeros(len(idx)), "window": np.zeros(len(idx))}, index=idx)
    df.attrs["household"] = "empty"
    return df


def _on_profile_grid(data: np.ndarray, path: Path, what: str) -> np.ndarray:
    """A table in minutes of the year onto the 5-min grid (each row held until the next)."""
    t_min = data[:, 0]
    if np.any(np.diff(t_min) <= 0):
        raise ValueError(f"{path}: the time column (minutes of the year) must increase")
    starts = np.arange(PROFILE_STEPS_PER_YEAR) * (PROFILE_STEP_S / 60.0)
    if t_min[0] > 0 or t_min[-1] < starts[-1]:
        raise ValueError(f"{path}: the {what} table must cover the year in minutes (0 to {starts[-1]:g}); it spans "
                         f"{t_min[0]:g} to {t_min[-1]:g}")
    rows = np.searchsorted(t_min, starts, side="right") - 1
    return data[rows, 1]


def read_builda_household(household: str, folder=None) -> pd.DataFrame:
    """One of BuilDa's households as an occupancy frame.

    Parameters
    ----------
    household : str
        The household's name as in BuilDa's file names, e.g. ``"CHR27_Family_both_at_work_2_children"``
        (:func:`builda_households` lists those of the folder).
    folder : path, optional
        A BuilDa clone (default: the folder named by ``VEXCITE_BUILDA``, see :mod:`vexcite.builda`).

    Returns
    -------
    DataFrame
        The occupancy frame (``Q_int`` [W] from ``<household>_power_with_human_heat.txt``, ``window``
        from ``<household>_window_opening.txt``); ``attrs["household"]`` is the name.
    """
    from vexcite.builda import builda_folder

    root = Path(folder) if folder is not None else builda_folder(required=True)
    known = builda_households(root)
    if household not in known:
        raise ValueError(f"household must be one of BuilDa's households in {root} ({known}), got {household!r}")
    gains_file = root / GAINS_DIR / f"{household}{_GAIN_SUFFIX}"
    window_file = root / WINDOWS_DIR / f"{household}{_WINDOW_SUFFIX}"
    _, gains = read_modelica_table(gains_file)
    _, window = read_modelica_table(window_file)
    df = pd.DataFrame({"Q_int": _on_profile_grid(gains, gains_file, "internal-gain"),
                       "window": _on_profile_grid(window, window_file, "window-opening")}, index=profile_index())
    df.attrs["household"] = household
    check_occupancy_frame(df, f"household {household!r}")
    return df


def builda_households(folder=None) -> list[str]:
    """The households of a BuilDa folder that have both profile tables."""
    from vexcite.builda import builda_folder

    root = Path(folder) if folder is not None else builda_folder(required=True)
    gains = {p.name[:-len(_GAIN_SUFFIX)] for p in (root / GAINS_DIR).glob(f"*{_GAIN_SUFFIX}")}
    windows = {p.name[:-len(_WINDOW_SUFFIX)] for p in (root / WINDOWS_DIR).glob(f"*{_WINDOW_SUFFIX}")}
    return sorted(gains & windows)
