"""Profiles: every setting an experiment depends on, as frozen dataclasses.

Three profiles are defined (:data:`PROFILES`):

- ``smoke``: tiny and fast, for CI (it checks that everything runs, not the paper's numbers);
- ``quick``: the default book, on 2 CPU cores, with documented reductions;
- ``paper``: the paper's full protocol.

A stage keys its artifacts by the part of the profile it depends on (:meth:`Profile.settings`,
hashed by :func:`vexcite.experiment.store.artifact_key`), so changing a setting recomputes exactly
the stages that depend on it.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

from vexcite.datasets import DatasetSettings
from vexcite.experiment.levers import BEST_CONFIGURATION, PAPER_FAITHFUL, Lever, default_levers, paper_scale_levers
from vexcite.experiment.weather_files import weather_fingerprint
from vexcite.io import optional_field, settings_dict
from vexcite.models import ARCHS, PAPER_SETTINGS, ModelSettings
from vexcite.mpc.cascade import InnerLoop, InnerReference
from vexcite.mpc.gradient import GradientSettings
from vexcite.mpc.loop import LoopSettings
from vexcite.training import TrainSettings

__all__ = ["DEFAULT_INNER_LOOP", "check_inner_loops", "ArchPlan", "TrainingPlan", "NeuralMPCPlan", "MPCPlan",
           "AppendixPlan", "BeyondPlan", "ReferencePlan", "DataScalePlan", "InhabitedPlan", "Profile", "PROFILES", "WeatherFilesMissing", "get_profile"]


#: the inner loop chapters 11 and 12 add to the best configuration: two-sided on the plan's expected
#: temperature at kp 1/K with a 0.3 K deadband, the best of four candidates in quick's households and
#: within 1 % of the plan alone in the empty house (the README's *Status*)
DEFAULT_INNER_LOOP = InnerLoop(InnerReference.PLAN, kp=1.0, deadband=0.3)


def check_inner_loops(plan: str, inner, added_to, levers) -> None:
    """Check a plan's ``inner`` (a tuple of distinct InnerLoops) and ``added_to`` (names of its
    ``levers``); ``TypeError``/``ValueError`` naming ``<plan>.inner`` or ``<plan>.added_to``."""
    if not isinstance(inner, tuple) or not all(isinstance(x, InnerLoop) for x in inner):
        raise TypeError(f"{plan}.inner must be a tuple of InnerLoop, got {inner!r}")
    if len(set(inner)) != len(inner):
        raise ValueError(f"{plan}.inner names an inner loop twice: {inner!r}")
    if not isinstance(added_to, tuple) or any(n not in levers for n in added_to):
        raise ValueError(f"{plan}.added_to must be a tuple of names of {plan}.levers {list(levers)}, got {added_to!r}")


# ---------------------------------------------------------------------------------------------
# Plans of chapters 3-9
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ArchPlan:
    """How one architecture is trained in a profile."""

    #: the architecture's settings
    model: ModelSettings
    #: the training settings (the seed is set per model from ``seeds``)
    train: TrainSettings
    #: seeds of the models trained per scheme
    seeds: tuple[int, ...] = (0,)


def paper_plan(arch: str, **train) -> ArchPlan:
    """The paper's plan of ``arch`` (Appendix A: settings, batch size, learning rate) with the
    training settings ``train`` (and ``seeds``, default (0,))."""
    s, bs, lr = PAPER_SETTINGS[arch]
    seeds = train.pop("seeds", (0,))
    return ArchPlan(s, TrainSettings(batch_size=bs, lr=lr, **train), tuple(seeds))


@dataclass(frozen=True)
class TrainingPlan:
    """The training plan of the 12 generalized models (4 schemes x 3 architectures)."""

    mlp: ArchPlan = field(default_factory=lambda: paper_plan("mlp", epochs=100, patience=10, seeds=(0, 1, 2, 3, 4)))
    lstm: ArchPlan = field(default_factory=lambda: paper_plan("lstm", epochs=100, patience=10, seeds=(0, 1, 2, 3, 4)))
    transformer: ArchPlan = field(default_factory=lambda: paper_plan("transformer", epochs=100, patience=10,
                                                                     seeds=(0, 1, 2, 3, 4)))

    def get(self, arch: str) -> ArchPlan:
        """The plan of architecture ``arch`` ("mlp", "lstm" or "transformer")."""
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
        mlp=paper_plan("mlp", epochs=16, patience=4, stride=4, val_stride=8, seeds=(0, 1, 2)),
        lstm=paper_plan("lstm", epochs=2, patience=2, stride=768, val_stride=1536, seeds=(0, 1, 2)),
        transformer=paper_plan("transformer", epochs=2, patience=2, stride=768, val_stride=1536, seeds=(0, 1, 2)),
    )


@dataclass(frozen=True)
class NeuralMPCPlan:
    """How the neural MPC of one architecture runs in a profile (reductions for slow models)."""

    #: the gradient MPC's optimiser
    gradient: GradientSettings = field(default_factory=GradientSettings)
    #: evaluate on the first ``n_targets`` targets only (None: all)
    n_targets: int | None = None
    #: end of the evaluation period (None: the loop's end)
    end: str | None = None


@dataclass(frozen=True)
class MPCPlan:
    """The neural-MPC plan of each architecture."""

    mlp: NeuralMPCPlan = field(default_factory=NeuralMPCPlan)
    lstm: NeuralMPCPlan = field(default_factory=NeuralMPCPlan)
    transformer: NeuralMPCPlan = field(default_factory=NeuralMPCPlan)

    def get(self, arch: str) -> NeuralMPCPlan:
        """The plan of architecture ``arch``."""
        return getattr(self, arch)


@dataclass(frozen=True)
class AppendixPlan:
    """Appendix experiments: the weight sweep (B) and the ten-week run (E)."""

    #: the weight pairs (w0, w1) of the sweep (w2 = 10 fixed)
    weight_pairs: tuple[tuple[float, float], ...] = ((1, 1), (10, 1), (100, 1), (1, 10), (1, 100))
    #: end of the weight sweep's period (None: the loop's end, i.e. all of January)
    sweep_end: str | None = None
    #: end of the ten-week run
    tenweek_end: str = "2025-03-12"
    #: seed of the MLP-ramp both experiments use
    mlp_seed: int = 0
    #: optimiser of the MLP MPC in both experiments (None: the profile's MLP plan)
    gradient: GradientSettings | None = None


# ---------------------------------------------------------------------------------------------
# Chapter 10 (its levers: vexcite.experiment.levers)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BeyondPlan:
    """Chapter 10: the levers, evaluated on the headline's targets and period."""

    #: the configurations compared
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
    levers: tuple[str, ...] = (PAPER_FAITHFUL, BEST_CONFIGURATION)
    #: targets whose trajectories are drawn on both plants
    trajectory_targets: int = 2
    #: buildings off both grids (drawn within Table 1's ranges) for the open-loop check of the mapping
    check_buildings: int = 4
    #: run the controllers on every ``target_stride``-th of the profile's targets (1: all of them);
    #: the targets come sorted by the grid's U_wall, so a stride keeps every U_wall level (left out
    #: of the profile's settings at 1, so the keys of the profiles that run every target stay)
    target_stride: int = optional_field(1)
    #: inner loops under the plan (:class:`vexcite.mpc.cascade.InnerLoop`): each lever of ``added_to``
    #: also runs with each of them on both plants, and the oracle MPC too (chapter 12's cascade in
    #: the paper's own setting: the empty house, the typical-year files, the reference FMU)
    inner: tuple[InnerLoop, ...] = optional_field((DEFAULT_INNER_LOOP,))
    #: the levers of ``levers`` that the inner loops are added to
    added_to: tuple[str, ...] = optional_field((BEST_CONFIGURATION,))

    def __post_init__(self):
        for name in ("trajectory_targets", "check_buildings", "target_stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"ReferencePlan.{name} must be an integer >= 1, got {v!r}")
        check_inner_loops("reference", self.inner, self.added_to, self.levers)


@dataclass(frozen=True)
class DataScalePlan:
    """How the MPC cost depends on the training data (chapter 10): chosen levers retrained on every
    ``stride``-th training window, the rest of the profile's MLP plan unchanged."""

    #: keep every stride-th training (and validation) window; 1 is the paper's protocol
    strides: tuple[int, ...] = (16, 8, 4, 2, 1)
    #: seeds per stride (the first n of the MLP plan's; an ensemble lever averages them)
    seeds: int = 3
    #: the levers retrained (names of the profile's chapter-10 levers)
    levers: tuple[str, ...] = (PAPER_FAITHFUL, BEST_CONFIGURATION)

    def __post_init__(self):
        if not self.strides or any(not isinstance(s, int) or s < 1 for s in self.strides):
            raise ValueError(f"strides must be integers >= 1, got {self.strides!r}")
        if not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"seeds must be an integer >= 1, got {self.seeds!r}")


@dataclass(frozen=True)
class InhabitedPlan:
    """Chapter 12: the controllers in inhabited houses, with imperfect information.

    Scenarios: the empty house at every forecast level of ``levels``, and every household type of
    ``households`` at ``occupied_level`` (each target with its own generated household of that
    type). Every level but "none" comes with a thermometer of sd ``sensor_noise_K``.
    """

    #: generated household types (vexcite.occupants.HOUSEHOLD_TYPES)
    households: tuple[str, ...] = ("couple_at_work", "family_two_children", "students_flatshare")
    #: forecast levels of the empty house (vexcite.forecasts.FORECAST_LEVELS)
    levels: tuple[str, ...] = ("none", "low", "medium", "high")
    #: the forecast level of the inhabited scenarios
    occupied_level: str = "medium"
    #: sd of the thermometer's noise wherever the forecast is imperfect [K]
    sensor_noise_K: float = 0.1
    #: chapter 10's zero-shot configurations run (with chapter 10's MPC plan)
    levers: tuple[str, ...] = (PAPER_FAITHFUL, BEST_CONFIGURATION)
    #: end of the evaluation period (None: the loop's)
    end: str | None = None
    #: seed of the households and of the forecast errors and noise
    seed: int = 0
    #: inner loops under the plan (:class:`vexcite.mpc.cascade.InnerLoop`): each lever of ``added_to``
    #: also runs with each of them (:func:`vexcite.experiment.levers.with_inner_loop`), and the
    #: certainty-equivalent oracle too, so that "above the oracle" compares like with like (default:
    #: :data:`DEFAULT_INNER_LOOP`)
    inner: tuple[InnerLoop, ...] = optional_field((DEFAULT_INNER_LOOP,))
    #: gains of disturbance observers (:class:`vexcite.mpc.controllers.NeuralMPC`'s ``observer_gain``):
    #: each lever of ``added_to`` also runs with each of them (:func:`vexcite.experiment.levers.with_observer`)
    observers: tuple[float, ...] = optional_field(())
    #: the levers of ``levers`` that the inner loops and observers are added to
    added_to: tuple[str, ...] = optional_field((BEST_CONFIGURATION,))

    def __post_init__(self):
        from vexcite.forecasts import FORECAST_LEVELS
        from vexcite.occupants import HOUSEHOLD_TYPES

        if not self.levels and not self.households:
            raise ValueError("inhabited: levels and households are both empty; give at least one scenario")
        check_inner_loops("inhabited", self.inner, self.added_to, self.levers)
        if not isinstance(self.observers, tuple) or any(isinstance(g, bool) or not isinstance(g, (int, float))
                                                        or not 0 < g <= 1 for g in self.observers):
            raise ValueError(f"inhabited.observers must be a tuple of gains in (0, 1], got {self.observers!r}")
        if len(set(self.observers)) != len(self.observers):
            raise ValueError(f"inhabited.observers names a gain twice: {self.observers!r}")
        bad = [h for h in self.households if h not in HOUSEHOLD_TYPES]
        if bad:
            raise ValueError(f"inhabited.households must be household types {list(HOUSEHOLD_TYPES)}, got {bad}")
        bad = [lv for lv in (*self.levels, self.occupied_level) if lv not in FORECAST_LEVELS]
        if bad:
            raise ValueError(f"inhabited levels must be among {list(FORECAST_LEVELS)}, got {bad}")
        if not (isinstance(self.sensor_noise_K, (int, float)) and 0 <= self.sensor_noise_K <= 2):
            raise ValueError(f"inhabited.sensor_noise_K must be in [0, 2] K, got {self.sensor_noise_K!r}")
        if not self.levers:
            raise ValueError("inhabited.levers must name at least one chapter 10 lever")


# ---------------------------------------------------------------------------------------------
# The profile
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Profile:
    """Settings of one experiment profile (defaults: the paper's protocol, see the book's Methods
    page, *Time and units*, *The building model*, *Weather* and *Source data*)."""

    #: the profile's name (its artifact folder)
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
    #: the weather generator's revision (:data:`vexcite.weather.WEATHER_REVISIONS`; 2 is the library's
    #: default, held to the typical-year files in chapter 1); the profiles stay on revision 1 until their
    #: recorded runs are made again under revision 2 (left out of the keys at 1, so their artifacts stay)
    weather_revision: int = optional_field(1)
    #: source-data generation (paper §2.3.1-§2.3.2; the book's Methods page, *Excitation signals*
    #: and *Source data*)
    dataset: DatasetSettings = DatasetSettings()
    #: training of the generalized models (paper §2.3.2, Appendix A; Methods, *Generalized models*)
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
    #: ``vexcite run --weather-dir DIR`` sets it (:func:`get_profile`'s ``weather_dir``).
    weather_dir: str | None = optional_field(None)
    #: chapter 11, the paper's own simulator in the loop
    reference: ReferencePlan = field(default_factory=ReferencePlan)
    #: chapter 10's study of the cost against the amount of training data (None: not run live)
    data_scale: DataScalePlan | None = optional_field(None)
    #: chapter 12, inhabited houses and imperfect information
    inhabited: InhabitedPlan = optional_field(InhabitedPlan())
    #: the profile is defined on the typical-year files (the paper's own setting): it needs
    #: ``weather_dir``, which :func:`get_profile` takes from the run option ``--weather-dir`` or else
    #: from the BuilDa folder (``VEXCITE_BUILDA``); its settings refuse to be computed without it, so
    #: such a profile never runs on generated weather
    typical_year: bool = optional_field(False)

    def __post_init__(self):
        from vexcite.weather import check_revision

        check_revision(self.weather_revision)

    def to_dict(self) -> dict:
        """Every setting, as a plain dict."""
        return dataclasses.asdict(self)

    @property
    def weather_words(self) -> str:
        """The profile's weather in a reader's words: "the typical-year files" (a ``typical_year``
        profile or one with ``weather_dir``) or "generated weather years"."""
        return "the typical-year files" if self.typical_year or self.weather_dir is not None else "generated weather years"

    def settings(self, *fields: str, weather_files: bool = True) -> dict:
        """The named settings (all but ``name`` if none, the optional ones only where set) as a plain
        dict: what a stage depends on.

        With ``weather_dir`` set, the dict also holds the content hashes of its weather files
        (``weather_files``), so results on real weather never mix with those on generated
        weather, nor with other files. Hash it with :func:`vexcite.experiment.store.artifact_key`.
        ``weather_files=False`` leaves the hashes out (to compare a recorded run's other settings
        on a machine without the files).

        Raises
        ------
        WeatherFilesMissing
            A ``typical_year`` profile without ``weather_dir`` (and ``weather_files`` true).
        """
        unknown = [f for f in fields if f not in {g.name for g in dataclasses.fields(self)}]
        if unknown:
            raise ValueError(f"Profile has no settings {unknown}")
        # the optional ones (options added after results existed) only where they are set, named or not, so
        # adding an option does not change the key of a profile that does not use it
        optional_at_default = {f.name for f in dataclasses.fields(self)
                               if f.metadata.get("omit_default") and getattr(self, f.name) == f.default}
        names = [n for n in (fields or sorted(f.name for f in dataclasses.fields(self))) if n not in optional_at_default]
        d = {k: settings_dict(getattr(self, k)) for k in names if k not in ("name", "weather_dir")}
        if not weather_files:
            return d
        if self.weather_dir is not None:
            d["weather_files"] = weather_fingerprint(self.weather_dir)
        elif self.typical_year:
            raise WeatherFilesMissing(
                f"profile {self.name!r} runs on the typical-year weather files: name a folder of them with "
                "--weather-dir (get_profile(..., weather_dir=...)), or a BuilDa folder with VEXCITE_BUILDA")
        return d


class WeatherFilesMissing(ValueError):
    """A profile defined on the typical-year files was asked for its settings without them."""


PROFILES: dict[str, Profile] = {
    "smoke": Profile("smoke", n_sources=8, n_targets=4, weather_check_years=2, demo_buildings=2,
                     training=_smoke_plan(),
                     loop=LoopSettings(warmup_start="2024-12-15", end="2025-01-03"),
                     mpc=MPCPlan(*(NeuralMPCPlan(GradientSettings(iterations=10)) for _ in range(3))),
                     appendix=AppendixPlan(tenweek_end="2025-01-08"),
                     beyond=BeyondPlan(finetune_epochs=2),
                     data_scale=DataScalePlan(strides=(96, 48), seeds=1),
                     inhabited=InhabitedPlan(households=("family_two_children",), levels=("none", "medium")),
                     reference=ReferencePlan(target_stride=2),
                     reductions=("8 source buildings instead of 64",
                                 "weather check over 2 generated years instead of 20",
                                 "tiny models (hidden 16, 1-2 layers), 2 epochs on every 48th window, one seed",
                                 "4 targets, closed loop 1-2 January after a 17-day warm-up, "
                                 "10 optimiser iterations", "'ten weeks' are one week",
                                 "chapter 11 on every 2nd target (its reference FMU runs at a 90-s step through the "
                                 "warm-up)")),
    "quick": Profile("quick", weather_check_years=10, training=_quick_plan(),
                     mpc=MPCPlan(mlp=NeuralMPCPlan(GradientSettings(iterations=50)),
                                 lstm=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=2, end="2025-01-02"),
                                 transformer=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=2,
                                                           end="2025-01-02")),
                     appendix=AppendixPlan(sweep_end="2025-01-15", gradient=GradientSettings(iterations=50)),
                     beyond=BeyondPlan(levers=default_levers(screen_seeds=1, ensemble_seeds=2),
                                       gradient=GradientSettings(iterations=25), transformer_seeds=1),
                     inhabited=InhabitedPlan(end="2025-01-08"),
                     reference=ReferencePlan(target_stride=4),
                     reductions=("weather check over 10 generated years instead of 20",
                                 "MLPs: every 4th training window (stride 4), at most 16 epochs, patience 4, "
                                 "3 seeds instead of 5",
                                 "LSTMs and Transformers: every 768th training window (every 1536th for "
                                 "validation), at most 2 epochs, 3 seeds instead of 5",
                                 "MLP MPC of chapters 4-7: 50 warm-started optimiser iterations per step "
                                 "instead of 200 (measured against 200: the same costs and order, see "
                                 "'Evidence for the reductions')",
                                 "LSTM and Transformer MPC: 10 warm-started iterations instead of 200, "
                                 "the first 2 targets, 1 January only",
                                 "weight sweep (Appendix B) over 1-14 January; weight sweep and ten-week run "
                                 "(Appendix E): 50 warm-started MLP iterations instead of 200",
                                 "chapter 10 (beyond the paper): every lever's MPC, and its paper-faithful "
                                 "control row, at 25 warm-started iterations; levers without an ensemble, "
                                 "the fine-tuning and the causal Transformer with seed 0 only, ensembles of "
                                 "seeds 0 and 1",
                                 "chapter 12 (inhabited houses): the first week of January",
                                 "chapter 11 (the reference FMU as the plant): every 4th target (8 of 32, "
                                 "every U_wall level of the grid; measured against all 32: the same verdicts, "
                                 "see 'Evidence for the reductions')")),
    "paper": Profile("paper"),
    "paper-mlp": Profile(
        "paper-mlp", weather_check_years=10,
        training=dataclasses.replace(_quick_plan(), mlp=TrainingPlan().mlp),
        mpc=MPCPlan(lstm=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=2, end="2025-01-02"),
                    transformer=NeuralMPCPlan(GradientSettings(iterations=10), n_targets=2, end="2025-01-02")),
        appendix=AppendixPlan(sweep_end="2025-01-15", gradient=GradientSettings(iterations=50)),
        beyond=BeyondPlan(levers=paper_scale_levers(), transformer=False),
        data_scale=DataScalePlan(),
        reductions=("weather check over 10 generated years instead of 20",
                    "LSTMs and Transformers as in quick: every 768th training window (every 1536th for "
                    "validation), at most 2 epochs, 3 seeds; their MPC at 10 warm-started iterations on the "
                    "first 2 targets for 1 January",
                    "weight sweep (Appendix B) over 1-14 January; weight sweep and ten-week run (Appendix E): "
                    "50 warm-started MLP iterations instead of 200",
                    "chapter 10: the paper-faithful MLP-ramp and quick's three best configurations only, "
                    "no causal Transformer")),
}
#: the paper's own setting: ``paper-mlp`` on each city's typical-year file (sources on one typical year for
#: both winters, targets on their city's file), chapter 10 with the paper-faithful MLP-ramp and the best
#: configuration only, no data-scale study
PROFILES["paper-mlp-typical"] = dataclasses.replace(
    PROFILES["paper-mlp"], name="paper-mlp-typical", typical_year=True, data_scale=None,
    beyond=BeyondPlan(levers=paper_scale_levers()[:2], transformer=False),
    reductions=PROFILES["paper-mlp"].reductions[:-1] + (
        "chapter 10: the paper-faithful MLP-ramp and quick's best configuration only, no causal Transformer, "
        "no data-scale study",))

def get_profile(profile: str | Profile, weather_dir: str | Path | None = None) -> Profile:
    """The :class:`Profile` called ``profile`` (or ``profile`` itself), a pure value; clear error otherwise.

    Parameters
    ----------
    profile : str or Profile
        A name of :data:`PROFILES`, or a profile (returned as it is, unless ``weather_dir`` is given).
    weather_dir : path, optional
        A folder of typical-year weather files (the run option ``--weather-dir``) that replaces the
        generator: the profile is returned with it as ``weather_dir``. Without it, a ``typical_year``
        profile takes the BuilDa folder's weather files where ``VEXCITE_BUILDA`` names one (and has
        none otherwise: its settings then raise :class:`WeatherFilesMissing`).
    """
    if isinstance(profile, Profile):
        base = profile
    elif not isinstance(profile, str):
        raise TypeError(f"profile must be a string naming one of {sorted(PROFILES)}, got "
                        f"{type(profile).__name__} {profile!r}")
    elif profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; choose one of {sorted(PROFILES)}")
    else:
        base = PROFILES[profile]
    if weather_dir is not None:
        if not isinstance(weather_dir, (str, os.PathLike)) or not str(weather_dir).strip():
            raise TypeError(f"weather_dir must be the path of a folder of weather files, got {weather_dir!r}")
        return dataclasses.replace(base, weather_dir=str(Path(weather_dir).expanduser().resolve()))
    if isinstance(profile, Profile) or not base.typical_year:
        return base
    from vexcite.builda import WEATHER_DIR, builda_folder

    root = builda_folder(required=False)
    return base if root is None else dataclasses.replace(base, weather_dir=str((root / WEATHER_DIR).resolve()))
