"""Evidence for a profile's time reductions: each reduced stage beside the same stage unreduced.

The default book (profile ``quick``) keeps within its time budget by reducing a few expensive
stages; a reduction is kept only with a measurement that it leaves its chapter's verdicts unchanged.
That measurement costs what the reduction saves, so it is recorded once, as a bundle with a manifest
(``data/evidence/<profile>/``, written by ``vexcite evidence --profile quick``), and the
reproducibility page shows it beside the list of reductions. A bundle whose profile key no longer
matches the profile is shown as stale.

- :func:`mlp_iterations_evidence` (chapters 4-7): the paper-faithful closed loop of every MLP (all
  schemes and seeds of the profile) at the profile's optimiser iterations and at the paper's 200,
  beside the baselines: per controller the mean total cost over seeds, its sd, the difference, and
  the controllers' order under both.
- :func:`reference_targets_evidence` (chapter 11): every controller's cost on both plants, on all the
  profile's targets and on chapter 11's every k-th target: the difference between the plants, the
  ranks, and the chapter's two verdicts (within 2 %, the same order on both plants) under both.
- :func:`weather_revision_evidence` (chapters 5, 7 and 10): a profile on generated weather of an
  older revision of the generator than its latest (:data:`vexcite.weather.WEATHER_REVISION`, the one
  held closest to the typical-year files) keeps its revision only with this: the book's headline
  comparisons computed under both revisions, each with its interval and verdict.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.evaluation import compare, cost_rows, loop_totals
from vexcite.experiment.chapter_banner import ordinal
from vexcite.experiment.controllers import BASELINES
from vexcite.experiment.levers import BEST_CONFIGURATION
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.runs.recorded import read_bundle_folder
from vexcite.experiment.stages.beyond import lever_loops
from vexcite.experiment.stages.loops import closed_loop, neural_loops
from vexcite.experiment.store import artifact_key, repo_root
from vexcite.experiment.runs.timing import git_commit, machine_facts, now
from vexcite.io import atomic_write
from vexcite.mpc.gradient import GradientSettings
from vexcite.weather import WEATHER_REVISION

__all__ = ["EVIDENCE_DIR", "EvidenceBundle", "mlp_iterations_evidence", "reference_targets_evidence",
           "weather_revision_evidence", "evidence_tables", "evidence_summary", "record_evidence", "load_evidence"]

#: where evidence bundles live, below the repository root
EVIDENCE_DIR = Path("data") / "evidence"
#: the paper's optimiser iterations per MPC step (paper §2.3.3)
PAPER_ITERATIONS = GradientSettings().iterations
#: chapter 11's verdict on the plants' agreement: every controller's total within this [%]
PLANT_AGREEMENT_PCT = 2.0


def _with_mlp_iterations(p: Profile, iterations: int) -> Profile:
    plan = p.mpc.mlp
    plan = dataclasses.replace(plan, gradient=dataclasses.replace(plan.gradient, iterations=iterations))
    return dataclasses.replace(p, mpc=dataclasses.replace(p.mpc, mlp=plan))


def _mean_total(result, p: Profile) -> float:
    """Mean total cost per target of a closed loop (discomfort + heating, the profile's weights)."""
    return float(np.mean([r["total"] for r in cost_rows(result, p.loop.weights)]))


def mlp_iterations_evidence(profile: str | Profile, progress: bool = False) -> pd.DataFrame:
    """The MLP MPC at the profile's iterations against the paper's 200, beside the baselines.

    Returns one row per controller (``kind``: every scheme's MLP MPC, then the baselines PI, the
    oracle and the linear MPC):
    the mean total cost per target at each iteration count (mean over the targets, then over seeds),
    its sd over seeds, the difference of the means [%], that difference in units of the sd over seeds
    at 200 iterations, and the rank of the controller by mean total under each count. The baselines
    do not depend on the iterations (the same row twice).
    """
    p = get_profile(profile)
    reduced = p.mpc.mlp.gradient.iterations
    per_count = {}
    for n_it in (PAPER_ITERATIONS, reduced):
        runs = neural_loops(_with_mlp_iterations(p, n_it), "mlp", progress=progress)
        rows = [dict(controller=f"MLP-{scheme}", seed=seed, total=_mean_total(res, p))
                for (scheme, seed), res in runs.items()]
        per_count[n_it] = pd.DataFrame(rows).groupby("controller", sort=False)["total"].agg(["mean", "std"])
    base = {}
    for kind in BASELINES:
        res = closed_loop(p, kind, progress=progress)
        base[res.controller] = _mean_total(res, p)
    full, red = per_count[PAPER_ITERATIONS], per_count[reduced]
    out = pd.DataFrame({"controller": list(full.index) + list(base),
                        "kind": ["MLP MPC"] * len(full) + ["baseline"] * len(base)})
    out[f"mean, {PAPER_ITERATIONS} iterations"] = list(full["mean"]) + list(base.values())
    out[f"sd over seeds, {PAPER_ITERATIONS} iterations"] = list(full["std"]) + [np.nan] * len(base)
    out[f"mean, {reduced} iterations"] = list(red["mean"].reindex(full.index)) + list(base.values())
    out[f"sd over seeds, {reduced} iterations"] = list(red["std"].reindex(full.index)) + [np.nan] * len(base)
    a, b = out[f"mean, {PAPER_ITERATIONS} iterations"], out[f"mean, {reduced} iterations"]
    out["difference [%]"] = 100 * (b - a) / a
    out["difference / sd over seeds"] = (b - a).abs() / out[f"sd over seeds, {PAPER_ITERATIONS} iterations"]
    out[f"rank, {PAPER_ITERATIONS} iterations"] = a.rank().astype(int)
    out[f"rank, {reduced} iterations"] = b.rank().astype(int)
    return out


def reference_targets_evidence(profile: str | Profile, progress: bool = False) -> pd.DataFrame:
    """Chapter 11 on every ``target_stride``-th target against all the profile's targets.

    Returns one row per controller: the total's difference between the plants [%] ((FMU -
    built-in) / built-in) and the controller's rank on each plant, on all targets and on the
    subset, with the chapter's verdicts (every controller within 2 %, the same order on both plants)
    in the columns ``within 2 %`` and ``same order`` (the same value in every row). Needs the BuilDa
    folder (:class:`vexcite.builda.BuildaMissing` otherwise).
    """
    from vexcite.experiment.stages.reference import PLANT_LABELS, reference_comparison, reference_costs

    p = get_profile(profile)
    every = dataclasses.replace(p, reference=dataclasses.replace(p.reference, target_stride=1))
    b, f = PLANT_LABELS
    parts = []
    for label, prof in (("all targets", every), (f"every {ordinal(p.reference.target_stride)} target", p)):
        cost = reference_costs(prof, progress=progress)
        cmp = reference_comparison(cost).set_index("controller")
        n = cost["target"].nunique()
        parts.append(pd.DataFrame({
            f"difference [%], {label} ({n})": cmp["total: difference [%]"],
            f"rank on the {b}, {label}": cmp[f"rank, {b}"], f"rank on the {f}, {label}": cmp[f"rank, {f}"]}))
        agree = bool((cmp["total: difference [%]"].abs() <= PLANT_AGREEMENT_PCT).all())
        same = bool((cmp[f"rank, {b}"] == cmp[f"rank, {f}"]).all())
        parts[-1][f"within {PLANT_AGREEMENT_PCT:g} %, {label}"] = agree
        parts[-1][f"same order on both plants, {label}"] = same
    return pd.concat(parts, axis=1).reset_index()


def _headline_comparisons(p: Profile, progress: bool) -> dict[str, object]:
    """The book's headline comparisons of profile ``p`` (:class:`vexcite.evaluation.Comparison` each):
    chapter 5's excitation claim, chapter 7's MLP-ramp against the linear MPC and PI, chapter 10's best
    configuration against the oracle and the linear MPC (where the profile has it)."""
    mlp = neural_loops(p, "mlp", progress=progress)
    seeds = sorted({s for _, s in mlp})
    w = p.loop.weights
    scheme = {sc: np.stack([loop_totals(mlp[(sc, s)], w) for s in seeds], axis=1) for sc in dict.fromkeys(k for k, _ in mlp)}
    ids = list(mlp[next(iter(mlp))].ids)
    base = {k: loop_totals(closed_loop(p, k, progress=progress), w) for k in BASELINES}
    out = {"chapter 5: MLP random walk against MLP standard operation": compare(scheme["standard"].mean(axis=1),
                                                                                  scheme["random_walk"], ids=ids),
           "chapter 7: MLP-ramp against the linear MPC": compare(base["linear"], scheme["ramp"], ids=ids),
           "chapter 7: MLP-ramp against PI": compare(base["pi"], scheme["ramp"], ids=ids)}
    if BEST_CONFIGURATION in [lv.name for lv in p.beyond.levers]:
        runs = lever_loops(p, progress=progress, names=[BEST_CONFIGURATION])[BEST_CONFIGURATION]
        best = np.stack([loop_totals(r, w) for r in runs.values()], axis=1)
        out["chapter 10: the best configuration against the oracle"] = compare(base["oracle"], best, ids=ids)
        out["chapter 10: the best configuration against the linear MPC"] = compare(base["linear"], best, ids=ids)
    return out


def weather_revision_evidence(profile: str | Profile, progress: bool = False) -> pd.DataFrame:
    """The headline comparisons under the profile's weather revision and under the generator's latest.

    Returns one row per comparison (:func:`_headline_comparisons`: chapter 5's excitation claim,
    chapter 7's MLP-ramp against the linear MPC and PI, chapter 10's best configuration against the
    oracle and the linear MPC) with, for each revision, the difference [%] (positive: the first named is
    cheaper), its 95 % interval, the median target, the wins and the verdict ("cheaper", "dearer", "not
    resolved"), and whether the verdicts agree. Everything else of the profile is unchanged. The runs
    are read from the store where it holds them (the book's, for the profile's own revision) and
    computed where not; chapter 10's best configuration is then trained in a stack of its own, which
    rounds differently from the book's stack of every lever (another draw of the same protocol, as
    between two CPUs), the same way under both revisions.

    Raises
    ------
    ValueError
        If the profile reads typical-year files, or already uses the latest revision.
    """
    p = get_profile(profile)
    if p.weather_dir is not None or p.typical_year:
        raise ValueError(f"profile {p.name!r} reads typical-year files: no generated weather to compare")
    if p.weather_revision == WEATHER_REVISION:
        raise ValueError(f"profile {p.name!r} already uses the generator's latest revision {WEATHER_REVISION}")
    revs = (p.weather_revision, WEATHER_REVISION)
    found = {r: _headline_comparisons(dataclasses.replace(p, weather_revision=r), progress) for r in revs}
    rows = []
    for name in found[revs[0]]:
        row = {"comparison": name}
        for r in revs:
            c = found[r][name]
            row.update({f"revision {r}: difference [%]": 100 * c.improvement, f"revision {r}: low": 100 * c.low,
                        f"revision {r}: high": 100 * c.high, f"revision {r}: median target [%]": 100 * c.median,
                        f"revision {r}: wins": f"{c.wins} of {c.targets}", f"revision {r}: verdict": c.verdict})
        row["same verdict"] = found[revs[0]][name].verdict == found[revs[1]][name].verdict
        rows.append(row)
    return pd.DataFrame(rows)


def evidence_summary(name: str, table: pd.DataFrame) -> str:
    """One sentence of what an evidence table shows: whether the verdicts it carries are unchanged."""
    if name == "mlp_iterations":
        ranks = [c for c in table.columns if c.startswith("rank, ")]
        same = bool((table[ranks[0]] == table[ranks[1]]).all())
        mlp = table[table["kind"] == "MLP MPC"]
        worst = mlp.loc[mlp["difference [%]"].abs().idxmax()]
        in_sd = mlp["difference / sd over seeds"]
        sd_text = (f"{worst['difference / sd over seeds']:.3f} sd over seeds; largest in sd: {in_sd.max():.3f}"
                   if in_sd.notna().all() else "one seed: no sd over seeds")
        return (f"The MLP MPC's mean cost moves by at most {worst['difference [%]']:+.1f} % ({worst['controller']}, "
                f"{sd_text}); the order of the {len(table)} controllers is "
                f"{'the same' if same else 'NOT the same'} under both iteration counts.")
    if name == "reference_targets":
        agree = [c for c in table.columns if c.startswith("within ")]
        order = [c for c in table.columns if c.startswith("same order")]
        said = [f"{c.split(', ', 1)[1]}: within {PLANT_AGREEMENT_PCT:g} % {'yes' if bool(table[c].all()) else 'NO'}, "
                f"same order {'yes' if bool(table[o].all()) else 'NO'}" for c, o in zip(agree, order)]
        diff = [c for c in table.columns if c.startswith("difference [%]")]
        return ("Chapter 11's verdicts on " + "; on ".join(said) + ". Largest difference between the plants: "
                + ", ".join(f"{table[c].abs().max():.2f} % ({c.split(', ', 1)[1]})" for c in diff) + ".")
    if name == "weather_revision":
        revs = [c.split(":")[0] for c in table.columns if c.endswith(": verdict")]
        changed = table[~table["same verdict"].astype(bool)]
        return (f"Under {revs[0]} and {revs[1]} of the weather generator {len(table) - len(changed)} of the "
                f"{len(table)} headline verdicts are the same"
                + ("." if changed.empty else "; they differ for " + "; ".join(
                    f"{r.comparison} ({r[revs[0] + ': verdict']} under {revs[0]}, {r[revs[1] + ': verdict']} "
                    f"under {revs[1]})" for _, r in changed.iterrows()) + "."))
    raise ValueError(f"unknown evidence table {name!r}; known: mlp_iterations, reference_targets, weather_revision")


@dataclasses.dataclass(frozen=True)
class EvidenceBundle:
    """An evidence bundle as read from ``data/evidence/<profile>/``."""

    #: the profile whose reductions it measures
    profile: str
    #: its manifest: commit, date, profile key, machine, seconds per table, the reductions measured
    manifest: dict
    #: table name -> table
    tables: dict
    #: why it no longer matches the profile (None: it matches)
    stale_reason: str | None = None

    def label(self) -> str:
        """One line naming the run: profile, commit, date, machine (of each table, where they were
        recorded apart)."""
        m = self.manifest

        def made(rec: dict) -> str:
            mach = rec.get("machine") or {}
            return (f"commit {str(rec.get('commit', '?'))[:10]} on {str(rec.get('date', '?'))[:10]}, "
                    f"{mach.get('cpu', '?')} ({mach.get('cores', '?')} cores)")

        records = m.get("table_records", {})
        by = {}
        for name in m.get("tables", []):
            by.setdefault(made(records.get(name, m)), []).append(name)
        where = (next(iter(by)) if len(by) == 1 else
                 "; ".join(f"{', '.join(names)} at {text}" for text, names in by.items()))
        return (f"recorded with profile `{m['profile']}` at {where}"
                + (f"; **stale**: {self.stale_reason}" if self.stale_reason else ""))


def _evidence_of(p: Profile) -> dict:
    """The evidence functions the profile's reductions call for: table name -> function."""
    out = {}
    if p.mpc.mlp.gradient.iterations != PAPER_ITERATIONS:
        out["mlp_iterations"] = mlp_iterations_evidence
    if p.reference.target_stride != 1:
        out["reference_targets"] = reference_targets_evidence
    if p.weather_dir is None and not p.typical_year and p.weather_revision != WEATHER_REVISION:
        out["weather_revision"] = weather_revision_evidence
    return out


def evidence_tables(profile: str | Profile) -> tuple[str, ...]:
    """The evidence tables the profile's reductions call for (names of ``data/evidence/<profile>/``)."""
    return tuple(_evidence_of(get_profile(profile)))


def record_evidence(profile: str | Profile, root: Path | None = None, progress: bool = True,
                    only: tuple[str, ...] | None = None) -> Path:
    """Compute the evidence for the profile's reductions (from the artifact store: the unreduced
    stages run where they are not stored yet) and write ``data/evidence/<profile>/``: one CSV per
    table and ``manifest.json``. Returns the folder.

    ``only``: compute only these tables (names of :func:`evidence_tables`); the other tables of an
    earlier recording of the same settings are kept, and the manifest's ``table_records`` names the
    commit, date, machine and seconds of each table.

    Raises
    ------
    ValueError
        If the profile has no reduction that this module measures, or ``only`` names a table it
        does not call for.
    """
    p = get_profile(profile)
    todo = _evidence_of(p)
    if not todo:
        raise ValueError(f"profile {p.name!r} has no reduction with a measured evidence (its MLP MPC runs "
                         f"{PAPER_ITERATIONS} iterations, chapter 11 every target, the latest weather revision)")
    if only is not None:
        unknown = [n for n in only if n not in todo]
        if unknown or not only:
            raise ValueError(f"only must name some of profile {p.name!r}'s evidence tables {list(todo)}, got {list(only)}")
        todo = {n: fn for n, fn in todo.items() if n in only}
    folder = Path(root or repo_root()) / EVIDENCE_DIR / p.name
    folder.mkdir(parents=True, exist_ok=True)
    key = artifact_key(p.settings())
    earlier = read_bundle_folder(folder)
    records = {}
    if earlier is not None and earlier[0].get("profile_key") == key:  # the same settings: keep its other tables
        old = earlier[0]
        records = {n: old.get("table_records", {}).get(n, {"commit": old.get("commit"), "date": old.get("date"),
                                                            "machine": old.get("machine"),
                                                            "seconds": old.get("seconds", {}).get(n)})
                   for n in earlier[1] if n not in todo}
    commit, date, machine = git_commit(), now(), machine_facts()
    for name, fn in todo.items():
        t0 = time.perf_counter()
        table = fn(p, progress=progress)
        records[name] = {"commit": commit, "date": date, "machine": machine,
                         "seconds": round(time.perf_counter() - t0, 1)}
        atomic_write(folder / f"{name}.csv", lambda tmp, t=table: t.to_csv(tmp, index=False))
    manifest = {"profile": p.name, "profile_key": key, "commit": commit, "date": date, "machine": machine,
                "seconds": {n: r["seconds"] for n, r in sorted(records.items())}, "tables": sorted(records),
                "table_records": dict(sorted(records.items())),
                "reduced": {"mlp_iterations": p.mpc.mlp.gradient.iterations,
                            "reference_target_stride": p.reference.target_stride,
                            "weather_revision": p.weather_revision},
                "unreduced": {"mlp_iterations": PAPER_ITERATIONS, "reference_target_stride": 1,
                              "weather_revision": WEATHER_REVISION}}
    atomic_write(folder / "manifest.json", lambda tmp: Path(tmp).write_text(json.dumps(manifest, indent=1)))
    return folder


def load_evidence(profile: str | Profile, root: Path | None = None) -> EvidenceBundle | None:
    """The evidence bundle of ``profile`` (None where there is none), checked against its key."""
    p = get_profile(profile)
    read = read_bundle_folder(Path(root or repo_root()) / EVIDENCE_DIR / p.name)
    if read is None:
        return None
    manifest, tables = read
    stale = None
    if manifest.get("profile_key") != artifact_key(p.settings()):
        stale = (f"the profile's settings changed since it was recorded (key {manifest.get('profile_key')} then, "
                 f"{artifact_key(p.settings())} now)")
    return EvidenceBundle(p.name, manifest, tables, stale)
