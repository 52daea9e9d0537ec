"""The 15-min grid of a weather year: calendar, weather-frame slicing, values within an interval.

A *weather frame* holds one row per 15-min interval of the reference year (:data:`REFERENCE_YEAR`,
non-leap, local standard time, no DST), indexed by the interval's start time, with the interval
means of :data:`WEATHER_COLUMNS`. This module knows the grid (:data:`STEP_S`, the project's one
spelling of the 15-min step), maps timestamps onto rows of the repeating year, and recovers the
values of a column *within* each interval from the interval means: the reference reader's hourly
spline is one cubic per hour, so the four interval means of an hour determine it exactly
(:func:`interval_nodes`, :func:`interval_slopes`). See the book's Methods page, *Time and units*
and *Weather*.
"""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd

__all__ = [
    "REFERENCE_YEAR",
    "SECONDS_PER_YEAR",
    "STEP_S",
    "STEPS_PER_YEAR",
    "WEATHER_COLUMNS",
    "DAYS_IN_MONTH",
    "MONTH_START_DAY",
    "MONTH_OF_DAY",
    "NODE_TAU",
    "NODE_WEIGHTS",
    "NODE_SLOPE_WEIGHTS",
    "year_index",
    "year_positions",
    "slice_weather",
    "check_full_year",
    "check_weather_frame",
    "check_period",
    "check_timestamp",
    "check_timestamps",
    "T_OUT_RANGE",
    "IRRADIANCE_MAX",
    "interval_nodes",
    "interval_slopes",
]

#: Calendar year of the weather frames' timestamps (non-leap).
REFERENCE_YEAR = 2025
#: Length of the (non-leap) weather year [s].
SECONDS_PER_YEAR = 365 * 86400
#: The simulation and weather step, 15 min [s]: the one spelling of it in the project.
STEP_S = 900
#: Number of 15-min rows of a weather year (35040).
STEPS_PER_YEAR = SECONDS_PER_YEAR // STEP_S
#: Columns of a weather frame, in order: dry-bulb ``T_out`` [degC], direct normal ``Q_dir``,
#: diffuse horizontal ``Q_dif`` and global horizontal ``Q_glo`` irradiance [W/m2].
WEATHER_COLUMNS = ("T_out", "Q_dir", "Q_dif", "Q_glo")

#: Dry-bulb temperatures a weather source may hold [degC] (EnergyPlus's limits for EPW files).
T_OUT_RANGE = (-70.0, 70.0)
#: Largest irradiance a weather source may hold [W/m2]: above the solar constant at perihelion
#: (about 1413 W/m2), so only nonsense is refused.
IRRADIANCE_MAX = 1500.0

#: Location figures a weather frame carries in ``attrs``, and their ranges (deg, deg, h).
_LOCATION_RANGES = {"lat": (-90.0, 90.0), "lon": (-180.0, 180.0), "utc_offset": (-12.0, 14.0)}

#: Days of each month of the non-leap year (12,).
DAYS_IN_MONTH = np.array([31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31])
#: Day of year (0-based) on which each month starts (12,).
MONTH_START_DAY = np.concatenate([[0], np.cumsum(DAYS_IN_MONTH[:-1])])
#: Month (0-based) of each day of the year (365,).
MONTH_OF_DAY = np.repeat(np.arange(12), DAYS_IN_MONTH)

#: Nodes within an interval: the 5-point Gauss-Legendre rule on ``tau`` in [-1, 1] (``tau`` from
#: -1 at the interval's start to +1 at its end). The irradiance chain and the interval slopes are
#: evaluated there.
NODE_TAU = np.polynomial.legendre.leggauss(5)[0]
#: Weights of :data:`NODE_TAU` for the interval mean (summing to 1).
NODE_WEIGHTS = np.polynomial.legendre.leggauss(5)[1] / 2.0
#: Node weights of the first Legendre coefficient over an interval, ``3/2 int f tau dtau``.
NODE_SLOPE_WEIGHTS = 3.0 * NODE_TAU * NODE_WEIGHTS


def year_index(year: int = REFERENCE_YEAR) -> pd.DatetimeIndex:
    """The 15-min interval starts of a (non-leap) weather year.

    Parameters
    ----------
    year : int, default :data:`REFERENCE_YEAR`
        Calendar year; must not be a leap year.

    Returns
    -------
    pandas.DatetimeIndex
        :data:`STEPS_PER_YEAR` (35040) timestamps, 1 Jan 00:00 to 31 Dec 23:45, every 15 min.

    Raises
    ------
    ValueError
        If ``year`` is a leap year.
    """
    return _year_index(int(year))


@functools.lru_cache(maxsize=16)
def _year_index(year: int) -> pd.DatetimeIndex:  # immutable, so one object per year serves every caller
    start = pd.Timestamp(year=year, month=1, day=1)
    if start.is_leap_year:
        raise ValueError(f"year must be a non-leap year, got {year}")
    return pd.date_range(start, periods=STEPS_PER_YEAR, freq="15min")


def year_positions(times) -> np.ndarray:
    """Row of a 15-min weather year for each timestamp (by month, day and time of day).

    The weather year repeats yearly, so any calendar year maps onto it.

    Parameters
    ----------
    times : array-like of timestamps
        Local standard time.

    Returns
    -------
    numpy.ndarray of int64
        Row index in ``[0, STEPS_PER_YEAR)`` of the 15-min interval holding each timestamp.

    Raises
    ------
    ValueError
        If a timestamp falls on 29 February, which has no row.
    """
    idx = check_timestamps("times", times)
    if np.any((idx.month == 2) & (idx.day == 29)):
        raise ValueError("the reference calendar is non-leap: 29 February has no weather row")
    doy = MONTH_START_DAY[idx.month.to_numpy() - 1] + idx.day.to_numpy() - 1
    sec = doy * 86400 + idx.hour.to_numpy() * 3600 + idx.minute.to_numpy() * 60 + idx.second.to_numpy()
    return (sec // STEP_S).astype(np.int64)


def check_full_year(weather: pd.DataFrame) -> None:
    """Raise ``ValueError`` unless ``weather`` holds one year of 15-min rows (:data:`STEPS_PER_YEAR`)."""
    if len(weather) != STEPS_PER_YEAR:
        raise ValueError(f"weather must hold one year of 15-min rows ({STEPS_PER_YEAR}), got {len(weather)}")


def check_weather_frame(weather, name: str = "weather") -> None:
    """Raise unless ``weather`` is a weather frame the simulator can use.

    A weather frame is a DataFrame of one year of 15-min rows (:data:`STEPS_PER_YEAR`), indexed
    by :func:`year_index` of its year, with the columns :data:`WEATHER_COLUMNS`, all finite,
    dry-bulb within :data:`T_OUT_RANGE` and irradiance within ``[0, IRRADIANCE_MAX]``, and the
    location in ``attrs``: ``lat`` in [-90, 90], ``lon`` in [-180, 180] [deg], ``utc_offset``
    in [-12, 14] [h].

    Parameters
    ----------
    weather : object
        The frame to check.
    name : str, default "weather"
        How the error messages name it (e.g. ``"weather['Berlin']"``).

    Raises
    ------
    TypeError
        If ``weather`` is not a DataFrame.
    ValueError
        If a column is missing, the length is not one year, or a value is not finite or out of range
        (the message names the column, the first offending row and its value).
    """
    if not isinstance(weather, pd.DataFrame):
        raise TypeError(f"{name} must be a weather frame (pandas DataFrame), got {type(weather).__name__}")
    missing = [c for c in WEATHER_COLUMNS if c not in weather.columns]
    if missing:
        raise ValueError(f"{name} lacks the columns {missing}; a weather frame has {list(WEATHER_COLUMNS)}")
    if len(weather) != STEPS_PER_YEAR:
        raise ValueError(f"{name} must hold one year of 15-min rows ({STEPS_PER_YEAR}), got {len(weather)}")
    idx = weather.index
    if not isinstance(idx, pd.DatetimeIndex) or idx.tz is not None or not idx.equals(year_index(idx[0].year)):
        raise ValueError(f"{name} must be indexed by the 15-min interval starts of one non-leap year, 1 Jan 00:00 "
                         "to 31 Dec 23:45 in order (vexcite.weather.year_index); its rows are used by position")
    for key, (lo, hi) in _LOCATION_RANGES.items():
        v = weather.attrs.get(key)
        ok = isinstance(v, (int, float, np.number)) and not isinstance(v, bool) and np.isfinite(v) and lo <= v <= hi
        if not ok:
            raise ValueError(f"{name}.attrs[{key!r}] must be a finite number in [{lo:g}, {hi:g}] (the sun's position "
                             f"depends on it), got {v!r}")
    try:
        if list(weather.columns) == list(WEATHER_COLUMNS):  # the readers' frames: one block, no copies
            values = weather.to_numpy(float)
        else:
            values = np.stack([weather[c].to_numpy(float) for c in WEATHER_COLUMNS], axis=1)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: the columns {list(WEATHER_COLUMNS)} must be numeric, got dtypes "
                        f"{[str(weather[c].dtype) for c in WEATHER_COLUMNS]}") from None
    for j, c in enumerate(WEATHER_COLUMNS):
        v = values[:, j]
        lo, hi = T_OUT_RANGE if c == "T_out" else (0.0, IRRADIANCE_MAX)
        bad = ~(np.isfinite(v) & (v >= lo) & (v <= hi))
        if bad.any():
            i = int(np.argmax(bad))
            unit = "degC" if c == "T_out" else "W/m2"
            raise ValueError(f"{name}[{c!r}] holds {int(bad.sum())} value(s) that are not finite or outside "
                             f"[{lo:g}, {hi:g}] {unit}; the first is {float(v[i])!r} at row {i} ({weather.index[i]})")


def check_timestamps(name: str, times) -> pd.DatetimeIndex:
    """``times`` as a naive DatetimeIndex (local standard time), checked: timestamps, not numbers
    (pandas would read them as nanoseconds), no NaT, no time zone (``ValueError`` naming ``name``)."""
    if isinstance(times, (np.ndarray, list)) and np.asarray(times).dtype.kind in "iufb":
        raise ValueError(f"{name} must be timestamps, not numbers (which would be read as nanoseconds)")
    try:
        idx = pd.DatetimeIndex(times)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be timestamps (local standard time) ({e})") from None
    if idx.tz is not None or idx.hasnans:
        raise ValueError(f"{name} must be naive local standard time (no time zone) without NaT")
    return idx


def check_timestamp(name: str, t, *, on_grid: bool = False) -> pd.Timestamp:
    """``t`` as a naive timestamp (local standard time), checked: not a bare number (pandas would
    read it as nanoseconds), not NaT, no time zone, and with ``on_grid`` on the 15-min grid.

    Raises
    ------
    ValueError
        Naming ``name``, the value and what is allowed.
    """
    if isinstance(t, (bool, int, float, np.number)) or t is None:
        raise ValueError(f"{name} must be a timestamp such as '2025-01-01' (local standard time), got {t!r}")
    try:
        ts = pd.Timestamp(t)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a timestamp (local standard time), got {t!r} ({e})") from None
    if ts is pd.NaT:
        raise ValueError(f"{name} must be a timestamp, got NaT")
    if ts.tzinfo is not None:
        raise ValueError(f"{name} must be naive local standard time (no time zone, no DST), got {ts}")
    if on_grid and ts != ts.floor(f"{STEP_S}s"):
        raise ValueError(f"{name} must lie on the 15-min grid, got {ts}")
    return ts


def check_period(start, end, *, max_steps: int | None = None) -> tuple[pd.Timestamp, pd.Timestamp]:
    """``(start, end)`` as timestamps, checked: naive (local standard time), on the 15-min grid,
    ``end`` after ``start`` and, with ``max_steps``, at most that many 15-min steps apart.

    Parameters
    ----------
    start, end : timestamp-like
        First interval start (inclusive) and end (exclusive), local standard time.
    max_steps : int, optional
        Largest number of 15-min steps allowed.

    Returns
    -------
    tuple of pandas.Timestamp

    Raises
    ------
    ValueError
        If a value is not a timestamp, has a time zone, is off the 15-min grid, the period is empty,
        or longer than ``max_steps``.
    """
    start, end = (check_timestamp(label, t, on_grid=True) for label, t in (("start", start), ("end", end)))
    if end <= start:
        raise ValueError(f"end must be after start, got start={start}, end={end}")
    n = int((end - start) // pd.Timedelta(seconds=STEP_S))
    if max_steps is not None and n > max_steps:
        raise ValueError(f"the period {start} to {end} has {n} 15-min steps, more than the {max_steps} allowed")
    return start, end


def slice_weather(weather: pd.DataFrame, start, end) -> pd.DataFrame:
    """15-min rows of a weather year for the intervals starting in ``[start, end)``.

    The weather year repeats yearly (as in BuilDa), so ``start`` may lie in the previous year, e.g.
    the December warm-up before a January evaluation.

    Parameters
    ----------
    weather : pandas.DataFrame
        Weather frame of one full year (:data:`STEPS_PER_YEAR` rows).
    start, end : timestamp-like
        First interval start (inclusive) and end (exclusive), local standard time.

    Returns
    -------
    pandas.DataFrame
        The rows asked for, indexed by the real timestamps asked for, with ``weather.attrs``.

    Raises
    ------
    ValueError
        If the period is not one :func:`check_period` accepts or ``weather`` is not a full year.
    """
    start, end = check_period(start, end)
    idx = pd.date_range(start, end, freq="15min", inclusive="left")
    check_full_year(weather)
    pos = year_positions(idx)
    out = weather.iloc[pos].copy()
    out.index = idx
    out.attrs = dict(weather.attrs)
    return out


def _node_map() -> np.ndarray:
    """Linear map (20, 4) from the four interval means of an hour's cubic to its 20 node values."""
    q = np.arange(4)
    n = np.arange(4)
    lo, hi = q[:, None] / 4.0, (q[:, None] + 1) / 4.0
    M = 4.0 * (hi ** (n + 1) - lo ** (n + 1)) / (n + 1)  # means of s^n over the quarters
    s = ((q[:, None] + (1.0 + NODE_TAU[None, :]) / 2.0) / 4.0).ravel()  # nodes, (20,)
    return (s[:, None] ** n[None, :]) @ np.linalg.inv(M)


_NODE_MAP = _node_map()


def interval_nodes(means: np.ndarray, phase: int, *, clip: bool) -> np.ndarray:
    """Values at the nodes (:data:`NODE_TAU`) of every 15-min interval, from the interval means.

    The reader's hourly spline is one cubic per hour, whose knots fall on the start of intervals
    ``phase, phase + 4, ...``; the four means of an hour's intervals determine that cubic, so the
    node values are recovered exactly where the reader did not clip.

    Parameters
    ----------
    means : numpy.ndarray
        Interval means of one weather column over a full year (35040,), in the column's unit.
    phase : int
        Interval at which the hourly knots start: 0 for dry-bulb (read at the knot time), 2 for
        radiation (read 30 min later).
    clip : bool
        If true (radiation), negative node values are set to 0 and each interval's nodes rescaled
        to keep its mean, so the node means always equal the frame's interval means.

    Returns
    -------
    numpy.ndarray
        Node values (35040, 5), in the column's unit.
    """
    seg = np.roll(np.asarray(means, float), -phase).reshape(-1, 4)
    nodes = np.roll(np.einsum("hi,ni->hn", seg, _NODE_MAP).reshape(-1, len(NODE_TAU)), phase, axis=0)
    if not clip:
        return nodes
    m = np.asarray(means, float)
    nodes = np.maximum(nodes, 0.0)
    gl = np.einsum("nq,q->n", nodes, NODE_WEIGHTS)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(gl > 0, np.maximum(m, 0.0) / gl, 0.0)
    nodes = nodes * scale[:, None]
    flat = (gl <= 0) & (m > 0)
    nodes[flat] = m[flat, None]
    return nodes


def interval_slopes(weather: pd.DataFrame, column: str, rows=None) -> np.ndarray:
    """Linear part of a weather column within each 15-min interval.

    Within an interval the reference's weather reader gives a piece of its hourly spline. Written
    as ``mean + s tau`` with ``tau`` from -1 at the start of the interval to +1 at its end, ``s`` is
    its first Legendre coefficient, ``s = 3/2 int_{-1}^{1} f(tau) tau dtau``: the least-squares
    straight line through the interval, half its change over the 15 min. It is computed by the
    Gauss-Legendre rule of the nodes from the node values that :func:`interval_nodes` recovers from
    the frame's interval means (exact for the spline, which is cubic within an interval; radiation
    with the reader's clipping at 0).

    Parameters
    ----------
    weather : pandas.DataFrame
        Weather frame of one full year.
    column : str
        One of :data:`WEATHER_COLUMNS`.
    rows : array-like of int, optional
        Rows of the weather year to return (default: all).

    Returns
    -------
    numpy.ndarray
        ``s`` per row (n_rows,), in the column's unit ([degC] or [W/m2]).

    Raises
    ------
    ValueError
        If ``column`` is unknown or ``weather`` is not a full year.
    """
    if column not in WEATHER_COLUMNS:
        raise ValueError(f"column must be one of {WEATHER_COLUMNS}, got {column!r}")
    check_full_year(weather)
    temp = column == "T_out"
    nodes = interval_nodes(weather[column].to_numpy(float), 0 if temp else 2, clip=not temp)
    if rows is not None:
        nodes = nodes[np.asarray(rows, np.int64)]
    return np.einsum("nq,q->n", nodes, NODE_SLOPE_WEIGHTS)
