"""MLP predictor (Appendix A: 3 hidden layers of 125, ReLU).

The input is the flattened normalised lookback (lb x 5), future weather (H x 3) and future u (H).
The first layer is split exactly into its u-independent part (computed once by ``encode``) and its
u part, so an MPC iteration costs one (B, H) x (H, hidden) product plus the remaining layers.

``causal=True`` (beyond the paper) masks the weights so that ``T_hat_k``, the temperature at the end
of interval k, depends on the controls ``u_0..u_k`` only (and on the past and the weather), as the
plant's does: each hidden unit gets a degree d (spread evenly over 0..H-1) and sees ``u_j`` for
``j <= d`` and units of degree ``<= d``; output k reads units of degree ``<= k`` (the autoregressive
masks of MADE, Germain et al. 2015). The masks are fixed buffers derived from the settings.
"""

from __future__ import annotations

import dataclasses

import torch
import torch.nn.functional as F
from torch import nn

from vexcite.models.base import FEATURES, ModelSettings, Predictor

__all__ = ["MLPPredictor", "StackedMLP", "EnsembleMLP", "StackedPredictor", "causal_masks"]


def causal_masks(hidden: int, horizon: int, layers: int) -> list[torch.Tensor]:
    """Masks (out, in) of the u layer, the hidden layers and the output layer of a causal MLP."""
    d = (torch.arange(hidden) * horizon) // hidden  # degree of each hidden unit, 0..H-1
    k = torch.arange(horizon)
    m_u = (k[None, :] <= d[:, None]).float()  # (hidden, H): unit sees u_j for j <= d
    m_h = (d[None, :] <= d[:, None]).float()  # (hidden, hidden): from degree <= own
    m_out = (d[None, :] <= k[:, None]).float()  # (H, hidden): output k from degree <= k
    return [m_u] + [m_h] * (layers - 1) + [m_out]


class MLPPredictor(Predictor):
    def __init__(self, settings: ModelSettings, normalization):
        super().__init__(settings, normalization)
        s = settings
        n_ctx = s.lookback * 5 + s.horizon * 3
        self.first_ctx = nn.Linear(n_ctx, s.hidden)
        self.first_u = nn.Linear(s.horizon, s.hidden, bias=False)
        layers = []
        for _ in range(s.layers - 1):
            layers += [nn.ReLU(), nn.Dropout(s.dropout), nn.Linear(s.hidden, s.hidden)]
        layers += [nn.ReLU(), nn.Dropout(s.dropout), nn.Linear(s.hidden, s.horizon)]
        self.rest = nn.Sequential(*layers)
        self._masks = causal_masks(s.hidden, s.horizon, s.layers) if s.causal else None
        if self._masks is not None:
            for i, m in enumerate(self._masks):
                self.register_buffer(f"mask{i}", m, persistent=False)

    def mask(self, i: int):
        """Mask of linear map i (0: the u layer, then the hidden and output layers), or None."""
        return getattr(self, f"mask{i}") if self._masks is not None else None

    def linear_maps(self) -> list[tuple[torch.Tensor, torch.Tensor | None]]:
        """(weight, bias) of the u layer and the later layers, masked where the model is causal."""
        lin = [self.first_u] + [l for l in self.rest if isinstance(l, nn.Linear)]
        out = []
        for i, l in enumerate(lin):
            m = self.mask(i)
            out.append((l.weight if m is None else l.weight * m, l.bias))
        return out

    def _encode(self, lb_n, fw_n):
        x = torch.cat([lb_n.flatten(1), fw_n.flatten(1)], dim=1)
        return {"h0": self.first_ctx(x)}

    def _predict(self, ctx, u_n):
        if self._masks is None:
            return self.rest(ctx["h0"] + self.first_u(u_n))
        maps = self.linear_maps()
        z = ctx["h0"] + F.linear(u_n, maps[0][0])
        for l in self.rest:
            if isinstance(l, nn.Linear):
                w, b = maps.pop(1)
                z = F.linear(z, w, b)
            else:
                z = l(z)
        return z


class StackedMLP(nn.Module):
    """Several MLP predictors evaluated as one batch (batched matrix products, one set of kernels).

    Rows are model-major: with M models and B rows each, row ``m * B + b`` belongs to model m. This
    is how the MPC optimises the plans of every (model, target) pair of an experiment in one tensor;
    the predictions equal each model's own (see the tests).
    """

    def __init__(self, models: list[MLPPredictor], trainable: bool = False):
        super().__init__()
        if not models or not all(isinstance(m, MLPPredictor) for m in models):
            raise TypeError("StackedMLP needs a non-empty list of MLPPredictor models")
        s0 = models[0].settings
        # causal and plain MLPs of one shape stack together: a frozen stack holds the masked
        # weights, a trainable one applies each member's mask (ones for a plain member)
        same = lambda a: dataclasses.replace(a, causal=False)  # noqa: E731
        if any(same(m.settings) != same(s0) for m in models):
            raise ValueError("all stacked models must have the same settings (causal or not)")
        if trainable and s0.dropout:
            raise ValueError("stacked training needs dropout 0 (the stacked forward has no dropout)")
        self.settings = s0
        self.member_settings = [m.settings for m in models]
        self.M = len(models)
        st = lambda f: torch.stack([f(m).detach() for m in models]).contiguous()  # noqa: E731

        def reg(name, value):
            if trainable:
                self.register_parameter(name, nn.Parameter(value.clone()))
            else:
                self.register_buffer(name, value)

        self.register_buffer("mean", st(lambda m: m.mean))
        self.register_buffer("std", st(lambda m: m.std))
        # frozen stacks hold the masked weights of causal models; trainable ones hold them too and
        # re-apply the masks after every update (:meth:`apply_masks_`), which gives exactly the
        # updates of a masked forward (the masked entries' gradients only touch those entries)
        self._masked = trainable and any(m.settings.causal for m in models)
        maps = (lambda m: [(l.weight, l.bias) for l in [m.first_u] + [x for x in m.rest if isinstance(x, nn.Linear)]]
                if trainable else m.linear_maps())
        reg("W_ctx", st(lambda m: m.first_ctx.weight.T))
        reg("b_ctx", st(lambda m: m.first_ctx.bias[None, :]))
        reg("W_u", st(lambda m: maps(m)[0][0].T))
        lin = [i for i, l in enumerate(models[0].rest) if isinstance(l, nn.Linear)]
        self._lin = lin
        self.n_layers = len(lin)
        for j, i in enumerate(lin):
            reg(f"W{j}", st(lambda m: maps(m)[j + 1][0].T))
            reg(f"b{j}", st(lambda m: m.rest[i].bias[None, :]))
        if self._masked:
            cm = causal_masks(s0.hidden, s0.horizon, s0.layers)
            for j, mk in enumerate(cm):
                per = [mk.T if m.settings.causal else torch.ones_like(mk.T) for m in models]
                self.register_buffer(f"M{j}", torch.stack(per).contiguous(), persistent=False)
            self.apply_masks_()

    @torch.no_grad()
    def apply_masks_(self) -> None:
        """Zero the masked weights of the causal members (a trainable stack; call after each update)."""
        if self._masked:
            for j in range(-1, self.n_layers):
                (self.W_u if j < 0 else getattr(self, f"W{j}")).mul_(getattr(self, f"M{j + 1}"))

    def _w(self, j: int, members=None):
        """Weight (in, out) of linear map j (-1: the u layer); ``members``: only these members'."""
        w = self.W_u if j < 0 else getattr(self, f"W{j}")
        return w if members is None else w[members]

    def unstack(self) -> list[MLPPredictor]:
        """The member models as separate :class:`MLPPredictor` objects with the current weights."""
        out = []
        for m in range(self.M):
            norm = {f: (float(a), float(b)) for f, a, b in zip(FEATURES, self.mean[m], self.std[m])}
            net = MLPPredictor(self.member_settings[m], norm)
            with torch.no_grad():
                net.first_ctx.weight.copy_(self.W_ctx[m].T)
                net.first_ctx.bias.copy_(self.b_ctx[m, 0])
                net.first_u.weight.copy_(self.W_u[m].T)
                for j, i in enumerate(self._lin):
                    net.rest[i].weight.copy_(getattr(self, f"W{j}")[m].T)
                    net.rest[i].bias.copy_(getattr(self, f"b{j}")[m, 0])
            out.append(net.to(self.W_u.device).eval())
        return out

    def context_normalised(self, lookback, future_weather):
        """The u-independent first-layer part, (M, B, hidden), of :meth:`forward_normalised`."""
        return self.context_from_inputs(self.normalised_inputs(lookback, future_weather))

    def normalised_inputs(self, lookback, future_weather, members=None):
        """The first layer's u-independent inputs (n, B, lookback * 5 + horizon * 3): the lookback
        and the future weather in each member's normalised units, flattened (``members``: the n
        member indices of the rows, default all)."""
        sel = (lambda t: t) if members is None else (lambda t: t[members])  # noqa: E731
        n = self.M if members is None else len(members)
        lb, fw = lookback.reshape(n, -1, *lookback.shape[1:]), future_weather.reshape(n, -1, *future_weather.shape[1:])
        mean, std = sel(self.mean)[:, None, None, :], sel(self.std)[:, None, None, :]
        return torch.cat([((lb - mean) / std).flatten(2), ((fw - mean[..., 1:4]) / std[..., 1:4]).flatten(2)], dim=2)

    def context_from_inputs(self, inputs):
        """The u-independent first-layer part (M, B, hidden) from :meth:`normalised_inputs` (or
        :class:`vexcite.windows.StackedInputs`' ``inputs``, (M * B, ...) model-major)."""
        return torch.baddbmm(self.b_ctx, inputs.reshape(self.M, -1, inputs.shape[-1]), self.W_ctx)

    def head_normalised(self, h0, u, members=None):
        """Network outputs (n * B, H) from the context part ``h0`` (n, B, hidden) and ``u``
        (n * B, H); ``members``: the n member indices of ``h0``'s rows (default: all members)."""
        sel = (lambda t: t) if members is None else (lambda t: t[members])  # noqa: E731
        uu = u.reshape(h0.shape[0], -1, u.shape[-1])
        z = h0 + torch.bmm((uu - sel(self.mean)[:, None, 4:5]) / sel(self.std)[:, None, 4:5], self._w(-1, members))
        for j in range(self.n_layers):
            z = torch.baddbmm(sel(getattr(self, f"b{j}")), torch.relu(z), self._w(j, members))
        return z.reshape(-1, z.shape[-1])

    def forward_normalised(self, lookback, future_weather, u):
        """Network outputs in each model's own normalised units, (M * B, H) model-major (training)."""
        return self.head_normalised(self.context_normalised(lookback, future_weather), u)

    def normalised_target(self, target, lookback):
        """Training targets in each model's output units, (M * B, H) model-major."""
        return self.normalised_target_from(target, lookback[:, -1, 0])

    def normalised_target_from(self, target, T_last):
        """:meth:`normalised_target` from the last lookback temperature ``T_last`` (M * B,) [degC]."""
        t = self._split(target)
        if self.settings.output == "absolute":
            out = (t - self.mean[:, None, 0:1]) / self.std[:, None, 0:1]
        else:
            out = (t - self._split(T_last)[:, :, None]) / self.std[:, None, 0:1]
        return out.reshape(-1, out.shape[-1])

    def _split(self, x):
        return x.reshape(self.M, -1, *x.shape[1:])

    def encode(self, lookback, future_weather):
        lb = self._split(lookback)
        fw = self._split(future_weather)
        mean, std = self.mean[:, None, None, :], self.std[:, None, None, :]
        lb_n = (lb - mean) / std
        fw_n = (fw - mean[..., 1:4]) / std[..., 1:4]
        x = torch.cat([lb_n.flatten(2), fw_n.flatten(2)], dim=2)
        return {"h0": torch.baddbmm(self.b_ctx, x, self.W_ctx), "T_last": lb[:, :, -1, 0]}

    def predict(self, ctx, u):
        u = self._split(u)
        u_n = (u - self.mean[:, None, 4:5]) / self.std[:, None, 4:5]
        z = ctx["h0"] + torch.bmm(u_n, self._w(-1))
        for j in range(self.n_layers):
            z = torch.baddbmm(getattr(self, f"b{j}"), torch.relu(z), self._w(j))
        if self.settings.output == "absolute":
            out = z * self.std[:, None, 0:1] + self.mean[:, None, 0:1]
        else:
            out = ctx["T_last"][:, :, None] + z * self.std[:, None, 0:1]
        return out.reshape(-1, out.shape[-1])

    def predict_vjp(self, ctx, u):
        """``(T_hat, vjp)`` with ``vjp(g_T) = g_T @ dT_hat/du`` written out (no autograd graph).

        The gradient MPC's inner loop: one forward that keeps the ReLU masks and one backward of
        the input gradient only (no weight gradients), about half the cost of autograd for a few
        buildings (``benchmarks/mpc.py``); equal to autograd to float rounding (tests).
        """
        with torch.no_grad():
            u3 = self._split(u)
            s_u = self.std[:, None, 4:5]
            W = [self._w(j) for j in range(-1, self.n_layers)]
            z = ctx["h0"] + torch.bmm((u3 - self.mean[:, None, 4:5]) / s_u, W[0])
            masks = []
            for j in range(self.n_layers):
                masks.append(z > 0)
                z = torch.baddbmm(getattr(self, f"b{j}"), torch.relu(z), W[j + 1])
            s_T = self.std[:, None, 0:1]
            if self.settings.output == "absolute":
                out = z * s_T + self.mean[:, None, 0:1]
            else:
                out = ctx["T_last"][:, :, None] + z * s_T
            H = out.shape[-1]

        def vjp(g_T):
            with torch.no_grad():
                g = self._split(g_T) * s_T
                for j in reversed(range(self.n_layers)):
                    g = torch.bmm(g, W[j + 1].transpose(1, 2)) * masks[j]
                g = torch.bmm(g, W[0].transpose(1, 2)) / s_u
                return g.reshape(-1, g.shape[-1])

        return out.reshape(-1, H), vjp

    def forward(self, lookback, future_weather, u):
        return self.predict(self.encode(lookback, future_weather), u)


class EnsembleMLP(nn.Module):
    """Configurations of MLPs in one MPC batch, each the mean of one or several members.

    ``groups``: a list of G configurations, each a list of :class:`MLPPredictor` members; rows
    are configuration-major (``g * B + b``), like a stack. The prediction of a configuration is
    the mean of its members' predictions (an ensemble; a single member is the model itself). All
    members of all configurations run as one :class:`StackedMLP`; ``predict_vjp`` averages the
    members' written-out gradients, so the gradient MPC treats an ensemble like any model.

    ``scenarios``: one flag per configuration (or one for all); a flagged configuration's MPC
    objective is the mean of its members' objectives (:meth:`scenario_cost_and_grad`, used by
    :class:`vexcite.mpc.GradientMPC`) instead of the objective of the mean prediction.
    """

    def __init__(self, groups: list[list[MLPPredictor]], scenarios: bool | list[bool] = False):
        super().__init__()
        if not groups or not all(groups):
            raise ValueError("groups must be a non-empty list of non-empty lists of MLP models")
        flags = [bool(scenarios)] * len(groups) if isinstance(scenarios, bool) else [bool(f) for f in scenarios]
        if len(flags) != len(groups):
            raise ValueError(f"scenarios must be one bool or one per configuration ({len(groups)}), got {len(flags)}")
        self.has_scenarios = any(flags)
        members = [m for g in groups for m in g]
        self.stack = StackedMLP(members)
        self.settings = self.stack.settings
        self.G = len(groups)
        self.sizes = [len(g) for g in groups]
        self.register_buffer("_of", torch.tensor([gi for gi, g in enumerate(groups) for _ in g]), persistent=False)
        self.register_buffer("_n", torch.tensor([float(len(g)) for g in groups for _ in g], dtype=torch.float64),
                             persistent=False)
        self.register_buffer("_scen", torch.tensor([flags[gi] for gi, g in enumerate(groups) for _ in g]),
                             persistent=False)

    def _expand(self, x):
        B = x.shape[0] // self.G
        return x.reshape(self.G, B, *x.shape[1:])[self._of].reshape(-1, *x.shape[1:])

    def _reduce(self, y):
        M = len(self._of)
        y = y.reshape(M, -1, *y.shape[1:]) / self._n.to(y.dtype).reshape(M, *([1] * (y.dim())))
        out = torch.zeros(self.G, *y.shape[1:], dtype=y.dtype, device=y.device)
        out.index_add_(0, self._of, y)
        return out.reshape(-1, *y.shape[2:])

    def encode(self, lookback, future_weather):
        return self.stack.encode(self._expand(lookback), self._expand(future_weather))

    def predict(self, ctx, u):
        return self._reduce(self.stack.predict(ctx, self._expand(u)))

    def predict_vjp(self, ctx, u):
        T, vjp_m = self.stack.predict_vjp(ctx, self._expand(u))

        def vjp(g_T):
            # each member's share of d(mean)/dT_member is its weight; the members' u is the group's
            g = self._expand(g_T) / self._n.repeat_interleave(g_T.shape[0] // self.G)[:, None].to(g_T.dtype)
            gm = vjp_m(g)
            M = len(self._of)
            out = torch.zeros(self.G, g_T.shape[0] // self.G, gm.shape[-1], dtype=gm.dtype, device=gm.device)
            out.index_add_(0, self._of, gm.reshape(M, -1, gm.shape[-1]))
            return out.reshape(-1, gm.shape[-1])

        return self._reduce(T), vjp

    def scenario_cost_and_grad(self, ctx, u, cost_fn, need_grad: bool = True):
        """Objective per row and its gradient in u, with the members as scenarios where flagged.

        ``cost_fn(T_rows, E)`` returns ``(J, dJ/dT, dJ/du direct)`` for member rows, ``E``
        expanding a per-row tensor to member rows. A scenario configuration's objective is the
        mean over its members of the objective of each member's prediction; the others' is the
        objective of the mean prediction (every member row then holds the same value).
        """
        E = self._expand
        T_m, vjp_m = self.stack.predict_vjp(ctx, E(u))
        B = u.shape[0] // self.G
        scen = self._scen.repeat_interleave(B)[:, None]
        T_eval = torch.where(scen, T_m, E(self._reduce(T_m)))
        c_m, g_T, g_u = cost_fn(T_eval, E)
        c = self._reduce(c_m)
        if not need_grad:
            return c, None
        # d/du of the mean over members of J_m: the mean of (direct part + member's vjp); for a
        # mean configuration g_T is the same on every member row, which gives d J(mean)/du
        return c, self._reduce(g_u + vjp_m(g_T))

    def forward(self, lookback, future_weather, u):
        return self.predict(self.encode(lookback, future_weather), u)


class StackedPredictor(nn.Module):
    """Generic stacking (any architecture): model-major rows, one model call per group."""

    def __init__(self, models: list):
        super().__init__()
        self.models = nn.ModuleList(models)
        self.M = len(models)

    def encode(self, lookback, future_weather):
        lbs = lookback.reshape(self.M, -1, *lookback.shape[1:])
        fws = future_weather.reshape(self.M, -1, *future_weather.shape[1:])
        return {"ctx": [m.encode(a, b) for m, a, b in zip(self.models, lbs, fws)]}

    def predict(self, ctx, u):
        us = u.reshape(self.M, -1, u.shape[-1])
        return torch.cat([m.predict(c, uu) for m, c, uu in zip(self.models, ctx["ctx"], us)])

    def forward(self, lookback, future_weather, u):
        return self.predict(self.encode(lookback, future_weather), u)
