"""Benchmark: the QP-based MPC in one OSQP problem for all buildings against problems of a few
buildings each (``QPMPC(rows_per_solve=...)``), one run, side by side.

OSQP's termination test is global over one problem, so one problem of many buildings iterates until
its slowest building has converged. The linear MPC (online ARX) in chapter 12's batch: the quick
profile's 32 targets in its 7 scenarios (households, forecast levels, noisy thermometer), 224 rows, 1
January after the December warm-up. Prints the QP seconds per step, the ratio, and the largest
relative difference in cost per building.
Run: ``.venv/bin/python benchmarks/qp.py [--profile quick] [--end 2025-01-02]``
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from vexcite import experiment as ex
from vexcite import inhabited as ih
from vexcite.evaluation import costs
from vexcite.mpc.loop import LinearMPC, run_closed_loop


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--end", default="2025-01-02")
    a = ap.parse_args()
    p = ex.get_profile(a.profile)
    _, tgt = ex.populations(p)
    W = ex.target_weather(p)
    loop = dataclasses.replace(p.loop, end=a.end)
    scs = ih.scenarios(p)
    occupants = [f for sc in scs for f in ih.households(p, sc.occupancy)]
    told = [ih.scenario_information(p, sc.level) for sc in scs for _ in range(len(tgt))]
    rows = len(tgt) * len(scs)
    out = {}
    for per in (None, 32, 8, 1):
        t = time.perf_counter()
        r = run_closed_loop(tgt, W, LinearMPC(rows_per_solve=per), loop, copies=len(scs), occupants=occupants,
                            information=told)
        wall = time.perf_counter() - t
        out[per] = (r.seconds.mean(), costs(r.T, r.u2, r.T_low, r.T_up).total.to_numpy())
        label = "one problem" if per is None else f"{per} per problem"
        print(f"linear MPC, {rows} rows, {label:16s}: QP {out[per][0]:.3f} s per step ({out[per][0] / rows * 1e3:.2f} ms "
              f"per building-step), loop {wall:.0f} s", flush=True)
    base = out[None]
    for per in (32, 8, 1):
        rel = np.abs(out[per][1] - base[1]) / base[1]
        print(f"{per} per problem: {base[0] / out[per][0]:.2f}x faster than one problem; cost per building within "
              f"{rel.max():.1e} relative")


if __name__ == "__main__":
    main()
