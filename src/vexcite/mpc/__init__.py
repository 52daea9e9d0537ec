"""MPC: the objective, gradient MPC through neural predictors, QP MPC (OSQP) for affine
predictors (online linear model, oracle), the closed loop's controllers and the closed-loop runner.

- :mod:`vexcite.mpc.objective`: the objective of paper §2.2 and its weights;
- :mod:`vexcite.mpc.gradient`: :class:`GradientMPC` (paper §2.3.3);
- :mod:`vexcite.mpc.qp`, :mod:`vexcite.mpc.plant`: the QP MPC and the plant's own affine model;
- :mod:`vexcite.mpc.controllers`: the controllers of a closed loop and their protocol;
- :mod:`vexcite.mpc.cascade`: an inner loop at the sub-step under any MPC's plan (:class:`CascadeMPC`);
- :mod:`vexcite.mpc.loop`: :func:`run_closed_loop`; :mod:`vexcite.mpc.results`: its result and file.
"""

from vexcite.mpc.controllers import (ControllerKind, LinearMPC, LoopController, MPCController, MPCStep, NeuralMPC,
                                     OracleMPC, PIBaseline, StandardOperationBaseline, StandardOperationWarmup,
                                     StepContext, SubstepController)
from vexcite.mpc.cascade import CascadeMPC, InnerLoop, InnerReference
from vexcite.mpc.gradient import GradientMPC, GradientSettings
from vexcite.mpc.loop import LoopSettings, run_closed_loop
from vexcite.mpc.objective import Weights, cost_numpy, cost_torch, horizon_band
from vexcite.mpc.qp import QPMPC
from vexcite.mpc.results import LoopResult, load_loop, save_loop, split_copies

__all__ = ["GradientMPC", "GradientSettings", "LinearMPC", "LoopResult", "LoopSettings", "NeuralMPC",
           "OracleMPC", "PIBaseline", "StandardOperationBaseline", "StandardOperationWarmup", "run_closed_loop",
           "Weights", "cost_numpy", "cost_torch", "horizon_band", "QPMPC", "ControllerKind", "LoopController",
           "SubstepController", "MPCController", "MPCStep", "StepContext", "save_loop", "load_loop",
           "split_copies", "CascadeMPC", "InnerLoop", "InnerReference"]
