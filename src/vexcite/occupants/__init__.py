"""Occupants: households' internal gains and window openings, read from BuilDa or generated.

See :mod:`vexcite.occupants.profiles` for the occupancy frame (5-min rows of a year) and the
reader of BuilDa's household tables; the simulator takes occupancy frames as it takes weather
frames (:class:`vexcite.sim.Simulator`, ``occupants=``).
"""

from vexcite.occupants.profiles import (GAIN_MAX_W, OCCUPANCY_COLUMNS, PROFILE_STEP_S, PROFILE_STEPS_PER_YEAR,
                                        builda_households, check_occupancy_frame, empty_household, profile_index,
                                        read_builda_household)
from vexcite.occupants.generator import HOUSEHOLD_TYPES, HouseholdType, generate_household, household_type
from vexcite.occupants.statistics import hourly_means, profile_statistics, window_events
from vexcite.occupants.tables import read_modelica_table, write_modelica_table

__all__ = ["GAIN_MAX_W", "OCCUPANCY_COLUMNS", "PROFILE_STEP_S", "PROFILE_STEPS_PER_YEAR", "builda_households",
           "check_occupancy_frame", "empty_household", "profile_index", "read_builda_household",
           "read_modelica_table", "write_modelica_table", "HOUSEHOLD_TYPES", "HouseholdType", "generate_household",
           "household_type", "hourly_means", "profile_statistics", "window_events"]
