"""Chapter 10's levers: what a configuration changes in the training of its MLPs and in their use.

A lever is a setting, not a fork: :class:`TrainingConfig` says how a lever's MLPs are trained,
:class:`Lever` adds how the MPC uses them (ensembles, the spread in the objective, a trust region,
fine-tuning), and :func:`default_levers` lists the chapter's configurations. The paper-faithful
lever and the best configuration are named once here (:data:`PAPER_FAITHFUL`,
:data:`BEST_CONFIGURATION`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from vexcite.excitation import SCHEMES
from vexcite.io import optional_field, settings_dict
from vexcite.mpc.cascade import InnerLoop

__all__ = ["with_inner_loop", "with_observer", "inner_loop_words", "LEVER_DATA", "TrainingConfig", "PAPER_TRAINING", "Lever", "PAPER_FAITHFUL", "BEST_CONFIGURATION", "CAUSAL_MLP", "MIXED_SCHEMES", "CAUSAL_MIXED",
           "TRUST_REGION", "ENSEMBLE", "ENSEMBLE_SPREAD", "CAUSAL_ENSEMBLE", "CAUSAL_ENSEMBLE_SPREAD", "MPC_SIDE_PAIRS",
           "default_levers", "paper_scale_levers"]

#: the data a lever's MLP can be trained on besides one scheme's dataset
LEVER_DATA = ("mix", "grid")


@dataclass(frozen=True)
class TrainingConfig:
    """What a lever changes in the training of its MLPs (all at default: the paper-faithful MLP-ramp)."""

    #: source data: a scheme, "mix" (all four schemes' datasets) or "grid" (the whole source grid)
    data: str = "ramp"
    #: "A" (train on winter A, validate on B) or "AB" (train on both, validate on a third winter)
    winters: str = "A"
    #: autoregressive weight masks (T_hat_k depends on u_0..u_k only)
    causal: bool = False
    #: training option of :class:`vexcite.training.TrainSettings` (noise on the inputs)
    input_noise: float = 0.0
    #: training option: horizon-weighted loss with weights exp(-k / horizon_tau) [steps]
    horizon_tau: float = 0.0
    #: training option: weight of the penalty on acausal sensitivity
    acausal_penalty: float = 0.0

    @property
    def paper_faithful(self) -> bool:
        """Whether this is the paper's training (the chapter-3 MLP-ramp)."""
        return self == PAPER_TRAINING

    @property
    def file_stem(self) -> str:
        """The part of a model file's name that shows the configuration, e.g. ``mix-causal``."""
        return (f"{self.data}{'-AB' if self.winters == 'AB' else ''}{'-causal' if self.causal else ''}"
                f"{f'-noise{self.input_noise:g}' if self.input_noise else ''}"
                f"{f'-tau{self.horizon_tau:g}' if self.horizon_tau else ''}"
                f"{f'-pen{self.acausal_penalty:g}' if self.acausal_penalty else ''}")


#: the paper's training configuration
PAPER_TRAINING = TrainingConfig()


@dataclass(frozen=True)
class Lever:
    """One configuration of the "beyond the paper" chapter: a generalized MLP built and used with
    some levers switched on (all off: the paper-faithful MLP-ramp).

    Training levers change the model (and so its file); MPC levers only how it is used. Every
    training configuration gets the paper-faithful one's number of training and validation
    windows (taken evenly from its larger data), so a data lever changes what the model sees, not
    how much it trains.
    """

    #: the configuration's name in the chapter's tables
    name: str
    #: source data: a scheme, "mix" (all four schemes' datasets together) or "grid" (the ramp
    #: scheme on every building of the 450-point source grid instead of the 64 drawn)
    data: str = "ramp"
    #: "A" (the paper: train on winter A, validate on B) or "AB" (train on both winters, validate
    #: on a third winter of the same sources)
    winters: str = "A"
    #: causal MLPs (see :class:`TrainingConfig`)
    causal: bool = False
    #: training options (see :class:`TrainingConfig`)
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
    #: a fast inner loop under the plan (:class:`vexcite.mpc.cascade.CascadeMPC`; None: the plan's first
    #: value held over the step, the paper's)
    inner: InnerLoop | None = optional_field(None)
    #: the gain of a disturbance observer on the model's 15-min prediction error (0: none; see
    #: :class:`vexcite.mpc.controllers.NeuralMPC`'s ``observer_gain``)
    observer: float = optional_field(0.0)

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
        if self.inner is not None and not isinstance(self.inner, InnerLoop):
            raise TypeError(f"lever {self.name!r}: inner must be an InnerLoop or None, got {type(self.inner).__name__}")
        if isinstance(self.observer, bool) or not isinstance(self.observer, (int, float)) or not 0 <= self.observer <= 1:
            raise ValueError(f"lever {self.name!r}: observer must be a gain in [0, 1], got {self.observer!r}")
        if self.seeds is not None and (not isinstance(self.seeds, int) or self.seeds < (2 if self.ensemble else 1)):
            raise ValueError(f"lever {self.name!r}: seeds must be None or an integer >= "
                             f"{2 if self.ensemble else 1}, got {self.seeds!r}")

    @property
    def training(self) -> TrainingConfig:
        """The training configuration of the lever's MLPs."""
        return TrainingConfig(self.data, self.winters, bool(self.causal), float(self.input_noise),
                              float(self.horizon_tau), float(self.acausal_penalty))

    @property
    def paper_faithful(self) -> bool:
        """Whether the lever's MLPs are the paper's (the chapter-3 MLP-ramp)."""
        return self.training == PAPER_TRAINING

    def settings(self) -> dict:
        """The settings its results depend on (not its name nor its seeds), as a plain dict."""
        d = settings_dict(self)
        d.pop("name")
        d.pop("seeds", None)
        return d


#: the name of chapter 10's paper-faithful lever (MLP-ramp as the paper trains it), its control row
PAPER_FAITHFUL = "MLP - Ramp (paper-faithful)"
#: the name of chapter 10's best zero-shot configuration of the quick run and at the paper's scale
BEST_CONFIGURATION = "causal, mixed schemes: ensemble, spread in the objective"
#: the names of the levers the chapters and the stages refer to (every lever's name is written once)
CAUSAL_MLP = "causal MLP"
MIXED_SCHEMES = "mixed schemes"
CAUSAL_MIXED = "causal, mixed schemes"
TRUST_REGION = "trust region on the plan"
ENSEMBLE = "ensemble of the seeds"
ENSEMBLE_SPREAD = "ensemble, spread in the objective"
CAUSAL_ENSEMBLE = "causal ensemble"
CAUSAL_ENSEMBLE_SPREAD = "causal ensemble, spread in the objective"
#: pairs of levers (a, b) that share their models and differ on the MPC side only: chapter 10 states
#: what the step from a to b costs
MPC_SIDE_PAIRS = ((ENSEMBLE, ENSEMBLE_SPREAD), (CAUSAL_ENSEMBLE, CAUSAL_ENSEMBLE_SPREAD),
                  (CAUSAL_MIXED, BEST_CONFIGURATION), (PAPER_FAITHFUL, TRUST_REGION), (CAUSAL_MLP, CAUSAL_ENSEMBLE))


def default_levers(screen_seeds: int | None = None, ensemble_seeds: int | None = None) -> tuple[Lever, ...]:
    """Chapter 10's levers; ``screen_seeds`` seeds (None: all) for those without an ensemble,
    ``ensemble_seeds`` members (None: all seeds) for the ensembles."""
    n, e = screen_seeds, ensemble_seeds
    return (
        Lever(PAPER_FAITHFUL, seeds=n),
        Lever(CAUSAL_MLP, causal=True, seeds=n),
        Lever(MIXED_SCHEMES, data="mix", seeds=n),
        Lever(CAUSAL_MIXED, data="mix", causal=True, seeds=n),
        Lever("450 sources (the whole grid)", data="grid", seeds=n),
        Lever("both winters", winters="AB", seeds=n),
        Lever("input noise", input_noise=0.1, seeds=n),
        Lever("horizon-weighted loss", horizon_tau=12.0, seeds=n),
        Lever("acausal-sensitivity penalty", acausal_penalty=10.0, seeds=n),
        Lever(TRUST_REGION, trust=100.0, seeds=n),
        Lever(ENSEMBLE, ensemble=True, seeds=e),
        Lever(ENSEMBLE_SPREAD, ensemble=True, scenarios=True, seeds=e),
        Lever(CAUSAL_ENSEMBLE, causal=True, ensemble=True, seeds=e),
        Lever(CAUSAL_ENSEMBLE_SPREAD, causal=True, ensemble=True, scenarios=True, seeds=e),
        Lever(BEST_CONFIGURATION, data="mix", causal=True, ensemble=True, scenarios=True, seeds=e),
        Lever("fine-tuned on the target's December", finetune=True, seeds=n),
    )


def with_inner_loop(lever: Lever, inner: InnerLoop) -> Lever:
    """``lever`` with a fast inner loop under its plan (:class:`vexcite.mpc.cascade.CascadeMPC`), named
    after both: ``"<lever>, inner loop (<reference>, kp <kp>)"``; its models are the lever's own."""
    if not isinstance(inner, InnerLoop):
        raise TypeError(f"inner must be an InnerLoop, got {type(inner).__name__}")
    if lever.inner is not None:
        raise ValueError(f"lever {lever.name!r} has an inner loop already")
    return dataclasses.replace(lever, name=f"{lever.name}, {inner_loop_words(inner)}", inner=inner)


def with_observer(lever: Lever, gain: float) -> Lever:
    """``lever`` with a disturbance observer of filter gain ``gain`` in (0, 1], named after both:
    ``"<lever>, disturbance observer (gain <gain>)"``; its models are the lever's own."""
    if lever.observer:
        raise ValueError(f"lever {lever.name!r} has a disturbance observer already")
    if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not 0 < gain <= 1:
        raise ValueError(f"gain must be a number in (0, 1], got {gain!r}")
    return dataclasses.replace(lever, name=f"{lever.name}, disturbance observer (gain {gain:g})", observer=float(gain))


def inner_loop_words(inner: InnerLoop) -> str:
    """An inner loop in a label's words: ``"inner loop (plan, kp 0.5)"`` (``margin`` where it has one)."""
    margin = f", margin {inner.margin:+g} K" if inner.margin else ""
    deadband = f", deadband {inner.deadband:g} K" if inner.deadband else ""
    return f"inner loop ({inner.reference.value}, kp {inner.kp:g}{margin}{deadband})"


def paper_scale_levers() -> tuple[Lever, ...]:
    """The paper-faithful MLP-ramp and the three best zero-shot configurations of the quick run,
    every one with all seeds of the MLP plan (the ensembles of all of them)."""
    best = (PAPER_FAITHFUL, BEST_CONFIGURATION, MIXED_SCHEMES, CAUSAL_ENSEMBLE_SPREAD)
    levers = {lv.name: lv for lv in default_levers()}
    return tuple(levers[name] for name in best)


