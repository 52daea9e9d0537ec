"""Chapter 10's tables: the levers' costs and diagnostics, and the architecture comparison."""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import pandas as pd

from vexcite.checks import some_of
from vexcite.experiment.stages.beyond import (config_label, finetuned_models, lever_loops, lever_models, lever_seeds,
                                       levers_named, transformer_levers)
from vexcite.experiment.controllers import PAPER_ROWS, BaselineSpec
from vexcite.experiment.declarations import Chapter, PlanContext, RecordedTable, TablePart, WorkItem
from vexcite.experiment.levers import CAUSAL_MLP, PAPER_FAITHFUL, PAPER_TRAINING
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.stages.loops import (closed_loop, closed_loop_item, loop_signature, neural_loops,
                                             neural_mpc_item)
from vexcite.experiment.stages.models import populations, training_items
from vexcite.experiment.stages.weather_pairs import across_cells
from vexcite.experiment.store import artifact_dir, artifact_key, cached, cached_together, read_table, write_table
from vexcite.progress import stage

__all__ = ["DiagnosticWindows", "diagnostic_windows", "diagnose", "BASELINE_CONFIGS", "control_row_label",
           "beyond_configurations", "beyond_selection", "beyond_evaluation", "lever_summary", "architecture_evaluation",
           "CH10", "LEVERS_ITEM"]

#: the baselines of chapter 10's tables, as their rows are labelled (every selection of rows has them)
BASELINE_CONFIGS = tuple(BaselineSpec(name).label for name in ("oracle", "linear", "pi"))
#: the columns of :func:`beyond_evaluation`'s diagnostics table
DIAGNOSTIC_COLUMNS = ["config", "seed", "acausal_sensitivity", "gain_0", "response_12h", "true_12h", "bias_15min",
                      "bias_15min_min"]


class DiagnosticWindows(NamedTuple):
    """Chapter 10's diagnostic windows: ``per_target`` per target (target-major rows)."""

    #: (N * C, 96, 5) lookbacks [physical units]
    lookback: object
    #: (N * C, 48, 3) the weather that followed
    future_weather: object
    #: (N * C, 48) the plant's true 12-h response of each window's building [K]
    true_response: np.ndarray
    n_targets: int
    per_target: int


def diagnostic_windows(p: Profile) -> DiagnosticWindows:
    """8 windows per target in the last week of December (PI run), with the plant's true 12-h
    response of each window's building."""
    import torch

    from vexcite.buildings import buildings_from_frame
    from vexcite.diagnostics import plant_step_response

    _, tgt = populations(p)
    true = plant_step_response(buildings_from_frame(tgt))
    r0 = closed_loop(p, "pi", progress=False)
    feats = np.stack([r0.history[c] for c in ("T", "T_out", "Q_dir", "Q_dif", "u")], axis=2)
    ks = np.linspace(r0.k0 - 7 * 96, r0.k0 - 48, 8).astype(int)
    lb = torch.tensor(np.stack([feats[:, k - 96:k] for k in ks], axis=1), dtype=torch.float32)  # (N, 8, 96, 5)
    fw = torch.tensor(np.stack([feats[:, k:k + 48, 1:4] for k in ks], axis=1), dtype=torch.float32)
    N, C = lb.shape[:2]
    return DiagnosticWindows(lb.reshape(N * C, 96, 5), fw.reshape(N * C, 48, 3), np.repeat(true, C, axis=0), N, C)


def diagnose(m, lb, fw, true_rows, r) -> dict:
    """Diagnostics of predictor ``m`` on the windows (``lb``, ``fw``, ``true_rows``) and on its own
    closed-loop log ``r``: mean acausal sensitivity, gain of u_0 on T_1, the predicted and true
    12-h responses [K], the mean and smallest 15-min bias per target [K]."""
    import torch

    from vexcite.diagnostics import causal_sensitivity, response_test
    from vexcite.evaluation import prediction_bias, torch_predict_fn

    rt = response_test(m, lb, fw, true_rows)
    cs = causal_sensitivity(m, lb, fw, torch.full((lb.shape[0], fw.shape[1]), 0.5))
    f = torch_predict_fn(m, batch=10**9)
    bias = prediction_bias(f, r.history, r.k0, r.k0 + len(r.index), step=1)
    return {"acausal_sensitivity": cs["acausal_mean"], "gain_0": cs["gain_0"], "response_12h": rt["predicted_12h"],
            "true_12h": rt["true_12h"], "bias_15min": float(np.mean(bias)), "bias_15min_min": float(np.min(bias))}


def control_row_label(profile: str | Profile) -> str:
    """The label of chapter 10's control row: the paper-faithful MLP-ramp with chapter 4's optimiser."""
    p = get_profile(profile)
    return f"{PAPER_ROWS.mlp_ramp}, {p.mpc.mlp.gradient.iterations} iterations (chapter 4)"


def beyond_configurations(profile: str | Profile) -> tuple[str, ...]:
    """The configurations of chapter 10's tables besides the baselines, in table order: the control
    row (:func:`control_row_label`), then the profile's levers."""
    p = get_profile(profile)
    return (control_row_label(p), *(lv.name for lv in p.beyond.levers))


def beyond_selection(profile: str | Profile, configs=None) -> tuple[str, ...]:
    """``configs`` checked against :func:`beyond_configurations`, in table order (None: all).

    Raises
    ------
    TypeError, ValueError
        If ``configs`` is not a sequence of names, or names a configuration the profile lacks (the
        message lists the profile's).
    """
    p = get_profile(profile)
    allowed = beyond_configurations(p)
    if configs is None:
        return allowed
    given = some_of("configs", configs, allowed, f"profile {p.name!r}'s chapter-10 configurations")
    return tuple(c for c in allowed if c in given)


def beyond_evaluation(profile: str | Profile, progress: bool = True,
                      configs=None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Chapter 10's tables: per (configuration, seed, target) costs, and per configuration the
    diagnostics.

    Parameters
    ----------
    profile : str or Profile
        The profile.
    progress : bool
        Show the stages' progress.
    configs : sequence of str, optional
        Only these of :func:`beyond_configurations` (the control row, levers by name), e.g. to
        record the chapter a configuration at a time; the baselines are always there. Default: all.

    Returns
    -------
    (costs, diagnostics) : tuple of DataFrame
        ``costs``: columns ``config``, ``kind`` ("baseline", "paper" for the control row,
        "zero-shot", "target data" for fine-tuned models), ``seed`` (-1: a baseline or an ensemble),
        ``target``, the cost columns of :func:`vexcite.evaluation.cost_rows` and the cold and warm
        comfort violations ``too_cold``/``too_warm`` [K h]. ``diagnostics``: per lever configuration
        and seed, the acausal sensitivity, the 12-h response against the plant's [K] and the 15-min
        bias on its own MPC log [K] (:func:`diagnose`). Cached as CSV keyed by the loops they read.
    """
    from vexcite.evaluation import comfort_violations, cost_rows
    from vexcite.models import EnsembleMLP, stack_models

    p = get_profile(profile)
    chosen = beyond_selection(p, configs)
    levers = [lv.name for lv in p.beyond.levers if lv.name in chosen]
    specs = levers_named(p, levers) if levers else ()
    loops = lever_loops(p, progress=progress, names=levers) if levers else {}
    base = {c: closed_loop(p, c, progress=progress) for c in ("oracle", "linear", "pi")}
    control = control_row_label(p)
    ramp200 = neural_loops(p, "mlp", schemes=["ramp"], progress=progress) if control in chosen else {}
    key = artifact_key("v2", sorted([n, config_label(c), *loop_signature(r)] for n, runs in loops.items()
                                    for c, r in runs.items()))
    if configs is not None:  # a selection: its own files, keyed by all the loops it reads
        key = artifact_key(key, list(chosen), sorted([s, *loop_signature(r)] for (_, s), r in ramp200.items()))
    w = p.loop.weights

    def rows_of(config, kind, seed, r):
        cold, warm = comfort_violations(r.T, r.T_low, r.T_up)
        return cost_rows(r, w, labels={"config": config, "kind": kind, "seed": seed},
                         extra={"too_cold": cold, "too_warm": warm})

    def compute(_missing) -> dict:
        with stage("chapter 10: costs and diagnostics of the levers"):
            rows = []
            for name, r in base.items():
                rows += rows_of(BaselineSpec(name).label, "baseline", -1, r)
            for (_, seed), r in ramp200.items():
                rows += rows_of(control, "paper", seed, r)
            for lv in specs:
                for seed, r in loops[lv.name].items():
                    rows += rows_of(lv.name, "target data" if lv.finetune else "zero-shot",
                                    -1 if seed is None else int(seed), r)
            win = diagnostic_windows(p)
            models = lever_models(p, progress=progress, names=levers) if levers else {}
            fts: dict = {}
            diag = []
            for lv in specs:
                for seed, r in loops[lv.name].items():
                    if lv.finetune:
                        if not fts:
                            fts.update(finetuned_models(p, progress=progress))
                        m = stack_models(fts[seed])  # one model per target, C windows each (target-major rows)
                    else:
                        per = models[lv.training]
                        m = EnsembleMLP([[per[s].model for s in (lever_seeds(p, lv) if seed is None else [seed])]])
                    diag.append({"config": lv.name, "seed": -1 if seed is None else int(seed),
                                 **diagnose(m, win.lookback, win.future_weather, win.true_response, r)})
        return {"costs": pd.DataFrame(rows), "diagnostics": pd.DataFrame(diag, columns=DIAGNOSTIC_COLUMNS)}

    d = artifact_dir(p)
    out = cached_together({"costs": d / f"beyond_costs-{key}.csv", "diagnostics": d / f"beyond_diagnostics-{key}.csv"},
                          compute, write_table, lambda _, path: read_table(path))
    return out["costs"], out["diagnostics"]



def lever_summary(costs: pd.DataFrame, diagnostics: pd.DataFrame) -> pd.DataFrame:
    """Chapter 10's levers table: one row per configuration of :func:`beyond_evaluation`'s tables.

    Per configuration: the January cost per target averaged over the seeds (each seed's model runs
    its own closed loop; an ensemble is one loop), its mean over the targets and the sd of that
    mean over seeds; the discomfort, split into the cold and warm sides, and the heating; the gap
    to the oracle [%] with a 95 % bootstrap interval over targets and seeds together
    (:func:`vexcite.evaluation.bootstrap_ci_seeds`); and the means of the diagnostics over seeds.
    A configuration's row depends on its own rows and the oracle's only, so a table of some
    configurations is the full table's rows of them.

    Parameters
    ----------
    costs, diagnostics : DataFrame
        The two tables of :func:`beyond_evaluation` (the costs must hold the oracle's rows).

    Returns
    -------
    DataFrame
        Columns ``configuration``, ``kind``, ``runs``, ``total``, ``total sd (seeds)``,
        ``discomfort``, ``too cold``, ``too warm``, ``heating``, ``gap [%]``, ``gap lo``,
        ``gap hi``, ``acausal sensitivity``, ``12-h response / plant``, ``15-min bias [K]``.
    """
    from vexcite.evaluation import bootstrap_ci_seeds

    oracle_label = BASELINE_CONFIGS[0]
    if oracle_label not in set(costs["config"]):
        raise ValueError(f"costs must hold the oracle's rows (config {oracle_label!r}) to measure the gaps")
    oracle = costs[costs.config == oracle_label].set_index("target")["total"]
    rows = []
    for cfg, d in costs.groupby("config", sort=False):
        per_t = d.groupby("target", sort=False)[["total", "discomfort", "too_cold", "too_warm", "heating"]].mean()
        seed_means = d.groupby("seed").total.mean()
        runs = d.pivot_table(index="target", columns="seed", values="total").loc[per_t.index]  # targets x seeds
        gap, lo, hi = bootstrap_ci_seeds(oracle.loc[per_t.index].to_numpy(), runs.to_numpy())
        g = diagnostics[diagnostics.config == cfg]
        rows.append({"configuration": cfg, "kind": d.kind.iloc[0], "runs": d.seed.nunique(),
                     "total": per_t.total.mean(),
                     "total sd (seeds)": seed_means.std() if len(seed_means) > 1 else np.nan,
                     "discomfort": per_t.discomfort.mean(), "too cold": per_t.too_cold.mean(),
                     "too warm": per_t.too_warm.mean(), "heating": per_t.heating.mean(),
                     "gap [%]": -100 * gap, "gap lo": -100 * hi, "gap hi": -100 * lo,
                     "acausal sensitivity": g.acausal_sensitivity.mean() if len(g) else np.nan,
                     "12-h response / plant": (g.response_12h / g.true_12h).mean() if len(g) else np.nan,
                     "15-min bias [K]": g.bias_15min.mean() if len(g) else np.nan})
    return pd.DataFrame(rows)


def architecture_evaluation(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """Chapter 10's architecture table: the LSTM as it is, the paper-faithful and the causal
    Transformer, and for reference the paper-faithful and causal MLP (their January loops cut to
    the same targets and days), per seed: MPC cost on the Transformer plan's targets and period
    and the diagnostics. Cached as CSV keyed by the loops."""
    from vexcite.evaluation import costs

    p = get_profile(profile)
    tl = transformer_levers(p, progress=progress)
    if not tl.loops:
        return pd.DataFrame()
    ref = next(iter(next(iter(tl.loops.values())).values()))
    n_t, n_k = len(ref.ids), len(ref.index)
    loops = lever_loops(p, progress=progress)
    lm = lever_models(p, progress=progress)
    # (config, {seed: LoopResult}, {seed: model}) of every row
    entries = [(name, runs, tl.models[name]) for name, runs in tl.loops.items()]
    mlp = {PAPER_FAITHFUL: PAPER_TRAINING, CAUSAL_MLP: next(
        (lv.training for lv in p.beyond.levers if lv.name == CAUSAL_MLP), None)}
    for name, tc in mlp.items():
        if tc is not None and name in loops:
            entries.append((name + " (January loop, same targets and days)", loops[name],
                            {seed: lm[tc][int(seed)].model for seed in loops[name]}))
    key = artifact_key(sorted([n, config_label(c), *loop_signature(r, n_t, n_k)] for n, rr, _ in entries
                              for c, r in rr.items()))

    def compute() -> pd.DataFrame:
        win = diagnostic_windows(p)
        sub = slice(0, win.per_target * min(win.n_targets, 4))  # the first 4 targets' windows: a Transformer's
        rows = []                                                # Jacobian is costly
        with stage("chapter 10: the architecture comparison"):
            for name, rr, ms in entries:
                for seed, r in rr.items():
                    cut = lambda a: np.asarray(a)[:n_t, :n_k] if np.ndim(a) == 2 else np.asarray(a)[:n_k]  # noqa: E731
                    c = costs(cut(r.T), cut(r.u2), cut(r.T_low), cut(r.T_up), p.loop.weights)
                    dg = diagnose(ms[seed], win.lookback[sub], win.future_weather[sub], win.true_response[sub], r)
                    rows.append({"config": name, "seed": int(seed), "targets": n_t, "steps": n_k,
                                 "total": float(c.total.mean()), "discomfort": float(c.discomfort.mean()),
                                 "heating": float(c.heating.mean()), **dg})
        return pd.DataFrame(rows)

    return cached(artifact_dir(p) / f"beyond_architectures-{key}.csv", compute, write_table, read_table)


#: chapter 10: beyond the paper. A recorded bundle keeps its levers' tables (recorded a configuration
#: at a time, the baselines' rows in every part), the data-scale study (a stride at a time, the
#: oracle's rows in every part; only profiles with a data-scale plan compute it) and the 2 x 2 table
#: across weathers (written by ``vexcite record --across-weathers`` only, a cell at a time)
CH10 = Chapter("10_beyond_the_paper", group="10 beyond the paper", tables=(
    RecordedTable("ch10_levers", parts=TablePart("configuration", beyond_configurations, shared=BASELINE_CONFIGS)),
    RecordedTable("ch10_per_target", parts=TablePart("config", beyond_configurations, shared=BASELINE_CONFIGS)),
    RecordedTable("ch10_data_scale", computed_by=lambda p: p.data_scale is not None,
                  parts=TablePart("stride", lambda p: tuple(p.data_scale.strides) if p.data_scale else (),
                                  shared=(0,))),
    RecordedTable("ch10_across_weathers", computed_by=lambda p: False, parts=TablePart("cell", across_cells)),
))
#: the work item of chapter 10's levers (their models, loops, costs and diagnostics)
LEVERS_ITEM = "levers"


@CH10.declares_work
def _lever_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    mlps = training_items(p, "mlp")
    return [CH10.item(LEVERS_ITEM, functools.partial(beyond_evaluation, progress=False),
                      [*mlps, neural_mpc_item("mlp"), *(closed_loop_item(c) for c in ("oracle", "linear", "pi"))],
                      cpus=1, gpu=True),
            CH10.item("architectures", functools.partial(architecture_evaluation, progress=False),
                      [LEVERS_ITEM, *training_items(p, "lstm"), *training_items(p, "transformer"),
                       neural_mpc_item("lstm"), neural_mpc_item("transformer")], gpu=True)]
