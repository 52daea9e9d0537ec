"""``vexcite`` command line: run the notebooks of a profile with papermill, build the book.

- ``vexcite run --profile quick``: executes every chapter (in ``_toc.yml`` order; each chapter's one
  source is the jupytext MyST file ``notebooks/NN_*.md``) with papermill into
  ``_build/<profile>/src/notebooks/``, showing each chapter's stages and progress in the terminal;
- ``vexcite book --profile quick``: the same, then stages the book sources beside the executed
  notebooks and renders them with Jupyter Book into ``_build/<profile>/html`` (open ``index.html``);
- ``--executor ray [--address ADDR]`` (run, book, record): the profile's expensive work runs first as
  tasks on a Ray cluster (:mod:`vexcite.experiment.runs.executors`), then the chapters;
- ``vexcite record --profile paper-mlp``: runs the chapters whose tables a recorded bundle keeps and
  writes ``data/recorded/<profile>/``;
- ``vexcite record --profile paper-mlp --data-scale 16 8``: computes and records those strides of
  chapter 10's data-scale study only, beside the strides recorded before;
- ``vexcite record --profile paper-mlp --levers "mixed schemes" ...``: the same for some of chapter
  10's configurations (levers by name, or the control row);
- ``vexcite timings --profile quick [--save]``: the last build's chapter times from the stage log;
  ``--save`` keeps a fresh build's as the reference from which a first build estimates its time.

The chapters are committed as text without outputs; the book always shows freshly executed copies.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from vexcite.io import environment
from vexcite.progress import CHAPTER_ENV, PROGRESS_FILE_ENV, RUN_ID_ENV, STAGE_LOG_ENV

__all__ = ["main", "run_notebooks", "build_book", "record", "timings", "chapter_sources", "chapter_notebook",
           "ensure_mathjax"]

MATHJAX_VERSION = "3.2.2"


def _root() -> Path:
    from vexcite.experiment import repo_root

    return repo_root()


def chapter_sources(root: Path | None = None) -> list[Path]:
    """The chapters listed in ``_toc.yml``, in reading order: their jupytext MyST sources
    ``notebooks/NN_*.md``."""
    import yaml

    root = root or _root()
    toc = yaml.safe_load((root / "_toc.yml").read_text())
    files: list[str] = []

    def walk(node):
        if isinstance(node, dict):
            f = node.get("file")
            if isinstance(f, str) and f.startswith("notebooks/"):
                files.append(f)
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(toc)
    return [root / (str(Path(f).with_suffix("")) + ".md") for f in files]


def chapter_notebook(source: Path):
    """The notebook (``nbformat.NotebookNode``, no outputs) that a chapter's MyST source holds."""
    import jupytext

    return jupytext.read(source, fmt="md:myst")


def _hide_parameter_cells(nb) -> None:
    """Keep the ``parameters`` cell and papermill's injected copy out of the rendered page."""
    for cell in nb.cells:
        tags = cell.get("metadata", {}).get("tags", [])
        if ("parameters" in tags or "injected-parameters" in tags) and "remove-cell" not in tags:
            cell.metadata["tags"] = [*tags, "remove-cell"]


class _ProgressRelay:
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


def _fmt_s(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


class NothingSelected(ValueError):
    """A selection of chapters (``--only``, ``--chapters``) that names none of them."""


def run_notebooks(profile: str, build_dir: Path | None = None, only: list[str] | None = None,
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
    root = _root()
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
    expected, basis = _expected_times(p, [c.stem for c in chapters], last) if progress else ({}, "")
    run_id = log_run(p, work_first=executor is not None)["run"]["id"]
    if executor is not None:
        _run_work_items(p, executor, [c.stem for c in chapters], run_id, progress)
    times: dict[str, float] = {}
    done = []
    t_all = time.perf_counter()
    if progress:
        print(f"[vexcite] {len(chapters)} chapter(s) of profile {p.name}; "
              f"{_estimate_text([c.stem for c in chapters], expected, basis)}", flush=True)
    for i, source in enumerate(chapters, 1):
        t0 = time.perf_counter()
        was = f"; last build {_fmt_s(last[source.stem])}" if source.stem in last else ""
        left = _estimate_text([c.stem for c in chapters[i - 1:]], expected, basis) if i > 1 else ""
        print(f"[vexcite] chapter {i}/{len(chapters)}: {source.stem} (profile {p.name}{was})"
              + (f"; {left}" if left else "") + " ...", flush=True)
        target = out_dir / f"{source.stem}.ipynb"
        for stale in out_dir.glob(f".{source.stem}.*.ipynb"):  # left by a run that was killed outright
            stale.unlink()
        fd, tmp = tempfile.mkstemp(prefix=f".{source.stem}.", suffix=".ipynb", dir=out_dir)
        os.close(fd)
        progress_file = out_dir / f".{source.stem}.progress"
        relay = _ProgressRelay(progress_file, f"[vexcite]   {source.stem[:2]} |") if progress else contextlib.nullcontext()
        kernel_env = environment({CHAPTER_ENV: source.stem, STAGE_LOG_ENV: str(artifact_dir(p) / STAGE_LOG),
                                   RUN_ID_ENV: run_id, **({PROGRESS_FILE_ENV: str(progress_file)} if progress else {})})
        status = "failed"
        try:
            with kernel_env, relay:
                for attempt in (1, 2):
                    try:
                        pm.execute_notebook(chapter_notebook(source), tmp, parameters={"profile": p.name},
                                            kernel_name="python3", cwd=str(source.parent),
                                            progress_bar=False, log_output=False)
                        break
                    except pm.PapermillExecutionError as e:
                        if e.ename == "KeyboardInterrupt":
                            status = "interrupted"  # the kernel was interrupted: a run stopped to go on later
                        raise  # a cell failed: a real error, no retry
                    except Exception as e:  # the kernel failed to start (e.g. a port race): retry once
                        if attempt == 2 or _cells_ran(tmp):
                            raise  # a kernel that died after it ran cells (or a stop by Ctrl-C) is no start failure
                        print(f"[vexcite] kernel start failed ({type(e).__name__}: {e}); retrying", flush=True)
            nb = nbformat.read(tmp, as_version=4)
            _hide_parameter_cells(nb)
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
        print(f"[vexcite] {source.stem} done in {_fmt_s(times[source.stem])}", flush=True)
        done.append(target)
    if progress and chapters:
        print(f"[vexcite] time per chapter (profile {p.name}):", flush=True)
        for c in chapters:
            print(f"[vexcite]   {c.stem:<34s} {_fmt_s(times[c.stem]):>14s}", flush=True)
        print(f"[vexcite]   {'all':<34s} {_fmt_s(time.perf_counter() - t_all):>14s}", flush=True)
    return done


def _run_work_items(p, executor, chapters: list[str], run_id: str, progress: bool) -> None:
    """Run the chosen chapters' work items (and the items they depend on) with ``executor``; their
    stages go to the profile's stage log under this run, attributed to their chapters."""
    from vexcite.experiment import artifact_dir
    from vexcite.experiment.runs.timing import STAGE_LOG
    from vexcite.experiment.runs.work import needed_items, work_items

    items = needed_items(work_items(p), chapters)
    print(f"[vexcite] {len(items)} work items of profile {p.name} on {type(executor).__name__}", flush=True)
    with environment({STAGE_LOG_ENV: str(artifact_dir(p) / STAGE_LOG), RUN_ID_ENV: run_id}):
        report = executor.run(items, p.name, progress=progress)
    print(f"[vexcite] {report.summary()}", flush=True)


def _cells_ran(notebook: str | Path) -> bool:
    """Whether papermill's partial output ``notebook`` shows an executed code cell."""
    import nbformat

    try:
        nb = nbformat.read(str(notebook), as_version=4)
    except Exception:  # not written yet, or cut: nothing ran
        return False
    return any(c.cell_type == "code" and c.get("execution_count") for c in nb.cells)


def _expected_times(p, chapters: list[str], last: dict[str, float]) -> tuple[dict[str, float], str]:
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


def _estimate_text(chapters: list[str], expected: dict[str, float], basis: str) -> str:
    """"about N min left ..." for ``chapters`` (or why there is no estimate)."""
    from vexcite.experiment.runs.timing import estimate

    seconds, unknown = estimate(chapters, expected)
    if len(unknown) == len(chapters):
        return "no estimate of the time yet (no build of these chapters logged in this artifact store)"
    text = f"about {_fmt_s(seconds)} left {basis}"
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
        print(f"[vexcite]   {r.chapter:<34s} {_fmt_s(r.seconds):>14s}  {r.status:<11s} {r.date}  "
              f"{'fresh store' if r.fresh == True else ''}")  # noqa: E712 (True, not None)
    if save:
        path = save_reference_times(p, [c.stem for c in chapter_sources(_root())])
        print(f"[vexcite] reference times of profile {p.name} written to {path}")


def ensure_mathjax(root: Path | None = None) -> Path:
    """Vendor MathJax 3 (npm package ``mathjax``) into ``book/_static/mathjax`` for offline math."""
    root = root or _root()
    dest = root / "book" / "_static" / "mathjax"
    if (dest / "tex-mml-chtml.js").is_file():
        return dest
    npm = shutil.which("npm")
    if npm is None:
        raise RuntimeError("npm is needed once to vendor MathJax (npm pack mathjax); install Node.js/npm")
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([npm, "pack", f"mathjax@{MATHJAX_VERSION}", "--silent"], cwd=tmp, check=True,
                       stdout=subprocess.DEVNULL)
        tgz = next(Path(tmp).glob("mathjax-*.tgz"))
        shutil.unpack_archive(str(tgz), tmp)
        staging = dest.with_name(".mathjax.tmp")
        shutil.rmtree(staging, ignore_errors=True)
        shutil.copytree(Path(tmp) / "package" / "es5", staging)
        shutil.rmtree(dest, ignore_errors=True)
        os.replace(staging, dest)
    return dest


def build_book(profile: str, build_dir: Path | None = None, execute: bool = True,
               strict: bool = True, executor=None) -> Path:
    """Execute the notebooks (unless ``execute=False``; ``executor`` as for :func:`run_notebooks`)
    and render the book; returns the html dir."""
    from vexcite.experiment import get_profile

    p = get_profile(profile)
    root = _root()
    build_dir = Path(build_dir or root / "_build") / p.name
    if execute:
        run_notebooks(p.name, build_dir.parent, executor=executor)
    ensure_mathjax(root)
    src = build_dir / "src"
    src.mkdir(parents=True, exist_ok=True)
    for f in ("_config.yml", "_toc.yml"):
        shutil.copy2(root / f, src / f)
    shutil.rmtree(src / "book", ignore_errors=True)
    shutil.copytree(root / "book", src / "book")
    missing = [c.stem for c in chapter_sources(root) if not (src / "notebooks" / f"{c.stem}.ipynb").is_file()]
    if missing:
        raise RuntimeError(f"executed notebooks missing for profile {p.name}: {missing}; run without --no-execute")
    jb = Path(sys.executable).with_name("jupyter-book")
    cmd = [str(jb) if jb.exists() else "jupyter-book", "build", str(src), "--builder", "html"]
    if strict:
        cmd += ["-W", "-n", "--keep-going"]
    print("[vexcite] " + " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    html = build_dir / "html"
    staging = build_dir / ".html.tmp"
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(src / "_build" / "html", staging)
    shutil.rmtree(html, ignore_errors=True)
    os.replace(staging, html)
    print(f"[vexcite] book for profile {p.name}: {html / 'index.html'}", flush=True)
    return html


def record(profile: str, build_dir: Path | None = None, chapters: list[str] | None = None,
           executor=None) -> Path:
    """Run the chapters whose tables a bundle keeps and write ``data/recorded/<profile>/``.

    The chapters' stages resume from the artifact store (set ``VEXCITE_ARTIFACTS`` to a folder
    outside the checkout for a run made in pieces); the manifest's stage times are summed over
    every piece logged there. ``executor``: as for :func:`run_notebooks`. Returns the bundle's folder.
    """
    import pandas as pd

    from vexcite.experiment import artifact_dir, get_profile
    from vexcite.experiment.runs.recorded import OPTIONAL_TABLES, RECORDED_TABLES, write_bundle
    from vexcite.experiment.runs.timing import run_pieces, stage_seconds

    p = get_profile(profile)
    chosen = [c for c in RECORDED_TABLES if not chapters or any(o in c for o in chapters)]
    if not chosen:
        raise NothingSelected(f"chapters {chapters!r} name none of the recorded chapters {list(RECORDED_TABLES)}")
    run_notebooks(p.name, build_dir, only=chosen, executor=executor)
    tables = {}
    for chapter in chosen:
        for name in RECORDED_TABLES[chapter]:
            f = artifact_dir(p) / f"{name}.csv"
            if not f.is_file() and name in OPTIONAL_TABLES and not OPTIONAL_TABLES[name](p):
                continue  # a study this profile does not run
            if not f.is_file():
                raise RuntimeError(f"chapter {chapter} ran but wrote no table {f}")
            tables[name] = pd.read_csv(f)
    folder = write_bundle(p, tables, stage_seconds(p), run_pieces(p))
    print(f"[vexcite] recorded {len(tables)} tables of profile {p.name} in {folder}", flush=True)
    return folder


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="vexcite", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, hlp in (("run", "execute the chapter notebooks with papermill"),
                      ("book", "execute the notebooks and render the Jupyter Book"),
                      ("record", "run the chapters with recorded tables and write data/recorded/<profile>/"),
                      ("evidence", "measure the profile's reductions against the unreduced stages and write "
                                   "data/evidence/<profile>/"),
                      ("machine-check", "compute this machine's costs of the profile's MLP MPCs and baselines and write "
                                        "data/machines/<profile>/ (the spread between CPUs)"),
                      ("timings", "print the last build's chapter times; --save keeps them as reference times")):
        s = sub.add_parser(name, help=hlp)
        s.add_argument("--profile", default="quick", help="smoke, quick (default), paper-mlp, paper-mlp-typical (the typical-year files) or paper")
        s.add_argument("--build-dir", type=Path, default=None, help="default: <repo>/_build")
        s.add_argument("--weather-dir", type=Path, default=None,
                       help="a folder of typical-year weather files <City>.mos or <City>.epw (e.g. a BuilDa "
                            "clone's resources/weatherFiles) used instead of generated weather, for sources "
                            "and targets")
        if name in ("run", "book", "record"):
            s.add_argument("--executor", choices=("sequential", "ray"), default="sequential",
                           help="sequential (default): each chapter computes what it shows as it runs; ray: the "
                                "profile's expensive work first runs as tasks on a Ray cluster")
            s.add_argument("--address", default=None,
                           help="with --executor ray: the cluster to connect to (e.g. auto); default: a local "
                                "cluster on this machine")
        if name == "run":
            s.add_argument("--only", nargs="*", help="run only notebooks whose name contains one of these")
        elif name == "record":
            s.add_argument("--chapters", nargs="*", help="record only these chapters (e.g. 03 05)")
            s.add_argument("--data-scale", nargs="+", type=int, default=None, metavar="STRIDE",
                           help="record only these strides of chapter 10's data-scale study (e.g. 16 8), "
                                "beside the strides recorded before; the chapters are not run")
            s.add_argument("--across-weathers", default=None, metavar="PROFILE",
                           help="record the 2 x 2 table of chapter 10's levers trained and run in this profile's "
                                "weather and in PROFILE's (e.g. --profile paper-mlp-typical --across-weathers "
                                "paper-mlp); both stores under one VEXCITE_ARTIFACTS; the chapters are not run")
            s.add_argument("--levers", nargs="+", default=None, metavar="NAME",
                           help="record only these of chapter 10's configurations (lever names as in its table, "
                                "or the control row's), beside those recorded before; the chapters are not run")
        elif name == "timings":
            s.add_argument("--save", action="store_true",
                           help="write data/timings/<profile>.json (needs a complete build from an empty store)")
        else:
            s.add_argument("--no-execute", action="store_true", help="reuse executed notebooks")
    a = ap.parse_args(argv)
    from vexcite.experiment import WEATHER_DIR_ENV, get_profile

    if a.weather_dir is not None:  # the notebooks' kernels inherit it
        os.environ[WEATHER_DIR_ENV] = str(a.weather_dir.expanduser().resolve())
    try:
        get_profile(a.profile).settings()  # every city's file is there; a typical-year profile has its folder
    except (ValueError, TypeError, FileNotFoundError) as e:
        ap.error(str(e))
    executor = None
    if getattr(a, "levers", None) is not None and a.executor == "ray":
        ap.error("--levers computes in this process: leave out --executor ray")
    if getattr(a, "executor", "sequential") == "ray":
        from vexcite.experiment.runs.executors import RayExecutor

        import torch

        # a local cluster's tasks run with this process's torch threads, so that the build reproduces a
        # sequential one of this machine bit for bit (torch's CPU kernels round by thread count)
        executor = RayExecutor(address=a.address, torch_threads=None if a.address else torch.get_num_threads())
    elif getattr(a, "address", None) is not None:
        ap.error("--address names a Ray cluster: use it with --executor ray")
    if a.cmd == "run":
        try:
            run_notebooks(a.profile, a.build_dir, a.only, executor=executor)
        except NothingSelected as e:
            ap.error(str(e))
    elif a.cmd == "record" and a.across_weathers is not None:
        from vexcite.experiment.runs.record_parts import record_across_weathers

        if a.chapters or a.data_scale is not None or a.levers is not None or a.executor == "ray":
            ap.error("--across-weathers is a recording of its own: leave out --chapters, --data-scale, --levers "
                     "and --executor ray")
        try:
            get_profile(a.across_weathers).settings()
            record_across_weathers(a.profile, a.across_weathers)
        except ValueError as e:
            ap.error(str(e))
    elif a.cmd == "record" and (a.data_scale is not None or a.levers is not None):
        from vexcite.experiment.runs.record_parts import record_data_scale, record_levers

        if a.chapters:
            ap.error("--data-scale and --levers record a part of chapter 10 only: leave out --chapters")
        if a.data_scale is not None and a.levers is not None:
            ap.error("--data-scale and --levers are two recordings: run them one after the other")
        try:
            if a.levers is not None:
                record_levers(a.profile, a.levers)
            else:
                record_data_scale(a.profile, a.data_scale, executor=executor)
        except ValueError as e:
            ap.error(str(e))
    elif a.cmd == "record":
        try:
            record(a.profile, a.build_dir, a.chapters, executor=executor)
        except NothingSelected as e:
            ap.error(str(e))
    elif a.cmd == "evidence":
        from vexcite.experiment.runs.evidence import record_evidence

        try:
            folder = record_evidence(a.profile)
        except ValueError as e:
            ap.error(str(e))
        print(f"[vexcite] evidence of profile {a.profile}'s reductions in {folder}", flush=True)
    elif a.cmd == "machine-check":
        from vexcite.experiment.runs.machines import record_machine

        path = record_machine(a.profile)
        print(f"[vexcite] this machine's record of profile {a.profile} in {path}", flush=True)
    elif a.cmd == "timings":
        try:
            timings(a.profile, a.save)
        except ValueError as e:
            ap.error(str(e))
    else:
        build_book(a.profile, a.build_dir, execute=not a.no_execute, executor=executor)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
