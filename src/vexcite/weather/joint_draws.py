"""The random pieces that revision 2 of the weather generator adds to revision 1.

Revision 1 draws each day's clearness independently of its temperature and of the day before, gives
every hour of a day the same clearness, and has no weather within a day beyond a fixed diurnal cycle.
Measured against the typical-year files (:mod:`vexcite.weather.realism`) this makes hour-to-hour
temperature changes 13-19 % too small, cold days no clearer than warm ones, and, because a day of one
clearness can only be overcast or sunny as a whole, forces the month's spread of daily clearness wide
(overcast days near zero, bright hours above what the files have) to reach its direct-normal figure.
Revision 2 draws:

- :func:`daily_clearness_scores`: a standard-normal score per day, correlated with the day's temperature
  anomaly and with the day before as the city's joint figures say (``monthly_joint.csv``);
- :func:`temperature_noise`: within-day weather, an hourly AR(1) whose daily means are removed (so the
  daily means, spread and persistence of revision 1 are kept);
- :func:`clearness_noise`: hour-to-hour variation of clearness within a day (an hourly AR(1)), largest
  on days of middling clearness, so a day's sunny spells carry direct light.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TEMPERATURE_NOISE_AR", "TEMPERATURE_NOISE_SMOOTH_H", "TEMPERATURE_NOISE_VAR", "CLEARNESS_NOISE_AR", "DAILY_CLEARNESS_CONCENTRATION", "DAILY_CLEARNESS_FLOOR",
           "DIURNAL_CLEARNESS_GAIN",
           "daily_clearness_scores", "temperature_noise", "clearness_noise"]

#: within-day temperature noise: hourly AR(1) coefficient [-], the hours of its moving mean, and its
#: variance before the daily means are removed [K2]. The files' winters hold 2.9-4.0 K2 of variance
#: within the day beyond the mean diurnal cycle (revision 1: 1.5-1.9) while their hour-to-hour change
#: has an sd of only 0.47-0.76 K: smooth weather within the day
TEMPERATURE_NOISE_AR = 0.9
TEMPERATURE_NOISE_SMOOTH_H = 3
TEMPERATURE_NOISE_VAR = 3.0
#: within-day clearness noise: hourly AR(1) coefficient [-] (its amplitude is solved per month by the
#: generator so that the month's direct-normal figure holds)
CLEARNESS_NOISE_AR = 0.7
#: the day's diurnal temperature cycle is scaled by 1 + g (2 u - 1), u its clearness score in [0, 1]:
#: clear days swing more than overcast ones (the files' diurnal range varies from day to day, so their
#: hourly temperature correlates less at 24, 48, 72 h than a fixed cycle would make it)
DIURNAL_CLEARNESS_GAIN = 0.7
#: concentration of the Beta law of the daily clearness (GHI over clear-sky GHI) around the month's mean:
#: sd = sqrt(m (1 - m) / 5) at mean m, 0.22 at m = 0.45, the files' winter spread
DAILY_CLEARNESS_CONCENTRATION = 2.5
#: the darkest day's clearness (GHI over clear-sky GHI) [-]: a Beta law on [floor, 1.1] whose mean is the
#: month's, skewed towards overcast days with a tail of clear ones, as the files' winters are
DAILY_CLEARNESS_FLOOR = 0.12


def _ar1(rng: np.random.Generator, n: int, phi: np.ndarray | float) -> np.ndarray:
    """A unit-variance AR(1) of length ``n`` (coefficient ``phi`` per step, scalar or (n,))."""
    phi = np.broadcast_to(np.asarray(phi, float), (n,))
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    s = np.sqrt(1.0 - phi**2)
    for i in range(1, n):
        x[i] = phi[i] * x[i - 1] + s[i] * e[i]
    return x


def daily_clearness_scores(rng: np.random.Generator, t_scores: np.ndarray, corr: np.ndarray,
                           lag1: np.ndarray, t_lag1: np.ndarray) -> np.ndarray:
    """Standard-normal clearness scores of the days, drawn jointly with their temperature.

    ``z = r a + sqrt(1 - r^2) e`` with ``a`` the day's temperature anomaly as a score (mean 0, sd 1 in
    its month), ``r`` the month's temperature-irradiance correlation, and ``e`` an AR(1) over the days
    whose coefficient makes the lag-1 autocorrelation of ``z`` the month's figure:
    ``lag1(z) = r^2 lag1(a) + (1 - r^2) phi``.

    Parameters
    ----------
    rng : numpy.random.Generator
    t_scores : numpy.ndarray
        (365,) the days' temperature anomalies as scores [-].
    corr, lag1, t_lag1 : numpy.ndarray
        (365,) per day, its month's temperature-irradiance correlation, irradiance lag-1
        autocorrelation and temperature lag-1 autocorrelation [-].

    Returns
    -------
    numpy.ndarray
        (365,) scores [-]; the day's clearness is a monotone function of its score.
    """
    r2 = corr**2
    phi = np.clip((lag1 - r2 * t_lag1) / np.maximum(1.0 - r2, 1e-6), 0.0, 0.95)
    return corr * t_scores + np.sqrt(1.0 - r2) * _ar1(rng, len(t_scores), phi)


def temperature_noise(rng: np.random.Generator, remove_daily_means) -> np.ndarray:
    """Within-day temperature noise [K], (365, 24): an hourly AR(1) (:data:`TEMPERATURE_NOISE_AR`) smoothed
    by a moving mean over :data:`TEMPERATURE_NOISE_SMOOTH_H` hours and scaled to the variance
    :data:`TEMPERATURE_NOISE_VAR` (smooth, so it moves the temperature over hours, not from one hour to
    the next), less ``remove_daily_means(daily means)``, a continuous curve with the noise's daily means,
    so that the noise adds nothing to any day's mean."""
    n = TEMPERATURE_NOISE_SMOOTH_H
    x = _ar1(rng, 8760 + n - 1, TEMPERATURE_NOISE_AR)
    x = np.convolve(x, np.full(n, 1.0 / n), mode="valid")
    x = (np.sqrt(TEMPERATURE_NOISE_VAR) * x / x.std()).reshape(365, 24)
    return x - remove_daily_means(x.mean(axis=1)).reshape(365, 24)


def clearness_noise(rng: np.random.Generator) -> np.ndarray:
    """Unit-variance hourly AR(1) (:data:`CLEARNESS_NOISE_AR`), (8760,): the shape of the within-day
    clearness variation, scaled by the generator with the day's clearness."""
    return _ar1(rng, 8760, CLEARNESS_NOISE_AR)
