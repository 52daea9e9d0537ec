"""The plant's own model as an affine predictor: the oracle MPC (beyond the paper).

With the simulator's exact discrete model (``x+ = Ad x + Bw w + B1w s + b u``, ``T = x[0]``: ``w``
the exogenous inputs' interval means, ``s`` their linear parts within the interval, see
:mod:`vexcite.sim.model`), the true state and a perfect weather forecast, the temperature at the
end of horizon interval k is

``T_hat_k = sum_{j<=k} h_{k-j} u_j + c_k``,  ``h_m = e0' Ad^m b``,
``c_k = e0' (Ad^{k+1} x0 + sum_{j<=k} Ad^{k-j} (Bw w_j + B1w s_j))``,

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
        # means and linear parts together: [Bw, B1w] (N, 11, 16) against the simulator's w (.., 16)
        B1w = d.Bd1[:, :, :N_EXO] if d.Bd1 is not None else np.zeros_like(self.Bw)
        self.Bw_full = np.concatenate([self.Bw, B1w], axis=2)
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
        #: the 15-min response to a held internal gain (N, 11), where the simulator has occupants
        self.b_gain = getattr(simulator, "gain_step", None)

    def affine(self, x0: np.ndarray, w_future: np.ndarray,
               gains: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(G, c) for the states ``x0`` (N, 11) and the exogenous inputs ``w_future`` (N, H, 16 or 8).

        ``w_future`` is a slice of the simulator's ``w``: the interval means and the linear parts
        (16 columns); with 8 columns (means only) the inputs are taken as held over each interval.
        ``gains`` (N, H) [W]: the occupants' internal gains held over each interval (the simulator's
        :meth:`~vexcite.sim.Simulator.held_gains`), for a simulator with occupants.
        """
        w_future = np.asarray(w_future, float)
        m = w_future.shape[-1]
        if m not in (N_EXO, 2 * N_EXO):
            raise ValueError(f"w_future must have {2 * N_EXO} (means and linear parts) or {N_EXO} "
                             f"(means) columns, got {m}")
        # exogenous increment of every step at once, then the state recursion
        e = np.einsum("nij,nkj->nki", self.Bw_full[:, :, :m], w_future)
        if gains is not None:
            if self.b_gain is None:
                raise ValueError("gains given, but the simulator has no occupants (no gain_step)")
            e = e + np.asarray(gains, float)[:, :, None] * self.b_gain[:, None, :]
        x = np.asarray(x0, float).copy()
        c = np.zeros((x.shape[0], self.H))
        for k in range(self.H):
            x = np.einsum("nij,nj->ni", self.Ad, x) + e[:, k]
            c[:, k] = x[:, 0]
        return self.G, c
