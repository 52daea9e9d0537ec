"""The predictor interface every generalized model implements (paper §2.3.2).

See the book's Methods page, *Generalized models*.

A predictor maps (lookback window, future weather, future heating signal) to the indoor temperature
over the horizon, in physical units:

``T_hat[:, k]`` [degC], k = 0..H-1, is the temperature at the end of future interval k (T_1..T_H).

Inputs (physical units, float tensors):

- ``lookback`` (B, lb, 5): columns T [degC], T_out [degC], Q_dir [W/m2], Q_dif [W/m2], u [-];
  the last row is the interval that just ended (its T is the temperature now);
- ``future_weather`` (B, H, 3): T_out, Q_dir, Q_dif of the H future intervals (perfect forecast);
- ``u`` (B, H): the heating signal of the H future intervals.

The interface has two parts so that MPC can reuse work across its optimiser iterations:
``encode(lookback, future_weather)`` returns a *context* that does not depend on ``u``, and
``predict(context, u)`` returns ``T_hat`` and is differentiable in ``u``. ``forward`` is both.
Normalisation (training-split statistics) lives inside the model; callers never see normalised
units. ``output="absolute"`` predicts normalised temperatures, ``"residual"`` the normalised change
from the last measured temperature.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from vexcite.checks import integer, real_number

__all__ = ["ModelSettings", "Predictor", "FEATURES", "CheckpointError"]

FEATURES = ("T", "T_out", "Q_dir", "Q_dif", "u")
OUTPUTS = ("absolute", "residual")


class CheckpointError(ValueError):
    """A model file does not match the architecture or settings asked for."""


@dataclass(frozen=True)
class ModelSettings:
    """Architecture settings of a generalized model (Appendix A).

    arch: "mlp", "lstm" or "transformer"; hidden: width (MLP 125, LSTM/Transformer 192);
    layers: hidden layers (MLP), LSTM layers, or Transformer encoder blocks (3);
    heads: attention heads (Transformer, 4); ff: Transformer feed-forward width (2 x hidden);
    lookback, horizon: 96 and 48 steps; output: "absolute" (default) or "residual";
    dropout: 0 (training is deterministic); causal: a causal attention mask (Transformer) or
    autoregressive weight masks (MLP: T_hat_k depends on u_0..u_k only).
    """

    arch: str
    hidden: int
    layers: int = 3
    heads: int = 4
    ff: int | None = None
    lookback: int = 96
    horizon: int = 48
    output: str = "absolute"
    dropout: float = 0.0
    causal: bool = False

    def __post_init__(self):
        if self.arch not in ("mlp", "lstm", "transformer"):
            raise ValueError(f"arch must be 'mlp', 'lstm' or 'transformer', got {self.arch!r}")
        if self.output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {self.output!r}")
        for name in ("hidden", "layers", "heads", "lookback", "horizon"):
            object.__setattr__(self, name, integer(name, getattr(self, name), lo=1))
        if self.ff is not None:
            object.__setattr__(self, "ff", integer("ff", self.ff, lo=1))
        object.__setattr__(self, "dropout", real_number("dropout", self.dropout, lo=0.0, hi=1.0, hi_open=True))
        if not isinstance(self.causal, (bool, np.bool_)):
            raise TypeError(f"causal must be True or False, got {self.causal!r}")
        object.__setattr__(self, "causal", bool(self.causal))
        if self.arch == "transformer" and self.hidden % self.heads:
            raise ValueError(f"hidden ({self.hidden}) must be divisible by heads ({self.heads})")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class Predictor(nn.Module):
    """Base class: normalisation buffers, input checks, ``encode``/``predict``/``forward``, save/load."""

    def __init__(self, settings: ModelSettings, normalization: dict[str, tuple[float, float]]):
        super().__init__()
        self.settings = settings
        missing = [f for f in FEATURES if f not in normalization]
        if missing:
            raise ValueError(f"normalization lacks the features {missing}; needs {list(FEATURES)}")
        mean = torch.tensor([float(normalization[f][0]) for f in FEATURES])
        std = torch.tensor([float(normalization[f][1]) or 1.0 for f in FEATURES])
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)

    # ----- normalisation helpers --------------------------------------------------------------
    @property
    def normalization(self) -> dict[str, tuple[float, float]]:
        return {f: (float(m), float(s)) for f, m, s in zip(FEATURES, self.mean, self.std)}

    def _norm_lookback(self, lookback):
        return (lookback - self.mean) / self.std

    def _norm_weather(self, fw):
        return (fw - self.mean[1:4]) / self.std[1:4]

    def _norm_u(self, u):
        return (u - self.mean[4]) / self.std[4]

    def output_to_temperature(self, out, T_last):
        """The network's output ``out`` (B, H) in its own units (see ``output``) as T_hat (B, H) [degC];
        ``T_last`` (B,) [degC] is the last measured temperature (the base of a residual output)."""
        if self.settings.output == "absolute":
            return out * self.std[0] + self.mean[0]
        return T_last[:, None] + out * self.std[0]

    def normalised_target(self, target, lookback):
        """The training target in the network's output units (see ``output``)."""
        if self.settings.output == "absolute":
            return (target - self.mean[0]) / self.std[0]
        return (target - lookback[:, -1:, 0]) / self.std[0]

    # ----- checks -----------------------------------------------------------------------------
    def _check(self, lookback=None, future_weather=None, u=None, nan: bool = True):
        s = self.settings
        for name, x, shape in (("lookback", lookback, (s.lookback, 5)),
                               ("future_weather", future_weather, (s.horizon, 3)),
                               ("u", u, (s.horizon,))):
            if x is None:
                continue
            if not isinstance(x, torch.Tensor):
                raise TypeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
            if x.dtype != self.mean.dtype:
                raise TypeError(f"{name} has dtype {x.dtype}, the model {self.mean.dtype} (convert one with .to())")
            if x.dim() != len(shape) + 1 or tuple(x.shape[1:]) != shape:
                raise ValueError(f"{name} must have shape (batch, {', '.join(map(str, shape))}), "
                                 f"got {tuple(x.shape)}")
            if nan and torch.isnan(x).any():
                raise ValueError(f"{name} contains NaN")
        sizes = {name: x.shape[0] for name, x in (("lookback", lookback), ("future_weather", future_weather),
                                                   ("u", u)) if isinstance(x, torch.Tensor)}
        if len(set(sizes.values())) > 1:
            raise ValueError(f"the inputs must have the same batch size, got {sizes}")

    # ----- the interface ------------------------------------------------------------------------
    def encode(self, lookback, future_weather):
        """Context for ``predict`` from the lookback and the weather forecast (independent of u)."""
        self._check(lookback, future_weather)
        ctx = self._encode(self._norm_lookback(lookback), self._norm_weather(future_weather))
        ctx["T_last"] = lookback[:, -1, 0]
        return ctx

    def predict(self, context: dict, u):
        """T_hat (B, H) [degC] for the heating signal ``u`` (B, H); differentiable in ``u``.

        Only the shape of ``u`` is checked here (this is the MPC's inner loop); ``forward`` also
        rejects NaN in ``u``.
        """
        self._check(u=u, nan=False)
        if u.shape[0] != context["T_last"].shape[0]:
            raise ValueError(f"u has a batch of {u.shape[0]}, the context {context['T_last'].shape[0]}")
        out = self._predict(context, self._norm_u(u))
        return self.output_to_temperature(out, context["T_last"])

    def forward(self, lookback, future_weather, u):
        self._check(lookback, future_weather, u)
        return self.predict(self.encode(lookback, future_weather), u)

    def forward_normalised(self, lookback, future_weather, u):
        """Network output in its own units (for the training loss)."""
        self._check(lookback, future_weather, u)
        ctx = self._encode(self._norm_lookback(lookback), self._norm_weather(future_weather))
        return self._predict(ctx, self._norm_u(u))

    def _encode(self, lb_n, fw_n) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    def _predict(self, ctx: dict, u_n):  # pragma: no cover - abstract
        raise NotImplementedError
