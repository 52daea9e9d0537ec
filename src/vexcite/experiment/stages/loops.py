"""Stages of chapters 4-9: closed loops on the targets, the zero-shot evaluation, the appendix runs;
and :func:`batched_loops`, the one way a stage runs several controllers as one batch."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from vexcite.excitation import SCHEMES, check_scheme
from vexcite.experiment.controllers import BASELINES, PAPER_ROWS, BaselineSpec, NeuralMPCSpec, controller_spec
from vexcite.experiment.declarations import Chapter, PlanContext, RecordedTable, WorkItem
from vexcite.experiment.profiles import NeuralMPCPlan, Profile, get_profile
from vexcite.experiment.stages.models import (TARGET_SETTINGS, generalized_models, populations, target_weather,
                                              training_items)
from vexcite.experiment.store import artifact_dir, artifact_key, cached, cached_together, read_table, write_table
from vexcite.models import ARCHS
from vexcite.mpc.loop import LoopSettings
from vexcite.progress import stage
from vexcite.sim.plant import BuiltInPlant

__all__ = ["loop_path", "stored_loop", "cached_loop", "CopyJob", "batched_loops", "loop_signature", "NeuralSetup",
           "neural_setup", "closed_loop", "neural_loops", "zero_shot_evaluation", "appendix_plan", "weight_sweep",
           "ten_weeks", "CH04", "CH05", "CH07", "CH08", "BASELINE_LOOPS", "closed_loop_item", "neural_mpc_item"]


def loop_path(p: Profile, stem: str, *parts: Any) -> Path:
    """Artifact path ``<artifacts>/<profile>/loops/<stem>-<key>.npz`` of a closed-loop result, keyed
    by the targets, their weather and the loop settings (:data:`TARGET_SETTINGS`), the built-in
    plant's settings (the plant, or the model beside an FMU plant), ``stem`` and ``parts`` (whatever
    else the run depends on: model files, plans, weights, ...)."""
    plant = dataclasses.asdict(BuiltInPlant())
    return artifact_dir(p) / "loops" / f"{stem}-{artifact_key(p.settings(*TARGET_SETTINGS), plant, stem, *parts)}.npz"


def stored_loop(path: Path):
    """The closed-loop result stored at ``path``; a corrupt or foreign file raises (it is never
    silently overwritten)."""
    from vexcite.mpc.loop import load_loop

    try:
        return load_loop(path)
    except ValueError as e:
        raise ValueError(f"{e}. The artifact store holds a corrupt or foreign file at {path}; "
                         "delete it to have it recomputed") from None


def cached_loop(path: Path, run: Callable[[], object]):
    """The closed-loop result at ``path``, or ``run()`` saved there and reloaded."""
    from vexcite.mpc.loop import save_loop

    return cached(path, run, save_loop, stored_loop)


class CopyJob(NamedTuple):
    """One copy of the targets in a batched closed loop."""

    #: its result file
    path: Path
    #: the controller's name in its result
    name: str
    #: what the batch's controller needs of this copy (models, a lever configuration, weights, ...)
    spec: Any


def batched_loops(jobs: Sequence[CopyJob], controller: Callable[[list], object], targets, weather: Callable[[], dict],
                  loop: LoopSettings, *, progress: bool = True, plant=None, what: str = "closed loop",
                  occupants=None, information=None, blocks: int = 1) -> list:
    """The closed-loop results of ``jobs``, one copy of the targets each.

    Results are loaded where their files exist; the other jobs run together in one closed loop
    (:func:`vexcite.mpc.loop.run_closed_loop` with ``copies`` = their number) of the controller
    ``controller([job.spec for each missing job])`` (e.g. one neural MPC through the stacked models),
    whose result is split into one result per copy, saved and reloaded. ``weather()`` gives the
    targets' weather (called only if something runs); ``plant``: the plant (None: built-in);
    ``occupants``, ``information``: the targets' households and what the controllers are told of
    each target (see :func:`vexcite.mpc.loop.run_closed_loop`; the jobs' keys must name them).
    ``blocks``: each job's result holds ``blocks`` copies of the targets (scenarios), and
    ``occupants``/``information`` then give one entry per row of a job (``blocks`` x targets); every
    job gets the same.
    """
    from vexcite.mpc.loop import run_closed_loop, save_loop, split_copies

    if isinstance(plant, BuiltInPlant) and plant != BuiltInPlant():
        raise ValueError(f"plant {plant!r}: stored loops are keyed by the default built-in plant (loop_path); "
                         "run other built-in plants with vexcite.mpc.run_closed_loop directly")

    def run(missing: list[int]) -> dict:
        todo = [jobs[i] for i in missing]
        with stage(f"{what}: {len(todo)} run{'s' if len(todo) > 1 else ''} in one batch"):
            per_job = len(todo) if blocks > 1 else 1  # per-row entries of one job, repeated for every job
            res = run_closed_loop(targets, weather(), controller([j.spec for j in todo]), loop, progress=progress,
                                  copies=len(todo) * blocks, plant=plant,
                                  occupants=occupants if occupants is None or blocks == 1 else list(occupants) * per_job,
                                  information=information if information is None or blocks == 1
                                  else list(information) * per_job)
        return dict(zip(missing, split_copies(res, len(todo), names=[j.name for j in todo])))

    out = cached_together({i: j.path for i, j in enumerate(jobs)}, run, save_loop, lambda i, path: stored_loop(path))
    return [out[i] for i in range(len(jobs))]


def loop_signature(r, n_targets: int | None = None, n_steps: int | None = None) -> list:
    """What keys a table computed from closed-loop result ``r`` (its first ``n_targets`` targets
    and ``n_steps`` steps): its controller, size and the sum of its temperatures."""
    T = np.asarray(r.T)[:n_targets, :n_steps]
    return [r.controller, len(r.ids[:n_targets]), len(r.index[:n_steps]), f"{float(np.nansum(T)):.6f}"]


class NeuralSetup(NamedTuple):
    """How the neural MPC of one architecture runs in a profile."""

    plan: NeuralMPCPlan
    #: the targets it runs on (the first ``plan.n_targets``)
    targets: pd.DataFrame
    #: the loop settings (ending at ``plan.end``)
    loop: LoopSettings


def neural_setup(p: Profile, arch: str) -> NeuralSetup:
    """The plan, targets and loop settings of the neural MPC of ``arch`` in profile ``p``."""
    plan = p.mpc.get(arch)
    _, tgt = populations(p)
    loop = p.loop
    if plan.n_targets is not None:
        tgt = tgt.iloc[: plan.n_targets]
    if plan.end is not None:
        loop = dataclasses.replace(loop, end=plan.end)
    return NeuralSetup(plan, tgt, loop)


def closed_loop(profile: str | Profile, controller: str | BaselineSpec | NeuralMPCSpec, progress: bool = True):
    """Closed-loop run of ``controller`` on the profile's targets, computed once and then loaded.

    ``controller``: a baseline's name (``"pi"``, ``"oracle"``, ``"linear"``, ``"standard"``:
    standard operation through the period, the MAE test set) or its :class:`BaselineSpec`, or a
    :class:`NeuralMPCSpec` (gradient MPC through that generalized model, with the profile's plan for
    the architecture).
    """
    p = get_profile(profile)
    spec = controller_spec(controller)
    if isinstance(spec, NeuralMPCSpec):
        return neural_loops(p, spec.arch, schemes=[spec.scheme], seeds=[spec.seed],
                            progress=progress)[(spec.scheme, spec.seed)]

    def run():
        from vexcite.mpc.loop import run_closed_loop

        with stage(f"closed loop: {spec.label}"):
            _, tgt = populations(p)
            return run_closed_loop(tgt, target_weather(p), spec.build(p.loop.weights), p.loop, progress=progress)

    return cached_loop(loop_path(p, spec.file_stem), run)


def neural_loops(profile: str | Profile, arch: str, schemes=SCHEMES, seeds=None,
                 progress: bool = True) -> dict:
    """Closed loops of the neural MPC for several generalized models of one architecture.

    All models that are not cached yet run together in one batch (:func:`batched_loops`): the
    targets are simulated once per model and a stacked predictor (:func:`vexcite.models.stack_models`)
    serves every (model, target) row of one gradient-MPC tensor. Returns ``{(scheme, seed): LoopResult}``.
    """
    from vexcite.models import stack_models
    from vexcite.mpc.loop import NeuralMPC

    p = get_profile(profile)
    plan, tgt, loop = neural_setup(p, arch)
    schemes = [check_scheme(s) for s in ([schemes] if isinstance(schemes, str) else schemes)]
    seeds = list(p.training.get(arch).seeds) if seeds is None else [int(s) for s in seeds]
    models = generalized_models(p, schemes=schemes, archs=[arch], seeds=seeds, progress=progress)
    keys = [(s, seed) for s in schemes for seed in seeds]
    jobs = []
    for s, seed in keys:
        spec, tm = NeuralMPCSpec(s, arch, seed), models[(s, arch, seed)]
        jobs.append(CopyJob(loop_path(p, spec.file_stem, tm.path.name, plan), spec.label, tm.model))

    def controller(ms):
        return NeuralMPC(stack_models(ms), loop.weights, plan.gradient, name=f"{arch} ({len(ms)} models)")

    runs = batched_loops(jobs, controller, tgt, lambda: target_weather(p), loop, progress=progress,
                         what=f"neural MPC ({arch})")
    return dict(zip(keys, runs))


def zero_shot_evaluation(profile: str | Profile, archs=ARCHS, progress: bool = True) -> pd.DataFrame:
    """Per (architecture, scheme, seed, target): costs of the neural MPC and the 1 h-ahead MAE on
    the standard-operation test set (1) and the model's own MPC log (2) (paper §2.4; see the book's
    Methods page, *Evaluation*).

    Cached as ``<artifacts>/<profile>/zero_shot-<key>.csv``, keyed by the closed-loop files it reads.
    """
    from vexcite.evaluation import cost_rows, prediction_mae, torch_predict_fn

    p = get_profile(profile)
    loops = {a: neural_loops(p, a, progress=progress) for a in archs}
    std = closed_loop(p, "standard", progress=progress)
    sig = sorted([a, s, seed, *loop_signature(r)] for a, runs in loops.items() for (s, seed), r in runs.items())

    def compute() -> pd.DataFrame:
        models = generalized_models(p, archs=list(archs), progress=progress)
        rows = []
        with stage("zero-shot evaluation: costs and prediction errors"):
            for arch, runs in loops.items():
                plan = p.mpc.get(arch)
                for (scheme, seed), r in runs.items():
                    f = torch_predict_fn(models[(scheme, arch, seed)].model)
                    n, K = len(r.ids), len(r.index)
                    h_std = {k: v[:n] for k, v in std.history.items() if isinstance(v, np.ndarray)}
                    rows += cost_rows(r, p.loop.weights, labels={"arch": arch, "scheme": scheme, "seed": seed},
                                      extra={"mae_standard": prediction_mae(f, h_std, std.k0, std.k0 + K),
                                             "mae_mpc": prediction_mae(f, r.history, r.k0, r.k0 + K),
                                             "days": K / 96, "iterations": plan.gradient.iterations,
                                             "seconds_per_step": r.seconds.mean(),
                                             "batch_rows": r.extra.get("batch_rows", n), "fallbacks": r.fallbacks})
        return pd.DataFrame(rows)

    return cached(artifact_dir(p) / f"zero_shot-{artifact_key(sig)}.csv", compute, write_table, read_table)


def appendix_plan(p: Profile) -> NeuralMPCPlan:
    """The MLP's neural-MPC plan of the appendix runs (the MLP plan with the appendix's optimiser)."""
    plan = p.mpc.get("mlp")
    g = p.appendix.gradient
    return plan if g is None else dataclasses.replace(plan, gradient=g)


def weight_sweep(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """Appendix B: MLP-ramp and linear MPC under the weight pairs (w0, w1), w2 = 10 fixed.

    The MLP runs all pairs in one batch (one copy of the targets per pair, per-row weights).
    Returns one row per (method, w0, w1, target) with discomfort, heating, total and normalised cost
    under that run's own weights.
    """
    from vexcite.evaluation import cost_rows
    from vexcite.models import stack_models
    from vexcite.mpc.loop import LinearMPC, NeuralMPC, run_closed_loop
    from vexcite.mpc.objective import Weights

    p = get_profile(profile)
    ap = p.appendix
    _, tgt = populations(p)
    loop = p.loop if ap.sweep_end is None else dataclasses.replace(p.loop, end=ap.sweep_end)
    pairs = [tuple(map(float, w)) for w in ap.weight_pairs]
    tm = generalized_models(p, schemes=["ramp"], archs=["mlp"], seeds=[ap.mlp_seed], progress=progress)
    tm = tm[("ramp", "mlp", ap.mlp_seed)]
    plan = appendix_plan(p)
    columns = ("discomfort", "heating", "total", "normalized")

    def mlp_batch(ws: list[Weights]):
        return NeuralMPC(stack_models([tm.model] * len(ws)), loop.weights, plan.gradient, name="MLP-ramp sweep",
                         row_weights=np.repeat(np.array([[w.w0, w.w1, w.w2] for w in ws]), len(tgt), axis=0))

    weights = [Weights(w0, w1, 10.0) for w0, w1 in pairs]
    jobs = [CopyJob(loop_path(p, f"sweep-mlp-{w.w0:g}-{w.w1:g}", tm.path.name, plan, pairs, loop), "MLP-ramp sweep", w)
            for w in weights]
    mlp = batched_loops(jobs, mlp_batch, tgt, lambda: target_weather(p), loop, progress=progress,
                        what="weight sweep (MLP-ramp)")
    rows = []
    for w, r in zip(weights, mlp):
        rows += cost_rows(r, w, labels={"method": PAPER_ROWS.mlp_ramp, "w0": w.w0, "w1": w.w1}, columns=columns)
    for w in weights:
        def run(w=w):
            with stage(f"weight sweep (linear MPC, w0 {w.w0:g}, w1 {w.w1:g})"):
                return run_closed_loop(tgt, target_weather(p), LinearMPC(w), loop, progress=progress)

        r = cached_loop(loop_path(p, f"sweep-linear-{w.w0:g}-{w.w1:g}", loop), run)
        rows += cost_rows(r, w, labels={"method": PAPER_ROWS.linear, "w0": w.w0, "w1": w.w1}, columns=columns)
    return pd.DataFrame(rows)


def ten_weeks(profile: str | Profile, progress: bool = True) -> dict:
    """Appendix E: MLP-ramp, linear MPC and PI from 1 January for ten weeks (to 12 March)."""
    from vexcite.mpc.loop import LinearMPC, NeuralMPC, PIBaseline, run_closed_loop

    p = get_profile(profile)
    ap = p.appendix
    _, tgt = populations(p)
    loop = dataclasses.replace(p.loop, end=ap.tenweek_end)
    tm = generalized_models(p, schemes=["ramp"], archs=["mlp"], seeds=[ap.mlp_seed], progress=progress)
    tm = tm[("ramp", "mlp", ap.mlp_seed)]
    plan = appendix_plan(p)
    runs = {PAPER_ROWS.mlp_ramp: ("tenweeks-mlp", [tm.path.name, plan],
                           lambda: NeuralMPC(tm.model, loop.weights, plan.gradient, name="MLP-ramp")),
            PAPER_ROWS.linear: ("tenweeks-linear", [], lambda: LinearMPC(loop.weights)),
            PAPER_ROWS.pi: ("tenweeks-pi", [], PIBaseline)}
    out = {}
    for label, (stem, parts, make) in runs.items():
        def run(label=label, make=make):
            with stage(f"ten weeks: {label}"):
                return run_closed_loop(tgt, target_weather(p), make(), loop, progress=progress)

        out[label] = cached_loop(loop_path(p, stem, *parts, loop), run)
    return out


#: chapter 4: the baselines' closed loops
CH04 = Chapter("04_mpc", group="04 baselines")
#: chapter 5: the zero-shot MPC (a recorded bundle keeps Table 3 and the costs per target)
CH05 = Chapter("05_zero_shot_mpc", group="05 zero-shot MPC",
               tables=(RecordedTable("table3_generalized_models"), RecordedTable("ch05_per_target")))
#: chapter 7: the benchmarks (no work of its own: it reads chapters 4 and 5's loops)
CH07 = Chapter("07_benchmarks", group="07 benchmarks",
               tables=(RecordedTable("table4_benchmarks"), RecordedTable("ch07_improvements"),
                       RecordedTable("ch07_per_target")))
#: chapter 8: the appendix runs
CH08 = Chapter("08_appendix", group="08 appendix")
#: the baselines' closed loops the chapters show (chapters 4, 5, 7, 8, 9)
BASELINE_LOOPS = (*BASELINES, "standard")


def closed_loop_item(controller: str) -> str:
    """The name of the work item that runs baseline ``controller``'s closed loop (a name of
    :data:`BASELINE_LOOPS`)."""
    return f"closed loop {controller}"


def neural_mpc_item(arch: str) -> str:
    """The name of the work item that runs the neural MPC through every generalized model of ``arch``."""
    return f"neural MPC {arch}"


@CH04.declares_work
def _baseline_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    return [CH04.item(closed_loop_item(c), functools.partial(closed_loop, controller=c, progress=False))
            for c in BASELINE_LOOPS]


@CH05.declares_work
def _zero_shot_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    # the neural MPC runs where its task's resources put it (NeuralMPC's device "auto": a GPU where
    # the cluster gives one)
    items = [CH05.item(neural_mpc_item(a), functools.partial(neural_loops, arch=a, progress=False),
                       training_items(p, a), cpus=1, gpu=True) for a in ARCHS]
    items.append(CH05.item("zero-shot evaluation", functools.partial(zero_shot_evaluation, progress=False),
                           [*(neural_mpc_item(a) for a in ARCHS), closed_loop_item("standard"),
                            *(n for a in ARCHS for n in training_items(p, a))]))
    return items


@CH08.declares_work
def _appendix_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    mlps = training_items(p, "mlp")
    return [CH08.item("weight sweep", functools.partial(weight_sweep, progress=False),
                      [*mlps, closed_loop_item("linear")]),
            CH08.item("ten weeks", functools.partial(ten_weeks, progress=False), mlps)]
