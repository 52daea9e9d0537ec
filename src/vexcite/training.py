"""Training of the generalized models (SPEC §5, paper §2.3.2).

Adam on the MSE of the normalised horizon temperatures; validation on winter B after every epoch;
the checkpoint with the best validation loss is kept; early stopping after ``patience`` epochs
without improvement. Training is seeded and deterministic on the CPU (weights initialised from
``seed``, each epoch's shuffle from ``(seed, epoch)``), resumable (a checkpoint after every epoch,
written atomically, holds the model, optimiser, best state and log), and runs on CUDA when one is
available (``device="auto"``) with no code change.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from vexcite.io import atomic_write
from vexcite.models import ModelSettings, Predictor, build_model

__all__ = ["TrainSettings", "TrainResult", "train", "evaluate", "resolve_device"]


@dataclass(frozen=True)
class TrainSettings:
    """Optimisation settings (Appendix A gives batch size and learning rate per architecture)."""

    batch_size: int = 64
    lr: float = 1e-3
    #: maximum number of epochs and early-stopping patience [epochs]
    epochs: int = 100
    patience: int = 10
    #: keep every ``stride``-th training window (1 = all); validation windows every ``val_stride``-th
    stride: int = 1
    val_stride: int = 1
    seed: int = 0
    #: "auto" (CUDA if available), "cpu" or "cuda"
    device: str = "auto"

    def __post_init__(self):
        for name in ("batch_size", "epochs", "stride", "val_stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not isinstance(self.patience, int) or self.patience < 0:
            raise ValueError(f"patience must be an integer >= 0, got {self.patience!r}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr!r}")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device must be 'auto', 'cpu' or 'cuda', got {self.device!r}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class TrainResult:
    model: Predictor
    log: list[dict]
    best_epoch: int
    best_val: float
    seconds: float


def resolve_device(device: str) -> torch.device:
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("device='cuda' asked for, but CUDA is not available")
    return torch.device(device)


def _to(batch: dict, device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


@torch.no_grad()
def evaluate(model: Predictor, dataset, batch_size: int = 512) -> dict:
    """Validation metrics: MSE in the network's normalised units and MAE [K] per horizon step."""
    device = next(model.parameters()).device
    model.eval()
    se, n = 0.0, 0
    ae = None
    for b in dataset.loader(batch_size, shuffle=False):
        b = _to(b, device)
        out = model.forward_normalised(b["lookback"], b["future_weather"], b["future_u"])
        tgt = model.normalised_target(b["target"], b["lookback"])
        se += float(((out - tgt) ** 2).sum())
        T_hat = model._denorm(out, b["lookback"][:, -1, 0])
        e = (T_hat - b["target"]).abs().sum(0)
        ae = e if ae is None else ae + e
        n += out.shape[0]
    mae = (ae / n).cpu()
    return {"mse": se / (n * out.shape[1]), "mae": float(mae.mean()), "mae_1h": float(mae[3]),
            "mae_by_step": mae.tolist()}


def train(settings: ModelSettings, train_ds, val_ds, ts: TrainSettings = TrainSettings(), *,
          checkpoint: Path | None = None, progress: bool = True, desc: str = "",
          stop_after: int | None = None) -> TrainResult:
    """Train a fresh model of ``settings`` on ``train_ds``, selecting on ``val_ds``.

    ``train_ds``/``val_ds`` are :class:`vexcite.datasets.WindowDataset` objects; their stride is
    their own (``ts.stride`` applies when the experiment builds them). ``checkpoint``: a path for
    the resumable state; if it exists and matches the settings, training continues from it.
    ``stop_after``: stop after this many epochs of this call (to test resuming).
    """
    device = resolve_device(ts.device)
    torch.manual_seed(ts.seed)
    model = build_model(settings, train_ds.normalization).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=ts.lr)
    log: list[dict] = []
    best_state, best_val, best_epoch, start_epoch, elapsed = None, float("inf"), -1, 0, 0.0
    key = {"model": settings.to_dict(), "train": ts.to_dict(), "n_train": len(train_ds), "n_val": len(val_ds)}
    if checkpoint is not None and Path(checkpoint).is_file():
        ck = torch.load(checkpoint, map_location=device, weights_only=False)
        if ck.get("key") == key:
            model.load_state_dict(ck["model"])
            opt.load_state_dict(ck["opt"])
            log, best_val, best_epoch = ck["log"], ck["best_val"], ck["best_epoch"]
            best_state = ck["best_state"]
            start_epoch, elapsed = ck["epoch"] + 1, ck["elapsed"]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=ts.epochs, initial=start_epoch, desc=desc or settings.arch, unit="epoch")
    done_here = 0
    epoch = start_epoch
    while epoch < ts.epochs and (epoch - best_epoch - 1 < ts.patience or best_epoch < 0):
        t0 = time.perf_counter()
        model.train()
        tot, n = 0.0, 0
        for b in train_ds.loader(ts.batch_size, shuffle=True, seed=ts.seed * 100_003 + epoch):
            b = _to(b, device)
            out = model.forward_normalised(b["lookback"], b["future_weather"], b["future_u"])
            loss = torch.mean((out - model.normalised_target(b["target"], b["lookback"])) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * out.shape[0]
            n += out.shape[0]
        val = evaluate(model, val_ds)
        dt = time.perf_counter() - t0
        elapsed += dt
        log.append({"epoch": epoch, "train_loss": tot / n, "val_loss": val["mse"], "val_mae": val["mae"],
                    "val_mae_1h": val["mae_1h"], "seconds": dt})
        if val["mse"] < best_val:
            best_val, best_epoch = val["mse"], epoch
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        if checkpoint is not None:
            blob = {"key": key, "model": model.state_dict(), "opt": opt.state_dict(), "log": log,
                    "best_val": best_val, "best_epoch": best_epoch, "best_state": best_state,
                    "epoch": epoch, "elapsed": elapsed}
            atomic_write(checkpoint, lambda p: torch.save(blob, p))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(train=f"{tot / n:.4f}", val=f"{val['mse']:.4f}", best=best_epoch)
        epoch += 1
        done_here += 1
        if stop_after is not None and done_here >= stop_after:
            break
    if bar is not None:
        bar.close()
    model.load_state_dict(best_state)
    model.eval()
    return TrainResult(model=model, log=log, best_epoch=best_epoch, best_val=best_val, seconds=elapsed)
