"""Benchmark: generate all four excitation schemes for the 64 sources over both winters, and read
windowed samples through a DataLoader at batch 64.

Targets (issue 3): generation under 20 s on 2 cores; over 100,000 windowed samples per second.
Run: ``.venv/bin/python benchmarks/datasets.py``
"""

from __future__ import annotations

import os
import time

from vexcite.buildings import source_population
from vexcite.datasets import WindowDataset, generate_source_data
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


if __name__ == "__main__":
    main()
