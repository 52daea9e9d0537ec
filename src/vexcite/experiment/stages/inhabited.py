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
import functools
import hashlib
from typing import NamedTuple

import numpy as np

import pandas as pd

from vexcite.evaluation import bootstrap_ci_seeds, compare, cost_rows, discomfort_per_instant, loop_totals
from vexcite.evaluation import costs as paper_costs
from vexcite.experiment.controllers import BASELINES, BaselineSpec
from vexcite.experiment.declarations import Chapter, PlanContext, WorkItem
from vexcite.experiment.levers import Lever, inner_loop_words, with_inner_loop, with_observer
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.stages.beyond import batched_lever_loops, beyond_plan, config_label, lever_configurations
from vexcite.experiment.stages.beyond_tables import LEVERS_ITEM
from vexcite.experiment.stages.loops import CopyJob, cached_loop, loop_path
from vexcite.experiment.stages.models import populations, target_weather
from vexcite.forecasts import LEAD_RHO, LEVELS, Information
from vexcite.kpis import kpi_rows
from vexcite.mpc.cascade import CascadeMPC, InnerLoop
from vexcite.mpc.loop import OracleMPC, run_closed_loop
from vexcite.mpc.results import split_copies
from vexcite.occupants import empty_household, generate_household
from vexcite.progress import stage
from vexcite.sim.occupancy import occupancy_inputs

__all__ = ["QP_ROWS", "Scenario", "ControllerRun", "EMPTY", "ORACLE_PERFECT", "ORACLE_SAME", "scenarios", "households",
           "scenario_information", "inhabited_loops",
           "airing_intervals", "opening_intervals", "airing_response", "inhabited_costs",
           "gaps_to_oracle", "winners", "WINNER_METRICS", "oracle_label", "oracle_references", "inhabited_levers", "added_levers", "CH12"]

#: chapter 12: households and imperfect information
CH12 = Chapter("12_inhabited_house", group="12 inhabited house")

#: the occupancy label of the empty house
EMPTY = "empty"
#: buildings per OSQP problem of the QP-based controllers (one problem of 224 rows iterates until its
#: slowest building converges; problems of 8 were ~2.5x faster, costs within 1e-5 relative: benchmarks/qp.py)
QP_ROWS = 8
#: the label of the oracle MPC with perfect information
ORACLE_PERFECT = "Oracle MPC, perfect information"
#: the label of the certainty-equivalent oracle MPC (the others' information)
ORACLE_SAME = "Oracle MPC, same information"
#: the costs :func:`winners` compares, and what each is called in its table
WINNER_METRICS = {"total": "the paper's cost", "tdis_Kh": "discomfort [K h]", "ener_kWh_m2": "heating energy [kWh/m2]"}


def oracle_label(inner: InnerLoop | None) -> str:
    """The label of the certainty-equivalent oracle MPC, with the inner loop ``inner`` where one is given
    (the reference of the levers with that inner loop)."""
    return ORACLE_SAME if inner is None else f"{ORACLE_SAME}, {inner_loop_words(inner)}"


def oracle_references(profile: str | Profile) -> dict[str, str]:
    """``{controller: the oracle it is measured against}`` for chapter 12's zero-shot levers with an inner
    loop (the oracle with the same inner loop); every other controller is measured against
    :data:`ORACLE_SAME`."""
    return {lv.name: oracle_label(lv.inner) for lv in inhabited_levers(profile) if lv.inner is not None}


def added_levers(profile: str | Profile) -> list[tuple[str, Lever]]:
    """``(plain lever's name, the lever with an addition)`` for each lever of :func:`inhabited_levers`
    that the plan adds: each lever of ``InhabitedPlan.added_to`` with each inner loop
    (``InhabitedPlan.inner``), then with each disturbance observer (``InhabitedPlan.observers``)."""
    p = get_profile(profile)
    plan = p.inhabited
    by_name = {lv.name: lv for lv in p.beyond.levers}
    unknown = [n for n in plan.levers if n not in by_name]
    if unknown:
        raise ValueError(f"inhabited.levers names {unknown}, which are not chapter 10 levers of profile {p.name!r}")
    own = [by_name[n] for n in plan.levers if n in plan.added_to]
    out = [(lv.name, with_inner_loop(lv, inner)) for inner in plan.inner for lv in own if lv.inner is None]
    return out + [(lv.name, with_observer(lv, g)) for g in plan.observers for lv in own if not lv.observer]


def inhabited_levers(profile: str | Profile) -> list[Lever]:
    """Chapter 12's zero-shot levers: those the plan names (chapter 10's), then those it adds
    (:func:`added_levers`: with an inner loop, with a disturbance observer)."""
    p = get_profile(profile)
    by_name = {lv.name: lv for lv in p.beyond.levers}
    added = added_levers(p)
    return [by_name[n] for n in p.inhabited.levers] + [lv for _, lv in added]


class Scenario(NamedTuple):
    """One scenario: who lives in the targets, and how good the forecast is."""

    occupancy: str
    level: str


class ControllerRun(NamedTuple):
    """One controller's closed loops in the scenarios: its label in the tables, and the training seed
    of a lever run with one model per seed (-1 for a baseline or an ensemble)."""

    controller: str
    seed: int = -1
    #: an oracle MPC (it plans with the plant's own model: a reference, not a controller one could deploy)
    oracle: bool = False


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


def scenario_information(profile: str | Profile, level: str) -> Information:
    """What the controllers are told in a scenario of forecast ``level``: that forecast, and the
    plan's thermometer noise wherever the forecast is imperfect."""
    p = get_profile(profile)
    noise = 0.0 if level == "none" else p.inhabited.sensor_noise_K
    return Information(level, noise, p.inhabited.seed)


def _fingerprint(frames: list[pd.DataFrame]) -> str:
    """A content hash of occupancy frames (a cached result must not outlive a change of the generator)."""
    h = hashlib.sha256()
    for f in frames:
        h.update(np.ascontiguousarray(f[["Q_int", "window"]].to_numpy(float)).tobytes())
    return h.hexdigest()[:16]


def inhabited_loops(profile: str | Profile, progress: bool = True) -> dict[tuple[ControllerRun, Scenario], object]:
    """``{(controller run, scenario): LoopResult}`` of every controller in every scenario.

    The scenarios are copies of the targets in one batch per controller (copy s is scenario s), so
    every scenario of a target starts from the same December (schedule, forecast errors and
    thermometer noise are drawn per target, scaled by each scenario's level).
    """
    p = get_profile(profile)
    plan = p.inhabited
    levers = inhabited_levers(p)
    if any(lv.trust for lv in levers):
        raise ValueError("chapter 12 runs its scenarios as copies of the targets in one batch; levers with a trust "
                         f"region ({[lv.name for lv in levers if lv.trust]}) are not supported there")
    _, tgt = populations(p)
    n = len(tgt)
    loop = p.loop if plan.end is None else dataclasses.replace(p.loop, end=plan.end)
    scs = scenarios(p)
    occupancies = list(dict.fromkeys(sc.occupancy for sc in scs))
    frames_of = {o: households(p, o) for o in occupancies}
    frames = [f for sc in scs for f in frames_of[sc.occupancy]]  # one per row: scenario-major
    infos = [scenario_information(p, sc.level) for sc in scs for _ in range(n)]
    told = {"levels": LEVELS, "lead_rho": LEAD_RHO, "noise": plan.sensor_noise_K, "seed": plan.seed}
    key = ["inhabited", [tuple(sc) for sc in scs], plan.end, told, _fingerprint(frames), {"rows_per_solve": QP_ROWS}]
    out: dict = {}

    def split(res, group):
        return dict(zip(group, split_copies(res, len(group))))

    for kind in BASELINES:
        spec = BaselineSpec(kind)

        def run(spec=spec):
            with stage(f"chapter 12: {spec.label}, {len(scs)} scenarios"):
                return run_closed_loop(tgt, target_weather(p), spec.build(p.loop.weights, QP_ROWS), loop,
                                       progress=progress, copies=len(scs), occupants=frames, information=infos)

        res = cached_loop(loop_path(p, f"inhabited-{kind}", *key), run)
        run_key = ControllerRun(ORACLE_SAME, oracle=True) if kind == "oracle" else ControllerRun(spec.label)
        for sc, r in split(res, scs).items():
            out[(run_key, sc)] = r
    # the certainty-equivalent oracle with each inner loop of the levers: "above the oracle" compares like with like
    for inner in dict.fromkeys(lv.inner for lv in levers if lv.inner is not None):
        def run_inner(inner=inner):
            with stage(f"chapter 12: {oracle_label(inner)}, {len(scs)} scenarios"):
                return run_closed_loop(tgt, target_weather(p), CascadeMPC(OracleMPC(p.loop.weights, rows_per_solve=QP_ROWS),
                                                                          inner), loop,
                                       progress=progress, copies=len(scs), occupants=frames, information=infos)

        res = cached_loop(loop_path(p, "inhabited-oracle-inner", *key, inner), run_inner)
        for sc, r in split(res, scs).items():
            out[(ControllerRun(oracle_label(inner), oracle=True), sc)] = r
    own = lever_configurations(p, plan.levers, progress=progress)
    configs = own + [c._replace(lever=lever) for name, lever in added_levers(p) for c in own if c.lever.name == name]
    mpc_plan = beyond_plan(p)
    runs = [ControllerRun(c.lever.name, -1 if c.seed is None else int(c.seed)) for c in configs]
    # the job's name is the text the stage log and progress show, never read back
    jobs = [CopyJob(loop_path(p, f"inhabited-{config_label(c.seed)}", *key, c.lever.settings(),
                              [m.path.name for m in c.members], mpc_plan),
                    c.lever.name if c.seed is None else f"{c.lever.name} (seed {c.seed})", c)
            for c in configs]
    results = batched_lever_loops(p, jobs, lambda cs: f"zero-shot MPC ({len(cs)} configurations)", tgt,
                                  lambda: target_weather(p), loop, progress=progress, occupants=frames,
                                  information=infos, blocks=len(scs),
                                  what=f"chapter 12: zero-shot MPCs, {len(scs)} scenarios")
    for run_key, res in zip(runs, results):
        for sc, r in split(res, scs).items():
            out[(run_key, sc)] = r
    # the oracle with perfect information: once per household, whatever the others' forecast
    perfect = [Scenario(o, "none") for o in occupancies]
    pframes = [f for o in occupancies for f in frames_of[o]]

    def run_perfect():
        with stage("chapter 12: oracle MPC with perfect information"):
            return run_closed_loop(tgt, target_weather(p), OracleMPC(p.loop.weights, knows_occupants=True,
                                                                     rows_per_solve=QP_ROWS),
                                   loop, progress=progress, copies=len(perfect), occupants=pframes)

    res = cached_loop(loop_path(p, "inhabited-oracle-perfect", *key), run_perfect)
    by_occ = {sc.occupancy: r for sc, r in split(res, perfect).items()}
    for sc in scs:
        out[(ControllerRun(ORACLE_PERFECT, oracle=True), sc)] = by_occ[sc.occupancy]
    return out


def airing_intervals(frames: list[pd.DataFrame], index: pd.DatetimeIndex) -> np.ndarray:
    """Which 15-min intervals of ``index`` have a window open at some time (N, K) bool, one row per
    occupancy frame (a closed loop's ``T`` at the end of such an interval is the airing's)."""
    return occupancy_inputs(len(frames), frames, index).window.max(axis=2) > 0.0


def opening_intervals(frames: list[pd.DataFrame], index: pd.DatetimeIndex) -> np.ndarray:
    """Which 15-min intervals of ``index`` a window opens in (N, K) bool, one row per occupancy frame:
    closed at one sub-step, open at the next (an opening at the period's first sub-step is not seen)."""
    w = occupancy_inputs(len(frames), frames, index).window > 0.0  # (N, K, sub-steps)
    flat = w.reshape(len(frames), -1)
    opens = np.zeros_like(flat)
    opens[:, 1:] = flat[:, 1:] & ~flat[:, :-1]
    return opens.reshape(w.shape).any(axis=2)


def airing_response(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """What each controller does when a window opens, per household at ``InhabitedPlan.occupied_level``.

    One row per (household, controller), means over the targets (and seeds): ``openings`` per target;
    ``heating, opening step`` and ``heating, next step``: the mean heating signal [-] over the 15-min
    intervals in which a window opens (:func:`opening_intervals`) and over the intervals after them;
    ``discomfort, opening steps``: the paper's discomfort [K^2] at the ends of those intervals and of
    the next ones (what an answer within the opening's own interval, a re-plan at the next sub-step
    included, could reach at most), and its share of the controller's total cost [%].
    """
    p = get_profile(profile)
    opens: dict[str, np.ndarray] = {}
    rows = []
    for (run_key, sc), r in inhabited_loops(p, progress).items():
        if sc.occupancy == EMPTY or sc.level != p.inhabited.occupied_level:
            continue
        if sc.occupancy not in opens:
            opens[sc.occupancy] = opening_intervals(households(p, sc.occupancy), r.index)
        ev = opens[sc.occupancy]
        after = np.zeros_like(ev)
        after[:, 1:] = ev[:, :-1]
        dis = p.loop.weights.w0 * discomfort_per_instant(r.T, r.T_low, r.T_up)
        total = loop_totals(r, p.loop.weights)
        reach = (dis * (ev | after)).sum(axis=1)
        rows.append({"occupancy": sc.occupancy, "controller": run_key.controller, "openings": ev.sum(axis=1).mean(),
                     "heating, opening step": float(r.u[ev].mean()), "heating, next step": float(r.u[after].mean()),
                     "discomfort, opening steps": reach.mean(),
                     "share of the total [%]": 100 * reach.sum() / total.sum()})
    columns = ["occupancy", "controller", "openings", "heating, opening step", "heating, next step",
               "discomfort, opening steps", "share of the total [%]"]
    return pd.DataFrame(rows, columns=columns).groupby(["occupancy", "controller"], sort=False).mean().reset_index()


def inhabited_costs(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """One row per (controller, seed, scenario, target): the paper's cost, BOPTEST's KPIs, and
    ``discomfort_closed``: the paper's discomfort summed over the intervals with every window
    closed (the airing's own cold, which no controller is told of and the heater cannot undo in
    minutes, left out), and ``total_closed``, the paper's cost with that discomfort. A lever run
    with several seeds has one row per seed (``seed``; -1 for the others)."""
    p = get_profile(profile)
    _, tgt = populations(p)
    rows = []
    airing: dict[str, np.ndarray] = {}
    for (run_key, sc), r in inhabited_loops(p, progress).items():
        labels = {"controller": run_key.controller, "seed": run_key.seed, "oracle": run_key.oracle,
                  "occupancy": sc.occupancy, "forecast": sc.level}
        if sc.occupancy not in airing:
            airing[sc.occupancy] = airing_intervals(households(p, sc.occupancy), r.index)
        lo, hi = np.broadcast_to(r.T_low, r.T.shape), np.broadcast_to(r.T_up, r.T.shape)
        closed_T = np.where(airing[sc.occupancy], np.clip(r.T, lo, hi), r.T)
        closed = paper_costs(closed_T, r.u2, r.T_low, r.T_up, p.loop.weights)
        cost = cost_rows(r, p.loop.weights, labels=labels,
                         extra={"discomfort_closed": closed["discomfort"].to_numpy(),
                                "total_closed": closed["total"].to_numpy()})
        kp = kpi_rows(r, tgt)
        rows += [{**c, **{k: v for k, v in k_.items() if k != "target"}} for c, k_ in zip(cost, kp)]
    return pd.DataFrame(rows)


def gaps_to_oracle(costs: pd.DataFrame, column: str = "total", references: dict[str, str] | None = None) -> pd.DataFrame:
    """Each controller's cost above the certainty-equivalent oracle's in each scenario [%], with a 95 %
    bootstrap interval over the targets and, for a controller run with several seeds, over its seeds
    together (:func:`vexcite.evaluation.bootstrap_ci_seeds`).

    ``column``: the cost compared, ``"total"`` (the paper's cost) or ``"total_closed"`` (with the
    discomfort of the intervals with a window open left out). ``references``: ``{controller: oracle
    label}`` where a controller is measured against another oracle than :data:`ORACLE_SAME` (the
    oracle with its inner loop: :func:`oracle_references`)."""
    if column not in ("total", "total_closed"):
        raise ValueError(f"column must be 'total' or 'total_closed', got {column!r}")
    references = references or {}
    out = []
    for (occ, level), g in costs.groupby(["occupancy", "forecast"], sort=False):
        for ctrl, gc in g.groupby("controller", sort=False):
            ref = g[g.controller == references.get(ctrl, ORACLE_SAME)].set_index("target")[column]
            model = gc.pivot_table(index="target", columns="seed", values=column).loc[ref.index]
            est, lo, hi = bootstrap_ci_seeds(ref.to_numpy(), model.to_numpy())
            out.append({"occupancy": occ, "forecast": level, "controller": ctrl, "seeds": model.shape[1],
                        column: float(model.to_numpy().mean()), "above CE oracle [%]": -100 * est,
                        "95 % CI low": -100 * hi, "95 % CI high": -100 * lo, "targets": len(ref)})
    return pd.DataFrame(out)


def winners(costs: pd.DataFrame, metric: str = "total") -> pd.DataFrame:
    """The best controller one could deploy (PI, the linear MPC, the zero-shot configurations; not the
    oracles) in each scenario on ``metric`` (a key of :data:`WINNER_METRICS`), against the runner-up.

    Each controller's value per target is its mean over seeds; the comparison
    (:func:`vexcite.evaluation.compare`, resampling the targets and the seeds of both) gives the winner's
    saving over the runner-up with its 95 % interval, the median and worst target and the win count.

    Returns
    -------
    pandas.DataFrame
        One row per scenario: ``occupancy``, ``forecast``, ``metric``, ``winner``, ``value`` (its mean),
        ``runner_up``, ``runner_up_value``, ``saving_pct`` with ``low``/``high`` (positive: the winner is
        cheaper), ``median_pct``, ``worst_target``, ``worst_pct``, ``wins`` (targets) and ``targets``.
    """
    if metric not in WINNER_METRICS:
        raise ValueError(f"metric must be one of {list(WINNER_METRICS)}, got {metric!r}")
    out = []
    for (occ, level), g in costs[~costs.oracle].groupby(["occupancy", "forecast"], sort=False):
        per = {c: gc.pivot_table(index="target", columns="seed", values=metric) for c, gc in g.groupby("controller",
                                                                                                        sort=False)}
        order = sorted(per, key=lambda c: float(per[c].to_numpy().mean()))
        if len(order) < 2:
            continue
        best, second = order[0], order[1]
        ids = per[best].index
        c = compare(per[second].loc[ids].to_numpy(), per[best].to_numpy(), ids=ids)
        out.append({"occupancy": occ, "forecast": level, "metric": metric, "winner": best,
                    "value": float(per[best].to_numpy().mean()), "runner_up": second,
                    "runner_up_value": float(per[second].to_numpy().mean()), "saving_pct": 100 * c.improvement,
                    "low": 100 * c.low, "high": 100 * c.high, "median_pct": 100 * c.median,
                    "worst_target": c.worst_target, "worst_pct": 100 * c.worst, "wins": c.wins, "targets": c.targets})
    return pd.DataFrame(out)


@CH12.declares_work
def _inhabited_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    return [CH12.item("inhabited house", functools.partial(inhabited_costs, progress=False), [LEVERS_ITEM])]
