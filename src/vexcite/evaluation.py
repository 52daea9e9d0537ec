"""Evaluation (paper §2.4; see the book's Methods page, *Evaluation*): costs per building,
prediction MAE, relative improvements, and the per-target rows of the chapters' tables.

Cost accounting (checked against the paper's baselines):

- discomfort = sum over the 15-min sample instants t at the ends of the period's intervals of
  ``eps_t^2``, with ``eps_t = max(0, T_low(t) - T(t), T(t) - T_up(t))``;
- heating activity = sum over the intervals of the interval mean of u^2 (u^2 for an MPC that holds u;
  the mean over the 90 s values for P and PI);
- total = w0 discomfort + w1 heating activity; normalised = total / max(w0, w1).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd

from vexcite.checks import finite_array, integer, real_number
from vexcite.mpc.objective import Weights

__all__ = ["costs", "loop_totals", "COST_COLUMNS", "cost_rows", "comfort_violations", "relative_improvement", "bootstrap_ci", "bootstrap_ci_seeds",
           "Comparison", "compare",
           "prediction_mae", "prediction_bias", "prediction_errors", "torch_predict_fn"]

#: the cost columns of the per-target rows (:func:`cost_rows`), in the tables' order
COST_COLUMNS = ("total", "discomfort", "heating")


def costs(T, u2, T_low, T_up, weights: Weights = Weights(), ids=None) -> pd.DataFrame:
    """Per-building costs over a period (paper §2.4).

    Parameters
    ----------
    T : array_like, shape (N, K)
        Indoor air temperature of N buildings at the K sample instants (the ends of the period's
        15-min intervals) [degC].
    u2 : array_like, shape (N, K)
        Mean of the squared heating signal u^2 over each interval [-] (u in [0, 1]).
    T_low, T_up : array_like, shape (K,) or (N, K)
        Comfort band at the same instants [degC] (Table 2 of the paper).
    weights : Weights
        Objective weights; ``w0`` weighs the discomfort, ``w1`` the heating activity (paper: 1, 1).
    ids : sequence, optional
        Building ids (the index of the result; default 0..N-1).

    Returns
    -------
    pandas.DataFrame
        One row per building (index ``id``) with the columns

        - ``discomfort``: sum over the instants of ``max(0, T_low - T, T - T_up)^2`` [K^2];
        - ``heating``: sum over the intervals of the mean of u^2 [-] (a full interval at u = 1 adds 1);
        - ``total``: ``w0 * discomfort + w1 * heating`` [-];
        - ``normalized``: ``total / max(w0, w1)`` [-].

    Raises
    ------
    ValueError
        If ``T`` and ``u2`` differ in shape, or the band has ``T_low > T_up`` somewhere.
    """
    if not isinstance(weights, Weights):
        raise TypeError(f"weights must be a Weights, got {type(weights).__name__}")
    T = finite_array("T", T, ndim=2)
    u2 = finite_array("u2", u2, lo=0.0, hi=1.0)
    if T.shape != u2.shape:
        raise ValueError(f"T and u2 must have the same shape, got {T.shape} and {u2.shape}")
    lo, hi = _band(T_low, T_up, T.shape)
    if ids is not None and len(ids) != len(T):
        raise ValueError(f"ids must name the {len(T)} buildings, got {len(ids)}")
    d = _discomfort(T, lo, hi).sum(axis=1)
    h = u2.sum(axis=1)
    total = weights.w0 * d + weights.w1 * h
    return pd.DataFrame({"discomfort": d, "heating": h, "total": total,
                         "normalized": total / max(weights.w0, weights.w1)},
                        index=pd.Index(ids if ids is not None else range(len(T)), name="id"))


def loop_totals(result, weights: Weights = Weights()) -> np.ndarray:
    """The total cost (paper §2.4, :func:`costs`) of each target of a closed loop ``result`` (a
    :class:`vexcite.mpc.results.LoopResult`) under ``weights``, in the order of its ``ids`` (shape (N,))."""
    return costs(result.T, result.u2, result.T_low, result.T_up, weights, ids=result.ids)["total"].to_numpy()


def discomfort_per_instant(T, T_low, T_up) -> np.ndarray:
    """The discomfort of each building at each instant, ``max(0, T_low - T, T - T_up)^2`` [K^2], shape
    (N, K) (its sum over the instants is :func:`costs`' ``discomfort``); shapes as in :func:`costs`."""
    T = finite_array("T", T, ndim=2)
    lo, hi = _band(T_low, T_up, T.shape)
    return _discomfort(T, lo, hi)


def _discomfort(T: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    eps = np.maximum(0.0, np.maximum(lo - T, T - hi))
    return eps**2


def comfort_violations(T, T_low, T_up) -> tuple[np.ndarray, np.ndarray]:
    """The two sides of the discomfort per building: (too cold, too warm), each the sum over the
    instants of the squared distance below ``T_low`` / above ``T_up`` [K^2]; shapes as in :func:`costs`."""
    T = finite_array("T", T, ndim=2)
    lo, hi = _band(T_low, T_up, T.shape)
    cold = (np.maximum(0.0, lo - T) ** 2).sum(1)
    warm = (np.maximum(0.0, T - hi) ** 2).sum(1)
    return cold, warm


def _band(T_low, T_up, shape) -> tuple[np.ndarray, np.ndarray]:
    """The comfort band as finite (N, K) arrays, checked against the temperatures' shape."""
    out = []
    for name, v in (("T_low", T_low), ("T_up", T_up)):
        a = finite_array(name, v)
        if a.shape not in ((), shape[1:], shape):
            raise ValueError(f"{name} must be a number, (K,) = {shape[1:]} or (N, K) = {shape}, got shape {a.shape}")
        out.append(np.broadcast_to(a, shape))
    if np.any(out[0] > out[1]):
        raise ValueError("comfort band has T_low > T_up")
    return out[0], out[1]


def cost_rows(result, weights: Weights = Weights(), *, labels: dict | None = None, columns=COST_COLUMNS,
              extra: dict | None = None) -> list[dict]:
    """One table row per target of a closed-loop result: ``labels``, the target's id, its costs.

    Parameters
    ----------
    result : vexcite.mpc.loop.LoopResult
        The run (its ``T``, ``u2``, ``T_low``, ``T_up`` and ``ids``).
    weights : Weights
        Weights of the costs (see :func:`costs`).
    labels : dict, optional
        Columns before ``target`` that name the run (e.g. architecture, scheme, seed).
    columns : sequence of str
        The cost columns of :func:`costs` to include, in this order.
    extra : dict, optional
        Columns after the costs: a value of shape (N,) gives each target its own entry (e.g. an
        MAE per target), any other value is repeated on every row.

    Returns
    -------
    list of dict
        One dict per target, in the order of ``result.ids``.
    """
    c = costs(result.T, result.u2, result.T_low, result.T_up, weights)
    labels, extra = labels or {}, extra or {}
    return [{**labels, "target": result.ids[i], **{k: c[k].iloc[i] for k in columns},
             **{k: (v[i] if np.ndim(v) else v) for k, v in extra.items()}} for i in range(len(result.ids))]


def relative_improvement(cost_benchmark: float, cost_model: float) -> float:
    """(benchmark - model) / benchmark, on means over buildings (paper §2.4); the benchmark's cost
    must be a finite number > 0 and the model's finite."""
    b = real_number("cost_benchmark", cost_benchmark, lo=0.0, lo_open=True)
    return (b - real_number("cost_model", cost_model)) / b


def _check_bootstrap(bench, model, n, seed, level) -> tuple[np.ndarray, np.ndarray]:
    bench, model = np.atleast_1d(np.asarray(bench, float)), np.atleast_1d(np.asarray(model, float))
    for name, a in (("bench", bench), ("model", model)):
        if a.ndim not in (1, 2) or a.shape[0] != bench.shape[0] or a.shape[0] == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite costs of shape (targets,) or (targets, seeds) with the same "
                             f"targets as bench, got shape {a.shape}")
    integer("n", n, lo=1)
    integer("seed", seed, lo=0)
    real_number("level", level, lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    return bench, model


def bootstrap_ci(bench: np.ndarray, model: np.ndarray, n: int = 2000, seed: int = 0,
                 level: float = 0.95) -> tuple[float, float, float]:
    """Relative improvement of ``model`` over ``bench`` (paired per building) with a bootstrap
    interval over buildings: (estimate, low, high)."""
    bench, model = _check_bootstrap(bench, model, n, seed, level)
    if bench.ndim != 1 or model.ndim != 1:
        raise ValueError(f"bench and model must be one cost per building, got shapes {bench.shape}, {model.shape} "
                         "(use bootstrap_ci_seeds for several seeds)")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(bench), size=(n, len(bench)))
    b, m = bench[idx].mean(1), model[idx].mean(1)
    r = (b - m) / b
    a = (1 - level) / 2
    return relative_improvement(bench.mean(), model.mean()), float(np.quantile(r, a)), float(np.quantile(r, 1 - a))


def bootstrap_ci_seeds(bench: np.ndarray, model: np.ndarray, n: int = 2000, seed: int = 0,
                       level: float = 0.95) -> tuple[float, float, float]:
    """Relative improvement of ``model`` over ``bench`` with a bootstrap over targets and seeds together.

    Parameters
    ----------
    bench, model : array (targets,) or (targets, seeds)
        Cost per target [-], and per seed where the controller was run with several seeds (e.g. one
        generalized model per training seed); rows are the same targets in both (paired).
    n : int
        Bootstrap replicates.
    seed : int
        Seed of the resampling.
    level : float
        Coverage of the interval.

    Returns
    -------
    (estimate, low, high) : tuple of float
        ``(mean(bench) - mean(model)) / mean(bench)`` over all targets and seeds, and the interval's
        bounds: each replicate draws the targets with replacement (the same for both), and for a
        two-dimensional array its seeds with replacement, so the interval holds both the spread over
        buildings and the spread over training seeds.
    """
    bench, model = _check_bootstrap(bench, model, n, seed, level)
    rng = np.random.default_rng(seed)
    T = bench.shape[0]
    idx_t = rng.integers(0, T, size=(n, T))

    def replicate_means(a: np.ndarray) -> np.ndarray:
        if a.ndim == 1:
            return a[idx_t].mean(axis=1)
        idx_s = rng.integers(0, a.shape[1], size=(n, 1, a.shape[1]))
        return np.take_along_axis(a[idx_t], idx_s, axis=2).mean(axis=(1, 2))

    b, m = replicate_means(bench), replicate_means(model)
    r = (b - m) / b
    q = (1 - level) / 2
    return relative_improvement(bench.mean(), model.mean()), float(np.quantile(r, q)), float(np.quantile(r, 1 - q))


class Comparison(NamedTuple):
    """Two controllers compared on the same targets, so that a few failed closed loops cannot decide it
    (:func:`compare`). Improvements are ``(bench - model) / bench``: positive where ``model`` is cheaper."""

    #: the relative improvement of the means over targets (and seeds) [-], and its bootstrap interval
    improvement: float
    low: float
    high: float
    #: the median over targets of each target's relative improvement [-]
    median: float
    #: the target where ``model`` does worst against ``bench``, and its relative improvement [-]
    worst_target: object
    worst: float
    #: targets where ``model`` costs less than ``bench`` (its mean over seeds), of ``targets``
    wins: int
    targets: int
    #: seeds of ``model`` (1 for one closed loop per target)
    seeds: int

    @property
    def verdict(self) -> str:
        """"cheaper" (the whole interval of the improvement above 0), "dearer" (below 0) or "not
        resolved" (the interval holds 0)."""
        return "cheaper" if self.low > 0 else "dearer" if self.high < 0 else "not resolved"

    def text(self, model: str = "the model", bench: str = "the benchmark") -> str:
        """The comparison in one sentence, e.g. for a chapter's verdicts."""
        return (f"{model} against {bench}: {100 * self.improvement:+.1f} % (95 % interval {100 * self.low:+.1f} to "
                f"{100 * self.high:+.1f} %), median target {100 * self.median:+.1f} %, worst target "
                f"{self.worst_target} at {100 * self.worst:+.1f} %, cheaper on {self.wins} of {self.targets} targets"
                + (f" ({self.seeds} seeds)" if self.seeds > 1 else ""))


def compare(bench, model, ids=None, n: int = 2000, seed: int = 0, level: float = 0.95) -> Comparison:
    """Compare ``model`` with ``bench`` on the same targets: mean with its interval, median, worst, wins.

    Parameters
    ----------
    bench, model : array (targets,) or (targets, seeds)
        Cost per target [-] (and per seed), the same targets in the same rows (paired).
    ids : sequence, optional
        The targets' names (default: their row numbers), for :attr:`Comparison.worst_target`.
    n, seed, level
        As for :func:`bootstrap_ci_seeds` (the interval resamples targets and seeds together).

    Returns
    -------
    Comparison
        The relative improvement ``(bench - model) / bench`` of the means with its interval; per target
        (each side's mean over its seeds): the median and the worst relative improvement, and how many
        targets ``model`` wins.

    Raises
    ------
    ValueError
        Costs of other shapes, not finite, or a benchmark cost <= 0 on some target; ``ids`` of another
        length.
    """
    b, m = _check_bootstrap(bench, model, n, seed, level)
    b_t = b.mean(axis=1) if b.ndim == 2 else b
    m_t = m.mean(axis=1) if m.ndim == 2 else m
    if np.any(b_t <= 0):
        raise ValueError("bench must be a cost > 0 on every target (a relative improvement divides by it)")
    est, lo, hi = bootstrap_ci_seeds(b, m, n=n, seed=seed, level=level)
    ids = list(range(len(b_t))) if ids is None else list(ids)
    if len(ids) != len(b_t):
        raise ValueError(f"ids must name the {len(b_t)} targets, got {len(ids)}")
    per = (b_t - m_t) / b_t
    k = int(np.argmin(per))
    return Comparison(est, lo, hi, float(np.median(per)), ids[k], float(per[k]), int((m_t < b_t).sum()), len(b_t),
                      int(m.shape[1]) if m.ndim == 2 else 1)


def prediction_mae(predict_fn, history: dict, k_from: int, k_to: int, lookback: int = 96,
                   horizon: int = 48, step: int = 4, chunk: int = 256) -> np.ndarray:
    """MAE per building [K] of the ``step``-ahead prediction (default 4 = 1 h) with the actually
    applied future u and perfect weather, over the steps k in [k_from, k_to - horizon].

    ``predict_fn(lookback (B, lb, 5), future_weather (B, H, 3), u (B, H)) -> T_hat (B, H)`` [degC];
    ``history``: full-run arrays (N, K_total) ``T, u, T_out, Q_dir, Q_dif``.
    """
    return np.abs(prediction_errors(predict_fn, history, k_from, k_to, lookback, horizon, step, chunk)).mean(axis=1)


def prediction_bias(predict_fn, history: dict, k_from: int, k_to: int, step: int = 1, **kw) -> np.ndarray:
    """Mean signed error (predicted minus actual) per building [K] of the ``step``-ahead prediction
    (default 1 = 15 min); negative: the model expects the building colder than it gets."""
    return prediction_errors(predict_fn, history, k_from, k_to, step=step, **kw).mean(axis=1)


def prediction_errors(predict_fn, history: dict, k_from: int, k_to: int, lookback: int = 96,
                      horizon: int = 48, step: int = 4, chunk: int = 256) -> np.ndarray:
    """Signed errors (N, steps) of the ``step``-ahead prediction; see :func:`prediction_mae`."""
    missing = [c for c in ("T", "u", "T_out", "Q_dir", "Q_dif") if c not in history]
    if missing:
        raise ValueError(f"history lacks the series {missing}")
    T, u = history["T"], history["u"]
    N, K = np.shape(T)
    lookback, horizon = integer("lookback", lookback, lo=1), integer("horizon", horizon, lo=1)
    step, chunk = integer("step", step, lo=1, hi=horizon), integer("chunk", chunk, lo=1)
    k_from, k_to = integer("k_from", k_from, lo=lookback), integer("k_to", k_to, hi=K)
    if k_to - horizon < k_from:
        raise ValueError(f"need k_from <= k_to - horizon, got k_from={k_from}, k_to={k_to}, horizon={horizon}")
    ks = np.arange(k_from, k_to - horizon + 1)
    err = np.zeros((N, len(ks)))
    lb_idx = np.arange(-lookback, 0)
    fu_idx = np.arange(horizon)
    feats = np.stack([history[c] for c in ("T", "T_out", "Q_dir", "Q_dif", "u")], axis=2)  # (N, K, 5)
    for s in range(0, len(ks), chunk):
        kk = ks[s:s + chunk]
        lb = feats[:, kk[:, None] + lb_idx]            # (N, C, lb, 5)
        fw = feats[:, kk[:, None] + fu_idx][..., 1:4]  # (N, C, H, 3)
        uu = u[:, kk[:, None] + fu_idx]                # (N, C, H)
        C = len(kk)
        pred = np.asarray(predict_fn(lb.reshape(N * C, lookback, 5), fw.reshape(N * C, horizon, 3),
                                     uu.reshape(N * C, horizon)))
        if pred.shape != (N * C, horizon):
            raise ValueError(f"predict_fn must return (batch, horizon) = {(N * C, horizon)}, got {pred.shape}")
        pred = pred.reshape(N, C, horizon)
        err[:, s:s + C] = pred[:, :, step - 1] - T[:, kk + step - 1]
    return err


def torch_predict_fn(model, batch: int = 4096):
    """numpy (lookback, future_weather, u) -> T_hat through a torch predictor, in chunks."""
    import torch

    p = next(iter(model.parameters()), None) if hasattr(model, "parameters") else None
    b = next(iter(model.buffers()), None) if hasattr(model, "buffers") else None
    dtype = (p if p is not None else b).dtype if (p is not None or b is not None) else torch.float32

    @torch.no_grad()
    def f(lb, fw, u):
        out = []
        for s in range(0, len(lb), batch):
            t = [torch.as_tensor(np.asarray(x[s:s + batch]), dtype=dtype) for x in (lb, fw, u)]
            out.append(model.predict(model.encode(t[0], t[1]), t[2]).cpu().numpy())
        return np.concatenate(out).astype(float)

    return f
