"""Machine to machine: the same profile's closed-loop costs computed on different CPUs.

Float rounding differs between CPUs (vector widths, fused multiply-adds, the order of reductions in
the BLAS), so a model trained on one CPU is not the same model, to the last bit, as the one trained
on another, and a closed loop that follows its plans drifts apart. The baselines (PI, the oracle and
the linear MPC) solve small convex problems from the same data and are expected to agree to many
digits; the learned models' costs move. How much they move is measured here, so that a verdict can
be read against it: a verdict whose interval resamples the training seeds covers the spread between
machines when that spread is small against the seed-to-seed spread.

A *machine record* is what one machine computed for a profile: per controller (every scheme's MLP
MPC at the profile's settings, PI, the oracle MPC and the linear MPC) and training seed, the mean
total cost per target over January. ``vexcite machine-check --profile quick`` computes it (from the
artifact store: a built book's stages are loaded, a fresh store trains and runs them) and writes
``data/machines/<profile>/<date>-<cpu>.csv`` with a manifest beside it (commit, date, machine,
profile key). The evidence bundle of the profile (``data/evidence/<profile>/``) holds the same
quantity, means and spreads over seeds at the profile's iteration count, from the machine that
recorded it; :func:`machine_records` reads it as one more record.
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.evaluation import cost_rows
from vexcite.experiment.runs.evidence import EVIDENCE_DIR
from vexcite.experiment.controllers import BASELINES
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.runs.recorded import read_bundle_folder
from vexcite.experiment.stages.loops import closed_loop, neural_loops
from vexcite.experiment.store import artifact_key, repo_root
from vexcite.experiment.runs.timing import git_commit, machine_facts, now
from vexcite.io import atomic_write

__all__ = ["MACHINES_DIR", "MachineRecord", "machine_costs", "record_machine", "machine_records", "machine_spread"]

#: where machine records live, below the repository root
MACHINES_DIR = Path("data") / "machines"


@dataclasses.dataclass(frozen=True)
class MachineRecord:
    """What one machine computed for a profile (see the module's docstring)."""

    #: its manifest: profile, profile key, commit, date, machine, seconds, source
    manifest: dict
    #: one row per controller: ``controller``, ``kind``, ``mean`` (the mean over seeds of each seed's
    #: mean total cost per target [-]), ``sd over seeds`` (NaN for one seed or a baseline), ``seeds``
    summary: pd.DataFrame
    #: why it no longer matches the profile (None: it matches)
    stale_reason: str | None = None

    def label(self) -> str:
        """The machine and the day, e.g. ``AMD EPYC, 2026-12-24``."""
        return f"{self.manifest.get('machine', {}).get('cpu', '?')}, {str(self.manifest.get('date', '?'))[:10]}"


def machine_costs(profile: str | Profile, progress: bool = False) -> pd.DataFrame:
    """The costs a machine record keeps, computed on this machine from the artifact store.

    Returns
    -------
    DataFrame
        One row per controller, seed and target: ``controller`` (``MLP-<scheme>`` or the baseline's
        label), ``kind`` (``MLP MPC`` or ``baseline``), ``seed`` (0 for a baseline), ``target`` and
        ``total`` (January's discomfort + heating activity with the profile's weights [-]).
    """
    p = get_profile(profile)
    rows = []
    for (scheme, seed), res in neural_loops(p, "mlp", progress=progress).items():
        rows += cost_rows(res, p.loop.weights, labels={"controller": f"MLP-{scheme}", "kind": "MLP MPC",
                                                       "seed": int(seed)}, columns=("total",))
    for kind in BASELINES:
        res = closed_loop(p, kind, progress=progress)
        rows += cost_rows(res, p.loop.weights, labels={"controller": res.controller, "kind": "baseline", "seed": 0},
                          columns=("total",))
    return pd.DataFrame(rows)


def summarise(costs: pd.DataFrame) -> pd.DataFrame:
    """Per controller of :func:`machine_costs`' table: the mean over seeds of each seed's mean over
    targets, its sd over seeds (NaN for one seed) and the number of seeds."""
    per_seed = costs.groupby(["controller", "kind", "seed"], sort=False)["total"].mean()
    out = per_seed.groupby(["controller", "kind"], sort=False).agg(["mean", "std", "count"]).reset_index()
    return out.rename(columns={"std": "sd over seeds", "count": "seeds"})


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "unknown"


def record_machine(profile: str | Profile, root: Path | None = None, progress: bool = True) -> Path:
    """Compute this machine's record of ``profile`` and write it to ``data/machines/<profile>/``:
    ``<date>-<cpu>.csv`` (the rows of :func:`machine_costs`) and ``<date>-<cpu>.json`` (its
    manifest). A record of the same day and CPU is replaced. Returns the CSV's path."""
    p = get_profile(profile)
    t0 = time.perf_counter()
    costs = machine_costs(p, progress=progress)
    machine, date = machine_facts(), now()
    folder = Path(root or repo_root()) / MACHINES_DIR / p.name
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{date[:10]}-{_slug(machine['cpu'])}"
    manifest = {"profile": p.name, "profile_key": artifact_key(p.settings()), "commit": git_commit(), "date": date,
                "machine": machine, "seconds": round(time.perf_counter() - t0, 1),
                "source": "vexcite machine-check (per controller, seed and target)"}
    atomic_write(folder / f"{stem}.csv", lambda tmp: costs.to_csv(tmp, index=False))
    atomic_write(folder / f"{stem}.json", lambda tmp: Path(tmp).write_text(json.dumps(manifest, indent=1)))
    return folder / f"{stem}.csv"


def _stale(manifest: dict, key: str) -> str | None:
    if manifest.get("profile_key") == key:
        return None
    return f"the profile's settings changed since (key {manifest.get('profile_key')} then, {key} now)"


def _evidence_record(p: Profile, root: Path, key: str) -> MachineRecord | None:
    """The evidence bundle's MLP-iterations table at the profile's own iteration count, as a record."""
    read = read_bundle_folder(root / EVIDENCE_DIR / p.name)
    if read is None or "mlp_iterations" not in read[1]:
        return None
    manifest, tables = read
    t, n_it = tables["mlp_iterations"], manifest.get("reduced", {}).get("mlp_iterations")
    if f"mean, {n_it} iterations" not in t.columns or n_it != p.mpc.mlp.gradient.iterations:
        return None
    summary = pd.DataFrame({"controller": t.controller, "kind": t.kind, "mean": t[f"mean, {n_it} iterations"],
                            "sd over seeds": t[f"sd over seeds, {n_it} iterations"],
                            "seeds": np.where(t.kind == "baseline", 1, len(p.training.mlp.seeds))})
    made = manifest.get("table_records", {}).get("mlp_iterations", {})  # recorded in parts: that table's own
    info = {**{k: manifest.get(k) for k in ("profile", "profile_key")},
            **{k: made.get(k, manifest.get(k)) for k in ("commit", "date", "machine")},
            "source": f"{(EVIDENCE_DIR / p.name / 'mlp_iterations.csv').as_posix()}, its {n_it}-iteration columns "
                      "(means and sds over seeds only)"}
    return MachineRecord(info, summary, _stale(manifest, key))


def machine_records(profile: str | Profile, root: Path | None = None) -> list[MachineRecord]:
    """Every machine record of ``profile``: the evidence bundle's (where it has one) first, then
    those of ``data/machines/<profile>/`` by date. Each is checked against the profile's key."""
    p = get_profile(profile)
    root = Path(root or repo_root())
    key = artifact_key(p.settings())
    out = [r for r in (_evidence_record(p, root, key),) if r is not None]
    folder = root / MACHINES_DIR / p.name
    for csv in sorted(folder.glob("*.csv")) if folder.is_dir() else ():
        meta = csv.with_suffix(".json")
        if not meta.is_file():
            continue
        manifest = json.loads(meta.read_text())
        out.append(MachineRecord(manifest, summarise(pd.read_csv(csv)), _stale(manifest, key)))
    return out


def machine_spread(records: list[MachineRecord]) -> pd.DataFrame:
    """The records side by side, with how far each machine's mean is from the first's.

    Parameters
    ----------
    records : list of MachineRecord
        Two or more records of one profile (stale ones are the caller's to leave out).

    Returns
    -------
    DataFrame
        One row per controller the first record holds: ``controller``, ``kind``, the mean on each
        machine (a column per record, named by :meth:`MachineRecord.label`), for every further record
        ``difference [%]`` against the first (``difference [%], <label>`` where there are more than
        two), the largest sd over seeds of the records, and the largest absolute difference in units
        of that sd (``difference / sd over seeds``; NaN for a baseline).

    Raises
    ------
    ValueError
        Fewer than two records.
    """
    if len(records) < 2:
        raise ValueError(f"records must hold at least two machine records to compare, got {len(records)}")
    first = records[0].summary.set_index("controller")
    out = first[["kind"]].copy()
    labels = [r.label() for r in records]
    labels = [lab if labels.count(lab) == 1 else f"{lab} ({i + 1})" for i, lab in enumerate(labels)]
    means = pd.DataFrame({lab: r.summary.set_index("controller")["mean"].reindex(first.index)
                          for lab, r in zip(labels, records)})
    out = out.join(means)
    diffs = pd.DataFrame({lab: 100 * (means[lab] - means[labels[0]]) / means[labels[0]] for lab in labels[1:]})
    for lab in labels[1:]:
        out["difference [%]" if len(labels) == 2 else f"difference [%], {lab}"] = diffs[lab]
    sd = pd.concat([r.summary.set_index("controller")["sd over seeds"].reindex(first.index) for r in records], axis=1)
    out["sd over seeds"] = sd.max(axis=1)
    spread = means.max(axis=1) - means.min(axis=1)
    out["difference / sd over seeds"] = spread / out["sd over seeds"]
    return out.reset_index()
