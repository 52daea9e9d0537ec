"""How long a build takes: the stage log of a profile, the machine it ran on, and estimates.

Every ``vexcite run`` (so ``make book`` and ``vexcite record`` too) appends JSON lines to
``<artifacts>/<profile>/stage_log.jsonl`` (:data:`STAGE_LOG`):

- ``{"run": {...}}`` when it starts (:func:`log_run`): commit, date, the machine (CPU model, cores,
  torch threads, GPU, library versions) and whether the artifact store was empty (a fresh build);
- ``{"chapter": ..., "stage": ..., "seconds": ..., "status": ...}`` per named stage a chapter runs
  (:func:`vexcite.progress.stage`, written by the chapter's kernel);
- ``{"chapter": ..., "chapter_seconds": ..., "status": ...}`` when a chapter ends (:func:`log_chapter`).

A run stopped part-way (``status`` "interrupted" or "failed") and resumed later from its artifacts is
a run *in pieces*: :func:`stage_seconds` sums a stage's time over them, :func:`latest_build` keeps the
last time each chapter ran, with its stages, and :func:`estimate` predicts the time of the chapters
still to run from it.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import uuid
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from vexcite.experiment.profiles import Profile
from vexcite.experiment.store import artifact_dir, repo_root

__all__ = ["STAGE_LOG", "machine_facts", "git_commit", "log_run", "log_chapter", "run_pieces", "stage_seconds",
           "BuildTimes", "latest_build", "estimate", "calibrate", "TIMINGS_DIR", "save_reference_times",
           "reference_times", "ReferenceTimes"]

#: committed chapter times of a fresh build per profile, below the repository root
TIMINGS_DIR = Path("data") / "timings"

#: the stage log every ``vexcite run`` appends to, in the profile's artifact folder
STAGE_LOG = "stage_log.jsonl"


def machine_facts() -> dict:
    """The machine a run is made on: CPU model, cores, torch threads, GPU (if any), library versions."""
    import numpy
    import torch

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {"cpu": cpu or "unknown", "cores": os.cpu_count(), "torch_threads": torch.get_num_threads(),
            "gpu": gpu, "python": platform.python_version(),
            "versions": {"numpy": numpy.__version__, "pandas": pd.__version__, "torch": torch.__version__}}


def git_commit() -> str:
    """The checkout's commit (``-dirty`` where tracked files differ from it; "unknown" outside git)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_root(), capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo_root(),
                               capture_output=True, text=True).stdout.strip()
        return out + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _append(profile: str | Profile, entry: dict) -> dict:
    with open(artifact_dir(profile) / STAGE_LOG, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry) + "\n")
    return entry


def log_run(profile: str | Profile, work_first: bool = False) -> dict:
    """Log the start of a run (one piece of a run made in pieces): its ``id`` (for the stage and
    chapter lines, through :data:`vexcite.progress.RUN_ID_ENV`), commit, date, machine, whether
    the artifact store held nothing of the profile yet (``fresh``) and, where ``work_first``, that an
    executor ran the expensive work before the chapters (their times are then not their cost);
    returns the entry."""
    d = artifact_dir(profile)
    fresh = not any(f.name != STAGE_LOG for f in d.iterdir())
    date = now()
    run = {"id": f"{date}-{uuid.uuid4().hex[:8]}", "commit": git_commit(), "date": date, "machine": machine_facts(),
           "fresh": fresh}
    return _append(profile, {"run": {**run, "work_first": True} if work_first else run})


def log_chapter(profile: str | Profile, chapter: str, seconds: float, status: str, run_id: str | None = None) -> dict:
    """Log the end of a chapter: its wall time [s], status ("done", "failed" or "interrupted") and
    the run it belongs to (the ``id`` of :func:`log_run`'s entry)."""
    if status not in ("done", "failed", "interrupted"):
        raise ValueError(f"status must be 'done', 'failed' or 'interrupted', got {status!r}")
    entry = {"chapter": chapter, "chapter_seconds": round(float(seconds), 3), "status": status, "date": now()}
    if run_id is not None:
        entry["run_id"] = run_id
    return _append(profile, entry)


def _entries(profile: str | Profile) -> list[dict]:
    log = artifact_dir(profile) / STAGE_LOG
    out = []
    if log.is_file():
        for line in log.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:  # a line cut by a killed run
                continue
    return out


def run_pieces(profile: str | Profile) -> list[dict]:
    """The runs logged for ``profile``, oldest first: commit, date, machine, fresh."""
    return [e["run"] for e in _entries(profile) if "run" in e]


def stage_seconds(profile: str | Profile) -> list[dict]:
    """Wall time per (chapter, stage), summed over every run (piece) that logged it:
    ``[{"chapter", "stage", "seconds", "pieces"}]``."""
    rows: dict[tuple[str, str], dict] = {}
    for e in _entries(profile):
        if "stage" in e:
            r = rows.setdefault((e["chapter"], e["stage"]), {"chapter": e["chapter"], "stage": e["stage"],
                                                             "seconds": 0.0, "pieces": 0})
            r["seconds"] += float(e["seconds"])
            r["pieces"] += 1
    return list(rows.values())


@dataclass(frozen=True)
class BuildTimes:
    """The last time each chapter of a profile ran (:func:`latest_build`)."""

    #: per chapter: chapter, seconds, status, date, and its run's id, commit, cpu, cores, torch_threads, fresh
    chapters: pd.DataFrame
    #: per chapter and stage of those chapter runs: chapter, stage, seconds, status
    stages: pd.DataFrame
    #: chapter -> wall time [s] of its last run that finished ("done") and computed what it shows
    #: (a run whose work items ran first, e.g. on Ray, only read the store: not counted)
    done: dict

    def seconds(self) -> dict[str, float]:
        """Chapter -> wall time [s] of its last finished run."""
        return dict(self.done)


def latest_build(profile: str | Profile) -> BuildTimes:
    """Per chapter, its latest logged run (done or not) with the stages logged during it and the
    machine of the run it belonged to (matched by run id; lines of logs without ids belong to the
    run logged last before them). The estimates' times (``done``, :meth:`BuildTimes.seconds`) leave
    out the chapters of runs whose work items ran first: those chapters only read the store."""
    runs: dict[str, dict] = {}
    current = ""
    pending: dict[tuple[str, str], list[dict]] = {}
    chapters: dict[str, dict] = {}
    stages: dict[str, list[dict]] = {}
    done: dict[str, float] = {}
    for i, e in enumerate(_entries(profile)):
        if isinstance(e.get("run"), dict):
            current = e["run"].get("id") or f"line {i}"
            runs[current] = e["run"]
        elif "stage" in e:
            pending.setdefault((e.get("run_id", current), e["chapter"]), []).append(
                {"chapter": e["chapter"], "stage": e["stage"], "seconds": float(e["seconds"]), "status": e["status"]})
        elif "chapter_seconds" in e:
            c, rid = e["chapter"], e.get("run_id", current)
            run = runs.get(rid, {})
            m = run.get("machine", {})
            chapters[c] = {"chapter": c, "seconds": float(e["chapter_seconds"]), "status": e["status"],
                           "date": e["date"], "run_id": rid, "commit": run.get("commit", "unknown"),
                           "cpu": m.get("cpu"), "cores": m.get("cores"), "torch_threads": m.get("torch_threads"),
                           "fresh": run.get("fresh")}
            stages[c] = pending.pop((rid, c), [])
            if e["status"] == "done" and not run.get("work_first"):
                done[c] = float(e["chapter_seconds"])
    cols = ["chapter", "seconds", "status", "date", "run_id", "commit", "cpu", "cores", "torch_threads", "fresh"]
    ch = pd.DataFrame([chapters[c] for c in sorted(chapters)], columns=cols)
    st = pd.DataFrame([s for c in sorted(stages) for s in stages[c]], columns=["chapter", "stage", "seconds", "status"])
    return BuildTimes(ch, st, done)


def estimate(chapters: list[str], last: dict[str, float]) -> tuple[float, list[str]]:
    """Predicted wall time [s] of ``chapters`` from ``last`` (chapter -> seconds of its last run),
    and the chapters it has no time for (they count as 0)."""
    unknown = [c for c in chapters if c not in last]
    return float(sum(last.get(c, 0.0) for c in chapters)), unknown


def calibrate(repeats: int = 3) -> dict[str, float]:
    """Seconds [s] of a fixed workload shaped like the book's two hot paths, best of ``repeats``:
    ``train``, one epoch of 12 stacked paper-size MLPs over 20 batches of 64 synthetic windows, and
    ``mpc``, 100 gradient-MPC iterations of those 12 MLPs for 32 buildings (384 rows); ``total`` is
    their sum. About 2 s on 2 cores; the ratio of two machines' totals scales a build's times."""
    import time

    import numpy as np
    import torch

    from vexcite.datasets import LOOKBACK_FEATURES
    from vexcite.windows import WindowDataset
    from vexcite.models import PAPER_SETTINGS, build_model, stack_models
    from vexcite.mpc import GradientMPC, GradientSettings
    from vexcite.training import TrainSettings, train_stacked

    rng = np.random.default_rng(0)
    n, series = 1500, 4
    df = pd.DataFrame({"id": np.repeat(np.arange(series), n), "winter": "A",
                       "time": np.tile(pd.date_range("2025-01-01", periods=n, freq="15min"), series),
                       "T": 20 + rng.normal(0, 1, n * series),
                       "T_out": rng.normal(0, 5, n * series), "Q_dir": np.abs(rng.normal(50, 50, n * series)),
                       "Q_dif": np.abs(rng.normal(30, 20, n * series)), "u": rng.uniform(0, 1, n * series)})
    norm = {f: (float(df[f].mean()), float(df[f].std())) for f in LOOKBACK_FEATURES}
    df.attrs["normalization"] = norm
    settings, batch, lr = PAPER_SETTINGS["mlp"]
    train_ds = WindowDataset(df, "A", n_windows=20 * batch)
    val_ds = WindowDataset(df, "A", n_windows=batch)
    members = [(train_ds, val_ds, TrainSettings(batch_size=batch, lr=lr, epochs=1, seed=s, device="cpu"))
               for s in range(12)]
    models = []
    for s in range(12):
        torch.manual_seed(s)
        models.append(build_model(settings, norm))
    w = val_ds[0]
    lb = np.repeat(w["lookback"].numpy()[None], 384, axis=0)
    fw = np.repeat(w["future_weather"].numpy()[None], 384, axis=0)
    mpc = GradientMPC(stack_models(models), settings=GradientSettings(iterations=100), device="cpu")
    best = {"train": np.inf, "mpc": np.inf}
    for _ in range(repeats):
        t = time.perf_counter()
        train_stacked(settings, members, progress=False)
        best["train"] = min(best["train"], time.perf_counter() - t)
        t = time.perf_counter()
        mpc.reset()
        mpc.plan(lb, fw, np.full(48, 20.0), np.full(48, 23.0), np.full(384, 0.5))
        best["mpc"] = min(best["mpc"], time.perf_counter() - t)
    return {**best, "total": best["train"] + best["mpc"]}


@dataclass(frozen=True)
class ReferenceTimes:
    """A fresh build's chapter times on a named machine, with that machine's :func:`calibrate`."""

    profile: str
    #: chapter -> wall time [s]
    chapters: dict
    #: :func:`calibrate` on the machine of the build
    calibration: dict
    #: the build's machine (:func:`machine_facts`), commit and date
    machine: dict
    commit: str
    date: str

    def scaled(self, calibration: dict) -> dict[str, float]:
        """The chapter times scaled to a machine whose :func:`calibrate` gave ``calibration``."""
        ratio = float(calibration["total"]) / float(self.calibration["total"])
        return {c: t * ratio for c, t in self.chapters.items()}


def save_reference_times(profile: str | Profile, chapters: list[str], root: Path | None = None) -> Path:
    """Write ``data/timings/<profile>.json`` from the profile's last build, which must have run every
    one of ``chapters`` to the end in one run that started from an empty store, and this machine's
    :func:`calibrate`. Raises ValueError naming what is missing otherwise."""
    from vexcite.experiment.profiles import get_profile
    from vexcite.io import atomic_write

    p = get_profile(profile)
    bt = latest_build(p)
    ch = bt.chapters.set_index("chapter")
    missing = [c for c in chapters if c not in ch.index or ch.loc[c, "status"] != "done"]
    if missing:
        raise ValueError(f"the last build of profile {p.name!r} did not finish chapters {missing}")
    fresh = ch.fresh.eq(True)
    not_fresh = [c for c in chapters if not fresh[c]]
    if not_fresh:
        raise ValueError(f"chapters {not_fresh} of profile {p.name!r} last ran with results already in the store; "
                         "reference times need a build from an empty store (a new VEXCITE_ARTIFACTS folder)")
    run_ids = sorted({ch.loc[c, "run_id"] for c in chapters})
    if len(run_ids) > 1:
        raise ValueError(f"the chapters of profile {p.name!r} last ran in {len(run_ids)} runs; reference times need "
                         "one build of all of them")
    run = next((r for r in run_pieces(p) if r.get("id") == run_ids[0]), {})
    if run.get("work_first"):
        raise ValueError(f"the last build of profile {p.name!r} ran its work items first (an executor such as "
                         "--executor ray): its chapter times are not what the chapters cost; reference times need a "
                         "build without an executor")
    here = machine_facts()
    row = ch.loc[chapters[0]]
    if any(row[k] != here[k] for k in ("cpu", "cores", "torch_threads")):
        raise ValueError(f"the build ran on {row['cpu']} ({row['cores']} cores, {row['torch_threads']} torch threads), "
                         f"this is {here['cpu']} ({here['cores']} cores, {here['torch_threads']} torch threads): "
                         "calibrate on the build's machine")
    build_machine = run.get("machine", here)
    doc = {"profile": p.name, "chapters": {c: float(ch.loc[c, "seconds"]) for c in chapters},
           "calibration": calibrate(), "machine": build_machine, "commit": str(ch.loc[chapters[0], "commit"]),
           "date": max(ch.loc[c, "date"] for c in chapters)[:10]}
    path = Path(root or repo_root()) / TIMINGS_DIR / f"{p.name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(doc, indent=1)))
    return path


def reference_times(profile: str | Profile, root: Path | None = None) -> ReferenceTimes | None:
    """The committed reference times of ``profile`` (None where there are none)."""
    from vexcite.experiment.profiles import get_profile

    path = Path(root or repo_root()) / TIMINGS_DIR / f"{get_profile(profile).name}.json"
    if not path.is_file():
        return None
    return ReferenceTimes(**json.loads(path.read_text()))
