"""Recorded runs: the tables of a profile too long for the default book, kept in the repository.

A bundle ``data/recorded/<profile>/`` holds the CSV tables the chapters show and ``manifest.json``:
the commit, date, the profile's key and settings, the machine (CPU, cores, torch threads, GPU),
library versions and the wall time of every stage, summed over the pieces the run was made in.
``vexcite record --profile P`` writes it from the artifact store after running the chapters.

A chapter shows a bundle of another profile beside its live numbers (:func:`recorded_tables`),
labelled with its manifest (:meth:`RecordedBundle.label`), never mixed into the live tables. When the
profile's settings have changed since the bundle was recorded, the bundle is *stale*: its key no
longer matches, and :attr:`RecordedBundle.stale_reason` names the settings that differ.

A bundle can grow in pieces, each recorded on whatever machine ran it: a few chapters at a time
(the tables of an earlier recording of the same settings are kept), and a table of
:func:`table_part` a part at a time (chapter 10's data-scale study one stride at a time, its levers
one configuration at a time: the rows of the parts recorded earlier are kept). The manifest keeps the stage times and pieces of every
recording, and names the commit and date of every table and part. A bundle can also keep the model
files a later piece needs (:mod:`vexcite.experiment.runs.recorded_models`;
:func:`restore_recorded_models` puts them into the store).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pandas as pd

from vexcite.experiment.declarations import RecordedTable, TablePart
from vexcite.experiment.profiles import PROFILES, Profile, WeatherFilesMissing, get_profile
from vexcite.experiment.stages import declared_chapters
from vexcite.experiment.store import artifact_dir, artifact_key, repo_root
from vexcite.experiment.runs.recorded_models import MODELS_FOLDER, copy_models, restore_models
from vexcite.experiment.runs.timing import git_commit, machine_facts, now
from vexcite.experiment.weather_files import weather_file_hashes
from vexcite.io import atomic_write

__all__ = ["RECORDED_DIR", "recorded_chapters", "recorded_table", "table_part", "RecordedBundle",
           "write_bundle", "load_bundle", "read_bundle_folder", "recorded_tables", "restore_recorded_models"]

#: where bundles live, below the repository root
RECORDED_DIR = Path("data") / "recorded"


def recorded_chapters() -> dict[str, tuple[RecordedTable, ...]]:
    """The tables a bundle keeps, per chapter (as the chapters' stage modules declare them:
    :class:`~vexcite.experiment.declarations.Chapter`), in chapter order; chapters that keep none
    are left out."""
    return {c.name: c.tables for c in declared_chapters() if c.tables}


def recorded_table(name: str) -> RecordedTable | None:
    """The declaration of the recorded table ``name`` (None: no chapter keeps a table of that name)."""
    return next((t for tables in recorded_chapters().values() for t in tables if t.name == name), None)


def table_part(name: str) -> TablePart | None:
    """How table ``name`` is recorded in parts (None: it is recorded whole, or is no recorded table)."""
    t = recorded_table(name)
    return None if t is None else t.parts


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
    #: whether the run's weather files were compared with the manifest's hashes (False: a run on the
    #: typical-year files read where no folder of them is named; its other settings were compared)
    files_checked: bool = True

    @property
    def stale(self) -> bool:
        """Whether the profile's settings changed since the run."""
        return self.stale_reason is not None

    def missing_parts(self, name: str) -> tuple:
        """The parts of table ``name`` (a table recorded in parts: :func:`table_part`) that the
        profile's settings ask for and the bundle does not hold yet, in the settings' order (empty:
        none missing, or not a table recorded in parts)."""
        part = table_part(name)
        if part is None or name not in self.tables or self.profile not in PROFILES:
            return ()
        have = set(self.tables[name][part.column].tolist())
        return tuple(v for v in part.wanted(get_profile(self.profile)) if v not in have)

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
        cpus = sorted({f"{pc['machine'].get('cpu', '?')} ({pc['machine'].get('cores', '?')} cores)"
                       for pc in m.get("pieces", []) if "machine" in pc})
        if len(cpus) > 1:
            text += f"; its pieces ran on {' and '.join(cpus)}"
        by_commit = _by_commit(sorted(m.get("table_records", {}).items()))
        if len(by_commit) > 1:  # recorded a few chapters at a time
            text += "; tables recorded in parts: " + "; ".join(f"{', '.join(v)} at {k}" for k, v in by_commit.items())
        for name, parts in sorted(m.get("part_records", {}).items()):
            if name not in self.tables:
                continue
            part = table_part(name)
            col = part.column if part is not None else "part"
            by_commit = _by_commit(parts.items())
            text += f"; {name} by {col}: " + "; ".join(f"{', '.join(v)} at {k}" for k, v in by_commit.items())
            missing = self.missing_parts(name)
            if missing:
                text += f" ({col} {', '.join(map(str, missing))} not recorded yet)"
        files = m.get("profile_settings", {}).get("weather_files")
        if files:
            text += (f"; on the typical-year files of {len(files)} cities (sha256 in the manifest"
                     + ("" if self.files_checked else "; not checked here: no weather folder named") + ")")
        if self.stale:
            text += f" — **stale**: {self.stale_reason}"
        return text


def _by_commit(records) -> dict[str, list[str]]:
    """Names grouped by the "commit (date)" of their records (``(name, {"commit", "date"})`` pairs)."""
    out: dict[str, list[str]] = {}
    for name, rec in records:
        out.setdefault(f"{rec.get('commit', '?')[:10]} ({rec.get('date', '?')[:10]})", []).append(name)
    return out


def write_bundle(profile: str | Profile, tables: dict[str, pd.DataFrame], stages: list[dict],
                 pieces: list[dict] | None = None, root: Path | None = None,
                 models: Mapping[Path, dict] | None = None) -> Path:
    """Write the bundle of ``profile``: every table as ``<name>.csv`` and ``manifest.json``.

    A bundle can be recorded in pieces. Where the folder holds an earlier recording of the same
    settings, what it recorded is kept: its other tables (``table_records`` names the commit and date
    of each table); for a table recorded in parts (:func:`table_part`), the rows of its other parts (``part_records``
    names the commit and date of each part); its stage times (a stage the new recording also timed
    takes the new time) and its pieces. An earlier recording of other settings is removed.

    Parameters
    ----------
    profile : str or Profile
        The profile the tables were computed with.
    tables : dict
        Table name -> DataFrame.
    stages : list of dict
        Wall time per stage (:func:`vexcite.experiment.runs.timing.stage_seconds`).
    pieces : list of dict, optional
        The runs (pieces) that computed them (:func:`vexcite.experiment.runs.timing.run_pieces`).
    root : path, optional
        The repository root (default: this checkout).
    models : mapping, optional
        Model files of the store to keep in the bundle (``{path: facts}``, see
        :func:`vexcite.experiment.runs.recorded_models.copy_models`), beside those kept before for
        the same settings; ``model_records`` names each with its hash and the commit, date and CPU
        that trained it.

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
    earlier = _earlier_recording(folder, key)
    tables = dict(tables)
    part_records = {n: dict(r) for n, r in earlier.get("part_records", {}).items()}
    for name, part in [(n, table_part(n)) for n in tables]:
        if part is None:
            continue
        new = tables[name]
        if part.column not in new.columns:
            raise ValueError(f"table {name!r} is recorded in parts by its column {part.column!r}; the table given has "
                             f"columns {list(new.columns)}")
        values = {v for v in new[part.column].tolist() if v not in part.shared}
        old = earlier.get("tables", {}).get(name)
        if old is not None:  # the rows of the parts recorded earlier and not now
            keep = old[~old[part.column].isin(values) & ~old[part.column].isin(part.shared)]
            order = {v: i for i, v in enumerate((*part.shared, *part.wanted(p)))}
            new = pd.concat([new, keep], ignore_index=True)
            new = new.iloc[new[part.column].map(lambda v: order.get(v, len(order))).argsort(kind="stable")]
            new = new.reset_index(drop=True)
        tables[name] = new
        recs = part_records.get(name, {}) if old is not None else {}
        part_records[name] = dict(sorted({**recs, **{str(v): {"commit": commit, "date": date} for v in values}}.items(),
                                         key=lambda kv: _part_order(p, part, kv[0])))
    written = {name: {"commit": commit, "date": date} for name in tables}
    records = {n: r for n, r in earlier.get("table_records", {}).items() if n not in tables}
    for name, df in tables.items():
        atomic_write(folder / f"{name}.csv", lambda tmp, df=df: df.to_csv(tmp, index=False))
    new_stages = {(s_["chapter"], s_["stage"]) for s_ in stages}
    all_stages = [s_ for s_ in earlier.get("stages", []) if (s_["chapter"], s_["stage"]) not in new_stages] + list(stages)
    seen = {(pc.get("commit"), pc.get("date")) for pc in pieces or []}
    all_pieces = [pc for pc in earlier.get("pieces", []) if (pc.get("commit"), pc.get("date")) not in seen]
    manifest = {"profile": p.name, "profile_key": key,
                "profile_settings": json.loads(json.dumps(p.settings(), default=str)),
                "commit": commit, "date": date, "machine": machine_facts(), "stages": all_stages,
                "pieces": all_pieces + list(pieces or []), "tables": sorted(set(tables) | set(records)),
                "table_records": dict(sorted({**records, **written}.items()))}
    if p.weather_dir is not None:  # every weather file by name and content
        manifest["weather_files"] = weather_file_hashes(p.weather_dir)
    if part_records:
        manifest["part_records"] = {n: r for n, r in sorted(part_records.items()) if n in manifest["tables"]}
    model_records = dict(earlier.get("model_records", {}))
    if models:
        model_records.update(copy_models(folder, models, {"commit": commit, "date": date,
                                                          "cpu": machine_facts().get("cpu", "?")}))
    if model_records:
        manifest["model_records"] = dict(sorted(model_records.items()))
    atomic_write(folder / "manifest.json", lambda tmp: Path(tmp).write_text(json.dumps(manifest, indent=1)))
    return folder


def _part_order(p: Profile, part: TablePart, value: str) -> tuple:
    """Sort key of a part's name (a value as text): the order of the profile's settings, then by name."""
    wanted = [str(v) for v in part.wanted(p)]
    return (wanted.index(value), "") if value in wanted else (len(wanted), value)


def _earlier_recording(folder: Path, key: str) -> dict:
    """What an earlier recording of the same settings left in ``folder``: ``tables`` (name ->
    table), ``table_records``, ``part_records``, ``stages`` and ``pieces`` (empty where there is none);
    a recording of other settings is removed (its tables would mix two runs)."""
    read = read_bundle_folder(folder)
    if read is None:
        return {}
    old, tables = read
    if old.get("profile_key") != key:
        for n in tables:
            (folder / f"{n}.csv").unlink()
        for n in old.get("model_records", {}):
            (folder / MODELS_FOLDER / n).unlink(missing_ok=True)
        return {}
    records = old.get("table_records", {})
    return {"tables": tables,
            "table_records": {n: records.get(n, {"commit": old.get("commit", "?"), "date": old.get("date", "?")})
                              for n in tables},
            "part_records": old.get("part_records", {}), "stages": old.get("stages", []),
            "pieces": old.get("pieces", []), "model_records": old.get("model_records", {})}


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}")
    return out


def _stale_reason(diff: list[str]) -> str:
    return ("the profile's settings changed since the run: " + ", ".join(diff[:6])
            + (f" and {len(diff) - 6} more" if len(diff) > 6 else ""))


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
    try:
        settings = p.settings()
    except WeatherFilesMissing:  # a typical-year run read without its files: its other settings are compared
        recorded = {k: v for k, v in manifest.get("profile_settings", {}).items() if k != "weather_files"}
        diff = _differences(recorded, json.loads(json.dumps(p.settings(weather_files=False), default=str)))
        if diff:
            stale = _stale_reason(diff)
        return RecordedBundle(p.name, folder, manifest, stale, tables, files_checked=False)
    if manifest.get("profile_key") != artifact_key(settings):
        diff = _differences(manifest.get("profile_settings", {}), json.loads(json.dumps(settings, default=str)))
        stale = _stale_reason(diff) if diff else \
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


def restore_recorded_models(profile: str | Profile, root: Path | None = None) -> list[Path]:
    """Put the model files ``profile``'s bundle keeps into its artifact store, where the store lacks
    them (:func:`vexcite.experiment.runs.recorded_models.restore_models`), so that a recording in
    pieces does not train them again. A stale bundle's models are not restored.

    Returns
    -------
    list of Path
        The files copied into the store (empty: no bundle, a stale one, or nothing missing).
    """
    b = load_bundle(profile, root)
    if b is None or b.stale:
        return []
    return restore_models(b.folder, b.manifest.get("model_records", {}), artifact_dir(profile) / "models")
