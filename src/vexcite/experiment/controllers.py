"""The controllers a closed-loop stage can run, named by typed specs.

A spec says which controller a stage runs (:class:`BaselineSpec`: PI, oracle MPC, linear MPC,
standard operation; :class:`NeuralMPCSpec`: the gradient MPC through one generalized model), has a
readable ``label`` for tables and a ``file_stem`` for its result file, and builds the controller
with every option given at construction.
"""

from __future__ import annotations

from dataclasses import dataclass

from vexcite.excitation import check_scheme
from vexcite.models import ARCHS
from vexcite.mpc.objective import Weights

__all__ = ["PaperRows", "PAPER_ROWS", "BASELINE_LABELS", "CONTROLLERS", "BASELINES", "BaselineSpec", "NeuralMPCSpec", "ControllerSpec", "controller_spec"]

@dataclass(frozen=True)
class PaperRows:
    """The rows of the paper's benchmark tables (Table 4, appendices B, C and E) as the paper names
    them, for display only: chapters 7 and 8 label their rows with these and look them up through
    :data:`PAPER_ROWS` (the paper's values in ``data/paper/`` carry the same names)."""

    #: the MLP pretrained on the ramp scheme (mean over its seeds)
    mlp_ramp: str = "MLP - Ramp"
    #: the LSTM pretrained on standard operation
    lstm_standard: str = "LSTM - Standard"
    #: the MPC with the online linear (ARX) model
    linear: str = "Linear model"
    #: BuilDa's PI controller
    pi: str = "PI controller"
    #: the oracle MPC (the plant's own model; not in the paper)
    oracle: str = "Oracle MPC"

    def versus(self, model: str, benchmark: str) -> str:
        """The label of a comparison row, e.g. ``"MLP - Ramp vs Linear model"``."""
        return f"{model} vs {benchmark}"


#: the paper's row names
PAPER_ROWS = PaperRows()

#: the baseline controllers and their labels in the tables
BASELINE_LABELS = {"pi": PAPER_ROWS.pi, "oracle": "Oracle MPC (true plant)", "linear": "Linear MPC (online ARX)",
                   "standard": "Standard operation"}
#: baseline controllers of the closed-loop stage (the ``kind`` of a :class:`BaselineSpec`)
CONTROLLERS = tuple(BASELINE_LABELS)
#: the three baselines every chapter compares the learned controllers with, in the tables' order
BASELINES = ("pi", "oracle", "linear")


@dataclass(frozen=True)
class BaselineSpec:
    """A baseline controller of the closed-loop stage.

    ``kind``: ``"pi"`` (BuilDa's PI at 90 s), ``"oracle"`` (the plant's own model in an exact QP),
    ``"linear"`` (the online ARX model in a QP) or ``"standard"`` (standard operation through the
    period: the MAE test set (1) of paper §2.4).
    """

    kind: str

    def __post_init__(self):
        if self.kind not in BASELINE_LABELS:
            raise ValueError(f"unknown controller {self.kind!r}; use one of {list(CONTROLLERS)} or a NeuralMPCSpec")

    @property
    def label(self) -> str:
        """The controller's name in the tables, e.g. "PI controller"."""
        return BASELINE_LABELS[self.kind]

    @property
    def file_stem(self) -> str:
        """The start of its result file's name."""
        return self.kind

    def build(self, weights: Weights, rows_per_solve: int | None = None):
        """A fresh controller (the MPCs with the objective ``weights``, their QPs in problems of
        ``rows_per_solve`` buildings; None: one)."""
        from vexcite.mpc.loop import LinearMPC, OracleMPC, PIBaseline, StandardOperationBaseline

        if self.kind == "pi":
            return PIBaseline()
        if self.kind == "oracle":
            return OracleMPC(weights, rows_per_solve=rows_per_solve)
        if self.kind == "linear":
            return LinearMPC(weights, rows_per_solve=rows_per_solve)
        return StandardOperationBaseline()


@dataclass(frozen=True)
class NeuralMPCSpec:
    """The gradient MPC through one generalized model: the model pretrained on ``scheme`` with
    architecture ``arch`` ("mlp", "lstm" or "transformer") and seed ``seed``, run with the
    profile's neural-MPC plan for the architecture."""

    scheme: str
    arch: str
    seed: int = 0

    def __post_init__(self):
        check_scheme(self.scheme)
        if self.arch not in ARCHS:
            raise ValueError(f"arch must be one of {list(ARCHS)}, got {self.arch!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise TypeError(f"seed must be an integer, got {self.seed!r}")

    @property
    def label(self) -> str:
        """The controller's name in its result, e.g. ``mlp-ramp-s0``."""
        return f"{self.arch}-{self.scheme}-s{self.seed}"

    @property
    def file_stem(self) -> str:
        """The start of its result file's name."""
        return f"mpc-{self.scheme}-{self.arch}-{self.seed}"


#: what a closed-loop stage accepts as its controller
ControllerSpec = BaselineSpec | NeuralMPCSpec


def controller_spec(controller: str | BaselineSpec | NeuralMPCSpec) -> BaselineSpec | NeuralMPCSpec:
    """``controller`` as a spec: a spec is returned as is, a string names a baseline (its ``kind``)."""
    if isinstance(controller, (BaselineSpec, NeuralMPCSpec)):
        return controller
    if not isinstance(controller, str):
        raise TypeError(f"controller must be a baseline's name {list(CONTROLLERS)}, a BaselineSpec or a "
                        f"NeuralMPCSpec, got {type(controller).__name__}")
    return BaselineSpec(controller)
