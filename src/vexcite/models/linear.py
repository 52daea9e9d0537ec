"""The online linear model of the paper's benchmark (§2.4, after Stoffel et al.).

Multi-linear regression of the temperature at the end of interval k on lags of the inputs:

``T_{k+1} = b0 + sum_{i<6} a_i u_{k-i} + sum_{i<3} c_i T_out,k-i + sum_{i<4} d_i Q_dir,k-i
+ sum_{i<4} e_i Q_dif,k-i + f T_k``

(lag 0 is the current interval; T_k is the last measured temperature), fitted by least squares with
an intercept on the last 12 days, per building, batched (SVD pseudo-inverse of each building's
design matrix). Rolled out over the horizon with its own predictions fed back for T, the prediction
is affine in the future u: ``T_hat = G u + c`` with G lower triangular, so its MPC is a convex QP.

Series follow the logging convention of :mod:`vexcite.sim.simulator`: row k holds interval k's
u and weather and ``T[k]``, the temperature at its end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LAGS", "ARXModel", "fit_arx", "arx_design", "arx_predict_fn"]

#: number of lags per input (lag 0 = the current interval)
LAGS = {"u": 6, "T_out": 3, "Q_dir": 4, "Q_dif": 4, "T": 1}
N_PARAMS = 1 + sum(LAGS.values())
MAXLAG = max(LAGS.values())


def arx_design(series: dict[str, np.ndarray], k: np.ndarray) -> np.ndarray:
    """Design rows for targets ``T[k]`` (N, len(k), 19): [1, u_k..u_k-5, T_out.., Q_dir.., Q_dif.., T[k-1]]."""
    N = series["u"].shape[0]
    cols = [np.ones((N, len(k)))]
    for name in ("u", "T_out", "Q_dir", "Q_dif"):
        for i in range(LAGS[name]):
            cols.append(series[name][:, k - i])
    cols.append(series["T"][:, k - 1])
    return np.stack(cols, axis=2)


@dataclass
class ARXModel:
    """Fitted coefficients ``theta`` (N, 19) in the column order of :func:`arx_design`."""

    theta: np.ndarray

    def rollout_matrices(self, past: dict[str, np.ndarray], future: dict[str, np.ndarray],
                         horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """Affine horizon prediction ``T_hat = G u + c``.

        ``past``: the last rows of the series, each (N, >= MAXLAG) with the most recent last
        (``T`` last = the temperature now); ``future``: weather (N, H) per name for the H future
        intervals. Returns G (N, H, H) (lower triangular, diagonal included) and c (N, H).
        """
        th = self.theta
        N = th.shape[0]
        H = horizon
        o = 1
        a = th[:, o:o + 6]; o += 6
        cT = th[:, o:o + 3]; o += 3
        d = th[:, o:o + 4]; o += 4
        e = th[:, o:o + 4]; o += 4
        f = th[:, o]
        # exogenous part of each step (past u included), then feedback of T
        c = np.zeros((N, H))
        G = np.zeros((N, H, H))
        Tprev_c = past["T"][:, -1].copy()
        Tprev_G = np.zeros((N, H))
        for k in range(H):
            ck = th[:, 0].copy()
            Gk = np.zeros((N, H))
            for i in range(6):
                j = k - i
                if j >= 0:
                    Gk[:, j] += a[:, i]
                else:
                    ck += a[:, i] * past["u"][:, j]
            for name, coef, n in (("T_out", cT, 3), ("Q_dir", d, 4), ("Q_dif", e, 4)):
                for i in range(n):
                    j = k - i
                    ck += coef[:, i] * (future[name][:, j] if j >= 0 else past[name][:, j])
            ck += f * Tprev_c
            Gk += f[:, None] * Tprev_G
            c[:, k], G[:, k] = ck, Gk
            Tprev_c, Tprev_G = ck, Gk
        return G, c

    def predict(self, past, future, u) -> np.ndarray:
        G, c = self.rollout_matrices(past, future, u.shape[1])
        return np.einsum("nij,nj->ni", G, u) + c


def fit_arx(series: dict[str, np.ndarray], end: int, n_samples: int) -> ARXModel:
    """Least-squares fit on the ``n_samples`` targets ``T[end - n_samples .. end - 1]`` (N buildings).

    ``series``: arrays (N, K) of ``T``, ``u``, ``T_out``, ``Q_dir``, ``Q_dif``.
    """
    k = np.arange(end - n_samples, end)
    if k[0] < MAXLAG:
        raise ValueError(f"not enough history: the fit needs {MAXLAG} rows before its first target")
    X = arx_design(series, k)
    y = series["T"][:, k]
    theta = np.einsum("nij,nj->ni", np.linalg.pinv(X, rcond=1e-10), y)
    return ARXModel(theta=theta)


def arx_predict_fn(theta: np.ndarray):
    """A ``predict_fn`` for :func:`vexcite.evaluation.prediction_mae`: windows (building-major) ->
    T_hat with each building's ARX coefficients ``theta`` (N, 19)."""
    theta = np.asarray(theta, float)

    def f(lb, fw, u):
        n = len(lb) // theta.shape[0]
        th = np.repeat(theta, n, axis=0)
        past = {"T": lb[:, -8:, 0], "T_out": lb[:, -8:, 1], "Q_dir": lb[:, -8:, 2], "Q_dif": lb[:, -8:, 3],
                "u": lb[:, -8:, 4]}
        fut = {"T_out": fw[:, :, 0], "Q_dir": fw[:, :, 1], "Q_dif": fw[:, :, 2]}
        return ARXModel(th).predict(past, fut, np.asarray(u, float))

    return f
