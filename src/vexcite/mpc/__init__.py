"""MPC: the objective, gradient MPC through neural predictors, QP MPC (OSQP) for affine
predictors (online linear model, oracle), and the closed-loop runner."""

from vexcite.mpc.gradient import GradientMPC, GradientSettings
from vexcite.mpc.loop import (LinearMPC, LoopResult, LoopSettings, NeuralMPC, OracleMPC, PIControl,
                              run_closed_loop)
from vexcite.mpc.objective import Weights, cost_numpy, cost_torch, horizon_band
from vexcite.mpc.qp import QPMPC

__all__ = ["GradientMPC", "GradientSettings", "LinearMPC", "LoopResult", "LoopSettings", "NeuralMPC",
           "OracleMPC", "PIControl", "run_closed_loop", "Weights", "cost_numpy", "cost_torch",
           "horizon_band", "QPMPC"]
