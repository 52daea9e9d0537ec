"""Statistics of occupancy frames: what the generator reproduces, and what the book compares.

The same functions describe a real household (BuilDa's, read with
:func:`vexcite.occupants.read_builda_household`) and a generated one
(:func:`vexcite.occupants.generate_household`), so the two can be set side by side.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vexcite.occupants.profiles import PROFILE_STEP_S, check_occupancy_frame

__all__ = ["hourly_means", "window_events", "profile_statistics"]


def hourly_means(frame: pd.DataFrame) -> pd.DataFrame:
    """Mean internal gain [W] of each hour of the day, on workdays (Monday-Friday) and at weekends.

    Returns a frame indexed by hour (0-23) with the columns ``workday`` and ``weekend``.
    """
    check_occupancy_frame(frame)
    q = frame["Q_int"]
    weekend = q.index.day_of_week >= 5
    return pd.DataFrame({"workday": q[~weekend].groupby(q.index[~weekend].hour).mean(),
                         "weekend": q[weekend].groupby(q.index[weekend].hour).mean()}).rename_axis("hour")


def window_events(frame: pd.DataFrame) -> pd.DataFrame:
    """The window openings of a frame: one row per opening with its ``start`` and ``minutes``."""
    check_occupancy_frame(frame)
    open_ = np.r_[0, (frame["window"].to_numpy() > 0).astype(int), 0]
    d = np.diff(open_)
    starts, ends = np.flatnonzero(d > 0), np.flatnonzero(d < 0)
    return pd.DataFrame({"start": frame.index[starts], "minutes": (ends - starts) * PROFILE_STEP_S / 60})


def profile_statistics(frame: pd.DataFrame) -> dict[str, float]:
    """The figures the book compares between households.

    Returns
    -------
    dict
        ``mean_W``, ``median_W``, ``p99_W``, ``max_W`` of the gain; ``workday_W`` and ``weekend_W``,
        the mean gain on workdays and at weekends; ``evening_to_night``, the ratio of the 18-21 h
        mean to the 1-4 h mean; ``daily_lag1``, the lag-1 autocorrelation of the daily mean gain;
        ``openings_per_day`` and ``opening_minutes`` (mean length); ``open_share``, the share of
        time a window is open.
    """
    check_occupancy_frame(frame)
    q = frame["Q_int"]
    daily = q.resample("D").mean().to_numpy()
    hm = q.groupby(q.index.hour).mean()
    ev = window_events(frame)
    x = daily - daily.mean()
    return {
        "mean_W": float(q.mean()), "median_W": float(q.median()), "p99_W": float(q.quantile(0.99)),
        "max_W": float(q.max()),
        "workday_W": float(q[q.index.day_of_week < 5].mean()), "weekend_W": float(q[q.index.day_of_week >= 5].mean()),
        "evening_to_night": float(hm.loc[18:21].mean() / hm.loc[1:4].mean()),
        "daily_lag1": float(np.dot(x[:-1], x[1:]) / np.dot(x, x)) if np.dot(x, x) > 0 else 0.0,
        "openings_per_day": len(ev) / (len(frame) * PROFILE_STEP_S / 86400),
        "opening_minutes": float(ev["minutes"].mean()) if len(ev) else 0.0,
        "open_share": float((frame["window"] > 0).mean()),
    }
