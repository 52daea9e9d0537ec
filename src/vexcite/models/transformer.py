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
from torch import nn

from vexcite.models.base import ModelSettings, Predictor

__all__ = ["TransformerPredictor", "sinusoidal_encoding"]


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

    def _predict(self, ctx, u_n):
        H = self.settings.horizon
        base = ctx["base"]
        fut = base[:, -H:] + self.embed_u(u_n[:, :, None])
        x = torch.cat([base[:, :-H], fut], dim=1)
        y = self.encoder(x, mask=self.mask)
        return self.decoder(self.norm(y[:, -H:]))[:, :, 0]
