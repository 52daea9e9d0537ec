"""Running the chapters: papermill in a kernel per chapter, its progress relayed to this terminal,
the stage log, the time estimates; the work items first on an executor where one is given."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from vexcite.cli.chapters import (NothingSelected, chapter_notebook, chapter_sources, format_seconds,
                                  hide_parameter_cells, project_root)
from vexcite.io import environment
from vexcite.progress import CHAPTER_ENV, PROGRESS_FILE_ENV, RUN_ID_ENV, STAGE_LOG_ENV

__all__ = ["ProgressRelay", "run_notebooks", "run_work_items", "cells_ran", "expected_times", "estimate_text",
           "timings"]


class ProgressRelay:
    """Show the progress lines a chapter's kernel writes (``vexcite.progress``) in this terminal."""

    def __init__(self, path: Path, prefix: str):
        self.path, self.prefix = path, prefix
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self.path.write_text("")
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.path.unlink(missing_ok=True)

    def _run(self):
        pos = 0
        while True:
            stopping = self._stop.wait(1.0)
            try:
                with open(self.path, encoding="utf-8") as f:
                    f.seek(pos)
                    chunk = f.read()
                    pos = f.tell()
            except FileNotFoundError:
                chunk = ""
            for line in chunk.splitlines():
                print(f"{self.prefix} {line}", flush=True)
            if stopping:
                return


def run_notebooks(profile, build_dir: Path | None = None, only: list[str] | None = None,
                  progress: bool = True, executor=None) -> list[Path]:
    """Execute the chapters with papermill; returns the executed notebooks' paths.

    ``executor``: None (default) lets every chapter compute what it shows as it runs; an executor
    of :mod:`vexcite.experiment.runs.executors` (e.g. a :class:`~vexcite.experiment.runs.executors.RayExecutor`)
    first runs the profile's expensive work (:func:`vexcite.experiment.runs.work.work_items`, only the
    chosen chapters' items and what they depend on), and the chapters then find it in the store.

    Each chapter's MyST source is converted to a notebook (jupytext), executed with the profile
    injected, and written to ``<build_dir>/<profile>/src/notebooks/NN_*.ipynb`` atomically. The run,
    each chapter's time and each of its stages' times are logged in the profile's stage log
    (:mod:`vexcite.experiment.runs.timing`). With ``progress``, the terminal shows each chapter's named
    stages and progress bars while it runs (the executed notebook carries none of them); before each
    chapter, the time the last build took for it and an estimate of the time left from those times;
    after it, its wall time; and a table of the chapters' times when all are done.
    """
    import nbformat
    import papermill as pm

    from vexcite.experiment import artifact_dir, get_profile
    from vexcite.experiment.runs.timing import STAGE_LOG, latest_build, log_chapter, log_run
    from vexcite.io import remove_dead_temporaries

    p = get_profile(profile)
    root = project_root()
    build_dir = Path(build_dir or root / "_build") / p.name
    out_dir = build_dir / "src" / "notebooks"
    out_dir.mkdir(parents=True, exist_ok=True)
    chapters = [c for c in chapter_sources(root) if not only or any(o in c.name for o in only)]
    if not chapters:
        raise NothingSelected(f"--only {' '.join(only or [])} selects no chapter; the chapters are "
                         f"{', '.join(c.stem for c in chapter_sources(root))}")
    removed = remove_dead_temporaries(artifact_dir(p))
    if removed:
        print(f"[vexcite] removed {len(removed)} temporary file(s) that killed runs left in {artifact_dir(p)}",
              flush=True)
    last = latest_build(p).seconds()
    expected, basis = expected_times(p, [c.stem for c in chapters], last) if progress else ({}, "")
    run_id = log_run(p, work_first=executor is not None)["run"]["id"]
    if executor is not None:
        run_work_items(p, executor, [c.stem for c in chapters], run_id, progress)
    times: dict[str, float] = {}
    done = []
    t_all = time.perf_counter()
    if progress:
        print(f"[vexcite] {len(chapters)} chapter(s) of profile {p.name}; "
              f"{estimate_text([c.stem for c in chapters], expected, basis)}", flush=True)
    for i, source in enumerate(chapters, 1):
        t0 = time.perf_counter()
        was = f"; last build {format_seconds(last[source.stem])}" if source.stem in last else ""
        left = estimate_text([c.stem for c in chapters[i - 1:]], expected, basis) if i > 1 else ""
        print(f"[vexcite] chapter {i}/{len(chapters)}: {source.stem} (profile {p.name}{was})"
              + (f"; {left}" if left else "") + " ...", flush=True)
        target = out_dir / f"{source.stem}.ipynb"
        for stale in out_dir.glob(f".{source.stem}.*.ipynb"):  # left by a run that was killed outright
            stale.unlink()
        fd, tmp = tempfile.mkstemp(prefix=f".{source.stem}.", suffix=".ipynb", dir=out_dir)
        os.close(fd)
        progress_file = out_dir / f".{source.stem}.progress"
        relay = ProgressRelay(progress_file, f"[vexcite]   {source.stem[:2]} |") if progress else contextlib.nullcontext()
        kernel_env = environment({CHAPTER_ENV: source.stem, STAGE_LOG_ENV: str(artifact_dir(p) / STAGE_LOG),
                                   RUN_ID_ENV: run_id, **({PROGRESS_FILE_ENV: str(progress_file)} if progress else {})})
        status = "failed"
        try:
            with kernel_env, relay:
                for attempt in (1, 2):
                    try:
                        pm.execute_notebook(chapter_notebook(source), tmp, parameters={"profile": p.name, "weather_dir": p.weather_dir},
                                            kernel_name="python3", cwd=str(source.parent),
                                            progress_bar=False, log_output=False)
                        break
                    except pm.PapermillExecutionError as e:
                        if e.ename == "KeyboardInterrupt":
                            status = "interrupted"  # the kernel was interrupted: a run stopped to go on later
                        raise  # a cell failed: a real error, no retry
                    except Exception as e:  # the kernel failed to start (e.g. a port race): retry once
                        if attempt == 2 or cells_ran(tmp):
                            raise  # a kernel that died after it ran cells (or a stop by Ctrl-C) is no start failure
                        print(f"[vexcite] kernel start failed ({type(e).__name__}: {e}); retrying", flush=True)
            nb = nbformat.read(tmp, as_version=4)
            hide_parameter_cells(nb)
            nbformat.write(nb, tmp)
            os.replace(tmp, target)
            status = "done"
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        finally:
            times[source.stem] = time.perf_counter() - t0
            log_chapter(p, source.stem, times[source.stem], status, run_id)
            if status != "done" and Path(tmp).exists():
                failed = out_dir / f"{source.stem}.failed.ipynb"
                os.replace(tmp, failed)
                print(f"[vexcite] {source.stem} {status}; the partial output is in {failed}", file=sys.stderr)
        print(f"[vexcite] {source.stem} done in {format_seconds(times[source.stem])}", flush=True)
        done.append(target)
    if progress and chapters:
        print(f"[vexcite] time per chapter (profile {p.name}):", flush=True)
        for c in chapters:
            print(f"[vexcite]   {c.stem:<34s} {format_seconds(times[c.stem]):>14s}", flush=True)
        print(f"[vexcite]   {'all':<34s} {format_seconds(time.perf_counter() - t_all):>14s}", flush=True)
    return done


def run_work_items(p, executor, chapters: list[str], run_id: str, progress: bool) -> None:
    """Run the chosen chapters' work items (and the items they depend on) with ``executor``; their
    stages go to the profile's stage log under this run, attributed to their chapters."""
    from vexcite.experiment import artifact_dir
    from vexcite.experiment.runs.timing import STAGE_LOG
    from vexcite.experiment.runs.work import needed_items, work_items

    items = needed_items(work_items(p), chapters)
    print(f"[vexcite] {len(items)} work items of profile {p.name} on {type(executor).__name__}", flush=True)
    with environment({STAGE_LOG_ENV: str(artifact_dir(p) / STAGE_LOG), RUN_ID_ENV: run_id}):
        report = executor.run(items, p, progress=progress)
    print(f"[vexcite] {report.summary()}", flush=True)


def cells_ran(notebook: str | Path) -> bool:
    """Whether papermill's partial output ``notebook`` shows an executed code cell."""
    import nbformat

    try:
        nb = nbformat.read(str(notebook), as_version=4)
    except Exception:  # not written yet, or cut: nothing ran
        return False
    return any(c.cell_type == "code" and c.get("execution_count") for c in nb.cells)


def expected_times(p, chapters: list[str], last: dict[str, float]) -> tuple[dict[str, float], str]:
    """The chapter times to estimate from, and what they are: the last build's where the stage log
    has any of ``chapters``, else a committed fresh build's scaled by this machine's calibration."""
    from vexcite.experiment.runs.timing import calibrate, reference_times

    if any(c in last for c in chapters):
        return last, "by the last build's times"
    ref = reference_times(p)
    if ref is None:
        return {}, ""
    cal = calibrate()
    ratio = cal["total"] / ref.calibration["total"]
    return ref.scaled(cal), (f"by a fresh build on {ref.machine.get('cpu')} ({ref.machine.get('cores')} cores), "
                             f"scaled by this machine's calibration ({ratio:.2f}x its time)")


def estimate_text(chapters: list[str], expected: dict[str, float], basis: str) -> str:
    """"about N min left ..." for ``chapters`` (or why there is no estimate)."""
    from vexcite.experiment.runs.timing import estimate

    seconds, unknown = estimate(chapters, expected)
    if len(unknown) == len(chapters):
        return "no estimate of the time yet (no build of these chapters logged in this artifact store)"
    text = f"about {format_seconds(seconds)} left {basis}"
    if unknown:
        text += f" ({len(unknown)} chapter(s) not timed yet: {', '.join(u[:2] for u in unknown)})"
    return text


def timings(profile: str, save: bool = False) -> None:
    """Print the last build's chapter times (and, with ``save``, write them with this machine's
    calibration as the profile's reference times, ``data/timings/<profile>.json``)."""
    from vexcite.experiment import get_profile
    from vexcite.experiment.runs.timing import latest_build, save_reference_times

    p = get_profile(profile)
    bt = latest_build(p)
    if bt.chapters.empty:
        print(f"[vexcite] no chapter of profile {p.name} logged in this artifact store yet")
    for r in bt.chapters.itertuples():
        print(f"[vexcite]   {r.chapter:<34s} {format_seconds(r.seconds):>14s}  {r.status:<11s} {r.date}  "
              f"{'fresh store' if r.fresh == True else ''}")  # noqa: E712 (True, not None)
    if save:
        path = save_reference_times(p, [c.stem for c in chapter_sources(project_root())])
        print(f"[vexcite] reference times of profile {p.name} written to {path}")


