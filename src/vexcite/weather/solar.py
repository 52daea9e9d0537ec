"""Solar geometry, the sky model and the irradiance on the four facades.

The irradiance chain is the reference's (the Modelica Buildings library blocks that BuilDa's FMU
uses): the reference's solar formulas (or NREL SPA through pvlib), direct light with no cut-off at
the horizon, the Perez (1990) sky-diffuse model with the library's once-differentiable limits,
ground reflection, and the VDI 6007-3 double-pane correction CorG. See paper §2.1 and the book's
Methods page, *The building model* and *Weather*.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pandas as pd

from vexcite.checks import finite_array, real_number
from vexcite.weather.frames import (NODE_SLOPE_WEIGHTS, NODE_TAU, NODE_WEIGHTS, REFERENCE_YEAR,
                                    SECONDS_PER_YEAR, STEP_S, STEPS_PER_YEAR, check_weather_frame,
                                    interval_nodes)

__all__ = [
    "FACADE_AZIMUTHS",
    "extraterrestrial_dni",
    "solar_position",
    "cor_g_coefficients",
    "cor_g",
    "facade_irradiance",
]

_D2R = math.pi / 180.0


def extraterrestrial_dni(t_year: np.ndarray) -> np.ndarray:
    """Extraterrestrial normal irradiance as the reference uses it.

    ``1366.1 (1 + 0.033 cos(2 pi (t_year / 86400 + 1) / 365))``.

    Parameters
    ----------
    t_year : numpy.ndarray
        Time of year [s since 1 Jan 00:00].

    Returns
    -------
    numpy.ndarray
        Extraterrestrial direct normal irradiance [W/m2], same shape as ``t_year``.
    """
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
    """Solar zenith and azimuth at times of the year.

    Parameters
    ----------
    t_year : numpy.ndarray
        Time of year [s since 1 Jan 00:00, local standard time].
    lat, lon : float
        Latitude and longitude [deg, north and east positive].
    utc_offset : float
        Offset of local standard time from UTC [h].
    altitude : float, default 0
        Altitude [m] (used by ``model="pvlib"``).
    model : {'pvlib', 'reference'}, default 'pvlib'
        ``"pvlib"`` uses :func:`pvlib.solarposition.get_solarposition` (NREL SPA, numpy);
        ``"reference"`` the simplified formulas of the reference simulator (see the book's Methods
        page, *Weather*), which differ by under 0.01 K in indoor temperature.

    Returns
    -------
    zenith, azimuth : numpy.ndarray
        Solar zenith [deg] and azimuth [deg clockwise from north], same shape as ``t_year``.

    Raises
    ------
    ValueError
        If ``model`` is unknown.
    """
    t = finite_array("t_year", t_year)
    lat, lon = real_number("lat", lat, lo=-90.0, hi=90.0), real_number("lon", lon, lo=-180.0, hi=180.0)
    utc_offset = real_number("utc_offset", utc_offset, lo=-12.0, hi=14.0)
    altitude = real_number("altitude", altitude, lo=-500.0, hi=9000.0)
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


def cor_g_coefficients(theta_deg: np.ndarray | float | None) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of the double-pane solar transmittance correction ``CorG = c0 + c1 U_win``.

    VDI 6007-3, as the reference's window model computes it (see the book's Methods page,
    *The building model*).

    Parameters
    ----------
    theta_deg : numpy.ndarray, float or None
        Angle of incidence [deg] (clipped to [0, 90]); ``None`` gives the coefficients for diffuse
        and ground-reflected light.

    Returns
    -------
    c0 : numpy.ndarray
        Constant part [-], shape of ``theta_deg``.
    c1 : numpy.ndarray
        Part per unit of window U-value [m2 K/W], so that ``CorG = c0 + c1 U_win`` is [-].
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
    """Double-pane solar transmittance correction CorG(theta) (VDI 6007-3).

    Parameters
    ----------
    theta_deg : numpy.ndarray, float or None
        Angle of incidence [deg]; ``None`` for diffuse and ground-reflected light.
    U_win : float
        Window U-value [W/(m2 K)].

    Returns
    -------
    numpy.ndarray
        CorG [-], see :func:`cor_g_coefficients`.
    """
    c0, c1 = cor_g_coefficients(theta_deg)
    return c0 + c1 * U_win


#: Facade azimuths S, W, N, E [deg clockwise from north] (the package's facade order).
FACADE_AZIMUTHS = (180.0, 270.0, 0.0, 90.0)


@functools.lru_cache(maxsize=32)
def _geometry_at_nodes(lat: float, lon: float, utc_offset: float, altitude: float, model: str,
                       rows_bytes: bytes) -> tuple[np.ndarray, ...]:
    """Zenith [rad], solar time [s] (n, 5), cos(incidence) on the four facades (n, 5, 4) and the
    two CorG coefficients of the direct light on them (n, 5, 4 each, :func:`cor_g_coefficients`).

    At the nodes (:data:`~vexcite.weather.frames.NODE_TAU`, five Gauss-Legendre nodes) of each 15-min interval
    ``rows`` of the year. Cached: two weather years of a city share the geometry.
    """
    rows = np.frombuffer(rows_bytes, dtype=np.int64)
    t = rows[:, None] * float(STEP_S) + STEP_S / 2 * (1.0 + NODE_TAU[None, :])
    decl, hour, t_sol = _reference_angles(t, lon, utc_offset)
    cos_inc = np.empty(t.shape + (4,))
    if model == "reference":
        phi = lat * _D2R
        cosz = np.sin(phi) * np.sin(decl) + np.cos(phi) * np.cos(decl) * np.cos(hour)
        zen = np.arccos(np.clip(cosz, -1.0, 1.0))
        for j, az in enumerate(FACADE_AZIMUTHS):
            a = (az - 180.0) * _D2R  # surface azimuth from south, west positive
            cos_inc[..., j] = (np.sin(a) * np.cos(decl) * np.sin(hour)
                               + np.cos(a) * (np.cos(decl) * np.cos(hour) * np.sin(phi)
                                              - np.sin(decl) * np.cos(phi)))
    elif model == "pvlib":
        zd, ad = solar_position(t.ravel(), lat, lon, utc_offset, altitude, model="pvlib")
        zen, sun_az = np.radians(zd).reshape(t.shape), np.radians(ad).reshape(t.shape)
        for j, az in enumerate(FACADE_AZIMUTHS):
            cos_inc[..., j] = np.sin(zen) * np.cos(sun_az - az * _D2R)
    else:
        raise ValueError(f"model must be 'pvlib' or 'reference', got {model!r}")
    c0, c1 = cor_g_coefficients(np.degrees(np.arccos(np.clip(cos_inc, -1.0, 1.0))))
    for a in (zen, t_sol, cos_inc, c0, c1):
        a.setflags(write=False)  # shared by every caller of the cache
    return zen, t_sol, cos_inc, c0, c1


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

    The node values of DNI, DHI and GHI are recovered from the frame's interval means (see
    :func:`~vexcite.weather.frames.interval_nodes`). See the book's Methods page, *Weather*.

    Parameters
    ----------
    weather : pandas.DataFrame
        Weather frame of one full year, with ``lat``, ``lon``, ``utc_offset`` (and ``altitude``) in
        its ``attrs`` (as the readers and the generator set them).
    model : {'reference', 'pvlib'}, default 'reference'
        Solar position: the reference's own formulas (exact agreement with it), or NREL SPA
        (:func:`solar_position`).
    rows : array-like of int, optional
        Rows of the weather year to compute (default: all 35040).
    slopes : bool, default False
        Also return the linear part of every quantity over the interval.

    Returns
    -------
    dict of str to numpy.ndarray
        Interval means [W/m2], shape (n_rows, 4) over the facades S, W, N, E:

        - ``I_tot``: total (uncorrected) facade irradiance, for the equivalent outdoor temperature;
        - ``beam_c0``, ``beam_c1``: beam irradiance weighted with the two parts of CorG(theta), so
          that the transmitted beam is ``beam_c0 + U_win beam_c1``;
        - ``diffuse``: sky-diffuse plus ground-reflected facade irradiance (to be multiplied by
          CorG_diff);

        and ``GHI`` (n_rows,). With ``slopes=True`` every one of them also comes with its linear
        part over the interval, ``<name>_slope`` (same shape, [W/m2]; see
        :func:`~vexcite.weather.frames.interval_slopes`), from the same node values.

    Raises
    ------
    ValueError
        If ``weather`` lacks its position in ``attrs``, is not a full year, or ``model`` is unknown.
    """
    check_weather_frame(weather)  # columns, grid, values and the location in attrs
    attrs = weather.attrs
    if model not in ("pvlib", "reference"):
        raise ValueError(f"model must be 'pvlib' or 'reference', got {model!r}")
    if rows is None:
        rows = np.arange(STEPS_PER_YEAR, dtype=np.int64)
    else:
        rows = np.asarray(rows)
        if rows.dtype.kind not in "iu" or rows.ndim != 1 or (rows.size and (rows.min() < 0 or rows.max() >= STEPS_PER_YEAR)):
            raise ValueError(f"rows must be 1-D integer rows of the weather year in [0, {STEPS_PER_YEAR})")
        rows = rows.astype(np.int64)
    altitude = float(attrs.get("altitude", 0.0))
    zen, t_sol, cos_inc, c0_dir, c1_dir = _geometry_at_nodes(
        float(attrs["lat"]), float(attrs["lon"]), float(attrs["utc_offset"]), altitude, model, rows.tobytes())
    dni, dhi, ghi = (interval_nodes(weather[c].to_numpy(float), 2, clip=True)[rows]
                     for c in ("Q_dir", "Q_dif", "Q_glo"))
    F1, F2 = _perez_coefficients(dni, dhi, zen, t_sol, altitude)
    b = _smooth_max(math.cos(85.0 * _D2R), np.cos(zen), 0.01)
    ground = ghi * 0.5 * 0.2 * (1.0 - math.cos(math.radians(90.0)))
    keys = ("I_tot", "beam_c0", "beam_c1", "diffuse")
    # node weights of the interval mean and, with slopes, of the linear part (n_nodes, 1 or 2)
    wg = np.stack([NODE_WEIGHTS, NODE_SLOPE_WEIGHTS], axis=1) if slopes else NODE_WEIGHTS[:, None]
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
        res["GHI_slope"] = np.einsum("nq,q->n", ghi, NODE_SLOPE_WEIGHTS)
    return res
