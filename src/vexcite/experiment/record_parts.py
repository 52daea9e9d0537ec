"""Recording a study a part at a time: chapter 10's data-scale study, some strides per run.

At the paper's scale each stride of the study is between half an hour and hours on 2 cores, and a
machine that does not keep its artifact store from one session to the next cannot resume a run of
all of them. :func:`record_data_scale` computes some strides (their models, their closed loops and
the oracle's, as the work items of :mod:`vexcite.experiment.work`) and writes their rows into the
profile's recorded bundle at once, beside the strides recorded before (possibly on another machine
and at another commit: the manifest names the commit and date of every stride, and the bundle's
label says which strides are still missing). ``vexcite record --profile paper-mlp --data-scale 16 8``
is the command line for it.
"""

from __future__ import annotations

from pathlib import Path

from vexcite.experiment.data_scale import data_scale_evaluation, data_scale_strides
from vexcite.experiment.executors import SequentialExecutor
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.recorded import write_bundle
from vexcite.experiment.store import artifact_dir
from vexcite.experiment.timing import STAGE_LOG, log_run, run_pieces, stage_seconds
from vexcite.experiment.work import data_scale_item, needed_items, work_items
from vexcite.io import environment
from vexcite.progress import CHAPTER_ENV, RUN_ID_ENV, STAGE_LOG_ENV

__all__ = ["record_data_scale"]


def record_data_scale(profile: str | Profile, strides, executor=None, root: Path | None = None,
                      progress: bool = True) -> Path:
    """Compute some strides of chapter 10's data-scale study and record their rows in the bundle.

    Parameters
    ----------
    profile : str or Profile
        A registered profile with a data-scale plan (e.g. ``"paper-mlp"``).
    strides : sequence of int
        Some of the plan's strides (every ``stride``-th training window). Stride 1 needs the
        chapter-10 levers first (the same models), with everything they depend on.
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
    items = needed_items(work_items(p.name, with_reference=False),
                         names=[*(data_scale_item(s) for s in chosen), "closed loop oracle"])
    run_id = log_run(p, work_first=True)["run"]["id"]
    with environment({STAGE_LOG_ENV: str(artifact_dir(p) / STAGE_LOG), RUN_ID_ENV: run_id}):
        report = (executor or SequentialExecutor()).run(items, p.name, progress=progress)
        if progress:
            print(f"[vexcite] {report.summary()}", flush=True)
        with environment({CHAPTER_ENV: "10_beyond_the_paper"}):
            table = data_scale_evaluation(p, progress=progress, strides=chosen)
    folder = write_bundle(p, {"ch10_data_scale": table}, stage_seconds(p), run_pieces(p), root=root)
    if progress:
        print(f"[vexcite] recorded chapter 10's data-scale study of profile {p.name} at strides "
              f"{', '.join(map(str, chosen))} in {folder}", flush=True)
    return folder
