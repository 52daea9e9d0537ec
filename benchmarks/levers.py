"""Benchmark: chapter 10's lever MLPs trained together against one at a time.

The profile's lever MLPs (causal and plain members, mixed schemes, the 450-source grid, both
winters, input noise, horizon weights, the acausal penalty) train as one stacked network
(:func:`vexcite.training.train_stacked`). This times ``--batches`` optimiser steps of that group
and of each member's configuration alone (same windows, same settings), and prints the seconds per
model-epoch of both and their ratio, extrapolated to the full epoch (the step time does not depend
on the position in the epoch). Each is timed at ``--batches`` and at twice as many and the
difference is used, so fixed costs (building the stack, the validation pass) drop out. Datasets come from the profile's artifact store (generated if
missing). Run: ``.venv/bin/python benchmarks/levers.py [--profile quick] [--batches 600]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import torch

from vexcite import experiment as ex
from vexcite.training import train_stacked


def _members(p, batches: int):
    plan = p.training.mlp
    cache: dict = {}
    n_tr = batches * plan.train.batch_size
    settings, members = [], []
    for tc, seeds in ex.lever_training_seeds(p).items():
        if tc == ex.PAPER_TRAINING:
            continue
        tr, va = ex.lever_windows(p, tc, cache, n_train=n_tr, n_val=512)
        for s in seeds:
            ts = dataclasses.replace(plan.train, seed=s, epochs=1, input_noise=tc.input_noise,
                                     horizon_tau=tc.horizon_tau, acausal_penalty=tc.acausal_penalty, device="cpu")
            settings.append(dataclasses.replace(plan.model, causal=tc.causal))
            members.append((tr, va, ts))
    return settings, members, n_tr


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--batches", type=int, default=600)
    a = ap.parse_args()
    p = ex.get_profile(a.profile)
    short, long_ = _members(p, a.batches), _members(p, 2 * a.batches)
    per_epoch = ex.lever_geometry(p, ex.PAPER_TRAINING).n_train / short[2]
    settings = short[0]
    print(f"profile {p.name}: {len(settings)} lever MLPs, {a.batches} batches of "
          f"{short[1][0][2].batch_size} timed (as the difference of {2 * a.batches} and {a.batches}); "
          f"torch threads {torch.get_num_threads()}, cores {os.cpu_count()}")

    def seconds(ss, ms):
        t = time.perf_counter()
        train_stacked(ss, ms, progress=False)
        return time.perf_counter() - t

    group = (seconds(settings, long_[1]) - seconds(settings, short[1])) * per_epoch / len(settings)
    alone = [(seconds(s, [ml]) - seconds(s, [m])) * per_epoch for s, m, ml in zip(settings, short[1], long_[1])]
    mean_alone = sum(alone) / len(alone)
    print(f"stacked group: {group:6.1f} s per model-epoch")
    print(f"one at a time: {mean_alone:6.1f} s per model-epoch (min {min(alone):.1f}, max {max(alone):.1f})")
    print(f"ratio: the group trains each model {mean_alone / group:.2f}x faster")


if __name__ == "__main__":
    main()
