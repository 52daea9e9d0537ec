"""Torch devices: where training and the neural MPC place their tensors.

Both take a device as "auto" (CUDA where it is available, else the CPU), "cpu" or "cuda". On a Ray
cluster a task sees CUDA only when its work item asked for a GPU (Ray sets ``CUDA_VISIBLE_DEVICES``),
so "auto" places a task's tensors on the device its resources give it.
"""

from __future__ import annotations

import torch

__all__ = ["DEVICES", "resolve_device"]

#: the device names training and the MPC accept
DEVICES = ("auto", "cpu", "cuda")


def resolve_device(device: str, name: str = "device") -> torch.device:
    """The torch device of ``device``: "auto" (CUDA if available), "cpu" or "cuda".

    Parameters
    ----------
    device : str
        One of :data:`DEVICES`.
    name : str
        The parameter's name in the error messages.

    Raises
    ------
    ValueError
        If ``device`` is not one of :data:`DEVICES`.
    RuntimeError
        If "cuda" is asked for and CUDA is not available.
    """
    if not isinstance(device, str) or device not in DEVICES:
        raise ValueError(f"{name} must be one of {DEVICES}, got {device!r}")
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"{name}='cuda' asked for, but CUDA is not available")
    return torch.device(device)
