"""Weather: the eight cities, a seeded weather generator, EPW/.mos readers and facade irradiance.

Every weather source ends up as the same *weather frame*: a pandas DataFrame with one row per
15-min interval of the reference year (``REFERENCE_YEAR``, non-leap, local standard time, no DST),
indexed by the interval's start time, with the interval means

``T_out`` [degC] dry-bulb, ``Q_dir`` [W/m2] direct normal (DNI), ``Q_dif`` [W/m2] diffuse horizontal
(DHI), ``Q_glo`` [W/m2] global horizontal (GHI).

The frame carries its city in ``frame.attrs["city"]`` (and latitude, longitude, altitude, UTC offset).

All sources go through one path, the one the reference FMU uses for a ``.mos`` table (SPEC §2c): an
hourly table (row ``i`` at ``t_i = 3600 i`` s; dry-bulb at ``t_i``, radiation as the sum over the hour
ending at ``t_i``) is read with an Akima spline, dry-bulb at ``t`` and radiation at ``t + 1800 s``
(radiation clipped at 0 afterwards), linearly extrapolated with the spline's end slope after the last
row up to 1 Jan 00:00 of the next year, where the table restarts. 15-min interval means are exact
3-point Gauss-Legendre means of the spline (the 15-min intervals never straddle a knot).

The generator :func:`synthetic_weather` writes such an hourly table from the city's monthly climate
figures (``data/climate``), so generated and real weather are handled identically downstream.
"""

from __future__ import annotations

import functools
import io
import math
import os
import re
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import interpolate, stats

__all__ = [
    "REFERENCE_YEAR",
    "CITIES",
    "city_info",
    "city_table",
    "monthly_climate",
    "synthetic_weather",
    "read_mos",
    "read_epw",
    "weather_from_hourly",
    "year_index",
    "slice_weather",
    "year_positions",
    "solar_position",
    "facade_irradiance",
    "interval_slopes",
    "cor_g",
    "WeatherFileError",
]

REFERENCE_YEAR = 2025
SECONDS_PER_YEAR = 365 * 86400
STEP_S = 900
STEPS_PER_YEAR = SECONDS_PER_YEAR // STEP_S  # 35040
WEATHER_COLUMNS = ("T_out", "Q_dir", "Q_dif", "Q_glo")

_CUM_DAYS = np.concatenate([[0], np.cumsum([31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30])])
_DATA = Path(__file__).resolve().parent / "data" / "climate"


class WeatherFileError(ValueError):
    """A weather file is malformed or truncated."""


# ---------------------------------------------------------------------------------------------
# City figures
# ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def city_table() -> pd.DataFrame:
    """The eight cities: station, lat/lon [deg], altitude [m], UTC offset [h], design temperature [degC]."""
    return pd.read_csv(_DATA / "cities.csv", dtype={"station_wmo": str}).set_index("city")


@functools.lru_cache(maxsize=None)
def _monthly() -> pd.DataFrame:
    return pd.read_csv(_DATA / "monthly.csv")


CITIES: tuple[str, ...] = tuple(city_table().index)


def _check_city(city: str) -> str:
    if city not in CITIES:
        raise ValueError(f"city must be one of {list(CITIES)}, got {city!r}")
    return city


def city_info(city: str) -> dict:
    """Figures of one city (a row of ``cities.csv``) as a dict."""
    return city_table().loc[_check_city(city)].to_dict()


def monthly_climate(city: str) -> pd.DataFrame:
    """Monthly climate figures of one city (12 rows, index = month 1..12)."""
    _check_city(city)
    m = _monthly()
    return m[m.city == city].set_index("month").drop(columns="city")


# ---------------------------------------------------------------------------------------------
# Calendar
# ---------------------------------------------------------------------------------------------
def year_index(year: int = REFERENCE_YEAR) -> pd.DatetimeIndex:
    """The 35040 15-min interval starts of a (non-leap) reference year."""
    start = pd.Timestamp(year=year, month=1, day=1)
    if start.is_leap_year:
        raise ValueError(f"year must be a non-leap year, got {year}")
    return pd.date_range(start, periods=STEPS_PER_YEAR, freq="15min")


def year_positions(times) -> np.ndarray:
    """Row of a 15-min weather year for each timestamp (by month, day and time of day).

    The weather year repeats yearly, so any calendar year maps onto it; 29 February has no row.
    """
    idx = pd.DatetimeIndex(times)
    if np.any((idx.month == 2) & (idx.day == 29)):
        raise ValueError("the reference calendar is non-leap: 29 February has no weather row")
    doy = _CUM_DAYS[idx.month.to_numpy() - 1] + idx.day.to_numpy() - 1
    sec = doy * 86400 + idx.hour.to_numpy() * 3600 + idx.minute.to_numpy() * 60 + idx.second.to_numpy()
    return (sec // STEP_S).astype(np.int64)


def slice_weather(weather: pd.DataFrame, start, end) -> pd.DataFrame:
    """15-min rows of ``weather`` for the intervals starting in ``[start, end)``.

    The weather year repeats yearly (as in BuilDa), so ``start`` may lie in the previous year, e.g.
    the December warm-up before a January evaluation. The returned frame is indexed by the real
    timestamps asked for.
    """
    start, end = pd.Timestamp(start), pd.Timestamp(end)
    if end <= start:
        raise ValueError(f"end must be after start, got start={start}, end={end}")
    idx = pd.date_range(start, end, freq="15min", inclusive="left")
    if len(weather) != STEPS_PER_YEAR:
        raise ValueError(f"weather must hold one year of 15-min rows ({STEPS_PER_YEAR}), got {len(weather)}")
    pos = year_positions(idx)
    out = weather.iloc[pos].copy()
    out.index = idx
    out.attrs = dict(weather.attrs)
    return out


# ---------------------------------------------------------------------------------------------
# Solar geometry and sky model (SPEC §2b, §2c)
# ---------------------------------------------------------------------------------------------
_D2R = math.pi / 180.0


def _dni_extra(t_year: np.ndarray) -> np.ndarray:
    """Extraterrestrial normal irradiance [W/m2] as the reference uses it (t_year in s)."""
    return 1366.1 * (1.0 + 0.033 * np.cos(2 * np.pi * (t_year / 86400.0 + 1.0) / 365.0))


def _reference_angles(t_year: np.ndarray, lon: float, utc_offset: float):
    """Declination [rad], hour angle [rad] and solar time [s] of the reference's formulas.

    The time of year ``t_year`` [s, local standard time] wraps at the end of the (non-leap) year,
    as the reference's calendar time does.
    """
    t = np.mod(np.asarray(t_year, dtype=float), SECONDS_PER_YEAR)
    decl = np.arcsin(-np.sin(23.45 * _D2R) * np.cos(2 * np.pi * (t / 86400.0 + 10.0) / 365.25))
    B = 2 * np.pi * (t / 86400.0 - 80.0) / 364.0
    eqt = 60.0 * (9.87 * np.sin(2 * B) - 7.53 * np.cos(B) - 1.5 * np.sin(B))
    t_sol = t + 240.0 * lon - 3600.0 * utc_offset + eqt
    hour = 15.0 * _D2R * (t_sol / 3600.0 - 12.0)
    return decl, hour, t_sol


def solar_position(t_year: np.ndarray, lat: float, lon: float, utc_offset: float,
                   altitude: float = 0.0, model: str = "pvlib") -> tuple[np.ndarray, np.ndarray]:
    """Solar zenith and azimuth [deg] at times ``t_year`` [s since 1 Jan 00:00 local standard time].

    ``model="pvlib"`` (default) uses :func:`pvlib.solarposition.get_solarposition` (NREL SPA, numpy);
    ``model="reference"`` uses the simplified formulas of the reference simulator (SPEC §2c), which
    differ by under 0.01 K in indoor temperature.
    """
    t = np.asarray(t_year, dtype=float)
    if model == "pvlib":
        import pvlib

        times = (pd.Timestamp(year=REFERENCE_YEAR, month=1, day=1)
                 + pd.to_timedelta(t - 3600.0 * utc_offset, unit="s")).tz_localize("UTC")
        sp = pvlib.solarposition.get_solarposition(times, lat, lon, altitude=altitude,
                                                   method="nrel_numpy")
        return sp["zenith"].to_numpy(), sp["azimuth"].to_numpy()
    if model == "reference":
        decl, hour, _ = _reference_angles(t, lon, utc_offset)
        phi = lat * _D2R
        cosz = np.sin(phi) * np.sin(decl) + np.cos(phi) * np.cos(decl) * np.cos(hour)
        zen = np.arccos(np.clip(cosz, -1, 1))
        # azimuth measured clockwise from north
        sin_az = -np.cos(decl) * np.sin(hour) / np.maximum(np.sin(zen), 1e-9)
        cos_az = (np.sin(decl) - np.sin(phi) * cosz) / np.maximum(np.cos(phi) * np.sin(zen), 1e-9)
        az = np.degrees(np.arctan2(sin_az, cos_az)) % 360.0
        return np.degrees(zen), az
    raise ValueError(f"model must be 'pvlib' or 'reference', got {model!r}")


def _air_mass(zenith_deg: np.ndarray, altitude: float) -> np.ndarray:
    """Relative air mass of the reference's Perez model (Kasten-Young, pressure-corrected).

    The zenith angle is bounded by 90 deg (smoothly, as in the Modelica Buildings library's
    ``RelativeAirMass``), so the air mass stays finite, about 36, once the sun has set.
    """
    z = _smooth_min(np.radians(zenith_deg), math.pi / 2, 0.01)
    return (math.exp(-1.184e-4 * altitude)
            / (np.cos(z) + 0.15 * (93.9 - np.degrees(z)) ** -1.253))


# Once-differentiable limiters of the Modelica Buildings library (Buildings.Utilities.Math.Functions),
# which the reference's irradiance blocks use; reproduced so that the irradiance matches it exactly.
def _reg_step(x, y1, y2, x_small: float):
    """``y1`` for ``x > x_small``, ``y2`` for ``x < -x_small``, a cubic blend in between."""
    xs = np.asarray(x, float) / x_small
    blend = xs * (xs * xs - 3.0) * (y2 - y1) / 4.0 + (y1 + y2) / 2.0
    return np.where(xs > 1.0, y1, np.where(xs < -1.0, y2, blend))


def _smooth_max(x1, x2, dx: float):
    return _reg_step(x1 - x2, x1, x2, dx)


def _smooth_min(x1, x2, dx: float):
    return _reg_step(x2 - x1, x1, x2, dx)


def _smooth_limit(x, lo: float, hi: float, dx: float):
    return _smooth_min(_smooth_max(x, lo + dx, dx / 10.0), hi - dx, dx / 10.0)


# Perez (1990) all-sites coefficients: rows F11, F12, F13, F21, F22, F23; columns the eight sky
# clearness bins with upper edges _PEREZ_EDGES (the last bin is open).
_PEREZ_F = np.array([
    [-0.0083117, 0.1299457, 0.3296958, 0.5682053, 0.8730280, 1.1326077, 1.0601591, 0.6777470],
    [0.5877285, 0.6825954, 0.4868735, 0.1874525, -0.3920403, -1.2367284, -1.5999137, -0.3272588],
    [-0.0620636, -0.1513725, -0.2210958, -0.2951290, -0.3616149, -0.4118494, -0.3589221, -0.2504286],
    [-0.0596012, -0.0189325, 0.0554140, 0.1088631, 0.2255647, 0.2877813, 0.2642124, 0.1561313],
    [0.0721249, 0.0659650, -0.0639588, -0.1519229, -0.4620442, -0.8230357, -1.1272340, -1.3765031],
    [-0.0220216, -0.0288748, -0.0260542, -0.0139754, 0.0012448, 0.0558651, 0.1310694, 0.2506212],
])
_PEREZ_EDGES = (1.065, 1.23, 1.5, 1.95, 2.8, 4.5, 6.2)


def _perez_coefficients(dni, dhi, zen_rad, t_sol, altitude: float):
    """Circumsolar and horizon brightening coefficients F1, F2 of the reference's Perez model.

    As the Modelica Buildings library computes them (``SkyClearness``, ``SkyBrightness``,
    ``RelativeAirMass``, ``BrighteningCoefficient``): clearness ((DHI + DNI)/DHI + k z^3)/(1 + k z^3)
    limited to [1, 8], brightness DHI m / (1366.1 (1 + 0.033 cos(2 pi (t_sol/86400 + 1)/365)))
    limited to 1, the clearness bins blended over +-0.01, F1 floored at 0; every limit is the
    library's once-differentiable one. ``zen_rad`` [rad] is not bounded: after sunset the formulas
    go on with the air mass of a 90 deg zenith.
    """
    am = _air_mass(np.degrees(zen_rad), altitude)
    ext = 1.0 + 0.033 * np.cos(2 * np.pi * (t_sol / 86400.0 + 1.0) / 365.0)
    bri = _smooth_min(dhi * am / (1366.1 * ext), 1.0, 0.025)
    kz3 = 5.534e-6 * (180.0 / math.pi) ** 3 * zen_rad ** 3
    dhi_b = _smooth_max(dhi, 0.5e-4, 0.25e-4)
    cle = _smooth_limit(((dni + dhi_b) / dhi_b + kz3) / (1.0 + kz3), 1.0, 8.0, 0.01)
    below = [_reg_step(edge - cle, 1.0, 0.0, 0.01) for edge in _PEREZ_EDGES]
    weights = [below[0]] + [below[i] - below[i - 1] for i in range(1, 7)]
    weights.append(_reg_step(cle - _PEREZ_EDGES[-1], 1.0, 0.0, 0.01))
    F = [sum(_PEREZ_F[r, i] * weights[i] for i in range(8)) for r in range(6)]
    F1 = _smooth_max(0.0, F[0] + F[1] * bri + F[2] * zen_rad, 0.01)
    F2 = F[3] + F[4] * bri + F[5] * zen_rad
    return F1, F2


def _cor_g_coeffs(theta_deg: np.ndarray | float | None) -> tuple[np.ndarray, np.ndarray]:
    """CorG = c0 + c1 U_win for the double-pane correction (VDI 6007-3, SPEC §2b).

    ``theta_deg=None`` returns the coefficients for diffuse and ground-reflected light.
    """
    if theta_deg is None:
        Ta = np.asarray(0.84)
        Tai = np.asarray(0.903)
    else:
        th = np.clip(np.asarray(theta_deg, float), 0.0, 90.0)
        Ta = (0.918 + 2.21e-4 * th - 2.75e-5 * th**2 - 3.82e-7 * th**3 + 5.83e-8 * th**4
              - 1.15e-9 * th**5 + 4.74e-12 * th**6)
        Tai = 0.907 ** (1.0 / np.sqrt(1.0 - (np.sin(np.radians(th)) / 1.515) ** 2))
    rhoT = 1.0 - Ta
    rho11 = rhoT / (2.0 - rhoT)
    Ta1 = Ta * Tai
    rho1 = rho11 + ((1.0 - rho11) * Tai) ** 2 * rho11 / (1.0 - (rho11 * Tai) ** 2)
    a1 = 1.0 - Ta1 - rho1
    XN2 = 1.0 - rho1**2
    c0 = (Ta1**2 / XN2 + a1 * Ta1 / XN2) / 0.7537
    c1 = (0.04 * a1 * (1.0 + Ta1 * rho1 / XN2) - a1 * Ta1 / (7.7 * XN2)) / 0.7537
    return c0, c1


def cor_g(theta_deg, U_win: float) -> np.ndarray:
    """Double-pane solar transmittance correction CorG(theta) [-] (``theta_deg=None``: diffuse)."""
    c0, c1 = _cor_g_coeffs(theta_deg)
    return c0 + c1 * U_win


#: Facade azimuths S, W, N, E [deg clockwise from north] (the package's facade order).
_FACADE_AZ = (180.0, 270.0, 0.0, 90.0)


@functools.lru_cache(maxsize=32)
def _geometry_at_nodes(lat: float, lon: float, utc_offset: float, altitude: float, model: str,
                       rows_bytes: bytes) -> tuple[np.ndarray, ...]:
    """Zenith [rad], solar time [s] (n, 5), cos(incidence) on the four facades (n, 5, 4) and the
    two CorG coefficients of the direct light on them (n, 5, 4 each, :func:`_cor_g_coeffs`).

    At the irradiance nodes (:data:`_IRR`, five Gauss-Legendre nodes) of each 15-min interval
    ``rows`` of the year. Cached: two weather years of a city share the geometry.
    """
    rows = np.frombuffer(rows_bytes, dtype=np.int64)
    x, _ = _IRR
    t = rows[:, None] * float(STEP_S) + STEP_S / 2 * (1.0 + x[None, :])
    decl, hour, t_sol = _reference_angles(t, lon, utc_offset)
    cos_inc = np.empty(t.shape + (4,))
    if model == "reference":
        phi = lat * _D2R
        cosz = np.sin(phi) * np.sin(decl) + np.cos(phi) * np.cos(decl) * np.cos(hour)
        zen = np.arccos(np.clip(cosz, -1.0, 1.0))
        for j, az in enumerate(_FACADE_AZ):
            a = (az - 180.0) * _D2R  # surface azimuth from south, west positive
            cos_inc[..., j] = (np.sin(a) * np.cos(decl) * np.sin(hour)
                               + np.cos(a) * (np.cos(decl) * np.cos(hour) * np.sin(phi)
                                              - np.sin(decl) * np.cos(phi)))
    elif model == "pvlib":
        zd, ad = solar_position(t.ravel(), lat, lon, utc_offset, altitude, model="pvlib")
        zen, sun_az = np.radians(zd).reshape(t.shape), np.radians(ad).reshape(t.shape)
        for j, az in enumerate(_FACADE_AZ):
            cos_inc[..., j] = np.sin(zen) * np.cos(sun_az - az * _D2R)
    else:
        raise ValueError(f"model must be 'pvlib' or 'reference', got {model!r}")
    c0, c1 = _cor_g_coeffs(np.degrees(np.arccos(np.clip(cos_inc, -1.0, 1.0))))
    for a in (zen, t_sol, cos_inc, c0, c1):
        a.setflags(write=False)  # shared by every caller of the cache
    return zen, t_sol, cos_inc, c0, c1


def _interval_nodes(means: np.ndarray, phase: int, *, clip: bool) -> np.ndarray:
    """Values (35040, 5) at the irradiance nodes of every 15-min interval from interval means.

    The reader's hourly spline is one cubic per hour, whose knots fall on the start of intervals
    ``phase, phase + 4, ...`` (0 for dry-bulb, 2 for radiation read 30 min later); the four means
    of an hour's intervals determine that cubic, so the node values are recovered exactly where
    the reader did not clip. With ``clip``, negative node values are set to 0 and each interval's
    nodes rescaled to keep its mean, so the node means always equal the frame's interval means.
    """
    seg = np.roll(np.asarray(means, float), -phase).reshape(-1, 4)
    nodes = np.roll(np.einsum("hi,ni->hn", seg, _NODE_MAP).reshape(-1, len(_IRR[0])), phase, axis=0)
    if not clip:
        return nodes
    m = np.asarray(means, float)
    nodes = np.maximum(nodes, 0.0)
    gl = np.einsum("nq,q->n", nodes, _IRR[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(gl > 0, np.maximum(m, 0.0) / gl, 0.0)
    nodes = nodes * scale[:, None]
    flat = (gl <= 0) & (m > 0)
    nodes[flat] = m[flat, None]
    return nodes


def _node_map() -> np.ndarray:
    """Linear map (20, 4) from the four interval means of an hour's cubic to its 20 node values."""
    x, _ = _IRR
    q = np.arange(4)
    n = np.arange(4)
    lo, hi = q[:, None] / 4.0, (q[:, None] + 1) / 4.0
    M = 4.0 * (hi ** (n + 1) - lo ** (n + 1)) / (n + 1)  # means of s^n over the quarters
    s = ((q[:, None] + (1.0 + x[None, :]) / 2.0) / 4.0).ravel()  # nodes, (20,)
    return (s[:, None] ** n[None, :]) @ np.linalg.inv(M)


def facade_irradiance(weather: pd.DataFrame, model: str = "reference", rows=None, *,
                      slopes: bool = False) -> dict[str, np.ndarray]:
    """Facade irradiance of the four vertical facades S, W, N, E for a weather frame.

    The reference's irradiance chain (the Modelica Buildings library blocks that BuilDa's FMU uses),
    evaluated at five Gauss-Legendre nodes of each 15-min interval and averaged, so that the
    interval means are those of the reference's instantaneous irradiance (the chain is not smooth
    everywhere: the direct part's cut at grazing incidence, the Perez model's sky-clearness bins;
    five nodes follow it better than three, and cost little):

    - direct: ``max(0, cos(theta) DNI)`` on every facade, with no cut-off at the horizon: the
      radiation of the weather file, read 30 min later, is still positive for up to half an hour
      after sunset and the reference lets it reach the facades the sun still faces;
    - sky diffuse: Perez (1990 all-sites coefficients) as :func:`_perez_coefficients` computes them,
      ``DHI (0.5 (1 - F1) + F1 a / b + F2)`` on a vertical surface with ``a = max(0, cos theta)``,
      ``b = max(cos 85 deg, cos z)`` (once-differentiable limits), at every sun position;
    - ground reflection ``0.5 x GHI x 0.2 x (1 - cos tilt)``.

    Solar position: ``model="reference"`` (default) the reference's own formulas (exact agreement),
    ``model="pvlib"`` NREL SPA (:func:`solar_position`). The node values of DNI, DHI and GHI are
    recovered from the frame's interval means (see :func:`_interval_nodes`). ``rows`` (optional)
    restricts the output to those rows of the weather year.

    Returns arrays of shape (n_rows, 4), all [W/m2] interval means:

    - ``I_tot``: total (uncorrected) facade irradiance, for the equivalent outdoor temperature;
    - ``beam_c0``, ``beam_c1``: beam irradiance weighted with the two parts of CorG(theta), so that
      the transmitted beam is ``beam_c0 + U_win beam_c1``;
    - ``diffuse``: sky-diffuse plus ground-reflected facade irradiance (to be multiplied by CorG_diff);
    and ``GHI`` (n_rows,).

    With ``slopes=True`` every one of them also comes with its linear part over the interval,
    ``<name>_slope`` (same shape, [W/m2]; see :func:`interval_slopes`), from the same node values.
    """
    attrs = weather.attrs
    for key in ("lat", "lon", "utc_offset"):
        if key not in attrs:
            raise ValueError(f"weather.attrs lacks {key!r}; build weather frames with this module's readers")
    if len(weather) != STEPS_PER_YEAR:
        raise ValueError(f"weather must hold one year of 15-min rows ({STEPS_PER_YEAR}), got {len(weather)}")
    if model not in ("pvlib", "reference"):
        raise ValueError(f"model must be 'pvlib' or 'reference', got {model!r}")
    rows = np.arange(STEPS_PER_YEAR, dtype=np.int64) if rows is None else np.asarray(rows, np.int64)
    altitude = float(attrs.get("altitude", 0.0))
    zen, t_sol, cos_inc, c0_dir, c1_dir = _geometry_at_nodes(
        float(attrs["lat"]), float(attrs["lon"]), float(attrs["utc_offset"]), altitude, model, rows.tobytes())
    dni, dhi, ghi = (_interval_nodes(weather[c].to_numpy(float), 2, clip=True)[rows]
                     for c in ("Q_dir", "Q_dif", "Q_glo"))
    F1, F2 = _perez_coefficients(dni, dhi, zen, t_sol, altitude)
    b = _smooth_max(math.cos(85.0 * _D2R), np.cos(zen), 0.01)
    ground = ghi * 0.5 * 0.2 * (1.0 - math.cos(math.radians(90.0)))
    keys = ("I_tot", "beam_c0", "beam_c1", "diffuse")
    # node weights of the interval mean and, with slopes, of the linear part (n_nodes, 1 or 2)
    wg = np.stack([_IRR[1], _IRR_P1], axis=1) if slopes else _IRR[1][:, None]
    out = {k: np.zeros((wg.shape[1], len(rows), 4)) for k in keys}
    for j in range(4):
        ci = cos_inc[..., j]
        beam = np.maximum(0.0, ci * dni)
        sky = dhi * (0.5 * (1.0 - F1) + F1 * _smooth_max(0.0, ci, 0.01) / b + F2)
        c0, c1 = c0_dir[..., j], c1_dir[..., j]
        # node sums as einsum (numpy's own loops, no BLAS call per facade)
        out["I_tot"][:, :, j] = np.einsum("nq,qp->pn", beam + sky + ground, wg)
        out["beam_c0"][:, :, j] = np.einsum("nq,qp->pn", beam * c0, wg)
        out["beam_c1"][:, :, j] = np.einsum("nq,qp->pn", beam * c1, wg)
        out["diffuse"][:, :, j] = np.einsum("nq,qp->pn", sky + ground, wg)
    res = {k: out[k][0] for k in keys}
    res["GHI"] = weather["Q_glo"].to_numpy(float)[rows]
    if slopes:
        res.update({f"{k}_slope": out[k][1] for k in keys})
        res["GHI_slope"] = np.einsum("nq,q->n", ghi, _IRR_P1)
    return res


def interval_slopes(weather: pd.DataFrame, column: str, rows=None) -> np.ndarray:
    """Linear part of a weather column within each 15-min interval (n_rows,), same unit as the column.

    Within an interval the reference's weather reader gives a piece of its hourly spline (see the
    module docstring). Written as ``mean + s tau`` with ``tau`` from -1 at the start of the interval
    to +1 at its end, ``s`` is its first Legendre coefficient,
    ``s = 3/2 int_{-1}^{1} f(tau) tau dtau``: the least-squares straight line through the interval,
    half its change over the 15 min. It is computed by the Gauss-Legendre rule of the irradiance
    nodes from the node values that :func:`_interval_nodes` recovers from the frame's interval
    means (exact for the spline, which is cubic within an interval; radiation with the reader's
    clipping at 0).
    """
    if column not in WEATHER_COLUMNS:
        raise ValueError(f"column must be one of {WEATHER_COLUMNS}, got {column!r}")
    if len(weather) != STEPS_PER_YEAR:
        raise ValueError(f"weather must hold one year of 15-min rows ({STEPS_PER_YEAR}), got {len(weather)}")
    temp = column == "T_out"
    nodes = _interval_nodes(weather[column].to_numpy(float), 0 if temp else 2, clip=not temp)
    if rows is not None:
        nodes = nodes[np.asarray(rows, np.int64)]
    return np.einsum("nq,q->n", nodes, _IRR_P1)


# ---------------------------------------------------------------------------------------------
# Hourly table -> 15-min weather frame (the reference reader)
# ---------------------------------------------------------------------------------------------
_GL3 = (np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)]), np.array([5 / 18, 8 / 18, 5 / 18]))
#: irradiance nodes: 5-point Gauss-Legendre rule on tau in [-1, 1] (nodes, weights summing to 1)
_IRR = (np.polynomial.legendre.leggauss(5)[0], np.polynomial.legendre.leggauss(5)[1] / 2.0)
#: node weights of the first Legendre coefficient over an interval, 3/2 int f tau dtau (tau in [-1, 1])
_IRR_P1 = 3.0 * _IRR[0] * _IRR[1]
_NODE_MAP = _node_map()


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
    """Turn an hourly table into a 15-min weather frame (see module docstring).

    ``table`` needs the columns ``time`` [s since 1 Jan 00:00], ``T_out`` [degC] and the hourly
    sums (= hour means in W/m2) ``Q_glo``, ``Q_dir``, ``Q_dif``; 8760 rows, strictly increasing time.
    """
    need = ("time", "T_out", "Q_glo", "Q_dir", "Q_dif")
    missing = [c for c in need if c not in table.columns]
    if missing:
        raise WeatherFileError(f"hourly table lacks columns {missing}; needs {list(need)}")
    t = table["time"].to_numpy(float)
    if len(t) < 8760:
        raise WeatherFileError(f"weather table is truncated: {len(t)} hourly rows, expected 8760")
    if np.any(np.diff(t) <= 0):
        raise WeatherFileError("weather table time column must be strictly increasing")
    vals = table[list(need[1:])].to_numpy(float)
    if not np.all(np.isfinite(vals)):
        raise WeatherFileError("weather table contains non-finite values")
    if city is not None:
        info = city_info(city)
        lat = info["lat"] if lat is None else lat
        lon = info["lon"] if lon is None else lon
        utc_offset = info["utc_offset_h"] if utc_offset is None else utc_offset
        altitude = info["alt_m"] if altitude == 0.0 else altitude
    if lat is None or lon is None or utc_offset is None:
        raise ValueError("weather_from_hourly needs a city or lat, lon and utc_offset")
    idx = year_index(year)
    start_s = np.arange(STEPS_PER_YEAR) * float(STEP_S)
    x, w = _GL3
    pts = start_s[:, None] + STEP_S / 2 * (1.0 + x[None, :])  # (n, 3)
    cols = {}
    for name, shift in (("T_out", 0.0), ("Q_glo", 1800.0), ("Q_dir", 1800.0), ("Q_dif", 1800.0)):
        f = _table_reader(t, table[name].to_numpy(float), shift)
        y = f(pts.ravel()).reshape(pts.shape)
        if name != "T_out":
            y = np.maximum(y, 0.0)
        cols[name] = (y * w[None, :]).sum(axis=1)
    frame = pd.DataFrame(cols, index=idx)[list(WEATHER_COLUMNS)]
    frame.index.name = "time"
    frame.attrs.update({"city": city or "", "lat": float(lat), "lon": float(lon),
                        "utc_offset": float(utc_offset), "altitude": float(altitude),
                        "source": source})
    return frame


# ---------------------------------------------------------------------------------------------
# Readers
# ---------------------------------------------------------------------------------------------
def _check_path(path) -> Path:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"weather file not found: {str(p)!r}")
    return p


def read_mos(path, *, city: str | None = None, year: int = REFERENCE_YEAR) -> pd.DataFrame:
    """Read a Modelica ``.mos`` weather table (TMY3 layout) into a 15-min weather frame.

    Layout: ``#`` header lines (one ``#LOCATION,...`` line with latitude, longitude, UTC offset and
    altitude in the EPW order), a ``double tab1(8760,30)`` line, then 8760 rows of 30 numbers;
    column 1 time [s], 2 dry-bulb [degC], 9/10/11 GHI/DNI/DHI hourly sums [Wh/m2].
    ``city`` names the city if the file is for one of :data:`CITIES` (else the LOCATION line is used).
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
        data = np.loadtxt(io.StringIO(body.replace(",", " ")), ndmin=2)
    except ValueError as e:
        raise WeatherFileError(f"{p.name}: malformed table row ({e})") from None
    if data.shape[0] != n_rows or data.shape[0] < 8760:
        raise WeatherFileError(f"{p.name}: truncated table: {data.shape[0]} rows, header says {n_rows}, need 8760")
    if data.shape[1] < 11:
        raise WeatherFileError(f"{p.name}: rows have {data.shape[1]} columns, need at least 11")
    table = pd.DataFrame({"time": data[:, 0], "T_out": data[:, 1], "Q_glo": data[:, 8],
                          "Q_dir": data[:, 9], "Q_dif": data[:, 10]})
    kw = _location_kwargs(loc, city, p.name)
    return weather_from_hourly(table, year=year, source=str(p), **kw)


def _location_kwargs(loc, city, name) -> dict:
    if city is not None:
        _check_city(city)
        return {"city": city}
    if loc is not None and len(loc) >= 2 and loc[1].strip() in CITIES:
        return {"city": loc[1].strip()}
    if loc is None or len(loc) < 10:
        raise WeatherFileError(f"{name}: no LOCATION line with latitude, longitude, UTC offset and altitude; "
                               "pass city=")
    try:
        return {"lat": float(loc[6]), "lon": float(loc[7]), "utc_offset": float(loc[8]),
                "altitude": float(loc[9])}
    except ValueError:
        raise WeatherFileError(f"{name}: malformed LOCATION line {','.join(loc)!r}") from None


def read_epw(path, *, city: str | None = None, year: int = REFERENCE_YEAR) -> pd.DataFrame:
    """Read an EnergyPlus EPW file into a 15-min weather frame.

    The 8760 data rows (after the 8 header lines) become the hourly table of the reference reader,
    row ``i`` at ``t_i = 3600 i`` s as the Modelica weather converter writes it: dry-bulb (field 7),
    GHI (14), DNI (15), DHI (16) [Wh/m2 hourly sums].
    """
    p = _check_path(path)
    lines = p.read_text(errors="replace").splitlines()
    if not lines or not lines[0].upper().startswith("LOCATION"):
        raise WeatherFileError(f"{p.name}: first line must be the EPW LOCATION header")
    loc = lines[0].split(",")
    rows = [ln for ln in lines[8:] if ln.strip()]
    if len(rows) < 8760:
        raise WeatherFileError(f"{p.name}: truncated EPW: {len(rows)} data rows, expected 8760")
    try:
        fields = [r.split(",") for r in rows[:8760]]
        arr = np.array([[float(f[6]), float(f[13]), float(f[14]), float(f[15])] for f in fields])
    except (ValueError, IndexError) as e:
        raise WeatherFileError(f"{p.name}: malformed EPW data row ({e})") from None
    table = pd.DataFrame({"time": 3600.0 * np.arange(8760), "T_out": arr[:, 0], "Q_glo": arr[:, 1],
                          "Q_dir": arr[:, 2], "Q_dif": arr[:, 3]})
    kw = _location_kwargs(loc, city, p.name)
    return weather_from_hourly(table, year=year, source=str(p), **kw)


# ---------------------------------------------------------------------------------------------
# The generator
# ---------------------------------------------------------------------------------------------
_DAYS_IN_MONTH = np.array([31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31])
_MONTH_OF_DAY = np.repeat(np.arange(12), _DAYS_IN_MONTH)


def lag1_autocorr(x: np.ndarray) -> float:
    """Lag-1 autocorrelation as the climate figures use it: Pearson r of (x[:-1], x[1:])."""
    x = np.asarray(x, float)
    return float(np.corrcoef(x[:-1], x[1:])[0, 1])


def _persistent_segments(rho: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Segments of a persistence family, one per row of ``e`` (shape (..., n)), rho in [0, 2].

    ``rho <= 1``: stationary AR(1) with coefficient rho (rho = 1 is a random walk);
    ``rho > 1``: the cumulative sum of an AR(1) with coefficient ``rho - 1`` (ARIMA(1,1,0)), for the
    months whose lag-1 autocorrelation exceeds what a stationary AR(1) gives over a few weeks.
    """
    rho = np.asarray(rho, float)[..., None]
    phi = np.minimum(rho, 1.0)[..., 0]
    psi = np.clip(rho - 1.0, 0.0, 0.999)[..., 0]
    n = e.shape[-1]
    z = np.empty(np.broadcast_shapes(e.shape, phi.shape + (n,)))
    w = np.empty_like(z)
    z[..., 0] = e[..., 0]
    w[..., 0] = e[..., 0]
    s_phi = np.sqrt(np.maximum(1 - phi**2, 0.0))
    s_psi = np.sqrt(1 - psi**2)
    for i in range(1, n):
        z[..., i] = phi * z[..., i - 1] + np.where(phi < 1.0, s_phi, 1.0) * e[..., i]
        w[..., i] = psi * w[..., i - 1] + s_psi * e[..., i]
    integ = np.cumsum(w, axis=-1)
    return np.where((rho > 1.0), integ, z)


@functools.lru_cache(maxsize=None)
def _autocorr_table(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Expected within-month sample lag-1 autocorrelation (Pearson) of n-day segments vs rho."""
    rhos = np.linspace(0.0, 1.95, 196)
    rng = np.random.default_rng(12345)
    e = rng.standard_normal((1, 2000, n))
    z = _persistent_segments(rhos[:, None], e)
    a, b = z[..., :-1], z[..., 1:]
    a = a - a.mean(-1, keepdims=True)
    b = b - b.mean(-1, keepdims=True)
    r = (a * b).sum(-1) / np.sqrt((a * a).sum(-1) * (b * b).sum(-1))
    return rhos, r.mean(axis=1)


def _rho_for(target_r: float, n: int) -> float:
    rhos, r = _autocorr_table(n)
    r = np.maximum.accumulate(r)
    return float(np.interp(target_r, r, rhos))


def _hourly_solar(city: str):
    """Hourly-mean clear-sky GHI and solar zenith for hours ending at t_i = 3600 i (i = 0..8759)."""
    return _hourly_solar_cached(city)


@functools.lru_cache(maxsize=None)
def _hourly_solar_cached(city: str):
    import pvlib

    info = city_info(city)
    # 6 sub-samples per hour, hour ending at t_i: (t_i - 3600, t_i]
    t_i = 3600.0 * np.arange(8760)
    sub = t_i[:, None] - 3600.0 + 600.0 * (np.arange(6)[None, :] + 0.5)
    sub = np.mod(sub, SECONDS_PER_YEAR)
    zen, _ = solar_position(sub.ravel(), info["lat"], info["lon"], info["utc_offset_h"], info["alt_m"])
    zen = zen.reshape(sub.shape)
    am_rel = pvlib.atmosphere.get_relative_airmass(np.minimum(zen, 90.0))
    am_abs = pvlib.atmosphere.get_absolute_airmass(am_rel, pvlib.atmosphere.alt2pres(info["alt_m"]))
    cs = pvlib.clearsky.ineichen(np.minimum(zen, 90.0), np.nan_to_num(am_abs, nan=40.0),
                                 linke_turbidity=3.0, altitude=info["alt_m"],
                                 dni_extra=_dni_extra(sub))
    ghi_cs = np.nan_to_num(np.asarray(cs["ghi"], float), nan=0.0)
    ghi_cs = np.where(zen < 90.0, ghi_cs, 0.0).mean(axis=1)
    # zenith for the decomposition: the hour's sun-up mean (irradiance-weighted)
    cosz = np.maximum(np.cos(np.radians(zen)), 0.0)
    cosz_mean = cosz.mean(axis=1)
    zen_h = np.degrees(np.arccos(np.clip(cosz_mean, 0, 1)))
    doy = (np.floor(np.mod(t_i - 1800.0, SECONDS_PER_YEAR) / 86400.0) + 1).astype(int)
    ext = _dni_extra(t_i - 1800.0) * cosz_mean  # extraterrestrial horizontal, hour mean
    return ghi_cs, zen_h, doy, ext


def _erbs_dhi(ghi: np.ndarray, zen: np.ndarray, ext: np.ndarray) -> np.ndarray:
    """Erbs et al. (1982) diffuse fraction applied to hour-mean GHI (pvlib's coefficients)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        kt = np.where(ext > 1.0, ghi / ext, 0.0)
    kt = np.clip(kt, 0.0, 1.0)
    df = np.where(kt <= 0.22, 1 - 0.09 * kt,
                  np.where(kt <= 0.8, 0.9511 - 0.1604 * kt + 4.388 * kt**2 - 16.638 * kt**3
                           + 12.336 * kt**4, 0.165))
    dhi = df * ghi
    dhi = np.where(np.cos(np.radians(zen)) > 0.065, dhi, ghi)  # pvlib's min_cos_zenith
    return dhi


_KAPPA = 4.0
_CMAX = 1.05


def _split(ghi, zen, ext, s):
    """Erbs diffuse part scaled by ``s`` (capped at GHI), and the implied DNI [W/m2]."""
    dhi = np.minimum(s * _erbs_dhi(ghi, zen, ext), ghi)
    cosz = np.cos(np.radians(zen))
    dni = np.where(cosz > 0.065, (ghi - dhi) / np.maximum(cosz, 0.065), 0.0)
    return dhi, dni


def _fit_month(c_day, dsel, g_cs, zen, ext, t_ghi, t_dhi, t_dni):
    """Hourly GHI, DHI, DNI of one month that reproduce the monthly GHI, DHI and DNI figures.

    ``c_day`` are the month's drawn daily clearness indices. Their spread around the mean is
    scaled by ``lam`` (clipped to [0.02, 1.05]) and the month rescaled to the GHI figure; the Erbs
    diffuse part is scaled by ``s`` (capped at GHI). For each ``lam``, ``s`` is solved so that the
    DHI figure holds; ``lam`` is solved so that the DNI figure holds (or the closest end of
    [0, 3] is taken). Both solves are bisections.
    """
    cm = c_day.mean()

    def ghi_for(lam):
        c = np.clip(cm + lam * (c_day - cm), 0.02, _CMAX)
        g = c[dsel] * g_cs
        return g * (t_ghi / max(g.mean(), 1e-12))

    def solve_s(g, d_erbs):
        lo, hi = 0.05, 5.0
        for _ in range(30):
            sm = 0.5 * (lo + hi)
            if np.minimum(sm * d_erbs, g).mean() < t_dhi:
                lo = sm
            else:
                hi = sm
        return 0.5 * (lo + hi)

    def dni_for(lam):
        g = ghi_for(lam)
        sm = solve_s(g, _erbs_dhi(g, zen, ext))
        dhi, dni = _split(g, zen, ext, sm)
        return g, dhi, dni

    lo, hi = 0.0, 3.0
    r_lo, r_hi = dni_for(lo), dni_for(hi)
    f_lo, f_hi = r_lo[2].mean() - t_dni, r_hi[2].mean() - t_dni
    if f_lo * f_hi > 0:
        return r_lo if abs(f_lo) < abs(f_hi) else r_hi
    for _ in range(25):
        mid = 0.5 * (lo + hi)
        r = dni_for(mid)
        f = r[2].mean() - t_dni
        if (f < 0) == (f_lo < 0):
            lo, f_lo = mid, f
        else:
            hi = mid
    return dni_for(0.5 * (lo + hi))


def _mean_preserving_curve(daily: np.ndarray) -> np.ndarray:
    """Continuous, piecewise-linear hourly curve (8760 samples) whose 24-sample day means equal ``daily``."""
    n = len(daily)
    hours = np.arange(24 * n)
    centres = 24.0 * np.arange(n) + 11.5
    # interpolation matrix hour -> nodes (periodic, linear)
    pos = (hours - centres[0]) / 24.0
    i0 = np.floor(pos).astype(int)
    frac = pos - i0
    W = np.zeros((24 * n, n))
    W[hours, i0 % n] += 1 - frac
    W[hours, (i0 + 1) % n] += frac
    M = W.reshape(n, 24, n).mean(axis=1)
    nodes = np.linalg.solve(M, daily)
    return W @ nodes


def _diurnal_shape(h_min: int = 6, h_max: int = 14) -> tuple[np.ndarray, np.ndarray]:
    """Positive and negative parts of a skewed diurnal shape (min -1 at h_min, max +1 at h_max)."""
    h = np.arange(24)
    rise = h_max - h_min
    f = np.where((h >= h_min) & (h <= h_max),
                 -np.cos(np.pi * (h - h_min) / rise),
                 np.cos(np.pi * (np.mod(h - h_max, 24)) / (24 - rise)))
    return np.maximum(f, 0.0), np.minimum(f, 0.0)


def _rng_for(city: str, year: int, seed: int) -> np.random.Generator:
    if not isinstance(year, (int, np.integer)) or year < 0:
        raise ValueError(f"year must be a non-negative integer (weather-year index), got {year!r}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng([int(seed), zlib.crc32(city.encode()), int(year)])


def synthetic_hourly(city: str, year: int = 0, seed: int = 0) -> pd.DataFrame:
    """Hourly weather table (8760 rows, reference-reader layout) generated for ``city``.

    Weather year ``year`` of city ``city`` is a pure function of ``(city, year, seed)``.

    - Daily-mean temperature: per month an AR(1) segment of anomalies around the monthly mean,
      shifted and scaled so that the month's mean and daily-mean standard deviation equal the
      figures exactly; the AR coefficient is calibrated so that the expected within-month lag-1
      autocorrelation (Pearson) equals the figure (months more persistent than any stationary AR(1)
      over a few weeks use an integrated AR(1), see :func:`_persistent_segments`).
    - A continuous hourly curve through the daily means (mean-preserving, piecewise linear) plus a
      skewed diurnal cycle (minimum 06:00, maximum 14:00) whose amplitudes are set so that the mean
      daily minimum and maximum match the figures (fixed-point corrections for the day-to-day drift).
    - Irradiance: Ineichen clear-sky GHI (Linke turbidity 3) times a daily clearness index drawn
      from a Beta(2, 2) law; per month, the clearness spread and a scale on the Erbs (1982) diffuse
      fraction are solved so that the month's mean GHI, DHI and DNI equal the figures (see
      :func:`_fit_month`); DNI = (GHI - DHI) / cos z. Each generated month therefore has the
      figures' irradiance means; the day-to-day sequence of clear and overcast days is random.
    """
    _check_city(city)
    rng = _rng_for(city, year, seed)
    clim = monthly_climate(city)
    # --- daily mean temperature: one persistent segment per month, exact mean and std
    daily = np.empty(365)
    for m in range(12):
        row = clim.loc[m + 1]
        sel = _MONTH_OF_DAY == m
        rho = _rho_for(row["T_dailymean_anom_lag1_autocorr"], int(_DAYS_IN_MONTH[m]))
        a = _persistent_segments(np.asarray(rho), rng.standard_normal(int(_DAYS_IN_MONTH[m])))
        a = a - a.mean()
        a = a / a.std(ddof=1) * row["T_dailymean_std_K"]
        daily[sel] = row["T_mean_C"] + a
    base = _mean_preserving_curve(daily).reshape(365, 24)
    pos, neg = _diurnal_shape()
    P, Q = pos.mean(), neg.mean()
    up_t = (clim["T_daily_max_mean_C"] - clim["T_mean_C"]).to_numpy()
    dn_t = (clim["T_mean_C"] - clim["T_daily_min_mean_C"]).to_numpy()
    up, dn = up_t.copy(), dn_t.copy()
    for _ in range(3):
        # alpha - (alpha P + beta Q) = up ; -beta - (alpha P + beta Q) = -dn
        A = np.array([[1 - P, -Q], [-P, -1 - Q]])
        ab = np.array([np.linalg.solve(A, [u_, -d_]) for u_, d_ in zip(up, dn)])
        al, be = ab[:, 0][_MONTH_OF_DAY], ab[:, 1][_MONTH_OF_DAY]
        diurnal = al[:, None] * pos[None, :] + be[:, None] * neg[None, :]
        diurnal -= diurnal.mean(axis=1, keepdims=True)
        T = base + diurnal
        got_up = np.array([(T.max(1) - daily)[_MONTH_OF_DAY == m].mean() for m in range(12)])
        got_dn = np.array([(daily - T.min(1))[_MONTH_OF_DAY == m].mean() for m in range(12)])
        up = np.maximum(up + (up_t - got_up), 0.1)
        dn = np.maximum(dn + (dn_t - got_dn), 0.1)
    T = T.ravel()
    # --- irradiance
    ghi_cs, zen, doy, ext = _hourly_solar(city)
    c = _CMAX * rng.beta(_KAPPA * 0.5, _KAPPA * 0.5, size=365)  # spread shape; mean set per month
    hour_day = np.clip(doy - 1, 0, 364)
    hour_month = _MONTH_OF_DAY[hour_day]
    ghi, dhi, dni = (np.zeros(8760) for _ in range(3))
    for m in range(12):
        sel = hour_month == m
        days = hour_day[sel]
        row = clim.loc[m + 1]
        g, d, n = _fit_month(c[days.min():days.max() + 1], days - days.min(), ghi_cs[sel], zen[sel],
                             ext[sel], row["GHI_mean_Wm2"], row["DHI_mean_Wm2"], row["DNI_mean_Wm2"])
        ghi[sel], dhi[sel], dni[sel] = g, d, n
    return pd.DataFrame({"time": 3600.0 * np.arange(8760), "T_out": T, "Q_glo": ghi,
                         "Q_dir": dni, "Q_dif": dhi})


@functools.lru_cache(maxsize=64)
def _synthetic_cached(city: str, year: int, seed: int, ref_year: int) -> pd.DataFrame:
    info = city_info(city)
    table = synthetic_hourly(city, year, seed)
    return weather_from_hourly(table, city=city, lat=info["lat"], lon=info["lon"],
                               utc_offset=info["utc_offset_h"], altitude=info["alt_m"],
                               year=ref_year, source=f"synthetic(city={city}, year={year}, seed={seed})")


def synthetic_weather(city: str, year: int = 0, seed: int = 0, *, ref_year: int = REFERENCE_YEAR) -> pd.DataFrame:
    """A generated 15-min weather year for ``city`` (weather frame; see module docstring).

    Parameters
    ----------
    city : str
        One of :data:`CITIES`.
    year : int
        Index of the weather year (0, 1, 2, ...): different years are independent draws of the
        same climate. The paper's source winters A and B and the target year use different indices.
    seed : int
        Base seed of the generator. Weather year ``year`` of ``city`` is a pure function of
        ``(city, year, seed)``.
    ref_year : int
        Calendar year of the timestamps (non-leap; default 2025).
    """
    _check_city(city)
    _rng_for(city, year, seed)  # validates year and seed
    out = _synthetic_cached(city, int(year), int(seed), int(ref_year)).copy()
    out.attrs = dict(_synthetic_cached(city, int(year), int(seed), int(ref_year)).attrs)
    return out


# ---------------------------------------------------------------------------------------------
# Writers (so generated weather can drive other tools, e.g. the reference FMU)
# ---------------------------------------------------------------------------------------------
def write_mos(table: pd.DataFrame, path, *, city: str, name: str | None = None) -> Path:
    """Write an hourly table (see :func:`weather_from_hourly`) as a TMY3-layout ``.mos`` file.

    Columns written: 1 time [s], 2 dry-bulb [degC], 9/10/11 GHI/DNI/DHI [Wh/m2]; the other of the 30
    columns are 0. The file is written to a temporary name and renamed, so an interrupted write
    leaves no partial file.
    """
    from vexcite.io import atomic_write_text

    info = city_info(city)
    data = np.zeros((len(table), 30))
    data[:, 0] = table["time"].to_numpy(float)
    data[:, 1] = table["T_out"].to_numpy(float)
    data[:, 8] = table["Q_glo"].to_numpy(float)
    data[:, 9] = table["Q_dir"].to_numpy(float)
    data[:, 10] = table["Q_dif"].to_numpy(float)
    head = [
        "#1",
        f"#LOCATION,{name or city},-,{info['country']},{info['source']},{info['station_wmo']},"
        f"{info['lat']},{info['lon']},{info['utc_offset_h']},{info['alt_m']}",
        "#C1 Time in seconds. Beginning of a year is 0s.",
        "#C2 Dry bulb temperature in Celsius at indicated time",
        "#C9 Global horizontal radiation in Wh/m2",
        "#C10 Direct normal radiation in Wh/m2",
        "#C11 Diffuse horizontal radiation in Wh/m2",
        f"double tab1({len(table)},30)",
    ]
    buf = io.StringIO()
    np.savetxt(buf, data, fmt="%.6g", delimiter="\t")
    return atomic_write_text(path, "\n".join(head) + "\n" + buf.getvalue())


def write_epw(table: pd.DataFrame, path, *, city: str) -> Path:
    """Write an hourly table as a minimal EnergyPlus EPW file (8 header lines, 8760 rows).

    Row ``i`` is hour ``i % 24 + 1`` of its day; fields 7 (dry-bulb), 14-16 (GHI, DNI, DHI) carry
    the data, the rest are EPW's missing-value codes or zeros.
    """
    from vexcite.io import atomic_write_text

    info = city_info(city)
    lines = [
        f"LOCATION,{city},-,{info['country']},{info['source']},{info['station_wmo']},{info['lat']},"
        f"{info['lon']},{info['utc_offset_h']},{info['alt_m']}",
        "DESIGN CONDITIONS,0", "TYPICAL/EXTREME PERIODS,0", "GROUND TEMPERATURES,0",
        "HOLIDAYS/DAYLIGHT SAVINGS,No,0,0,0", "COMMENTS 1,generated by vexcite",
        "COMMENTS 2,", "DATA PERIODS,1,1,Data,Wednesday, 1/ 1,12/31",
    ]
    days = np.repeat(np.arange(365), 24)
    month = _MONTH_OF_DAY[days] + 1
    dom = days - _CUM_DAYS[month - 1] + 1
    T, G, B, D = (table[c].to_numpy(float) for c in ("T_out", "Q_glo", "Q_dir", "Q_dif"))
    for i in range(len(table)):
        f = [REFERENCE_YEAR, month[i], dom[i], i % 24 + 1, 0, "?", f"{T[i]:.3f}", 0.0, 80, 101325,
             9999, 9999, 9999, f"{G[i]:.3f}", f"{B[i]:.3f}", f"{D[i]:.3f}"] + [0] * 19
        lines.append(",".join(str(x) for x in f))
    return atomic_write_text(path, "\n".join(lines) + "\n")
