"""Training one model: settings, the epoch loop, early stopping, evaluation (paper §2.3.2,
Appendix A; see the package docstring)."""

from __future__ import annotations

import re
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import torch

from vexcite import progress as progress_bars
from vexcite.checks import integer, real_number
from vexcite.devices import DEVICES, resolve_device
from vexcite.io import atomic_write, optional_field, settings_dict
from vexcite.models import ModelSettings, Predictor, build_model

__all__ = ["TrainSettings", "TrainResult", "Member", "train", "evaluate", "resolve_device", "EarlyStopping",
           "EpochLoop", "batch_to", "adam", "CheckpointWarning"]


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
    #: Adam's fused kernel (one pass over the weights per step, about 10x faster than the
    #: per-tensor loop on a CPU for the stacked MLPs); the same algorithm, rounded differently
    fused_adam: bool = True
    #: beyond the paper: Gaussian noise on the lookback and weather inputs during training, in units
    #: of each feature's standard deviation (0: none)
    input_noise: float = optional_field(0.0)
    #: beyond the paper: weight horizon step k of the loss by exp(-k / tau), normalised to mean 1
    #: (0: uniform, the paper's MSE)
    horizon_tau: float = optional_field(0.0)
    #: beyond the paper: weight of the acausal-sensitivity penalty (0: none). Per window a split m
    #: is drawn and the plan after m replaced by another window's; the squared change of the
    #: predictions up to m (which a physical model leaves unchanged) is added to the loss
    acausal_penalty: float = optional_field(0.0)

    def __post_init__(self):
        for name, lo in (("batch_size", 1), ("epochs", 1), ("stride", 1), ("val_stride", 1), ("patience", 0),
                         ("seed", 0)):
            object.__setattr__(self, name, integer(name, getattr(self, name), lo=lo))
        real_number("lr", self.lr, lo=0.0, lo_open=True)
        for name in ("input_noise", "horizon_tau", "acausal_penalty"):
            real_number(name, getattr(self, name), lo=0.0)
        if not isinstance(self.fused_adam, bool):
            raise ValueError(f"fused_adam must be True or False, got {self.fused_adam!r}")
        if self.device not in DEVICES:
            raise ValueError(f"device must be one of {DEVICES}, got {self.device!r}")

    def to_dict(self) -> dict:
        """The settings; the options beyond the paper appear only where set, so that the keys of
        paper-faithful models do not change with them."""
        return settings_dict(self)


@dataclass
class TrainResult:
    """A trained model and how it was trained."""

    #: the model at its best epoch, in evaluation mode
    model: Predictor
    #: one entry per epoch: ``epoch``, ``train_loss``, ``val_loss`` (MSE in normalised units),
    #: ``val_mae``, ``val_mae_1h`` [K], ``seconds`` [s]
    log: list[dict]
    #: epoch (0-based) and validation loss (normalised MSE) of the best epoch
    best_epoch: int
    best_val: float
    #: training time [s] (for a stacked member: the group's time divided by the members)
    seconds: float


class Member(NamedTuple):
    """One model of :func:`train_stacked`: its data and settings."""

    #: training windows (:class:`vexcite.windows.WindowDataset`)
    train: object
    #: validation windows
    val: object
    settings: TrainSettings


def batch_to(batch: dict, device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def adam(params, ts: TrainSettings) -> torch.optim.Adam:
    """Adam with the learning rate of ``ts`` (PyTorch's defaults otherwise), fused where ``ts`` says."""
    return torch.optim.Adam(params, lr=ts.lr, fused=ts.fused_adam)


class CheckpointWarning(UserWarning):
    """A training checkpoint could not be read and was set aside; training starts over."""


#: What every training checkpoint holds besides the caller's state.
_CHECKPOINT_FIELDS = ("key", "epoch", "elapsed")


def _load_checkpoint(checkpoint, key, device) -> dict | None:
    """The checkpoint's contents if it exists and was written for ``key``, else None.

    Read weights-only (tensors and plain data; nothing in the file is executed). A file that does
    not read as a checkpoint is renamed ``<name>.corrupt`` with a :class:`CheckpointWarning`, so the
    training starts over instead of staying blocked, and nothing is lost for inspection.
    """
    if checkpoint is None or not Path(checkpoint).is_file():
        return None
    path = Path(checkpoint)
    try:
        ck = torch.load(path, map_location=device, weights_only=True)
        if not isinstance(ck, dict) or any(k not in ck for k in _CHECKPOINT_FIELDS):
            raise ValueError(f"not a training checkpoint (needs the entries {list(_CHECKPOINT_FIELDS)})")
    except Exception as e:  # noqa: BLE001 - any unreadable file: set aside, train from the start
        aside = path.with_name(path.name + ".corrupt")
        path.replace(aside)
        why = re.sub(r"\x1b\[[0-9;]*m", "", (str(e).splitlines() or [""])[0])[:160]
        warnings.warn(f"{path} is not a readable training checkpoint ({type(e).__name__}: {why}); "
                      f"moved to {aside.name}, training starts from epoch 0", CheckpointWarning, stacklevel=3)
        return None
    return ck if ck.get("key") == key else None


def _save_checkpoint(checkpoint, blob: dict) -> None:
    if checkpoint is not None:
        atomic_write(checkpoint, lambda p: torch.save(blob, p))


@dataclass
class EarlyStopping:
    """Model selection and early stopping of one model (paper §2.3.2).

    The weights of the epoch with the best validation loss are kept; training stops after
    ``epochs`` epochs, or after ``patience`` epochs without improvement once there is a best epoch.
    """

    #: maximum number of epochs
    epochs: int
    #: epochs without improvement before stopping
    patience: int
    #: one entry per epoch (see :class:`TrainResult`)
    log: list[dict] = field(default_factory=list)
    best_val: float = float("inf")
    #: -1 before the first finite validation loss
    best_epoch: int = -1
    #: weights of the best epoch
    best_state: dict | None = None

    def keep_training(self, epoch: int) -> bool:
        """Whether to train epoch ``epoch`` (0-based)."""
        return epoch < self.epochs and (epoch - self.best_epoch - 1 < self.patience or self.best_epoch < 0)

    def record(self, epoch: int, train_loss: float, val: dict, seconds: float, state: Callable[[], dict]) -> None:
        """Log an epoch (``val`` from :func:`evaluate`); keep ``state()`` if it is the best so far."""
        self.log.append({"epoch": epoch, "train_loss": train_loss, "val_loss": val["mse"], "val_mae": val["mae"],
                         "val_mae_1h": val["mae_1h"], "seconds": seconds})
        if val["mse"] < self.best_val:
            self.best_val, self.best_epoch = val["mse"], epoch
            self.best_state = state()


class EpochLoop:
    """The epochs of one training run: resumed, timed, checkpointed, shown as a progress bar.

    ``checkpoint`` (path or None) is read if it was written for ``key`` (settings, data sizes);
    ``resumed`` then holds its contents, from which the caller restores its model, optimiser and
    selection. ``start_epoch`` is this call's first epoch, ``elapsed`` the training time so far [s];
    ``total``, ``desc`` and ``progress`` set the progress bar (:func:`vexcite.progress.bar`);
    ``stop_after`` stops after this many epochs of this call (to test resuming).
    """

    def __init__(self, checkpoint, key: dict, device, *, total: int, desc: str, progress: bool,
                 stop_after: int | None):
        self.checkpoint, self.key = checkpoint, key
        self.resumed = _load_checkpoint(checkpoint, key, device)
        self.start_epoch = 0 if self.resumed is None else self.resumed["epoch"] + 1
        self.elapsed = 0.0 if self.resumed is None else self.resumed["elapsed"]
        self.total, self.desc, self.progress, self.stop_after = total, desc, progress, stop_after
        self._bar = None
        self._t0 = 0.0

    def epochs(self, keep_going: Callable[[int], bool]) -> Iterator[int]:
        """The epochs to train, from ``start_epoch`` while ``keep_going(epoch)``; the body of each
        calls :meth:`lap` after validation and :meth:`end_epoch` last."""
        if self.progress:
            self._bar = progress_bars.bar(total=self.total, initial=self.start_epoch, desc=self.desc, unit="epoch")
        epoch, done_here = self.start_epoch, 0
        try:
            while keep_going(epoch):
                self._t0 = time.perf_counter()
                yield epoch
                epoch += 1
                done_here += 1
                if self.stop_after is not None and done_here >= self.stop_after:
                    break
        finally:
            if self._bar is not None:
                self._bar.close()

    def lap(self) -> float:
        """Seconds since the epoch began (added to ``elapsed``)."""
        dt = time.perf_counter() - self._t0
        self.elapsed += dt
        return dt

    def end_epoch(self, epoch: int, state: dict, **postfix) -> None:
        """Write the checkpoint (``state`` with the key, the epoch and the time) and advance the bar."""
        _save_checkpoint(self.checkpoint, {"key": self.key, **state, "epoch": epoch, "elapsed": self.elapsed})
        if self._bar is not None:
            self._bar.update(1)
            self._bar.set_postfix(**postfix)


@torch.no_grad()
def evaluate(model: Predictor, dataset, batch_size: int = 512) -> dict:
    """Validation metrics of ``model`` on ``dataset``.

    Returns
    -------
    dict
        ``mse``: MSE in the network's normalised units; ``mae``: MAE [K] over the horizon;
        ``mae_1h``: MAE [K] of the 1 h-ahead (4th) step; ``mae_by_step``: MAE [K] per horizon step.
    """
    device = next(model.parameters()).device
    model.eval()
    se, n = 0.0, 0
    ae = None
    for b in dataset.loader(batch_size, shuffle=False):
        b = batch_to(b, device)
        out = model.forward_normalised(b["lookback"], b["future_weather"], b["future_u"])
        tgt = model.normalised_target(b["target"], b["lookback"])
        se += float(((out - tgt) ** 2).sum())
        T_hat = model.output_to_temperature(out, b["lookback"][:, -1, 0])
        e = (T_hat - b["target"]).abs().sum(0)
        ae = e if ae is None else ae + e
        n += out.shape[0]
    mae = (ae / n).cpu()
    return {"mse": se / (n * out.shape[1]), "mae": float(mae.mean()), "mae_1h": float(mae[3]),
            "mae_by_step": mae.tolist()}


def train(settings: ModelSettings, train_ds, val_ds, ts: TrainSettings = TrainSettings(), *,
          checkpoint: Path | None = None, progress: bool = True, desc: str = "",
          stop_after: int | None = None) -> TrainResult:
    """Train a fresh model of ``settings`` on ``train_ds``, selecting on ``val_ds`` (paper §2.3.2).

    Parameters
    ----------
    settings : ModelSettings
        Architecture (paper Appendix A).
    train_ds, val_ds : vexcite.windows.WindowDataset
        Training (winter A) and validation (winter B) windows; their stride is their own
        (``ts.stride`` applies when the experiment builds them).
    ts : TrainSettings
        Batch size, learning rate, epochs, patience, seed, device and the options beyond the paper.
    checkpoint : path or None
        File of the resumable state, written after every epoch; if it exists and matches the
        settings and data sizes, training continues from it.
    progress : bool
        Show a progress bar over the epochs.
    desc : str
        Label of the progress bar (default the architecture).
    stop_after : int or None
        Stop after this many epochs of this call (to test resuming).

    Returns
    -------
    TrainResult
        The model at its best epoch (in evaluation mode), the log, the best epoch and validation
        loss, and the training time [s].

    Raises
    ------
    RuntimeError
        If ``ts.device`` is "cuda" and CUDA is not available.

    Notes
    -----
    Adam on the MSE of the normalised horizon temperatures T_1..T_H; each epoch's shuffle is
    seeded from ``(ts.seed, epoch)``; validation after every epoch; the weights of the best
    validation loss are kept and training stops after ``ts.patience`` epochs without improvement
    (:class:`EarlyStopping`).
    """
    device = resolve_device(ts.device)
    torch.manual_seed(ts.seed)
    model = build_model(settings, train_ds.normalization).to(device)
    opt = adam(model.parameters(), ts)
    stop = EarlyStopping(ts.epochs, ts.patience)
    key = {"model": settings.to_dict(), "train": ts.to_dict(), "n_train": len(train_ds), "n_val": len(val_ds)}
    loop = EpochLoop(checkpoint, key, device, total=ts.epochs, desc=desc or settings.arch, progress=progress,
                     stop_after=stop_after)
    ck = loop.resumed
    if ck is not None:
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        stop.log, stop.best_val, stop.best_epoch = ck["log"], ck["best_val"], ck["best_epoch"]
        stop.best_state = ck["best_state"]
    for epoch in loop.epochs(stop.keep_training):
        model.train()
        tot, n = 0.0, 0
        for b in train_ds.loader(ts.batch_size, shuffle=True, seed=ts.seed * 100_003 + epoch):
            b = batch_to(b, device)
            out = model.forward_normalised(b["lookback"], b["future_weather"], b["future_u"])
            loss = torch.mean((out - model.normalised_target(b["target"], b["lookback"])) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * out.shape[0]
            n += out.shape[0]
        val = evaluate(model, val_ds)
        dt = loop.lap()
        stop.record(epoch, tot / n, val, dt, lambda: {k: v.detach().clone() for k, v in model.state_dict().items()})
        loop.end_epoch(epoch, {"model": model.state_dict(), "opt": opt.state_dict(), "log": stop.log,
                               "best_val": stop.best_val, "best_epoch": stop.best_epoch,
                               "best_state": stop.best_state},
                       train=f"{tot / n:.4f}", val=f"{val['mse']:.4f}", best=stop.best_epoch)
    model.load_state_dict(stop.best_state)
    model.eval()
    return TrainResult(model=model, log=stop.log, best_epoch=stop.best_epoch, best_val=stop.best_val,
                       seconds=loop.elapsed)
