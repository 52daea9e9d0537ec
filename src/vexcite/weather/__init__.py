"""Weather: the eight cities, a seeded weather generator, EPW/.mos readers and facade irradiance.

Every weather source ends up as the same *weather frame*: a pandas DataFrame with one row per
15-min interval (:data:`STEP_S`) of the reference year (:data:`REFERENCE_YEAR`, non-leap, local
standard time, no DST), indexed by the interval's start time, with the interval means ``T_out``
[degC] dry-bulb, ``Q_dir`` [W/m2] direct normal (DNI), ``Q_dif`` [W/m2] diffuse horizontal (DHI),
``Q_glo`` [W/m2] global horizontal (GHI). The frame carries its city in ``frame.attrs["city"]``
(and latitude, longitude, altitude, UTC offset, source). See the book's Methods page, *Weather*.

The package, by job (as pvlib splits ``iotools`` / ``solarposition`` / ``irradiance``):

- :mod:`vexcite.weather.cities`: the cities' figures and monthly climate (package data);
- :mod:`vexcite.weather.frames`: the 15-min grid, calendar, slicing, values within an interval;
- :mod:`vexcite.weather.io`: the reference reader (hourly table -> weather frame), the ``.mos``
  reader and writer;
- :mod:`vexcite.weather.epw`: the EPW reader (by the file's calendar; leap days dropped, short
  gaps of missing values filled) and writer;
- :mod:`vexcite.weather.generator`: weather years generated from a city's monthly figures;
- :mod:`vexcite.weather.realism`: winter statistics that hold generated years to the typical-year files;
- :mod:`vexcite.weather.solar`: solar position, the Perez sky model, facade irradiance, CorG.

Everything listed in ``__all__`` here can be imported from :mod:`vexcite.weather` directly.
"""

from vexcite.weather.cities import CITIES, city_info, city_table, monthly_climate
from vexcite.weather.frames import (IRRADIANCE_MAX, REFERENCE_YEAR, SECONDS_PER_YEAR, STEP_S, STEPS_PER_YEAR,
                                    T_OUT_RANGE, WEATHER_COLUMNS, check_period, check_timestamp, check_timestamps,
                                    check_weather_frame, interval_slopes, slice_weather, year_index, year_positions)
from vexcite.weather.generator import (WEATHER_REVISION, WEATHER_REVISIONS, check_revision, clear_synthetic_cache,
                                       lag1_autocorr, synthetic_hourly, synthetic_weather)
from vexcite.weather.epw import MAX_FILLED_GAP_H, WeatherFileWarning, read_epw, write_epw
from vexcite.weather.io import WeatherFileError, check_hourly_table, read_mos, weather_from_hourly, write_mos
from vexcite.weather.solar import cor_g, cor_g_coefficients, facade_irradiance, solar_position

__all__ = [
    # the grid
    "REFERENCE_YEAR",
    "SECONDS_PER_YEAR",
    "STEP_S",
    "STEPS_PER_YEAR",
    "WEATHER_COLUMNS",
    "year_index",
    "year_positions",
    "slice_weather",
    "interval_slopes",
    "check_weather_frame",
    "check_period",
    "check_timestamp",
    "check_timestamps",
    "T_OUT_RANGE",
    "IRRADIANCE_MAX",
    # cities
    "CITIES",
    "city_info",
    "city_table",
    "monthly_climate",
    # files
    "WeatherFileError",
    "WeatherFileWarning",
    "MAX_FILLED_GAP_H",
    "check_hourly_table",
    "weather_from_hourly",
    "read_mos",
    "read_epw",
    "write_mos",
    "write_epw",
    # generator
    "WEATHER_REVISION",
    "WEATHER_REVISIONS",
    "check_revision",
    "synthetic_weather",
    "synthetic_hourly",
    "lag1_autocorr",
    "clear_synthetic_cache",
    # sun and facades
    "solar_position",
    "facade_irradiance",
    "cor_g",
    "cor_g_coefficients",
]
