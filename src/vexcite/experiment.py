"""Profiles, the artifact store and the stage functions the notebooks call.

A *profile* is a frozen dataclass of every setting an experiment depends on; three are defined:

- ``smoke``: tiny and fast, for CI (it checks that everything runs, not the paper's numbers);
- ``quick``: the default book, on 2 CPU cores, with documented reductions;
- ``paper``: the paper's full protocol.

Artifacts (tables as CSV, figures as PNG, populations) live under
``data/artifacts/<profile>/`` (override the root with the environment variable
``VEXCITE_ARTIFACTS``) and are written atomically (temporary file, then rename).

This is the only module that knows about profiles and files on disk.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.buildings import source_population, target_population
from vexcite.datasets import DatasetError, DatasetSettings, generate_source_data, load_dataset, save_dataset
from vexcite.excitation import SCHEMES, check_scheme
from vexcite.io import atomic_write
from vexcite.models import ARCHS, PAPER_SETTINGS, ModelSettings, load_model, save_model
from vexcite.mpc.gradient import GradientSettings
from vexcite.mpc.loop import LoopSettings
from vexcite.training import TrainSettings
from vexcite.weather import synthetic_weather

__all__ = ["Profile", "PROFILES", "get_profile", "artifact_dir", "save_table", "save_figure",
           "populations", "source_weather", "target_weather", "repo_root", "source_datasets",
           "generalized_models", "TrainedModel", "ArchPlan", "TrainingPlan", "closed_loop",
           "NeuralMPCPlan", "MPCPlan", "CONTROLLERS", "neural_loops", "paper_table", "AppendixPlan",
           "weight_sweep", "ten_weeks", "zero_shot_evaluation"]


@dataclass(frozen=True)
class ArchPlan:
    """How one architecture is trained in a profile: model settings, training settings, seeds."""

    model: ModelSettings
    train: TrainSettings
    seeds: tuple[int, ...] = (0,)


def _paper_plan(arch: str, **train) -> ArchPlan:
    s, bs, lr = PAPER_SETTINGS[arch]
    seeds = train.pop("seeds", (0,))
    return ArchPlan(s, TrainSettings(batch_size=bs, lr=lr, **train), tuple(seeds))


@dataclass(frozen=True)
class TrainingPlan:
    """The training plan of the 12 generalized models (4 schemes x 3 architectures)."""

    mlp: ArchPlan = field(default_factory=lambda: _paper_plan("mlp", epochs=100, patience=10, seeds=(0, 1, 2, 3, 4)))
    lstm: ArchPlan = field(default_factory=lambda: _paper_plan("lstm", epochs=100, patience=10, seeds=(0, 1, 2, 3, 4)))
    transformer: ArchPlan = field(default_factory=lambda: _paper_plan("transformer", epochs=100, patience=10,
                                                                      seeds=(0, 1, 2, 3, 4)))

    def get(self, arch: str) -> ArchPlan:
        if arch not in ARCHS:
            raise ValueError(f"arch must be one of {list(ARCHS)}, got {arch!r}")
        return getattr(self, arch)


def _smoke_plan() -> TrainingPlan:
    tiny = TrainSettings(batch_size=64, lr=3e-3, epochs=2, patience=2, stride=48, val_stride=96)
    return TrainingPlan(
        mlp=ArchPlan(ModelSettings("mlp", hidden=16, layers=2), tiny),
        lstm=ArchPlan(ModelSettings("lstm", hidden=16, layers=1), tiny),
        transformer=ArchPlan(ModelSettings("transformer", hidden=16, layers=1, heads=2), tiny),
    )


def _quick_plan() -> TrainingPlan:
    return TrainingPlan(
        mlp=_paper_plan("mlp", epochs=16, patience=4, stride=4, val_stride=8, seeds=(0, 1, 2)),
        lstm=_paper_plan("lstm", epochs=2, patience=2, stride=768, val_stride=1536, seeds=(0, 1, 2)),
        transformer=_paper_plan("transformer", epochs=2, patience=2, stride=768, val_stride=1536,
                                seeds=(0, 1, 2)),
    )


@dataclass(frozen=True)
class NeuralMPCPlan:
    """How the neural MPC of one architecture runs in a profile (reductions for slow models)."""

    gradient: GradientSettings = field(default_factory=GradientSettings)
    #: evaluate on the first ``n_targets`` targets only (None: all)
    n_targets: int | None = None
    #: end of the evaluation period (None: the loop's end)
    end: str | None = None


@dataclass(frozen=True)
class MPCPlan:
    mlp: NeuralMPCPlan = field(default_factory=NeuralMPCPlan)
    lstm: NeuralMPCPlan = field(default_factory=NeuralMPCPlan)
    transformer: NeuralMPCPlan = field(default_factory=NeuralMPCPlan)

    def get(self, arch: str) -> NeuralMPCPlan:
        return getattr(self, arch)


@dataclass(frozen=True)
class AppendixPlan:
    """Appendix experiments: the weight sweep (B) and the ten-week run (E)."""

    weight_pairs: tuple[tuple[float, float], ...] = ((1, 1), (10, 1), (100, 1), (1, 10), (1, 100))
    #: end of the weight sweep's period (None: the loop's end, i.e. all of January)
    sweep_end: str | None = None
    tenweek_end: str = "2025-03-12"
    mlp_seed: int = 0
    #: optimiser of the MLP MPC in both experiments (None: the profile's MLP plan)
    gradient: GradientSettings | None = None


@dataclass(frozen=True)
class Profile:
    """Settings of one experiment profile (SPEC §1-§4 defaults)."""

    name: str
    #: number of source buildings drawn from the 450-point grid, and the seed of the draw
    n_sources: int = 64
    source_seed: int = 0
    #: number of target buildings drawn from the 144-point grid, and the seed of the draw
    n_targets: int = 32
    target_seed: int = 1
    #: base seed of the weather generator; the weather-year indices of winter A (training),
    #: winter B (validation) and the target year
    weather_seed: int = 0
    source_weather_years: tuple[int, int] = (0, 1)
    target_weather_year: int = 2
    #: source-data generation (SPEC §3, §4)
    dataset: DatasetSettings = DatasetSettings()
    #: training of the generalized models (SPEC §5, Appendix A)
    training: TrainingPlan = field(default_factory=TrainingPlan)
    #: the closed loop on the targets (period, weights) and the neural MPC per architecture
    loop: LoopSettings = field(default_factory=LoopSettings)
    mpc: MPCPlan = field(default_factory=MPCPlan)
    appendix: AppendixPlan = field(default_factory=AppendixPlan)
    #: chapter 1: generated years averaged when comparing the generator with the city figures
    weather_check_years: int = 20
    #: chapter 1: buildings shown in the January trajectories
    demo_buildings: int = 4
    #: reductions against the paper's protocol, listed on the reproducibility page
    reductions: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def key(self, *fields: str) -> str:
        """Short hash of the named settings (all if none): keys artifacts to what they depend on."""
        d = self.to_dict()
        d = {k: d[k] for k in (fields or sorted(d)) if k != "name"}
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


PROFILES: dict[str, Profile] = {
    "smoke": Profile("smoke", n_sources=8, n_targets=4, weather_check_years=2, demo_buildings=2,
                     training=_smoke_plan(),
                     loop=LoopSettings(warmup_start="2024-12-15", end="2025-01-03"),
                     mpc=MPCPlan(*(NeuralMPCPlan(GradientSettings(iterations=10)) for _ in range(3))),
                     appendix=AppendixPlan(tenweek_end="2025-01-08"),
                     reductions=("8 source buildings instead of 64",
                                 "weather check over 2 generated years instead of 20",
                                 "tiny models (hidden 16, 1-2 layers), 2 epochs on every 48th window, one seed",
                                 "4 targets, closed loop 1-2 January after a 17-day warm-up, "
                                 "10 optimiser iterations", "'ten weeks' are one week")),
    "quick": Profile("quick", weather_check_years=10, training=_quick_plan(),
                     mpc=MPCPlan(lstm=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=4, end="2025-01-02"),
                                 transformer=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=4,
                                                           end="2025-01-02")),
                     appendix=AppendixPlan(sweep_end="2025-01-15", gradient=GradientSettings(iterations=50)),
                     reductions=("weather check over 10 generated years instead of 20",
                                 "MLPs: every 4th training window (stride 4), at most 16 epochs, patience 4, "
                                 "3 seeds instead of 5",
                                 "LSTMs and Transformers: every 768th training window (every 1536th for "
                                 "validation), at most 2 epochs, 3 seeds instead of 5",
                                 "LSTM and Transformer MPC: 10 warm-started iterations instead of 200, "
                                 "the first 4 targets, 1 January only",
                                 "weight sweep (Appendix B) over 1-14 January; weight sweep and ten-week run "
                                 "(Appendix E): 50 warm-started MLP iterations instead of 200")),
    "paper": Profile("paper"),
}


def get_profile(profile: str | Profile) -> Profile:
    """The :class:`Profile` called ``profile`` (or ``profile`` itself); clear error otherwise."""
    if isinstance(profile, Profile):
        return profile
    if not isinstance(profile, str):
        raise TypeError(f"profile must be a string naming one of {sorted(PROFILES)}, got "
                        f"{type(profile).__name__} {profile!r}")
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; choose one of {sorted(PROFILES)}")
    return PROFILES[profile]


def repo_root() -> Path:
    """The checkout this package is installed from (editable install), else the working directory."""
    here = Path(__file__).resolve().parents[2]
    if (here / "pyproject.toml").is_file():
        return here
    return Path.cwd()


def artifact_dir(profile: str | Profile) -> Path:
    """``data/artifacts/<profile>/`` (created)."""
    p = get_profile(profile)
    root = Path(os.environ.get("VEXCITE_ARTIFACTS", repo_root() / "data" / "artifacts"))
    d = root / p.name
    d.mkdir(parents=True, exist_ok=True)
    return d


def save_table(df: pd.DataFrame, name: str, profile: str | Profile, *, index: bool = False) -> Path:
    """Write a table as ``<artifacts>/<profile>/<name>.csv`` atomically; returns the path."""
    path = artifact_dir(profile) / f"{name}.csv"
    return atomic_write(path, lambda p: df.to_csv(p, index=index))


def save_figure(fig, name: str, profile: str | Profile, *, dpi: int = 110) -> Path:
    """Stamp the figure with its profile and write ``<artifacts>/<profile>/<name>.png`` atomically."""
    p = get_profile(profile)
    fig.text(0.995, 0.005, f"vexcite · profile: {p.name}", ha="right", va="bottom", fontsize=7,
             color="0.45")
    path = artifact_dir(p) / f"{name}.png"
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png"))


# ---------------------------------------------------------------------------------------------
# Stages
# ---------------------------------------------------------------------------------------------
def populations(profile: str | Profile) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Source and target populations of the profile (saved with the results)."""
    p = get_profile(profile)
    src = source_population(p.n_sources, seed=p.source_seed)
    tgt = target_population(p.n_targets, seed=p.target_seed)
    save_table(src, "population_sources", p)
    save_table(tgt, "population_targets", p)
    return src, tgt


def source_weather(profile: str | Profile, winter: str) -> dict[str, pd.DataFrame]:
    """Weather frames of the source cities for winter ``"A"`` (training) or ``"B"`` (validation)."""
    from vexcite.buildings import SOURCE_GRID

    p = get_profile(profile)
    if winter not in ("A", "B"):
        raise ValueError(f"winter must be 'A' (training) or 'B' (validation), got {winter!r}")
    year = p.source_weather_years[0 if winter == "A" else 1]
    return {c: synthetic_weather(c, year, p.weather_seed) for c in SOURCE_GRID["city"]}


def target_weather(profile: str | Profile) -> dict[str, pd.DataFrame]:
    """Weather frames of the target cities in the evaluation year."""
    from vexcite.buildings import TARGET_GRID

    p = get_profile(profile)
    return {c: synthetic_weather(c, p.target_weather_year, p.weather_seed) for c in TARGET_GRID["city"]}


def source_datasets(profile: str | Profile, schemes=SCHEMES, progress: bool = True) -> dict[str, pd.DataFrame]:
    """The source dataset of each scheme, generated once per profile and settings, then loaded.

    Files: ``<artifacts>/<profile>/datasets/<scheme>-<key>.parquet``, ``key`` hashing the settings
    the data depend on (population, weather, dataset settings). A file that is incomplete or was made
    with other settings is regenerated.
    """
    p = get_profile(profile)
    schemes = [check_scheme(s) for s in ([schemes] if isinstance(schemes, str) else schemes)]
    key = p.key("n_sources", "source_seed", "weather_seed", "source_weather_years", "dataset")
    d = artifact_dir(p) / "datasets"
    out, todo = {}, []
    for s in schemes:
        path = d / f"{s}-{key}.parquet"
        if not path.is_file():
            todo.append(s)
            continue
        try:
            out[s] = load_dataset(path, scheme=s, settings=p.dataset)
        except DatasetError as e:  # corrupt or foreign: never silently overwritten
            raise DatasetError(f"{e}. The artifact store holds a corrupt or foreign file at {path}; "
                               "delete it to have it recomputed") from None
    if todo:
        src, _ = populations(p)
        fresh = generate_source_data(src, source_weather(p, "A"), source_weather(p, "B"), schemes=todo,
                                     settings=p.dataset, progress=progress)
        for s, df in fresh.items():
            save_dataset(df, d / f"{s}-{key}.parquet")
            out[s] = load_dataset(d / f"{s}-{key}.parquet", scheme=s, settings=p.dataset)
    return {s: out[s] for s in schemes}


@dataclass
class TrainedModel:
    """A trained generalized model of the experiment and its training record."""

    scheme: str
    arch: str
    seed: int
    model: object
    log: list
    best_epoch: int
    best_val: float
    seconds: float
    path: Path


def generalized_models(profile: str | Profile, schemes=SCHEMES, archs=ARCHS, seeds=None,
                       progress: bool = True) -> dict[tuple[str, str, int], TrainedModel]:
    """The generalized models (scheme x architecture x seed), trained once per profile and settings.

    A model file ``<artifacts>/<profile>/models/<scheme>-<arch>-s<seed>-<key>.pt`` is keyed by the
    dataset and training settings. The MLPs still to train are trained together as one stacked
    network (:func:`vexcite.training.train_stacked`: each model exactly as if alone); LSTMs and
    Transformers one by one. An interrupted training resumes from its ``.ckpt`` file.
    ``seeds``: restrict to these seeds (default: all of the plan).
    """
    from vexcite.datasets import WindowDataset
    from vexcite.training import train, train_stacked

    p = get_profile(profile)
    schemes = [check_scheme(s) for s in ([schemes] if isinstance(schemes, str) else schemes)]
    archs = [archs] if isinstance(archs, str) else list(archs)
    data_key = p.key("n_sources", "source_seed", "weather_seed", "source_weather_years", "dataset")
    d = artifact_dir(p) / "models"
    out = {}
    data = None

    def extra_of(r, tr, va, ts, **more):
        return {"log": r.log, "best_epoch": r.best_epoch, "best_val": r.best_val, "seconds": r.seconds,
                "n_train_windows": len(tr), "n_val_windows": len(va), "train_settings": ts.to_dict(), **more}

    for arch in archs:
        plan = p.training.get(arch)
        todo = []
        for scheme in schemes:
            for seed in (plan.seeds if seeds is None else [s for s in plan.seeds if s in seeds]):
                ts = TrainSettings(**{**plan.train.to_dict(), "seed": int(seed)})
                key = hashlib.sha256(json.dumps([data_key, plan.model.to_dict(), ts.to_dict()],
                                                sort_keys=True).encode()).hexdigest()[:12]
                path = d / f"{scheme}-{arch}-s{seed}-{key}.pt"
                if not path.is_file():
                    todo.append((scheme, int(seed), ts, path))
                out[(scheme, arch, int(seed))] = path
        if todo:
            if data is None:
                data = source_datasets(p, progress=progress)
            sets = [(WindowDataset(data[sc], "A", stride=ts.stride), WindowDataset(data[sc], "B", stride=ts.val_stride), ts)
                    for sc, _, ts, _ in todo]
            if arch == "mlp" and len(todo) > 1 and not plan.model.dropout:
                gkey = hashlib.sha256(json.dumps(sorted(str(t[3].name) for t in todo)).encode()).hexdigest()[:12]
                ck = d / f"mlp-group-{gkey}.ckpt"
                rs = train_stacked(plan.model, sets, checkpoint=ck, progress=progress,
                                   desc=f"{len(todo)} MLPs (stacked)")
                for (sc, seed, ts, path), r, (tr, va, _) in zip(todo, rs, sets):
                    save_model(r.model.cpu(), path, extra=extra_of(r, tr, va, ts, trained_with=len(todo)))
                ck.unlink(missing_ok=True)
            else:
                for (sc, seed, ts, path), (tr, va, _) in zip(todo, sets):
                    ck = path.with_suffix(".ckpt")
                    r = train(plan.model, tr, va, ts, checkpoint=ck, progress=progress, desc=f"{arch}-{sc}-s{seed}")
                    save_model(r.model.cpu(), path, extra=extra_of(r, tr, va, ts))
                    ck.unlink(missing_ok=True)
    res = {}
    for (scheme, arch, seed), path in out.items():
        model, extra = load_model(path, p.training.get(arch).model)
        res[(scheme, arch, seed)] = TrainedModel(scheme, arch, seed, model, extra["log"], extra["best_epoch"],
                                                 extra["best_val"], extra["seconds"], path)
    return res


#: baseline controllers of the closed-loop stage; neural MPCs are named "mpc:<scheme>:<arch>:<seed>"
CONTROLLERS = ("pi", "oracle", "linear", "standard")


def _loop_path(p: Profile, controller: str, extra_key=()) -> Path:
    key_parts = [p.key("n_targets", "target_seed", "weather_seed", "target_weather_year", "loop"), controller,
                 *extra_key]
    key = hashlib.sha256(json.dumps(key_parts, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return artifact_dir(p) / "loops" / f"{controller.replace(':', '-')}-{key}.npz"


def _load_or_none(path: Path):
    from vexcite.mpc.loop import load_loop

    if not path.is_file():
        return None
    try:
        return load_loop(path)
    except ValueError as e:  # corrupt or foreign: never silently overwritten
        raise ValueError(f"{e}. The artifact store holds a corrupt or foreign file at {path}; "
                         "delete it to have it recomputed") from None


def _neural_setup(p: Profile, arch: str):
    plan = p.mpc.get(arch)
    _, tgt = populations(p)
    loop = p.loop
    if plan.n_targets is not None:
        tgt = tgt.iloc[: plan.n_targets]
    if plan.end is not None:
        loop = dataclasses.replace(loop, end=plan.end)
    return plan, tgt, loop


def closed_loop(profile: str | Profile, controller: str, progress: bool = True):
    """Closed-loop run of ``controller`` on the profile's targets, computed once and then loaded.

    ``controller``: ``"pi"``, ``"oracle"``, ``"linear"``, ``"standard"`` (standard operation through
    the period, the MAE test set) or ``"mpc:<scheme>:<arch>:<seed>"`` (gradient MPC through that
    generalized model, with the profile's plan for the architecture).
    """
    from vexcite.mpc.loop import (LinearMPC, OracleMPC, PIControl, StandardControl, run_closed_loop,
                                  save_loop)

    p = get_profile(profile)
    if not isinstance(controller, str):
        raise TypeError(f"controller must be a string, got {type(controller).__name__}")
    parts = controller.split(":")
    if parts[0] == "mpc":
        if len(parts) != 4:
            raise ValueError(f"neural controller must be 'mpc:<scheme>:<arch>:<seed>', got {controller!r}")
        scheme, arch, seed = check_scheme(parts[1]), parts[2], int(parts[3])
        return neural_loops(p, arch, schemes=[scheme], seeds=[seed], progress=progress)[(scheme, seed)]
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; use one of {list(CONTROLLERS)} or "
                         "'mpc:<scheme>:<arch>:<seed>'")
    path = _loop_path(p, controller)
    hit = _load_or_none(path)
    if hit is not None:
        return hit
    _, tgt = populations(p)
    loop = p.loop
    ctrl = {"pi": PIControl, "oracle": lambda: OracleMPC(loop.weights),
            "linear": lambda: LinearMPC(loop.weights), "standard": StandardControl}[controller]()
    res = run_closed_loop(tgt, target_weather(p), ctrl, loop, progress=progress)
    save_loop(res, path)
    return _load_or_none(path)


def neural_loops(profile: str | Profile, arch: str, schemes=SCHEMES, seeds=None,
                 progress: bool = True) -> dict:
    """Closed loops of the neural MPC for several generalized models of one architecture.

    All models that are not cached yet run together in one batch: the targets are simulated once
    per model and a stacked predictor (:func:`vexcite.models.stack_models`) serves every
    (model, target) row of one gradient-MPC tensor. Returns ``{(scheme, seed): LoopResult}``.
    """
    from vexcite.models import stack_models
    from vexcite.mpc.loop import NeuralMPC, run_closed_loop, save_loop, split_copies

    p = get_profile(profile)
    plan, tgt, loop = _neural_setup(p, arch)
    schemes = [check_scheme(s) for s in ([schemes] if isinstance(schemes, str) else schemes)]
    seeds = list(p.training.get(arch).seeds) if seeds is None else [int(s) for s in seeds]
    models = generalized_models(p, schemes=schemes, archs=[arch], seeds=seeds, progress=progress)
    out, todo = {}, []
    for s in schemes:
        for seed in seeds:
            tm = models[(s, arch, seed)]
            path = _loop_path(p, f"mpc:{s}:{arch}:{seed}", (tm.path.name, asdict_safe(plan)))
            hit = _load_or_none(path)
            if hit is None:
                todo.append((s, seed, tm, path))
            else:
                out[(s, seed)] = hit
    if todo:
        stacked = stack_models([t[2].model for t in todo])
        name = f"{arch} ({len(todo)} models)"
        ctrl = NeuralMPC(stacked, loop.weights, plan.gradient, name=name)
        res = run_closed_loop(tgt, target_weather(p), ctrl, loop, progress=progress, copies=len(todo))
        parts = split_copies(res, len(todo), names=[f"{arch}-{s}-s{seed}" for s, seed, _, _ in todo])
        for (s, seed, _, path), part in zip(todo, parts):
            save_loop(part, path)
            out[(s, seed)] = _load_or_none(path)
    return {(s, seed): out[(s, seed)] for s in schemes for seed in seeds}


def asdict_safe(obj) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(obj), default=str))


def paper_table(name: str) -> pd.DataFrame:
    """The paper's reference values ``data/paper/<name>.csv`` (table3, table4, appendixB, appendixC,
    appendixD, headline, timings)."""
    path = repo_root() / "data" / "paper" / f"{name}.csv"
    if not path.is_file():
        avail = sorted(p.stem for p in path.parent.glob("*.csv"))
        raise FileNotFoundError(f"no paper table {name!r}; available: {avail}")
    return pd.read_csv(path)


def zero_shot_evaluation(profile: str | Profile, archs=ARCHS, progress: bool = True) -> pd.DataFrame:
    """Per (architecture, scheme, seed, target): costs of the neural MPC and the 1 h-ahead MAE on
    the standard-operation test set (1) and the model's own MPC log (2) (SPEC §7).

    Cached as ``<artifacts>/<profile>/zero_shot-<key>.csv``, keyed by the closed-loop files it reads.
    """
    from vexcite.evaluation import costs, prediction_mae, torch_predict_fn

    p = get_profile(profile)
    loops = {a: neural_loops(p, a, progress=progress) for a in archs}
    std = closed_loop(p, "standard", progress=progress)
    key = hashlib.sha256(json.dumps(sorted(
        f"{a}:{s}:{seed}:{r.controller}:{len(r.ids)}:{len(r.index)}:{float(np.nansum(r.T)):.6f}"
        for a, runs in loops.items() for (s, seed), r in runs.items())).encode()).hexdigest()[:12]
    path = artifact_dir(p) / f"zero_shot-{key}.csv"
    if path.is_file():
        return pd.read_csv(path)
    models = generalized_models(p, archs=list(archs), progress=progress)
    rows = []
    for arch, runs in loops.items():
        plan = p.mpc.get(arch)
        for (scheme, seed), r in runs.items():
            c = costs(r.T, r.u2, r.T_low, r.T_up, p.loop.weights)
            f = torch_predict_fn(models[(scheme, arch, seed)].model)
            n, K = len(r.ids), len(r.index)
            h_std = {k: v[:n] for k, v in std.history.items() if isinstance(v, np.ndarray)}
            mae1 = prediction_mae(f, h_std, std.k0, std.k0 + K)
            mae2 = prediction_mae(f, r.history, r.k0, r.k0 + K)
            rows += [{"arch": arch, "scheme": scheme, "seed": seed, "target": r.ids[i],
                      "total": c.total.iloc[i], "discomfort": c.discomfort.iloc[i], "heating": c.heating.iloc[i],
                      "mae_standard": mae1[i], "mae_mpc": mae2[i], "days": K / 96,
                      "iterations": plan.gradient.iterations, "seconds_per_step": r.seconds.mean(),
                      "batch_rows": r.extra.get("batch_rows", n), "fallbacks": r.fallbacks}
                     for i in range(n)]
    df = pd.DataFrame(rows)
    atomic_write(path, lambda t: df.to_csv(t, index=False))
    return df


def _cached_loop(p: Profile, name: str, key_extra, make):
    """Load the closed-loop result keyed by (profile keys, name, key_extra) or compute it with make()."""
    from vexcite.mpc.loop import save_loop

    path = _loop_path(p, name, key_extra)
    hit = _load_or_none(path)
    if hit is not None:
        return hit
    save_loop(make(), path)
    return _load_or_none(path)


def _appendix_plan(p: Profile) -> NeuralMPCPlan:
    plan = p.mpc.get("mlp")
    g = p.appendix.gradient
    return plan if g is None else dataclasses.replace(plan, gradient=g)


def weight_sweep(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """Appendix B: MLP-ramp and linear MPC under the weight pairs (w0, w1), w2 = 10 fixed.

    The MLP runs all pairs in one batch (one copy of the targets per pair, per-row weights).
    Returns one row per (method, w0, w1, target) with discomfort, heating, total and normalised cost
    under that run's own weights.
    """
    from vexcite.evaluation import costs
    from vexcite.models import stack_models
    from vexcite.mpc.loop import LinearMPC, NeuralMPC, run_closed_loop, split_copies
    from vexcite.mpc.objective import Weights

    p = get_profile(profile)
    ap = p.appendix
    _, tgt = populations(p)
    loop = p.loop if ap.sweep_end is None else dataclasses.replace(p.loop, end=ap.sweep_end)
    pairs = [tuple(map(float, w)) for w in ap.weight_pairs]
    W = target_weather(p)
    tm = generalized_models(p, schemes=["ramp"], archs=["mlp"], seeds=[ap.mlp_seed], progress=progress)
    tm = tm[("ramp", "mlp", ap.mlp_seed)]
    plan = _appendix_plan(p)
    rows = []

    def mlp_batch():
        ctrl = NeuralMPC(stack_models([tm.model] * len(pairs)), loop.weights, plan.gradient, name="MLP-ramp sweep")
        ctrl.mpc.row_weights = np.repeat(np.array([[w0, w1, 10.0] for w0, w1 in pairs]), len(tgt), axis=0)
        return run_closed_loop(tgt, W, ctrl, loop, progress=progress, copies=len(pairs))

    both = _cached_loop(p, "sweep:mlp", [tm.path.name, asdict_safe(plan), pairs, asdict_safe(loop)], mlp_batch)
    for (w0, w1), r in zip(pairs, split_copies(both, len(pairs))):
        c = costs(r.T, r.u2, r.T_low, r.T_up, Weights(w0, w1, 10.0))
        rows += [{"method": "MLP - Ramp", "w0": w0, "w1": w1, "target": r.ids[i], **c.iloc[i].to_dict()}
                 for i in range(len(r.ids))]
    for w0, w1 in pairs:
        wts = Weights(w0, w1, 10.0)
        r = _cached_loop(p, f"sweep:linear:{w0:g}:{w1:g}", [asdict_safe(loop)],
                         lambda: run_closed_loop(tgt, W, LinearMPC(wts), loop, progress=progress))
        c = costs(r.T, r.u2, r.T_low, r.T_up, wts)
        rows += [{"method": "Linear model", "w0": w0, "w1": w1, "target": r.ids[i], **c.iloc[i].to_dict()}
                 for i in range(len(r.ids))]
    return pd.DataFrame(rows)


def ten_weeks(profile: str | Profile, progress: bool = True) -> dict:
    """Appendix E: MLP-ramp, linear MPC and PI from 1 January for ten weeks (to 12 March)."""
    from vexcite.mpc.loop import LinearMPC, NeuralMPC, PIControl, run_closed_loop

    p = get_profile(profile)
    ap = p.appendix
    _, tgt = populations(p)
    loop = dataclasses.replace(p.loop, end=ap.tenweek_end)
    W = target_weather(p)
    tm = generalized_models(p, schemes=["ramp"], archs=["mlp"], seeds=[ap.mlp_seed], progress=progress)
    tm = tm[("ramp", "mlp", ap.mlp_seed)]
    plan = _appendix_plan(p)
    out = {}
    out["MLP - Ramp"] = _cached_loop(
        p, "tenweeks:mlp", [tm.path.name, asdict_safe(plan), asdict_safe(loop)],
        lambda: run_closed_loop(tgt, W, NeuralMPC(tm.model, loop.weights, plan.gradient, name="MLP-ramp"),
                                loop, progress=progress))
    out["Linear model"] = _cached_loop(p, "tenweeks:linear", [asdict_safe(loop)],
                                       lambda: run_closed_loop(tgt, W, LinearMPC(loop.weights), loop, progress=progress))
    out["PI controller"] = _cached_loop(p, "tenweeks:pi", [asdict_safe(loop)],
                                        lambda: run_closed_loop(tgt, W, PIControl(), loop, progress=progress))
    return out


def banner(profile: str | Profile) -> str:
    """One Markdown line naming the profile and its reductions (the top of every chapter)."""
    p = get_profile(profile)
    return (f"**Profile `{p.name}`** — reductions against the paper's protocol: "
            + ("; ".join(p.reductions) if p.reductions else "none"))
