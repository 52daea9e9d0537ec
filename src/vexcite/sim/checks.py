"""Checks of the simulators' inputs, shared by :class:`vexcite.sim.Simulator` and
:class:`vexcite.sim.fmu.FMUBuilding`: the buildings and the heating signal u."""

from __future__ import annotations

import numpy as np
import pandas as pd

from vexcite.buildings import Building, buildings_from_frame

__all__ = ["as_buildings", "check_u", "check_u_array"]


def as_buildings(buildings) -> list[Building]:
    """The buildings as a non-empty list of :class:`~vexcite.buildings.Building`.

    Parameters
    ----------
    buildings : Building, list of Building or population DataFrame

    Raises
    ------
    ValueError
        If there is no building.
    TypeError
        If an element is not a Building.
    """
    if isinstance(buildings, pd.DataFrame):
        return buildings_from_frame(buildings)
    if isinstance(buildings, Building):
        return [buildings]
    if isinstance(buildings, (str, bytes, dict)) or not hasattr(buildings, "__iter__"):
        raise TypeError(f"buildings must be a Building, a list of Building or a population DataFrame, "
                        f"got {type(buildings).__name__}")
    out = list(buildings)
    if not out:
        raise ValueError("buildings must contain at least one Building")
    for b in out:
        if not isinstance(b, Building):
            raise TypeError(f"buildings must be Building objects or a population DataFrame, got {type(b).__name__}")
    return out


def _describe(a: np.ndarray) -> str:
    fin = a[np.isfinite(a)]
    rng = f"range [{fin.min():.4g}, {fin.max():.4g}]" if fin.size else "no finite values"
    bad = a.size - fin.size
    return rng + (f" and {bad} non-finite value(s)" if bad else "")


def check_u(u, n: int) -> np.ndarray:
    """The heating signal of one step as an array (n,) [-], checked to be finite and in [0, 1].

    Parameters
    ----------
    u : float or array (n,)
        One value for all buildings, or one per building.
    n : int
        Number of buildings.

    Raises
    ------
    ValueError
        If the shape is wrong or a value is non-finite or outside [0, 1].
    """
    a = np.asarray(u, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"u must be a scalar or have shape ({n},) (one value per building), got {a.shape}")
    if not np.all(np.isfinite(a)) or a.min() < 0.0 or a.max() > 1.0:
        raise ValueError(f"u must be finite and lie in [0, 1]; got {_describe(a)}")
    return a


def check_u_array(control, n: int, k: int) -> np.ndarray:
    """A heating signal of ``k`` 15-min steps as a contiguous array (n, k) [-], checked to be finite
    and in [0, 1].

    Parameters
    ----------
    control : float, array (k,) or array (n, k)
        One value for all, one per step for all buildings, or one per building and step.
    n, k : int
        Number of buildings and of steps.

    Raises
    ------
    ValueError
        If the shape is wrong or a value is non-finite or outside [0, 1].
    """
    try:
        a = np.asarray(control, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"control must be a number, an array of u in [0, 1] or a control law, got "
                        f"{type(control).__name__}") from None
    if a.ndim == 0 or (a.ndim == 1 and a.shape[0] == k):
        a = np.broadcast_to(a, (n, k))
    if a.shape != (n, k):
        raise ValueError(f"control must be a number or an array of shape ({n}, {k}) (buildings x 15-min "
                         f"steps) or ({k},), got {a.shape}")
    if not np.all(np.isfinite(a)) or a.min() < 0.0 or a.max() > 1.0:
        raise ValueError(f"control values must be finite and lie in [0, 1]; got {_describe(a)}")
    return np.ascontiguousarray(a)
