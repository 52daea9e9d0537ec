"""Benchmark: generate all four excitation schemes for the 64 sources over both winters, and read
windowed samples through a DataLoader at batch 64.

Targets (issue 3): generation under 20 s on 2 cores; over 100,000 windowed samples per second.
Then the stacked training's batch of 20 MLPs x 64 windows: gathered in physical units and normalised
in the network (``StackedWindows`` + ``StackedMLP.normalised_inputs``) against gathered already
normalised (``StackedInputs``, the training path; the same bits), in one run.
Run: ``.venv/bin/python benchmarks/datasets.py``
"""

from __future__ import annotations

import os
import time

from vexcite.buildings import source_population
from vexcite.datasets import generate_source_data
from vexcite.windows import StackedInputs, StackedWindows, WindowDataset
from vexcite.weather import synthetic_weather


def main() -> None:
    pop = source_population(64, seed=0)
    cities = sorted(set(pop.city))
    wA = {c: synthetic_weather(c, 0, 0) for c in cities}
    wB = {c: synthetic_weather(c, 1, 0) for c in cities}
    t = time.perf_counter()
    data = generate_source_data(pop, wA, wB)
    t_gen = time.perf_counter() - t
    rows = sum(len(d) for d in data.values())
    print(f"cores: {os.cpu_count()}")
    print(f"generation, 4 schemes x 64 sources x 2 winters (+14-day warm-ups): {t_gen:.1f} s "
          f"[target < 20 s], {rows:,} logged rows")
    ds = WindowDataset(data["ramp"], "A", stride=1)
    n, t = 0, time.perf_counter()
    for batch in ds.loader(64, seed=0):
        n += len(batch["target"])
        if n >= 500_000:
            break
    dt = time.perf_counter() - t
    print(f"windows in the training split (stride 1): {len(ds):,}")
    print(f"DataLoader, batch 64: {n / dt:,.0f} samples/s [target > 100,000]")
    stacked_batches(data)


def stacked_batches(data, members: int = 20, batch: int = 64, steps: int = 300) -> None:
    """Seconds per stacked batch: gather + normalise in the network against StackedInputs."""
    import numpy as np
    import torch

    from vexcite.models import PAPER_SETTINGS, build_model
    from vexcite.models.mlp import StackedMLP

    schemes = sorted(data)
    sets = [WindowDataset(data[schemes[i % len(schemes)]], "A", stride=1) for i in range(members)]
    net = StackedMLP([build_model(PAPER_SETTINGS["mlp"][0], d.normalization) for d in sets])
    rng = np.random.default_rng(0)
    batches = [[rng.integers(0, len(d), batch).tolist() for d in sets] for _ in range(steps)]
    raw, normalised = StackedWindows(sets), StackedInputs(sets, net.mean, net.std)
    t = time.perf_counter()
    for idx in batches:
        b = raw(idx)
        net.normalised_inputs(b["lookback"], b["future_weather"])
    before = (time.perf_counter() - t) / steps
    t = time.perf_counter()
    for idx in batches:
        normalised(idx)
    after = (time.perf_counter() - t) / steps
    print(f"stacked batch, {members} MLPs x {batch} windows: gather + normalise in the network "
          f"{before * 1e3:.2f} ms, StackedInputs {after * 1e3:.2f} ms ({before / after:.1f}x)")


if __name__ == "__main__":
    main()
