"""The ``vexcite`` commands: the argument parser and one handler per command."""

from __future__ import annotations

import argparse
from pathlib import Path

from vexcite.cli.book import build_book
from vexcite.cli.chapters import NothingSelected
from vexcite.cli.runner import run_notebooks, timings

__all__ = ["main", "record", "parser"]


def record(profile, build_dir: Path | None = None, chapters: list[str] | None = None,
           executor=None) -> Path:
    """Run the chapters whose tables a bundle keeps and write ``data/recorded/<profile>/``.

    The chapters' stages resume from the artifact store (set ``VEXCITE_ARTIFACTS`` to a folder
    outside the checkout for a run made in pieces); the manifest's stage times are summed over
    every piece logged there. ``executor``: as for :func:`run_notebooks`. Returns the bundle's folder.
    """
    import pandas as pd

    from vexcite.experiment import artifact_dir, get_profile
    from vexcite.experiment.runs.recorded import recorded_chapters, write_bundle
    from vexcite.experiment.runs.timing import run_pieces, stage_seconds

    p = get_profile(profile)
    kept = recorded_chapters()
    chosen = [c for c in kept if not chapters or any(o in c for o in chapters)]
    if not chosen:
        raise NothingSelected(f"chapters {chapters!r} name none of the recorded chapters {list(kept)}")
    run_notebooks(p, build_dir, only=chosen, executor=executor)
    tables = {}
    for chapter in chosen:
        for table in kept[chapter]:
            f = artifact_dir(p) / f"{table.name}.csv"
            if not f.is_file() and not table.computed_for(p):
                continue  # a study this profile does not run
            if not f.is_file():
                raise RuntimeError(f"chapter {chapter} ran but wrote no table {f}")
            tables[table.name] = pd.read_csv(f)
    folder = write_bundle(p, tables, stage_seconds(p), run_pieces(p))
    print(f"[vexcite] recorded {len(tables)} tables of profile {p.name} in {folder}", flush=True)
    return folder


#: the commands and their one-line help
COMMANDS = {
    "run": "execute the chapter notebooks with papermill",
    "book": "execute the notebooks and render the Jupyter Book",
    "record": "run the chapters with recorded tables and write data/recorded/<profile>/",
    "evidence": "measure the profile's reductions against the unreduced stages and write data/evidence/<profile>/",
    "machine-check": "compute this machine's costs of the profile's MLP MPCs and baselines and write "
                     "data/machines/<profile>/ (the spread between CPUs)",
    "timings": "print the last build's chapter times; --save keeps them as reference times",
}


def parser() -> argparse.ArgumentParser:
    """The ``vexcite`` argument parser: one sub-command per entry of :data:`COMMANDS`."""
    ap = argparse.ArgumentParser(prog="vexcite", description="Run the notebooks of a profile with papermill, "
                                                             "build the book, record runs.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, hlp in COMMANDS.items():
        s = sub.add_parser(name, help=hlp)
        s.add_argument("--profile", default="quick",
                       help="smoke, quick (default), paper-mlp, paper-mlp-typical (the typical-year files) or paper")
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
            s.add_argument("--cells", nargs="+", default=None, metavar="TRAINED:RUN",
                           help="with --across-weathers: record only these cells, each the profile the models were "
                                "trained on and the one they run on (e.g. paper-mlp:paper-mlp-typical), beside the "
                                "cells recorded before")
            s.add_argument("--models", nargs="*", default=None, metavar="NAME",
                           help="train these of chapter 10's levers' models (none named: every zero-shot lever) and "
                                "keep their files in the bundle, for the pieces recorded after; the chapters are not run")
            s.add_argument("--seeds", nargs="+", type=int, default=None, metavar="SEED",
                           help="with --models: train only these seeds of the levers (one shorter piece)")
            s.add_argument("--levers", nargs="+", default=None, metavar="NAME",
                           help="record only these of chapter 10's configurations (lever names as in its table, "
                                "or the control row's), beside those recorded before; the chapters are not run")
        elif name == "evidence":
            s.add_argument("--only", nargs="+", default=None, metavar="TABLE",
                           help="record only these evidence tables (mlp_iterations, reference_targets, "
                                "weather_revision), beside those recorded before for the same settings")
        elif name == "timings":
            s.add_argument("--save", action="store_true",
                           help="write data/timings/<profile>.json (needs a complete build from an empty store)")
        else:
            s.add_argument("--no-execute", action="store_true", help="reuse executed notebooks")
    return ap


class UsageError(ValueError):
    """A command line that cannot do what it asks (reported by argparse with exit status 2)."""


def _executor(a):
    """The executor the options ask for (None: sequential)."""
    if getattr(a, "levers", None) is not None and a.executor == "ray":
        raise UsageError("--levers computes in this process: leave out --executor ray")
    if getattr(a, "executor", "sequential") == "ray":
        from vexcite.experiment.runs.executors import RayExecutor

        import torch

        # a local cluster's tasks run with this process's torch threads, so that the build reproduces a
        # sequential one of this machine bit for bit (torch's CPU kernels round by thread count)
        return RayExecutor(address=a.address, torch_threads=None if a.address else torch.get_num_threads())
    if getattr(a, "address", None) is not None:
        raise UsageError("--address names a Ray cluster: use it with --executor ray")
    return None


def run_command(a, executor) -> None:
    """``vexcite run``."""
    run_notebooks(a.profile, a.build_dir, a.only, executor=executor)


def book_command(a, executor) -> None:
    """``vexcite book``."""
    build_book(a.profile, a.build_dir, execute=not a.no_execute, executor=executor)


def record_command(a, executor) -> None:
    """``vexcite record``: the chapters, or one part of chapter 10 (--levers, --data-scale), or the
    table across weathers (--across-weathers)."""
    from vexcite.experiment import get_profile
    from vexcite.experiment.runs.record_parts import (record_across_weathers, record_data_scale, record_levers,
                                                      record_models)

    if a.cells is not None and a.across_weathers is None:
        raise UsageError("--cells names cells of the table across weathers: use it with --across-weathers")
    if a.seeds is not None and a.models is None:
        raise UsageError("--seeds chooses seeds of the models to record: use it with --models")
    own = {"--across-weathers": a.across_weathers is not None, "--models": a.models is not None}
    if sum(own.values()) > 1 or (any(own.values()) and (a.chapters or a.data_scale is not None or a.levers is not None
                                                        or a.executor == "ray")):
        raise UsageError(f"{' and '.join(k for k, v in own.items() if v) or '--models'} is a recording of its own: "
                         "leave out --chapters, --data-scale, --levers, --executor ray and the other")
    if a.models is not None:
        record_models(a.profile, a.models or None, seeds=a.seeds)
    elif a.across_weathers is not None:
        get_profile(a.across_weathers).settings()
        record_across_weathers(a.profile, a.across_weathers, cells=_cells(a.cells))
    elif a.data_scale is not None or a.levers is not None:
        if a.chapters:
            raise UsageError("--data-scale and --levers record a part of chapter 10 only: leave out --chapters")
        if a.data_scale is not None and a.levers is not None:
            raise UsageError("--data-scale and --levers are two recordings: run them one after the other")
        if a.levers is not None:
            record_levers(a.profile, a.levers)
        else:
            record_data_scale(a.profile, a.data_scale, executor=executor)
    else:
        record(a.profile, a.build_dir, a.chapters, executor=executor)


def _cells(values):
    """``--cells TRAINED:RUN ...`` as (trained, run) pairs (None where not given)."""
    if values is None:
        return None
    out = []
    for v in values:
        parts = v.split(":")
        if len(parts) != 2 or not all(parts):
            raise UsageError(f"--cells: each cell is TRAINED:RUN (two profile names), got {v!r}")
        out.append(tuple(parts))
    return out


def evidence_command(a, executor) -> None:
    """``vexcite evidence``."""
    from vexcite.experiment.runs.evidence import record_evidence

    folder = record_evidence(a.profile, only=None if a.only is None else tuple(a.only))
    print(f"[vexcite] evidence of profile {a.profile.name}'s reductions in {folder}", flush=True)


def machine_check_command(a, executor) -> None:
    """``vexcite machine-check``."""
    from vexcite.experiment.runs.machines import record_machine

    path = record_machine(a.profile)
    print(f"[vexcite] this machine's record of profile {a.profile.name} in {path}", flush=True)


def timings_command(a, executor) -> None:
    """``vexcite timings``."""
    timings(a.profile, a.save)


#: command -> handler(arguments, executor)
HANDLERS = {"run": run_command, "book": book_command, "record": record_command, "evidence": evidence_command,
            "machine-check": machine_check_command, "timings": timings_command}


def main(argv: list[str] | None = None) -> int:
    """The ``vexcite`` command: parse ``argv``, check the profile (and its weather files), run the
    command. A command line that cannot do what it asks exits with status 2 and a message."""
    from vexcite.experiment import get_profile

    ap = parser()
    a = ap.parse_args(argv)
    try:
        # the profile itself, with the weather folder of --weather-dir, goes to every command (the notebooks
        # get the folder as a parameter): no environment variable carries it
        a.profile = get_profile(a.profile, weather_dir=a.weather_dir)
        a.profile.settings()  # every city's file is there; a typical-year profile has its folder
        executor = _executor(a)
    except (ValueError, TypeError, FileNotFoundError) as e:
        ap.error(str(e))
    # what the commands refuse before they compute anything; errors of a computation propagate
    refused = (UsageError, NothingSelected) + ((ValueError,) if a.cmd in ("record", "evidence", "timings") else ())
    try:
        HANDLERS[a.cmd](a, executor)
    except refused as e:
        ap.error(str(e))
    return 0
