"""Recorded runs: the tables of a profile too long for the default book, kept in the repository.

A bundle ``data/recorded/<profile>/`` holds the CSV tables the chapters show and ``manifest.json``:
the commit, date, the profile's key and settings, the machine (CPU, cores, torch threads, GPU),
library versions and the wall time of every stage, summed over the pieces the run was made in.
``vexcite record --profile P`` writes it from the artifact store after running the chapters.

A chapter shows a bundle of another profile beside its live numbers (:func:`recorded_tables`),
labelled with its manifest (:meth:`RecordedBundle.label`), never mixed into the live tables. When the
profile's settings have changed since the bundle was recorded, the bundle is *stale*: its key no
longer matches, and :attr:`RecordedBundle.stale_reason` names the settings that differ.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from vexcite.experiment.profiles import PROFILES, Profile, get_profile
from vexcite.experiment.store import artifact_key, repo_root
from vexcite.experiment.timing import git_commit, machine_facts, now
from vexcite.io import atomic_write

__all__ = ["RECORDED_DIR", "RECORDED_TABLES", "OPTIONAL_TABLES", "RecordedBundle", "write_bundle", "load_bundle",
           "read_bundle_folder", "recorded_tables"]

#: where bundles live, below the repository root
RECORDED_DIR = Path("data") / "recorded"
#: the tables of each chapter a bundle keeps (names of ``<artifacts>/<profile>/<name>.csv``)
RECORDED_TABLES: dict[str, tuple[str, ...]] = {
    "03_pretraining": ("ch03_training_summary", "ch03_training_per_seed", "ch03_response_test"),
    "05_zero_shot_mpc": ("table3_generalized_models", "ch05_per_target"),
    "07_benchmarks": ("table4_benchmarks", "ch07_improvements", "ch07_per_target"),
    "10_beyond_the_paper": ("ch10_levers", "ch10_per_target", "ch10_data_scale"),
}
#: tables only some profiles compute: name -> whether a profile computes it
OPTIONAL_TABLES = {"ch10_data_scale": lambda p: p.data_scale is not None}


@dataclass(frozen=True)
class RecordedBundle:
    """A recorded run as read from ``data/recorded/<profile>/``."""

    #: the profile the run was made with
    profile: str
    #: the bundle's folder
    folder: Path
    #: its manifest (see :func:`write_bundle`)
    manifest: dict
    #: why the bundle no longer matches the profile's settings (None: it matches)
    stale_reason: str | None = None
    #: table name -> table
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)

    @property
    def stale(self) -> bool:
        """Whether the profile's settings changed since the run."""
        return self.stale_reason is not None

    def label(self) -> str:
        """One line naming the run: profile, commit, date, machine, wall time (and staleness)."""
        m = self.manifest
        mach = m.get("machine", {})
        hours = sum(s["seconds"] for s in m.get("stages", [])) / 3600.0
        gpu = f", GPU {mach['gpu']}" if mach.get("gpu") else ""
        text = (f"recorded run of profile `{self.profile}` (commit {m.get('commit', '?')[:10]}, "
                f"{m.get('date', '?')[:10]}, {mach.get('cpu', '?')}, {mach.get('cores', '?')} cores{gpu}; "
                f"{hours:.1f} h of stages)")
        commits = sorted({pc["commit"][:10] for pc in m.get("pieces", [])} - {m.get("commit", "?")[:10]})
        if commits:
            text += f"; earlier pieces ran at commit{'s' if len(commits) > 1 else ''} {', '.join(commits)}"
        records = m.get("table_records", {})
        by_commit: dict[str, list[str]] = {}
        for name, rec in sorted(records.items()):
            by_commit.setdefault(f"{rec.get('commit', '?')[:10]} ({rec.get('date', '?')[:10]})", []).append(name)
        if len(by_commit) > 1:  # recorded a few chapters at a time
            text += "; tables recorded in parts: " + "; ".join(f"{', '.join(v)} at {k}" for k, v in by_commit.items())
        if self.stale:
            text += f" — **stale**: {self.stale_reason}"
        return text


def write_bundle(profile: str | Profile, tables: dict[str, pd.DataFrame], stages: list[dict],
                 pieces: list[dict] | None = None, root: Path | None = None) -> Path:
    """Write the bundle of ``profile``: every table as ``<name>.csv`` and ``manifest.json``.

    A bundle can be recorded a few chapters at a time: the tables an earlier recording of the same
    settings left in the folder are kept and listed (``table_records`` names the commit and date of
    each table); those of a recording of other settings are removed.

    Parameters
    ----------
    profile : str or Profile
        The profile the tables were computed with.
    tables : dict
        Table name -> DataFrame.
    stages : list of dict
        Wall time per stage (:func:`vexcite.experiment.timing.stage_seconds`).
    pieces : list of dict, optional
        The runs (pieces) that computed them (:func:`vexcite.experiment.timing.run_pieces`).
    root : path, optional
        The repository root (default: this checkout).

    Returns
    -------
    Path
        The bundle's folder.
    """
    p = get_profile(profile)
    folder = Path(root or repo_root()) / RECORDED_DIR / p.name
    folder.mkdir(parents=True, exist_ok=True)
    key = artifact_key(p.settings())
    commit, date = git_commit(), now()
    written = {name: {"commit": commit, "date": date} for name in tables}
    earlier = _earlier_tables(folder, key, keep_out=set(tables))
    for name, df in tables.items():
        atomic_write(folder / f"{name}.csv", lambda tmp, df=df: df.to_csv(tmp, index=False))
    manifest = {"profile": p.name, "profile_key": key,
                "profile_settings": json.loads(json.dumps(p.settings(), default=str)),
                "commit": commit, "date": date, "machine": machine_facts(), "stages": stages,
                "pieces": list(pieces or []), "tables": sorted(set(tables) | set(earlier)),
                "table_records": dict(sorted({**earlier, **written}.items()))}
    atomic_write(folder / "manifest.json", lambda tmp: Path(tmp).write_text(json.dumps(manifest, indent=1)))
    return folder


def _earlier_tables(folder: Path, key: str, keep_out: set[str]) -> dict[str, dict]:
    """The tables an earlier recording of the same settings left in ``folder`` (name -> its commit
    and date), other than ``keep_out``; a recording of other settings is removed (its tables would
    mix two runs)."""
    mf = folder / "manifest.json"
    if not mf.is_file():
        return {}
    old = json.loads(mf.read_text())
    names = [n for n in old.get("tables", []) if n not in keep_out and (folder / f"{n}.csv").is_file()]
    if old.get("profile_key") != key:
        for n in names:
            (folder / f"{n}.csv").unlink()
        return {}
    records = old.get("table_records", {})
    return {n: records.get(n, {"commit": old.get("commit", "?"), "date": old.get("date", "?")}) for n in names}


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}")
    return out


def load_bundle(profile: str | Profile, root: Path | None = None) -> RecordedBundle | None:
    """The recorded bundle of ``profile`` (None where there is none), checked against the profile's
    current settings."""
    p = get_profile(profile)
    folder = Path(root or repo_root()) / RECORDED_DIR / p.name
    read = read_bundle_folder(folder)
    if read is None:
        return None
    manifest, tables = read
    stale = None
    if manifest.get("profile_key") != artifact_key(p.settings()):
        now = json.loads(json.dumps(p.settings(), default=str))
        diff = _differences(manifest.get("profile_settings", {}), now)
        stale = ("the profile's settings changed since the run: " + ", ".join(diff[:6])
                 + (f" and {len(diff) - 6} more" if len(diff) > 6 else "")) if diff else \
            "the profile's key changed since the run (a new physics revision or key rule)"
    return RecordedBundle(p.name, folder, manifest, stale, tables)


def read_bundle_folder(folder: Path) -> tuple[dict, dict[str, pd.DataFrame]] | None:
    """``(manifest, {name: table})`` of a bundle folder (``manifest.json`` and the CSV tables it
    lists that are there), or None where the folder has no manifest."""
    folder = Path(folder)
    if not (folder / "manifest.json").is_file():
        return None
    manifest = json.loads((folder / "manifest.json").read_text())
    names = [n for n in manifest.get("tables", []) if (folder / f"{n}.csv").is_file()]
    return manifest, {n: pd.read_csv(folder / f"{n}.csv") for n in names}


def recorded_tables(live: str | Profile, name: str, root: Path | None = None,
                    order: tuple[str, ...] | None = None) -> list[tuple[RecordedBundle, pd.DataFrame]]:
    """The table ``name`` of every recorded bundle of a profile larger than ``live``, with its
    bundle, to be shown beside the live table.

    Profiles are ordered from small to large as ``order`` lists them (default: the order of
    :data:`~vexcite.experiment.profiles.PROFILES`, smoke < quick < paper-mlp < paper); a profile
    outside the order (a user's own) sees the bundles of every listed profile.
    """
    live_name = get_profile(live).name
    order = tuple(PROFILES) if order is None else tuple(order)
    larger = order[order.index(live_name) + 1:] if live_name in order else order
    out = []
    for prof in larger:
        b = load_bundle(prof, root)
        if b is not None and name in b.tables:
            out.append((b, b.tables[name]))
    return out
