"""Stages of chapter 11: the paper's own simulator (BuilDa's reference FMU) as the plant.

Every controller of the book runs on the profile's targets through January twice, once on the
built-in simulator and once on the reference FMU, with the same typical-year weather files of the
targets' cities that the paper used (both plants read the same ``.mos`` file; the controllers see
its 15-min interval means as measurements and as their perfect forecast). The FMU and the weather
files come from a BuilDa folder named by ``VEXCITE_BUILDA`` (:mod:`vexcite.builda`); where it is
not set these stages raise :class:`vexcite.builda.BuildaMissing` and the chapter says how to get it.

Controllers: PI, the oracle MPC (on the FMU plant it predicts with the built-in model of the same
building, from the FMU's own capacity temperatures), the linear MPC and chapter 10's zero-shot
configurations named in ``Profile.reference.levers`` (by default the paper-faithful MLP-ramp and
chapter 10's best configuration), with chapter 10's MPC plan, and chapter 12's cascade: the levers of
``Profile.reference.added_to`` with each inner loop of ``Profile.reference.inner``
(:class:`vexcite.mpc.cascade.CascadeMPC`), beside the oracle MPC with the same inner loop. Results are
cached like every other closed loop, keyed also by the FMU file and the weather files.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.builda import builda_fmu, builda_weather_files
from vexcite.evaluation import cost_rows
from vexcite.experiment.controllers import BASELINES as BASELINE_KINDS, BaselineSpec
from vexcite.experiment.declarations import Chapter, PlanContext, WorkItem
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.levers import Lever, inner_loop_words, with_inner_loop
from vexcite.experiment.stages.beyond import batched_lever_loops, beyond_plan, config_label, lever_configurations
from vexcite.experiment.stages.beyond_tables import LEVERS_ITEM
from vexcite.experiment.stages.loops import BASELINE_LOOPS, CopyJob, cached_loop, closed_loop_item, loop_path
from vexcite.experiment.stages.models import populations
from vexcite.experiment.store import artifact_dir, artifact_key, cached, read_table, write_table
from vexcite.io import file_sha256
from vexcite.sim.plant import BUILT_IN_PLANT_NAME, BuiltInPlant, FMUPlant
from vexcite.weather import read_mos

__all__ = ["PLANT_LABELS", "BASELINES", "oracle_with", "added_levers", "added_lever_names", "reference_weather", "reference_targets", "reference_loops", "reference_costs",
           "reference_comparison", "mapping_check", "CH11"]

#: chapter 11: every controller on the built-in and the reference-FMU plant
CH11 = Chapter("11_reference_simulator", group="11 reference simulator")

#: the two plants, in the order of the tables
PLANT_LABELS = (BUILT_IN_PLANT_NAME, "reference FMU")
#: baseline controllers and their labels
BASELINES = {k: BaselineSpec(k).label for k in BASELINE_KINDS}


def oracle_with(inner) -> str:
    """The label of the oracle MPC with the inner loop ``inner`` (:class:`vexcite.mpc.cascade.InnerLoop`)."""
    return f"{BASELINES['oracle']}, {inner_loop_words(inner)}"


def added_levers(profile: str | Profile) -> list[tuple[str, Lever]]:
    """``(plain lever's name, the lever with an inner loop)`` for each inner loop of
    ``ReferencePlan.inner`` and each lever of ``ReferencePlan.added_to``: the levers chapter 11 adds."""
    p = get_profile(profile)
    by_name = {lv.name: lv for lv in p.beyond.levers}
    return [(n, with_inner_loop(by_name[n], inner)) for inner in p.reference.inner for n in p.reference.added_to]


def added_lever_names(profile: str | Profile) -> list[tuple[str, str, str]]:
    """``(plain lever's name, the lever with an inner loop's name, its oracle's label)`` for each of
    :func:`added_levers`: the rows chapter 11 compares (the cascade against its plan alone, and against
    the oracle MPC with the same inner loop)."""
    return [(n, lv.name, oracle_with(lv.inner)) for n, lv in added_levers(profile)]


def _sha(path: Path) -> str:
    return file_sha256(path)[:16]


def reference_weather(cities) -> dict[str, pd.DataFrame]:
    """Typical-year weather frames of ``cities`` read from the BuilDa folder (their ``source`` is
    the file, so an FMU plant reads the same file)."""
    return {c: read_mos(f, city=c) for c, f in builda_weather_files(sorted(set(cities))).items()}


def _plants() -> dict:
    return {PLANT_LABELS[0]: BuiltInPlant(), PLANT_LABELS[1]: FMUPlant(builda_fmu())}


def reference_targets(profile: str | Profile) -> pd.DataFrame:
    """The targets of chapter 11: every ``Profile.reference.target_stride``-th of the profile's."""
    p = get_profile(profile)
    _, tgt = populations(p)
    return tgt.iloc[::p.reference.target_stride]


def reference_loops(profile: str | Profile, progress: bool = True) -> dict[tuple[str, str], object]:
    """``{(plant label, controller label): LoopResult}`` of every controller on both plants.

    The neural configurations of one plant run as one MPC batch (one copy of the targets each).
    """
    from vexcite.mpc.cascade import CascadeMPC
    from vexcite.mpc.loop import OracleMPC, run_closed_loop
    from vexcite.progress import stage

    p = get_profile(profile)
    tgt = reference_targets(p)
    W = reference_weather(tgt["city"])
    files = {c: _sha(Path(w.attrs["source"])) for c, w in W.items()}
    fmu_sha = _sha(builda_fmu())
    plan = beyond_plan(p)
    configs = lever_configurations(p, p.reference.levers, progress=progress)
    configs += [c._replace(lever=lv) for plain, lv in added_levers(p) for c in configs if c.lever.name == plain]
    out = {}
    for label, plant in _plants().items():
        key = ["reference", label, files, fmu_sha if label == PLANT_LABELS[1] else None]
        if p.reference.target_stride != 1:
            key.append({"target_stride": p.reference.target_stride})
        for kind in BASELINES:
            spec = BaselineSpec(kind)

            def run(spec=spec, plant=plant, label=label):
                with stage(f"chapter 11: {spec.label} on the {label}"):
                    return run_closed_loop(tgt, W, spec.build(p.loop.weights), p.loop, progress=progress, plant=plant)

            out[(label, spec.label)] = cached_loop(loop_path(p, f"reference-{kind}", key), run)
        # the oracle with each inner loop of the added levers: "above the oracle" compares like with like
        for inner in p.reference.inner:
            def run_inner(inner=inner, plant=plant, label=label):
                with stage(f"chapter 11: {oracle_with(inner)} on the {label}"):
                    return run_closed_loop(tgt, W, CascadeMPC(OracleMPC(p.loop.weights), inner), p.loop,
                                           progress=progress, plant=plant)

            out[(label, oracle_with(inner))] = cached_loop(loop_path(p, "reference-oracle-inner", key, inner), run_inner)
        names = [c.lever.name if c.seed is None else f"{c.lever.name} (seed {c.seed})" for c in configs]
        jobs = [CopyJob(loop_path(p, f"reference-{config_label(c.seed)}", *key, c.lever.settings(),
                                  [m.path.name for m in c.members], plan,
                                  [c.trust.lo, c.trust.hi] if c.lever.trust else None), name, c)
                for name, c in zip(names, configs)]
        runs = batched_lever_loops(p, jobs, lambda cs: f"zero-shot MPC ({len(cs)} configurations)", tgt, lambda: W,
                                   p.loop, progress=progress, plant=plant,
                                   what=f"chapter 11: zero-shot MPCs on the {label}")
        out.update({(label, name): r for name, r in zip(names, runs)})
    return out


def reference_costs(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """Per (controller, plant, target): total, discomfort and heating over the period."""
    p = get_profile(profile)
    rows = []
    for (plant, ctrl), r in reference_loops(p, progress=progress).items():
        rows += cost_rows(r, p.loop.weights, labels={"controller": ctrl, "plant": plant})
    return pd.DataFrame(rows)


def reference_comparison(cost: pd.DataFrame) -> pd.DataFrame:
    """Per controller: the mean costs per target on both plants and their difference [%]
    ((FMU - built-in) / built-in), with each plant's rank of the controller by total cost."""
    m = cost.groupby(["controller", "plant"], sort=False)[["total", "discomfort", "heating"]].mean().unstack("plant")
    b, f = PLANT_LABELS
    out = pd.DataFrame(index=m.index)
    for col in ("total", "discomfort", "heating"):
        out[f"{col}, {b}"] = m[(col, b)]
        out[f"{col}, {f}"] = m[(col, f)]
    out["total: difference [%]"] = 100 * (m[("total", f)] - m[("total", b)]) / m[("total", b)]
    out["heating: difference [%]"] = 100 * (m[("heating", f)] - m[("heating", b)]) / m[("heating", b)]
    out[f"rank, {b}"] = m[("total", b)].rank().astype(int)
    out[f"rank, {f}"] = m[("total", f)].rank().astype(int)
    return out.sort_values(f"total, {b}").reset_index()


def mapping_check(profile: str | Profile) -> pd.DataFrame:
    """Open-loop check of the BuilDa mapping on buildings neither grid holds.

    ``Profile.reference.check_buildings`` buildings drawn uniformly within Table 1's ranges
    (U_wall 0.1-1.3 W/(m2K), c_wall 30-300 kJ/(m2K), f_win 0.15-0.2, A_ground 60-120 m2), one per
    city in turn, each run from 1 December to 1 March under ramp excitation on the reference FMU and
    on the built-in simulator with the same typical-year file. Per building: RMSE and largest
    difference of the indoor air temperature [K], over the whole run and over January-February
    (after the December warm-up), and the largest difference of the capacities at the end. Cached
    in the artifact store, keyed by the reference FMU's and the weather files' contents.
    """
    from vexcite.weather import CITIES

    p = get_profile(profile)
    cities = sorted(CITIES)
    n = p.reference.check_buildings
    files = {c: _sha(f) for c, f in builda_weather_files(sorted({cities[i % len(cities)] for i in range(n)})).items()}
    key = artifact_key(p.target_seed, n, files, _sha(builda_fmu()))
    return cached(artifact_dir(p) / f"reference_mapping_check-{key}.csv", lambda: _mapping_check(p), write_table,
                  read_table)


def _mapping_check(p: Profile) -> pd.DataFrame:
    from vexcite.buildings import Building
    from vexcite.excitation import ramp
    from vexcite.sim import Simulator
    from vexcite.sim.fmu import BUILDA, FMUBuilding
    from vexcite.weather import CITIES

    rng = np.random.default_rng([p.target_seed, 11])
    cities = sorted(CITIES)
    blds = [Building(U_wall=float(rng.uniform(0.1, 1.3)), c_wall=float(rng.uniform(30, 300)),
                     f_win=float(rng.uniform(0.15, 0.2)), A_ground=float(rng.uniform(60, 120)),
                     city=cities[i % len(cities)], id=f"check{i}") for i in range(p.reference.check_buildings)]
    W = reference_weather([b.city for b in blds])
    period = ("2024-12-01", "2025-03-01")
    sim = Simulator(blds, W, *period)
    u = np.stack([ramp(sim.n_steps, np.random.default_rng([p.target_seed, 12, i])) for i in range(len(blds))])
    ref = sim.run(u)
    with FMUBuilding(builda_fmu(), blds, {c: w.attrs["source"] for c, w in W.items()}, *period,
                     mapping=BUILDA, workers=None) as f:
        got = f.run(u)
    e = got.T - ref.T
    jan = ref.index >= pd.Timestamp("2025-01-01")
    return pd.DataFrame({
        "building": [b.id for b in blds], "city": [b.city for b in blds],
        "U_wall": [round(b.U_wall, 3) for b in blds], "c_wall": [round(b.c_wall, 1) for b in blds],
        "f_win": [round(b.f_win, 3) for b in blds], "A_ground": [round(b.A_ground, 1) for b in blds],
        "RMSE [K]": np.sqrt((e ** 2).mean(1)), "max |dT| [K]": np.abs(e).max(1),
        "RMSE Jan-Feb [K]": np.sqrt((e[:, jan] ** 2).mean(1)),
        "max |dT| Jan-Feb [K]": np.abs(e[:, jan]).max(1),
        "capacities at the end, max |dT| [K]": np.abs(got.x_end - sim.x).max(1)})


def _reference_runs(profile: str | Profile, progress: bool = False) -> None:
    """Chapter 11's mapping check and every controller on both plants (as the chapter computes them)."""
    mapping_check(profile)
    reference_costs(profile, progress=progress)


@CH11.declares_work
def _reference_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    if not context.with_reference:
        return []
    # its FMU plant starts a worker process per core of the machine it runs on
    return [CH11.item("reference simulator", functools.partial(_reference_runs, progress=False),
                      [LEVERS_ITEM, *(closed_loop_item(c) for c in BASELINE_LOOPS)], cpus=2)]
