"""Benchmark: the 64 sources over two winters (14-day warm-up each) under P control at 90 s.

Prints building-steps per second and wall time. Target (issue 2): the whole run in under 3 s on
2 cores; the reference FMU needs about 25 s for one building over two months at the same step.

Run: ``.venv/bin/python benchmarks/simulation.py``
"""

from __future__ import annotations

import os
import time

import numpy as np
import pandas as pd

from vexcite.buildings import buildings_from_frame, source_population
from vexcite.control import PLaw, draw_standard_schedules
from vexcite.sim.simulator import Simulator
from vexcite.weather import synthetic_weather


def main() -> None:
    pop = source_population(64, seed=0)
    buildings = buildings_from_frame(pop)
    cities = sorted(set(pop.city))
    t = time.perf_counter()
    weather = {(c, y): synthetic_weather(c, y, 0) for c in cities for y in (0, 1)}
    t_weather = time.perf_counter() - t
    # both winters in one batch: 128 rows = (building, winter)
    rows = buildings + buildings
    frames = [weather[(b.city, 0)] for b in buildings] + [weather[(b.city, 1)] for b in buildings]
    sched = draw_standard_schedules(64, np.random.default_rng(0))
    sched2 = type(sched)(np.tile(sched.day_setpoint, 2), np.tile(sched.setback, 2))
    start, end = pd.Timestamp("2024-12-18"), pd.Timestamp("2025-03-31")
    t = time.perf_counter()
    sim = Simulator(rows, frames, start, end, substeps=10)
    t_setup = time.perf_counter() - t
    ctrl = PLaw(sched2)
    t = time.perf_counter()
    res = sim.run(ctrl)
    t_run = time.perf_counter() - t
    steps = res.T.shape[1]
    sub = steps * sim.substeps
    total = t_setup + t_run
    print(f"cores: {os.cpu_count()}, torch not used; numpy batched matmul")
    print(f"buildings x winters: {sim.n}, 15-min steps each: {steps}, 90-s sub-steps each: {sub}")
    print(f"weather generation (10 city-years, cached afterwards): {t_weather:.2f} s")
    print(f"setup (model, expm discretisation, facade irradiance): {t_setup:.2f} s")
    print(f"stepping: {t_run:.2f} s = {sim.n * steps / t_run:,.0f} building-steps/s (15 min), "
          f"{sim.n * sub / t_run:,.0f} building-sub-steps/s (90 s)")
    print(f"whole run (setup + stepping): {total:.2f} s   [target < 3 s; reference FMU ~25 s for ONE building, two months]")
    print(f"mean u {res.u.mean():.3f}, mean T {res.T.mean():.2f} degC")


if __name__ == "__main__":
    main()
