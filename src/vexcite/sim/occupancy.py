"""Occupants in the building model: internal gains and airing through open windows.

What the reference FMU does (found by running it with BuilDa's household profiles and reading its
variables; the book's Methods page, *Occupants*, says the same):

- **Sampling.** The FMU's solver handles the profile tables' time events only at its
  communication points: each table's value at the start of a communication step is held over the
  whole step. Stepped every 15 min, as the paper's closed loops step it, the FMU sees the 5-min
  profiles sampled every 15 min (a window opened from 07:50 to 08:10 is open from 08:00 to 08:15);
  at the 90 s sub-steps of a P or PI law, every 90 s. The simulator does the same: a step (or
  sub-step) holds the profiles' values at its start.
- **Internal gains** ``Q_int`` [W]: 40 % convective to the air, 60 % radiative, shared among the
  five indoor surfaces (exterior walls, windows, interior mass, floor, roof) in proportion to their
  areas. They enter the model linearly (:attr:`vexcite.sim.model.StateSpace.B_gain`), so the
  discretisation stays exact.
- **Window airing** (VDI 2078's single-sided ventilation through one facade's window, BuilDa's
  ``windowVentilation_vdi2078``): while the window signal ``f`` is 1, an air flow
  ``dV = 3600 A_eff sqrt(g/2 H_eff |T_air - T_out| / T_out[K])`` [m3/h] with ``A_eff = A_w / 3``,
  ``H_eff = sqrt(A_w) / 1.5``, ``A_w`` one facade's window area and ``g = 9.81 m/s2`` adds to the
  0.3 air changes per hour, carrying ``1.05 x 1005 J/(m3 K)``: a conductance
  ``G_win = 1005 x 1.05 / 3600 x f x dV`` [W/K] from the air to the outdoor temperature. At 20 K
  indoor-outdoor difference that is about 20 air changes per hour: the air cools by ten kelvin
  within minutes.

The window makes the model nonlinear (``G_win`` grows with the square root of the temperature
difference it drives) and time-varying. Where a window is open the simulator integrates the step in
short pieces (:data:`WINDOW_PIECE_S` at most), each exactly for its linear inputs with ``G_win``
frozen at the piece's start (the only approximation); every other building-step keeps the exact
linear discretisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg

from vexcite.checks import check_memory
from vexcite.occupants.profiles import PROFILE_STEP_S, check_occupancy_frame
from vexcite.sim.model import N_EXO, StateSpace
from vexcite.weather.frames import STEP_S, year_positions

__all__ = ["SEGMENTS", "WINDOW_PIECE_S", "G_HALF", "window_coefficient", "OccupancyInputs", "occupancy_inputs",
           "advance_with_windows", "sample_thirds"]

#: 5-min profile segments per 15-min step
SEGMENTS = STEP_S // PROFILE_STEP_S
#: the longest piece the simulator integrates with a frozen window conductance [s]
WINDOW_PIECE_S = 30.0
#: g / 2 of the window-airing formula [m/s2]
G_HALF = 9.81 / 2.0
_RHO_C_VENT = 1.05 * 1005.0  # [J/(m3 K)], the reference's ventilation heat capacity of air
_KELVIN = 273.15


def window_coefficient(buildings) -> np.ndarray:
    """``G_win = k f sqrt(|T_air - T_out| / T_out[K])``: ``k`` [W/K] of each building (N,).

    One facade's window (the buildings are square, so every facade's is the same) of area
    ``A_w``: ``k = 1.05 x 1005 x A_w / 3 x sqrt(g / 2 x sqrt(A_w) / 1.5)``.
    """
    A_w = np.array([float(np.mean(b.A_win_facade)) for b in buildings])
    return _RHO_C_VENT * (A_w / 3.0) * np.sqrt(G_HALF * np.sqrt(A_w) / 1.5)


@dataclass(frozen=True)
class OccupancyInputs:
    """The occupants' inputs of N buildings over K 15-min steps.

    Attributes
    ----------
    gains : ndarray (N, K, 3) [W]
        Internal gain in each 5-min third of every step.
    window : ndarray (N, K, 3) [-]
        Window-open fraction in each third.
    """

    gains: np.ndarray
    window: np.ndarray


def occupancy_inputs(n_buildings: int, occupants, index: pd.DatetimeIndex) -> OccupancyInputs:
    """The inputs of every 15-min interval of ``index`` from occupancy frames.

    Parameters
    ----------
    n_buildings : int
        N.
    occupants : occupancy frame or list of N frames
        One household for every building, or one per building (:mod:`vexcite.occupants`); the year
        repeats, like the weather's.
    index : DatetimeIndex
        The 15-min interval starts.
    """
    frames = list(occupants) if isinstance(occupants, (list, tuple)) else [occupants] * n_buildings
    if len(frames) != n_buildings:
        raise ValueError(f"occupants must be one occupancy frame or a list of one per building ({n_buildings}), "
                         f"got a list of {len(frames)}")
    rows = (SEGMENTS * year_positions(index))[:, None] + np.arange(SEGMENTS)[None, :]  # (K, 3) 5-min rows
    K = len(index)
    check_memory(f"the occupants' inputs of {n_buildings} building(s) over {K} 15-min steps",
                 8.0 * n_buildings * K * SEGMENTS * 2 + 1.0 * n_buildings * K * 16)
    gains = np.empty((n_buildings, K, SEGMENTS))
    window = np.empty((n_buildings, K, SEGMENTS))
    seen: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for i, fr in enumerate(frames):
        if id(fr) not in seen:
            check_occupancy_frame(fr, "occupants" if len(set(map(id, frames))) == 1 else f"occupants[{i}]")
            seen[id(fr)] = (fr["Q_int"].to_numpy(float)[rows], fr["window"].to_numpy(float)[rows])
        gains[i], window[i] = seen[id(fr)]
    return OccupancyInputs(gains, window)


def sample_thirds(substeps: int) -> np.ndarray:
    """(substeps,): the 5-min third of a step in which each sub-step starts (whose profile values
    the sub-step holds)."""
    return (np.arange(substeps) * (STEP_S / substeps) // PROFILE_STEP_S).astype(int)


def advance_with_windows(model: StateSpace, rows: np.ndarray, x: np.ndarray, w_mean: np.ndarray,
                         w_slope: np.ndarray, u: np.ndarray, gain: np.ndarray, window: np.ndarray,
                         k_win: np.ndarray, t_from: float, t_to: float) -> np.ndarray:
    """Advance buildings ``rows`` of ``model`` from ``t_from`` to ``t_to`` [s after the step's start]
    with their windows' airing.

    Parameters
    ----------
    model : StateSpace
        The continuous model of all buildings (``rows`` picks theirs).
    rows : ndarray of int (n,)
    x : ndarray (n, 11)
        States at ``t_from`` [degC].
    w_mean, w_slope : ndarray (n, 8)
        The step's exogenous inputs: mean and linear part over the 15-min step.
    u : ndarray (n,)
        Heating signal, held [-].
    gain, window : ndarray (n,)
        Internal gain [W] and window-open fraction, held.
    k_win : ndarray (n,)
        :func:`window_coefficient` of the buildings [W/K].
    t_from, t_to : float
        Within [0, 900].

    Returns
    -------
    ndarray (n, 11)
        The states at ``t_to``. Each piece (at most :data:`WINDOW_PIECE_S`) is integrated exactly for
        its inputs (weather linear in time, u and the gain held) with the window conductance frozen
        at the piece's start.
    """
    A, B, bg, C_air = model.A[rows], model.B[rows], model.B_gain[rows], model.C[rows, 0]
    n, ns = x.shape
    m = max(1, int(np.ceil((t_to - t_from) / WINDOW_PIECE_S - 1e-9)))
    h = (t_to - t_from) / m
    # over a piece the forcing is linear in time, g0 + g1 t / h: with the augmented state
    # [x, 1, t / h] one matrix exponential of size 13 advances it exactly
    M = np.zeros((n, ns + 2, ns + 2))
    M[:, ns + 1, ns] = 1.0 / h
    z = np.zeros((n, ns + 2))
    z[:, ns] = 1.0
    x = x.copy()
    held = B[:, :, N_EXO] * u[:, None] + bg * gain[:, None]  # heater and gains, held
    for i in range(m):
        a = t_from + i * h
        tau_a = 2.0 * a / STEP_S - 1.0
        w0 = w_mean + w_slope * tau_a  # the weather inputs at the piece's start ...
        dw = w_slope * (2.0 * h / STEP_S)  # ... and their change over it
        G = k_win * window * np.sqrt(np.abs(x[:, 0] - w0[:, 0]) / (w0[:, 0] + _KELVIN))  # [W/K]
        M[:, :ns, :ns] = A
        M[:, 0, 0] -= G / C_air
        M[:, :ns, ns] = np.einsum("nij,nj->ni", B[:, :, :N_EXO], w0) + held
        M[:, 0, ns] += G / C_air * w0[:, 0]  # the window's air flow to T_out
        M[:, :ns, ns + 1] = np.einsum("nij,nj->ni", B[:, :, :N_EXO], dw)
        M[:, 0, ns + 1] += G / C_air * dw[:, 0]
        E = scipy.linalg.expm(M * h)
        z[:, :ns] = x
        x = np.einsum("nij,nj->ni", E[:, :ns, :], z)
    return x
