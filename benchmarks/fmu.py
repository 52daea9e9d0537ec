"""Benchmark: the FMU path against the built-in batched simulator, one run, side by side.

The same two-month PI run (1 December to 31 January, the controller acting every 90 s):

1. one building exported as an FMU (:func:`vexcite.sim.fmu.export_fmu`) and run through
   :class:`vexcite.sim.fmu.FMUBuilding` (fmpy; one ``doStep`` per 90 s sub-step);
2. the same building in the built-in :class:`vexcite.sim.Simulator`;
3. 64 source buildings together in the built-in simulator.

Prints wall times, building-steps per second and the speed ratios measured in this run, and the
largest temperature difference between paths 1 and 2 (parity). This FMU is a Python slave, so its
cost is fmpy's call overhead plus a small matrix product per sub-step.

Where a BuilDa folder is named (``VEXCITE_BUILDA``), the closed loop on the paper's reference FMU
against the built-in simulator, in the same run: PI (90 s) and the oracle MPC on 16 targets from
1 December (standard operation) through January, typical-year weather; seconds per target-month of
simulated time (December included) on each plant and their ratio, with the FMU's instances in one
process and in worker processes (one per core), their speed-up and whether the results are identical.
Run: ``.venv/bin/python benchmarks/fmu.py``
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.buildings import buildings_from_frame, source_population
from vexcite.control import PILaw
from vexcite.sim import Simulator
from vexcite.sim.fmu import FMUBuilding, export_fmu
from vexcite.weather import synthetic_weather

START, END = "2024-12-01", "2025-02-01"


def main() -> None:
    pop = buildings_from_frame(source_population(64, seed=0))
    weather = {c: synthetic_weather(c, 0, 0) for c in sorted({b.city for b in pop})}
    b = pop[0]
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        path = export_fmu(b, weather[b.city], Path(tmp) / "building.fmu")
        t_export = time.perf_counter() - t
        t = time.perf_counter()
        with FMUBuilding(path, [b], None, START, END) as f:
            t_setup_fmu = time.perf_counter() - t
            t = time.perf_counter()
            r_fmu = f.run(PILaw(20.0))
            t_fmu = time.perf_counter() - t
    t = time.perf_counter()
    sim1 = Simulator([b], weather, START, END)
    r_one = sim1.run(PILaw(20.0))
    t_one = time.perf_counter() - t
    t = time.perf_counter()
    sim64 = Simulator(pop, weather, START, END)
    sim64.run(PILaw(20.0))
    t_64 = time.perf_counter() - t
    steps = r_one.T.shape[1] * 10  # 90 s sub-steps
    print(f"two months ({START} to {END}), PI at 90 s: {steps} controller steps per building")
    print(f"FMU export {t_export:.2f} s, FMU instantiation and initialisation {t_setup_fmu:.2f} s")
    print(f"1 building, FMU path (fmpy):      {t_fmu:7.2f} s  {steps / t_fmu:10.0f} building-steps/s")
    print(f"1 building, built-in simulator:   {t_one:7.2f} s  {steps / t_one:10.0f} building-steps/s (incl. set-up)")
    print(f"64 buildings, built-in simulator: {t_64:7.2f} s  {64 * steps / t_64:10.0f} building-steps/s (incl. set-up)")
    print(f"ratios in this run: FMU / built-in (1 building) = {t_fmu / t_one:.1f}x; "
          f"64 buildings built-in take {t_64 / t_fmu:.2f}x the time of 1 building through the FMU "
          f"({64 * t_fmu / t_64:.0f}x more building-steps per second)")
    print(f"parity: max |T_fmu - T_builtin| = {np.abs(r_fmu.T - r_one.T).max():.2e} K")
    reference_fmu_loops()


def reference_fmu_loops(n_targets: int = 16) -> None:
    """Closed-loop seconds per target-month on the reference FMU (its instances in this process, and
    in worker processes, one per core) against the built-in simulator, and the workers' speed-up."""
    from vexcite.builda import HOW_TO_GET, builda_fmu, builda_folder
    from vexcite.buildings import target_population
    from vexcite.mpc.loop import LoopSettings, OracleMPC, PIBaseline, run_closed_loop
    from vexcite.reference import reference_weather
    from vexcite.sim.fmu_workers import worker_count
    from vexcite.sim.plant import BuiltInPlant, FMUPlant

    if builda_folder() is None:
        print(f"reference FMU in the loop: skipped ({HOW_TO_GET})")
        return
    tgt = target_population(n_targets, seed=1)
    W = reference_weather(tgt["city"])
    s = LoopSettings()
    months = (pd.Timestamp(s.end) - pd.Timestamp(s.warmup_start)) / pd.Timedelta(days=365 / 12)
    k = worker_count(n_targets, None)
    print(f"closed loop, {n_targets} targets, {s.warmup_start} to {s.end} ({months:.2f} months), typical-year "
          f"weather; FMU workers: 1 and {k} (one per core):")
    plants = (("built-in", BuiltInPlant()), ("FMU, 1 process", FMUPlant(builda_fmu(), workers=1)),
              (f"FMU, {k} workers", FMUPlant(builda_fmu(), workers=k)))
    for name, make in (("PI (90 s)", PIBaseline), ("oracle MPC", OracleMPC)):
        sec, runs = {}, {}
        for label, plant in plants:
            t = time.perf_counter()
            runs[label] = run_closed_loop(tgt, W, make(), s, plant=plant)
            sec[label] = time.perf_counter() - t
        one, many = plants[1][0], plants[2][0]
        same = np.array_equal(runs[one].T, runs[many].T) and np.array_equal(runs[one].u, runs[many].u)
        per = {label: v / (n_targets * months) for label, v in sec.items()}
        print(f"  {name:11s} " + ", ".join(f"{label} {v:6.3f} s" for label, v in per.items()) + " per target-month; "
              f"FMU / built-in = {sec[one] / sec['built-in']:.1f}x; {k} workers: {sec[one] / sec[many]:.2f}x faster, "
              f"{'identical' if same else 'NOT identical'} results")


if __name__ == "__main__":
    main()
