"""Benchmark: the 64 sources over two winters (14-day warm-up each) under P control at 90 s.

128 building-winters in one batch, 9888 15-min steps of 10 sub-steps each, BuilDa's P law on the
standard-operation schedules. Prints the setup and the stepping time, building-(sub-)steps per
second and the whole run (setup + stepping) against the target (issue 2): under 3 s on 2 cores; the
reference FMU needs about 25 s for one building over two months at the same step.

The stepping runs twice from the same start, in this order:

- *fused* (what the run counts): the :class:`~vexcite.control.PLaw` itself, which the simulator
  evaluates inside its sub-step loop (:mod:`vexcite.sim.fused`);
- *called*: the same law behind a plain function, so that the simulator calls it at every sub-step
  as it calls any controller (the only path before the fused one).

Both must give the same trajectories to the bit (printed: the largest differences of T, u, u2 and
the final state). The rest of a sub-step is the simulator's batched matrix product of 128 tiny
matrices (about 8 us), which both share on purpose: the P loop of half of these buildings is
chaotic (a 1e-13 K change of the start grows to kelvins), so a faster product in another order of
operations would not give the same trajectories.

Memory. numpy asks the kernel for transparent huge pages for every array of 4 MiB or more. Where
the kernel's ``defrag`` setting is ``madvise`` (printed; the default of many distributions) each
such request may compact memory while the array is first written: on a host whose memory is
fragmented that stalls the setup by 1-4 s (the 160 MB of exogenous inputs, up to about 25 ms per
2 MiB page) and doubles the weather generation, for no change in any result. So this script sets
``NUMPY_MADVISE_HUGEPAGE=0`` (numpy's switch for such kernels) before it imports numpy, unless the
variable is set already: ``NUMPY_MADVISE_HUGEPAGE=1 .venv/bin/python benchmarks/simulation.py``
measures with numpy's default.

Figures on the development machine (2 cores shared with other work, so they vary by some 30 %):
setup 0.7-1.3 s, fused stepping 1.45-1.7 s (about 15 us per sub-step: 8 us for the matrix product,
1.5 us for the law, the rest the 15-min step's own product and bookkeeping), the law called
2.1-2.7 s; the simulator before the fused path stepped in 2.2-2.4 s measured in the same process
(2.6-4.2 s in separate runs), and its setup took 1.4-4.6 s with numpy's huge pages.

Run: ``.venv/bin/python benchmarks/simulation.py``
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")  # before numpy is imported; see the module docstring

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from vexcite.buildings import buildings_from_frame, source_population  # noqa: E402
from vexcite.control import PLaw, draw_standard_schedules  # noqa: E402
from vexcite.sim.simulator import Simulator  # noqa: E402
from vexcite.weather import synthetic_weather  # noqa: E402


def huge_pages() -> str:
    """The kernel's transparent-huge-page settings and whether numpy asks for huge pages."""
    def mode(name: str) -> str:
        try:
            text = Path(f"/sys/kernel/mm/transparent_hugepage/{name}").read_text()
        except OSError:
            return "?"
        return text.split("[")[1].split("]")[0] if "[" in text else text.strip()
    return (f"transparent huge pages enabled={mode('enabled')}, defrag={mode('defrag')}; "
            f"NUMPY_MADVISE_HUGEPAGE={os.environ['NUMPY_MADVISE_HUGEPAGE']}")


def timed_run(sim: Simulator, state: dict, control):
    """``sim.run(control)`` from ``state``: (result, seconds)."""
    sim.set_state(state)
    t = time.perf_counter()
    res = sim.run(control)
    return res, time.perf_counter() - t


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
    state = sim.get_state()
    law = PLaw(sched2)
    res, t_run = timed_run(sim, state, law)
    called, t_called = timed_run(sim, state, lambda T, t: law(T, t))
    steps = res.T.shape[1]
    sub = steps * sim.substeps
    total = t_setup + t_run
    print(f"cores: {os.cpu_count()}; {huge_pages()}")
    print(f"buildings x winters: {sim.n}, 15-min steps each: {steps}, 90-s sub-steps each: {sub}")
    print(f"weather generation (10 city-years, cached afterwards): {t_weather:.2f} s")
    print(f"setup (model, expm discretisation, facade irradiance): {t_setup:.2f} s")
    for name, secs in (("fused P law", t_run), ("law called per sub-step", t_called)):
        print(f"stepping, {name + ':':24s} {secs:5.2f} s = {sim.n * steps / secs:9,.0f} building-steps/s (15 min), "
              f"{sim.n * sub / secs:11,.0f} building-sub-steps/s (90 s), {secs / sub * 1e6:5.1f} us per sub-step")
    diffs = ", ".join(f"{k} {np.abs(getattr(res, k) - getattr(called, k)).max():.1e}" for k in ("T", "u", "u2", "x_end"))
    print(f"called / fused stepping time: {t_called / t_run:.2f}; largest differences fused - called: {diffs}")
    print(f"whole run (setup + fused stepping): {total:.2f} s   "
          f"[target < 3 s; reference FMU ~25 s for ONE building, two months]")
    print(f"mean u {res.u.mean():.3f}, mean T {res.T.mean():.2f} degC")


if __name__ == "__main__":
    main()
