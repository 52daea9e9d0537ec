"""Training of the generalized models (paper §2.3.2, Appendix A; see the book's Methods page,
*Generalized models*).

Adam on the MSE of the normalised horizon temperatures; validation on winter B after every epoch;
the checkpoint with the best validation loss is kept; early stopping after ``patience`` epochs
without improvement. Training is seeded and deterministic on the CPU (weights initialised from
``seed``, each epoch's shuffle from ``(seed, epoch)``), resumable (a checkpoint after every epoch,
written atomically, holds the model, optimiser, best state and log as tensors and plain data, and is
read weights-only: a file placed in the store cannot run code; an unreadable one is set aside), and runs on CUDA when one is
available (``device="auto"``) with no code change.

:func:`train_stacked` trains several MLPs at once (other seeds, other datasets) as one batched
network: every member sees exactly the batches, initialisation and Adam updates it would see
alone (Adam is elementwise), so the results equal :func:`train`'s to float rounding, at about
half the cost per model on a CPU where small matrix products are overhead-bound.

Both run their epochs through :class:`EpochLoop` (resume from a checkpoint, time, checkpoint after
every epoch, progress bar, ``stop_after``) and select each model with :class:`EarlyStopping` (its
log, best validation loss, epoch and weights, and the stopping rule).
"""

from vexcite.training.core import (CheckpointWarning, EarlyStopping, EpochLoop, Member, TrainResult, TrainSettings,
                                   evaluate, resolve_device, train)
from vexcite.training.stacked import train_stacked

__all__ = ["TrainSettings", "TrainResult", "Member", "train", "train_stacked", "evaluate", "resolve_device",
           "EarlyStopping", "EpochLoop", "CheckpointWarning"]
