"""Building simulation: the VDI 6007-1 FourElements model of BuilDa, batched and exact.

- :mod:`vexcite.sim.model`: thermal network -> 11-state linear model, exact ZOH discretisation.
- :mod:`vexcite.sim.simulator`: :class:`Simulator` (N buildings together, 15-min steps, 90 s
  sub-steps for controllers, state save/restore) and :func:`simulate`.
- :mod:`vexcite.sim.fmu`: :class:`~vexcite.sim.fmu.FMUBuilding` (any FMI 2.0 co-simulation FMU
  through fmpy behind the same interface; the BuilDa mapping) and
  :func:`~vexcite.sim.fmu.export_fmu` (this model as an FMU, with pythonfmu). Imported on demand.
"""

from vexcite.sim.model import INPUTS, STATES, Discrete, StateSpace, discretize, state_space
from vexcite.sim.simulator import SimulationResult, Simulator, exogenous_inputs, simulate

__all__ = ["INPUTS", "STATES", "Discrete", "StateSpace", "discretize", "state_space",
           "SimulationResult", "Simulator", "exogenous_inputs", "simulate"]
