"""Training of the generalized models (paper §2.3.2, Appendix A; see the book's Methods page,
*Generalized models*).

Adam on the MSE of the normalised horizon temperatures; validation on winter B after every epoch;
the checkpoint with the best validation loss is kept; early stopping after ``patience`` epochs
without improvement. Training is seeded and deterministic on the CPU (weights initialised from
``seed``, each epoch's shuffle from ``(seed, epoch)``), resumable (a checkpoint after every epoch,
written atomically, holds the model, optimiser, best state and log), and runs on CUDA when one is
available (``device="auto"``) with no code change.

:func:`train_stacked` trains several MLPs at once (other seeds, other datasets) as one batched
network: every member sees exactly the batches, initialisation and Adam updates it would see
alone (Adam is elementwise), so the results equal :func:`train`'s to float rounding, at about
half the cost per model on a CPU where small matrix products are overhead-bound.

Both run their epochs through :class:`EpochLoop` (resume from a checkpoint, time, checkpoint after
every epoch, progress bar, ``stop_after``) and select each model with :class:`EarlyStopping` (its
log, best validation loss, epoch and weights, and the stopping rule).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import torch

from vexcite import progress as progress_bars
from vexcite.windows import StackedInputs, StackedWindows
from vexcite.io import atomic_write, optional_field, settings_dict
from vexcite.models import ModelSettings, Predictor, build_model

__all__ = ["TrainSettings", "TrainResult", "Member", "train", "train_stacked", "evaluate", "resolve_device",
           "EarlyStopping", "EpochLoop"]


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
        for name in ("batch_size", "epochs", "stride", "val_stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not isinstance(self.patience, int) or self.patience < 0:
            raise ValueError(f"patience must be an integer >= 0, got {self.patience!r}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr!r}")
        for name in ("input_noise", "horizon_tau", "acausal_penalty"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        if not isinstance(self.fused_adam, bool):
            raise ValueError(f"fused_adam must be True or False, got {self.fused_adam!r}")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device must be 'auto', 'cpu' or 'cuda', got {self.device!r}")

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


def resolve_device(device: str) -> torch.device:
    """The torch device of ``device``: "auto" (CUDA if available), "cpu" or "cuda"."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("device='cuda' asked for, but CUDA is not available")
    return torch.device(device)


def _to(batch: dict, device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def _adam(params, ts: TrainSettings) -> torch.optim.Adam:
    """Adam with the learning rate of ``ts`` (PyTorch's defaults otherwise), fused where ``ts`` says."""
    return torch.optim.Adam(params, lr=ts.lr, fused=ts.fused_adam)


def _load_checkpoint(checkpoint, key, device) -> dict | None:
    """The checkpoint's contents if it exists and was written for ``key``, else None."""
    if checkpoint is None or not Path(checkpoint).is_file():
        return None
    ck = torch.load(checkpoint, map_location=device, weights_only=False)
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
        b = _to(b, device)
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
    opt = _adam(model.parameters(), ts)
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
            b = _to(b, device)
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


@torch.no_grad()
def _evaluate_stacked(net, val_sets, batch_size: int = 512) -> list[dict]:
    M = len(val_sets)
    se = torch.zeros(M, dtype=torch.float64)
    ae, n = None, 0
    device = net.W_u.device
    fetch = StackedInputs(val_sets, net.mean.cpu(), net.std.cpu())
    for idx in zip(*(v.batch_sampler(batch_size, shuffle=False) for v in val_sets)):
        b = _to(fetch(idx), device)
        out = net.head_normalised(net.context_from_inputs(b["inputs"]), b["future_u"])
        tgt = net.normalised_target_from(b["target"], b["T_last"])
        k = len(idx[0])
        se += ((out - tgt) ** 2).reshape(M, -1).sum(1).double().cpu()
        std_T = net.std[:, 0:1, None]
        if net.settings.output == "absolute":
            T_hat = out.reshape(M, k, -1) * std_T + net.mean[:, 0:1, None]
        else:
            T_hat = b["T_last"].reshape(M, k, 1) + out.reshape(M, k, -1) * std_T
        e = (T_hat - b["target"].reshape(M, k, -1)).abs().sum(1)
        ae = e if ae is None else ae + e
        n += k
    H = ae.shape[1]
    mae = (ae / n).cpu()
    return [{"mse": float(se[m]) / (n * H), "mae": float(mae[m].mean()), "mae_1h": float(mae[m, 3]),
             "mae_by_step": mae[m].tolist()} for m in range(M)]


def _horizon_weights(tau: float, H: int, device) -> torch.Tensor | None:
    if not tau:
        return None
    w = torch.exp(-torch.arange(H, dtype=torch.float32, device=device) / tau)
    return w / w.mean()


def train_stacked(settings: ModelSettings | list[ModelSettings], members: list, *, checkpoint: Path | None = None,
                  progress: bool = True, desc: str = "", stop_after: int | None = None,
                  init: list | None = None) -> list[TrainResult]:
    """Train several MLPs together as one batched network (paper §2.3.2).

    Each member is what training it alone would produce: same initialisation from its
    ``ts.seed``, same shuffles, same Adam steps, its own early stopping and best epoch; for a
    member without the options beyond the paper, exactly :func:`train`'s result to float rounding.

    Parameters
    ----------
    settings : ModelSettings or list of ModelSettings
        The model settings of every member, or one per member (they may differ in ``causal`` only).
    members : list of Member or of (train_ds, val_ds, TrainSettings)
        The members' data and settings. Members must share ``batch_size``, ``lr``, ``device`` and ``fused_adam``
        and have training (and validation) sets of equal length, so that their batches line up;
        ``epochs``, ``patience``, ``seed``, ``input_noise``, ``horizon_tau`` and
        ``acausal_penalty`` are per member.
    checkpoint : path or None
        File of the resumable state, as for :func:`train`.
    progress : bool
        Show a progress bar over the epochs.
    desc : str
        Label of the progress bar (default "<M> MLPs").
    stop_after : int or None
        Stop after this many epochs of this call (to test resuming).
    init : list of MLPPredictor or None
        One trained model per member to start from (fine-tuning; the member keeps that model's
        normalisation) instead of a fresh initialisation.

    Returns
    -------
    list of TrainResult
        One per member, in order; ``seconds`` [s] is the group's time divided by the number of
        members.

    Raises
    ------
    ValueError
        If the members do not line up (settings, shared optimiser settings, set lengths, ``init``).

    Notes
    -----
    Adam is elementwise, so one optimiser over the stacked weights updates every member as its own
    would. The random draws of a member (input noise, the acausal penalty's splits) come from its
    own generator, seeded by its seed and the epoch, so they do not depend on the group. A stopped
    member keeps being updated with the others but its result is fixed at its best epoch.
    """
    import dataclasses

    from vexcite.models.mlp import StackedMLP

    if not members:
        raise ValueError("members must be a non-empty list of (train_ds, val_ds, TrainSettings)")
    members = [Member(*m) for m in members]
    M = len(members)
    sets = list(settings) if isinstance(settings, (list, tuple)) else [settings] * M
    if len(sets) != M:
        raise ValueError(f"settings must be one ModelSettings or one per member ({M}), got {len(sets)}")
    for s_ in sets:
        if s_.arch != "mlp":
            raise ValueError(f"train_stacked trains MLPs only, got arch {s_.arch!r}; use train()")
        if dataclasses.replace(s_, causal=False) != dataclasses.replace(sets[0], causal=False):
            raise ValueError("stacked members' model settings may differ in 'causal' only")
    tss = [m.settings for m in members]
    for name in ("batch_size", "lr", "device", "fused_adam"):
        vals = {getattr(t, name) for t in tss}
        if len(vals) > 1:
            raise ValueError(f"stacked members must share {name}; got {sorted(map(str, vals))}")
    for what in ("train", "val"):
        lens = {len(getattr(m, what)) for m in members}
        if len(lens) > 1:
            raise ValueError(f"stacked members need {'training' if what == 'train' else 'validation'} sets "
                             f"of equal length; got {sorted(lens)}")
    device = resolve_device(tss[0].device)
    nets = []
    if init is not None and len(init) != len(members):
        raise ValueError(f"init must give one model per member ({len(members)}), got {len(init)}")
    for i, m in enumerate(members):
        torch.manual_seed(m.settings.seed)
        if init is None:
            nets.append(build_model(sets[i], m.train.normalization))
        else:
            if init[i].settings != sets[i]:
                raise ValueError(f"init model {i} has other settings than {sets[i]}")
            net_i = build_model(sets[i], init[i].normalization)
            net_i.load_state_dict(init[i].state_dict())
            nets.append(net_i)
    net = StackedMLP(nets, trainable=True).to(device)
    opt = _adam(net.parameters(), tss[0])
    stops = [EarlyStopping(t.epochs, t.patience) for t in tss]
    active = [True] * M
    same = all(s_ == sets[0] for s_ in sets)
    key = {"model": sets[0].to_dict() if same else [s_.to_dict() for s_ in sets], "train": [t.to_dict() for t in tss],
           "n_train": [len(m.train) for m in members], "n_val": [len(m.val) for m in members], "stacked": M}
    if init is not None:
        import hashlib

        h = hashlib.sha256()
        for m in init:
            for v in m.state_dict().values():
                h.update(v.detach().cpu().numpy().tobytes())
        key["init"] = h.hexdigest()
    n_epochs = max(t.epochs for t in tss)
    loop = EpochLoop(checkpoint, key, device, total=n_epochs, desc=desc or f"{M} MLPs", progress=progress,
                     stop_after=stop_after)
    ck = loop.resumed
    if ck is not None:
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        for m, st in enumerate(stops):
            st.log, st.best_val, st.best_epoch = ck["logs"][m], ck["best_val"][m], ck["best_epoch"][m]
            st.best_state = ck["best_state"][m]
        active = ck["active"]
    step = _StackedEpoch(net, opt, members, sets[0].horizon, device)  # after resuming: it reads the buffers
    params = dict(net.named_parameters())
    for epoch in loop.epochs(lambda e: any(active) and e < n_epochs):
        tot, n = step.train(epoch)
        vals = _evaluate_stacked(net, [m.val for m in members])
        dt = loop.lap()
        for m, st in enumerate(stops):
            if not active[m]:
                continue
            st.record(epoch, float(tot[m]) / n, vals[m], dt / M,
                      lambda: {k: p.detach()[m].clone() for k, p in params.items()})
            active[m] = st.keep_training(epoch + 1)
        loop.end_epoch(epoch, {"model": net.state_dict(), "opt": opt.state_dict(), "logs": [st.log for st in stops],
                               "best_val": [st.best_val for st in stops],
                               "best_epoch": [st.best_epoch for st in stops],
                               "best_state": [st.best_state for st in stops], "active": active},
                       active=sum(active), val=f"{min(v['mse'] for v in vals):.4f}")
    with torch.no_grad():
        for m in range(M):
            for k, p in params.items():
                p[m].copy_(stops[m].best_state[k])
    models = net.unstack()
    return [TrainResult(model=models[m], log=stops[m].log, best_epoch=stops[m].best_epoch,
                        best_val=stops[m].best_val, seconds=loop.elapsed / M) for m in range(M)]


class _StackedEpoch:
    """One training epoch of :func:`train_stacked`: every member's batches, losses and Adam steps."""

    def __init__(self, net, opt, members: list[Member], H: int, device):
        tss = [m.settings for m in members]
        M = len(members)
        self.net, self.opt, self.members, self.tss, self.H, self.device = net, opt, members, tss, H, device
        self.noise = [float(t.input_noise) for t in tss]
        self.noisy = [i for i in range(M) if self.noise[i]]
        self.hw = None
        if any(t.horizon_tau for t in tss):
            self.hw = torch.stack([_horizon_weights(t.horizon_tau, H, device) if t.horizon_tau
                                   else torch.ones(H, device=device) for t in tss])[:, None, :]  # (M, 1, H)
        self.lam = torch.tensor([float(t.acausal_penalty) for t in tss], device=device)
        self.penalised = [i for i, t in enumerate(tss) if t.acausal_penalty]
        self.gens = {i: torch.Generator(device="cpu") for i in range(M) if self.noise[i] or i in self.penalised}
        self.fetch = StackedInputs([m.train for m in members], net.mean.cpu(), net.std.cpu())
        # the noisy members' windows in physical units: their noise is added before normalising
        self.fetch_noisy = StackedWindows([members[i].train for i in self.noisy]) if self.noisy else None
        self.jH = torch.arange(H, device=device)

    def train(self, epoch: int) -> tuple[torch.Tensor, int]:
        """Train one epoch; returns the members' summed training losses (M,) and the windows per member."""
        net, M, H, device = self.net, len(self.members), self.H, self.device
        tot = torch.zeros(M, dtype=torch.float64)
        n = 0
        samplers = [m.train.batch_sampler(m.settings.batch_size, shuffle=True, seed=m.settings.seed * 100_003 + epoch)
                    for m in self.members]
        for i, g in self.gens.items():
            g.manual_seed(self.tss[i].seed * 7919 + epoch)
        for idx in zip(*samplers):
            b = _to(self.fetch(idx), device)
            k = len(idx[0])
            tgt = net.normalised_target_from(b["target"], b["T_last"])
            x, u = b["inputs"], b["future_u"]
            if self.noisy:  # noise on the physical inputs, then those members' rows normalised again
                raw = _to(self.fetch_noisy([idx[i] for i in self.noisy]), device)
                x3 = x.view(M, k, -1)
                for j, i in enumerate(self.noisy):
                    lb, fw, std = raw["lookback"][j * k:(j + 1) * k], raw["future_weather"][j * k:(j + 1) * k], net.std[i]
                    lb += self.noise[i] * std * torch.randn(lb.shape, generator=self.gens[i]).to(device)
                    fw += self.noise[i] * std[1:4] * torch.randn(fw.shape, generator=self.gens[i]).to(device)
                    x3[i] = net.normalised_inputs(lb, fw, members=[i])[0]
            h0 = net.context_from_inputs(x)
            out = net.head_normalised(h0, u)
            se = ((out - tgt) ** 2).reshape(M, k, H)
            if self.hw is not None:
                se = se * self.hw
            per = se.mean((1, 2))
            loss = per
            if self.penalised:
                loss = per + self.lam * self._acausal_penalty(h0, u, out, k, per.dtype)
            self.opt.zero_grad(set_to_none=True)
            loss.sum().backward()
            self.opt.step()
            net.apply_masks_()
            tot += per.detach().double().cpu() * k
            n += k
        return tot, n

    def _acausal_penalty(self, h0, u, out, k: int, dtype) -> torch.Tensor:
        """Per member (M,): the squared change of the predictions up to a random split when the plan
        after it is replaced by another window's (0 for members without the penalty)."""
        # replace each window's plan after a random split m by another window's plan;
        # the predictions up to m must not move (a physical model's do not). Only the
        # penalised members run the u-dependent layers a second time (same context part).
        net, M, H, device, penalised = self.net, len(self.members), self.H, self.device, self.penalised
        P_ = len(penalised)
        sel = torch.tensor(penalised, device=device)
        u3 = u.reshape(M, k, H)[sel]
        split = torch.stack([torch.randint(0, H - 1, (k,), generator=self.gens[i]) for i in penalised]).to(device)
        perm = torch.stack([torch.randperm(k, generator=self.gens[i]) for i in penalised]).to(device)
        alt = torch.gather(u3, 1, perm[:, :, None].expand(P_, k, H))
        u2 = torch.where(self.jH > split[:, :, None], alt, u3).reshape(P_ * k, H)
        out2 = net.head_normalised(h0[sel], u2, members=sel)
        d2 = ((out2.reshape(P_, k, H) - out.reshape(M, k, H)[sel]) ** 2) * (self.jH <= split[:, :, None])
        return torch.zeros(M, device=device, dtype=dtype).index_add(0, sel, d2.mean((1, 2)))
