"""Benchmark: seconds per training epoch of each architecture on the full 64-source training split
(stride 1, Appendix A batch sizes) on this machine, beside the paper's training times (RTX A6000:
MLP 17 min, Transformer 51 min, LSTM 5 h 25 min in total).

An epoch over 537,664 windows is long for the LSTM and Transformer on a CPU, so their time per
epoch is extrapolated from a timed run of ``--steps`` optimiser steps (default 30); the MLP runs a
full epoch. Run: ``.venv/bin/python benchmarks/training.py [--steps N] [--full]``
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from vexcite import experiment as ex
from vexcite.datasets import WindowDataset
from vexcite.models import PAPER_SETTINGS, build_model

PAPER = {"mlp": "17 min", "lstm": "5 h 25 min", "transformer": "51 min"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--full", action="store_true", help="time full epochs for every architecture")
    a = ap.parse_args()
    data = ex.source_datasets("quick", schemes=["ramp"], progress=False)["ramp"]
    ds = WindowDataset(data, "A", stride=1)
    dev = "cuda" if torch.cuda.is_available() else "cpu"
    print(f"device: {dev}, torch threads: {torch.get_num_threads()}, cores: {os.cpu_count()}, "
          f"training windows: {len(ds):,}")
    for arch, (s, bs, lr) in PAPER_SETTINGS.items():
        torch.manual_seed(0)
        m = build_model(s, ds.normalization).to(dev)
        opt = torch.optim.Adam(m.parameters(), lr=lr)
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
