"""Diagnostics of predictors against the plant (the book's Methods page, *Generalized models*).

- :func:`response_test`: the 12-h response to heating, u = 1 versus u = 0 over the whole horizon,
  predicted by a model from real lookback windows, against the plant's true response (by linearity
  the difference of two runs from the same state is the zero-state response to u = 1, whatever the
  weather).
- :func:`causal_sensitivity`: the Jacobian dT_hat_k / du_j of a predictor. A physical model has
  dT_hat_k/du_j = 0 for j >= k (a control applied in interval j cannot change the temperature at
  the end of an earlier interval); its part for j < k is the model's gain.
"""

from __future__ import annotations

import numpy as np
import torch

from vexcite.sim import discretize, state_space
from vexcite.sim.model import N_EXO
from vexcite.weather import STEP_S

__all__ = ["plant_step_response", "response_test", "causal_sensitivity"]


def plant_step_response(buildings, horizon: int = 48, dt: float = float(STEP_S)) -> np.ndarray:
    """True air-temperature response (N, horizon) [K] to u = 1 held from step 0, from zero state.

    Column k is the response at the end of interval k (the model's T_hat_{k+1}).
    """
    d = discretize(state_space(list(buildings)), dt)
    x = np.zeros((d.Ad.shape[0], d.Ad.shape[1]))
    out = np.zeros((len(x), horizon))
    b = d.Bd[:, :, N_EXO]
    for k in range(horizon):
        x = np.einsum("nij,nj->ni", d.Ad, x) + b
        out[:, k] = x[:, 0]
    return out


@torch.no_grad()
def response_test(model, lookback, future_weather, true_response=None) -> dict:
    """Predicted (and true) 12-h response to u = 1 versus u = 0.

    ``lookback`` (B, lb, 5), ``future_weather`` (B, H, 3) are real windows; ``true_response``
    (B, H) the plant's, e.g. from :func:`plant_step_response` of each window's building.
    Returns per-window arrays ``predicted`` (B, H) and, if given, ``true``, plus their means at the
    end of the horizon.
    """
    model.eval()
    ctx = model.encode(lookback, future_weather)
    B, H = future_weather.shape[0], future_weather.shape[1]
    one = torch.ones(B, H, dtype=lookback.dtype, device=lookback.device)
    pred = (model.predict(ctx, one) - model.predict(ctx, 0 * one)).cpu().numpy()
    out = {"predicted": pred, "predicted_12h": float(pred[:, -1].mean()),
           "predicted_15min": float(pred[:, 0].mean())}
    if true_response is not None:
        t = np.asarray(true_response)
        out.update({"true": t, "true_12h": float(t[:, -1].mean()), "true_15min": float(t[:, 0].mean())})
    return out


def causal_sensitivity(model, lookback, future_weather, u) -> dict:
    """Jacobian J[b, k, j] = dT_hat_k / du_j (B, H, H) [K per unit u] at the plan ``u``.

    Returns the Jacobian, the mean immediate gain dT_hat_0/du_0 (the temperature at the end of the
    first interval with respect to its own control), and the mean summed |J| over the acausal part
    j > k (future controls that cannot have acted yet; zero for a physical model). Index k = 0 is the
    temperature at the end of interval 0, which only u_0 can affect.
    """
    model.eval()
    ctx = model.encode(lookback, future_weather)
    ctx = {k: v.detach() for k, v in ctx.items()}
    u = u.detach()

    def f(uu):
        return model.predict(ctx, uu).sum(0)  # (H,), sum over the batch: J of independent rows

    try:  # one vectorised backward for all H outputs where the model's ops allow it
        J = torch.autograd.functional.jacobian(f, u, vectorize=True)  # (H, B, H)
    except RuntimeError:
        J = torch.autograd.functional.jacobian(f, u)
    J = J.permute(1, 0, 2).cpu().numpy()
    H = J.shape[1]
    acausal = np.triu(np.ones((H, H), bool), k=1)
    return {"jacobian": J, "gain_0": float(J[:, 0, 0].mean()),
            "acausal_0": float(np.abs(J[:, 0, 1:]).sum(1).mean()),
            "acausal_mean": float((np.abs(J) * acausal).sum((1, 2)).mean() / H)}
