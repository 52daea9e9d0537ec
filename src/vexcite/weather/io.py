"""Weather files: the reference reader (hourly table -> 15-min weather frame), EPW and ``.mos``.

Every weather source ends up as the same *weather frame*: a pandas DataFrame with one row per
15-min interval of the reference year (:data:`~vexcite.weather.frames.REFERENCE_YEAR`, non-leap,
local standard time, no DST), indexed by the interval's start time, with the interval means
``T_out`` [degC] dry-bulb, ``Q_dir`` [W/m2] direct normal (DNI), ``Q_dif`` [W/m2] diffuse
horizontal (DHI), ``Q_glo`` [W/m2] global horizontal (GHI). The frame carries its city in
``frame.attrs["city"]`` (and latitude, longitude, altitude, UTC offset, source).

All sources go through one path, the one the reference FMU uses for a ``.mos`` table (see the
book's Methods page, *Weather*): an hourly table (row ``i`` at ``t_i = 3600 i`` s; dry-bulb at
``t_i``, radiation as the sum over the hour ending at ``t_i``) is read with an Akima spline, dry-bulb
at ``t`` and radiation at ``t + 1800 s`` (radiation clipped at 0 afterwards), linearly extrapolated
with the spline's end slope after the last row up to 1 Jan 00:00 of the next year, where the table
restarts. 15-min interval means are exact 3-point Gauss-Legendre means of the spline (the 15-min
intervals never straddle a knot). :func:`weather_from_hourly` is that path; :func:`read_mos` (here)
and :func:`~vexcite.weather.epw.read_epw` feed it from files, :func:`write_mos` and
:func:`~vexcite.weather.epw.write_epw` write hourly tables (e.g. generated ones, to drive the
reference FMU). Every table is checked by :func:`check_hourly_table` before it is read or written.
"""

from __future__ import annotations

import math
import re
from io import StringIO
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import interpolate

from vexcite.checks import integer, real_number
from vexcite.io import atomic_write_text
from vexcite.weather.cities import CITIES, check_city, city_info
from vexcite.weather.frames import (IRRADIANCE_MAX, REFERENCE_YEAR, SECONDS_PER_YEAR, STEP_S, STEPS_PER_YEAR,
                                    T_OUT_RANGE, WEATHER_COLUMNS, year_index)

__all__ = [
    "WeatherFileError",
    "HOURLY_COLUMNS",
    "weather_from_hourly",
    "read_mos",
    "write_mos",
    "check_hourly_table",
    "location_kwargs",
    "check_location_name",
]


class WeatherFileError(ValueError):
    """A weather file or hourly table is malformed or truncated."""


#: Columns of an hourly table: ``time`` [s since 1 Jan 00:00], ``T_out`` [degC] and the hourly sums
#: (= hour means in W/m2) ``Q_glo``, ``Q_dir``, ``Q_dif``.
HOURLY_COLUMNS = ("time", "T_out", "Q_glo", "Q_dir", "Q_dif")

#: 3-point Gauss-Legendre rule on [-1, 1] for the interval means: nodes and weights (summing to 1).
_GL3_TAU = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
_GL3_WEIGHTS = np.array([5 / 18, 8 / 18, 5 / 18])


def _table_reader(t_rows: np.ndarray, values: np.ndarray, shift: float):
    """Evaluate a yearly table as the reference does: Akima spline, linear end extrapolation."""
    spl = interpolate.Akima1DInterpolator(t_rows, values)
    d_end = float(spl(t_rows[-1], 1))
    d_start = float(spl(t_rows[0], 1))

    def f(t):
        s = np.mod(np.asarray(t, float) + shift, SECONDS_PER_YEAR)
        y = np.empty_like(s)
        inside = (s >= t_rows[0]) & (s <= t_rows[-1])
        y[inside] = spl(s[inside])
        hi = s > t_rows[-1]
        y[hi] = values[-1] + d_end * (s[hi] - t_rows[-1])
        lo = s < t_rows[0]
        y[lo] = values[0] + d_start * (s[lo] - t_rows[0])
        return y

    return f


def weather_from_hourly(table: pd.DataFrame, *, city: str | None = None, lat: float | None = None,
                        lon: float | None = None, utc_offset: float | None = None,
                        altitude: float = 0.0, year: int = REFERENCE_YEAR,
                        source: str = "") -> pd.DataFrame:
    """Turn an hourly table into a 15-min weather frame, as the reference FMU reads a table.

    Dry-bulb is read at ``t`` and radiation at ``t + 1800 s`` from an Akima spline through the
    hourly rows (radiation clipped at 0), with linear end extrapolation up to 1 Jan 00:00 of the
    next year; the 15-min interval means are exact 3-point Gauss-Legendre means (see the module
    docstring and the book's Methods page, *Weather*).

    Parameters
    ----------
    table : pandas.DataFrame
        Hourly table with the columns :data:`HOURLY_COLUMNS`: ``time`` [s since 1 Jan 00:00],
        ``T_out`` [degC] and the hourly sums (= hour means in W/m2) ``Q_glo``, ``Q_dir``,
        ``Q_dif``; 8760 rows, row ``i`` at ``3600 i`` s.
    city : str, optional
        One of :data:`~vexcite.weather.cities.CITIES`; gives ``lat``, ``lon``, ``utc_offset`` and
        ``altitude`` where they are not passed.
    lat, lon : float, optional
        Latitude and longitude [deg, north and east positive]; needed without ``city``.
    utc_offset : float, optional
        Offset of local standard time from UTC [h]; needed without ``city``.
    altitude : float, default 0
        Altitude [m]; 0 takes the city's.
    year : int, default :data:`~vexcite.weather.frames.REFERENCE_YEAR`
        Calendar year of the timestamps (non-leap).
    source : str, default ''
        Where the table came from, kept in ``frame.attrs["source"]``.

    Returns
    -------
    pandas.DataFrame
        Weather frame: 35040 rows indexed by interval start, columns ``T_out`` [degC], ``Q_dir``,
        ``Q_dif``, ``Q_glo`` [W/m2]; ``attrs`` ``city``, ``lat``, ``lon`` [deg], ``utc_offset`` [h],
        ``altitude`` [m], ``source``.

    Raises
    ------
    WeatherFileError
        If the table is not an hourly table of one year (:func:`check_hourly_table`).
    ValueError
        If neither ``city`` nor ``lat``, ``lon`` and ``utc_offset`` are given.
    """
    check_hourly_table(table, source or "table")
    t = table["time"].to_numpy(float)
    if city is not None:
        info = city_info(city)
        lat = info["lat"] if lat is None else lat
        lon = info["lon"] if lon is None else lon
        utc_offset = info["utc_offset_h"] if utc_offset is None else utc_offset
        altitude = info["alt_m"] if altitude == 0.0 else altitude
    if lat is None or lon is None or utc_offset is None:
        raise ValueError("weather_from_hourly needs a city or lat, lon and utc_offset")
    lat = real_number("lat", lat, lo=-90.0, hi=90.0)
    lon = real_number("lon", lon, lo=-180.0, hi=180.0)
    utc_offset = real_number("utc_offset", utc_offset, lo=-12.0, hi=14.0)
    altitude = real_number("altitude", altitude, lo=-500.0, hi=9000.0)
    year = integer("year", year)
    idx = year_index(year)
    start_s = np.arange(STEPS_PER_YEAR) * float(STEP_S)
    pts = start_s[:, None] + STEP_S / 2 * (1.0 + _GL3_TAU[None, :])  # (n, 3)
    cols = {}
    for name, shift in (("T_out", 0.0), ("Q_glo", 1800.0), ("Q_dir", 1800.0), ("Q_dif", 1800.0)):
        f = _table_reader(t, table[name].to_numpy(float), shift)
        y = f(pts.ravel()).reshape(pts.shape)
        if name != "T_out":
            y = np.maximum(y, 0.0)
        cols[name] = (y * _GL3_WEIGHTS[None, :]).sum(axis=1)
    frame = pd.DataFrame(cols, index=idx)[list(WEATHER_COLUMNS)]
    frame.index.name = "time"
    frame.attrs.update({"city": city or "", "lat": float(lat), "lon": float(lon),
                        "utc_offset": float(utc_offset), "altitude": float(altitude),
                        "source": source})
    return frame


def check_hourly_table(table, name: str = "table") -> None:
    """Raise :class:`WeatherFileError` unless ``table`` is an hourly table of one year.

    An hourly table is a DataFrame with the columns :data:`HOURLY_COLUMNS`, 8760 rows, row ``i``
    at ``time = 3600 i`` s (seconds of the year; 0.5 s tolerance), ``T_out`` within
    :data:`~vexcite.weather.frames.T_OUT_RANGE` [degC] and the radiation within
    ``[0, IRRADIANCE_MAX]`` [W/m2], all finite.

    Parameters
    ----------
    table : object
        The table to check.
    name : str, default "table"
        How the messages name it (a file name, for a file's table).
    """
    if not isinstance(table, pd.DataFrame):
        raise WeatherFileError(f"{name}: an hourly table must be a pandas DataFrame, got {type(table).__name__}")
    missing = [c for c in HOURLY_COLUMNS if c not in table.columns]
    if missing:
        raise WeatherFileError(f"{name}: hourly table lacks columns {missing}; needs {list(HOURLY_COLUMNS)}")
    if len(table) != 8760:
        raise WeatherFileError(f"{name}: {len(table)} hourly rows, expected 8760 (one non-leap year)")
    try:
        t = table["time"].to_numpy(float)
        vals = {c: table[c].to_numpy(float) for c in HOURLY_COLUMNS[1:]}
    except (TypeError, ValueError) as e:
        raise WeatherFileError(f"{name}: hourly table columns must be numeric ({e})") from None
    off = np.flatnonzero(~(np.abs(t - 3600.0 * np.arange(8760)) <= 0.5))
    if len(off):
        i = off[0]
        raise WeatherFileError(f"{name}: the time column must be seconds of the year, row i at 3600 i s "
                               f"(0, 3600, ..., 31532400); row {i} has {float(t[i])!r}")
    for c, v in vals.items():
        lo, hi = T_OUT_RANGE if c == "T_out" else (0.0, IRRADIANCE_MAX)
        bad = np.flatnonzero(~(np.isfinite(v) & (v >= lo) & (v <= hi)))
        if len(bad):
            i = bad[0]
            raise WeatherFileError(f"{name}: column {c} holds {len(bad)} value(s) that are not finite or outside "
                                   f"[{lo:g}, {hi:g}]; the first is {float(v[i])!r} at row {i} (t = {t[i]:g} s)")


def check_location_name(name, city: str) -> str:
    """``name`` if a writer may put it in a LOCATION line for ``city``: text without commas or line
    breaks (which would shift the line's fields), and not another of the known cities (the reader
    would take the file for that city)."""
    if not isinstance(name, str) or not name.strip() or any(ch in name for ch in ",\n\r"):
        raise WeatherFileError(f"name must be text without commas or line breaks, got {name!r}")
    if name.strip() in CITIES and name.strip() != city:
        raise WeatherFileError(f"name {name!r} is another city than city={city!r}; the file would read back as {name}")
    return name.strip()


def _check_path(path) -> Path:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"weather file not found: {str(p)!r}")
    return p


def read_mos(path, *, city: str | None = None, year: int = REFERENCE_YEAR) -> pd.DataFrame:
    """Read a Modelica ``.mos`` weather table (TMY3 layout) into a 15-min weather frame.

    Layout: ``#`` header lines (one ``#LOCATION,...`` line with latitude, longitude, UTC offset and
    altitude in the EPW order), a ``double tab1(8760,30)`` line, then 8760 rows of 30 numbers;
    column 1 time [s], 2 dry-bulb [degC], 9/10/11 GHI/DNI/DHI hourly sums [Wh/m2]. The table is read
    as the reference FMU reads it (:func:`weather_from_hourly`).

    Parameters
    ----------
    path : str or path-like
        The ``.mos`` file.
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
        interval means; ``attrs["source"]`` is the path.

    Raises
    ------
    FileNotFoundError
        If ``path`` is not a file.
    WeatherFileError
        If the table header is missing, the table has too few columns or rows, a row is malformed,
        or the location cannot be found.
    """
    p = _check_path(path)
    text = p.read_text(errors="replace")
    lines = text.splitlines()
    loc = None
    start = None
    n_rows = n_cols = None
    for i, line in enumerate(lines):
        s = line.strip()
        if s.startswith("#LOCATION") or s.startswith("#LOCATION,"):
            loc = s[1:].split(",")
        m = re.match(r"double\s+(\w+)\s*\(\s*(\d+)\s*,\s*(\d+)\s*\)", s)
        if m:
            n_rows, n_cols = int(m.group(2)), int(m.group(3))
            start = i + 1
            break
    if start is None:
        raise WeatherFileError(f"{p.name}: no 'double tab1(8760,30)' table header found; is this a .mos file?")
    if n_cols < 11:
        raise WeatherFileError(f"{p.name}: table has {n_cols} columns, at least 11 needed (TMY3 layout)")
    body = "\n".join(ln for ln in lines[start:] if ln.strip() and not ln.lstrip().startswith("#"))
    try:
        data = np.loadtxt(StringIO(body.replace(",", " ")), ndmin=2)
    except ValueError as e:
        raise WeatherFileError(f"{p.name}: malformed table row ({e})") from None
    if data.shape[0] != n_rows or data.shape[0] < 8760:
        raise WeatherFileError(f"{p.name}: truncated table: {data.shape[0]} rows, header says {n_rows}, need 8760")
    if data.shape[1] < 11:
        raise WeatherFileError(f"{p.name}: rows have {data.shape[1]} columns, need at least 11")
    table = pd.DataFrame({"time": data[:, 0], "T_out": data[:, 1], "Q_glo": data[:, 8],
                          "Q_dir": data[:, 9], "Q_dif": data[:, 10]})
    kw = location_kwargs(loc, city, p.name)
    return weather_from_hourly(table, year=year, source=str(p), **kw)


def location_kwargs(loc, city, name) -> dict:
    """Keyword arguments of :func:`weather_from_hourly` for a file's location: ``city`` if given,
    else the city the LOCATION fields ``loc`` name, else their latitude, longitude, UTC offset and
    altitude (EPW order); ``name`` (the file) is named in errors."""
    if city is not None:
        check_city(city)
        return {"city": city}
    numbers = None
    if loc is not None and len(loc) >= 10:
        try:
            numbers = {"lat": float(loc[6]), "lon": float(loc[7]), "utc_offset": float(loc[8]),
                       "altitude": float(loc[9])}
        except ValueError:
            raise WeatherFileError(f"{name}: malformed LOCATION line {','.join(loc)!r}") from None
        for key, (lo, hi) in (("lat", (-90, 90)), ("lon", (-180, 180)), ("utc_offset", (-12, 14))):
            if not (np.isfinite(numbers[key]) and lo <= numbers[key] <= hi):
                raise WeatherFileError(f"{name}: LOCATION {key} {numbers[key]!r} is outside [{lo}, {hi}]")
    if loc is not None and len(loc) >= 2 and loc[1].strip() in CITIES:
        named = loc[1].strip()
        info = city_info(named)
        if numbers is not None and (abs(numbers["lat"] - info["lat"]) > 0.5 or abs(numbers["lon"] - info["lon"]) > 0.5):
            raise WeatherFileError(f"{name}: LOCATION names {named} but gives lat {numbers['lat']}, lon {numbers['lon']} "
                                   f"({named} is at {info['lat']}, {info['lon']}); pass city= to say which it is")
        return {"city": named}
    if numbers is None:
        raise WeatherFileError(f"{name}: no LOCATION line with latitude, longitude, UTC offset and altitude; "
                               "pass city=")
    return numbers


def write_mos(table: pd.DataFrame, path, *, city: str, name: str | None = None) -> Path:
    """Write an hourly table as a TMY3-layout ``.mos`` file (the reference FMU's weather input).

    Columns written: 1 time [s], 2 dry-bulb [degC], 9/10/11 GHI/DNI/DHI [Wh/m2]; the other of the 30
    columns are 0. The file is written to a temporary name and renamed, so an interrupted write
    leaves no partial file.

    Parameters
    ----------
    table : pandas.DataFrame
        Hourly table with the columns :data:`HOURLY_COLUMNS` (see :func:`weather_from_hourly`).
    path : str or path-like
        File to write.
    city : str
        One of :data:`~vexcite.weather.cities.CITIES`; its figures fill the LOCATION line.
    name : str, optional
        Location name written in the LOCATION line (default ``city``).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    WeatherFileError
        If the table is not one the reader accepts (:func:`check_hourly_table`).
    """
    info = city_info(city)
    check_hourly_table(table, "table")
    label = check_location_name(name or city, city)
    data = np.zeros((len(table), 30))
    data[:, 0] = table["time"].to_numpy(float)
    data[:, 1] = table["T_out"].to_numpy(float)
    data[:, 8] = table["Q_glo"].to_numpy(float)
    data[:, 9] = table["Q_dir"].to_numpy(float)
    data[:, 10] = table["Q_dif"].to_numpy(float)
    head = [
        "#1",
        f"#LOCATION,{label},-,{info['country']},{info['source']},{info['station_wmo']},"
        f"{info['lat']},{info['lon']},{info['utc_offset_h']},{info['alt_m']}",
        "#C1 Time in seconds. Beginning of a year is 0s.",
        "#C2 Dry bulb temperature in Celsius at indicated time",
        "#C9 Global horizontal radiation in Wh/m2",
        "#C10 Direct normal radiation in Wh/m2",
        "#C11 Diffuse horizontal radiation in Wh/m2",
        f"double tab1({len(table)},30)",
    ]
    buf = StringIO()
    np.savetxt(buf, data, fmt="%.6g", delimiter="\t")
    return atomic_write_text(path, "\n".join(head) + "\n" + buf.getvalue())
