"""Batched building simulator: N buildings advanced together, exact steps, 90 s sub-steps.

The simulator owns, for N buildings, the discretised model (:mod:`vexcite.sim.model`), the
exogenous inputs of every 15-min step of its period (weather turned into equivalent outdoor
temperatures and transmitted solar gains, as the reference's AixLib ``EqAirTemp`` and solar
blocks do) and the current state. It advances all buildings at once, either one 15-min step with
a held heating signal u (as an MPC applies it) or through ``substeps`` sub-steps with a
controller that acts at the sub-step (the 90 s P and PI controllers of BuilDa).

Inputs within an interval. The reference FMU reads its weather continuously (the reader's hourly
spline) and integrates the FourElements model with its own solver, so its inputs change within a
15-min interval. Here each exogenous input of an interval is its mean ``w`` plus a straight line
``s tau`` (``tau`` from -1 at the interval's start to +1 at its end; ``s`` from the weather's node
values, :func:`vexcite.weather.interval_slopes`), and every step is integrated exactly for that
linear input (:func:`vexcite.sim.model.discretize`). A sub-step sees its own part of the line: its
mean ``w + s tau_j`` at its midpoint ``tau_j`` and linear part ``s / substeps``, so that sub-steps
compose exactly to the 15-min step and a controller acting at every sub-step sees the same
physics. The heating signal u is held over each (sub-)step, as the FMU holds its input over a
communication step. Holding the weather at its interval means instead (zero-order hold) leaves
about 0.01-0.015 K RMSE against the FMU over a winter; with the linear part it is about 0.001 K.

Logging convention (see the book's Methods page, *Time and units*): row k of a log is the interval
``[t_k, t_k + 15 min)`` labelled by its start ``t_k``; ``T`` is the indoor air temperature at the *end* of the interval, ``u`` the mean
heating signal over it, ``T_out``, ``Q_dir``, ``Q_dif`` the weather interval means.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from vexcite.buildings import Building
from vexcite.checks import check_memory, finite_array, integer, real_number
from vexcite.control import epoch_seconds
from vexcite.sim.checks import as_buildings, check_u, check_u_array
from vexcite.sim.fused import fused_law
from vexcite.sim.model import N_EXO, N_STATES, Discrete, StateSpace, discretize, state_space
from vexcite.sim.occupancy import (OccupancyInputs, advance_with_windows, occupancy_inputs, sample_thirds,
                                   window_coefficient)
from vexcite.weather import (CITIES, STEP_S, T_OUT_RANGE, check_period, check_timestamp, check_weather_frame,
                             cor_g_coefficients, facade_irradiance, interval_slopes, year_positions)

__all__ = ["Simulator", "SimulationResult", "simulate", "exogenous_inputs", "resolve_weather"]

ABS_WALL = 0.6  # short-wave absorptance of the exterior walls (equivalent outdoor temperature)
ABS_ROOF = 0.4
H_EQ = 25.0  # outdoor heat-transfer coefficient of the equivalent temperature [W/(m2K)]


def resolve_weather(buildings: list[Building], weather) -> list[pd.DataFrame]:
    """One weather frame per building from a frame, a ``{city: frame}`` dict or a list of frames.

    Every frame is checked (:func:`vexcite.weather.check_weather_frame`); a building whose frame
    names another of the known cities in ``attrs["city"]`` gets a ``UserWarning`` (its nominal
    power is sized for its own city's design temperature)."""
    if isinstance(weather, pd.DataFrame):
        check_weather_frame(weather)
        return _warn_other_city(buildings, [weather] * len(buildings))
    if isinstance(weather, dict):
        missing = sorted({b.city for b in buildings} - set(weather))
        if missing:
            raise ValueError(f"weather has no frame for the cities {missing}; it has {sorted(weather)}")
        for city in sorted({b.city for b in buildings}):
            check_weather_frame(weather[city], f"weather[{city!r}]")
        return _warn_other_city(buildings, [weather[b.city] for b in buildings])
    if isinstance(weather, (str, bytes)) or not hasattr(weather, "__iter__"):
        raise TypeError("weather must be a weather frame, a {city: frame} dict or a list of frames, "
                        f"got {type(weather).__name__}")
    frames = list(weather)
    if len(frames) != len(buildings):
        raise ValueError(f"weather must give one frame per building ({len(buildings)}), got {len(frames)}")
    seen = set()
    for i, fr in enumerate(frames):
        if id(fr) not in seen:
            seen.add(id(fr))
            check_weather_frame(fr, f"weather[{i}]")
    return _warn_other_city(buildings, frames)


def _warn_other_city(buildings, frames) -> list[pd.DataFrame]:
    other = sorted({(b.city, fr.attrs.get("city")) for b, fr in zip(buildings, frames)
                    if fr.attrs.get("city") in CITIES and fr.attrs.get("city") != b.city})
    if other:
        warnings.warn(f"buildings run on weather of another city (building's city, weather's): {other}", UserWarning,
                      stacklevel=4)
    return frames


def exogenous_inputs(buildings: list[Building], weather, start, end, *,
                     solar_model: str = "reference",
                     slopes: bool = False) -> tuple[np.ndarray, pd.DatetimeIndex, dict]:
    """Exogenous model inputs of every 15-min interval in ``[start, end)``.

    Returns ``w`` (N, K, 8): T_out, T_eq_wall, T_eq_roof, T_ground [degC] and the transmitted solar
    gain per facade S, W, N, E [W]; the interval index; and the logged weather
    ``{"T_out", "Q_dir", "Q_dif", "Q_glo"}`` arrays (N, K).

    - ``T_eq_wall = T_out + 0.6 sum_j (A_wall,j / A_wall) I_j / 25`` (uncorrected facade irradiance),
      ``T_eq_roof = T_out + 0.4 GHI / 25``; long-wave sky exchange is ignored.
    - Gain of facade j: ``g A_tr,j (beam_j CorG(theta_j) + diffuse_j CorG_diff)``.

    The facade irradiance ``I_j``, ``beam_j`` and ``diffuse_j`` are interval means of the reference's
    instantaneous irradiance chain (:func:`vexcite.weather.facade_irradiance`: no horizon cut-off of
    the direct part, the Modelica Buildings library's Perez model at every sun position), not the
    chain applied to interval-mean weather. ``solar_model`` picks the solar position:
    ``"reference"`` (default) the reference's own formulas, which BuilDa's FMU uses, or ``"pvlib"``
    (NREL SPA; about 0.01-0.02 K warmer-biased against the FMU in winter).

    With ``slopes=True``, ``w`` is (N, K, 16): the eight interval means, then the eight inputs'
    linear parts within the interval (the input is ``mean + slope tau``, ``tau`` from -1 at the
    interval's start to +1 at its end; :func:`vexcite.weather.interval_slopes`). Every input is
    linear in the weather's node values, so the linear parts follow from the same formulas applied
    to the linear parts of T_out, GHI and the facade irradiance (T_ground's is 0).
    """
    buildings = as_buildings(buildings)
    frames = resolve_weather(buildings, weather)
    start, end = check_period(start, end)
    K = int((end - start) // pd.Timedelta(seconds=STEP_S))
    N = len(buildings)
    parts = ("",) + (("_slope",) if slopes else ())
    # the inputs, the logged weather and the per-frame work arrays, before anything is allocated
    check_memory(f"the inputs of {N} building(s) over {K} 15-min steps", 8.0 * N * K * (N_EXO * len(parts) + 4)
                 + 8.0 * K * (N_EXO * len(parts) * N + 64))
    index = pd.date_range(start, end, freq=pd.Timedelta(seconds=STEP_S), inclusive="left")
    w = np.empty((N, K, N_EXO * len(parts)))
    logged = {k: np.zeros((N, K)) for k in ("T_out", "Q_dir", "Q_dif", "Q_glo")}
    # rows of the weather year each interval maps to (the year repeats)
    pos = year_positions(index)
    c0d, c1d = cor_g_coefficients(None)
    U_win = np.array([b.U_window for b in buildings])
    corg_d = c0d + c1d * U_win  # CorG of the diffuse part (N,)
    wf = np.array([b.A_wall_facade / b.A_wall for b in buildings])  # (N, 4)
    gA = np.array([b.g_win * b.A_transparent for b in buildings])  # (N, 4)
    T_ground = np.array([b.T_ground for b in buildings])
    # per distinct weather frame: its buildings at once (weather rows and irradiance computed once);
    # element-wise products only (no BLAS calls, which stall when the cores are shared)
    groups: dict[int, list[int]] = {}
    for i, fr in enumerate(frames):
        groups.setdefault(id(fr), []).append(i)
    buf = np.empty((w.shape[2], max(len(m) for m in groups.values()), K))  # one input per row
    for members in groups.values():
        fr = frames[members[0]]
        g = np.asarray(members)
        fac = facade_irradiance(fr, model=solar_model, rows=pos, slopes=slopes)
        fac.update({k: fr[k].to_numpy(float)[pos] for k in logged})
        if slopes:
            fac["T_out_slope"] = interval_slopes(fr, "T_out", rows=pos)
        for k in logged:
            logged[k][g] = fac[k][None, :]
        cols = buf[:, :len(g)]
        Ug, cg = U_win[g, None], corg_d[g, None]
        for p, sfx in enumerate(parts):
            o = p * N_EXO
            T_out = fac["T_out" + sfx][None, :]
            I_tot, b0, b1, dif = (fac[k + sfx].T for k in ("I_tot", "beam_c0", "beam_c1", "diffuse"))
            cols[o + 0] = T_out
            np.multiply(wf[g, 0, None], I_tot[0][None, :], out=cols[o + 1])
            for j in range(1, 4):
                cols[o + 1] += wf[g, j, None] * I_tot[j][None, :]
            cols[o + 1] *= ABS_WALL / H_EQ
            cols[o + 1] += T_out
            np.add(T_out, (ABS_ROOF / H_EQ) * fac["GHI" + sfx][None, :], out=cols[o + 2])
            cols[o + 3] = T_ground[g, None] if p == 0 else 0.0
            for j in range(4):
                cols[o + 4 + j] = gA[g, j, None] * (b0[j][None, :] + Ug * b1[j][None, :] + cg * dif[j][None, :])
        w[g] = cols.transpose(1, 2, 0)
    return w, index, logged


@dataclass
class SimulationResult:
    """15-min log of a simulation (see the book's Methods page, *Time and units*); arrays are
    (N buildings, K intervals).

    ``index`` holds the interval starts; ``T[:, k]`` is the air temperature at ``index[k] + 15 min``.
    ``x_end`` is the state at the end (N, 11).
    """

    index: pd.DatetimeIndex
    ids: list[str]
    T: np.ndarray
    u: np.ndarray
    T_out: np.ndarray
    Q_dir: np.ndarray
    Q_dif: np.ndarray
    x_end: np.ndarray = field(repr=False, default=None)
    u2: np.ndarray | None = field(repr=False, default=None)

    def series(self, name: str) -> pd.DataFrame:
        """One variable as a wide frame (rows: interval start, columns: building id)."""
        if name not in ("T", "u", "T_out", "Q_dir", "Q_dif"):
            raise ValueError(f"name must be one of T, u, T_out, Q_dir, Q_dif, got {name!r}")
        return pd.DataFrame(getattr(self, name).T, index=self.index, columns=self.ids)

    def to_frame(self) -> pd.DataFrame:
        """Tidy long frame: one row per building and interval (columns id, time, T, u, T_out, Q_dir, Q_dif)."""
        N, K = self.T.shape
        return pd.DataFrame({
            "id": np.repeat(np.asarray(self.ids, dtype=object), K),
            "time": np.tile(self.index.to_numpy(), N),
            "T": self.T.ravel(), "u": self.u.ravel(), "T_out": self.T_out.ravel(),
            "Q_dir": self.Q_dir.ravel(), "Q_dif": self.Q_dif.ravel(),
        })


class Simulator:
    """Advance N buildings together over a period, 15 min per step (paper §2.1).

    Parameters
    ----------
    buildings : list of Building or population DataFrame
        The buildings (one row of every array each).
    weather : weather frame, ``{city: frame}`` or list of frames (one per building)
        Year frames of :mod:`vexcite.weather` (``T_out`` [degC], ``Q_dir``, ``Q_dif``, ``Q_glo``
        [W/m2]); the year repeats, so a December warm-up before a January start reads the same
        year's December.
    start, end : timestamp-like
        Period of the simulator, local standard time; ``end`` exclusive. Steps are 15 min
        (:data:`vexcite.weather.STEP_S` = 900 s).
    substeps : int
        Sub-steps per 15-min step for control laws with a finer step (10 gives BuilDa's 90 s).
    T0 : float
        Initial temperature of every state [degC] (20 at the start of the warm-up).
    solar_model : {"reference", "pvlib"}
        Solar position: the reference simulator's simplified formulas (default; BuilDa's FMU uses
        them, so its indoor temperature is matched to about 0.001 K) or pvlib's NREL SPA.
    occupants : occupancy frame, list of them (one per building) or None
        The households' internal gains and window openings (:mod:`vexcite.occupants`; the year
        repeats, like the weather's); None: an empty house with closed windows, the paper's setting.
        As the reference FMU does, a step (or a control law's sub-step) holds the profiles' values at
        its start; gains enter exactly; where a window is open the step is integrated in pieces with
        the window's air flow (:mod:`vexcite.sim.occupancy`).

    Raises
    ------
    ValueError
        If ``substeps`` is not an integer >= 1, ``T0`` is not in [-70, 70] degC, the period is empty, or the
        weather lacks a building's city; see also :func:`vexcite.sim.checks.as_buildings`.

    Notes
    -----
    The state-space model is the VDI 6007-1 FourElements network of :mod:`vexcite.sim.model`,
    discretised exactly for inputs linear within each (sub-)step (see the module docstring and the
    book's Methods page, *The building model*): ``x+ = Ad x + Bd [w, u] + Bd1 s`` with ``w`` the
    interval means and ``s`` the linear parts of the exogenous inputs, u held.

    Attributes
    ----------
    w : ndarray (N, K, 16)
        Exogenous inputs of every interval: the eight interval means (``w[..., :8]``, the order of
        :data:`vexcite.sim.model.INPUTS` without u; also :attr:`w_mean`), then their linear parts
        within the interval (``w[..., 8:]``, :attr:`w_slope`; see the module docstring).
    disc, disc_sub : Discrete
        The exact discretisation over 15 min and over one sub-step (``Bd`` with ``Bd1`` for the
        linear parts).
    """

    def __init__(self, buildings, weather, start, end, *, substeps: int = 10, T0: float = 20.0,
                 solar_model: str = "reference", occupants=None):
        self.buildings = as_buildings(buildings)
        self.substeps = integer("substeps", substeps, lo=1)
        self.model: StateSpace = state_space(self.buildings)
        self.disc: Discrete = discretize(self.model, STEP_S)
        self.disc_sub: Discrete = discretize(self.model, STEP_S / self.substeps)
        T0 = real_number("T0", T0, lo=T_OUT_RANGE[0], hi=T_OUT_RANGE[1])  # [degC]: 293.15 is a Kelvin mistake
        self.w, self.index, self.weather = exogenous_inputs(self.buildings, weather, start, end,
                                                            solar_model=solar_model, slopes=True)
        self.start = self.index[0]
        n, S, ns, ne = len(self.buildings), self.substeps, N_STATES, N_EXO
        T = lambda a: np.swapaxes(a, 1, 2)  # noqa: E731 - transposed for row-vector products
        # 15-min step: x+ = x Ad^T + [w, s] [Bw^T; B1w^T] + u b^T
        self._BwT = np.ascontiguousarray(np.concatenate([T(self.disc.Bd[:, :, :ne]),
                                                         T(self.disc.Bd1[:, :, :ne])], axis=1))
        self._bu = self.disc.Bd[:, :, ne]
        self._AdT = np.ascontiguousarray(T(self.disc.Ad))
        # sub-step j of S sees the mean w + s tau_j and the linear part s / S of the interval's input,
        # tau_j = (2 j + 1) / S - 1: x+ = x Ad^T + e + tau_j g + u b^T with
        # e = w Bw^T + s B1w^T / S and g = s Bw^T (sub-step matrices), [e, g] = [w, s] P
        Bw_s, B1_s = T(self.disc_sub.Bd[:, :, :ne]), T(self.disc_sub.Bd1[:, :, :ne])
        P = np.zeros((n, 2 * ne, 2 * ns))
        P[:, :ne, :ns] = Bw_s
        P[:, ne:, :ns] = B1_s / S
        P[:, ne:, ns:] = Bw_s
        self._P_sub = P
        self._tau_sub = (2.0 * np.arange(S) + 1.0) / S - 1.0
        self._bu_sub = self.disc_sub.Bd[:, :, ne]
        self._AdT_sub = np.ascontiguousarray(T(self.disc_sub.Ad))
        self._t0 = epoch_seconds(self.start)
        # fused sub-step update: [x, 1, tau_j, u] @ [[Ad^T], [e], [g], [b^T]] -> x+, one matmul each
        self._M_sub = np.zeros((n, ns + 3, ns))
        self._M_sub[:, :ns, :] = self._AdT_sub
        self._M_sub[:, ns + 2, :] = self._bu_sub
        eg = self._M_sub[:, ns:ns + 2, :].view()
        eg.shape = (n, 1, 2 * ns)  # rows e and g as one row, a view (raises if it cannot be one)
        self._eg = eg
        # row vectors [x, 1, tau_j, u] of the sub-steps j = 0 .. S (the last one: the state reached),
        # their constant columns set once
        self._Z = np.zeros((S + 1, n, 1, ns + 3))
        self._Z[:, :, 0, ns] = 1.0
        self._Z[:S, :, 0, ns + 1] = self._tau_sub[:, None]
        Z = self._Z  # views of each sub-step's row vector, its T and u, and where it writes the next state
        self._Z_views = ([Z[j] for j in range(S)], [Z[j][:, 0, 0] for j in range(S)],
                         [Z[j][:, 0, ns + 2] for j in range(S)], [Z[j + 1][:, :, :ns] for j in range(S)])
        self._U = np.zeros((S, n))
        self.occupancy: OccupancyInputs | None = None
        if occupants is not None:
            self._init_occupants(occupants)
        self.k = 0
        self.x = np.full((self.n, N_STATES), float(T0))

    def _init_occupants(self, occupants) -> None:
        """The occupants' inputs and their discretisation (see :mod:`vexcite.sim.occupancy`)."""
        occ = self.occupancy = occupancy_inputs(self.n, occupants, self.index)
        gain_model = dataclasses.replace(self.model, B=self.model.B_gain[:, :, None])
        #: (N, 11): a 15-min step with the internal gain Q_int [W] held adds ``Q_int * gain_step`` to the state
        self.gain_step = discretize(gain_model, STEP_S).Bd[:, :, 0]
        self._gain_sub = discretize(gain_model, STEP_S / self.substeps).Bd[:, :, 0]  # over a sub-step
        self._sub_third = sample_thirds(self.substeps)  # the third whose values each sub-step holds
        self._k_win = window_coefficient(self.buildings)
        self._open_sub = occ.window[:, :, self._sub_third] > 0.0  # (N, K, S)
        self._open_step = occ.window[:, :, 0] > 0.0  # (N, K): a 15-min step holds the values at its start

    @property
    def w_mean(self) -> np.ndarray:
        """Interval means of the eight exogenous inputs (N, K, 8), a view of ``w``."""
        return self.w[:, :, :N_EXO]

    @property
    def w_slope(self) -> np.ndarray:
        """Linear parts of the eight exogenous inputs within each interval (N, K, 8), a view of ``w``."""
        return self.w[:, :, N_EXO:]

    # ----- basic properties ---------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of buildings."""
        return len(self.buildings)

    @property
    def n_steps(self) -> int:
        """Number of 15-min steps in the period."""
        return len(self.index)

    @property
    def ids(self) -> list[str]:
        return [b.id for b in self.buildings]

    @property
    def T(self) -> np.ndarray:
        """Current indoor air temperature (N,) [degC]."""
        return self.x[:, 0].copy()

    @property
    def time(self) -> pd.Timestamp:
        """Start of the next interval."""
        return self.start + pd.Timedelta(seconds=STEP_S * self.k)

    def get_state(self) -> dict:
        """A copy of the simulator state (states and step counter)."""
        return {"x": self.x.copy(), "k": self.k}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state`."""
        if not isinstance(state, dict) or "x" not in state or "k" not in state:
            raise TypeError("state must be a dict from get_state() with 'x' and 'k'")
        x = finite_array("state['x']", state["x"], shape=self.x.shape)
        k = integer("state['k']", state["k"], lo=0, hi=self.n_steps)
        self.x = x.copy()
        self.k = k

    def step_index(self, time) -> int:
        """Index of the interval starting at ``time``."""
        t = check_timestamp("time", time)
        k = (t - self.start) / pd.Timedelta(seconds=STEP_S)
        if k != int(k) or not 0 <= k <= self.n_steps:
            raise ValueError(f"time {t} is not a 15-min step of the simulator's period "
                             f"[{self.start}, {self.index[-1] + pd.Timedelta(seconds=STEP_S)}]")
        return int(k)

    def _check_k(self, n: int = 1) -> None:
        if self.k + n > self.n_steps:
            raise ValueError(f"the simulator's period ends at step {self.n_steps}; cannot advance "
                             f"{n} step(s) from step {self.k}")

    # ----- stepping -----------------------------------------------------------------------
    def step(self, u) -> np.ndarray:
        """Advance one 15-min step with u held over it; returns T at the end of the step (N,)."""
        self._check_k()
        u = check_u(u, self.n)
        e = np.matmul(self.w[:, self.k, None, :], self._BwT)[:, 0, :]
        x = np.matmul(self.x[:, None, :], self._AdT)[:, 0, :] + e + self._bu * u[:, None]
        occ = self.occupancy
        if occ is not None:  # the profiles' values at the step's start, held (as the reference FMU does)
            x += occ.gains[:, self.k, 0, None] * self.gain_step
            rows = np.flatnonzero(self._open_step[:, self.k])
            if rows.size:
                x[rows] = self._with_windows(rows, self.x[rows], u[rows], 0, 0.0, float(STEP_S))
        self.x = x
        self.k += 1
        return self.x[:, 0].copy()

    def held_gains(self, k: int, H: int) -> np.ndarray:
        """The internal gains [W] that the 15-min steps ``k .. k + H - 1`` hold (each step's value at its
        start, as :meth:`step` holds it), (N, H); zeros without occupants or past the period's end."""
        out = np.zeros((self.n, H))
        if self.occupancy is not None:
            g = self.occupancy.gains[:, k:k + H, 0]
            out[:, :g.shape[1]] = g
        return out

    def _with_windows(self, rows: np.ndarray, x: np.ndarray, u: np.ndarray, third: int, t_from: float,
                      t_to: float) -> np.ndarray:
        """States of ``rows`` advanced from ``t_from`` to ``t_to`` [s into step k] with their windows,
        holding the profiles' values of 5-min ``third`` of the step."""
        occ, k = self.occupancy, self.k
        return advance_with_windows(self.model, rows, x, self.w[rows, k, :N_EXO], self.w[rows, k, N_EXO:], u,
                                    occ.gains[rows, k, third], occ.window[rows, k, third], self._k_win[rows],
                                    t_from, t_to)

    def step_controller(self, controller) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance one 15-min step with a controller acting every sub-step.

        The controller is called as ``controller(T, t)`` with the current air temperature (N,)
        and the sub-step start time ``t`` [s since 1970-01-01 00:00 local standard time, see
        :func:`vexcite.control.epoch_seconds`] and returns u (N,) in [0, 1]. A
        :class:`~vexcite.control.PLaw` or :class:`~vexcite.control.PILaw` whose set point is not a
        function of time is evaluated without the call (:func:`vexcite.sim.fused.fused_law`), with
        the same result to the bit.
        Returns (T at the end (N,), mean u over the step (N,), mean u^2 over the step (N,)).
        """
        return self._step_law(controller, fused_law(controller, self.n))

    def _step_law(self, controller, kernel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`step_controller` with the controller's fused kernel (None: call it)."""
        self._check_k()
        S = self.substeps
        dt = STEP_S / S
        ns = N_STATES
        np.matmul(self.w[:, self.k, None, :], self._P_sub, out=self._eg)
        Z, M = self._Z, self._M_sub
        Z[0, :, 0, :ns] = self.x
        t0 = self._t0 + self.k * STEP_S
        times = [t0 + s * dt for s in range(S)]
        if kernel is not None:
            kernel.begin(times)
        occ = self.occupancy
        if occ is not None:  # each sub-step holds the profiles' values at its start
            q_sub = occ.gains[:, self.k][:, self._sub_third]  # (N, S)
            open_sub = self._open_sub[:, self.k]  # (N, S)
        zs, Ts, us, nexts = self._Z_views
        for s in range(S):
            if kernel is not None:
                kernel.signal(s, Ts[s], us[s])
            else:
                u = controller(Ts[s].copy(), times[s])  # a copy: a law must not reach the state
                if getattr(u, "shape", ()) not in ((), (self.n,)):
                    raise ValueError(f"the controller returned u of shape {np.shape(u)}, expected ({self.n},) (one "
                                     "per building)")
                us[s][:] = u
            np.matmul(zs[s], M, out=nexts[s])
            if occ is not None:
                zb = Z[s + 1]
                zb[:, 0, :ns] += q_sub[:, s, None] * self._gain_sub
                rows = np.flatnonzero(open_sub[:, s])
                if rows.size:
                    zb[rows, 0, :ns] = self._with_windows(rows, Z[s, rows, 0, :ns], Z[s, rows, 0, ns + 2],
                                                          int(self._sub_third[s]), s * dt, (s + 1) * dt)
        if kernel is not None:
            kernel.end()
        U = self._U
        U[:] = Z[:S, :, 0, ns + 2]
        if not (U.min() >= 0.0 and U.max() <= 1.0):  # False for NaN too
            bad = ~((U >= 0.0) & (U <= 1.0))
            j, i = np.unravel_index(int(np.argmax(bad)), bad.shape)
            raise ValueError(f"the controller returned u outside [0, 1]: {float(U[j, i])!r} for building {i} at "
                             f"sub-step {j} of step {self.k} ({pd.Timestamp(t0 + j * dt, unit='s')})")
        self.x = Z[S, :, 0, :ns].copy()
        self.k += 1
        # the means as ndarray.mean takes them (a sum over the sub-steps, then a division)
        return self.x[:, 0].copy(), np.add.reduce(U, axis=0) / S, np.add.reduce(U * U, axis=0) / S

    def run(self, control, n_steps: int | None = None) -> SimulationResult:
        """Run ``n_steps`` steps (default: to the end) with an array of u or a controller.

        ``control``: a number, an array (N, n_steps) or (n_steps,) of u in [0, 1] held per 15-min step, or a
        controller (see :meth:`step_controller`).
        """
        n_steps = self.n_steps - self.k if n_steps is None else integer("n_steps", n_steps, lo=0)
        self._check_k(n_steps)
        k0 = self.k
        T = np.zeros((self.n, n_steps))
        U = np.zeros((self.n, n_steps))
        U2 = np.zeros((self.n, n_steps))
        if callable(control):
            kernel = fused_law(control, self.n)  # nothing changes the law's settings within the run
            for i in range(n_steps):
                T[:, i], U[:, i], U2[:, i] = self._step_law(control, kernel)
        else:
            u = check_u_array(control, self.n, n_steps)
            for i in range(n_steps):
                T[:, i] = self.step(u[:, i])
            U, U2 = u, u * u
        sl = slice(k0, k0 + n_steps)
        return SimulationResult(index=self.index[sl], ids=self.ids, T=T, u=U,
                                T_out=self.weather["T_out"][:, sl], Q_dir=self.weather["Q_dir"][:, sl],
                                Q_dif=self.weather["Q_dif"][:, sl], x_end=self.x.copy(), u2=U2)


def _warmup(warmup) -> pd.Timedelta:
    """``warmup`` as a duration >= 0 on the 15-min grid (bare numbers other than 0 are refused: pandas
    reads them as ns)."""
    if not isinstance(warmup, bool) and isinstance(warmup, (int, float, np.number)) and warmup == 0:
        return pd.Timedelta(0)
    if isinstance(warmup, (bool, int, float, np.number)):
        raise ValueError(f"warmup must be a duration such as '14D' or pd.Timedelta(days=14), got {warmup!r}")
    try:
        d = pd.Timedelta(warmup)
    except (TypeError, ValueError) as e:
        raise ValueError(f"warmup must be a duration such as '14D', got {warmup!r} ({e})") from None
    if d is pd.NaT or d < pd.Timedelta(0) or d % pd.Timedelta(seconds=STEP_S) != pd.Timedelta(0):
        raise ValueError(f"warmup must be a duration >= 0 in whole 15-min steps, got {warmup!r}")
    return d


def simulate(buildings, weather, control, start, end, *, substeps: int = 10, T0: float = 20.0,
             warmup=None, warmup_control=None, solar_model: str = "reference", occupants=None) -> SimulationResult:
    """Simulate buildings from ``start`` to ``end`` (exclusive) and return the 15-min log (paper §2.1).

    Parameters
    ----------
    buildings : list of Building or population DataFrame
        The buildings, simulated together.
    weather : weather frame, ``{city: frame}`` or list of frames
        Weather years of :mod:`vexcite.weather` (``T_out`` [degC], irradiance [W/m2]).
    control : float, array (N, K) or (K,) of u in [0, 1], or a control law ``(T, t) -> u``
        The heating signal [-] (a fraction of each building's nominal power), held over each 15-min
        step; K is the number of 15-min steps in ``[start, end)``. A control law
        (:class:`vexcite.control.ControlLaw`) is called every sub-step (``substeps`` per 15 min; 10
        gives the 90 s of BuilDa's P and PI laws) with the air temperature (N,) [degC] and the
        sub-step start time [s since 1970-01-01, local standard time].
    start, end : timestamp-like
        The logged period, local standard time.
    substeps : int
        Sub-steps per 15-min step of a control law.
    T0 : float
        Initial temperature of every state [degC].
    warmup : timedelta-like or None
        If given, the simulation starts ``warmup`` before ``start`` (all states at ``T0``) and the
        warm-up is simulated but not returned (the source data use 14 days; see the book's Methods
        page, *Source data*).
    warmup_control : control for the warm-up
        Default: ``control`` if it is a control law, else free float u = 0.
    solar_model : {"reference", "pvlib"}
        Solar position (see :class:`Simulator`).
    occupants : occupancy frame, list of them or None
        The households' internal gains and window openings (see :class:`Simulator`); None: none.

    Returns
    -------
    SimulationResult
        The 15-min log of ``[start, end)``: ``T`` [degC] at the end of each interval, ``u`` [-] and
        ``u2`` its interval means of u and u^2, the weather interval means ``T_out`` [degC],
        ``Q_dir``, ``Q_dif`` [W/m2], and the final state.

    Raises
    ------
    ValueError
        If ``control`` has the wrong shape or values outside [0, 1], a control law returns u outside
        [0, 1], or an argument of :class:`Simulator` is invalid.

    Notes
    -----
    Each step is integrated exactly for the heating signal held and the weather inputs linear
    within the interval (see the module docstring and the book's Methods page, *The building
    model*).
    """
    start, end = check_period(start, end)
    s0 = start - _warmup(warmup) if warmup is not None else start
    sim = Simulator(buildings, weather, s0, end, substeps=substeps, T0=T0, solar_model=solar_model,
                    occupants=occupants)
    k_start = sim.step_index(start)
    if k_start:
        wc = warmup_control if warmup_control is not None else (control if callable(control) else 0.0)
        if callable(wc):
            sim.run(wc, k_start)
        else:
            sim.run(check_u_array(wc, sim.n, k_start), k_start)
    return sim.run(control)
