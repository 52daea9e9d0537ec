"""Chapter 10, beyond the paper: the levers' data, models and closed loops.

A lever (:class:`vexcite.experiment.profiles.Lever`) changes how the generalized MLP is trained
(its :class:`~vexcite.experiment.profiles.TrainingConfig`) and/or how the MPC uses it. The tables of
the chapter are built in :mod:`vexcite.experiment.stages.beyond_tables`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd

from vexcite.buildings import source_population
from vexcite.checks import some_of
from vexcite.datasets import generate_source_data, save_dataset
from vexcite.excitation import SCHEMES, check_scheme
from vexcite.experiment.levers import PAPER_TRAINING, Lever, TrainingConfig
from vexcite.experiment.profiles import NeuralMPCPlan, Profile, get_profile
from vexcite.experiment.stages.loops import (CopyJob, batched_loops, closed_loop, loop_path, loop_signature,
                                             neural_loops, neural_setup)
from vexcite.experiment.stages.models import (DATA_SETTINGS, TARGET_SETTINGS, TrainedModel, TrainJob,
                                              generalized_models, populations, source_datasets, source_weather,
                                              stored_dataset, target_weather, train_models)
from vexcite.experiment.store import artifact_dir, artifact_key, cached
from vexcite.experiment.weather_files import typical_year_weather
from vexcite.progress import stage
from vexcite.weather import synthetic_weather

__all__ = ["beyond_plan", "grid_dataset", "extra_winters_dataset", "levers_named", "lever_seeds", "LeverGeometry",
           "lever_geometry",
           "lever_training_seeds", "lever_windows", "lever_models", "december_dataset", "finetuned_models",
           "trust_band", "TrustRegion", "LeverConfiguration", "lever_configurations", "lever_controller",
           "batched_lever_loops", "config_label", "is_chapter4_loop", "lever_loops", "TransformerLevers", "transformer_levers",
           "LSTM_AS_IT_IS", "TRANSFORMER_FAITHFUL", "CAUSAL_TRANSFORMER"]

#: the rows of chapter 10's architecture table besides the MLPs
LSTM_AS_IT_IS = "LSTM - Ramp (as it is)"
TRANSFORMER_FAITHFUL = "Transformer - Ramp (paper-faithful)"
CAUSAL_TRANSFORMER = "causal Transformer"


def beyond_plan(p: Profile) -> NeuralMPCPlan:
    """The neural-MPC plan of chapter 10's levers (the MLP plan with chapter 10's optimiser)."""
    plan = p.mpc.get("mlp")
    g = p.beyond.gradient
    return plan if g is None else dataclasses.replace(plan, gradient=g)


# ---------------------------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------------------------
def _ramp_dataset(p: Profile, name: str, key: str, make, settings) -> pd.DataFrame:
    return cached(artifact_dir(p) / "datasets" / f"{name}-{key}.parquet", make, save_dataset,
                  lambda path: stored_dataset(path, "ramp", settings))


def grid_dataset(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """The ramp scheme on every building of the 450-point source grid, winters A and B (the
    "more sources" lever); generated once, then loaded."""
    from vexcite.buildings import SOURCE_GRID, grid_frame

    p = get_profile(profile)
    n = len(grid_frame(SOURCE_GRID))

    def make():
        with stage(f"generate the ramp dataset of all {n} source buildings"):
            return generate_source_data(source_population(n, seed=p.source_seed), source_weather(p, "A"),
                                        source_weather(p, "B"), schemes=["ramp"], settings=p.dataset,
                                        progress=progress)["ramp"]

    key = artifact_key(p.settings("source_seed", "weather_seed", "weather_revision", "source_weather_years", "dataset"))
    return _ramp_dataset(p, f"grid{n}-ramp", key, make, p.dataset)


def extra_winters_dataset(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """The sources under new ramp signals (dataset seed + 1) in two further weather years
    (``beyond.extra_weather_years``), labelled winters "A" and "B" of this table; its "A" validates
    the "both winters" lever."""
    from vexcite.buildings import SOURCE_GRID

    p = get_profile(profile)
    settings = dataclasses.replace(p.dataset, seed=p.dataset.seed + 1)
    years = p.beyond.extra_weather_years

    def make():
        with stage("generate the sources' extra winters (ramp)"):
            src, _ = populations(p)
            if p.weather_dir is not None:  # the typical year is the only year there is
                w = [typical_year_weather(p.weather_dir, SOURCE_GRID["city"])] * 2
            else:
                w = [{c: synthetic_weather(c, y, p.weather_seed, revision=p.weather_revision) for c in SOURCE_GRID["city"]}
                     for y in years]
            return generate_source_data(src, w[0], w[1], schemes=["ramp"], settings=settings,
                                        progress=progress)["ramp"]

    key = artifact_key(p.settings("n_sources", "source_seed", "weather_seed", "weather_revision", "dataset"), list(years))
    return _ramp_dataset(p, "extra-winters-ramp", key, make, settings)


def levers_named(profile: str | Profile, names=None) -> tuple[Lever, ...]:
    """The profile's chapter-10 levers, or those called ``names`` (in the order of ``names``).

    Raises
    ------
    TypeError, ValueError
        If ``names`` is not a sequence of names, or names a lever the profile lacks (the message
        lists them).
    """
    p = get_profile(profile)
    levers = tuple(p.beyond.levers)
    if names is None:
        return levers
    names = some_of("names", names, [lv.name for lv in levers], f"profile {p.name!r}'s levers")
    by_name = {lv.name: lv for lv in levers}
    return tuple(by_name[n] for n in names)


def lever_seeds(p: Profile, lv: Lever) -> list[int]:
    """The seeds of the profile's MLP plan that lever ``lv`` uses."""
    seeds = [int(s) for s in p.training.mlp.seeds]
    if lv.seeds is not None and lv.seeds > len(seeds):
        raise ValueError(f"lever {lv.name!r} asks for {lv.seeds} seeds; the profile's MLP plan has {len(seeds)}")
    return seeds if lv.seeds is None else seeds[: lv.seeds]


def _budget_stride(n_series: int, free: int, stride: int, n: int) -> int:
    """The largest stride (searched from ``stride``) at which ``n_series`` series with ``free``
    steps beyond one window give at least ``n`` windows."""
    count = lambda st: n_series * (free // st + 1)  # noqa: E731
    s_ = stride
    while s_ > 1 and count(s_) < n:
        s_ -= 1
    while count(s_ + 1) >= n:
        s_ += 1
    if count(s_) < n:
        raise ValueError(f"{n_series} series hold {count(s_)} windows, fewer than the {n} of the paper-faithful "
                         "configuration")
    return s_


@dataclass(frozen=True)
class LeverGeometry:
    """Training and validation windows of a training configuration: the paper-faithful
    configuration's counts, taken at the largest strides that give them."""

    data: str
    winters: str
    #: stride between training windows [15-min steps] and their number
    train_stride: int
    n_train: int
    #: stride between validation windows [15-min steps] and their number
    val_stride: int
    n_val: int
    #: what validates: "winter B" or "third winter" (the extra winters' "A")
    validation: str


def lever_geometry(p: Profile, tc: TrainingConfig) -> LeverGeometry:
    """The windows of training configuration ``tc`` (arithmetic only, no data is read)."""
    from vexcite.buildings import SOURCE_GRID, grid_frame

    ts = p.training.mlp.train
    steps = int((pd.Timestamp(p.dataset.end) - pd.Timestamp(p.dataset.start)) / pd.Timedelta(minutes=15))
    free = steps - p.training.mlp.model.lookback - p.training.mlp.model.horizon
    n_tr = p.n_sources * (free // ts.stride + 1)
    n_va = p.n_sources * (free // ts.val_stride + 1)
    series = {"mix": len(SCHEMES) * p.n_sources, "grid": len(grid_frame(SOURCE_GRID))}.get(tc.data, p.n_sources)
    n_train_series = series * len(tc.winters)
    n_val_series = p.n_sources if tc.winters == "AB" else series
    return LeverGeometry(tc.data, tc.winters, _budget_stride(n_train_series, free, ts.stride, n_tr), n_tr,
                         _budget_stride(n_val_series, free, ts.val_stride, n_va), n_va,
                         "third winter" if tc.winters == "AB" else "winter B")


def _lever_frame(p: Profile, data: str, cache: dict) -> pd.DataFrame:
    from vexcite.datasets import mix_datasets

    if data not in cache:
        if data == "mix":
            cache["mix"] = mix_datasets(source_datasets(p, progress=False))
        elif data == "grid":
            cache["grid"] = grid_dataset(p)
        elif data == "extra":
            cache["extra"] = extra_winters_dataset(p)
        else:
            cache[data] = source_datasets(p, schemes=[check_scheme(data)], progress=False)[data]
    return cache[data]


def lever_training_seeds(profile: str | Profile, names=None) -> dict[TrainingConfig, list[int]]:
    """The seeds every training configuration (:attr:`Lever.training`) of the levers (all, or
    those called ``names``) needs."""
    p = get_profile(profile)
    need: dict[TrainingConfig, set] = {}
    for lv in levers_named(p, names):
        need.setdefault(lv.training, set()).update(lever_seeds(p, lv))
    return {tc: sorted(seeds) for tc, seeds in need.items()}


def lever_windows(p: Profile, tc: TrainingConfig, cache: dict, n_train: int | None = None,
                  n_val: int | None = None):
    """(training set, validation set) of training configuration ``tc`` (see :func:`lever_geometry`);
    ``n_train``/``n_val``: fewer windows than the geometry's (benchmarks). ``cache`` (a dict) keeps
    the frames and window sets between calls."""
    from vexcite.windows import WindowDataset

    g = lever_geometry(p, tc)
    n_tr, n_va = min(g.n_train, n_train or g.n_train), min(g.n_val, n_val or g.n_val)

    def windows(data, split, stride, n):  # one object (one table in the stacked gather) per selection
        k = ("windows", data, split, stride, n)
        if k not in cache:
            cache[k] = WindowDataset(_lever_frame(p, data, cache), split, stride=stride, n_windows=n)
        return cache[k]

    tr = windows(tc.data, tc.winters, g.train_stride, n_tr)
    va = (windows("extra", "A", g.val_stride, n_va) if tc.winters == "AB"
          else windows(tc.data, "B", g.val_stride, n_va))
    if (len(tr), len(va)) != (n_tr, n_va):
        raise RuntimeError(f"lever data of {tc}: {len(tr)}/{len(va)} windows, expected {n_tr}/{n_va}")
    return tr, va


# ---------------------------------------------------------------------------------------------
# Models
# ---------------------------------------------------------------------------------------------
def lever_models(profile: str | Profile, progress: bool = True,
                 names=None, seeds=None) -> dict[TrainingConfig, dict[int, TrainedModel]]:
    """The MLPs of the levers (all, or those called ``names``), one per (training configuration,
    seed): ``{config: {seed: model}}``; ``seeds``: only these seeds of the levers' (default: all).

    The paper-faithful configuration is the chapter-3 MLP-ramp (same files). The others train
    with the profile's MLP plan plus their levers, on the paper-faithful configuration's number of
    training and validation windows (so they all fit one batch); all of them together as one
    stacked network (:func:`vexcite.training.train_stacked`, each member as if alone, though a
    member's float32 bits can depend on the stack it was trained in).

    Raises
    ------
    ValueError
        If ``seeds`` names a seed none of the levers uses.
    """
    p = get_profile(profile)
    need = lever_training_seeds(p, names)
    if seeds is not None:
        every = sorted({s for ss in need.values() for s in ss})
        chosen = some_of("seeds", seeds, every, "the levers' seeds")
        need = {tc: [s for s in ss if s in chosen] for tc, ss in need.items()}
        need = {tc: ss for tc, ss in need.items() if ss}
    plan = p.training.mlp
    data = p.settings(*DATA_SETTINGS)
    d = artifact_dir(p) / "models"
    out: dict[TrainingConfig, dict] = {}
    jobs, owners = [], []
    cache: dict = {}
    for tc, tc_seeds in need.items():
        if tc == PAPER_TRAINING:
            gm = generalized_models(p, schemes=["ramp"], archs=["mlp"], seeds=tc_seeds, progress=progress)
            out[tc] = {s: gm[("ramp", "mlp", s)] for s in tc_seeds}
            continue
        out[tc] = {}
        ms = dataclasses.replace(plan.model, causal=tc.causal)
        g = lever_geometry(p, tc)
        extra_years = list(p.beyond.extra_weather_years) if tc.winters == "AB" else []
        for seed in tc_seeds:
            ts = dataclasses.replace(plan.train, seed=seed, stride=g.train_stride, val_stride=g.val_stride,
                                     input_noise=tc.input_noise, horizon_tau=tc.horizon_tau,
                                     acausal_penalty=tc.acausal_penalty)
            path = d / f"beyond-{tc.file_stem}-s{seed}-{artifact_key(data, g, ms, ts, extra_years)}.pt"
            jobs.append(TrainJob(path, tc.data, "mlp", seed, ms, ts, lambda tc=tc: lever_windows(p, tc, cache),
                                 extra={"data": dataclasses.asdict(g)}))
            owners.append(tc)
    for tc, tm in zip(owners, train_models(jobs, stacked=True, group="beyond", progress=progress)):
        out[tc][tm.seed] = tm
    return out


def december_dataset(profile: str | Profile) -> pd.DataFrame:
    """The targets' own December under standard operation (the linear MPC's fitting data), as a
    dataset table: winter "A" before ``beyond.finetune_split``, "B" from it (validation)."""
    p = get_profile(profile)
    r = closed_loop(p, "pi", progress=False)
    idx = pd.DatetimeIndex(r.history["index"])[: r.k0]
    split = pd.Timestamp(p.beyond.finetune_split)
    rows = []
    for i, bid in enumerate(r.ids):
        rows.append(pd.DataFrame({"id": bid, "winter": np.where(idx < split, "A", "B"), "time": idx,
                                  **{c: r.history[c][i, : r.k0] for c in ("T", "u", "T_out", "Q_dir", "Q_dif")}}))
    return pd.concat(rows, ignore_index=True)


def finetuned_models(profile: str | Profile, progress: bool = True) -> dict[int, list]:
    """Per seed (of the fine-tuning levers), one copy of the seed's MLP-ramp fine-tuned on each
    target's December (target order), all trained together (tiny data, so cheap):
    ``{seed: [MLPPredictor per target]}``. One model file per (seed, target)."""
    from vexcite.windows import WindowDataset

    p = get_profile(profile)
    plan = p.training.mlp
    b = p.beyond
    seeds = sorted({s for lv in b.levers if lv.finetune for s in lever_seeds(p, lv)})
    if not seeds:
        return {}
    base = lever_models(p, progress=progress, names=[lv.name for lv in b.levers if lv.finetune])[PAPER_TRAINING]
    dec = december_dataset(p)
    ids = list(dict.fromkeys(dec["id"]))
    ts0 = dataclasses.replace(plan.train, stride=1, val_stride=1, epochs=b.finetune_epochs, lr=b.finetune_lr)
    # the December comes from the PI loop's history: its signature keys the models (plant, physics, ...)
    pi = loop_signature(closed_loop(p, "pi", progress=False))
    key = artifact_key(sorted(base[s].path.name for s in seeds), ts0, b.finetune_split, p.settings(*TARGET_SETTINGS),
                       pi)
    d = artifact_dir(p) / "models"

    def windows(bid):
        df = dec[dec["id"] == bid]
        return WindowDataset(df, "A"), WindowDataset(df, "B")

    jobs = [TrainJob(d / f"finetuned-s{s}-t{i}-{key}.pt", "ramp", "mlp", s, plan.model,
                     dataclasses.replace(ts0, seed=s), lambda bid=bid: windows(bid), extra={"target": bid},
                     init=base[s].model)
            for s in seeds for i, bid in enumerate(ids)]
    models = train_models(jobs, stacked=True, group="finetuned", progress=progress)
    return {s: [tm.model for tm in models[k * len(ids):(k + 1) * len(ids)]] for k, s in enumerate(seeds)}


# ---------------------------------------------------------------------------------------------
# Zero-shot configurations and their closed loops
# ---------------------------------------------------------------------------------------------
def trust_band(profile: str | Profile, lv: Lever) -> tuple[float, float]:
    """The trust region's band of lever ``lv``: quantiles of the horizon means of u in its
    training data."""
    from vexcite.datasets import plan_mean_range

    p = get_profile(profile)
    return plan_mean_range(_lever_frame(p, lv.data, {}), lv.winters, quantiles=p.beyond.trust_quantiles)


class TrustRegion(NamedTuple):
    """The MPC trust region on the plan's horizon mean (weight 0: none)."""

    weight: float
    #: the band of horizon means of u [-]
    lo: float
    hi: float


class LeverConfiguration(NamedTuple):
    """One zero-shot MPC configuration of a lever."""

    lever: Lever
    #: the seed of its model, or None: the ensemble of the lever's seeds
    seed: int | None
    #: the models it predicts with (one, or the ensemble's members)
    members: list
    trust: TrustRegion


def config_label(seed: int | None) -> str:
    """The label of a configuration's seed in file names and keys ("ensemble" for None)."""
    return "ensemble" if seed is None else str(seed)


def lever_configurations(profile: str | Profile, names=None, progress: bool = True) -> list[LeverConfiguration]:
    """The zero-shot MPC configurations of chapter 10's levers (all, or those named ``names``):
    one per seed of a lever, or one for the lever's seeds together where it has ``ensemble``."""
    p = get_profile(profile)
    levers = [lv for lv in levers_named(p, names) if not lv.finetune]
    if names is not None and len(levers) < len(set(names)):
        raise ValueError(f"names must be zero-shot levers of profile {p.name!r} (not fine-tuned ones), got {list(names)!r}")
    if not levers:
        return []
    models = lever_models(p, progress=progress, names=[lv.name for lv in levers])
    out = []
    for lv in levers:
        per = models[lv.training]
        seeds = lever_seeds(p, lv)
        trust = TrustRegion(float(lv.trust), *(trust_band(p, lv) if lv.trust else (0.0, 1.0)))
        for seed in ([None] if lv.ensemble else seeds):
            out.append(LeverConfiguration(lv, seed, [per[s] for s in (seeds if seed is None else [seed])], trust))
    return out


def lever_controller(profile: str | Profile, configs: list[LeverConfiguration], name: str = "levers"):
    """One neural MPC for several lever configurations, one copy of the targets each.

    A configuration's objective is the mean of its members' objectives where its lever has
    ``scenarios``, and its rows get the lever's trust region where it has one; where the levers have
    an inner loop (all the same one: :func:`batched_lever_loops`) it is a
    :class:`~vexcite.mpc.cascade.CascadeMPC`, and a disturbance observer its gain (the same). Run it with ``copies=len(configs)``.
    """
    from vexcite.models import EnsembleMLP
    from vexcite.mpc.cascade import CascadeMPC
    from vexcite.mpc.loop import NeuralMPC

    p = get_profile(profile)
    plan = beyond_plan(p)
    ens = EnsembleMLP([[m.model for m in c.members] for c in configs], scenarios=[c.lever.scenarios for c in configs])
    trust_rows = (np.repeat(np.array([tuple(c.trust) for c in configs]), p.n_targets, axis=0)
                  if any(c.lever.trust for c in configs) else None)
    laws = {_loop_law(c.lever) for c in configs}
    if len(laws) > 1:
        raise ValueError(f"lever_controller: the configurations of one batch share their inner loop and observer, got "
                         f"{laws} (batched_lever_loops runs one batch per inner loop and observer)")
    ((inner, observer),) = laws
    mpc = NeuralMPC(ens, p.loop.weights, plan.gradient, name=name, trust_rows=trust_rows, observer_gain=observer)
    return mpc if inner is None else CascadeMPC(mpc, inner, name=name)


def _loop_law(lever: Lever) -> tuple:
    """What a batch of configurations must share: the lever's inner loop and disturbance observer."""
    return lever.inner, lever.observer


def batched_lever_loops(profile: str | Profile, jobs: list[CopyJob], name: str, targets, weather, loop, **kwargs) -> list:
    """:func:`~vexcite.experiment.stages.loops.batched_loops` of lever configurations (each job's
    ``spec`` a :class:`LeverConfiguration`): one batch of :func:`lever_controller` per inner loop and
    disturbance observer of the levers (a batch shares its loop law), the results in the jobs' order. ``name``: the
    controller's label; ``kwargs`` go to ``batched_loops``."""
    out: list = [None] * len(jobs)
    for law in dict.fromkeys(_loop_law(j.spec.lever) for j in jobs):
        idx = [i for i, j in enumerate(jobs) if _loop_law(j.spec.lever) == law]
        runs = batched_loops([jobs[i] for i in idx], lambda cs: lever_controller(profile, cs, name=name(cs)), targets,
                             weather, loop, **kwargs)
        for i, r in zip(idx, runs):
            out[i] = r
    return out


def is_chapter4_loop(p: Profile, c: LeverConfiguration) -> bool:
    """Whether configuration ``c``'s closed loop is chapter 4's MPC of its model: one seed's
    paper-faithful MLP-ramp, no MPC lever, and chapter 10's optimiser, targets and period those of
    chapter 4's MLP plan (as in ``paper-mlp``). Such a loop is chapter 4's file, not run again."""
    lv, plan = c.lever, p.mpc.get("mlp")
    return (c.seed is not None and lv.training == PAPER_TRAINING and not lv.trust and not lv.finetune
            and beyond_plan(p) == plan and plan.n_targets is None and plan.end is None)


def lever_loops(profile: str | Profile, progress: bool = True, names=None) -> dict[str, dict]:
    """Closed loops of every lever configuration (of all levers, or those called ``names``) on the
    headline's targets and period.

    ``{lever name: {seed or None (the ensemble): LoopResult}}``. All zero-shot configurations (each
    seed's model, or the mean of the seeds' models; objectives with or without the ensemble's
    scenarios and the trust region) share one MPC batch (:class:`vexcite.models.EnsembleMLP`); the
    fine-tuned models (one per target and seed) run as a second batch. A configuration that is
    chapter 4's loop (:func:`is_chapter4_loop`) is read from chapter 4's batch instead.
    """
    from vexcite.models import stack_models
    from vexcite.mpc.loop import NeuralMPC

    p = get_profile(profile)
    plan = beyond_plan(p)
    _, tgt = populations(p)
    loop = p.loop
    levers = levers_named(p, names)
    out: dict[str, dict] = {lv.name: {} for lv in levers}
    configs = lever_configurations(p, [lv.name for lv in levers if not lv.finetune], progress=progress)
    shared = [c for c in configs if is_chapter4_loop(p, c)]
    if shared:
        ch4 = neural_loops(p, "mlp", schemes=["ramp"], seeds=sorted({c.seed for c in shared}), progress=progress)
        for c in shared:
            out[c.lever.name][c.seed] = ch4[("ramp", c.seed)]
    own = [c for c in configs if not is_chapter4_loop(p, c)]
    jobs = [CopyJob(loop_path(p, f"beyond-{config_label(c.seed)}", c.lever.settings(), [m.path.name for m in c.members],
                              plan, [c.trust.lo, c.trust.hi] if c.lever.trust else None),
                    f"{c.lever.name} {config_label(c.seed)}", c) for c in own]
    runs = batched_lever_loops(p, jobs, lambda cs: f"levers ({len(cs)} configurations)", tgt, lambda: target_weather(p),
                               loop, progress=progress, what="chapter 10's zero-shot MPCs")
    for c, r in zip(own, runs):
        out[c.lever.name][c.seed] = r
    out = {lv.name: {c.seed: out[lv.name][c.seed] for c in configs if c.lever is lv} for lv in levers}
    fts: dict = {}

    def finetuned_controller(seeds):
        if not fts:
            fts.update(finetuned_models(p, progress=progress))
        return NeuralMPC(stack_models([m for s in seeds for m in fts[s]]), loop.weights, plan.gradient,
                         name="fine-tuned MLPs")

    for lv in levers:
        if not lv.finetune:
            continue
        seeds = lever_seeds(p, lv)
        jobs = [CopyJob(loop_path(p, f"beyond-finetuned-{s}", lv.settings(), plan, p.beyond.finetune_epochs,
                                  p.beyond.finetune_lr, p.beyond.finetune_split, p.training.mlp.train),
                        f"finetuned s{s}", s) for s in seeds]
        out[lv.name] = dict(zip(seeds, batched_loops(jobs, finetuned_controller, tgt, lambda: target_weather(p), loop,
                                                     progress=progress, what="fine-tuned MPCs")))
    return out


class TransformerLevers(NamedTuple):
    """The architecture comparison of chapter 10: ``{name: {seed: model}}`` and
    ``{name: {seed: LoopResult}}``."""

    models: dict
    loops: dict


def transformer_levers(profile: str | Profile, progress: bool = True) -> TransformerLevers:
    """The causal Transformer (causal attention mask) beside the paper-faithful LSTM and
    Transformer, all ramp-trained, with the profile's Transformer training and MPC plans. The MLP
    rows of chapter 10 are compared on the same targets and days by the caller."""
    from vexcite.windows import WindowDataset
    from vexcite.models import stack_models
    from vexcite.mpc.loop import NeuralMPC

    p = get_profile(profile)
    if not p.beyond.transformer:
        return TransformerLevers({}, {})
    plan_t = p.training.transformer
    seeds = [int(s) for s in plan_t.seeds][: p.beyond.transformer_seeds]
    gm = generalized_models(p, schemes=["ramp"], archs=["lstm", "transformer"], progress=progress)
    models = {LSTM_AS_IT_IS: {s: gm[("ramp", "lstm", s)].model for s in p.training.lstm.seeds},
              TRANSFORMER_FAITHFUL: {s: gm[("ramp", "transformer", s)].model for s in plan_t.seeds}}
    loops = {LSTM_AS_IT_IS: {s: r for (_, s), r in neural_loops(p, "lstm", schemes=["ramp"],
                                                                          progress=progress).items()},
             TRANSFORMER_FAITHFUL: {s: r for (_, s), r in neural_loops(
                 p, "transformer", schemes=["ramp"], progress=progress).items()}}
    data = p.settings(*DATA_SETTINGS)
    ms = dataclasses.replace(plan_t.model, causal=True)
    d = artifact_dir(p) / "models"
    cache: dict = {}

    def windows(ts):
        if "ramp" not in cache:
            cache["ramp"] = source_datasets(p, schemes=["ramp"], progress=progress)["ramp"]
        return WindowDataset(cache["ramp"], "A", stride=ts.stride), WindowDataset(cache["ramp"], "B",
                                                                                   stride=ts.val_stride)

    jobs = []
    for seed in seeds:
        ts = dataclasses.replace(plan_t.train, seed=seed)
        path = d / f"beyond-ramp-causal-transformer-s{seed}-{artifact_key(data, ms, ts)}.pt"
        jobs.append(TrainJob(path, "ramp", "transformer", seed, ms, ts, lambda ts=ts: windows(ts)))
    causal = dict(zip(seeds, train_models(jobs, stacked=False, group="causal transformer", progress=progress)))
    name = CAUSAL_TRANSFORMER
    models[name] = {s: tm.model for s, tm in causal.items()}
    mplan, tgt, loop = neural_setup(p, "transformer")
    jobs = [CopyJob(loop_path(p, f"beyond-transformer-{s}", causal[s].path.name, mplan), f"causal-transformer-s{s}",
                    causal[s].model) for s in seeds]
    runs = batched_loops(jobs, lambda ms_: NeuralMPC(stack_models(ms_), loop.weights, mplan.gradient,
                                                     name=f"causal transformer ({len(ms_)} models)"),
                         tgt, lambda: target_weather(p), loop, progress=progress, what="causal-Transformer MPC")
    loops[name] = dict(zip(seeds, runs))
    return TransformerLevers(models, loops)
