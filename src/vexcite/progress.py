"""Progress of long work: named stages and progress bars, shown where the reader runs the code.

Interactive use (a terminal, JupyterLab) shows tqdm bars as usual. During ``vexcite run`` /
``vexcite book`` the command line sets :data:`PROGRESS_FILE_ENV` for the notebook kernels: bars and
stage lines then go to that file, one line per update, and the command line shows them in the
terminal while the chapter runs. The executed notebooks (and so the rendered book) carry none of it.

>>> from vexcite import progress
>>> with progress.stage("train the generalized models"):     # doctest: +SKIP
...     for epoch in progress.bar(range(10), desc="MLP", unit="epoch"):
...         ...
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import time
from collections.abc import Iterable, Iterator

__all__ = ["PROGRESS_FILE_ENV", "STAGE_LOG_ENV", "CHAPTER_ENV", "RUN_ID_ENV", "bar", "stage", "announce"]

PROGRESS_FILE_ENV = "VEXCITE_PROGRESS_FILE"
"""Environment variable: a file that receives progress lines instead of the notebook's output."""
STAGE_LOG_ENV = "VEXCITE_STAGE_LOG"
"""Environment variable: a JSON-lines file to which every finished stage appends its wall time."""
CHAPTER_ENV = "VEXCITE_CHAPTER"
"""Environment variable: the chapter a kernel runs (recorded with its stages)."""
RUN_ID_ENV = "VEXCITE_RUN_ID"
"""Environment variable: the run (one ``vexcite run``) a kernel's stages belong to."""

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _progress_file() -> str | None:
    return os.environ.get(PROGRESS_FILE_ENV) or None


class _LineSink:
    """A file-like object for tqdm that appends each redraw as one plain line to a file."""

    def __init__(self, path: str):
        self.path = path

    def write(self, s: str) -> int:
        text = _ANSI.sub("", s).replace("\r", "\n")
        lines = [ln.rstrip() for ln in text.split("\n") if ln.strip()]
        if lines:
            with open(self.path, "a", encoding="utf-8") as f:
                f.write("\n".join(lines) + "\n")
        return len(s)

    def flush(self) -> None:
        pass


def announce(line: str) -> None:
    """Write one progress line: to the progress file during ``vexcite run``, else nowhere."""
    path = _progress_file()
    if path:
        _LineSink(path).write(line + "\n")


def bar(iterable: Iterable | None = None, total: int | None = None, desc: str = "", unit: str = "it",
        initial: int = 0, **kwargs):
    """A tqdm progress bar (a drop-in for ``tqdm(...)``).

    Parameters
    ----------
    iterable : iterable, optional
        What to iterate over (as tqdm's first argument).
    total : int, optional
        Number of expected items (default: ``len(iterable)`` where defined).
    desc : str
        What is counted (shown before the bar).
    unit : str
        The unit of work: "epoch", "step", "building", ...
    initial : int
        Items already done (a resumed run).
    **kwargs
        Passed to tqdm.

    Returns
    -------
    tqdm.tqdm
        In a notebook kernel run by ``vexcite run`` the bar writes plain lines to the progress
        file (at most one every 5 s); otherwise it is tqdm's notebook-aware bar where ipywidgets is
        installed, else the plain text bar on stderr.
    """
    path = _progress_file()
    if path:
        from tqdm.std import tqdm

        kwargs.setdefault("mininterval", 5.0)
        return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, file=_LineSink(path),
                    ncols=100, ascii=True, **kwargs)
    try:
        import ipywidgets  # noqa: F401  (tqdm.auto needs it in a notebook, else warns)
        from tqdm.auto import tqdm
    except ImportError:
        from tqdm.std import tqdm
    return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, **kwargs)


@contextlib.contextmanager
def stage(name: str) -> Iterator[None]:
    """Announce a named stage of a chapter and its wall time on the progress file.

    Parameters
    ----------
    name : str
        What the stage does, e.g. "train the 12 generalized models".

    Notes
    -----
    Where ``VEXCITE_STAGE_LOG`` names a file, each stage appends one JSON line to it: chapter,
    stage, seconds, status, date and (where ``VEXCITE_RUN_ID`` is set) the run it belongs to. The
    status is "done", "failed" (an exception) or "interrupted" (a keyboard interrupt, as when a long
    run is stopped to go on later from its artifacts); the time of every piece counts.
    """
    announce(f">> {name}")
    t0 = time.perf_counter()
    status = "failed"
    try:
        yield
        status = "done"
    except KeyboardInterrupt:  # a run stopped to go on later (in pieces): its time still counts
        status = "interrupted"
        raise
    finally:
        seconds = time.perf_counter() - t0
        announce(f"<< {name}: {status} in {seconds:.1f} s")
        log = os.environ.get(STAGE_LOG_ENV)
        if log:
            entry = {"chapter": os.environ.get(CHAPTER_ENV, ""), "stage": name, "seconds": round(seconds, 3),
                     "status": status, "date": time.strftime("%Y-%m-%dT%H:%M:%S")}
            if os.environ.get(RUN_ID_ENV):
                entry["run_id"] = os.environ[RUN_ID_ENV]
            with open(log, "a", encoding="utf-8") as f:
                f.write(json.dumps(entry) + "\n")
