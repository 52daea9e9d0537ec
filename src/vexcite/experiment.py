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
from vexcite.io import atomic_write, optional_field, settings_dict
from vexcite.models import ARCHS, PAPER_SETTINGS, ModelSettings, load_model, save_model
from vexcite.mpc.gradient import GradientSettings
from vexcite.mpc.loop import LoopSettings
from vexcite.sim import PHYSICS_REVISION
from vexcite.training import TrainSettings
from vexcite.weather import read_epw, read_mos, synthetic_weather

__all__ = ["Profile", "PROFILES", "get_profile", "artifact_dir", "save_table", "save_figure",
           "populations", "source_weather", "target_weather", "repo_root", "source_datasets",
           "generalized_models", "TrainedModel", "ArchPlan", "TrainingPlan", "closed_loop",
           "NeuralMPCPlan", "MPCPlan", "CONTROLLERS", "neural_loops", "paper_table", "AppendixPlan",
           "weight_sweep", "ten_weeks", "zero_shot_evaluation", "Lever", "BeyondPlan", "lever_models",
           "lever_loops", "finetuned_models", "december_dataset", "beyond_evaluation", "default_levers",
           "grid_dataset", "extra_winters_dataset", "transformer_levers", "architecture_evaluation",
           "trust_band", "lever_training_seeds", "typical_year_weather", "weather_fingerprint",
           "WEATHER_DIR_ENV", "loop_path", "load_loop_or_none", "lever_seeds", "beyond_plan", "lever_key",
           "lever_configurations", "lever_controller", "ReferencePlan"]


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


#: the data a lever's MLP can be trained on besides one scheme's dataset
LEVER_DATA = ("mix", "grid")


@dataclass(frozen=True)
class Lever:
    """One configuration of the "beyond the paper" chapter: a generalized MLP built and used with
    some of the levers of issue 8 switched on (all off: the paper-faithful MLP-ramp).

    Training levers change the model (and so its file); MPC levers only how it is used. Every
    training configuration gets the paper-faithful one's number of training and validation
    windows (taken evenly from its larger data), so a data lever changes what the model sees, not
    how much it trains.
    """

    name: str
    #: source data: a scheme, "mix" (all four schemes' datasets together) or "grid" (the ramp
    #: scheme on every building of the 450-point source grid instead of the 64 drawn)
    data: str = "ramp"
    #: "A" (the paper: train on winter A, validate on B) or "AB" (train on both winters, validate
    #: on a third winter of the same sources)
    winters: str = "A"
    causal: bool = False
    input_noise: float = 0.0
    horizon_tau: float = 0.0
    acausal_penalty: float = 0.0
    #: MPC through the mean of the seeds' models instead of each seed's model
    ensemble: bool = False
    #: with ``ensemble``: the MPC objective is the mean of the members' objectives (the spread counts)
    scenarios: bool = False
    #: weight of the MPC trust region on the plan's horizon mean (0: none); its band is the
    #: ``BeyondPlan.trust_quantiles`` of the horizon means of u in the model's training data
    trust: float = 0.0
    #: fine-tune the seed's paper-faithful model on each target's own December data (not zero-shot)
    finetune: bool = False
    #: use the first ``seeds`` seeds of the profile's MLP plan (None: all)
    seeds: int | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"lever name must be a non-empty string, got {self.name!r}")
        if self.data not in SCHEMES + LEVER_DATA:
            raise ValueError(f"lever {self.name!r}: data must be one of {list(SCHEMES + LEVER_DATA)}, got {self.data!r}")
        if self.winters not in ("A", "AB"):
            raise ValueError(f"lever {self.name!r}: winters must be 'A' or 'AB', got {self.winters!r}")
        for k in ("input_noise", "horizon_tau", "acausal_penalty", "trust"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise ValueError(f"lever {self.name!r}: {k} must be a number >= 0, got {v!r}")
        if self.scenarios and not self.ensemble:
            raise ValueError(f"lever {self.name!r}: scenarios needs ensemble=True")
        if self.finetune and (self.training != PAPER_TRAINING or self.ensemble or self.trust):
            raise ValueError(f"lever {self.name!r}: finetune starts from the paper-faithful models; "
                             "it combines with no other lever")
        if self.seeds is not None and (not isinstance(self.seeds, int) or self.seeds < (2 if self.ensemble else 1)):
            raise ValueError(f"lever {self.name!r}: seeds must be None or an integer >= "
                             f"{2 if self.ensemble else 1}, got {self.seeds!r}")

    @property
    def training(self) -> tuple:
        """The training configuration: (data, winters, causal, input_noise, horizon_tau, acausal_penalty)."""
        return (self.data, self.winters, bool(self.causal), float(self.input_noise), float(self.horizon_tau),
                float(self.acausal_penalty))

    @property
    def paper_faithful(self) -> bool:
        return self.training == PAPER_TRAINING


PAPER_TRAINING = ("ramp", "A", False, 0.0, 0.0, 0.0)


def default_levers(screen_seeds: int | None = None, ensemble_seeds: int | None = None) -> tuple[Lever, ...]:
    """Chapter 10's levers; ``screen_seeds`` seeds (None: all) for those without an ensemble,
    ``ensemble_seeds`` members (None: all seeds) for the ensembles."""
    n, e = screen_seeds, ensemble_seeds
    return (
        Lever("MLP - Ramp (paper-faithful)", seeds=n),
        Lever("causal MLP", causal=True, seeds=n),
        Lever("mixed schemes", data="mix", seeds=n),
        Lever("causal, mixed schemes", data="mix", causal=True, seeds=n),
        Lever("450 sources (the whole grid)", data="grid", seeds=n),
        Lever("both winters", winters="AB", seeds=n),
        Lever("input noise", input_noise=0.1, seeds=n),
        Lever("horizon-weighted loss", horizon_tau=12.0, seeds=n),
        Lever("acausal-sensitivity penalty", acausal_penalty=10.0, seeds=n),
        Lever("trust region on the plan", trust=100.0, seeds=n),
        Lever("ensemble of the seeds", ensemble=True, seeds=e),
        Lever("ensemble, spread in the objective", ensemble=True, scenarios=True, seeds=e),
        Lever("causal ensemble", causal=True, ensemble=True, seeds=e),
        Lever("causal ensemble, spread in the objective", causal=True, ensemble=True, scenarios=True, seeds=e),
        Lever("causal, mixed schemes: ensemble, spread in the objective", data="mix", causal=True, ensemble=True,
              scenarios=True, seeds=e),
        Lever("fine-tuned on the target's December", finetune=True, seeds=n),
    )


@dataclass(frozen=True)
class BeyondPlan:
    """Chapter 10: the levers, evaluated on the headline's targets and period."""

    levers: tuple[Lever, ...] = field(default_factory=default_levers)
    #: optimiser of every lever's MPC, the paper-faithful control row included (None: the MLP plan)
    gradient: GradientSettings | None = None
    #: fine-tuning: epochs and learning rate on a target's December (1-24 train, 25-31 validation)
    finetune_epochs: int = 20
    finetune_lr: float = 3e-4
    finetune_split: str = "2024-12-25"
    #: trust region band: these quantiles of the horizon means of u in the training data
    trust_quantiles: tuple[float, float] = (0.01, 0.99)
    #: weather years of the sources' extra winters (the first validates the "both winters" lever)
    extra_weather_years: tuple[int, int] = (3, 4)
    #: the causal-Transformer comparison (trained and run with the profile's Transformer plans)
    transformer: bool = True
    #: seeds of the causal Transformer: the first n of the Transformer plan's (None: all)
    transformer_seeds: int | None = None


@dataclass(frozen=True)
class ReferencePlan:
    """Chapter 11: the paper's own simulator (the reference FMU) as the plant, beside the built-in one."""

    #: chapter 10's zero-shot configurations run on both plants (with chapter 10's MPC plan), beside
    #: PI, the oracle MPC and the linear MPC
    levers: tuple[str, ...] = ("MLP - Ramp (paper-faithful)",
                               "causal, mixed schemes: ensemble, spread in the objective")
    #: targets whose trajectories are drawn on both plants
    trajectory_targets: int = 2
    #: buildings off both grids (drawn within Table 1's ranges) for the open-loop check of the mapping
    check_buildings: int = 4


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
    #: chapter 10, beyond the paper
    beyond: BeyondPlan = field(default_factory=BeyondPlan)
    #: chapter 1: generated years averaged when comparing the generator with the city figures
    weather_check_years: int = 20
    #: chapter 1: buildings shown in the January trajectories
    demo_buildings: int = 4
    #: reductions against the paper's protocol, listed on the reproducibility page
    reductions: tuple[str, ...] = field(default=())
    #: a folder of typical-year weather files (``<City>.mos`` or ``<City>.epw``, e.g. a BuilDa
    #: clone's ``resources/weatherFiles``) used instead of the generator for sources (both winters:
    #: the same typical year, as in the paper) and targets; None: generated weather. The run option
    #: ``vexcite run --weather-dir DIR`` (environment variable ``VEXCITE_WEATHER_DIR``) sets it.
    weather_dir: str | None = optional_field(None)
    #: chapter 11, the paper's own simulator in the loop
    reference: ReferencePlan = field(default_factory=ReferencePlan)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def key(self, *fields: str) -> str:
        """Short hash of the named settings (all if none): keys artifacts to what they depend on.

        With ``weather_dir`` set, every key also holds the content hashes of its weather files (so
        results on real weather never mix with those on generated weather, nor with other files).
        Every key holds :data:`vexcite.sim.PHYSICS_REVISION`: results of older physics are recomputed.
        """
        d = self.to_dict()
        folder = d.pop("weather_dir", None)
        d = {k: d[k] for k in (fields or sorted(d)) if k != "name"}
        if folder is not None:
            d["weather_files"] = weather_fingerprint(folder)
        if PHYSICS_REVISION > 1:  # revision 1 keys stay those of the results made before the field
            d["physics_revision"] = PHYSICS_REVISION
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


PROFILES: dict[str, Profile] = {
    "smoke": Profile("smoke", n_sources=8, n_targets=4, weather_check_years=2, demo_buildings=2,
                     training=_smoke_plan(),
                     loop=LoopSettings(warmup_start="2024-12-15", end="2025-01-03"),
                     mpc=MPCPlan(*(NeuralMPCPlan(GradientSettings(iterations=10)) for _ in range(3))),
                     appendix=AppendixPlan(tenweek_end="2025-01-08"),
                     beyond=BeyondPlan(finetune_epochs=2),
                     reductions=("8 source buildings instead of 64",
                                 "weather check over 2 generated years instead of 20",
                                 "tiny models (hidden 16, 1-2 layers), 2 epochs on every 48th window, one seed",
                                 "4 targets, closed loop 1-2 January after a 17-day warm-up, "
                                 "10 optimiser iterations", "'ten weeks' are one week")),
    "quick": Profile("quick", weather_check_years=10, training=_quick_plan(),
                     mpc=MPCPlan(lstm=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=2, end="2025-01-02"),
                                 transformer=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=2,
                                                           end="2025-01-02")),
                     appendix=AppendixPlan(sweep_end="2025-01-15", gradient=GradientSettings(iterations=50)),
                     beyond=BeyondPlan(levers=default_levers(screen_seeds=1, ensemble_seeds=2),
                                       gradient=GradientSettings(iterations=25), transformer_seeds=1),
                     reductions=("weather check over 10 generated years instead of 20",
                                 "MLPs: every 4th training window (stride 4), at most 16 epochs, patience 4, "
                                 "3 seeds instead of 5",
                                 "LSTMs and Transformers: every 768th training window (every 1536th for "
                                 "validation), at most 2 epochs, 3 seeds instead of 5",
                                 "LSTM and Transformer MPC: 10 warm-started iterations instead of 200, "
                                 "the first 2 targets, 1 January only",
                                 "weight sweep (Appendix B) over 1-14 January; weight sweep and ten-week run "
                                 "(Appendix E): 50 warm-started MLP iterations instead of 200",
                                 "chapter 10 (beyond the paper): every lever's MPC, and its paper-faithful "
                                 "control row, at 25 warm-started iterations; levers without an ensemble, "
                                 "the fine-tuning and the causal Transformer with seed 0 only, ensembles of "
                                 "seeds 0 and 1")),
    "paper": Profile("paper"),
}


#: environment variable of the run option ``--weather-dir`` (see ``Profile.weather_dir``)
WEATHER_DIR_ENV = "VEXCITE_WEATHER_DIR"


def get_profile(profile: str | Profile) -> Profile:
    """The :class:`Profile` called ``profile`` (or ``profile`` itself); clear error otherwise.

    A named profile takes its ``weather_dir`` from the environment variable ``VEXCITE_WEATHER_DIR``
    where that is set (the run option ``vexcite run --weather-dir``).
    """
    if isinstance(profile, Profile):
        return profile
    if not isinstance(profile, str):
        raise TypeError(f"profile must be a string naming one of {sorted(PROFILES)}, got "
                        f"{type(profile).__name__} {profile!r}")
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; choose one of {sorted(PROFILES)}")
    folder = os.environ.get(WEATHER_DIR_ENV, "").strip()
    if folder:
        return dataclasses.replace(PROFILES[profile], weather_dir=str(Path(folder).expanduser().resolve()))
    return PROFILES[profile]


def _weather_file(folder: str, city: str) -> Path:
    d = Path(folder)
    if not d.is_dir():
        raise FileNotFoundError(f"weather_dir={folder!r} is not a folder (it must hold <City>.mos or <City>.epw "
                                "typical-year files)")
    for suffix in (".mos", ".epw"):
        if (d / f"{city}{suffix}").is_file():
            return d / f"{city}{suffix}"
    raise FileNotFoundError(f"weather_dir={folder!r} has no weather file for {city} ({city}.mos or {city}.epw)")


def weather_fingerprint(folder: str) -> dict[str, str]:
    """``{city: sha256 of its file}`` for every city of the source and target grids in ``folder``."""
    from vexcite.buildings import SOURCE_GRID, TARGET_GRID

    cities = sorted(set(SOURCE_GRID["city"]) | set(TARGET_GRID["city"]))
    return {c: hashlib.sha256(_weather_file(folder, c).read_bytes()).hexdigest()[:16] for c in cities}


def typical_year_weather(folder: str, cities) -> dict[str, pd.DataFrame]:
    """``{city: weather frame}`` read from the typical-year files in ``folder`` (.mos or .epw)."""
    out = {}
    for c in cities:
        f = _weather_file(folder, c)
        out[c] = (read_mos if f.suffix == ".mos" else read_epw)(f, city=c)
    return out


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
    if p.weather_dir is not None:  # one typical year for both winters, as in the paper
        return typical_year_weather(p.weather_dir, SOURCE_GRID["city"])
    year = p.source_weather_years[0 if winter == "A" else 1]
    return {c: synthetic_weather(c, year, p.weather_seed) for c in SOURCE_GRID["city"]}


def target_weather(profile: str | Profile) -> dict[str, pd.DataFrame]:
    """Weather frames of the target cities in the evaluation year."""
    from vexcite.buildings import TARGET_GRID

    p = get_profile(profile)
    if p.weather_dir is not None:
        return typical_year_weather(p.weather_dir, TARGET_GRID["city"])
    return {c: synthetic_weather(c, p.target_weather_year, p.weather_seed) for c in TARGET_GRID["city"]}


def _load_stored_dataset(path: Path, scheme: str, settings: DatasetSettings) -> pd.DataFrame:
    """A stored dataset; a corrupt or foreign file is never silently overwritten."""
    try:
        return load_dataset(path, scheme=scheme, settings=settings)
    except DatasetError as e:
        raise DatasetError(f"{e}. The artifact store holds a corrupt or foreign file at {path}; "
                           "delete it to have it recomputed") from None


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
        out[s] = _load_stored_dataset(path, s, p.dataset)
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


def extra_of(r, tr, va, ts, **more) -> dict:
    """What a model file records of its training (log, best epoch, windows, settings)."""
    return {"log": r.log, "best_epoch": r.best_epoch, "best_val": r.best_val, "seconds": r.seconds,
            "n_train_windows": len(tr), "n_val_windows": len(va), "train_settings": ts.to_dict(), **more}


#: baseline controllers of the closed-loop stage; neural MPCs are named "mpc:<scheme>:<arch>:<seed>"
CONTROLLERS = ("pi", "oracle", "linear", "standard")


def loop_path(p: Profile, controller: str, extra_key=()) -> Path:
    """Artifact path of a closed-loop result: keyed by the targets, their weather, the loop
    settings, the controller's label and ``extra_key`` (whatever else the run depends on)."""
    key_parts = [p.key("n_targets", "target_seed", "weather_seed", "target_weather_year", "loop"), controller,
                 *extra_key]
    key = hashlib.sha256(json.dumps(key_parts, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return artifact_dir(p) / "loops" / f"{controller.replace(':', '-')}-{key}.npz"


def load_loop_or_none(path: Path):
    """The closed-loop result stored at ``path``, or None where there is none; a corrupt or
    foreign file raises (it is never silently overwritten)."""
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
    path = loop_path(p, controller)
    hit = load_loop_or_none(path)
    if hit is not None:
        return hit
    _, tgt = populations(p)
    loop = p.loop
    ctrl = {"pi": PIControl, "oracle": lambda: OracleMPC(loop.weights),
            "linear": lambda: LinearMPC(loop.weights), "standard": StandardControl}[controller]()
    res = run_closed_loop(tgt, target_weather(p), ctrl, loop, progress=progress)
    save_loop(res, path)
    return load_loop_or_none(path)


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
            path = loop_path(p, f"mpc:{s}:{arch}:{seed}", (tm.path.name, asdict_safe(plan)))
            hit = load_loop_or_none(path)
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
            out[(s, seed)] = load_loop_or_none(path)
    return {(s, seed): out[(s, seed)] for s in schemes for seed in seeds}


def asdict_safe(obj) -> dict:
    """The settings of ``obj`` as plain JSON (options at their default left out, see
    :func:`vexcite.io.settings_dict`)."""
    return json.loads(json.dumps(settings_dict(obj), default=str))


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

    path = loop_path(p, name, key_extra)
    hit = load_loop_or_none(path)
    if hit is not None:
        return hit
    save_loop(make(), path)
    return load_loop_or_none(path)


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
    weather = (f"typical-year weather files from `{p.weather_dir}` (one year for both source winters and the "
               "targets, as in the paper)" if p.weather_dir else "generated weather")
    return (f"**Profile `{p.name}`**, {weather} — reductions against the paper's protocol: "
            + ("; ".join(p.reductions) if p.reductions else "none"))


# ---------------------------------------------------------------------------------------------
# Beyond the paper (chapter 10)
# ---------------------------------------------------------------------------------------------
def _dataset_file(p: Profile, name: str, key: str, make, settings: DatasetSettings) -> pd.DataFrame:
    path = artifact_dir(p) / "datasets" / f"{name}-{key}.parquet"
    if path.is_file():
        return _load_stored_dataset(path, "ramp", settings)
    save_dataset(make(), path)
    return load_dataset(path, scheme="ramp", settings=settings)


def grid_dataset(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """The ramp scheme on every building of the 450-point source grid, winters A and B (the
    "more sources" lever); generated once, then loaded."""
    from vexcite.buildings import SOURCE_GRID, grid_frame

    p = get_profile(profile)
    n = len(grid_frame(SOURCE_GRID))
    key = p.key("source_seed", "weather_seed", "source_weather_years", "dataset")
    return _dataset_file(p, f"grid{n}-ramp", key, lambda: generate_source_data(
        source_population(n, seed=p.source_seed), source_weather(p, "A"), source_weather(p, "B"), schemes=["ramp"],
        settings=p.dataset, progress=progress)["ramp"], p.dataset)


def extra_winters_dataset(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """The sources under new ramp signals (dataset seed + 1) in two further weather years
    (``beyond.extra_weather_years``), labelled winters "A" and "B" of this table; its "A" validates
    the "both winters" lever."""
    from vexcite.buildings import SOURCE_GRID

    p = get_profile(profile)
    settings = dataclasses.replace(p.dataset, seed=p.dataset.seed + 1)
    years = p.beyond.extra_weather_years
    key = hashlib.sha256(json.dumps([p.key("n_sources", "source_seed", "weather_seed", "dataset"), list(years)],
                                    sort_keys=True).encode()).hexdigest()[:12]

    def make():
        src, _ = populations(p)
        if p.weather_dir is not None:  # the typical year is the only year there is
            w = [typical_year_weather(p.weather_dir, SOURCE_GRID["city"])] * 2
        else:
            w = [{c: synthetic_weather(c, y, p.weather_seed) for c in SOURCE_GRID["city"]} for y in years]
        return generate_source_data(src, w[0], w[1], schemes=["ramp"], settings=settings, progress=progress)["ramp"]

    return _dataset_file(p, "extra-winters-ramp", key, make, settings)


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


def _lever_geometry(p: Profile, tc: tuple) -> dict:
    """Training and validation windows of training configuration ``tc``: the paper-faithful
    configuration's counts, taken at the largest strides that give them (arithmetic only)."""
    from vexcite.buildings import SOURCE_GRID, grid_frame

    data, winters = tc[0], tc[1]
    ts = p.training.mlp.train
    steps = int((pd.Timestamp(p.dataset.end) - pd.Timestamp(p.dataset.start)) / pd.Timedelta(minutes=15))
    free = steps - p.training.mlp.model.lookback - p.training.mlp.model.horizon
    n_tr = p.n_sources * (free // ts.stride + 1)
    n_va = p.n_sources * (free // ts.val_stride + 1)
    series = {"mix": len(SCHEMES) * p.n_sources, "grid": len(grid_frame(SOURCE_GRID))}.get(data, p.n_sources)
    n_train_series = series * len(winters)
    n_val_series = p.n_sources if winters == "AB" else series
    return {"data": data, "winters": winters, "train_stride": _budget_stride(n_train_series, free, ts.stride, n_tr),
            "n_train": n_tr, "val_stride": _budget_stride(n_val_series, free, ts.val_stride, n_va), "n_val": n_va,
            "validation": "third winter" if winters == "AB" else "winter B"}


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


def lever_training_seeds(profile: str | Profile) -> dict[tuple, list[int]]:
    """The seeds every training configuration (:attr:`Lever.training`) of the levers needs."""
    p = get_profile(profile)
    need: dict[tuple, set] = {}
    for lv in p.beyond.levers:
        need.setdefault(lv.training, set()).update(lever_seeds(p, lv))
    return {tc: sorted(seeds) for tc, seeds in need.items()}


def _lever_data(p: Profile, tc: tuple, cache: dict, n_train: int | None = None, n_val: int | None = None):
    """(train set, validation set) of training configuration ``tc`` (see :func:`_lever_geometry`);
    ``n_train``/``n_val``: fewer windows than the geometry's (benchmarks)."""
    from vexcite.datasets import WindowDataset

    g = dict(_lever_geometry(p, tc))
    g["n_train"] = min(g["n_train"], n_train or g["n_train"])
    g["n_val"] = min(g["n_val"], n_val or g["n_val"])

    def windows(data, split, stride, n):  # one object (one table in the stacked gather) per selection
        k = ("windows", data, split, stride, n)
        if k not in cache:
            cache[k] = WindowDataset(_lever_frame(p, data, cache), split, stride=stride, n_windows=n)
        return cache[k]

    tr = windows(tc[0], tc[1], g["train_stride"], g["n_train"])
    va = (windows("extra", "A", g["val_stride"], g["n_val"]) if tc[1] == "AB"
          else windows(tc[0], "B", g["val_stride"], g["n_val"]))
    if (len(tr), len(va)) != (g["n_train"], g["n_val"]):
        raise RuntimeError(f"lever data of {tc}: {len(tr)}/{len(va)} windows, expected {g['n_train']}/{g['n_val']}")
    return tr, va


def lever_models(profile: str | Profile, progress: bool = True) -> dict[tuple, dict[int, TrainedModel]]:
    """The MLPs of the levers, one per (training configuration, seed); keyed by
    :attr:`Lever.training`.

    The paper-faithful configuration is the chapter-3 MLP-ramp (same files). The others train
    with the profile's MLP plan plus their levers, on the paper-faithful configuration's number of
    training and validation windows; all of them together as one stacked network
    (:func:`vexcite.training.train_stacked`, each member as if alone).
    """
    from vexcite.training import train_stacked

    p = get_profile(profile)
    plan = p.training.mlp
    data_key = p.key("n_sources", "source_seed", "weather_seed", "source_weather_years", "dataset")
    d = artifact_dir(p) / "models"
    out: dict[tuple, dict] = {}
    todo = []
    cache: dict = {}
    for tc, seeds in lever_training_seeds(p).items():
        if tc == PAPER_TRAINING:
            gm = generalized_models(p, schemes=["ramp"], archs=["mlp"], progress=progress)
            out[tc] = {s: gm[("ramp", "mlp", s)] for s in seeds}
            continue
        data, winters, causal, noise, tau, pen = tc
        ms = dataclasses.replace(plan.model, causal=causal)
        desc = _lever_geometry(p, tc)
        extra_key = list(p.beyond.extra_weather_years) if winters == "AB" else []
        out[tc] = {}
        for seed in seeds:
            ts = TrainSettings(**{**plan.train.to_dict(), "seed": seed, "stride": desc["train_stride"],
                                  "val_stride": desc["val_stride"], "input_noise": noise, "horizon_tau": tau,
                                  "acausal_penalty": pen})
            key = hashlib.sha256(json.dumps([data_key, desc, ms.to_dict(), ts.to_dict(), extra_key],
                                            sort_keys=True).encode()).hexdigest()[:12]
            name = (f"beyond-{data}{'-AB' if winters == 'AB' else ''}{'-causal' if causal else ''}"
                    f"{f'-noise{noise:g}' if noise else ''}{f'-tau{tau:g}' if tau else ''}"
                    f"{f'-pen{pen:g}' if pen else ''}-s{seed}-{key}.pt")
            path = d / name
            if not path.is_file():
                todo.append((tc, seed, ms, ts, path, *_lever_data(p, tc, cache), desc))
            out[tc][seed] = path
    groups: dict[tuple, list] = {}
    for item in todo:
        groups.setdefault((len(item[5]), len(item[6])), []).append(item)
    for items in groups.values():
        gkey = hashlib.sha256(json.dumps(sorted(it[4].name for it in items)).encode()).hexdigest()[:12]
        ck = d / f"beyond-group-{gkey}.ckpt"
        rs = train_stacked([it[2] for it in items], [(it[5], it[6], it[3]) for it in items], checkpoint=ck,
                           progress=progress, desc=f"{len(items)} lever MLPs (stacked)")
        for (tc, seed, ms, ts, path, tr, va, desc), r in zip(items, rs):
            save_model(r.model.cpu(), path, extra=extra_of(r, tr, va, ts, trained_with=len(items), data=desc))
        ck.unlink(missing_ok=True)
    for tc, per_seed in out.items():
        for seed, v in list(per_seed.items()):
            if isinstance(v, Path):
                ms = dataclasses.replace(plan.model, causal=tc[2])
                model, extra = load_model(v, ms)
                per_seed[seed] = TrainedModel(tc[0], "mlp", seed, model, extra["log"], extra["best_epoch"],
                                              extra["best_val"], extra["seconds"], v)
    return out


def beyond_plan(p: Profile) -> NeuralMPCPlan:
    """The neural-MPC plan of chapter 10's levers (the MLP plan with chapter 10's optimiser)."""
    plan = p.mpc.get("mlp")
    g = p.beyond.gradient
    return plan if g is None else dataclasses.replace(plan, gradient=g)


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


def _finetune_seeds(p: Profile) -> list[int]:
    seeds = [s for lv in p.beyond.levers if lv.finetune for s in lever_seeds(p, lv)]
    return sorted(set(seeds))


def finetuned_models(profile: str | Profile, progress: bool = True) -> dict[int, list]:
    """Per seed (of the fine-tuning levers), one copy of the seed's MLP-ramp fine-tuned on each
    target's December (target order), all trained together (tiny data, so cheap):
    ``{seed: [MLPPredictor per target]}``."""
    from vexcite.datasets import WindowDataset
    from vexcite.training import train_stacked

    p = get_profile(profile)
    plan = p.training.mlp
    b = p.beyond
    seeds = _finetune_seeds(p)
    if not seeds:
        return {}
    base = lever_models(p, progress=progress)[PAPER_TRAINING]
    dec = december_dataset(p)
    ids = list(dict.fromkeys(dec["id"]))
    ts0 = TrainSettings(**{**plan.train.to_dict(), "stride": 1, "val_stride": 1, "epochs": b.finetune_epochs,
                           "lr": b.finetune_lr})
    key = hashlib.sha256(json.dumps([sorted(base[s].path.name for s in seeds), ts0.to_dict(), b.finetune_split,
                                     p.key("n_targets", "target_seed", "weather_seed", "target_weather_year", "loop")],
                                    sort_keys=True).encode()).hexdigest()[:12]
    path = artifact_dir(p) / "models" / f"finetuned-{key}.pt"
    ms = plan.model
    if path.is_file():
        try:
            blob = _torch_load(path)
            return {s: [_model_from_state(ms, st) for st in blob["models"][str(s)]] for s in seeds}
        except Exception as e:
            raise ValueError(f"{path} is a corrupt or foreign file ({e}); delete it to have it recomputed") from None
    members, init = [], []
    for s in seeds:
        for bid in ids:
            df = dec[dec["id"] == bid]
            members.append((WindowDataset(df, "A"), WindowDataset(df, "B"),
                            TrainSettings(**{**ts0.to_dict(), "seed": s})))
            init.append(base[s].model)
    rs = train_stacked(ms, members, init=init, checkpoint=path.with_suffix(".ckpt"), progress=progress,
                       desc=f"fine-tuning {len(members)} target models")
    out = {s: [r.model for r in rs[i * len(ids):(i + 1) * len(ids)]] for i, s in enumerate(seeds)}
    blob = {"models": {str(s): [{"state_dict": m.state_dict(), "normalization": m.normalization} for m in ms_]
                       for s, ms_ in out.items()},
            "logs": [r.log for r in rs]}
    import torch

    atomic_write(path, lambda t: torch.save(blob, t))
    path.with_suffix(".ckpt").unlink(missing_ok=True)
    return out


def _torch_load(path):
    import torch

    return torch.load(path, map_location="cpu", weights_only=True)


def _model_from_state(ms: ModelSettings, st: dict):
    from vexcite.models import build_model

    m = build_model(ms, st["normalization"])
    m.load_state_dict(st["state_dict"])
    return m.eval()


def lever_key(lv: Lever) -> dict:
    """The settings of lever ``lv`` that its results depend on (not its name nor its seeds)."""
    d = settings_dict(lv)
    d.pop("name")
    d.pop("seeds", None)
    return d


def trust_band(profile: str | Profile, lv: Lever) -> tuple[float, float]:
    """The trust region's band of lever ``lv``: quantiles of the horizon means of u in its
    training data."""
    from vexcite.datasets import plan_mean_range

    p = get_profile(profile)
    return plan_mean_range(_lever_frame(p, lv.data, {}), lv.winters, quantiles=p.beyond.trust_quantiles)


def lever_configurations(profile: str | Profile, names=None, progress: bool = True) -> list[tuple]:
    """The zero-shot MPC configurations of chapter 10's levers (all, or those named ``names``).

    ``[(lever, cfg, [TrainedModel per member], (trust weight, lo, hi))]``: ``cfg`` is a seed (one
    configuration per seed of the lever) or ``"ensemble"`` (the lever's seeds together).
    """
    p = get_profile(profile)
    levers = [lv for lv in p.beyond.levers if not lv.finetune]
    if names is not None:
        known = {lv.name: lv for lv in levers}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f"no zero-shot lever named {unknown} in profile {p.name!r}; it has {sorted(known)}")
        levers = [known[n] for n in names]
    models = lever_models(p, progress=progress)
    out = []
    for lv in levers:
        per = models[lv.training]
        seeds = lever_seeds(p, lv)
        band = trust_band(p, lv) if lv.trust else (0.0, 1.0)
        for cfg in (["ensemble"] if lv.ensemble else seeds):
            out.append((lv, cfg, [per[s] for s in (seeds if cfg == "ensemble" else [cfg])], (float(lv.trust), *band)))
    return out


def lever_controller(profile: str | Profile, configs, name: str = "levers"):
    """One neural MPC for several lever configurations, one copy of the targets each.

    ``configs``: ``[(lever, [model per member], (trust weight, lo, hi))]``; a configuration's
    objective is the mean of its members' objectives where its lever has ``scenarios``, and its
    rows get the lever's trust region where it has one. Run it with ``copies=len(configs)``.
    """
    from vexcite.models import EnsembleMLP
    from vexcite.mpc.loop import NeuralMPC

    p = get_profile(profile)
    plan = beyond_plan(p)
    ens = EnsembleMLP([c[1] for c in configs], scenarios=[c[0].scenarios for c in configs])
    ctrl = NeuralMPC(ens, p.loop.weights, plan.gradient, name=name)
    if any(c[0].trust for c in configs):
        n = p.n_targets
        ctrl.mpc.trust_rows = np.repeat(np.array([c[2] for c in configs]), n, axis=0)
    return ctrl


def lever_loops(profile: str | Profile, progress: bool = True) -> dict[str, dict]:
    """Closed loops of every lever configuration on the headline's targets and period.

    ``{lever name: {seed or "ensemble": LoopResult}}``. All zero-shot configurations (each seed's
    model, or the mean of the seeds' models; objectives with or without the ensemble's scenarios
    and the trust region) share one MPC batch (:class:`vexcite.models.EnsembleMLP`); the
    fine-tuned models (one per target and seed) run as a second batch.
    """
    from vexcite.models import stack_models
    from vexcite.mpc.loop import NeuralMPC, run_closed_loop, save_loop, split_copies

    p = get_profile(profile)
    plan = beyond_plan(p)
    _, tgt = populations(p)
    loop = p.loop
    W = target_weather(p)
    out: dict[str, dict] = {lv.name: {} for lv in p.beyond.levers}
    todo = []
    for lv, cfg, group, trust in lever_configurations(p, progress=progress):
        path = loop_path(p, f"beyond:{cfg}", [lever_key(lv), [g.path.name for g in group], asdict_safe(plan),
                                              list(trust[1:]) if lv.trust else None])
        hit = load_loop_or_none(path)
        if hit is None:
            todo.append((lv, cfg, [g.model for g in group], path, trust))
        else:
            out[lv.name][cfg] = hit
    if todo:
        ctrl = lever_controller(p, [(t[0], t[2], t[4]) for t in todo], name=f"levers ({len(todo)} configurations)")
        res = run_closed_loop(tgt, W, ctrl, loop, progress=progress, copies=len(todo))
        names = [f"{t[0].name} {t[1]}" for t in todo]
        for (lv, cfg, _, path, _), part in zip(todo, split_copies(res, len(todo), names=names)):
            save_loop(part, path)
            out[lv.name][cfg] = load_loop_or_none(path)
    fts = None
    for lv in p.beyond.levers:
        if not lv.finetune:
            continue
        seeds = lever_seeds(p, lv)
        paths = {s: loop_path(p, f"beyond:finetuned:{s}", [lever_key(lv), asdict_safe(plan), p.beyond.finetune_epochs,
                                                             p.beyond.finetune_lr, p.beyond.finetune_split,
                                                             p.training.mlp.train.to_dict()]) for s in seeds}
        hits = {s: load_loop_or_none(paths[s]) for s in seeds}
        missing = [s for s in seeds if hits[s] is None]
        if missing:
            fts = fts or finetuned_models(p, progress=progress)
            ctrl = NeuralMPC(stack_models([m for s in missing for m in fts[s]]), loop.weights, plan.gradient,
                             name="fine-tuned MLPs")
            res = run_closed_loop(tgt, W, ctrl, loop, progress=progress, copies=len(missing))
            for s, part in zip(missing, split_copies(res, len(missing), names=[f"finetuned s{s}" for s in missing])):
                save_loop(part, paths[s])
                hits[s] = load_loop_or_none(paths[s])
        out[lv.name] = hits
    return out


def transformer_levers(profile: str | Profile, progress: bool = True) -> dict:
    """The causal Transformer (causal attention mask) beside the paper-faithful LSTM and
    Transformer, all ramp-trained, with the profile's Transformer training and MPC plans:
    ``{"models": {name: {seed: model}}, "loops": {name: {seed: LoopResult}}}``. The MLP rows of
    chapter 10 are compared on the same targets and days by the caller."""
    from vexcite.models import stack_models
    from vexcite.mpc.loop import NeuralMPC, run_closed_loop, save_loop, split_copies
    from vexcite.training import train

    p = get_profile(profile)
    if not p.beyond.transformer:
        return {"models": {}, "loops": {}}
    plan_t = p.training.transformer
    seeds = [int(s) for s in plan_t.seeds][: p.beyond.transformer_seeds]
    gm = generalized_models(p, schemes=["ramp"], archs=["lstm", "transformer"], progress=progress)
    models = {"LSTM - Ramp (as it is)": {s: gm[("ramp", "lstm", s)].model for s in p.training.lstm.seeds},
              "Transformer - Ramp (paper-faithful)": {s: gm[("ramp", "transformer", s)].model for s in plan_t.seeds}}
    loops = {"LSTM - Ramp (as it is)": {s: r for (_, s), r in neural_loops(p, "lstm", schemes=["ramp"],
                                                                          progress=progress).items()},
             "Transformer - Ramp (paper-faithful)": {s: r for (_, s), r in neural_loops(
                 p, "transformer", schemes=["ramp"], progress=progress).items()}}
    data_key = p.key("n_sources", "source_seed", "weather_seed", "source_weather_years", "dataset")
    ms = dataclasses.replace(plan_t.model, causal=True)
    d = artifact_dir(p) / "models"
    causal = {}
    data = None
    for seed in seeds:
        ts = TrainSettings(**{**plan_t.train.to_dict(), "seed": seed})
        key = hashlib.sha256(json.dumps([data_key, ms.to_dict(), ts.to_dict()], sort_keys=True).encode()).hexdigest()[:12]
        path = d / f"beyond-ramp-causal-transformer-s{seed}-{key}.pt"
        if not path.is_file():
            from vexcite.datasets import WindowDataset

            data = data or source_datasets(p, schemes=["ramp"], progress=progress)
            tr = WindowDataset(data["ramp"], "A", stride=ts.stride)
            va = WindowDataset(data["ramp"], "B", stride=ts.val_stride)
            r = train(ms, tr, va, ts, checkpoint=path.with_suffix(".ckpt"), progress=progress,
                      desc=f"causal transformer s{seed}")
            save_model(r.model.cpu(), path, extra=extra_of(r, tr, va, ts))
            path.with_suffix(".ckpt").unlink(missing_ok=True)
        causal[seed] = (load_model(path, ms)[0], path)
    name = "causal Transformer"
    models[name] = {s: m for s, (m, _) in causal.items()}
    mplan, tgt, loop = _neural_setup(p, "transformer")
    paths = {s: loop_path(p, f"beyond:transformer:{s}", [causal[s][1].name, asdict_safe(mplan)]) for s in seeds}
    hits = {s: load_loop_or_none(paths[s]) for s in seeds}
    missing = [s for s in seeds if hits[s] is None]
    if missing:
        ctrl = NeuralMPC(stack_models([causal[s][0] for s in missing]), loop.weights, mplan.gradient,
                         name=f"causal transformer ({len(missing)} models)")
        res = run_closed_loop(tgt, target_weather(p), ctrl, loop, progress=progress, copies=len(missing))
        for s, part in zip(missing, split_copies(res, len(missing), names=[f"causal-transformer-s{s}" for s in missing])):
            save_loop(part, paths[s])
            hits[s] = load_loop_or_none(paths[s])
    loops[name] = hits
    return {"models": models, "loops": loops}


def _diag_windows(p: Profile):
    """Chapter 10's diagnostic windows: 8 per target in the last week of December (PI run), with
    the plant's true 12-h response of each window's building."""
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
    return lb.reshape(N * C, 96, 5), fw.reshape(N * C, 48, 3), np.repeat(true, C, axis=0), N, C


def _diagnose(m, lb, fw, true_rows, r) -> dict:
    import torch

    from vexcite.diagnostics import causal_sensitivity, response_test
    from vexcite.evaluation import prediction_bias, torch_predict_fn

    rt = response_test(m, lb, fw, true_rows)
    cs = causal_sensitivity(m, lb, fw, torch.full((lb.shape[0], fw.shape[1]), 0.5))
    f = torch_predict_fn(m, batch=10**9)
    bias = prediction_bias(f, r.history, r.k0, r.k0 + len(r.index), step=1)
    return {"acausal_sensitivity": cs["acausal_mean"], "gain_0": cs["gain_0"], "response_12h": rt["predicted_12h"],
            "true_12h": rt["true_12h"], "bias_15min": float(np.mean(bias)), "bias_15min_min": float(np.min(bias))}


def beyond_evaluation(profile: str | Profile, progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Chapter 10's tables: per (configuration, seed, target) costs, and per configuration the
    diagnostics (acausal sensitivity, 12-h response against the plant, 15-min bias on its own MPC
    log). Baselines (oracle, linear, PI) and the chapter-4 MLP-ramp at the full protocol are rows
    of the cost table too. Cached as CSV keyed by the loops they read."""
    from vexcite.evaluation import costs
    from vexcite.models import EnsembleMLP, stack_models

    p = get_profile(profile)
    loops = lever_loops(p, progress=progress)
    base = {c: closed_loop(p, c, progress=progress) for c in ("oracle", "linear", "pi")}
    ramp200 = neural_loops(p, "mlp", schemes=["ramp"], progress=progress)
    sig = sorted(f"{n}:{c}:{float(np.nansum(r.T)):.6f}" for n, runs in loops.items() for c, r in runs.items())
    key = hashlib.sha256(json.dumps(["v2", *sig]).encode()).hexdigest()[:12]
    f_cost = artifact_dir(p) / f"beyond_costs-{key}.csv"
    f_diag = artifact_dir(p) / f"beyond_diagnostics-{key}.csv"
    if f_cost.is_file() and f_diag.is_file():
        return pd.read_csv(f_cost), pd.read_csv(f_diag)
    w = p.loop.weights
    rows = []

    def add(config, kind, seed, r):
        c = costs(r.T, r.u2, r.T_low, r.T_up, w)
        cold = (np.maximum(0.0, np.asarray(r.T_low) - r.T) ** 2).sum(1)  # the two sides of the discomfort
        warm = (np.maximum(0.0, r.T - np.asarray(r.T_up)) ** 2).sum(1)
        rows.extend({"config": config, "kind": kind, "seed": seed, "target": r.ids[i], "total": c.total.iloc[i],
                     "discomfort": c.discomfort.iloc[i], "heating": c.heating.iloc[i], "too_cold": cold[i],
                     "too_warm": warm[i]} for i in range(len(r.ids)))

    for name, label in (("oracle", "Oracle MPC (true plant)"), ("linear", "Linear MPC (online ARX)"),
                        ("pi", "PI controller")):
        add(label, "baseline", -1, base[name])
    for (_, seed), r in ramp200.items():
        add(f"MLP - Ramp, {p.mpc.mlp.gradient.iterations} iterations (chapter 4)", "paper", seed, r)
    kinds = {lv.name: ("target data" if lv.finetune else "zero-shot") for lv in p.beyond.levers}
    for name, runs in loops.items():
        for cfg, r in runs.items():
            add(name, kinds[name], -1 if cfg == "ensemble" else int(cfg), r)
    cost = pd.DataFrame(rows)
    lb, fw, true_rows, N, C = _diag_windows(p)
    models = lever_models(p, progress=progress)
    fts = None
    diag = []
    for lv in p.beyond.levers:
        for cfg, r in loops[lv.name].items():
            if lv.finetune:
                fts = fts or finetuned_models(p, progress=progress)
                m = stack_models(fts[cfg])  # one model per target, C windows each (target-major rows)
            else:
                per = models[lv.training]
                grp = [per[s].model for s in (lever_seeds(p, lv) if cfg == "ensemble" else [cfg])]
                m = EnsembleMLP([grp])
            diag.append({"config": lv.name, "seed": -1 if cfg == "ensemble" else int(cfg),
                         **_diagnose(m, lb, fw, true_rows, r)})
    diag = pd.DataFrame(diag)
    atomic_write(f_cost, lambda t: cost.to_csv(t, index=False))
    atomic_write(f_diag, lambda t: diag.to_csv(t, index=False))
    return cost, diag


def architecture_evaluation(profile: str | Profile, progress: bool = True) -> pd.DataFrame:
    """Chapter 10's architecture table: the LSTM as it is, the paper-faithful and the causal
    Transformer, and for reference the paper-faithful and causal MLP (their January loops cut to
    the same targets and days), per seed: MPC cost on the Transformer plan's targets and period
    and the diagnostics. Cached as CSV keyed by the loops."""
    from vexcite.evaluation import costs

    p = get_profile(profile)
    tl = transformer_levers(p, progress=progress)
    if not tl["loops"]:
        return pd.DataFrame()
    ref = next(iter(next(iter(tl["loops"].values())).values()))
    n_t, n_k = len(ref.ids), len(ref.index)
    loops = lever_loops(p, progress=progress)
    lm = lever_models(p, progress=progress)
    mlp = {"MLP - Ramp (paper-faithful)": PAPER_TRAINING, "causal MLP": next(
        (lv.training for lv in p.beyond.levers if lv.name == "causal MLP"), None)}
    runs = {k: dict(v) for k, v in tl["loops"].items()}
    for name, tc in mlp.items():
        if tc is not None and name in loops:
            runs[name + " (January loop, same targets and days)"] = loops[name]
    sig = sorted(f"{n}:{c}:{float(np.nansum(r.T[:n_t, :n_k])):.6f}" for n, rr in runs.items() for c, r in rr.items())
    f = artifact_dir(p) / f"beyond_architectures-{hashlib.sha256(json.dumps(sig).encode()).hexdigest()[:12]}.csv"
    if f.is_file():
        return pd.read_csv(f)
    lb, fw, true_rows, N, C = _diag_windows(p)
    sub = slice(0, C * min(N, 4))  # the first 4 targets' windows: the Jacobian of a Transformer is costly
    rows = []
    for name, rr in runs.items():
        for seed, r in rr.items():
            cut = lambda a: np.asarray(a)[:n_t, :n_k] if np.ndim(a) == 2 else np.asarray(a)[:n_k]  # noqa: E731
            c = costs(cut(r.T), cut(r.u2), cut(r.T_low), cut(r.T_up), p.loop.weights)
            if name in tl["models"]:
                m = tl["models"][name][seed]
            else:
                tc = mlp[name.split(" (January")[0]]
                m = lm[tc][int(seed)].model
            dg = _diagnose(m, lb[sub], fw[sub], true_rows[sub], r)
            rows.append({"config": name, "seed": int(seed), "targets": n_t, "steps": n_k, "total": float(c.total.mean()),
                         "discomfort": float(c.discomfort.mean()), "heating": float(c.heating.mean()), **dg})
    out = pd.DataFrame(rows)
    atomic_write(f, lambda t: out.to_csv(t, index=False))
    return out
