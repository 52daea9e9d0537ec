"""How realistic a weather year is for heating and its control: winter statistics and their tolerances.

The generator (:mod:`vexcite.weather.generator`) is fitted to a few monthly figures per city (means,
daily spread, lag-1 persistence of the daily mean, irradiance means). A learned building model and an
online linear fit also see what those figures leave free: how fast the temperature moves within a day,
how long cold spells last, whether cold days are clear days, how bright the brightest hours are. This
module measures those properties of any weather frame over the heating season (December to February)
by one definition, so generated years and a city's typical-year file are compared like for like:

- :func:`winter_statistics`: the statistics of :data:`STATISTICS` of one weather frame;
- :func:`typical_year_statistics`: the statistics of each city's typical-year file, read from a folder
  of them or, where none is named, the committed numbers (:data:`COMMITTED_STATISTICS`: the statistics,
  not the files, which are the BuilDa project's);
- :func:`realism_table`: per city and statistic, the typical-year file's value, the generated years'
  mean and range, the tolerance and whether the mean is within it.

Every statistic is computed from the hour means of the frame's 15-min intervals (what the simulator
is driven by), in the frame's local standard time. See the book's chapter 1, *Generated years against
the typical-year files*.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.weather.cities import CITIES
from vexcite.weather.frames import check_weather_frame

__all__ = ["WINTER_MONTHS", "RealismStatistic", "STATISTICS", "NAMED_EXCEPTIONS", "hourly_sky", "winter_statistics", "realism_table",
           "typical_year_statistics", "COMMITTED_STATISTICS"]

#: the months of the heating season the statistics are computed over
WINTER_MONTHS = (12, 1, 2)
#: an hour is a daylight hour where its clear-sky GHI exceeds this [W/m2]
DAYLIGHT_CLEAR_SKY_WM2 = 10.0
#: lags of the hourly temperature's autocorrelation [h]
ACF_LAGS_H = (1, 24, 72)
#: the statistics of the eight cities' typical-year files (BuilDa's ``resources/weatherFiles``), computed by
#: ``python -m vexcite.weather.realism <folder>``; a test holds them to the files where a BuilDa folder is named
COMMITTED_STATISTICS = Path(__file__).resolve().parent.parent / "data" / "climate" / "typical_year_winter.csv"


@dataclass(frozen=True)
class RealismStatistic:
    """One statistic of :func:`winter_statistics` and the tolerance a generated climate is held to."""

    #: its key in :func:`winter_statistics`'s dict
    key: str
    #: what it is, for a reader
    label: str
    #: its unit ("" for a number without one)
    unit: str
    #: the largest allowed difference between the generated years' mean and the typical-year value
    tolerance: float
    #: whether ``tolerance`` is a fraction of the typical-year value (else in the statistic's unit)
    relative: bool = False
    #: a short name for a table's row (default: ``label``)
    short: str = ""

    def allowed(self, reference: float) -> float:
        """The allowed absolute difference from the typical-year value ``reference``."""
        return self.tolerance * abs(reference) if self.relative else self.tolerance

    def within(self, generated: float, reference: float) -> bool:
        """Whether ``generated`` (the generated years' mean) is within the tolerance of ``reference``."""
        return bool(abs(generated - reference) <= self.allowed(reference) + 1e-12)

    @property
    def row_name(self) -> str:
        """The short name with its unit and tolerance, e.g. "hourly change sd [K] ± 15 %"."""
        return f"{self.short or self.label}{f' [{self.unit}]' if self.unit and self.unit != '%' else ''} {self.tolerance_text}"

    @property
    def tolerance_text(self) -> str:
        """The tolerance as a reader reads it, e.g. "± 15 %" or "± 0.5 K"."""
        if self.relative:
            return f"± {100 * self.tolerance:g} %"
        if self.unit == "%":
            return f"± {self.tolerance:g} points"
        return f"± {self.tolerance:g}{' ' + self.unit if self.unit else ''}"


#: the statistics and their tolerances: wide enough for one typical year's sampling spread, narrow enough
#: that a generator off by a factor in a property that drives heating or its control fails
STATISTICS: tuple[RealismStatistic, ...] = (
    RealismStatistic("T_mean", "mean outdoor temperature", "degC", 0.5, short="T mean"),
    RealismStatistic("T_sd", "sd of the hourly temperature", "K", 0.15, relative=True, short="T sd"),
    RealismStatistic("dT_hour_sd", "sd of the hour-to-hour change", "K", 0.15, relative=True, short="hourly change sd"),
    RealismStatistic("dT_day_sd", "sd of the day-to-day change of the daily mean", "K", 0.2, relative=True,
                     short="daily change sd"),
    *(RealismStatistic(f"acf_{lag}h", f"autocorrelation of the hourly temperature at {lag} h", "",
                       {1: 0.02, 24: 0.1, 72: 0.15}[lag], short=f"T autocorr. {lag} h") for lag in ACF_LAGS_H),
    RealismStatistic("cold_spell_days", "mean length of a cold spell (days with a daily mean below 0 degC)",
                     "days", 1.0, short="cold spell"),
    RealismStatistic("ghi_day_change", "sd of the day-to-day change of daily irradiance / its mean", "",
                     0.25, relative=True, short="daily GHI change / mean"),
    RealismStatistic("kd_p10", "daily clearness index, 10th percentile", "", 0.05, short="clearness p10"),
    RealismStatistic("kd_p50", "daily clearness index, median", "", 0.05, short="clearness p50"),
    RealismStatistic("kd_p90", "daily clearness index, 90th percentile", "", 0.05, short="clearness p90"),
    RealismStatistic("above_clear_pct", "daylight hours with GHI above clear sky", "%", 3.0, short="above clear sky"),
    RealismStatistic("ghi_max", "the brightest hour's GHI", "W/m2", 0.15, relative=True, short="brightest hour"),
    RealismStatistic("diffuse_fraction", "diffuse share of the global irradiance (DHI / GHI)", "", 0.05,
                     short="diffuse share"),
    RealismStatistic("corr_T_ghi", "correlation of daily temperature and daily irradiance (anomalies)", "",
                     0.15, short="corr(T, GHI)"),
)


#: why the generator's current revision may miss a statistic in some cities (statistic key -> reason): a
#: miss outside these statistics has no named reason, and a test refuses it
NAMED_EXCEPTIONS: dict[str, str] = {
    "acf_24h": "The generator is fitted to each month's lag-1 persistence of the daily mean; the persistence at "
               "longer lags follows from its model, while a typical-year file may lose it faster or keep it "
               "longer with the same lag-1.",
    "acf_72h": "As at 24 h: only the lag-1 persistence of the daily mean is a figure of the generator.",
    "cold_spell_days": "A typical-year winter holds a handful of cold spells; the generator, matched to the monthly "
                       "means, spreads and persistence, does not know how the frost days of a city group into "
                       "spells.",
    "kd_p10": "One law of daily clearness serves every city (a Beta law on [0.12, 1.1] around the month's mean); "
              "a city's overcast and clear days can sit further apart or closer together than it puts them.",
    "kd_p50": "As for the 10th percentile: one law of daily clearness for every city.",
    "kd_p90": "As for the 10th percentile: one law of daily clearness for every city.",
    "above_clear_pct": "The share of hours above the clear sky depends on each station's winter turbidity; the "
                       "clear sky here has one Linke turbidity (3) everywhere, and no figure of the generator "
                       "carries a station's.",
    "corr_T_ghi": "The generator draws each month with that month's own correlation; where a typical year's winter "
                  "months disagree (Munich: -0.10 in January, -0.60 in February), the pooled winter weighs the "
                  "month with the larger spread.",
}


@functools.lru_cache(maxsize=32)
def _sky(lat: float, lon: float, utc_offset: float, altitude: float, year: int) -> tuple[np.ndarray, np.ndarray]:
    """Hour means of the clear-sky GHI (Ineichen, Linke turbidity 3) and of the extraterrestrial
    horizontal irradiance [W/m2] for the 8760 hours of ``year`` in local standard time."""
    import pvlib

    start = pd.Timestamp(f"{year}-01-01 00:07:30")
    times = pd.date_range(start, periods=8760 * 4, freq="15min", tz=f"Etc/GMT{-int(round(utc_offset)):+d}")
    loc = pvlib.location.Location(lat, lon, altitude=altitude)
    cs = loc.get_clearsky(times, model="ineichen", linke_turbidity=3.0)
    zen = loc.get_solarposition(times)["apparent_zenith"].to_numpy()
    ext = pvlib.irradiance.get_extra_radiation(times).to_numpy() * np.maximum(np.cos(np.radians(zen)), 0.0)
    ghi_cs = np.nan_to_num(cs["ghi"].to_numpy(), nan=0.0)
    return ghi_cs.reshape(8760, 4).mean(1), ext.reshape(8760, 4).mean(1)


def hourly_sky(frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Hour means of the clear-sky GHI (Ineichen, Linke turbidity 3) and of the extraterrestrial horizontal
    irradiance [W/m2], (8760,) each, at the place of the weather frame ``frame`` (its ``attrs`` ``lat``,
    ``lon``, ``utc_offset`` and, optionally, ``altitude``) in its year, local standard time."""
    a = frame.attrs
    return _sky(float(a["lat"]), float(a["lon"]), float(a["utc_offset"]), float(a.get("altitude", 0.0)),
                int(frame.index[0].year))


def _blocks(months: np.ndarray, wanted: tuple[int, ...]) -> list[np.ndarray]:
    """Index arrays of the contiguous runs of positions whose month is in ``wanted``."""
    mask = np.isin(months, wanted)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [np.arange(a, b) for a, b in zip(edges[::2], edges[1::2])]


def _pooled_autocorr(x: np.ndarray, blocks: list[np.ndarray], lag: int) -> float:
    """Pearson correlation of the pairs (x[i], x[i + lag]) with both ends in one block."""
    a = np.concatenate([x[b[:-lag]] for b in blocks if len(b) > lag])
    c = np.concatenate([x[b[lag:]] for b in blocks if len(b) > lag])
    return float(np.corrcoef(a, c)[0, 1])


def _spell_lengths(cold: np.ndarray, blocks: list[np.ndarray]) -> list[int]:
    """Lengths of the runs of consecutive True days within each block."""
    out = []
    for b in blocks:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], cold[b].astype(int), [0]])))
        out += list(edges[1::2] - edges[::2])
    return out


def winter_statistics(frame: pd.DataFrame, months: tuple[int, ...] = WINTER_MONTHS) -> dict[str, float]:
    """The statistics of :data:`STATISTICS` of a weather frame over ``months``.

    Parameters
    ----------
    frame : pandas.DataFrame
        A weather frame of one whole year (35 040 15-min intervals, see :mod:`vexcite.weather`), with
        ``attrs`` ``lat``, ``lon`` [deg], ``utc_offset`` [h] and, optionally, ``altitude`` [m] (every
        reader and the generator set them).
    months : tuple of int, default (12, 1, 2)
        The months (1-12) the statistics are computed over. Differences and autocorrelations use only
        pairs inside one contiguous run of these months (January-February and December of a year are
        two runs).

    Returns
    -------
    dict
        ``{key: value}`` for every statistic of :data:`STATISTICS` (units there). Anomalies are taken
        from each month's mean; ``cold_spell_days`` is 0 where no day is below 0 degC.

    Raises
    ------
    ValueError
        If ``frame`` is not a whole-year weather frame, lacks its location, or ``months`` is not a
        non-empty tuple of distinct months.
    """
    check_weather_frame(frame)
    if len(frame) != 8760 * 4:
        raise ValueError(f"frame must hold one whole year (35040 15-min intervals), got {len(frame)} rows")
    if (not isinstance(months, tuple) or not months or len(set(months)) != len(months)
            or any(not isinstance(m, (int, np.integer)) or not 1 <= m <= 12 for m in months)):
        raise ValueError(f"months must be a non-empty tuple of distinct months 1-12, got {months!r}")
    a = frame.attrs
    hourly = frame[["T_out", "Q_glo", "Q_dif"]].to_numpy(float).reshape(8760, 4, 3).mean(1)
    T, ghi, dhi = hourly[:, 0], hourly[:, 1], hourly[:, 2]
    ghi_cs, ext = hourly_sky(frame)
    month_h = frame.index.month.to_numpy()[::4]
    month_d = month_h[::24]
    h_blocks, d_blocks = _blocks(month_h, months), _blocks(month_d, months)
    hours = np.concatenate(h_blocks)
    days = np.concatenate(d_blocks)
    T_day = T.reshape(365, 24).mean(1)
    ghi_day = ghi.reshape(365, 24).mean(1)
    ext_day = ext.reshape(365, 24).mean(1)
    # anomalies from each month's mean (hourly and daily)
    T_anom = T - pd.Series(T).groupby(month_h).transform("mean").to_numpy()
    Td_anom = T_day - pd.Series(T_day).groupby(month_d).transform("mean").to_numpy()
    Gd_anom = ghi_day - pd.Series(ghi_day).groupby(month_d).transform("mean").to_numpy()
    d_hour = np.concatenate([np.diff(T[b]) for b in h_blocks])
    d_day = np.concatenate([np.diff(T_day[b]) for b in d_blocks])
    d_ghi = np.concatenate([np.diff(ghi_day[b]) for b in d_blocks])
    kd = ghi_day[days] / np.maximum(ext_day[days], 1e-9)
    daylight = hours[ghi_cs[hours] > DAYLIGHT_CLEAR_SKY_WM2]
    spells = _spell_lengths(T_day < 0.0, d_blocks)
    out = {
        "T_mean": float(T[hours].mean()),
        "T_sd": float(T[hours].std(ddof=1)),
        "dT_hour_sd": float(d_hour.std(ddof=1)),
        "dT_day_sd": float(d_day.std(ddof=1)),
        **{f"acf_{lag}h": _pooled_autocorr(T_anom, h_blocks, lag) for lag in ACF_LAGS_H},
        "cold_spell_days": float(np.mean(spells)) if spells else 0.0,
        "ghi_day_change": float(d_ghi.std(ddof=1) / ghi_day[days].mean()),
        "kd_p10": float(np.quantile(kd, 0.1)),
        "kd_p50": float(np.quantile(kd, 0.5)),
        "kd_p90": float(np.quantile(kd, 0.9)),
        "above_clear_pct": float(100.0 * np.mean(ghi[daylight] > ghi_cs[daylight])),
        "ghi_max": float(ghi[hours].max()),
        "diffuse_fraction": float(dhi[hours].sum() / ghi[hours].sum()),
        "corr_T_ghi": float(np.corrcoef(Td_anom[days], Gd_anom[days])[0, 1]),
    }
    return out


def realism_table(reference: pd.DataFrame, generated: pd.DataFrame) -> pd.DataFrame:
    """Generated years against the typical-year files, per city and statistic.

    Parameters
    ----------
    reference : pandas.DataFrame
        One row per city: a ``city`` column and one column per key of :data:`STATISTICS` (the
        typical-year file's :func:`winter_statistics`).
    generated : pandas.DataFrame
        One row per city and generated year: ``city``, ``year`` and the same columns.

    Returns
    -------
    pandas.DataFrame
        One row per city and statistic: ``city``, ``statistic`` (its key), ``label``, ``row`` (its
        :attr:`RealismStatistic.row_name`), ``unit``,
        ``typical_year``, ``generated_mean``, ``generated_min``, ``generated_max``, ``tolerance``
        (as text), ``allowed`` (the allowed absolute difference) and ``within`` (bool).

    Raises
    ------
    ValueError
        If a statistic's column is missing, or a city of ``generated`` has no reference row.
    """
    keys = [s.key for s in STATISTICS]
    for name, df in (("reference", reference), ("generated", generated)):
        missing = [k for k in ["city", *keys] if k not in df.columns]
        if missing:
            raise ValueError(f"{name} lacks the columns {missing}")
    ref = reference.set_index("city")
    absent = sorted(set(generated["city"]) - set(ref.index))
    if absent:
        raise ValueError(f"generated has cities without a typical-year row: {absent}")
    rows = []
    for city, g in generated.groupby("city", sort=False):
        for s in STATISTICS:
            r, v = float(ref.loc[city, s.key]), g[s.key].to_numpy(float)
            rows.append({"city": city, "statistic": s.key, "label": s.label, "row": s.row_name, "unit": s.unit,
                         "typical_year": r,
                         "generated_mean": float(v.mean()), "generated_min": float(v.min()),
                         "generated_max": float(v.max()), "tolerance": s.tolerance_text,
                         "allowed": s.allowed(r), "within": s.within(float(v.mean()), r)})
    return pd.DataFrame(rows)


def typical_year_statistics(folder: str | Path | None = None) -> pd.DataFrame:
    """The :func:`winter_statistics` of each city's typical-year file, one row per city.

    Parameters
    ----------
    folder : str or path, optional
        A folder of ``<City>.mos`` (or ``<City>.epw``) typical-year files, e.g. a BuilDa clone's
        ``resources/weatherFiles``. None: the committed numbers (:data:`COMMITTED_STATISTICS`).

    Returns
    -------
    pandas.DataFrame
        ``city`` and one column per statistic of :data:`STATISTICS`, in the order of
        :data:`~vexcite.weather.cities.CITIES`; ``attrs["source"]`` says where the numbers come from
        (the folder, or the committed table).

    Raises
    ------
    FileNotFoundError
        ``folder`` is not a folder or lacks a city's file.
    """
    from vexcite.weather.folders import read_typical_year

    if folder is None:
        out = pd.read_csv(COMMITTED_STATISTICS)
        out.attrs["source"] = f"the committed statistics of the typical-year files ({COMMITTED_STATISTICS.name})"
        return out
    d = Path(folder)
    rows = [{"city": city, **winter_statistics(read_typical_year(d, city))} for city in CITIES]
    out = pd.DataFrame(rows)
    out.attrs["source"] = f"the typical-year files in {d}"
    return out


if __name__ == "__main__":  # python -m vexcite.weather.realism <folder>: write the committed statistics
    if len(sys.argv) != 2:
        raise SystemExit("usage: python -m vexcite.weather.realism <folder of the typical-year files>")
    typical_year_statistics(sys.argv[1]).to_csv(COMMITTED_STATISTICS, index=False, float_format="%.6g")
    print(f"wrote {COMMITTED_STATISTICS}")
