"""Across weathers: zero-shot configurations trained in one weather and run on targets in another.

The paper trains and evaluates on each city's typical-year file; the book's central numbers come from
generated weather. Whether a model carries over is a question of its own: chapter 10's configurations
(the paper-faithful MLP-ramp per seed, the best configuration's ensemble) trained on profile ``A``'s
sources, run on profile ``B``'s targets in ``B``'s weather, beside ``B``'s own baselines. With two
profiles that differ only in their weather this gives a 2 x 2 table (trained on each, run in each):
:func:`across_weather_table`, computable a cell at a time (:func:`across_cell`: each cell is about an hour
of closed loops at the paper's scale).
"""

from __future__ import annotations

import pandas as pd

from vexcite.evaluation import compare, loop_totals
from vexcite.experiment.stages.beyond import (batched_lever_loops, beyond_plan, config_label, lever_configurations,
                                              lever_loops, lever_models, lever_seeds, levers_named)
from vexcite.experiment.stages.beyond_tables import diagnose, diagnostic_windows
from vexcite.experiment.controllers import controller_spec
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.stages.loops import CopyJob, closed_loop, loop_path
from vexcite.experiment.stages.models import DATA_SETTINGS, populations, target_weather
from vexcite.experiment.stages.weather_pairs import across_cell, check_pair

__all__ = ["across_weather_loops", "across_weather_table", "across_weather_sentences", "BASELINES_ACROSS"]

#: the baselines each run weather is compared with (names of :func:`vexcite.experiment.closed_loop`)
BASELINES_ACROSS = ("oracle", "linear", "pi")


def _weather_of(p: Profile) -> str:
    return "typical-year files" if p.weather_dir is not None else f"generated (revision {p.weather_revision})"


def across_weather_loops(trained_on: str | Profile, run_on: str | Profile, names=None,
                         progress: bool = True) -> dict[str, dict]:
    """Closed loops of chapter 10's zero-shot configurations trained on ``trained_on``'s sources, run on
    ``run_on``'s targets in its weather.

    Parameters
    ----------
    trained_on, run_on : str or Profile
        The profiles whose models and whose targets are used (the same profile: chapter 10's own loops,
        run again under this stage's keys). They must share targets, loop and chapter 10 plan.
    names : sequence of str, optional
        Lever names of the profiles' chapter 10 (default: all zero-shot levers).

    Returns
    -------
    dict
        ``{lever name: {seed, or None for an ensemble: LoopResult}}``; the loops are stored under
        ``run_on``'s artifacts, keyed by the models' files and the training profile's data settings,
        and run in one batch.
    """
    pt, pr = get_profile(trained_on), get_profile(run_on)
    check_pair(pt, pr, names)
    configs = lever_configurations(pt, names, progress=progress)
    plan = beyond_plan(pr)
    _, tgt = populations(pr)
    jobs = [CopyJob(loop_path(pr, f"across-{config_label(c.seed)}", c.lever.settings(),
                              [m.path.name for m in c.members], pt.settings(*DATA_SETTINGS), plan),
                    f"{c.lever.name} {config_label(c.seed)}", c) for c in configs]
    runs = batched_lever_loops(pr, jobs, lambda cs: f"trained on {pt.name}", tgt, lambda: target_weather(pr), pr.loop,
                               progress=progress, what=f"zero-shot MPCs trained on {pt.name}, run on {pr.name}")
    out: dict[str, dict] = {}
    for c, r in zip(configs, runs):
        out.setdefault(c.lever.name, {})[c.seed] = r
    return out


def across_weather_table(first: str | Profile, second: str | Profile, names=None, cells=None,
                         progress: bool = True) -> pd.DataFrame:
    """The 2 x 2 table: each configuration trained in each profile's weather and run in each, beside the
    run weather's oracle, linear MPC and PI. A configuration run in its own weather is chapter 10's loop
    (:func:`~vexcite.experiment.stages.beyond.lever_loops`, stored already where chapter 10 ran); the crossed
    cells are :func:`across_weather_loops`.

    Parameters
    ----------
    first, second : str or Profile
        Two profiles that differ only in their weather (e.g. ``paper-mlp-typical`` and ``paper-mlp``).
    names : sequence of str, optional
        The levers compared (default: every zero-shot lever of ``first``; a fine-tuned one uses the
        target's data and is no zero-shot cell).
    cells : sequence of (trained, run), optional
        Compute only these cells (pairs of the two profiles or their names; default: all four), with the
        baselines of their run weathers.
    progress : bool
        Show progress.

    Returns
    -------
    pandas.DataFrame
        One row per (trained in, run in, configuration): ``cell`` (:func:`across_cell`),
        ``trained_in``, ``run_in`` (the weathers, as text),
        ``configuration`` (lever name; baselines by their label with ``trained_in`` "-"), ``runs`` (seeds,
        or 1 for an ensemble or a baseline), ``cost`` (per target, mean over runs), and against the run
        weather's oracle: ``above_oracle_pct`` with ``low``/``high`` (95 % interval over targets and seeds),
        ``median_pct``, ``worst_target``, ``worst_pct``; against its PI: ``vs_pi_pct`` (positive: cheaper)
        and ``wins_vs_pi`` (targets); and why (mean over the runs, empty for a baseline): ``response_ratio``
        (the model's 12-h response to a heating step over the plant's, on the run weather's targets'
        December windows), ``acausal_sensitivity`` (of the prediction to later inputs) and ``bias_15min``
        [K] (the 15-min prediction error on its own closed-loop log), as chapter 10 computes them
        (:func:`~vexcite.experiment.stages.beyond_tables.diagnose`).
    """
    a, b = get_profile(first), get_profile(second)
    if names is None:  # every zero-shot lever (fine-tuning uses the target's data: not a zero-shot cell)
        names = [lv.name for lv in a.beyond.levers if not lv.finetune]
    chosen = _chosen_cells(a, b, cells)
    rows = []
    models = {q.name: lever_models(q, progress=progress, names=names)
              for q in (a, b) if any(t == q.name for t, _ in chosen)}
    for run in (a, b):
        if not any(r == run.name for _, r in chosen):
            continue
        windows = diagnostic_windows(run)
        base = {k: closed_loop(run, k, progress=progress) for k in BASELINES_ACROSS}
        per = {k: loop_totals(r, run.loop.weights) for k, r in base.items()}
        ids = list(base["oracle"].ids)
        for k in BASELINES_ACROSS:
            rows.append({"cell": across_cell(None, run),
                         **_row("-", _weather_of(run), controller_spec(k).label, per[k][:, None], per, ids)})
        for trained in (a, b):  # a model in its own weather: chapter 10's loops (the same models, targets, weather)
            if (trained.name, run.name) not in chosen:
                continue
            loops = (lever_loops(run, progress=progress, names=names) if trained is run
                     else across_weather_loops(trained, run, names, progress=progress))
            specs = {lv.name: lv for lv in levers_named(trained, list(loops))}
            for lever, by_seed in loops.items():
                tot = pd.DataFrame({s: loop_totals(r, run.loop.weights) for s, r in by_seed.items()}).to_numpy()
                row = {"cell": across_cell(trained, run), **_row(_weather_of(trained), _weather_of(run), lever, tot, per, ids)}
                members = models[trained.name][specs[lever].training]
                row.update(_diagnostics(trained, specs[lever], members, windows, by_seed))
                rows.append(row)
    return pd.DataFrame(rows)


def _chosen_cells(a: Profile, b: Profile, cells) -> list[tuple[str, str]]:
    """The cells asked for, as (trained, run) profile names (all four where ``cells`` is None)."""
    every = [(t.name, r.name) for r in (a, b) for t in (a, b)]
    if cells is None:
        return every
    if isinstance(cells, (str, bytes)) or not hasattr(cells, "__iter__"):
        raise TypeError(f"cells must be a sequence of (trained, run) pairs, got {cells!r}")
    out = []
    for c in cells:
        if not isinstance(c, (tuple, list)) or len(c) != 2:
            raise ValueError(f"cells: each cell is a pair (trained, run), got {c!r}")
        pair = tuple(x.name if isinstance(x, Profile) else x for x in c)
        if pair not in every:
            raise ValueError(f"cells: {pair!r} is not a cell of the table across {a.name!r} and {b.name!r}; "
                             f"allowed: {every}")
        out.append(pair)
    if not out:
        raise ValueError("cells: name at least one cell (trained, run), or leave it out for all four")
    return list(dict.fromkeys(out))


def _diagnostics(trained: Profile, lever, members: dict, windows, by_seed: dict) -> dict:
    """Chapter 10's diagnostics of a configuration's runs in one cell, averaged over the runs: each run's
    predictor (one seed's model, or the ensemble of the lever's seeds) on the run weather's windows and
    on its own closed-loop log."""
    from vexcite.models import EnsembleMLP

    found = []
    for seed, r in by_seed.items():
        seeds = lever_seeds(trained, lever) if seed is None else [int(seed)]
        m = EnsembleMLP([[members[s].model for s in seeds]])
        found.append(diagnose(m, windows.lookback, windows.future_weather, windows.true_response, r))
    d = pd.DataFrame(found)
    return {"response_ratio": float((d.response_12h / d.true_12h).mean()),
            "acausal_sensitivity": float(d.acausal_sensitivity.mean()), "bias_15min": float(d.bias_15min.mean())}


def _row(trained: str, run: str, name: str, tot, per: dict, ids: list) -> dict:
    """One row of :func:`across_weather_table`: ``tot`` (targets, runs) against the run weather's baselines."""
    vs_oracle = compare(per["oracle"], tot, ids=ids)
    vs_pi = compare(per["pi"], tot, ids=ids)
    return {"trained_in": trained, "run_in": run, "configuration": name, "runs": int(tot.shape[1]),
            "cost": float(tot.mean()), "above_oracle_pct": -100 * vs_oracle.improvement,
            "low": -100 * vs_oracle.high, "high": -100 * vs_oracle.low, "median_pct": -100 * vs_oracle.median,
            "worst_target": vs_oracle.worst_target, "worst_pct": -100 * vs_oracle.worst,
            "vs_pi_pct": 100 * vs_pi.improvement, "wins_vs_pi": vs_pi.wins}


def across_weather_sentences(table: pd.DataFrame) -> list[str]:
    """One sentence per cell of :func:`across_weather_table`'s table (a configuration trained in one weather
    and run in one): its gap to the run weather's oracle with the interval, the median and worst target,
    against PI, and what changes from the model's own weather (the diagonal) to the other."""
    cells = table[table.trained_in != "-"]
    own = {(r.configuration, r.run_in): r for r in cells.itertuples() if r.trained_in == r.run_in}
    out = []
    for r in cells.itertuples():
        text = (f"{r.configuration}, trained on {r.trained_in} and run on {r.run_in} ({r.runs} run"
                f"{'s' if r.runs > 1 else ''}): {r.above_oracle_pct:+.1f} % above the oracle (95 % interval "
                f"{r.low:+.1f} to {r.high:+.1f} %), median target {r.median_pct:+.1f} %, worst {r.worst_target} "
                f"at {r.worst_pct:+.1f} %; {r.vs_pi_pct:+.1f} % against PI, cheaper on {r.wins_vs_pi} targets")
        why = (f"its 12-h response to a heating step is {r.response_ratio:.2f} of the plant's, its acausal "
               f"sensitivity {r.acausal_sensitivity:.3f}, its 15-min bias {r.bias_15min:+.3f} K")
        home = own.get((r.configuration, r.run_in))
        if home is not None and r.trained_in != r.run_in:
            text += (f"; a model trained in the run weather itself is {home.above_oracle_pct:+.1f} % above the oracle, "
                     f"so the other weather's training costs {r.above_oracle_pct - home.above_oracle_pct:+.1f} points. "
                     f"Why: {why} (trained in the run weather: {home.response_ratio:.2f}, "
                     f"{home.acausal_sensitivity:.3f}, {home.bias_15min:+.3f} K)")
        else:
            text += f". Why: {why}"
        out.append(text + ".")
    return out
