"""Training of the generalized models (SPEC §5, paper §2.3.2).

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
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import torch

from vexcite.datasets import StackedWindows
from vexcite.io import atomic_write, optional_field, settings_dict
from vexcite.models import ModelSettings, Predictor, build_model

__all__ = ["TrainSettings", "TrainResult", "train", "train_stacked", "evaluate", "resolve_device"]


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
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device must be 'auto', 'cpu' or 'cuda', got {self.device!r}")

    def to_dict(self) -> dict:
        """The settings; the options beyond the paper appear only where set, so that the keys of
        paper-faithful models do not change with them."""
        return settings_dict(self)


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


def _load_checkpoint(checkpoint, key, device) -> dict | None:
    """The checkpoint's contents if it exists and was written for ``key``, else None."""
    if checkpoint is None or not Path(checkpoint).is_file():
        return None
    ck = torch.load(checkpoint, map_location=device, weights_only=False)
    return ck if ck.get("key") == key else None


def _save_checkpoint(checkpoint, blob: dict) -> None:
    if checkpoint is not None:
        atomic_write(checkpoint, lambda p: torch.save(blob, p))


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
    ck = _load_checkpoint(checkpoint, key, device)
    if ck is not None:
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
        _save_checkpoint(checkpoint, {"key": key, "model": model.state_dict(), "opt": opt.state_dict(),
                                      "log": log, "best_val": best_val, "best_epoch": best_epoch,
                                      "best_state": best_state, "epoch": epoch, "elapsed": elapsed})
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


@torch.no_grad()
def _evaluate_stacked(net, val_sets, batch_size: int = 512) -> list[dict]:
    M = len(val_sets)
    se = torch.zeros(M, dtype=torch.float64)
    ae, n = None, 0
    device = net.W_u.device
    fetch = StackedWindows(val_sets)
    for idx in zip(*(v.batch_sampler(batch_size, shuffle=False) for v in val_sets)):
        b = _to(fetch(idx), device)
        out = net.forward_normalised(b["lookback"], b["future_weather"], b["future_u"])
        tgt = net.normalised_target(b["target"], b["lookback"])
        k = len(idx[0])
        se += ((out - tgt) ** 2).reshape(M, -1).sum(1).double().cpu()
        std_T = net.std[:, 0:1, None]
        if net.settings.output == "absolute":
            T_hat = out.reshape(M, k, -1) * std_T + net.mean[:, 0:1, None]
        else:
            T_hat = b["lookback"][:, -1, 0].reshape(M, k, 1) + out.reshape(M, k, -1) * std_T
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
    """Train several MLPs together; ``members``: a list of ``(train_ds, val_ds, ts)``.

    ``settings``: the model settings of every member, or one per member (they may differ in
    ``causal`` only). Each member is what training it alone would produce (same initialisation
    from ``ts.seed``, same shuffles, same Adam steps, its own early stopping and best epoch; for a
    member without the options beyond the paper, exactly :func:`train`'s result to float rounding).
    Members must share ``batch_size``, ``lr`` and ``device`` and have training (and validation)
    sets of equal length, so that their batches line up; ``input_noise``, ``horizon_tau`` and
    ``acausal_penalty`` are per member (see :class:`TrainSettings`; the random draws of a member
    come from its own generator, seeded by its seed and the epoch, so they do not depend on the
    group). A stopped member keeps being updated with the others but its result is fixed at its
    best epoch. ``TrainResult.seconds`` is the group's time divided by the number of members.
    Resumable from ``checkpoint`` like :func:`train`. ``init``: one trained
    :class:`MLPPredictor` per member to start from (fine-tuning; the member keeps that model's
    normalisation) instead of a fresh initialisation.
    """
    import dataclasses

    from vexcite.models.mlp import StackedMLP

    if not members:
        raise ValueError("members must be a non-empty list of (train_ds, val_ds, TrainSettings)")
    M = len(members)
    sets = list(settings) if isinstance(settings, (list, tuple)) else [settings] * M
    if len(sets) != M:
        raise ValueError(f"settings must be one ModelSettings or one per member ({M}), got {len(sets)}")
    for s_ in sets:
        if s_.arch != "mlp":
            raise ValueError(f"train_stacked trains MLPs only, got arch {s_.arch!r}; use train()")
        if dataclasses.replace(s_, causal=False) != dataclasses.replace(sets[0], causal=False):
            raise ValueError("stacked members' model settings may differ in 'causal' only")
    tss = [m[2] for m in members]
    for name in ("batch_size", "lr", "device"):
        vals = {getattr(t, name) for t in tss}
        if len(vals) > 1:
            raise ValueError(f"stacked members must share {name}; got {sorted(map(str, vals))}")
    for j, what in ((0, "training"), (1, "validation")):
        lens = {len(m[j]) for m in members}
        if len(lens) > 1:
            raise ValueError(f"stacked members need {what} sets of equal length; got {sorted(lens)}")
    device = resolve_device(tss[0].device)
    nets = []
    if init is not None and len(init) != len(members):
        raise ValueError(f"init must give one model per member ({len(members)}), got {len(init)}")
    for i, (tr, _, ts) in enumerate(members):
        torch.manual_seed(ts.seed)
        if init is None:
            nets.append(build_model(sets[i], tr.normalization))
        else:
            if init[i].settings != sets[i]:
                raise ValueError(f"init model {i} has other settings than {sets[i]}")
            net_i = build_model(sets[i], init[i].normalization)
            net_i.load_state_dict(init[i].state_dict())
            nets.append(net_i)
    net = StackedMLP(nets, trainable=True).to(device)
    opt = torch.optim.Adam(net.parameters(), lr=tss[0].lr)
    logs: list[list[dict]] = [[] for _ in range(M)]
    best_val = [float("inf")] * M
    best_epoch = [-1] * M
    best_state: list[dict | None] = [None] * M
    active = [True] * M
    start_epoch, elapsed = 0, 0.0
    same = all(s_ == sets[0] for s_ in sets)
    key = {"model": sets[0].to_dict() if same else [s_.to_dict() for s_ in sets], "train": [t.to_dict() for t in tss],
           "n_train": [len(m[0]) for m in members], "n_val": [len(m[1]) for m in members], "stacked": M}
    if init is not None:
        import hashlib

        h = hashlib.sha256()
        for m in init:
            for v in m.state_dict().values():
                h.update(v.detach().cpu().numpy().tobytes())
        key["init"] = h.hexdigest()
    H = sets[0].horizon
    noise = [float(t.input_noise) for t in tss]
    noisy = [i for i in range(M) if noise[i]]
    hw = None
    if any(t.horizon_tau for t in tss):
        hw = torch.stack([_horizon_weights(t.horizon_tau, H, device) if t.horizon_tau else torch.ones(H, device=device)
                          for t in tss])[:, None, :]  # (M, 1, H)
    lam = torch.tensor([float(t.acausal_penalty) for t in tss], device=device)
    penalised = [i for i, t in enumerate(tss) if t.acausal_penalty]
    gens = {i: torch.Generator(device="cpu") for i in range(M) if noise[i] or i in penalised}
    ck = _load_checkpoint(checkpoint, key, device)
    if ck is not None:
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        logs, best_val, best_epoch, best_state = ck["logs"], ck["best_val"], ck["best_epoch"], ck["best_state"]
        active, start_epoch, elapsed = ck["active"], ck["epoch"] + 1, ck["elapsed"]
    n_epochs = max(t.epochs for t in tss)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_epochs, initial=start_epoch, desc=desc or f"{M} MLPs", unit="epoch")
    epoch, done_here = start_epoch, 0
    params = dict(net.named_parameters())
    fetch = StackedWindows([m[0] for m in members])
    jH = torch.arange(H, device=device)
    while any(active) and epoch < n_epochs:
        t0 = time.perf_counter()
        tot = torch.zeros(M, dtype=torch.float64)
        n = 0
        samplers = [tr.batch_sampler(ts.batch_size, shuffle=True, seed=ts.seed * 100_003 + epoch)
                    for tr, _, ts in members]
        for i, g in gens.items():
            g.manual_seed(tss[i].seed * 7919 + epoch)
        for idx in zip(*samplers):
            b = _to(fetch(idx), device)
            k = len(idx[0])
            tgt = net.normalised_target(b["target"], b["lookback"])
            lb, fw, u = b["lookback"], b["future_weather"], b["future_u"]
            if noisy:  # the batch is a fresh gather: noise goes in place into the member's rows
                lb3, fw3 = lb.view(M, k, *lb.shape[1:]), fw.view(M, k, *fw.shape[1:])
                for i in noisy:
                    std = net.std[i]
                    lb3[i] += noise[i] * std * torch.randn(lb3[i].shape, generator=gens[i]).to(device)
                    fw3[i] += noise[i] * std[1:4] * torch.randn(fw3[i].shape, generator=gens[i]).to(device)
            h0 = net.context_normalised(lb, fw)
            out = net.head_normalised(h0, u)
            se = ((out - tgt) ** 2).reshape(M, k, H)
            if hw is not None:
                se = se * hw
            per = se.mean((1, 2))
            loss = per
            if penalised:
                # replace each window's plan after a random split m by another window's plan;
                # the predictions up to m must not move (a physical model's do not). Only the
                # penalised members run the u-dependent layers a second time (same context part).
                P_ = len(penalised)
                sel = torch.tensor(penalised, device=device)
                u3 = u.reshape(M, k, H)[sel]
                split = torch.stack([torch.randint(0, H - 1, (k,), generator=gens[i]) for i in penalised]).to(device)
                perm = torch.stack([torch.randperm(k, generator=gens[i]) for i in penalised]).to(device)
                alt = torch.gather(u3, 1, perm[:, :, None].expand(P_, k, H))
                u2 = torch.where(jH > split[:, :, None], alt, u3).reshape(P_ * k, H)
                out2 = net.head_normalised(h0[sel], u2, members=sel)
                d2 = ((out2.reshape(P_, k, H) - out.reshape(M, k, H)[sel]) ** 2) * (jH <= split[:, :, None])
                pen_m = torch.zeros(M, device=device, dtype=per.dtype).index_add(0, sel, d2.mean((1, 2)))
                loss = per + lam * pen_m
            opt.zero_grad(set_to_none=True)
            loss.sum().backward()
            opt.step()
            net.apply_masks_()
            tot += per.detach().double().cpu() * k
            n += k
        vals = _evaluate_stacked(net, [m[1] for m in members])
        dt = time.perf_counter() - t0
        elapsed += dt
        for m in range(M):
            if not active[m]:
                continue
            v = vals[m]
            logs[m].append({"epoch": epoch, "train_loss": float(tot[m]) / n, "val_loss": v["mse"],
                            "val_mae": v["mae"], "val_mae_1h": v["mae_1h"], "seconds": dt / M})
            if v["mse"] < best_val[m]:
                best_val[m], best_epoch[m] = v["mse"], epoch
                best_state[m] = {k: p.detach()[m].clone() for k, p in params.items()}
            if epoch + 1 >= tss[m].epochs or epoch - best_epoch[m] >= tss[m].patience:
                active[m] = False
        _save_checkpoint(checkpoint, {"key": key, "model": net.state_dict(), "opt": opt.state_dict(),
                                      "logs": logs, "best_val": best_val, "best_epoch": best_epoch,
                                      "best_state": best_state, "active": active, "epoch": epoch,
                                      "elapsed": elapsed})
        if bar is not None:
            bar.update(1)
            bar.set_postfix(active=sum(active), val=f"{min(v['mse'] for v in vals):.4f}")
        epoch += 1
        done_here += 1
        if stop_after is not None and done_here >= stop_after:
            break
    if bar is not None:
        bar.close()
    with torch.no_grad():
        for m in range(M):
            for k, p in params.items():
                p[m].copy_(best_state[m][k])
    models = net.unstack()
    return [TrainResult(model=models[m], log=logs[m], best_epoch=best_epoch[m], best_val=best_val[m],
                        seconds=elapsed / M) for m in range(M)]
