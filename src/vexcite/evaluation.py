"""Evaluation (paper §2.4, SPEC §7): costs per building, prediction MAE, relative improvements.

Cost accounting (checked against the paper's baselines, SPEC §7):

- discomfort = sum over the 15-min sample instants t at the ends of the period's intervals of
  ``eps_t^2``, with ``eps_t = max(0, T_low(t) - T(t), T(t) - T_up(t))``;
- heating activity = sum over the intervals of the interval mean of u^2 (u^2 for an MPC that holds u;
  the mean over the 90 s values for P and PI);
- total = w0 discomfort + w1 heating activity; normalised = total / max(w0, w1).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vexcite.mpc.objective import Weights

__all__ = ["costs", "relative_improvement", "bootstrap_ci", "prediction_mae", "prediction_bias", "prediction_errors"]


def costs(T, u2, T_low, T_up, weights: Weights = Weights(), ids=None) -> pd.DataFrame:
    """Per-building costs over a period. ``T``, ``u2`` (N, K); ``T_low``/``T_up`` (K,) or (N, K)."""
    T = np.asarray(T, float)
    u2 = np.asarray(u2, float)
    if T.shape != u2.shape:
        raise ValueError(f"T and u2 must have the same shape, got {T.shape} and {u2.shape}")
    lo = np.broadcast_to(np.asarray(T_low, float), T.shape)
    hi = np.broadcast_to(np.asarray(T_up, float), T.shape)
    if np.any(lo > hi):
        raise ValueError("comfort band has T_low > T_up")
    eps = np.maximum(0.0, np.maximum(lo - T, T - hi))
    d = (eps**2).sum(axis=1)
    h = u2.sum(axis=1)
    total = weights.w0 * d + weights.w1 * h
    return pd.DataFrame({"discomfort": d, "heating": h, "total": total,
                         "normalized": total / max(weights.w0, weights.w1)},
                        index=pd.Index(ids if ids is not None else range(len(T)), name="id"))


def relative_improvement(cost_benchmark: float, cost_model: float) -> float:
    """(benchmark - model) / benchmark, on means over buildings (paper §2.4)."""
    return (cost_benchmark - cost_model) / cost_benchmark


def bootstrap_ci(bench: np.ndarray, model: np.ndarray, n: int = 2000, seed: int = 0,
                 level: float = 0.95) -> tuple[float, float, float]:
    """Relative improvement of ``model`` over ``bench`` (paired per building) with a bootstrap
    interval over buildings: (estimate, low, high)."""
    bench, model = np.asarray(bench, float), np.asarray(model, float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(bench), size=(n, len(bench)))
    b, m = bench[idx].mean(1), model[idx].mean(1)
    r = (b - m) / b
    a = (1 - level) / 2
    return relative_improvement(bench.mean(), model.mean()), float(np.quantile(r, a)), float(np.quantile(r, 1 - a))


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
    T, u = history["T"], history["u"]
    N = T.shape[0]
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
        pred = predict_fn(lb.reshape(N * C, lookback, 5), fw.reshape(N * C, horizon, 3),
                          uu.reshape(N * C, horizon)).reshape(N, C, horizon)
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
