"""LSTM predictor (Appendix A: 3 layers of 192).

An encoder LSTM reads the normalised lookback (T, T_out, Q_dir, Q_dif, u); its final hidden and
cell states initialise a decoder LSTM of the same size that reads the horizon (T_out, Q_dir, Q_dif,
u); a linear head maps each decoder output to the temperature at the end of that interval.
``encode`` runs the encoder once; ``predict`` runs only the 48-step decoder, which is all an MPC
iteration needs to differentiate.
"""

from __future__ import annotations

import torch
from torch import nn

from vexcite.models.base import ModelSettings, Predictor

__all__ = ["LSTMPredictor"]


class LSTMPredictor(Predictor):
    def __init__(self, settings: ModelSettings, normalization):
        super().__init__(settings, normalization)
        s = settings
        self.encoder = nn.LSTM(5, s.hidden, s.layers, batch_first=True, dropout=s.dropout if s.layers > 1 else 0.0)
        self.decoder = nn.LSTM(4, s.hidden, s.layers, batch_first=True, dropout=s.dropout if s.layers > 1 else 0.0)
        self.head = nn.Linear(s.hidden, 1)

    def _encode(self, lb_n, fw_n):
        _, (h, c) = self.encoder(lb_n)
        return {"h": h, "c": c, "fw": fw_n}

    def _predict(self, ctx, u_n):
        x = torch.cat([ctx["fw"], u_n[:, :, None]], dim=2)
        y, _ = self.decoder(x, (ctx["h"], ctx["c"]))
        return self.head(y)[:, :, 0]
