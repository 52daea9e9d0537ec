"""The VDI 6007-1 FourElements thermal network as a batched linear state-space model (paper §2.1;
see the book's Methods page, *The building model*).

One building is a thermal network of 18 nodes: the air node, the capacities of the four elements
(exterior walls, roof, floor, interior mass) and the massless nodes (the five indoor surfaces and
the two tiny outer capacities of roof and floor, which are treated as massless). Massless nodes
are eliminated exactly (Kron reduction), leaving 11 states:

====  =========================================================
 0    indoor air
 1-3  exterior wall C1..C3 (inside to outside)
 4-5  roof C1, C2
 6-7  floor C1, C2
 8-10 interior mass C1..C3 (surface to adiabatic centre)
====  =========================================================

The model is ``dx/dt = A x + B w`` with the input vector (``INPUTS``)

``w = [T_out, T_eq_wall, T_eq_roof, T_ground, Q_sol_S, Q_sol_W, Q_sol_N, Q_sol_E, u]``

(temperatures [degC], transmitted solar gains per facade [W], heating signal u [-], with the heater
``P_nom u`` [W] fully convective to the air). Every array carries a leading building axis.

Discretisation (:func:`discretize`) is exact for inputs that are linear in time over the step,
through the matrix exponential of an augmented matrix, batched over buildings
(:func:`scipy.linalg.expm`). Over a step of ``dt`` seconds an input is written as its mean ``w``
plus its linear part ``s tau``, with ``tau`` running from -1 at the start of the step to +1 at its
end (``s``, half the change over the step, is the first Legendre coefficient of the input over the
step), and ``x+ = Ad x + Bd w + Bd1 s``. With ``s = 0`` this is the zero-order hold. The reference
(the FourElements model of AixLib that BuilDa exports, integrated by the FMU's own solver) sees its
weather inputs change continuously within a 15-min interval; holding them at their interval means
alone leaves about 0.01 K of indoor-temperature error, the linear part takes it to about 0.001 K.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from vexcite.buildings import Building
from vexcite.sim.checks import as_buildings

__all__ = ["STATES", "INPUTS", "N_STATES", "N_INPUTS", "StateSpace", "state_space", "Discrete",
           "discretize"]

STATES = ("air", "wall1", "wall2", "wall3", "roof1", "roof2", "floor1", "floor2",
          "int1", "int2", "int3")
INPUTS = ("T_out", "T_eq_wall", "T_eq_roof", "T_ground", "Q_sol_S", "Q_sol_W", "Q_sol_N",
          "Q_sol_E", "u")
N_STATES = len(STATES)
N_INPUTS = len(INPUTS)
N_EXO = N_INPUTS - 1  # inputs other than u

# convective coefficients indoors [W/(m2 K)] and radiative exchange coefficient (the reference
# model's, see the book's Methods page, *The building model*)
H_CONV = {"wall": 2.5, "win": 2.5, "int": 2.5, "floor": 0.7, "roof": 5.0}
H_RAD = 5.0
H_OUT_WALL = 20.0 + 5.0  # outdoor convection + radiation, walls and roof
H_OUT_WIN = 20.0
RATIO_SOLAR_CONV = 0.09  # share of transmitted solar gain that goes straight to the air
GAIN_CONVECTIVE_FRACTION = 0.4  # share of the occupants' internal gains that goes to the air (the reference's)

# algebraic (massless) nodes, after the 11 states
_SURF = ("s_wall", "s_win", "s_int", "s_floor", "s_roof")
_ALG = _SURF + ("roof3", "floor3")
_NODES = STATES + _ALG
_IDX = {n: i for i, n in enumerate(_NODES)}
_BOUND = ("T_out", "T_eq_wall", "T_eq_roof", "T_ground")


@dataclass(frozen=True)
class StateSpace:
    """Continuous-time model of N buildings: ``dx/dt = A x + B w``.

    Attributes
    ----------
    A : ndarray (N, 11, 11) [1/s]
    B : ndarray (N, 11, 9) [K/s per input unit]
    C : ndarray (N, 11) heat capacities of the states [J/K]
    P_nom : ndarray (N,) nominal heating power [W]
    K_alg : ndarray (N, 7, 11), L_alg : ndarray (N, 7, 9)
        Massless node temperatures ``T_alg = K_alg x + L_alg w`` (surfaces s_wall, s_win, s_int,
        s_floor, s_roof, then roof3, floor3).
    G_bound : ndarray (N, 18, 4)
        Conductances [W/K] from each network node to the boundary temperatures T_out, T_eq_wall,
        T_eq_roof, T_ground (for heat-loss accounting).
    B_gain : ndarray (N, 11) [K/s per W]
        Input column of the occupants' internal gain ``Q_int`` [W]: 40 % convective to the air,
        60 % radiative, shared among the five indoor surfaces by area (windows included), as in the
        reference (:mod:`vexcite.sim.occupancy`).
    L_alg_gain : ndarray (N, 7) [K per W]
        The gain's term of the massless node temperatures (:meth:`node_temperatures` with ``gain``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    P_nom: np.ndarray
    K_alg: np.ndarray
    L_alg: np.ndarray
    G_bound: np.ndarray
    B_gain: np.ndarray
    L_alg_gain: np.ndarray

    @property
    def n_buildings(self) -> int:
        return self.A.shape[0]

    def node_temperatures(self, x: np.ndarray, w: np.ndarray, gain: np.ndarray | None = None) -> np.ndarray:
        """All 18 node temperatures [degC] from states ``x`` (N, 11), inputs ``w`` (N, 9) and, in an
        inhabited house, the internal gains ``gain`` (N,) [W]."""
        alg = np.einsum("nij,nj->ni", self.K_alg, x) + np.einsum("nij,nj->ni", self.L_alg, w)
        if gain is not None:
            alg = alg + self.L_alg_gain * np.asarray(gain, float)[:, None]
        return np.concatenate([x, alg], axis=1)


def _network(b: Building):
    """Capacities (18,), conductance matrix (18, 18), boundary conductances (18, 4), injection (18, 9)."""
    rc = b.rc_parameters()
    n = len(_NODES)
    G = np.zeros((n, n))
    Gb = np.zeros((n, len(_BOUND)))
    E = np.zeros((n, N_INPUTS))  # heat injected per unit of the Q inputs and u
    cap = np.zeros(n)

    def link(a, c, g):
        i, j = _IDX[a], _IDX[c]
        G[i, j] += g
        G[j, i] += g

    A_s = {"s_wall": b.A_wall, "s_win": b.A_win, "s_int": b.A_int, "s_floor": b.A_floor,
           "s_roof": b.A_roof}
    # moist air as the reference's air volume has it: 1.2 kg/m3 x (0.99 x 1006 + 0.01 x 1860) J/(kg K)
    cap[_IDX["air"]] = 1.2 * (0.99 * 1006.0 + 0.01 * 1860.0) * b.V_air
    # convection air <-> surfaces
    for key, s in zip(("wall", "win", "int", "floor", "roof"), _SURF):
        link("air", s, H_CONV[key] * A_s[s])
    # radiation between every pair of surfaces: 5 x min(A_i, A_j)
    for i, si in enumerate(_SURF):
        for sj in _SURF[i + 1:]:
            link(si, sj, H_RAD * min(A_s[si], A_s[sj]))
    # exterior wall: s_wall -R1- C1 -R2- C2 -R3- C3 -(R_rem + outdoor film)- T_eq_wall
    R, C = rc["R_ext"], rc["C_ext"]
    link("s_wall", "wall1", 1 / R[0])
    link("wall1", "wall2", 1 / R[1])
    link("wall2", "wall3", 1 / R[2])
    Gb[_IDX["wall3"], 1] = 1 / (R[3] + 1 / (H_OUT_WALL * b.A_wall))
    cap[[_IDX["wall1"], _IDX["wall2"], _IDX["wall3"]]] = C
    # roof: s_roof -R1- C1 -R2- C2 -R3- (C3 ~ 0) -(R_rem + film)- T_eq_roof
    R, C = rc["R_roof"], rc["C_roof"]
    link("s_roof", "roof1", 1 / R[0])
    link("roof1", "roof2", 1 / R[1])
    link("roof2", "roof3", 1 / R[2])
    Gb[_IDX["roof3"], 2] = 1 / (R[3] + 1 / (H_OUT_WALL * b.A_roof))
    cap[[_IDX["roof1"], _IDX["roof2"]]] = C[:2]
    # floor: s_floor -R1- C1 -R2- C2 -R3- (C3 ~ 0) -R_rem- ground (fixed temperature)
    R, C = rc["R_floor"], rc["C_floor"]
    link("s_floor", "floor1", 1 / R[0])
    link("floor1", "floor2", 1 / R[1])
    link("floor2", "floor3", 1 / R[2])
    Gb[_IDX["floor3"], 3] = 1 / R[3]
    cap[[_IDX["floor1"], _IDX["floor2"]]] = C[:2]
    # interior mass: s_int -R1- C1 -R2- C2 -R3- C3 (adiabatic)
    R, C = rc["R_int"], rc["C_int"]
    link("s_int", "int1", 1 / R[0])
    link("int1", "int2", 1 / R[1])
    link("int2", "int3", 1 / R[2])
    cap[[_IDX["int1"], _IDX["int2"], _IDX["int3"]]] = C
    # window: s_win -(R_win + outdoor film)- T_out
    Gb[_IDX["s_win"], 0] = 1 / (rc["R_win"] + 1 / (H_OUT_WIN * b.A_win))
    # ventilation to the air: 1.05 x 1005 x V / 3600 x n [W/K]
    Gb[_IDX["air"], 0] += 1.05 * 1005.0 * b.V_air / 3600.0 * b.air_change_rate
    # heater: P_nom u, fully convective
    E[_IDX["air"], 8] = b.P_nom
    # solar: 9 % to the air, 91 % radiative, facade j's gain to every surface but its own wall/window
    A_tot = sum(A_s.values())
    for j in range(4):
        col = 4 + j
        E[_IDX["air"], col] = RATIO_SOLAR_CONV
        denom = A_tot - b.A_wall_facade[j] - b.A_win_facade[j]
        own = {"s_wall": b.A_wall_facade[j], "s_win": b.A_win_facade[j]}
        for s in _SURF:
            E[_IDX[s], col] = (1 - RATIO_SOLAR_CONV) * (A_s[s] - own.get(s, 0.0)) / denom
    # occupants' internal gain: 40 % convective, 60 % radiative to every surface by area
    e_gain = np.zeros(n)
    e_gain[_IDX["air"]] = GAIN_CONVECTIVE_FRACTION
    for s in _SURF:
        e_gain[_IDX[s]] = (1 - GAIN_CONVECTIVE_FRACTION) * A_s[s] / A_tot
    return cap, G, Gb, E, e_gain


def state_space(buildings: list[Building]) -> StateSpace:
    """Reduced (11-state) continuous-time model of each building, stacked along axis 0."""
    buildings = as_buildings(buildings)
    nd = N_STATES
    A, B, Cs, K_alg, L_alg, Gbs, P, Bg, Lg = [], [], [], [], [], [], [], [], []
    networks: dict[int, tuple] = {}  # a building listed twice (e.g. in two winters) is reduced once
    for b in buildings:
        if not isinstance(b, Building):
            raise TypeError(f"buildings must be Building objects, got {type(b).__name__}")
        if id(b) in networks:
            for out, part in zip((A, B, Cs, K_alg, L_alg, Gbs, P, Bg, Lg), networks[id(b)]):
                out.append(part)
            continue
        cap, G, Gb, E, e_gain = _network(b)
        # Laplacian: L T = sum_j g_ij (T_i - T_j) + sum_b gb_i T_i
        L = np.diag(G.sum(axis=1) + Gb.sum(axis=1)) - G
        # inputs: boundary temperatures feed through Gb, heat inputs through E
        W = np.zeros((len(_NODES), N_INPUTS))
        W[:, :4] = Gb
        W[:, 4:] = E[:, 4:]
        d, a = slice(0, nd), slice(nd, None)
        Laa_inv = np.linalg.inv(L[a, a])
        Ka = -Laa_inv @ L[a, d]
        La = Laa_inv @ W[a]
        L_red = L[d, d] + L[d, a] @ Ka
        W_red = W[d] - L[d, a] @ La
        c = cap[d]
        A.append(-L_red / c[:, None])
        B.append(W_red / c[:, None])
        Cs.append(c)
        K_alg.append(Ka)
        L_alg.append(La)
        Gbs.append(Gb)
        P.append(b.P_nom)
        lg = Laa_inv @ e_gain[a]
        Bg.append((e_gain[d] - L[d, a] @ lg) / c)
        Lg.append(lg)
        networks[id(b)] = tuple(out[-1] for out in (A, B, Cs, K_alg, L_alg, Gbs, P, Bg, Lg))
    return StateSpace(A=np.array(A), B=np.array(B), C=np.array(Cs), P_nom=np.array(P),
                      K_alg=np.array(K_alg), L_alg=np.array(L_alg), G_bound=np.array(Gbs),
                      B_gain=np.array(Bg), L_alg_gain=np.array(Lg))


@dataclass(frozen=True)
class Discrete:
    """Exact discretisation ``x+ = Ad x + Bd w + Bd1 s`` over ``dt`` seconds.

    ``w`` (N, 9) are the inputs' means over the step and ``s`` (N, 9) their linear parts: the input
    is ``w + s tau`` with ``tau`` from -1 (start of the step) to +1 (end). ``Bd`` alone is the
    zero-order hold (inputs held at ``w``). ``Fx``, ``Fw``, ``Fw1`` give the state integral over the
    step, ``int x dt = Fx x + Fw w + Fw1 s`` [K s] (used for energy accounting).
    """

    dt: float
    Ad: np.ndarray
    Bd: np.ndarray
    Fx: np.ndarray | None = None
    Fw: np.ndarray | None = None
    Bd1: np.ndarray | None = None
    Fw1: np.ndarray | None = None


def discretize(ss: StateSpace, dt: float, *, integrals: bool = False) -> Discrete:
    """Exact discretisation over ``dt`` [s] for inputs linear in time, batched over buildings.

    The input over the step is ``v(t) = v0 + r t / dt`` (``0 <= t <= dt``); in the augmented system
    ``x' = A x + B v``, ``v' = r / dt``, ``r' = 0`` the matrix exponential

    ``expm([[A, B, 0], [0, 0, I/dt], [0, 0, 0]] dt) = [[Ad, Bd, R], [0, I, I], [0, 0, I]]``

    gives ``x+ = Ad x + Bd v0 + R r``. In the mean/linear-part form ``v0 = w - s``, ``r = 2 s``:
    ``x+ = Ad x + Bd w + (2 R - Bd) s``, so ``Bd1 = 2 R - Bd``. With ``integrals=True`` the
    augmented matrix gets a further block row ``y' = x`` so that the state integral over the step
    comes out too (``Fx``, ``Fw``, ``Fw1`` likewise).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    N, n, m = ss.B.shape
    iv, ir, iy = n, n + m, n + 2 * m
    size = iy + (n if integrals else 0)
    M = np.zeros((N, size, size))
    M[:, :n, :n] = ss.A
    M[:, :n, iv:ir] = ss.B
    M[:, iv:ir, ir:iy] = np.eye(m) / dt
    if integrals:
        M[:, iy:, :n] = np.eye(n)
    # one exponential per distinct matrix (a building listed twice, e.g. in two winters); expm works
    # matrix by matrix, so this changes no bit of the result
    flat = M.reshape(N, -1)
    distinct, where = np.unique(flat, axis=0, return_inverse=True)
    if len(distinct) < N:
        E = scipy.linalg.expm(distinct.reshape(-1, size, size) * dt)[where.reshape(-1)]
    else:
        E = scipy.linalg.expm(M * dt)
    Ad = E[:, :n, :n].copy()
    Bd = E[:, :n, iv:ir].copy()
    Bd1 = 2.0 * E[:, :n, ir:iy] - Bd
    if integrals:
        Fw = E[:, iy:, iv:ir].copy()
        return Discrete(dt, Ad, Bd, E[:, iy:, :n].copy(), Fw, Bd1, 2.0 * E[:, iy:, ir:iy] - Fw)
    return Discrete(dt, Ad, Bd, Bd1=Bd1)
