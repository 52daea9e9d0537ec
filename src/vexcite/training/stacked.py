"""Several MLPs trained as one stacked network (:func:`train_stacked`; see the package docstring)."""

from __future__ import annotations

from pathlib import Path

import torch

from vexcite.models import ModelSettings, build_model
from vexcite.training.core import EarlyStopping, EpochLoop, Member, TrainResult, adam, batch_to, resolve_device
from vexcite.windows import StackedInputs, StackedWindows

__all__ = ["train_stacked"]


@torch.no_grad()
def _evaluate_stacked(net, val_sets, batch_size: int = 512) -> list[dict]:
    M = len(val_sets)
    se = torch.zeros(M, dtype=torch.float64)
    ae, n = None, 0
    device = net.W_u.device
    fetch = StackedInputs(val_sets, net.mean.cpu(), net.std.cpu())
    for idx in zip(*(v.batch_sampler(batch_size, shuffle=False) for v in val_sets)):
        b = batch_to(fetch(idx), device)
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
    own generator, seeded by its seed and the epoch, so they do not depend on the group. A member
    that stops (its epochs or its patience spent) leaves the stack at the end of that epoch, its
    result fixed at its best epoch; the others go on in a smaller stack with their weights and Adam
    state, bitwise as they would have in the larger one (each member's matrix products are its own).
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
    full = StackedMLP(nets, trainable=True).to(device)  # every member: the results are read from it
    net, opt = full, adam(full.parameters(), tss[0])
    in_stack = list(range(M))  # the members the training stack holds (the active ones), in order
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
        in_stack = list(ck.get("in_stack", range(M)))
        if len(in_stack) < M:
            net, opt = _shrink(full, opt, in_stack, tss[0], device)
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        for m, st in enumerate(stops):
            st.log, st.best_val, st.best_epoch = ck["logs"][m], ck["best_val"][m], ck["best_epoch"][m]
            st.best_state = ck["best_state"][m]
        active = ck["active"]
    H = sets[0].horizon
    step = _StackedEpoch(net, opt, [members[i] for i in in_stack], H, device)  # after resuming: reads the buffers
    for epoch in loop.epochs(lambda e: any(active) and e < n_epochs):
        tot, n = step.train(epoch)
        vals = _evaluate_stacked(net, [members[i].val for i in in_stack])
        dt = loop.lap()
        params = dict(net.named_parameters())
        for j, m in enumerate(in_stack):
            st = stops[m]
            if not active[m]:
                continue
            st.record(epoch, float(tot[j]) / n, vals[j], dt / M,
                      lambda j=j: {k: p.detach()[j].clone() for k, p in params.items()})
            active[m] = st.keep_training(epoch + 1)
        keep = [j for j, m in enumerate(in_stack) if active[m]]
        if keep and len(keep) < len(in_stack):  # stopped members leave the stack; the others' steps are unchanged
            net, opt = _shrink(net, opt, keep, tss[0], device)
            in_stack = [in_stack[j] for j in keep]
            step = _StackedEpoch(net, opt, [members[i] for i in in_stack], H, device)
        loop.end_epoch(epoch, {"model": net.state_dict(), "opt": opt.state_dict(), "logs": [st.log for st in stops],
                               "best_val": [st.best_val for st in stops],
                               "best_epoch": [st.best_epoch for st in stops],
                               "best_state": [st.best_state for st in stops], "active": active,
                               "in_stack": in_stack},
                       active=sum(active), val=f"{min(v['mse'] for v in vals):.4f}")
    params = dict(full.named_parameters())
    with torch.no_grad():
        for m in range(M):
            for k, p in params.items():
                p[m].copy_(stops[m].best_state[k])
    models = full.unstack()
    return [TrainResult(model=models[m], log=stops[m].log, best_epoch=stops[m].best_epoch,
                        best_val=stops[m].best_val, seconds=loop.elapsed / M) for m in range(M)]


def _shrink(net, opt, keep: list[int], ts, device):
    """A training stack of the members at positions ``keep`` of ``net``, with their weights and
    their Adam moments and steps: Adam is elementwise and each member's matrix products are its own,
    so their updates are bitwise those they get in the larger stack (tested)."""
    from vexcite.models.mlp import StackedMLP

    members = net.unstack()
    small = StackedMLP([members[j] for j in keep], trainable=True).to(device)
    new_opt = adam(small.parameters(), ts)
    idx = torch.tensor(keep, device=device)
    old = dict(net.named_parameters())
    for name, p in small.named_parameters():
        state = opt.state.get(old[name])
        if state:
            new_opt.state[p] = {k: (v.index_select(0, idx).clone() if torch.is_tensor(v) and v.dim() > 0 else
                                    v.clone() if torch.is_tensor(v) else v) for k, v in state.items()}
    return small, new_opt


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
            b = batch_to(self.fetch(idx), device)
            k = len(idx[0])
            tgt = net.normalised_target_from(b["target"], b["T_last"])
            x, u = b["inputs"], b["future_u"]
            if self.noisy:  # noise on the physical inputs, then those members' rows normalised again
                raw = batch_to(self.fetch_noisy([idx[i] for i in self.noisy]), device)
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
