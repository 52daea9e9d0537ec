"""Gradient-based MPC through a frozen neural predictor (paper §2.3.3; see the book's Methods page, *MPC*).

All buildings of an experiment are optimised together as one (B, H) tensor of the *physical*
heating signal u in [0, 1] (so a step size means the same for every model): ``encode`` once per MPC
step, then ``iterations`` steps of the optimiser on the objective through ``predict`` (autograd,
weights frozen), projecting onto [0, 1] after each step, and keeping per building the best
sequence seen over all iterates, the last included. The initial plan is the previous plan shifted
by one step with its last value repeated (zeros at the first step). Defaults reproduce the paper's
protocol: Adam, lr 0.05, 200 iterations, float32.

The gradient comes from autograd for any predictor; MLPs (single or stacked) provide
``predict_vjp``, a written-out forward/backward of the input gradient, which the optimiser uses
when ``gradient="auto"`` (the same numbers to float rounding, up to 2x faster for small batches).
So :meth:`GradientMPC.plan` has three gradient paths (autograd; the written-out vector-Jacobian
product; an ensemble's scenarios, below) and one update step (:class:`AdamStep`, or
:class:`SGDStep`).

Two options beyond the paper, per row (so that one batch can mix them):

- an ensemble predictor (:class:`vexcite.models.EnsembleMLP`) built with ``scenarios`` makes the
  objective of those rows the *mean of the members' objectives* (each member's prediction a
  scenario) instead of the objective of the mean prediction; by Jensen's inequality this charges
  the comfort term for the members' disagreement, i.e. it uses the ensemble's spread;
- ``trust_rows`` (B, 3) = (weight, lo, hi): a trust region on the plan's horizon mean
  ``ubar = mean_k u_k``, the penalty ``weight * H * (max(0, lo - ubar)^2 + max(0, ubar - hi)^2)``
  added to the objective, with [lo, hi] the range of horizon means the model was trained on
  (see :func:`vexcite.datasets.plan_mean_range`): plans whose energy input the model never saw
  are penalised.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
import torch

from vexcite.checks import finite_array, integer, real_number
from vexcite.mpc.objective import Weights, band_rows, cost_and_grads_torch, cost_torch

__all__ = ["GradientSettings", "GradientMPC", "AdamStep", "SGDStep"]


@dataclass(frozen=True)
class GradientSettings:
    """Settings of the gradient MPC (paper defaults, paper §2.3.3)."""

    #: optimiser steps per MPC step
    iterations: int = 200
    #: step size [-] (in units of the physical u)
    lr: float = 0.05
    #: "adam" or "sgd"
    optimizer: str = "adam"
    #: "shift" (previous plan shifted; zeros first) or "zeros" or "half"
    init: str = "shift"
    #: "float32" (the paper's) or "float64"
    dtype: str = "float32"
    #: "auto" (the model's written-out ``predict_vjp`` where it has one, else autograd) or "autograd"
    gradient: str = "auto"

    def __post_init__(self):
        object.__setattr__(self, "iterations", integer("iterations", self.iterations, lo=1))
        real_number("lr", self.lr, lo=0.0, lo_open=True)
        if self.gradient not in ("auto", "autograd"):
            raise ValueError(f"gradient must be 'auto' or 'autograd', got {self.gradient!r}")
        if self.optimizer not in ("adam", "sgd"):
            raise ValueError(f"optimizer must be 'adam' or 'sgd', got {self.optimizer!r}")
        if self.init not in ("shift", "zeros", "half"):
            raise ValueError(f"init must be 'shift', 'zeros' or 'half', got {self.init!r}")
        if self.dtype not in ("float32", "float64"):
            raise ValueError(f"dtype must be 'float32' or 'float64', got {self.dtype!r}")

    def to_dict(self) -> dict:
        return asdict(self)


class GradientMPC:
    """Batched gradient MPC on any predictor of :mod:`vexcite.models` (paper §2.3.3).

    Parameters
    ----------
    predictor : Predictor
        A predictor of :mod:`vexcite.models`, or any object with ``encode(lookback,
        future_weather)`` and ``predict(context, u)`` returning the air temperature [degC] at the end
        of each horizon interval (torch, differentiable in u). Its weights are frozen and it is put
        in evaluation mode, on ``device`` and in ``settings.dtype``.
    weights : Weights
        Objective weights (comfort w0, heating w1, smoothness w2; paper: 1, 1, 10).
    settings : GradientSettings
        Optimiser, step size, iterations, initialisation, dtype, gradient path.
    horizon : int or None
        Horizon H [15-min steps]; default the predictor's (``predictor.settings.horizon``), else 48
        (12 h). A value that differs from the predictor's raises ``ValueError``.
    device : str or None
        Torch device (default: the predictor's).
    row_weights, trust_rows : array (B, 3) or None
        Initial values of the attributes of the same names (below).

    Attributes
    ----------
    row_weights : array (B, 3) or None
        Objective weights (w0, w1, w2) per row (see :meth:`plan`).
    trust_rows : array (B, 3) or None
        Trust region (weight, lo, hi) per row on the plan's horizon mean (see the module docstring).
    n_fallback : int
        Rows that fell back to the shifted previous plan so far.

    Raises
    ------
    ValueError
        If an ensemble with scenarios is asked for without ``gradient="auto"``.

    Notes
    -----
    Every call of :meth:`plan` minimises the objective of paper §2.2 (:mod:`vexcite.mpc.objective`)
    over the plans of all rows at once, starting from the previous plan shifted by one step (see
    the module docstring); :meth:`reset` forgets the previous plan.
    """

    def __init__(self, predictor, weights: Weights = Weights(), settings: GradientSettings = GradientSettings(),
                 horizon: int | None = None, device: str | None = None, row_weights=None, trust_rows=None):
        if not isinstance(weights, Weights):
            raise TypeError(f"weights must be a Weights, got {type(weights).__name__}")
        if not isinstance(settings, GradientSettings):
            raise TypeError(f"settings must be a GradientSettings, got {type(settings).__name__}")
        self.model = predictor
        self.w = weights
        self.s = settings
        own = getattr(getattr(predictor, "settings", None), "horizon", None)  # a Predictor's horizon
        H = own if horizon is None else integer("horizon", horizon, lo=1)
        if H is None:
            H = 48
        if own is not None and H != own:
            raise ValueError(f"horizon={H} differs from the predictor's horizon {own}")
        self.H = int(H)
        self.dtype = getattr(torch, settings.dtype)
        params = list(predictor.parameters()) if hasattr(predictor, "parameters") else []
        self.device = torch.device(device) if device else (params[0].device if params else torch.device("cpu"))
        for p in params:
            p.requires_grad_(False)
        if hasattr(predictor, "eval"):
            predictor.eval()
        if hasattr(predictor, "to"):
            predictor.to(device=self.device, dtype=self.dtype)
        self._vjp_model = None
        if getattr(predictor, "has_scenarios", False) and settings.gradient != "auto":
            raise ValueError("an ensemble with scenarios needs gradient='auto' (its written-out objective)")
        if settings.gradient == "auto":
            from vexcite.models.mlp import MLPPredictor, StackedMLP

            if isinstance(predictor, MLPPredictor):
                self._vjp_model = StackedMLP([predictor]).to(device=self.device, dtype=self.dtype)
            elif hasattr(predictor, "predict_vjp"):
                self._vjp_model = predictor
        self._prev = None
        self.n_fallback = 0
        self.history: list | None = None
        #: optional (B, 3) per-row objective weights (see ``plan``)
        self.row_weights = row_weights
        #: optional (B, 3) per-row trust region (weight, lo, hi) on the plan's horizon mean
        self.trust_rows = trust_rows

    def reset(self) -> None:
        """Forget the previous plan (the next plan starts as at the first step)."""
        self._prev = None

    def initial_plan(self, n: int) -> np.ndarray:
        """The starting plans (n, H) of the next :meth:`plan` (``settings.init``)."""
        if self.s.init == "zeros" or (self.s.init == "shift" and self._prev is None):
            return np.zeros((n, self.H))
        if self.s.init == "half":
            return np.full((n, self.H), 0.5)
        p = self._prev
        return np.concatenate([p[:, 1:], p[:, -1:]], axis=1)

    def plan(self, lookback, future_weather, T_low, T_up, u_prev, *, iterations: int | None = None,
             record: bool = False, row_weights=None) -> tuple[np.ndarray, dict]:
        """Optimise the plans of all buildings at one MPC step.

        Parameters
        ----------
        lookback : array (B, lb, 5)
            T [degC], T_out [degC], Q_dir [W/m2], Q_dif [W/m2], u [-] of the last ``lb`` intervals
            (numpy or torch, physical units).
        future_weather : array (B, H, 3)
            T_out [degC], Q_dir, Q_dif [W/m2] of the horizon's intervals (the forecast).
        T_low, T_up : array (H,) or (B, H)
            Comfort band at the horizon's end instants [degC].
        u_prev : array (B,)
            Last applied heating signal [-].
        iterations : int or None
            Optimiser steps (default ``settings.iterations``).
        record : bool
            Keep the best cost per row after every iterate in ``info["curve"]``.
        row_weights : array (B, 3) or None
            Objective weights (w0, w1, w2) per row instead of the controller's (weight sweeps in one
            batch); default the ``row_weights`` attribute.

        Returns
        -------
        plan : ndarray (B, H)
            The best plan seen per row [-], in [0, 1].
        info : dict
            ``cost`` (B,) the objective of the plan; ``fallback`` (B,) bool; ``T_hat`` (B, H) [degC]
            the prediction under the plan; ``seconds`` [s]; ``curve`` (iterations + 1, B) with
            ``record``.

        Raises
        ------
        ValueError
            If a shape is wrong, the band or ``u_prev`` is not finite, or ``T_low > T_up`` somewhere.
            (A non-finite lookback or forecast is not refused: it makes the prediction of its row
            non-finite, and that row falls back.)

        Notes
        -----
        The objective is that of paper §2.2 (:mod:`vexcite.mpc.objective`), optimised over the
        physical u as paper §2.3.3 describes (see the book's Methods page, *MPC*): ``iterations``
        steps of Adam (or SGD), each followed by the projection onto [0, 1]; every iterate, the last
        included, is evaluated and the best kept. A non-finite prediction or cost makes that
        building fall back to the shifted previous plan (counted in ``info["fallback"]`` and
        ``self.n_fallback``).
        """
        t0 = time.perf_counter()
        dev, dt = self.device, self.dtype
        lb = torch.as_tensor(np.asarray(lookback), dtype=dt, device=dev)
        fw = torch.as_tensor(np.asarray(future_weather), dtype=dt, device=dev)
        B = lb.shape[0]
        own_lb = getattr(getattr(self.model, "settings", None), "lookback", None)
        if (lb.ndim != 3 or lb.shape[2] != 5 or fw.ndim != 3 or fw.shape != (B, self.H, 3)
                or (own_lb is not None and lb.shape[1] != own_lb)):
            raise ValueError(f"lookback must be (B, {own_lb or 'lb'}, 5) and future_weather (B, {self.H}, 3); got "
                             f"{tuple(lb.shape)}, {tuple(fw.shape)}")
        band = [band_rows(name, v, B, self.H) for name, v in (("T_low", T_low), ("T_up", T_up))]
        lo, hi = (torch.as_tensor(b.copy(), dtype=dt, device=dev) for b in band)
        if torch.any(lo > hi):
            raise ValueError("comfort band has T_low > T_up")
        u_prev = finite_array("u_prev", np.asarray(u_prev, float).reshape(-1), shape=(B,), lo=0.0, hi=1.0)
        up = torch.as_tensor(u_prev, dtype=dt, device=dev)
        rw = self.row_weights if row_weights is None else row_weights
        if rw is not None:
            rw = torch.as_tensor(finite_array("row_weights", np.asarray(rw, float).reshape(-1, 3), shape=(B, 3), lo=0.0),
                                 dtype=dt, device=dev)
            wts = SimpleNamespace(w0=rw[:, 0:1], w1=rw[:, 1:2], w2=rw[:, 2:3])
        else:
            wts = self.w
        tr = None
        if self.trust_rows is not None:
            t3 = finite_array("trust_rows", np.asarray(self.trust_rows, float).reshape(-1, 3), shape=(B, 3))
            if np.any(t3[:, 0] < 0) or np.any(t3[:, 1] > t3[:, 2]):
                raise ValueError("trust_rows must hold (weight >= 0, lo, hi) with lo <= hi in every row")
            tr = torch.as_tensor(t3, dtype=dt, device=dev)
        u = torch.tensor(self.initial_plan(B), dtype=dt, device=dev)
        n_it = self.s.iterations if iterations is None else integer("iterations", iterations, lo=0)
        best_u = u.clone()
        best_c = torch.full((B,), float("inf"), dtype=dt, device=dev)
        curve = [] if record else None
        update = AdamStep(u, self.s.lr) if self.s.optimizer == "adam" else SGDStep(self.s.lr)
        vm = self._vjp_model
        # a row with a non-finite lookback or forecast (a failed sensor) falls back; a finite stand-in
        # takes its place in the batch so that no predictor refuses or spreads it
        bad_in = ~(torch.isfinite(lb).flatten(1).all(1) & torch.isfinite(fw).flatten(1).all(1))
        if bool(bad_in.any()):
            lb = torch.where(bad_in[:, None, None], torch.nan_to_num(lb, nan=0.0, posinf=0.0, neginf=0.0), lb)
            fw = torch.where(bad_in[:, None, None], torch.nan_to_num(fw, nan=0.0, posinf=0.0, neginf=0.0), fw)
        with torch.no_grad():
            ctx = (vm or self.model).encode(lb, fw)
        problem = _Problem(ctx, up, lo, hi, wts, tr)
        objective = self._objective_path()
        for it in range(n_it + 1):
            last = it == n_it
            c, finite, g = objective(problem, u, need_grad=not last)
            with torch.no_grad():
                u = u.detach()
                better = finite & (c.detach() < best_c)
                best_c = torch.where(better, c.detach(), best_c)
                best_u = torch.where(better[:, None], u, best_u)
                if record:
                    curve.append(best_c.cpu().numpy().copy())
                if last:
                    break  # the last iterate was evaluated; no further step
                g = torch.nan_to_num(g, nan=0.0, posinf=0.0, neginf=0.0)
                u = update(u, g, it + 1)
                u = u.clamp_(0.0, 1.0)
        plan = best_u.cpu().numpy().astype(float)
        failed = ~np.isfinite(best_c.cpu().numpy()) | bad_in.cpu().numpy()
        if failed.any():
            fb = np.clip(self.initial_plan(B), 0, 1)
            if self._prev is None:
                fb = np.repeat(u_prev.reshape(B, 1), self.H, axis=1)
            plan[failed] = fb[failed]
            self.n_fallback += int(failed.sum())
        self._prev = plan.copy()
        with torch.no_grad():
            T_hat = (vm or self.model).predict(ctx, torch.as_tensor(plan, dtype=dt, device=dev)).cpu().numpy()
        info = {"seconds": time.perf_counter() - t0, "cost": best_c.cpu().numpy().astype(float),
                "fallback": failed, "T_hat": T_hat.astype(float)}
        if record:
            info["curve"] = np.array(curve)
        return plan, info

    # ----- the gradient paths: objective per row, where it is finite, and its gradient in u -------
    def _objective_path(self):
        """The gradient path of this predictor (see the module docstring)."""
        vm = self._vjp_model
        if vm is not None and getattr(vm, "has_scenarios", False):
            return self._scenario_objective
        if vm is not None:
            return self._vjp_objective
        return self._autograd_objective

    def _scenario_objective(self, p: _Problem, u, need_grad: bool):
        """An ensemble's members as scenarios (written out): (cost (B,), finite (B,), gradient or None)."""
        c, g = self._vjp_model.scenario_cost_and_grad(
            p.ctx, u, lambda T, E: cost_and_grads_torch(T, E(u), E(p.up), E(p.lo), E(p.hi), _expand_weights(p.wts, E)),
            need_grad=need_grad)
        return _with_trust_region(c, g, u, p.tr, need_grad)

    def _vjp_objective(self, p: _Problem, u, need_grad: bool):
        """The model's written-out vector-Jacobian product: (cost (B,), finite (B,), gradient or None)."""
        T_hat, vjp = self._vjp_model.predict_vjp(p.ctx, u)
        c, g_T, g_u = cost_and_grads_torch(T_hat, u, p.up, p.lo, p.hi, p.wts)
        g = g_u + vjp(g_T) if need_grad else None
        return _with_trust_region(c, g, u, p.tr, need_grad)

    def _autograd_objective(self, p: _Problem, u, need_grad: bool):
        """Autograd through ``predict``: (cost (B,), finite (B,), gradient or None)."""
        u.requires_grad_(True)
        T_hat = self.model.predict(p.ctx, u)
        c = cost_torch(T_hat, u, p.up, p.lo, p.hi, p.wts)
        if p.tr is not None:
            c = c + _trust_penalty(u, p.tr)[0]
        finite = torch.isfinite(c)
        g = None
        if need_grad:
            (g,) = torch.autograd.grad(torch.where(finite, c, torch.zeros_like(c)).sum(), u)
        return c, finite, g


class _Problem(NamedTuple):
    """The tensors of one ``plan`` call that every iterate's objective reads."""

    ctx: dict
    up: torch.Tensor
    lo: torch.Tensor
    hi: torch.Tensor
    wts: object
    tr: torch.Tensor | None


class AdamStep:
    """One step of Adam on the plans, written out.

    The same update as ``torch.optim.Adam`` with default betas and eps and no weight decay; written
    out, it saves the optimiser's per-step Python overhead, which dominates for small models.

    Parameters
    ----------
    u : Tensor (B, H)
        The initial plans (for the shape, dtype and device of the moments).
    lr : float
        Step size [-] (in units of u).
    """

    b1, b2, eps = 0.9, 0.999, 1e-8

    def __init__(self, u: torch.Tensor, lr: float):
        self.lr = lr
        self.m1 = torch.zeros_like(u)
        self.m2 = torch.zeros_like(u)

    def __call__(self, u: torch.Tensor, g: torch.Tensor, t: int) -> torch.Tensor:
        """The plans after step ``t`` (1, 2, ...) with the gradient ``g``."""
        b1, b2 = self.b1, self.b2
        self.m1.mul_(b1).add_(g, alpha=1 - b1)
        self.m2.mul_(b2).addcmul_(g, g, value=1 - b2)
        denom = (self.m2.sqrt() / math.sqrt(1 - b2**t)).add_(self.eps)
        return u.addcdiv(self.m1, denom, value=-self.lr / (1 - b1**t))


class SGDStep:
    """One step of plain gradient descent on the plans (``u - lr g``)."""

    def __init__(self, lr: float):
        self.lr = lr

    def __call__(self, u: torch.Tensor, g: torch.Tensor, t: int) -> torch.Tensor:
        return u - self.lr * g


def _with_trust_region(c, g, u, tr, need_grad: bool):
    """Add the trust-region penalty (written-out paths), then zero the gradient of non-finite rows."""
    if tr is not None:
        pen, g_pen = _trust_penalty(u, tr)
        c = c + pen
        if need_grad:
            g = g + g_pen
    finite = torch.isfinite(c)
    if need_grad:
        g = torch.where(finite[:, None], g, 0.0)
    return c, finite, g


def _expand_weights(wts, E):
    """Objective weights for the member rows of an ensemble (per-row tensors expanded)."""
    if isinstance(wts, SimpleNamespace):
        return SimpleNamespace(**{k: E(v) if torch.is_tensor(v) else v for k, v in vars(wts).items()})
    return wts


def _trust_penalty(u, tr):
    """Trust-region penalty on the plan's horizon mean and its gradient (see the module docstring)."""
    H = u.shape[1]
    ubar = u.mean(1)
    below = torch.clamp(tr[:, 1] - ubar, min=0.0)
    above = torch.clamp(ubar - tr[:, 2], min=0.0)
    pen = tr[:, 0] * H * (below**2 + above**2)
    g = (2 * tr[:, 0] * (above - below))[:, None].expand_as(u)
    return pen, g
