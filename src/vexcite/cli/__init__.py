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

The command line lives in a few modules by job: :mod:`~vexcite.cli.chapters` (the chapters of
``_toc.yml`` and their sources), :mod:`~vexcite.cli.runner` (running them with papermill, the
progress relay and the time estimates), :mod:`~vexcite.cli.book` (rendering the book, MathJax) and
:mod:`~vexcite.cli.commands` (the argument parser, one handler per command, ``record``).
"""

from vexcite.cli.book import build_book, ensure_mathjax
from vexcite.cli.chapters import NothingSelected, chapter_notebook, chapter_sources
from vexcite.cli.commands import main, record
from vexcite.cli.runner import run_notebooks, timings

__all__ = ["main", "run_notebooks", "build_book", "record", "timings", "chapter_sources", "chapter_notebook",
           "ensure_mathjax", "NothingSelected"]
