"""MPC with an affine predictor as one convex QP for all buildings, solved by OSQP (paper §2.4;
see the book's Methods page, *MPC*).

For a predictor that is affine in the future heating signal, ``T_hat = G u + c`` (the online linear
model, or the plant's own model for the oracle), the objective of :mod:`vexcite.mpc.objective` is
a convex QP in ``z = [u, eps]`` per building with explicit slacks:

    minimise   w0 |eps|^2 + w1 |u|^2 + w2 |D u - e0 u_prev|^2
    subject to 0 <= u <= 1,  eps >= 0,  G u + eps >= T_low - c,  -G u + eps >= c - T_up.

All buildings form one block-diagonal problem (one OSQP solve per MPC step, no Python loop over
buildings); the sparsity pattern is fixed (G's full lower triangle), so a refitted model only
updates the matrix values, and every solve is warm-started from the previous one. Fail-safe: a
row whose predictor is not finite falls back alone, a solve that does not reach ``solved`` (or
raises) makes every row fall back; the fallback holds the previous heating signal (or the plan the
caller passes), is always finite and in [0, 1], and is counted per row.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from vexcite.checks import finite_array, integer, real_number
from vexcite.mpc.objective import Weights, band_rows

__all__ = ["QPMPC", "OSQPBlock"]


class QPMPC:
    """Batched QP-based MPC for ``n`` buildings over ``horizon`` steps.

    ``rows_per_solve`` (None: all ``n``): the buildings are solved as independent OSQP problems of
    at most this many buildings each. OSQP's termination test is global over one problem, so one
    problem of many buildings iterates until its slowest building has converged; problems of a few
    buildings each stop at their own pace (measured on chapter 12's 224 rows: 8 per problem ~2.5x
    faster than one problem, every cost within 1e-5 relative; ``benchmarks/qp.py``). The default
    stays one problem, as every stored result of chapters 4-11 was computed. A problem that does
    not solve makes only its own buildings fall back. The other parameters are :class:`OSQPBlock`'s.
    """

    def __init__(self, n: int, horizon: int = 48, weights: Weights = Weights(), *, rows_per_solve: int | None = None,
                 **osqp_settings):
        n = integer("n", n, lo=1)
        size = n if rows_per_solve is None else integer("rows_per_solve", rows_per_solve, lo=1)
        self.n, self.H, self.w = n, integer("horizon", horizon, lo=1), weights
        self.blocks = [(slice(a, min(n, a + size)), OSQPBlock(min(n, a + size) - a, horizon, weights, **osqp_settings))
                       for a in range(0, n, size)]

    @property
    def n_fallback(self) -> int:
        """Rows (building-steps) that fell back."""
        return sum(b.n_fallback for _, b in self.blocks)

    @property
    def n_solves(self) -> int:
        """Solves (of the whole batch)."""
        return self.blocks[0][1].n_solves

    @property
    def last_solution(self) -> np.ndarray | None:
        """The last solve's ``[u, eps]`` of every building (N, 2, H), or None where a block fell back."""
        parts = [b.last_solution for _, b in self.blocks]
        return None if any(z is None for z in parts) else np.concatenate(parts)

    def solve(self, G, c, T_low, T_up, u_prev, u_fallback=None) -> tuple[np.ndarray, dict]:
        """Optimal plans (N, H) and info for the predictor ``T_hat = G u + c`` (see
        :meth:`OSQPBlock.solve`; ``info["status"]`` is the blocks' statuses joined where they differ,
        ``iterations`` the most any block took)."""
        if len(self.blocks) == 1:
            return self.blocks[0][1].solve(G, c, T_low, T_up, u_prev, u_fallback)
        N, H = self.n, self.H
        G, c = np.asarray(G, float), np.asarray(c, float)
        if G.shape != (N, H, H) or c.shape != (N, H):
            raise ValueError(f"G must be ({N}, {H}, {H}) and c ({N}, {H}); got {G.shape}, {c.shape}")
        T_low, T_up = band_rows("T_low", T_low, N, H), band_rows("T_up", T_up, N, H)
        u_prev = finite_array("u_prev", np.asarray(u_prev, float).reshape(-1), shape=(N,), lo=0.0, hi=1.0)
        if u_fallback is not None and np.shape(u_fallback) != (N, H):
            raise ValueError(f"u_fallback must have shape ({N}, {H}), got {np.shape(u_fallback)}")
        plans, fb, statuses, secs, its = [], [], [], 0.0, 0
        for sl, block in self.blocks:
            plan, info = block.solve(G[sl], c[sl], T_low[sl], T_up[sl], u_prev[sl],
                                     None if u_fallback is None else np.asarray(u_fallback, float)[sl])
            plans.append(plan)
            fb.append(np.broadcast_to(np.asarray(info["fallback"], bool), (sl.stop - sl.start,)))
            statuses.append(info["status"])
            secs += info["seconds"]
            its = max(its, info.get("iterations", 0))
        status = statuses[0] if len(set(statuses)) == 1 else "; ".join(dict.fromkeys(statuses))
        return np.concatenate(plans), {"status": status, "fallback": np.concatenate(fb), "seconds": secs,
                                       "iterations": its}


class OSQPBlock:
    """One OSQP problem for ``n`` buildings over ``horizon`` steps (the block-diagonal QP of the
    module docstring); :class:`QPMPC` holds one or several."""

    def __init__(self, n: int, horizon: int = 48, weights: Weights = Weights(), *,
                 eps_abs: float = 1e-5, eps_rel: float = 1e-5, max_iter: int = 10000,
                 polish: bool = True):
        import osqp

        n, horizon = integer("n", n, lo=1), integer("horizon", horizon, lo=1)
        if not isinstance(weights, Weights):
            raise TypeError(f"weights must be a Weights, got {type(weights).__name__}")
        eps_abs = real_number("eps_abs", eps_abs, lo=0.0, lo_open=True)
        eps_rel = real_number("eps_rel", eps_rel, lo=0.0, lo_open=True)
        max_iter = integer("max_iter", max_iter, lo=1)
        self.n, self.H, self.w = n, horizon, weights
        H, N = self.H, self.n
        nz = 2 * H
        # --- objective (constant)
        D = sp.eye(H, format="csc") - sp.eye(H, k=-1, format="csc")
        Pu = 2 * (weights.w1 * sp.eye(H) + weights.w2 * (D.T @ D))
        Pe = 2 * weights.w0 * sp.eye(H)
        # tiny regularisation keeps P positive definite when a weight is zero
        Pb = sp.block_diag([Pu, Pe]) + 1e-9 * sp.eye(nz)
        P = sp.triu(sp.block_diag([Pb] * N), format="csc")
        # --- constraint pattern, fixed: per building rows [u bounds; eps >= 0; lower; upper]
        rows, cols, self._tri = [], [], np.tril_indices(H)
        ti, tj = self._tri
        ntri = len(ti)
        for b in range(N):
            r0, c0 = b * 4 * H, b * nz
            # identity on u, identity on eps
            rows += [r0 + np.arange(H), r0 + H + np.arange(H)]
            cols += [c0 + np.arange(H), c0 + H + np.arange(H)]
            # lower constraint: G (lower triangle) and I
            rows += [r0 + 2 * H + ti, r0 + 2 * H + np.arange(H)]
            cols += [c0 + tj, c0 + H + np.arange(H)]
            # upper constraint: -G and I
            rows += [r0 + 3 * H + ti, r0 + 3 * H + np.arange(H)]
            cols += [c0 + tj, c0 + H + np.arange(H)]
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self._per_b = 2 * H + 2 * (ntri + H)
        ids = np.arange(1, len(rows) + 1, dtype=float)
        A = sp.csc_matrix((ids, (rows, cols)), shape=(N * 4 * H, N * nz))
        self._perm = (A.data - 1).astype(np.int64)  # CSC position -> COO position
        self._A_shape = A.shape
        self._A = A
        self._G = None
        self._prob = osqp.OSQP()
        self._settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter, polishing=polish,
                              warm_starting=True, verbose=False)
        self._P = P
        self._setup = False
        self._last_z = None
        #: rows (building-steps) that fell back, and solves
        self.n_fallback = 0
        self.n_solves = 0
        self._iterations = 0

    @property
    def last_solution(self) -> np.ndarray | None:
        """The last solve's ``[u, eps]`` of every building (n, 2, H), or None where it fell back."""
        return None if self._last_z is None else self._last_z.reshape(self.n, 2, self.H)

    def _coo_values(self, G: np.ndarray) -> np.ndarray:
        H, N = self.H, self.n
        ti, tj = self._tri
        g = G[:, ti, tj]  # (N, ntri)
        one = np.ones((N, H))
        vals = np.concatenate([one, one, g, one, -g, one], axis=1)  # per building, COO order
        return vals.ravel()

    def solve(self, G, c, T_low, T_up, u_prev, u_fallback=None) -> tuple[np.ndarray, dict]:
        """Optimal plans (N, H) and info for the predictor ``T_hat = G u + c``.

        Parameters
        ----------
        G : array (N, H, H)
            Sensitivity of the predicted temperatures to the plan [K per unit u].
        c : array (N, H)
            Predicted temperatures under u = 0 [degC].
        T_low, T_up : array (H,) or (N, H)
            Comfort band [degC], finite, ``T_low <= T_up``.
        u_prev : array (N,)
            Last applied heating signal [-], finite.
        u_fallback : array (N, H), optional
            Plans for the rows that fall back (default: hold ``u_prev``); non-finite entries hold
            ``u_prev`` too.

        Returns
        -------
        plan : ndarray (N, H)
            In [0, 1], always finite.
        info : dict
            ``status`` (OSQP's), ``fallback`` (N,) bool: the rows whose plan is the fallback, because
            their predictor is not finite (those rows alone) or the solve failed (all rows);
            ``seconds``; ``iterations`` where solved.

        Raises
        ------
        ValueError
            If a shape is wrong, the band or ``u_prev`` is not finite, or ``T_low > T_up``.
        """
        N, H = self.n, self.H
        G = np.asarray(G, float)
        c = np.asarray(c, float)
        if G.shape != (N, H, H) or c.shape != (N, H):
            raise ValueError(f"G must be ({N}, {H}, {H}) and c ({N}, {H}); got {G.shape}, {c.shape}")
        T_low, T_up = band_rows("T_low", T_low, N, H), band_rows("T_up", T_up, N, H)
        if np.any(T_low > T_up):
            raise ValueError("comfort band has T_low > T_up")
        u_prev = finite_array("u_prev", np.asarray(u_prev, float).reshape(-1), shape=(N,), lo=0.0, hi=1.0)
        hold = np.repeat(u_prev[:, None], H, axis=1)
        if u_fallback is not None:
            u_fallback = np.asarray(u_fallback, float)
            if u_fallback.shape != (N, H):
                raise ValueError(f"u_fallback must have shape ({N}, {H}), got {u_fallback.shape}")
        fallback_plan = hold if u_fallback is None else np.where(np.isfinite(u_fallback), u_fallback, hold)
        # rows whose predictor is not finite fall back alone: a neutral row (G = 0, c inside the
        # band) stands in for them in the solve, so the other rows' problem is unchanged
        bad = ~(np.isfinite(G).all(axis=(1, 2)) & np.isfinite(c).all(axis=1))
        if bad.any():
            G, c = G.copy(), c.copy()
            G[bad], c[bad] = 0.0, T_low[bad]
        q = np.zeros((N, 2 * H))
        q[:, 0] = -2.0 * self.w.w2 * u_prev
        inf = np.inf
        l = np.concatenate([np.zeros((N, H)), np.zeros((N, H)), T_low - c, c - T_up], axis=1).ravel()
        u = np.concatenate([np.ones((N, H)), np.full((N, H), inf), np.full((N, H), inf),
                            np.full((N, H), inf)], axis=1).ravel()
        t0 = time.perf_counter()
        status = "all rows non-finite" if bad.all() else "not solved"
        z = None
        if not bad.all():
            try:
                z, status = self._solve_osqp(G, q, l, u)
            except (ValueError, RuntimeError, ArithmeticError) as e:  # OSQP's own failures
                status, z = f"OSQP error: {e}", None
        dt = time.perf_counter() - t0
        self.n_solves += 1
        if z is None:
            self.n_fallback += N
            self._last_z = None
            return np.clip(fallback_plan, 0.0, 1.0), {"status": status, "fallback": np.ones(N, bool), "seconds": dt}
        self._last_z = z
        plan = np.clip(z.reshape(N, 2, H)[:, 0, :], 0.0, 1.0)
        if bad.any():
            plan[bad] = np.clip(fallback_plan[bad], 0.0, 1.0)
            self.n_fallback += int(bad.sum())
        return plan, {"status": status, "fallback": bad, "seconds": dt, "iterations": self._iterations}

    def _solve_osqp(self, G, q, l, u) -> tuple[np.ndarray | None, str]:
        """One OSQP solve (set up on the first call, updated and warm-started after): the solution
        where solved (or solved inaccurately) and finite, else None; and the status."""
        N, H = self.n, self.H
        Ax = self._coo_values(G)[self._perm]
        if not self._setup:
            A = sp.csc_matrix((Ax, self._A.indices, self._A.indptr), shape=self._A_shape)
            self._prob.setup(self._P, q.ravel(), A, l, u, **self._settings)
            self._setup = True
        else:
            if self._G is None or not np.array_equal(G, self._G):
                self._prob.update(q=q.ravel(), l=l, u=u, Ax=Ax)
            else:
                self._prob.update(q=q.ravel(), l=l, u=u)
            if self._last_z is not None:
                zs = self._last_z.reshape(N, 2, H)
                zs = np.concatenate([zs[:, :, 1:], zs[:, :, -1:]], axis=2)  # shift the plans
                self._prob.warm_start(x=zs.ravel())
        self._G = G.copy()
        res = self._prob.solve(raise_error=False)
        self._iterations = int(res.info.iter)
        if res.info.status_val in (1, 2) and res.x is not None and np.all(np.isfinite(res.x)):
            return np.asarray(res.x), str(res.info.status)
        return None, str(res.info.status)
