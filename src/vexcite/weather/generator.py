"""The weather generator: hourly weather years drawn from a city's monthly climate figures.

:func:`synthetic_hourly` writes an hourly table (the reference reader's layout, see
:mod:`vexcite.weather.io`) whose months reproduce the city's figures (``monthly.csv``: temperature
means, daily spread and persistence, irradiance means); :func:`synthetic_weather` reads it into a
15-min weather frame through :func:`~vexcite.weather.io.weather_from_hourly`, so generated and
real weather are handled identically downstream. Weather year ``year`` of ``city`` is a pure
function of ``(city, year, seed, revision)``; revision 2 (the default) adds the draws of
:mod:`vexcite.weather.joint_draws` to revision 1. See the book's Methods page, *Weather*.
"""

from __future__ import annotations

import functools
import zlib

import numpy as np
import pandas as pd

from vexcite.weather.cities import check_city, city_info, joint_climate, monthly_climate
from vexcite.weather.frames import DAYS_IN_MONTH, MONTH_OF_DAY, REFERENCE_YEAR, SECONDS_PER_YEAR
from vexcite.weather.io import weather_from_hourly
from vexcite.weather.joint_draws import (DAILY_CLEARNESS_CONCENTRATION, DAILY_CLEARNESS_FLOOR, DIURNAL_CLEARNESS_GAIN,
                                         clearness_noise, daily_clearness_scores,
                                         temperature_noise)
from vexcite.weather.solar import extraterrestrial_dni, solar_position

__all__ = ["WEATHER_REVISION", "WEATHER_REVISIONS", "check_revision", "lag1_autocorr", "synthetic_hourly",
           "synthetic_weather", "clear_synthetic_cache"]

#: the generator's revisions: 1 draws temperature and clearness independently, every hour of a day with
#: the day's clearness; 2 draws the day's clearness jointly with its temperature and the day before,
#: and adds weather within the day (temperature noise, hour-to-hour clearness), with no hour brighter
#: than 1.1 times clear sky (see :mod:`vexcite.weather.joint_draws`)
WEATHER_REVISIONS = (1, 2)
#: the revision a caller gets by default (a profile names its own, so its results keep their weather)
WEATHER_REVISION = 2


def check_revision(revision) -> int:
    """``revision`` if it is one of :data:`WEATHER_REVISIONS`, else a ValueError naming them."""
    if isinstance(revision, bool) or not isinstance(revision, (int, np.integer)) or revision not in WEATHER_REVISIONS:
        raise ValueError(f"revision must be one of the weather generator's revisions {list(WEATHER_REVISIONS)}, "
                         f"got {revision!r}")
    return int(revision)


def lag1_autocorr(x: np.ndarray) -> float:
    """Lag-1 autocorrelation as the climate figures use it: Pearson r of ``(x[:-1], x[1:])``.

    Parameters
    ----------
    x : numpy.ndarray
        A series (n,), e.g. daily-mean temperature anomalies within a month [K].

    Returns
    -------
    float
        The Pearson correlation [-] of the series with itself one step later.
    """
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
                                 dni_extra=extraterrestrial_dni(sub))
    ghi_cs = np.nan_to_num(np.asarray(cs["ghi"], float), nan=0.0)
    ghi_cs = np.where(zen < 90.0, ghi_cs, 0.0).mean(axis=1)
    # zenith for the decomposition: the hour's sun-up mean (irradiance-weighted)
    cosz = np.maximum(np.cos(np.radians(zen)), 0.0)
    cosz_mean = cosz.mean(axis=1)
    zen_h = np.degrees(np.arccos(np.clip(cosz_mean, 0, 1)))
    doy = (np.floor(np.mod(t_i - 1800.0, SECONDS_PER_YEAR) / 86400.0) + 1).astype(int)
    ext = extraterrestrial_dni(t_i - 1800.0) * cosz_mean  # extraterrestrial horizontal, hour mean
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
#: revision 2: no hour brighter than this times its clear-sky GHI (Ineichen, Linke turbidity 3)
_CLEAR_SKY_CAP = 1.1


def _capped_to_mean(g, g_cs, t_ghi):
    """``g`` scaled to the mean ``t_ghi`` with no hour above ``_CLEAR_SKY_CAP * g_cs`` (the capped hours'
    shortfall moved to the others by a few fixed-point steps)."""
    cap = _CLEAR_SKY_CAP * g_cs
    out = g
    for _ in range(6):
        out = np.minimum(out * (t_ghi / max(out.mean(), 1e-12)), cap)
    return out


def _split(ghi, zen, ext, s):
    """Erbs diffuse part scaled by ``s`` (capped at GHI), and the implied DNI [W/m2]."""
    dhi = np.minimum(s * _erbs_dhi(ghi, zen, ext), ghi)
    cosz = np.cos(np.radians(zen))
    dni = np.where(cosz > 0.065, (ghi - dhi) / np.maximum(cosz, 0.065), 0.0)
    return dhi, dni


def _diffuse_scale(g, d_erbs, t_dhi):
    """The scale ``s`` on the Erbs diffuse part (capped at GHI) whose mean is ``t_dhi`` (bisection)."""
    lo, hi = 0.05, 5.0
    for _ in range(30):
        sm = 0.5 * (lo + hi)
        if np.minimum(sm * d_erbs, g).mean() < t_dhi:
            lo = sm
        else:
            hi = sm
    return 0.5 * (lo + hi)


def _fit_month_joint(u_day, dsel, g_cs, zen, ext, e_h, t_ghi, t_dhi, t_dni):
    """Revision 2: hourly GHI, DHI, DNI of one month that reproduce its GHI, DHI and DNI figures.

    The days' clearness is ``u_day`` (uniform scores) through a Beta law of the month's mean clearness
    and concentration :data:`~vexcite.weather.joint_draws.DAILY_CLEARNESS_CONCENTRATION`; each hour
    adds ``w q(c) e_h`` (``e_h``: the hourly noise, zero mean over each day's daylight; ``q(c) =
    4 c (1 - c)``, so very clear and very overcast days stay even), clipped to [0.02, 1.1]; the month is
    scaled to the GHI figure with no hour above :data:`_CLEAR_SKY_CAP` times clear sky, the Erbs diffuse
    part scaled to the DHI figure, and ``w`` solved in [0, 1] so that the DNI figure holds (or the
    closest end is taken). Sunny spells within a day, not a wider spread of whole days, carry the
    month's direct light.
    """
    from scipy.stats import beta

    lo_c, hi_c = DAILY_CLEARNESS_FLOOR, _CLEAR_SKY_CAP
    mu = float(np.clip((t_ghi / max(g_cs.mean(), 1e-9) - lo_c) / (hi_c - lo_c), 0.03, 0.9))
    k = DAILY_CLEARNESS_CONCENTRATION
    c_h = (lo_c + (hi_c - lo_c) * beta.ppf(u_day, mu * k, (1.0 - mu) * k))[dsel]
    q = np.clip(4.0 * c_h * (1.0 - c_h), 0.0, 1.0)

    def split_for(w):
        g = _capped_to_mean(np.clip(c_h + w * q * e_h, 0.02, _CLEAR_SKY_CAP) * g_cs, g_cs, t_ghi)
        dhi, dni = _split(g, zen, ext, _diffuse_scale(g, _erbs_dhi(g, zen, ext), t_dhi))
        return g, dhi, dni

    lo, hi = 0.0, 1.0
    f_lo, f_hi = split_for(lo)[2].mean() - t_dni, split_for(hi)[2].mean() - t_dni
    if f_lo * f_hi > 0:
        return split_for(lo if abs(f_lo) < abs(f_hi) else hi)
    for _ in range(25):
        mid = 0.5 * (lo + hi)
        f = split_for(mid)[2].mean() - t_dni
        if (f < 0) == (f_lo < 0):
            lo, f_lo = mid, f
        else:
            hi = mid
    return split_for(0.5 * (lo + hi))


def _fit_month(c_day, dsel, g_cs, zen, ext, t_ghi, t_dhi, t_dni):
    """Hourly GHI, DHI, DNI of one month that reproduce the monthly GHI, DHI and DNI figures.

    ``c_day`` are the month's drawn daily clearness indices. Their spread around the mean is
    scaled by ``lam`` (clipped to [0.02, 1.05]) and the month rescaled to the GHI figure; the Erbs
    diffuse part is scaled by ``s`` (capped at GHI). For each ``lam``, ``s`` is solved so that the
    DHI figure holds; ``lam`` is solved so that the DNI figure holds (or the closest end of
    [0, 3] is taken). Both solves are bisections (revision 1).
    """
    cm = c_day.mean()

    def ghi_for(lam):
        c = np.clip(cm + lam * (c_day - cm), 0.02, _CMAX)
        g = c[dsel] * g_cs
        return g * (t_ghi / max(g.mean(), 1e-12))

    def dni_for(lam):
        g = ghi_for(lam)
        sm = _diffuse_scale(g, _erbs_dhi(g, zen, ext), t_dhi)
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


def _hourly_temperature(daily: np.ndarray, clim: pd.DataFrame, noise, amplitude) -> np.ndarray:
    """Hourly temperature (8760,) through the daily means ``daily`` with the diurnal cycle matching the
    figures' mean daily minimum and maximum, ``noise`` ((365, 24) or None) included in that match and
    each day's cycle scaled by ``amplitude`` ((365,) of mean about 1, or None)."""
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
        al, be = ab[:, 0][MONTH_OF_DAY], ab[:, 1][MONTH_OF_DAY]
        diurnal = al[:, None] * pos[None, :] + be[:, None] * neg[None, :]
        if amplitude is not None:
            diurnal = diurnal * amplitude[:, None]
        diurnal -= diurnal.mean(axis=1, keepdims=True)
        T = base + diurnal if noise is None else base + diurnal + noise
        got_up = np.array([(T.max(1) - daily)[MONTH_OF_DAY == m].mean() for m in range(12)])
        got_dn = np.array([(daily - T.min(1))[MONTH_OF_DAY == m].mean() for m in range(12)])
        up = np.maximum(up + (up_t - got_up), 0.1)
        dn = np.maximum(dn + (dn_t - got_dn), 0.1)
    return T.ravel()


def _joint_daily_scores(city: str, clim: pd.DataFrame, daily: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Revision 2: the days' clearness as uniform scores (365,), drawn through normal scores correlated
    with the days' temperature anomalies and with the day before (the city's joint figures)."""
    from scipy.stats import norm

    joint = joint_climate(city)
    mean = clim["T_mean_C"].to_numpy()[MONTH_OF_DAY]
    sd = clim["T_dailymean_std_K"].to_numpy()[MONTH_OF_DAY]
    z = daily_clearness_scores(rng, (daily - mean) / sd, joint["T_kd_daily_anom_corr"].to_numpy()[MONTH_OF_DAY],
                               joint["kd_daily_anom_lag1_autocorr"].to_numpy()[MONTH_OF_DAY],
                               clim["T_dailymean_anom_lag1_autocorr"].to_numpy()[MONTH_OF_DAY])
    return norm.cdf(z)


def _rng_for(city: str, year: int, seed: int) -> np.random.Generator:
    if not isinstance(year, (int, np.integer)) or year < 0:
        raise ValueError(f"year must be a non-negative integer (weather-year index), got {year!r}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng([int(seed), zlib.crc32(city.encode()), int(year)])


def synthetic_hourly(city: str, year: int = 0, seed: int = 0, revision: int = WEATHER_REVISION) -> pd.DataFrame:
    """Hourly weather table (8760 rows, the reference reader's layout) generated for ``city``.

    Weather year ``year`` of city ``city`` is a pure function of ``(city, year, seed)``. The
    statistics behind it:

    - Daily-mean temperature: per month an AR(1) segment of anomalies around the monthly mean,
      shifted and scaled so that the month's mean and daily-mean standard deviation equal the
      figures exactly; the AR coefficient is calibrated so that the expected within-month lag-1
      autocorrelation (Pearson) equals the figure (months more persistent than any stationary AR(1)
      over a few weeks use an integrated AR(1), see :func:`_persistent_segments`).
    - A continuous hourly curve through the daily means (mean-preserving, piecewise linear) plus a
      skewed diurnal cycle (minimum 06:00, maximum 14:00) whose amplitudes are set so that the mean
      daily minimum and maximum match the figures (fixed-point corrections for the day-to-day drift).
    - Revision 2 (the default) adds within-day weather, an hourly AR(1) temperature noise whose daily
      means are removed (:func:`~vexcite.weather.joint_draws.temperature_noise`); revision 1 has none.
    - Irradiance: Ineichen clear-sky GHI (Linke turbidity 3) times a daily clearness index drawn
      from a Beta(2, 2) law (revision 1: independently day by day; revision 2: through scores
      correlated with the day's temperature anomaly and with the day before, as the city's joint
      figures say, and varying from hour to hour within the day, no hour above 1.1 times clear sky,
      see :mod:`~vexcite.weather.joint_draws`); per month, the clearness spread and a scale on the Erbs (1982) diffuse
      fraction are solved so that the month's mean GHI, DHI and DNI equal the figures (see
      :func:`_fit_month`); DNI = (GHI - DHI) / cos z. Each generated month therefore has the
      figures' irradiance means; the day-to-day sequence of clear and overcast days is random.

    Parameters
    ----------
    city : str
        One of :data:`~vexcite.weather.cities.CITIES`.
    year : int, default 0
        Index of the weather year (non-negative).
    seed : int, default 0
        Base seed of the generator (non-negative).
    revision : int, default :data:`WEATHER_REVISION`
        The generator's revision (:data:`WEATHER_REVISIONS`): a results' weather is a pure function
        of ``(city, year, seed, revision)``.

    Returns
    -------
    pandas.DataFrame
        8760 rows with the columns :data:`~vexcite.weather.io.HOURLY_COLUMNS`: ``time`` [s since
        1 Jan 00:00, row ``i`` at ``3600 i``], ``T_out`` [degC] at that time, and the hourly sums
        (= hour means) over the hour ending there, ``Q_glo``, ``Q_dir``, ``Q_dif`` [W/m2].
        :func:`~vexcite.weather.io.write_mos` writes it for the reference FMU.

    Raises
    ------
    ValueError
        If ``city`` is unknown, ``year`` or ``seed`` is not a non-negative integer, or ``revision``
        is not one of :data:`WEATHER_REVISIONS`.
    """
    check_city(city)
    check_revision(revision)
    rng = _rng_for(city, year, seed)
    clim = monthly_climate(city)
    # --- daily mean temperature: one persistent segment per month, exact mean and std
    daily = np.empty(365)
    for m in range(12):
        row = clim.loc[m + 1]
        sel = MONTH_OF_DAY == m
        rho = _rho_for(row["T_dailymean_anom_lag1_autocorr"], int(DAYS_IN_MONTH[m]))
        a = _persistent_segments(np.asarray(rho), rng.standard_normal(int(DAYS_IN_MONTH[m])))
        a = a - a.mean()
        a = a / a.std(ddof=1) * row["T_dailymean_std_K"]
        daily[sel] = row["T_mean_C"] + a
    noise, amplitude = None, None
    if revision >= 2:  # clearness drawn with the day's temperature and the day before; weather within the day
        u = _joint_daily_scores(city, clim, daily, rng)
        noise = temperature_noise(rng, _mean_preserving_curve)
        amplitude = 1.0 + DIURNAL_CLEARNESS_GAIN * (2.0 * u - 1.0)
        eps = clearness_noise(rng)
    T = _hourly_temperature(daily, clim, noise, amplitude)
    # --- irradiance
    ghi_cs, zen, doy, ext = _hourly_solar(city)
    hour_day = np.clip(doy - 1, 0, 364)
    hour_month = MONTH_OF_DAY[hour_day]
    if revision < 2:
        c = _CMAX * rng.beta(_KAPPA * 0.5, _KAPPA * 0.5, size=365)  # spread shape; mean set per month
    ghi, dhi, dni = (np.zeros(8760) for _ in range(3))
    for m in range(12):
        sel = hour_month == m
        days = hour_day[sel]
        row = clim.loc[m + 1]
        figures = (row["GHI_mean_Wm2"], row["DHI_mean_Wm2"], row["DNI_mean_Wm2"])
        d_m = days - days.min()
        if revision >= 2:  # the noise moves light within a day, not between days: zero mean over its daylight
            lit = ghi_cs[sel] > 0
            n_lit = np.maximum(np.bincount(d_m, lit), 1)
            e_m = np.where(lit, eps[sel] - (np.bincount(d_m, eps[sel] * lit) / n_lit)[d_m], 0.0)
            g, d, n = _fit_month_joint(u[days.min():days.max() + 1], d_m, ghi_cs[sel], zen[sel], ext[sel], e_m,
                                       *figures)
        else:
            g, d, n = _fit_month(c[days.min():days.max() + 1], d_m, ghi_cs[sel], zen[sel], ext[sel], *figures)
        ghi[sel], dhi[sel], dni[sel] = g, d, n
    return pd.DataFrame({"time": 3600.0 * np.arange(8760), "T_out": T, "Q_glo": ghi,
                         "Q_dir": dni, "Q_dif": dhi})


@functools.lru_cache(maxsize=64)
def _synthetic_cached(city: str, year: int, seed: int, ref_year: int, revision: int) -> pd.DataFrame:
    info = city_info(city)
    table = synthetic_hourly(city, year, seed, revision)
    tag = "" if revision == 1 else f", revision={revision}"
    return weather_from_hourly(table, city=city, lat=info["lat"], lon=info["lon"],
                               utc_offset=info["utc_offset_h"], altitude=info["alt_m"],
                               year=ref_year, source=f"synthetic(city={city}, year={year}, seed={seed}{tag})")


def synthetic_weather(city: str, year: int = 0, seed: int = 0, *, ref_year: int = REFERENCE_YEAR,
                      revision: int = WEATHER_REVISION) -> pd.DataFrame:
    """A generated 15-min weather year for ``city``.

    The hourly table of :func:`synthetic_hourly`, read as the reference FMU reads a weather table
    (:func:`~vexcite.weather.io.weather_from_hourly`). Results are cached per
    ``(city, year, seed, ref_year, revision)``; every call returns a fresh copy.

    Parameters
    ----------
    city : str
        One of :data:`~vexcite.weather.cities.CITIES`.
    year : int, default 0
        Index of the weather year (0, 1, 2, ...): different years are independent draws of the
        same climate. The paper's source winters A and B and the target year use different indices.
    seed : int, default 0
        Base seed of the generator. Weather year ``year`` of ``city`` is a pure function of
        ``(city, year, seed)``.
    ref_year : int, default :data:`~vexcite.weather.frames.REFERENCE_YEAR`
        Calendar year of the timestamps (non-leap; default 2025).
    revision : int, default :data:`WEATHER_REVISION`
        The generator's revision (:data:`WEATHER_REVISIONS`); see :func:`synthetic_hourly`.

    Returns
    -------
    pandas.DataFrame
        Weather frame: 35040 rows indexed by the 15-min interval starts of ``ref_year``, with the
        interval means ``T_out`` [degC], ``Q_dir`` (DNI), ``Q_dif`` (DHI), ``Q_glo`` (GHI) [W/m2];
        ``attrs`` ``city``, ``lat``, ``lon`` [deg], ``utc_offset`` [h], ``altitude`` [m],
        ``source``.

    Raises
    ------
    ValueError
        If ``city`` is unknown, or ``year`` or ``seed`` is not a non-negative integer.

    Examples
    --------
    >>> from vexcite.weather import synthetic_weather
    >>> w = synthetic_weather("Munich", year=0, seed=0)
    >>> len(w), list(w.columns)
    (35040, ['T_out', 'Q_dir', 'Q_dif', 'Q_glo'])
    """
    check_city(city)
    _rng_for(city, year, seed)  # validates year and seed
    key = (city, int(year), int(seed), int(ref_year), check_revision(revision))
    out = _synthetic_cached(*key).copy()
    out.attrs = dict(_synthetic_cached(*key).attrs)
    return out


def clear_synthetic_cache() -> None:
    """Forget the weather years :func:`synthetic_weather` has cached (they are regenerated on demand)."""
    _synthetic_cached.cache_clear()
