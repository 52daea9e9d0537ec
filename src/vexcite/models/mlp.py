"""MLP predictor (Appendix A: 3 hidden layers of 125, ReLU).

The input is the flattened normalised lookback (lb x 5), future weather (H x 3) and future u (H).
The first layer is split exactly into its u-independent part (computed once by ``encode``) and its
u part, so an MPC iteration costs one (B, H) x (H, hidden) product plus the remaining layers.
"""

from __future__ import annotations

import torch
from torch import nn

from vexcite.models.base import ModelSettings, Predictor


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

    def _encode(self, lb_n, fw_n):
        x = torch.cat([lb_n.flatten(1), fw_n.flatten(1)], dim=1)
        return {"h0": self.first_ctx(x)}

    def _predict(self, ctx, u_n):
        return self.rest(ctx["h0"] + self.first_u(u_n))
