"""The plant's own model as an affine predictor: the oracle MPC (beyond the paper).

With the simulator's exact discrete model (``x+ = Ad x + Bw w + b u``, ``T = x[0]``), the true
state and a perfect weather forecast, the temperature at the end of horizon interval k is

``T_hat_k = sum_{j<=k} h_{k-j} u_j + c_k``,  ``h_m = e0' Ad^m b``,
``c_k = e0' (Ad^{k+1} x0 + sum_{j<=k} Ad^{k-j} Bw w_j)``,

so the MPC with this predictor is the QP of :mod:`vexcite.mpc.qp` with a Toeplitz G. Its cost is
the lower bound any model-based MPC can reach under the objective.
"""

from __future__ import annotations

import numpy as np

from vexcite.sim.model import N_EXO

__all__ = ["PlantModel"]


class PlantModel:
    """Affine horizon prediction of the plant for the simulator's buildings."""

    def __init__(self, simulator, horizon: int = 48):
        d = simulator.disc
        self.Ad, self.Bw, self.b = d.Ad, d.Bd[:, :, :N_EXO], d.Bd[:, :, N_EXO]
        self.H = int(horizon)
        N = self.Ad.shape[0]
        h = np.zeros((N, self.H))
        v = self.b.copy()
        for m in range(self.H):
            h[:, m] = v[:, 0]
            v = np.einsum("nij,nj->ni", self.Ad, v)
        self.h = h
        i, j = np.tril_indices(self.H)
        G = np.zeros((N, self.H, self.H))
        G[:, i, j] = h[:, i - j]
        self.G = G

    def affine(self, x0: np.ndarray, w_future: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G, c) for the states ``x0`` (N, 11) and the exogenous inputs ``w_future`` (N, H, 8)."""
        x = np.asarray(x0, float).copy()
        c = np.zeros((x.shape[0], self.H))
        for k in range(self.H):
            x = np.einsum("nij,nj->ni", self.Ad, x) + np.einsum("nij,nj->ni", self.Bw, w_future[:, k])
            c[:, k] = x[:, 0]
        return self.G, c
