"""Generalized models behind one predictor interface (see :mod:`vexcite.models.base`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import torch

from vexcite.models.base import CheckpointError, FEATURES, ModelSettings, Predictor
from vexcite.models.lstm import LSTMPredictor
from vexcite.models.mlp import EnsembleMLP, MLPPredictor, StackedMLP, StackedPredictor
from vexcite.models.transformer import StackedTransformer, TransformerPredictor

__all__ = ["ModelSettings", "Predictor", "build_model", "save_model", "load_model", "ARCHS",
           "PAPER_SETTINGS", "CheckpointError", "FEATURES", "stack_models", "StackedMLP", "StackedTransformer",
           "StackedPredictor", "EnsembleMLP"]

ARCHS = ("mlp", "lstm", "transformer")
_CLASSES = {"mlp": MLPPredictor, "lstm": LSTMPredictor, "transformer": TransformerPredictor}
#: Appendix A of the paper: architecture settings and (batch size, learning rate)
PAPER_SETTINGS = {
    "mlp": (ModelSettings("mlp", hidden=125, layers=3), 64, 1e-3),
    "lstm": (ModelSettings("lstm", hidden=192, layers=3), 96, 1e-3),
    "transformer": (ModelSettings("transformer", hidden=192, layers=3, heads=4), 128, 4e-4),
}
FORMAT = "vexcite-model-1"


def build_model(settings: ModelSettings, normalization: dict) -> Predictor:
    """A freshly initialised predictor (seed torch's generator before calling for reproducibility).

    ``normalization``: ``{feature: (mean, std)}`` for every feature of :data:`FEATURES`, finite,
    std > 0 (a zero std stands for 1).
    """
    if not isinstance(settings, ModelSettings):
        raise TypeError(f"settings must be a ModelSettings, got {type(settings).__name__}")
    if not isinstance(normalization, dict):
        raise TypeError(f"normalization must be a dict {{feature: (mean, std)}}, got {type(normalization).__name__}")
    for f, v in normalization.items():
        if f in FEATURES and (not isinstance(v, (tuple, list)) or len(v) != 2):
            raise TypeError(f"normalization[{f!r}] must be (mean, std), got {v!r}")
    return _CLASSES[settings.arch](settings, normalization)


def save_model(model: Predictor, path, extra: dict | None = None) -> Path:
    """Save weights, settings, normalisation and ``extra`` (e.g. the training log) in one file."""
    from vexcite.io import atomic_write

    blob = {"format": FORMAT, "settings": model.settings.to_dict(),
            "normalization": model.normalization, "state_dict": model.state_dict(),
            "extra": json.loads(json.dumps(extra or {}, default=str))}
    return atomic_write(path, lambda p: torch.save(blob, p))


def load_model(path, settings: ModelSettings | None = None, map_location="cpu") -> tuple[Predictor, dict]:
    """Load a model file; ``settings`` (optional) must match the file's. Returns (model, extra)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {str(path)!r}")
    if settings is not None and not isinstance(settings, ModelSettings):
        raise TypeError(f"settings must be a ModelSettings or None, got {type(settings).__name__}")
    try:
        torch.device(map_location) if isinstance(map_location, str) else None
    except RuntimeError as e:
        raise ValueError(f"map_location must be a torch device such as 'cpu' or 'cuda', got {map_location!r} ({e})"
                         ) from None
    try:
        blob = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:
        raise CheckpointError(f"{path} is not a readable model file ({e}); delete it to have it recomputed") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise CheckpointError(f"{path.name} is not a vexcite model file")
    try:
        s = ModelSettings(**blob["settings"])
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path.name} holds no valid model settings ({e}); delete it to have it recomputed"
                              ) from None
    if settings is not None and s != settings:
        diff = {k: (v, getattr(settings, k)) for k, v in s.to_dict().items() if getattr(settings, k) != v}
        raise CheckpointError(f"{path.name} holds a model with other settings (file vs asked): {diff}")
    try:
        model = build_model(s, blob["normalization"])
        model.load_state_dict(blob["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{path.name}: its weights or normalisation do not fit its settings "
                              f"({str(e).splitlines()[0][:160]}); delete it to have it recomputed") from None
    model.eval()
    return model, blob.get("extra", {})


def stack_models(models: list):
    """One predictor for several models (model-major rows): batched kernels for MLPs and for
    Transformers of one settings, the generic :class:`StackedPredictor` (one call per model) otherwise.

    LSTMs stay one call per model: a stacked LSTM with a written-out backward pass (tested equal to
    autograd) was measured no faster on a CPU (1.0x for 12 models x 2 targets, 0.76x for 12 x 32),
    whose LSTM step is bound by the 48 x 3 small recurrent products and the gates' elementwise work."""
    if all(isinstance(m, MLPPredictor) for m in models) and len({dataclasses.replace(m.settings, causal=False)
                                                                 for m in models}) == 1:
        return StackedMLP(models)
    if all(isinstance(m, TransformerPredictor) for m in models) and len({m.settings for m in models}) == 1:
        return StackedTransformer(models)
    return StackedPredictor(models)
