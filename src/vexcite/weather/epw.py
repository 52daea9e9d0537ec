"""EnergyPlus EPW weather files: read (by the file's own calendar, missing values filled or refused)
and write.

An EPW file has 8 header lines (the first is ``LOCATION``) and one row per hour; its fields 2-4
give month, day and hour (1-24, the hour *ending* at that time), field 7 dry-bulb [degC], fields
14-16 global horizontal, direct normal and diffuse horizontal radiation [Wh/m2 over the hour]
(EnergyPlus, *Auxiliary Programs*, "Weather Data Format"). The reader places every row by its own
month, day and hour, never by its position:

- **leap years**: a file with 29 February (8784 rows, as many real files of leap years are) has
  that day dropped, since the weather year of the project is non-leap (its frames repeat yearly);
  the frame says so in ``attrs["dropped_days"]``;
- **missing values**: EPW's documented codes (dry-bulb 99.9, radiation 9999) and values outside
  the physical range are missing; gaps of up to :data:`MAX_FILLED_GAP_H` consecutive hours are
  filled by linear interpolation in time (across the year's end, as the year repeats), with a
  :class:`WeatherFileWarning` and ``attrs["filled_hours"]``; a longer gap is refused
  (:class:`~vexcite.weather.io.WeatherFileError`), since no interpolation recovers a day of
  weather;
- **sub-hourly files** (more than one record per hour in ``DATA PERIODS``) are refused.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.io import atomic_write_text
from vexcite.weather.cities import city_info
from vexcite.weather.frames import (IRRADIANCE_MAX, MONTH_OF_DAY, MONTH_START_DAY, REFERENCE_YEAR, T_OUT_RANGE)
from vexcite.weather.io import WeatherFileError, check_hourly_table, location_kwargs, weather_from_hourly

__all__ = ["WeatherFileWarning", "MAX_FILLED_GAP_H", "MISSING_CODES", "read_epw", "write_epw"]


class WeatherFileWarning(UserWarning):
    """A weather file was read with a repair (short gaps of missing values filled)."""


#: Longest run of missing hours (per field) that the EPW reader fills by interpolation [h].
MAX_FILLED_GAP_H = 6
#: EPW's missing-value codes of the fields read, by name: (0-based field index, code).
MISSING_CODES = {"T_out": (6, 99.9), "Q_glo": (13, 9999.0), "Q_dir": (14, 9999.0), "Q_dif": (15, 9999.0)}
_RANGES = {"T_out": T_OUT_RANGE, "Q_glo": (0.0, IRRADIANCE_MAX), "Q_dir": (0.0, IRRADIANCE_MAX),
           "Q_dif": (0.0, IRRADIANCE_MAX)}
_MONTH, _DAY, _HOUR = 1, 2, 3  # 0-based field indices


def _expected_calendar() -> np.ndarray:
    """(8760, 3) month, day, hour (1-based, hour 1-24) of the rows of a non-leap year."""
    days = np.repeat(np.arange(365), 24)
    month = MONTH_OF_DAY[days] + 1
    return np.stack([month, days - MONTH_START_DAY[month - 1] + 1, np.tile(np.arange(1, 25), 365)], axis=1)


def _records_per_hour(lines: list[str], name: str) -> None:
    for ln in lines[1:8]:
        f = [x.strip() for x in ln.split(",")]
        if f[0].upper() == "DATA PERIODS" and len(f) > 2:
            try:
                per_hour = int(f[2])
            except ValueError:
                raise WeatherFileError(f"{name}: malformed DATA PERIODS line {ln!r}") from None
            if per_hour != 1:
                raise WeatherFileError(f"{name}: {per_hour} records per hour (DATA PERIODS); only hourly EPW "
                                       "files (1 record per hour) can be read")


def _parse_rows(rows: list[str], name: str) -> tuple[np.ndarray, np.ndarray]:
    """Calendar (n, 3) and the four fields read (n, 4), from the data rows."""
    cols = [_MONTH, _DAY, _HOUR] + [i for i, _ in MISSING_CODES.values()]
    out = np.empty((len(rows), len(cols)))
    for r, row in enumerate(rows):
        f = row.split(",")
        try:
            out[r] = [float(f[i]) for i in cols]
        except (ValueError, IndexError):
            raise WeatherFileError(f"{name}: malformed EPW data row {r + 1} (line {r + 9}): {row[:80]!r}; "
                                   f"needs numeric fields 2-4, 7 and 14-16") from None
    return out[:, :3], out[:, 3:]


def _place_rows(cal: np.ndarray, name: str) -> tuple[np.ndarray, int]:
    """Row order of the file's rows on the non-leap calendar, and how many 29-Feb rows were dropped."""
    leap = (cal[:, 0] == 2) & (cal[:, 1] == 29)
    keep = np.flatnonzero(~leap)
    expected = _expected_calendar()
    if len(keep) != len(expected):
        raise WeatherFileError(f"{name}: {len(keep)} hourly rows outside 29 February, expected {len(expected)} "
                               "(one per hour of the year, hours 1-24)")
    bad = np.flatnonzero(np.any(cal[keep] != expected, axis=1))
    if len(bad):
        i = bad[0]
        m, d, h = (int(x) for x in cal[keep[i]])
        em, ed, eh = expected[i]
        raise WeatherFileError(f"{name}: data row {keep[i] + 1} is month {m}, day {d}, hour {h}, expected month {em}, "
                               f"day {ed}, hour {eh}: the rows must run through the year in order, hours 1-24")
    return keep, int(leap.sum()) // 24


def _gap_runs(missing: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of the runs of True in a circular boolean array (the year repeats)."""
    n = len(missing)
    if missing.all():
        return [(0, n)]
    shift = int(np.argmin(missing))  # a present value: runs do not wrap in the rolled array
    m = np.roll(missing, -shift).astype(np.int8)
    d = np.diff(np.concatenate([[0], m, [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [((s + shift) % n, e - s) for s, e in zip(starts, ends)]


def _fill_missing(values: np.ndarray, name: str) -> dict[str, int]:
    """Fill short gaps in place (linear in time, circular); refuse long ones. Returns filled hours per field."""
    filled = {}
    hours = np.arange(len(values), dtype=float)
    for j, (field, (idx, code)) in enumerate(MISSING_CODES.items()):
        v = values[:, j]
        lo, hi = _RANGES[field]
        missing = ~np.isfinite(v) | (v == code) | (v < lo) | (v > hi)
        if not missing.any():
            continue
        runs = _gap_runs(missing)
        start, length = max(runs, key=lambda r: r[1])
        if length > MAX_FILLED_GAP_H:
            raise WeatherFileError(f"{name}: field {idx + 1} ({field}) is missing (code {code:g} or outside "
                                   f"[{lo:g}, {hi:g}]) for {length} consecutive hours from data hour {start + 1}; "
                                   f"gaps of up to {MAX_FILLED_GAP_H} h are filled, longer ones refused")
        v[missing] = np.interp(hours[missing], hours[~missing], v[~missing], period=len(v))
        filled[field] = int(missing.sum())
    if filled:
        warnings.warn(f"{name}: filled missing hours by linear interpolation: {filled} (gaps of at most "
                      f"{MAX_FILLED_GAP_H} h)", WeatherFileWarning, stacklevel=3)
    return filled


def read_epw(path, *, city: str | None = None, year: int = REFERENCE_YEAR) -> pd.DataFrame:
    """Read an EnergyPlus EPW file into a 15-min weather frame.

    Each data row is placed by its own month, day and hour; the 8760 hours of the non-leap year
    become the hourly table of the reference reader (:func:`~vexcite.weather.io.weather_from_hourly`),
    row ``i`` at ``t_i = 3600 i`` s as the Modelica weather converter writes it: dry-bulb (field 7)
    [degC], GHI (14), DNI (15), DHI (16) [Wh/m2 hourly sums]. 29 February is dropped, short gaps of
    missing values are filled (see the module docstring).

    Parameters
    ----------
    path : str or path-like
        The ``.epw`` file.
    city : str, optional
        The city the file is for, one of :data:`~vexcite.weather.cities.CITIES`. Without it, the
        LOCATION line names the city if it is one of them, else gives latitude, longitude, UTC
        offset and altitude.
    year : int, default :data:`~vexcite.weather.frames.REFERENCE_YEAR`
        Calendar year of the timestamps (non-leap).

    Returns
    -------
    pandas.DataFrame
        Weather frame: 35040 rows, ``T_out`` [degC], ``Q_dir``, ``Q_dif``, ``Q_glo`` [W/m2]
        interval means; ``attrs["source"]`` is the path, ``attrs["dropped_days"]`` the number of
        29-Feb days dropped, ``attrs["filled_hours"]`` the hours filled per field.

    Raises
    ------
    FileNotFoundError
        If ``path`` is not a file.
    WeatherFileError
        If the LOCATION header is missing, the file is sub-hourly, a row is malformed, the rows do
        not run through the year hour by hour, a gap of missing values is longer than
        :data:`MAX_FILLED_GAP_H`, or the location cannot be found.

    Warns
    -----
    WeatherFileWarning
        If missing values were filled.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"weather file not found: {str(p)!r}")
    lines = p.read_text(errors="replace").splitlines()
    if not lines or not lines[0].upper().startswith("LOCATION"):
        raise WeatherFileError(f"{p.name}: first line must be the EPW LOCATION header")
    _records_per_hour(lines, p.name)
    rows = [ln for ln in lines[8:] if ln.strip()]
    if len(rows) < 8760:
        raise WeatherFileError(f"{p.name}: truncated EPW: {len(rows)} data rows, expected 8760 (8784 in a leap year)")
    cal, values = _parse_rows(rows, p.name)
    order, dropped = _place_rows(cal, p.name)
    values = values[order]
    filled = _fill_missing(values, p.name)
    table = pd.DataFrame({"time": 3600.0 * np.arange(8760), "T_out": values[:, 0], "Q_glo": values[:, 1],
                          "Q_dir": values[:, 2], "Q_dif": values[:, 3]})
    kw = location_kwargs(lines[0].split(","), city, p.name)
    frame = weather_from_hourly(table, year=year, source=str(p), **kw)
    frame.attrs.update({"dropped_days": dropped, "filled_hours": filled})
    return frame


def write_epw(table: pd.DataFrame, path, *, city: str) -> Path:
    """Write an hourly table as a minimal EnergyPlus EPW file (8 header lines, 8760 rows).

    Row ``i`` is hour ``i % 24 + 1`` of its day; fields 7 (dry-bulb [degC]), 14-16 (GHI, DNI, DHI
    [Wh/m2]) carry the data, the rest are EPW's missing-value codes or zeros. Written to a temporary
    name and renamed. The table is checked as the reader checks it, so what is written can be read.

    Parameters
    ----------
    table : pandas.DataFrame
        Hourly table with the columns :data:`~vexcite.weather.io.HOURLY_COLUMNS` (see
        :func:`~vexcite.weather.io.weather_from_hourly`).
    path : str or path-like
        File to write.
    city : str
        One of :data:`~vexcite.weather.cities.CITIES`; its figures fill the LOCATION line.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    WeatherFileError
        If the table is not one the reader accepts (see
        :func:`~vexcite.weather.io.check_hourly_table`).
    """
    info = city_info(city)
    check_hourly_table(table, "table")
    lines = [
        f"LOCATION,{city},-,{info['country']},{info['source']},{info['station_wmo']},{info['lat']},"
        f"{info['lon']},{info['utc_offset_h']},{info['alt_m']}",
        "DESIGN CONDITIONS,0", "TYPICAL/EXTREME PERIODS,0", "GROUND TEMPERATURES,0",
        "HOLIDAYS/DAYLIGHT SAVINGS,No,0,0,0", "COMMENTS 1,generated by vexcite",
        "COMMENTS 2,", "DATA PERIODS,1,1,Data,Wednesday, 1/ 1,12/31",
    ]
    cal = _expected_calendar()
    T, G, B, D = (table[c].to_numpy(float) for c in ("T_out", "Q_glo", "Q_dir", "Q_dif"))
    for i in range(len(table)):
        f = [REFERENCE_YEAR, cal[i, 0], cal[i, 1], cal[i, 2], 0, "?", f"{T[i]:.3f}", 0.0, 80, 101325,
             9999, 9999, 9999, f"{G[i]:.3f}", f"{B[i]:.3f}", f"{D[i]:.3f}"] + [0] * 19
        lines.append(",".join(str(x) for x in f))
    return atomic_write_text(path, "\n".join(lines) + "\n")
