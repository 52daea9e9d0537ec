"""Recording chapter 10 a part at a time: some strides of its data-scale study, some of its levers.

At the paper's scale each stride of the data-scale study, and each lever, is between half an hour and
hours on 2 cores, and a machine that does not keep its artifact store from one session to the next
cannot resume a run of all of them. :func:`record_data_scale` computes some strides (their models,
their closed loops and the oracle's, as the work items of :mod:`vexcite.experiment.runs.work`) and
:func:`record_levers` some of the levers' configurations (their models, closed loops and
diagnostics, with the baselines'), and each writes its rows into the profile's recorded bundle at
once, beside the parts recorded before (possibly on another machine and at another commit: the
manifest names the commit and date of every part, and the bundle's label says which parts are still
missing). ``vexcite record --profile paper-mlp --data-scale 16 8`` and ``vexcite record --profile
paper-mlp --levers NAME ...`` are the command lines for them. :func:`record_across_weathers` records
the 2 x 2 table of a typical-year profile and its generated-weather counterpart (``vexcite record
--profile paper-mlp-typical --across-weathers paper-mlp``) into the typical-year profile's bundle,
one cell at a time where asked. :func:`record_models` trains some levers' models and keeps their files
in the bundle (``vexcite record --profile paper-mlp-typical --models NAME``), so that the pieces after it
(on another day, another machine) start from them instead of training them again: every recording here
first puts the bundle's models into the store (:func:`vexcite.experiment.runs.recorded.restore_recorded_models`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from vexcite.experiment.stages.across_weather import across_weather_table
from vexcite.experiment.stages.beyond import lever_models, levers_named
from vexcite.experiment.stages.beyond_tables import CH10, beyond_evaluation, beyond_selection, lever_summary
from vexcite.experiment.stages.data_scale import data_scale_evaluation, data_scale_item, data_scale_strides
from vexcite.experiment.stages.loops import closed_loop_item
from vexcite.experiment.stages.models import SOURCE_DATASETS_ITEM
from vexcite.experiment.runs.executors import SequentialExecutor
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.runs.recorded import restore_recorded_models, write_bundle
from vexcite.experiment.store import artifact_dir
from vexcite.experiment.runs.timing import STAGE_LOG, log_run, run_pieces, stage_seconds
from vexcite.experiment.runs.work import needed_items, work_items
from vexcite.io import environment
from vexcite.progress import CHAPTER_ENV, RUN_ID_ENV, STAGE_LOG_ENV

__all__ = ["record_data_scale", "record_levers", "record_across_weathers", "record_models", "ACROSS_TABLE"]

#: the bundle table of the 2 x 2 study across weathers (:func:`record_across_weathers`)
ACROSS_TABLE = "ch10_across_weathers"


def _logged_run(p: Profile, chapter: str | None = None):
    """The environment of a recording: a new run in the profile's stage log (and the chapter its
    stages are timed under)."""
    run_id = log_run(p, work_first=True)["run"]["id"]
    return environment({STAGE_LOG_ENV: str(artifact_dir(p) / STAGE_LOG), RUN_ID_ENV: run_id,
                        **({CHAPTER_ENV: chapter} if chapter else {})})


def record_data_scale(profile: str | Profile, strides, executor=None, root: Path | None = None,
                      progress: bool = True) -> Path:
    """Compute some strides of chapter 10's data-scale study and record their rows in the bundle.

    Parameters
    ----------
    profile : str or Profile
        A registered profile with a data-scale plan (e.g. ``"paper-mlp"``).
    strides : sequence of int
        Some of the plan's strides (every ``stride``-th training window). Stride 1's models and
        loops are the chapter-10 levers' own (the same files): recorded after the levers
        (:func:`record_levers`), it finds them in the store; before, it computes them itself.
    executor : SequentialExecutor or RayExecutor, optional
        Runs the work items (default: one after the other in this process).
    root : path, optional
        The repository root whose ``data/recorded/`` receives the bundle (default: this checkout).
    progress : bool
        Show progress.

    Returns
    -------
    Path
        The bundle's folder.

    Raises
    ------
    ValueError
        If the profile has no data-scale plan or a stride is not one of the plan's.
    """
    p = get_profile(profile)
    chosen = data_scale_strides(p, strides)
    # stride 1 waits for the whole "levers" item in a plan of every chapter; here it needs only the
    # source datasets (what it shares with the levers is computed where the store lacks it)
    plan = [dataclasses.replace(it, after=(SOURCE_DATASETS_ITEM,)) if it.name == data_scale_item(1) else it
            for it in work_items(p, with_reference=False)]
    items = needed_items(plan, names=[*(data_scale_item(s) for s in chosen), closed_loop_item("oracle")])
    with _logged_run(p):
        report = (executor or SequentialExecutor()).run(items, p, progress=progress)
        if progress:
            print(f"[vexcite] {report.summary()}", flush=True)
        with environment({CHAPTER_ENV: CH10.name}):
            table = data_scale_evaluation(p, progress=progress, strides=chosen)
    folder = write_bundle(p, {"ch10_data_scale": table}, stage_seconds(p), run_pieces(p), root=root)
    if progress:
        print(f"[vexcite] recorded chapter 10's data-scale study of profile {p.name} at strides "
              f"{', '.join(map(str, chosen))} in {folder}", flush=True)
    return folder


def record_levers(profile: str | Profile, configs, root: Path | None = None, progress: bool = True) -> Path:
    """Compute some of chapter 10's configurations and record their rows in the bundle.

    The configurations' models are trained, their closed loops run and their diagnostics computed in
    this process (:func:`vexcite.experiment.beyond_evaluation` with ``configs``; a neural MPC runs on
    a GPU where this machine has one), with the baselines' loops; their rows of the tables
    ``ch10_per_target`` and ``ch10_levers`` go into the profile's bundle beside the configurations
    recorded before.

    Parameters
    ----------
    profile : str or Profile
        A registered profile (e.g. ``"paper-mlp"``).
    configs : sequence of str
        Some of :func:`vexcite.experiment.beyond_configurations`: the control row (the
        paper-faithful MLP-ramp with chapter 4's optimiser) or levers, by name.
    root : path, optional
        The repository root whose ``data/recorded/`` receives the bundle (default: this checkout).
    progress : bool
        Show progress.

    Returns
    -------
    Path
        The bundle's folder.

    Raises
    ------
    ValueError
        If a name is not one of the profile's chapter-10 configurations.
    """
    p = get_profile(profile)
    configs = beyond_selection(p, configs)
    restore_recorded_models(p, root)
    with _logged_run(p, CH10.name):
        costs, diagnostics = beyond_evaluation(p, progress=progress, configs=configs)
    tables = {"ch10_per_target": costs, "ch10_levers": lever_summary(costs, diagnostics)}
    folder = write_bundle(p, tables, stage_seconds(p), run_pieces(p), root=root)
    if progress:
        print(f"[vexcite] recorded chapter 10's configurations {', '.join(map(repr, configs))} of profile "
              f"{p.name} in {folder}", flush=True)
    return folder


def record_across_weathers(profile: str | Profile, counterpart: str | Profile, cells=None, root: Path | None = None,
                           progress: bool = True) -> Path:
    """Compute the 2 x 2 table across weathers and record it in ``profile``'s bundle.

    ``profile``'s chapter 10 levers, trained on its sources and on ``counterpart``'s, run on both
    profiles' targets (:func:`vexcite.experiment.stages.across_weather.across_weather_table`), with both
    profiles' stores under one artifact root (``VEXCITE_ARTIFACTS``): the models and loops either
    chapter 10 stored are read, the rest computed.

    Parameters
    ----------
    profile : str or Profile
        The bundle's profile, e.g. ``"paper-mlp-typical"``.
    counterpart : str or Profile
        The profile in the other weather, e.g. ``"paper-mlp"``; it must share targets, loop, chapter
        10's optimiser and ``profile``'s levers.
    cells : sequence of (trained, run), optional
        Record only these cells (profile names), with their run weathers' baselines, beside the cells
        recorded before (default: all four).
    root : path, optional
        The repository root whose ``data/recorded/`` receives the bundle (default: this checkout).
    progress : bool
        Show progress.

    Returns
    -------
    Path
        The bundle's folder.

    Raises
    ------
    ValueError
        If the two profiles differ in more than their weather (or are the same profile).
    """
    p, q = get_profile(profile), get_profile(counterpart)
    if p.name == q.name:
        raise ValueError(f"counterpart must be another profile than {p.name!r} (the other weather)")
    names = [lv.name for lv in p.beyond.levers if not lv.finetune]
    for x in (p, q):  # the models either bundle keeps are not trained again
        restore_recorded_models(x, root)
    with _logged_run(p, CH10.name):
        table = across_weather_table(p, q, names=names, cells=cells, progress=progress)
    folder = write_bundle(p, {ACROSS_TABLE: table.assign(counterpart=q.name)}, stage_seconds(p), run_pieces(p),
                          root=root)
    if progress:
        print(f"[vexcite] recorded the table across weathers of {p.name} and {q.name} in {folder}", flush=True)
    return folder


def record_models(profile: str | Profile, names=None, seeds=None, root: Path | None = None,
                  progress: bool = True) -> Path:
    """Train chapter 10's models of some levers and keep their files in the profile's bundle.

    The models are those :func:`vexcite.experiment.stages.beyond.lever_models` trains for the levers
    (the paper-faithful lever's are chapter 3's MLP-ramp); those the bundle keeps already are put into
    the store first and not trained again. The bundle's tables are left as they are.

    Parameters
    ----------
    profile : str or Profile
        A registered profile (e.g. ``"paper-mlp-typical"``).
    names : sequence of str, optional
        Lever names of the profile's chapter 10 (default: every zero-shot lever). Levers that share a
        training configuration share their models.
    seeds : sequence of int, optional
        Only these of the levers' seeds (default: all): a piece short enough for its machine (a stack of
        5 MLPs at the paper's scale took about 1.8 h on 2 cores). The seeds of one piece train as one stack.
    root : path, optional
        The repository root whose ``data/recorded/`` receives the files (default: this checkout).
    progress : bool
        Show progress.

    Returns
    -------
    Path
        The bundle's folder.

    Raises
    ------
    ValueError
        If a name is not one of the profile's levers, or names a fine-tuned lever (its models are
        per target, not zero-shot), or a seed is none of the levers'.
    """
    p = get_profile(profile)
    levers = levers_named(p, names) if names is not None else [lv for lv in p.beyond.levers if not lv.finetune]
    tuned = [lv.name for lv in levers if lv.finetune]
    if tuned:
        raise ValueError(f"names: fine-tuned levers keep no zero-shot models to record, got {tuned}")
    restore_recorded_models(p, root)
    with _logged_run(p, CH10.name):
        models = lever_models(p, progress=progress, names=[lv.name for lv in levers], seeds=seeds)
    owners = {tc: [lv.name for lv in levers if lv.training == tc] for tc in models}
    files = {tm.path: {"levers": owners[tc], "seed": int(seed), "training_seconds": float(tm.seconds)}
             for tc, by_seed in models.items() for seed, tm in by_seed.items()}
    folder = write_bundle(p, {}, stage_seconds(p), run_pieces(p), root=root, models=files)
    if progress:
        print(f"[vexcite] recorded {len(files)} model files of profile {p.name}'s levers "
              f"{', '.join(map(repr, (lv.name for lv in levers)))} in {folder}", flush=True)
    return folder
