"""The MPC objective of the paper (paper §2.2; see the book's Methods page, *MPC*) and its weights.

Over the horizon k = 0..H-1:

``J = sum_k w0 eps_k^2 + w1 u_k^2 + w2 (u_k - u_{k-1})^2``,
``eps_k = max(0, T_low_{k+1} - T_hat_{k+1}, T_hat_{k+1} - T_up_{k+1})``,

with ``u_{-1}`` the last applied signal and the band taken at the end instant of each interval.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from vexcite.checks import finite_array, integer, real_number
from vexcite.control import comfort_band_seconds
from vexcite.weather import STEP_S

__all__ = ["Weights", "horizon_band", "cost_numpy", "cost_torch", "cost_and_grads_torch", "band_rows"]


@dataclass(frozen=True)
class Weights:
    """Objective weights: comfort w0, heating w1, smoothness w2 (paper: 1, 1, 10)."""

    w0: float = 1.0
    w1: float = 1.0
    w2: float = 10.0

    def __post_init__(self):
        for k, v in asdict(self).items():
            object.__setattr__(self, k, real_number(f"weight {k}", v, lo=0.0))
        if self.w0 == 0 and self.w1 == 0:
            raise ValueError("weights w0 (comfort) and w1 (heating) must not both be 0")

    def to_dict(self) -> dict:
        return asdict(self)


def horizon_band(t_now: float, horizon: int, step: float = STEP_S, band=comfort_band_seconds):
    """Band (T_low, T_up) [degC], each (H,), at the end instants ``t_now + (k+1) step`` of the horizon
    (``t_now`` [s since 1970-01-01 local standard time], ``step`` [s]; Table 2 of the paper)."""
    t_now = real_number("t_now", t_now)
    horizon, step = integer("horizon", horizon, lo=1), real_number("step", step, lo=0.0, lo_open=True)
    t = t_now + step * (np.arange(horizon) + 1.0)
    lo, hi = band(t)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if np.any(lo > hi):
        raise ValueError("comfort band has T_low > T_up")
    return lo, hi


def band_rows(name: str, v, B: int, H: int) -> np.ndarray:
    """A comfort bound [degC] given as a number, (H,) or (B, H), as a finite (B, H) array
    (``ValueError`` naming ``name`` for another shape or a non-finite value)."""
    a = np.asarray(v, float)
    if a.ndim == 1 and a.shape != (H,):
        raise ValueError(f"{name} must be a number, ({H},) or ({B}, {H}), got shape {a.shape}")
    return finite_array(name, np.broadcast_to(a, (B, H)) if a.ndim < 2 else a, shape=(B, H))


def cost_numpy(T_hat, u, u_prev, T_low, T_up, w: Weights = Weights()) -> np.ndarray:
    """Objective per building, numpy. Shapes: T_hat, u (B, H); u_prev (B,); band (H,) or (B, H).

    Raises
    ------
    ValueError
        If a shape differs from those, a value is not finite, or ``T_low > T_up`` somewhere.
    """
    if not isinstance(w, Weights):
        raise TypeError(f"w must be a Weights, got {type(w).__name__}")
    T_hat = finite_array("T_hat", T_hat, ndim=2)
    B, H = T_hat.shape
    u = finite_array("u", u, shape=(B, H))
    u_prev = finite_array("u_prev", np.asarray(u_prev, float).reshape(-1), shape=(B,))
    T_low, T_up = band_rows("T_low", T_low, B, H), band_rows("T_up", T_up, B, H)
    if np.any(T_low > T_up):
        raise ValueError("comfort band has T_low > T_up")
    eps = np.maximum(0.0, np.maximum(T_low - T_hat, T_hat - T_up))
    du = np.diff(np.concatenate([np.asarray(u_prev)[:, None], u], axis=1), axis=1)
    return (w.w0 * eps**2 + w.w1 * u**2 + w.w2 * du**2).sum(axis=1)


def cost_torch(T_hat, u, u_prev, T_low, T_up, w: Weights = Weights()):
    """Objective per building, torch (differentiable in u and T_hat)."""
    import torch

    eps = torch.clamp(torch.maximum(T_low - T_hat, T_hat - T_up), min=0.0)
    du = torch.diff(torch.cat([u_prev[:, None], u], dim=1), dim=1)
    return (w.w0 * eps**2 + w.w1 * u**2 + w.w2 * du**2).sum(dim=1)


def cost_and_grads_torch(T_hat, u, u_prev, T_low, T_up, w: Weights = Weights()):
    """The objective per building and its partial derivatives, written out (no autograd).

    Returns ``(J, dJ/dT_hat, dJ/du)`` where ``dJ/du`` is the direct dependence through the heating
    and smoothness terms only (the model's part comes from its vector-Jacobian product). Equal to
    autograd of :func:`cost_torch`, with the subgradient 0 at the band edges.
    """
    import torch

    d_lo, d_hi = T_low - T_hat, T_hat - T_up
    eps = torch.clamp(torch.maximum(d_lo, d_hi), min=0.0)
    du = torch.diff(torch.cat([u_prev[:, None], u], dim=1), dim=1)
    J = (w.w0 * eps**2 + w.w1 * u**2 + w.w2 * du**2).sum(dim=1)
    g_T = (2 * w.w0) * eps * torch.where(d_hi > d_lo, 1.0, -1.0)
    g_du = (2 * w.w2) * du
    g_u = (2 * w.w1) * u + g_du
    g_u[:, :-1] -= g_du[:, 1:]
    return J, g_T, g_u
