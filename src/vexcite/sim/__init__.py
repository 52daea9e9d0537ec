"""Building simulation: the VDI 6007-1 FourElements model of BuilDa, batched and exact.

- :mod:`vexcite.sim.model`: thermal network -> 11-state linear model, exact discretisation for
  inputs linear in time over the step.
- :mod:`vexcite.sim.simulator`: :class:`Simulator` (N buildings together, 15-min steps, 90 s
  sub-steps for control laws, state save/restore) and :func:`simulate`; :mod:`vexcite.sim.checks`:
  the checks of their inputs (buildings, heating signal) that the FMU runner shares;
  :mod:`vexcite.sim.fused`: the P and PI laws evaluated inside the simulator's sub-step loop,
  to the bit as if called.
- :mod:`vexcite.sim.plant`: the plant of a closed loop (the built-in simulator or a building FMU).
- :mod:`vexcite.sim.fmu`: :class:`~vexcite.sim.fmu.FMUBuilding` (any FMI 2.0 co-simulation FMU
  through fmpy behind the same interface; the BuilDa mapping) and
  :func:`~vexcite.sim.fmu.export_fmu` (this model as an FMU, with pythonfmu). Imported on demand.
"""

#: revision of the simulated physics: raised whenever a change alters simulated temperatures, so
#: that results stored before it are not taken for results of the new physics (artifact keys hold it).
#: 2: the reference FMU's irradiance chain (no horizon cut-off, its Perez model) and solar formulas.
#: 3: the weather inputs vary linearly within each 15-min interval (mean and linear part, exact
#:    discretisation for linear inputs, also per 90 s sub-step) instead of being held at their means.
PHYSICS_REVISION = 3

from vexcite.sim.model import INPUTS, STATES, Discrete, StateSpace, discretize, state_space
from vexcite.sim.simulator import SimulationResult, Simulator, exogenous_inputs, simulate

__all__ = ["PHYSICS_REVISION", "INPUTS", "STATES", "Discrete", "StateSpace", "discretize", "state_space",
           "SimulationResult", "Simulator", "exogenous_inputs", "simulate"]
