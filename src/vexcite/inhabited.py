"""Stages of chapter 12: the controllers in inhabited houses, with imperfect information.

The profile's targets through its January (``Profile.inhabited.end`` may shorten it), on the
built-in plant, in the scenarios of :class:`vexcite.experiment.InhabitedPlan`: the empty house at
every forecast level, and each generated household type at one level (each target with its own
household of the type, drawn with :func:`vexcite.occupants.generate_household`). Wherever the
forecast is imperfect the thermometer is noisy too (:mod:`vexcite.forecasts`); the occupants act on
the plant only.

Controllers: PI, the oracle MPC twice (with the others' information, certainty-equivalent; and
with perfect information: a perfect forecast, an exact thermometer and the occupants' gains), the
linear MPC and chapter 10's zero-shot configurations named in the plan (chapter 10's MPC plan).
Every scenario runs in one closed loop per controller (every (scenario, target) pair a row, with
its own household, forecast level and December schedule); results are cached like every closed
loop, keyed by the scenarios.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import pandas as pd

from vexcite.evaluation import bootstrap_ci_seeds, cost_rows
from vexcite.experiment import (BaselineSpec, CopyJob, Profile, batched_loops, beyond_plan, cached_loop, config_label,
                                get_profile, lever_configurations, lever_controller, loop_path, populations,
                                target_weather)
from vexcite.forecasts import Information
from vexcite.kpis import kpi_rows
from vexcite.mpc.loop import OracleMPC, run_closed_loop
from vexcite.mpc.results import split_copies
from vexcite.occupants import empty_household, generate_household
from vexcite.progress import stage

__all__ = ["Scenario", "EMPTY", "ORACLE_PERFECT", "ORACLE_SAME", "scenarios", "households", "inhabited_loops", "inhabited_costs",
           "gaps_to_oracle"]

#: the occupancy label of the empty house
EMPTY = "empty"
#: the label of the oracle MPC with perfect information
ORACLE_PERFECT = "Oracle MPC, perfect information"
#: the label of the certainty-equivalent oracle MPC (the others' information)
ORACLE_SAME = "Oracle MPC, same information"


class Scenario(NamedTuple):
    """One scenario: who lives in the targets, and how good the forecast is."""

    occupancy: str
    level: str


def scenarios(profile: str | Profile) -> list[Scenario]:
    """The plan's scenarios, in the tables' order."""
    plan = get_profile(profile).inhabited
    out = [Scenario(EMPTY, lv) for lv in plan.levels]
    out += [Scenario(h, plan.occupied_level) for h in plan.households]
    return list(dict.fromkeys(out))


def households(profile: str | Profile, kind: str) -> list[pd.DataFrame]:
    """The occupancy frames of the profile's targets for household type ``kind`` (one per target; the
    empty house's zero frame for :data:`EMPTY`)."""
    p = get_profile(profile)
    if kind == EMPTY:
        return [empty_household()] * p.n_targets
    return [generate_household(kind, seed=p.inhabited.seed * 10_000 + i) for i in range(p.n_targets)]


def _information(p: Profile, level: str) -> Information:
    noise = 0.0 if level == "none" else p.inhabited.sensor_noise_K
    return Information(level, noise, p.inhabited.seed)


def inhabited_loops(profile: str | Profile, progress: bool = True) -> dict[tuple[str, Scenario], object]:
    """``{(controller label, scenario): LoopResult}`` of every controller in every scenario."""
    p = get_profile(profile)
    plan = p.inhabited
    _, tgt = populations(p)
    n = len(tgt)
    loop = p.loop if plan.end is None else dataclasses.replace(p.loop, end=plan.end)
    configs = lever_configurations(p, plan.levers, progress=progress)
    mpc_plan = beyond_plan(p)
    out: dict = {}
    if any(c.lever.trust for c in configs):
        raise ValueError(f"chapter 12 runs households as rows of one batch; levers with a trust region "
                         f"({[c.lever.name for c in configs if c.lever.trust]}) are not supported there")
    scs = scenarios(p)
    occupancies = list(dict.fromkeys(sc.occupancy for sc in scs))
    frames_of = {o: households(p, o) for o in occupancies}

    def batch(group: list[Scenario]):
        """Every (scenario, target) of ``group`` a row: the rows, their households and information."""
        rows = pd.concat([tgt] * len(group), ignore_index=True)
        frames = [f for sc in group for f in frames_of[sc.occupancy]]
        infos = [_information(p, sc.level) for sc in group for _ in range(n)]
        return rows, frames, infos

    def split(res, group):
        return dict(zip(group, split_copies(res, len(group))))

    key = ["inhabited", [tuple(sc) for sc in scs], dataclasses.asdict(plan)]
    rows, frames, infos = batch(scs)
    for kind in ("pi", "oracle", "linear"):  # every scenario in one closed loop per controller
        spec = BaselineSpec(kind)

        def run(spec=spec):
            with stage(f"chapter 12: {spec.label}, {len(scs)} scenarios"):
                return run_closed_loop(rows, target_weather(p), spec.build(p.loop.weights), loop, progress=progress,
                                       occupants=frames, information=infos)

        res = cached_loop(loop_path(p, f"inhabited-{kind}", *key), run)
        label = ORACLE_SAME if kind == "oracle" else spec.label
        for sc, r in split(res, scs).items():
            out[(label, sc)] = r
    names = [c.lever.name if c.seed is None else f"{c.lever.name} (seed {c.seed})" for c in configs]
    jobs = [CopyJob(loop_path(p, f"inhabited-{config_label(c.seed)}", *key, c.lever.settings(),
                              [m.path.name for m in c.members], mpc_plan), name, c)
            for name, c in zip(names, configs)]
    results = batched_loops(jobs, lambda cs: lever_controller(p, cs, name=f"zero-shot MPC ({len(cs)} configurations)"),
                            rows, lambda: target_weather(p), loop, progress=progress, occupants=frames,
                            information=infos, what=f"chapter 12: zero-shot MPCs, {len(scs)} scenarios")
    for name, res in zip(names, results):
        for sc, r in split(res, scs).items():
            out[(name, sc)] = r
    # the oracle with perfect information: once per household, whatever the others' forecast
    perfect = [Scenario(o, "none") for o in occupancies]
    prow, pframes, _ = batch(perfect)

    def run_perfect():
        with stage("chapter 12: oracle MPC with perfect information"):
            return run_closed_loop(prow, target_weather(p), OracleMPC(p.loop.weights, knows_occupants=True),
                                   loop, progress=progress, occupants=pframes)

    res = cached_loop(loop_path(p, "inhabited-oracle-perfect", *key), run_perfect)
    by_occ = {sc.occupancy: r for sc, r in split(res, perfect).items()}
    for sc in scs:
        out[(ORACLE_PERFECT, sc)] = by_occ[sc.occupancy]
    return out


def inhabited_costs(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """One row per (controller, scenario, target): the paper's cost and BOPTEST's KPIs."""
    p = get_profile(profile)
    _, tgt = populations(p)
    rows = []
    for (label, sc), r in inhabited_loops(p, progress).items():
        labels = {"controller": label, "occupancy": sc.occupancy, "forecast": sc.level}
        cost = cost_rows(r, p.loop.weights, labels=labels)
        kp = kpi_rows(r, tgt)
        rows += [{**c, **{k: v for k, v in k_.items() if k != "target"}} for c, k_ in zip(cost, kp)]
    return pd.DataFrame(rows)


def gaps_to_oracle(costs: pd.DataFrame) -> pd.DataFrame:
    """Each controller's cost above the certainty-equivalent oracle's in each scenario [%], with a 95 %
    bootstrap interval over the targets (and the seeds of a controller run with several)."""
    out = []
    for (occ, level), g in costs.groupby(["occupancy", "forecast"], sort=False):
        piv = g.pivot_table(index="target", columns="controller", values="total", sort=False)
        ref = piv[ORACLE_SAME].to_numpy()
        for ctrl in piv.columns:
            est, lo, hi = bootstrap_ci_seeds(ref, piv[ctrl].to_numpy())
            out.append({"occupancy": occ, "forecast": level, "controller": ctrl, "total": float(piv[ctrl].mean()),
                        "above CE oracle [%]": -100 * est, "95 % CI low": -100 * hi, "95 % CI high": -100 * lo,
                        "targets": len(piv)})
    return pd.DataFrame(out)
