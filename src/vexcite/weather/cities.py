"""The eight cities and their climate figures (the package data in ``vexcite/data/climate``).

``cities.csv`` holds one row per city (station, position, UTC offset, design temperature);
``monthly.csv`` one row per city and month (temperature means, spread and persistence, irradiance
means), the calibration targets of the weather generator. ``data/climate/README.md`` describes
every column. See the book's Methods page, *Weather*.
"""

from __future__ import annotations

import functools
from pathlib import Path

import pandas as pd

__all__ = ["CLIMATE_DIR", "CITIES", "city_table", "city_info", "check_city", "monthly_climate", "joint_climate"]

#: Folder of the climate figures inside the installed package.
CLIMATE_DIR = Path(__file__).resolve().parent.parent / "data" / "climate"


@functools.lru_cache(maxsize=None)
def city_table() -> pd.DataFrame:
    """Figures of the eight cities, one row each (``cities.csv``), indexed by city name.

    Returns
    -------
    pandas.DataFrame
        Columns ``country``, ``station_wmo`` (str), ``source``, ``lat``, ``lon`` [deg], ``alt_m`` [m],
        ``utc_offset_h`` [h], ``design_temperature_C`` [degC] (the year's minimum hourly dry-bulb),
        ``annual_mean_T_C`` [degC], ``annual_GHI_kWh_m2`` [kWh/m2].
    """
    return pd.read_csv(CLIMATE_DIR / "cities.csv", dtype={"station_wmo": str}).set_index("city")


@functools.lru_cache(maxsize=None)
def _monthly() -> pd.DataFrame:
    return pd.read_csv(CLIMATE_DIR / "monthly.csv")


#: Names of the eight cities, in the order of ``cities.csv``.
CITIES: tuple[str, ...] = tuple(city_table().index)


def check_city(city: str) -> str:
    """Return ``city`` if it is one of :data:`CITIES`, else raise ``ValueError`` listing them."""
    if city not in CITIES:
        raise ValueError(f"city must be one of {list(CITIES)}, got {city!r}")
    return city


def city_info(city: str) -> dict:
    """Figures of one city (its row of :func:`city_table`) as a dict.

    Parameters
    ----------
    city : str
        One of :data:`CITIES`.

    Returns
    -------
    dict
        ``lat``, ``lon`` [deg], ``alt_m`` [m], ``utc_offset_h`` [h], ``country``, ``source``,
        ``station_wmo``, ``design_temperature_C``, ``annual_mean_T_C`` [degC] and
        ``annual_GHI_kWh_m2`` [kWh/m2].

    Raises
    ------
    ValueError
        If ``city`` is not one of :data:`CITIES`.
    """
    return city_table().loc[check_city(city)].to_dict()


def monthly_climate(city: str) -> pd.DataFrame:
    """Monthly climate figures of one city (``monthly.csv``).

    Parameters
    ----------
    city : str
        One of :data:`CITIES`.

    Returns
    -------
    pandas.DataFrame
        12 rows, index ``month`` 1..12; columns ``n_days``, ``T_mean_C``, ``T_daily_min_mean_C``,
        ``T_daily_max_mean_C`` [degC], ``T_dailymean_std_K`` [K],
        ``T_dailymean_anom_lag1_autocorr`` [-], ``GHI_mean_Wm2``, ``DNI_mean_Wm2``,
        ``DHI_mean_Wm2`` [W/m2], ``GHI_sum_kWh_m2`` [kWh/m2], ``HDD_base20_Kd`` [K d].

    Raises
    ------
    ValueError
        If ``city`` is not one of :data:`CITIES`.
    """
    return _rows_of(_monthly(), city)


@functools.lru_cache(maxsize=None)
def _joint() -> pd.DataFrame:
    return pd.read_csv(CLIMATE_DIR / "monthly_joint.csv")


def joint_climate(city: str) -> pd.DataFrame:
    """How temperature and irradiance move together in one city, month by month (``monthly_joint.csv``,
    see :mod:`vexcite.weather.joint_figures`).

    Parameters
    ----------
    city : str
        One of :data:`CITIES`.

    Returns
    -------
    pandas.DataFrame
        12 rows, index ``month`` 1..12; columns ``T_kd_daily_anom_corr`` [-] (correlation of daily
        temperature and daily clearness anomalies) and ``kd_daily_anom_lag1_autocorr`` [-], each within
        the month.

    Raises
    ------
    ValueError
        If ``city`` is not one of :data:`CITIES`.
    """
    return _rows_of(_joint(), city)


def _rows_of(table: pd.DataFrame, city: str) -> pd.DataFrame:
    """The 12 monthly rows of ``city`` in a per-city-and-month table, indexed by month."""
    check_city(city)
    return table[table.city == city].set_index("month").drop(columns="city")
