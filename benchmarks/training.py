"""Benchmark: seconds per training epoch of each architecture on the full 64-source training split
(stride 1, Appendix A batch sizes) on this machine, beside the paper's training times (RTX A6000:
MLP 17 min, Transformer 51 min, LSTM 5 h 25 min in total).

An epoch over 537,664 windows is long for the LSTM and Transformer on a CPU, so their time per
epoch is extrapolated from a timed run of ``--steps`` optimiser steps (default 30); the MLP runs a
full epoch. Then the stacked training of the paper-scale MLPs (20 members: 4 schemes x 5 seeds, as
``vexcite record --profile paper-mlp`` trains them) per optimiser step, with Adam's per-tensor loop
and with its fused kernel (the default), in one run; and the cost per step against the number of
members of one stack (``--members``), which says how much a recording saves by training several
configurations' models as one stack. Run:
``.venv/bin/python benchmarks/training.py [--steps N] [--full] [--stacked-only] [--members 1 3 5 10 20]``
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from vexcite import experiment as ex
from vexcite.windows import WindowDataset
from vexcite.models import PAPER_SETTINGS, build_model
from vexcite.training import TrainSettings, train_stacked

PAPER = {"mlp": "17 min", "lstm": "5 h 25 min", "transformer": "51 min"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--full", action="store_true", help="time full epochs for every architecture")
    ap.add_argument("--stacked-only", action="store_true", help="only the stacked MLP training")
    ap.add_argument("--members", type=int, nargs="+", default=[1, 3, 5, 10, 20],
                    help="stack sizes of the cost-per-member sweep (fused Adam)")
    a = ap.parse_args()
    if any(m < 1 for m in a.members):
        ap.error(f"--members must be integers >= 1, got {a.members}")
    data = ex.source_datasets("quick", schemes=["ramp"], progress=False)["ramp"]
    ds = WindowDataset(data, "A", stride=1)
    dev = "cuda" if torch.cuda.is_available() else "cpu"
    print(f"device: {dev}, torch threads: {torch.get_num_threads()}, cores: {os.cpu_count()}, "
          f"training windows: {len(ds):,}")
    if not a.stacked_only:
        single(ds, dev, a)
    s, bs, _ = PAPER_SETTINGS["mlp"]
    steps = 300
    tr = WindowDataset(data, "A", stride=1, n_windows=bs * steps)
    va = WindowDataset(data, "B", stride=1, n_windows=2048)
    stacked(tr, va, steps, len(ds))
    members_sweep(tr, va, steps, len(ds), a.members)


def stacked(tr, va, steps: int, n_full: int, members: int = 20) -> None:
    """Seconds per step of ``members`` stacked paper MLPs (batch 64) over the ``steps`` batches of
    ``tr``, per-tensor vs fused Adam."""
    s, bs, lr = PAPER_SETTINGS["mlp"]
    per_step = {}
    for fused in (False, True):
        group = [(tr, va, TrainSettings(batch_size=bs, lr=lr, epochs=1, seed=i, fused_adam=fused))
                 for i in range(members)]
        res = train_stacked(s, group, progress=False)
        per_step[fused] = res[0].seconds * members / steps
    for fused, how in ((False, "Adam, per-tensor loop"), (True, "Adam, fused kernel   ")):
        print(f"{members} stacked MLPs, batch {bs}, {how}: {per_step[fused] * 1e3:6.1f} ms/step, "
              f"{per_step[fused] * -(-n_full // bs):5.0f} s/epoch of {n_full:,} windows")
    print(f"fused / per-tensor: {per_step[True] / per_step[False]:.2f} (same algorithm, other rounding)")


def members_sweep(tr, va, steps: int, n_full: int, sizes: list[int]) -> None:
    """Seconds per step of one stack of paper MLPs against its number of members (fused Adam)."""
    s, bs, lr = PAPER_SETTINGS["mlp"]
    for m in sizes:
        res = train_stacked(s, [(tr, va, TrainSettings(batch_size=bs, lr=lr, epochs=1, seed=i)) for i in range(m)],
                            progress=False)
        per_step = res[0].seconds * m / steps
        print(f"stack of {m:2d} MLPs: {per_step * 1e3:6.2f} ms/step, {per_step / m * 1e3:5.2f} ms per member-step, "
              f"{per_step * -(-n_full // bs):5.0f} s/epoch of {n_full:,} windows")


def single(ds, dev, a) -> None:
    """Seconds per step and per epoch of each architecture alone."""
    for arch, (s, bs, lr) in PAPER_SETTINGS.items():
        torch.manual_seed(0)
        m = build_model(s, ds.normalization).to(dev)
        opt = torch.optim.Adam(m.parameters(), lr=lr, fused=True)
        steps_per_epoch = -(-len(ds) // bs)
        limit = steps_per_epoch if (arch == "mlp" or a.full) else a.steps
        t, n = None, 0
        for i, b in enumerate(ds.loader(bs, seed=0)):
            if i == 3:
                t = time.perf_counter()  # skip warm-up steps
            b = {k: v.to(dev) for k, v in b.items()}
            out = m.forward_normalised(b["lookback"], b["future_weather"], b["future_u"])
            loss = ((out - m.normalised_target(b["target"], b["lookback"])) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if i >= 3:
                n += 1
            if i + 1 >= limit:
                break
        per_step = (time.perf_counter() - t) / n
        epoch = per_step * steps_per_epoch
        how = "measured" if limit == steps_per_epoch else f"extrapolated from {n} steps"
        print(f"{arch:12s} batch {bs:4d}: {per_step * 1e3:8.1f} ms/step, {epoch:8.0f} s/epoch ({how}); "
              f"paper total training time on a GPU: {PAPER[arch]}")


if __name__ == "__main__":
    main()
