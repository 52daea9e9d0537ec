"""Figures of how temperature and irradiance move together, for the generator's revision 2.

The shared climate figures (``monthly.csv``) describe temperature and irradiance month by month, each on
its own. Revision 2 of the generator also draws the day's clearness jointly with its temperature and
with the day before, so it needs two more figures per city and month, computed here from the same
typical-year files and kept as package data (``monthly_joint.csv``, numbers, not the files):

- ``T_kd_daily_anom_corr``: the correlation of daily-mean temperature and the daily clearness index
  (the day's GHI over its extraterrestrial horizontal irradiance), both as anomalies from their month's
  mean;
- ``kd_daily_anom_lag1_autocorr``: the lag-1 autocorrelation of the daily clearness anomalies.

Clearness, not GHI: within a winter month the clear-sky GHI grows by a third, a trend that has nothing
to do with the weather and that would dilute both figures.

Each is computed within the month, as the shared figures are (one typical month holds 28-31 days, so a
month's value is that month's, not a climate normal: neighbouring months differ by up to 0.5).

``python -m vexcite.weather.joint_figures <folder>`` writes the table from a folder of the
typical-year files (BuilDa's ``resources/weatherFiles``); a test holds it to the files where a BuilDa
folder is named.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.weather.cities import CITIES, CLIMATE_DIR

__all__ = ["JOINT_FIGURES", "joint_figures"]

#: the committed table (one row per city and month)
JOINT_FIGURES = CLIMATE_DIR / "monthly_joint.csv"


def _pooled(frame: pd.DataFrame) -> dict[str, float]:
    """The two figures over the days of ``frame`` (daily means T, clearness K, and month)."""
    t = frame["T"] - frame.groupby("month")["T"].transform("mean")
    g = frame["K"] - frame.groupby("month")["K"].transform("mean")
    same = (frame["month"].to_numpy()[1:] == frame["month"].to_numpy()[:-1])  # pairs inside one month
    g0, g1 = g.to_numpy()[:-1][same], g.to_numpy()[1:][same]
    return {"T_kd_daily_anom_corr": float(np.corrcoef(t, g)[0, 1]),
            "kd_daily_anom_lag1_autocorr": float(np.corrcoef(g0, g1)[0, 1])}


def joint_figures(folder: str | Path) -> pd.DataFrame:
    """The joint figures of every city and month from a folder of typical-year files.

    Parameters
    ----------
    folder : str or path
        A folder of ``<City>.mos`` (or ``<City>.epw``) typical-year files.

    Returns
    -------
    pandas.DataFrame
        ``city``, ``month`` (1-12), ``T_kd_daily_anom_corr`` [-], ``kd_daily_anom_lag1_autocorr`` [-].

    Raises
    ------
    FileNotFoundError
        ``folder`` is not a folder or lacks a city's file.
    """
    from vexcite.weather.folders import read_typical_year
    from vexcite.weather.realism import hourly_sky

    rows = []
    for city in CITIES:
        w = read_typical_year(folder, city)
        daily = w.resample("D").mean()
        ext = hourly_sky(w)[1].reshape(365, 24).mean(axis=1)
        days = pd.DataFrame({"T": daily["T_out"].to_numpy(), "K": daily["Q_glo"].to_numpy() / np.maximum(ext, 1e-9),
                             "month": daily.index.month.to_numpy()})
        for m in range(1, 13):
            rows.append({"city": city, "month": m, **_pooled(days[days.month == m])})
    return pd.DataFrame(rows)


if __name__ == "__main__":  # python -m vexcite.weather.joint_figures <folder>
    if len(sys.argv) != 2:
        raise SystemExit("usage: python -m vexcite.weather.joint_figures <folder of the typical-year files>")
    joint_figures(sys.argv[1]).to_csv(JOINT_FIGURES, index=False, float_format="%.4f")
    print(f"wrote {JOINT_FIGURES}")
