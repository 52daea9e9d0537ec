"""Transformer predictor (Appendix A: 3 encoder blocks, d = 192, 4 heads, 2 dense decoder layers).

Tokens: one per lookback step and one per horizon step (lb + H = 144). A token's features are
(T, T_out, Q_dir, Q_dif, u, is_future), normalised. **The unknown future temperature enters the
horizon tokens as 0 (the training mean in normalised units) together with the flag is_future = 1**,
so the network knows which temperatures are measurements. A linear embedding to d, plus the
sinusoidal (cosine) positional encoding of Vaswani et al., feeds 3 encoder blocks (pre-norm,
ReLU feed-forward of width ``ff``, default 2 d); the outputs at the horizon tokens pass 2 dense
layers (d -> d -> 1) to the temperature at the end of each horizon interval.

The embedding is linear, so ``encode`` computes every u-independent part once; ``predict`` adds
the u column of the embedding and runs the encoder blocks. ``causal=True`` adds a causal attention
mask (token i attends to tokens <= i).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from vexcite.models.base import ModelSettings, Predictor

__all__ = ["TransformerPredictor", "StackedTransformer", "sinusoidal_encoding"]


def sinusoidal_encoding(n: int, d: int) -> torch.Tensor:
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    i = torch.arange(0, d, 2, dtype=torch.float32)
    div = torch.exp(-math.log(10000.0) * i / d)
    pe = torch.zeros(n, d)
    pe[:, 0::2] = torch.sin(pos * div)
    pe[:, 1::2] = torch.cos(pos * div[: pe[:, 1::2].shape[1]])
    return pe


class TransformerPredictor(Predictor):
    def __init__(self, settings: ModelSettings, normalization):
        super().__init__(settings, normalization)
        s = settings
        d = s.hidden
        self.embed_ctx = nn.Linear(5, d)  # T, T_out, Q_dir, Q_dif, is_future
        self.embed_u = nn.Linear(1, d, bias=False)
        self.register_buffer("pe", sinusoidal_encoding(s.lookback + s.horizon, d), persistent=False)
        layer = nn.TransformerEncoderLayer(d, s.heads, dim_feedforward=s.ff or 2 * d, dropout=s.dropout,
                                           batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, s.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d)
        self.decoder = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, 1))
        n = s.lookback + s.horizon
        mask = torch.triu(torch.full((n, n), float("-inf")), diagonal=1) if s.causal else None
        self.register_buffer("mask", mask, persistent=False)

    def _encode(self, lb_n, fw_n):
        B = lb_n.shape[0]
        H = self.settings.horizon
        zeros = lb_n.new_zeros(B, H, 1)
        fut = torch.cat([zeros, fw_n, lb_n.new_ones(B, H, 1)], dim=2)
        past = torch.cat([lb_n[:, :, :4], lb_n.new_zeros(B, lb_n.shape[1], 1)], dim=2)
        base = self.embed_ctx(torch.cat([past, fut], dim=1)) + self.pe
        # the lookback's u column is known: embed it now
        base = base.clone()
        base[:, : lb_n.shape[1]] = base[:, : lb_n.shape[1]] + self.embed_u(lb_n[:, :, 4:5])
        return {"base": base}

    def token_embedding(self, lookback, future_weather):
        """The u-independent part of the tokens' embedding (B, lb + H, d), from physical inputs."""
        return self._encode(self._norm_lookback(lookback), self._norm_weather(future_weather))["base"]

    def _predict(self, ctx, u_n):
        H = self.settings.horizon
        base = ctx["base"]
        fut = base[:, -H:] + self.embed_u(u_n[:, :, None])
        x = torch.cat([base[:, :-H], fut], dim=1)
        y = self.encoder(x, mask=self.mask)
        return self.decoder(self.norm(y[:, -H:]))[:, :, 0]


def _member_layer_norm(x, norm_w, norm_b, eps: float):
    """LayerNorm of ``x`` (M, ..., d) with each member's affine parameters (M, d)."""
    shape = (x.shape[0],) + (1,) * (x.dim() - 2) + (x.shape[-1],)
    return F.layer_norm(x, x.shape[-1:], eps=eps) * norm_w.reshape(shape) + norm_b.reshape(shape)


class StackedTransformer(nn.Module):
    """Several frozen :class:`TransformerPredictor` models evaluated as one batch (the MPC's predictor).

    Rows are model-major: with M models and B rows each, row ``m * B + b`` belongs to model m (as
    :class:`vexcite.models.StackedMLP`). ``encode`` runs each member's own embedding once; every
    encoder block then runs for all members together: batched matrix products with the members'
    weights, one scaled-dot-product attention over the M * B sequences. The predictions equal each
    model's own to float rounding (tests); the MPC differentiates it with autograd. On 2 CPU cores
    it is 2.6x faster than one call per model for 12 models x 2 targets and about 10 % slower for
    3 x 32 (``benchmarks/mpc.py``); on a GPU it is one set of kernels for all members.

    Parameters
    ----------
    models : list of TransformerPredictor
        Models of equal settings (their weights and normalisations may differ).
    """

    def __init__(self, models: list[TransformerPredictor]):
        super().__init__()
        if not isinstance(models, (list, tuple)) or not models or not all(
                isinstance(m, TransformerPredictor) for m in models):
            raise TypeError("StackedTransformer needs a non-empty list of TransformerPredictor models")
        s0 = models[0].settings
        if any(m.settings != s0 for m in models):
            raise ValueError("all stacked Transformer models must have the same settings")
        self.settings = s0
        self.M = len(models)
        self.members = nn.ModuleList(models)  # their embeddings run in ``encode``
        st = lambda f: torch.stack([f(m).detach() for m in models]).contiguous()  # noqa: E731
        self.register_buffer("mean", st(lambda m: m.mean))
        self.register_buffer("std", st(lambda m: m.std))
        self.register_buffer("w_u", st(lambda m: m.embed_u.weight[:, 0]))  # (M, d)
        self.eps = [(layer.norm1.eps, layer.norm2.eps) for layer in models[0].encoder.layers]
        self.final_eps = models[0].norm.eps
        for k in range(s0.layers):
            lay = lambda m: m.encoder.layers[k]  # noqa: E731
            self.register_buffer(f"W_in{k}", st(lambda m: lay(m).self_attn.in_proj_weight.T))  # (M, d, 3d)
            self.register_buffer(f"b_in{k}", st(lambda m: lay(m).self_attn.in_proj_bias[None]))
            self.register_buffer(f"W_out{k}", st(lambda m: lay(m).self_attn.out_proj.weight.T))
            self.register_buffer(f"b_out{k}", st(lambda m: lay(m).self_attn.out_proj.bias[None]))
            self.register_buffer(f"W_ff1{k}", st(lambda m: lay(m).linear1.weight.T))
            self.register_buffer(f"b_ff1{k}", st(lambda m: lay(m).linear1.bias[None]))
            self.register_buffer(f"W_ff2{k}", st(lambda m: lay(m).linear2.weight.T))
            self.register_buffer(f"b_ff2{k}", st(lambda m: lay(m).linear2.bias[None]))
            for j in (1, 2):
                self.register_buffer(f"norm{j}_w{k}", st(lambda m: getattr(lay(m), f"norm{j}").weight))
                self.register_buffer(f"norm{j}_b{k}", st(lambda m: getattr(lay(m), f"norm{j}").bias))
        self.register_buffer("norm_w", st(lambda m: m.norm.weight))
        self.register_buffer("norm_b", st(lambda m: m.norm.bias))
        self.register_buffer("W_dec1", st(lambda m: m.decoder[0].weight.T))
        self.register_buffer("b_dec1", st(lambda m: m.decoder[0].bias[None]))
        self.register_buffer("W_dec2", st(lambda m: m.decoder[2].weight.T))
        self.register_buffer("b_dec2", st(lambda m: m.decoder[2].bias[None]))
        self.register_buffer("mask", models[0].mask, persistent=False)

    def split_rows(self, x):
        """Model-major rows (M * B, ...) as (M, B, ...)."""
        return x.reshape(self.M, -1, *x.shape[1:])

    def encode(self, lookback, future_weather):
        """Context of the rows (model-major): each member's u-independent token embeddings
        (M, B, lb + H, d) and the last measured temperature."""
        lb, fw = self.split_rows(lookback), self.split_rows(future_weather)
        base = torch.stack([m.token_embedding(a, b) for m, a, b in zip(self.members, lb, fw)])
        return {"base": base, "T_last": lb[:, :, -1, 0]}

    def _linear(self, x, W, b):
        """``x @ W + b`` per member: x (M, B, T, i), W (M, i, o), b (M, 1, o)."""
        M, B, T, _ = x.shape
        return torch.baddbmm(b, x.reshape(M, B * T, -1), W).reshape(M, B, T, -1)

    def _block(self, x, k: int):
        s = self.settings
        M, B, T, d = x.shape
        e1, e2 = self.eps[k]
        g = lambda name: getattr(self, f"{name}{k}")  # noqa: E731
        qkv = self._linear(_member_layer_norm(x, g("norm1_w"), g("norm1_b"), e1), g("W_in"), g("b_in"))
        q, kk, v = (t.reshape(M * B, T, s.heads, d // s.heads).transpose(1, 2) for t in qkv.chunk(3, dim=-1))
        a = F.scaled_dot_product_attention(q, kk, v, attn_mask=self.mask)
        a = a.transpose(1, 2).reshape(M, B, T, d)
        x = x + self._linear(a, g("W_out"), g("b_out"))
        y = _member_layer_norm(x, g("norm2_w"), g("norm2_b"), e2)
        return x + self._linear(torch.relu(self._linear(y, g("W_ff1"), g("b_ff1"))), g("W_ff2"), g("b_ff2"))

    def predict(self, ctx, u):
        """T_hat (M * B, H) [degC] for the heating signals ``u`` (M * B, H), model-major rows."""
        H = self.settings.horizon
        base = ctx["base"]
        u_n = (self.split_rows(u) - self.mean[:, None, 4:5]) / self.std[:, None, 4:5]
        fut = base[:, :, -H:] + u_n[..., None] * self.w_u[:, None, None, :]
        x = torch.cat([base[:, :, :-H], fut], dim=2)
        for k in range(self.settings.layers):
            x = self._block(x, k)
        y = _member_layer_norm(x[:, :, -H:], self.norm_w, self.norm_b, self.final_eps)
        y = self._linear(torch.relu(self._linear(y, self.W_dec1, self.b_dec1)), self.W_dec2, self.b_dec2)[..., 0]
        s_T = self.std[:, None, 0:1]
        if self.settings.output == "absolute":
            out = y * s_T + self.mean[:, None, 0:1]
        else:
            out = ctx["T_last"][:, :, None] + y * s_T
        return out.reshape(-1, H)

    def forward(self, lookback, future_weather, u):
        return self.predict(self.encode(lookback, future_weather), u)
