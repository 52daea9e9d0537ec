"""What the controllers know: weather forecasts with errors that grow with lead time, and a noisy
thermometer (beyond the paper; the book's Methods page, *Imperfect information*).

The paper's controllers see a perfect weather forecast and the true air temperature. Here a closed
loop can hand them instead

- a **forecast** whose errors grow with lead time, at one of the levels of :data:`FORECAST_LEVELS`.
  At each 15-min step the forecast of the next H intervals is the true weather plus an error path:
  an additive error on the outdoor temperature and a multiplicative one on the irradiance (direct
  and diffuse alike: a cloud-cover error), each an AR(1) process along the lead time from 0 at
  lead 0 (now), ``e_h = rho e_(h-1) + kappa z_h`` for the intervals h = 1 .. H ahead, with ``rho`` =
  :data:`LEAD_RHO` per 15 min, scaled so that its sd 24 h ahead is the level's (:data:`LEVELS`:
  0.5, 1.5 and 3 K for temperature, 10, 30 and 50 % for irradiance, spanning good to poor
  day-ahead forecasts; a medium forecast is then 0.45 K and 9 % off one hour ahead and 1.3 K and
  26 % twelve hours ahead). Each step draws a new path (seeded by the step), the same for every
  controller and every copy of a target, so controllers are compared on the same forecasts;
- a **thermometer** with Gaussian noise of sd ``sensor_noise_K`` on every reading the controllers
  get (the P and PI laws at each sub-step, the warm-up's included; the data-driven MPCs' lookback
  and fits); the costs and the oracle MPC's state (it reads the plant's state, as in the paper)
  use the true temperature.

The occupants' internal gains, where a closed loop has occupants, are told to no controller
(:func:`vexcite.mpc.loop.run_closed_loop`), except the oracle MPC built to have perfect information
(``OracleMPC(knows_occupants=True)``). The noisy thermometer also drives December's standard
operation (the same thermometer), so the plant's state on 1 January differs a little from a run
with an exact thermometer: the plant is affected through what the controllers do.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from vexcite.checks import integer, real_number

__all__ = ["FORECAST_LEVELS", "LEVELS", "LEAD_RHO", "Information", "Forecast", "NoisyThermometer",
           "error_sd", "perturb_weather", "perturb_inputs", "information_rows", "information_record"]

#: the forecast levels, from perfect to poor
FORECAST_LEVELS = ("none", "low", "medium", "high")
#: sd of the error 24 h ahead per level: outdoor temperature [K], irradiance [relative]
LEVELS = {"none": (0.0, 0.0), "low": (0.5, 0.1), "medium": (1.5, 0.3), "high": (3.0, 0.5)}
#: correlation of the error from one 15-min lead step to the next
LEAD_RHO = 0.99
_DAY = 96  # 15-min steps in 24 h


def error_sd(sd_24h: float, lead: np.ndarray) -> np.ndarray:
    """The error's sd ``lead`` 15-min steps ahead (1 = the interval about to begin) for a level whose
    sd 24 h ahead is ``sd_24h``."""
    lead = np.asarray(lead, float)
    r2 = LEAD_RHO * LEAD_RHO
    return sd_24h * np.sqrt((1.0 - r2 ** lead) / (1.0 - r2 ** _DAY))


@dataclass(frozen=True)
class Information:
    """What the controllers of a closed loop are told (all defaults: the paper's perfect information).

    Attributes
    ----------
    forecast : str
        Weather-forecast level, one of :data:`FORECAST_LEVELS`.
    sensor_noise_K : float
        sd of the thermometer's noise [K], in [0, 2].
    seed : int
        Seed of the forecast errors and of the noise.
    """

    forecast: str = "none"
    sensor_noise_K: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if self.forecast not in FORECAST_LEVELS:
            raise ValueError(f"forecast must be one of {list(FORECAST_LEVELS)}, got {self.forecast!r}")
        object.__setattr__(self, "sensor_noise_K", real_number("sensor_noise_K", self.sensor_noise_K, lo=0.0, hi=2.0))
        object.__setattr__(self, "seed", integer("seed", self.seed, lo=0))

    @property
    def perfect(self) -> bool:
        """Whether this is the paper's setting (perfect forecast, exact thermometer)."""
        return self.forecast == "none" and self.sensor_noise_K == 0.0


class Forecast:
    """The forecasts a closed loop hands its controllers (see the module docstring).

    Parameters
    ----------
    information : Information or sequence of Information
        What the controllers are told: one for every row, or one per row of the batch
        (``copies x n_targets``, copy-major; the levels may differ, the seed must be the same).
    n_targets : int
        Targets of the loop (the rows of one copy).
    copies : int
        Copies of the targets in the batch: row ``c * n_targets + i`` gets target i's error paths,
        scaled by its own level.
    """

    def __init__(self, information, n_targets: int, copies: int = 1):
        self.n, self.copies = int(n_targets), int(copies)
        infos = information_rows(information, self.n * self.copies)
        self.info = infos[0]
        self.sd_T = np.array([LEVELS[i.forecast][0] for i in infos])  # (rows,)
        self.sd_rel = np.array([LEVELS[i.forecast][1] for i in infos])
        self._perfect = all(i.forecast == "none" for i in infos)
        self._cache: tuple[int, int, np.ndarray, np.ndarray] | None = None

    @property
    def perfect(self) -> bool:
        """Whether every target's forecast is perfect."""
        return self._perfect

    def errors(self, k: int, H: int) -> tuple[np.ndarray, np.ndarray]:
        """The error paths of the forecast issued at step ``k`` for ``H`` intervals: temperature [K]
        and relative irradiance [-], each (N, H) over all rows of the batch."""
        if self._cache is not None and self._cache[:2] == (k, H):
            return self._cache[2], self._cache[3]
        from scipy.signal import lfilter

        rng = np.random.default_rng([self.info.seed, int(k), 7])
        kappa = np.sqrt((1.0 - LEAD_RHO ** 2) / (1.0 - LEAD_RHO ** (2 * _DAY)))  # sd 1 at 24 h
        z = rng.standard_normal((2, self.n, H)) * kappa
        paths = lfilter([1.0], [1.0, -LEAD_RHO], z, axis=2)
        dT = np.tile(paths[0], (self.copies, 1)) * self.sd_T[:, None]
        rel = np.tile(paths[1], (self.copies, 1)) * self.sd_rel[:, None]
        self._cache = (k, H, dT, rel)
        return dT, rel

    def weather(self, future: np.ndarray, k: int) -> np.ndarray:
        """The forecast of ``future`` (N, H, 3): T_out [degC], Q_dir, Q_dif [W/m2] of the H intervals
        from ``k``, as the loop logged them (the truth)."""
        return future if self.perfect else perturb_weather(future, *self.errors(k, future.shape[1]))

    def inputs(self, w: np.ndarray, k: int) -> np.ndarray:
        """The forecast of the simulator's exogenous inputs ``w`` (N, H, 16) of the H intervals from
        ``k`` (:func:`perturb_inputs`)."""
        return w if self.perfect else perturb_inputs(w, *self.errors(k, w.shape[1]))


def perturb_weather(future: np.ndarray, dT: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Weather (N, H, 3: T_out [degC], Q_dir, Q_dif [W/m2]) with a temperature error ``dT`` [K] and a
    relative irradiance error ``rel`` [-], both (N, H); irradiance stays >= 0."""
    out = np.array(future, float, copy=True)
    out[:, :, 0] += dT
    out[:, :, 1:] *= np.maximum(0.0, 1.0 + rel)[:, :, None]
    return out


def perturb_inputs(w: np.ndarray, dT: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """The simulator's exogenous inputs ``w`` (N, H, 16: interval means of T_out, T_eq_wall, T_eq_roof,
    T_ground and the four facades' solar gains, then their linear parts; :class:`vexcite.sim.Simulator`)
    of the weather :func:`perturb_weather` gives, for a model-based MPC: the temperatures shift by the
    temperature error, every irradiance term scales by ``1 + rel`` (an error held over an interval
    leaves the temperatures' linear parts unchanged). That is exact for the temperatures and the roof;
    the Perez sky model is not quite linear in the irradiance (its coefficients depend on the diffuse
    part's brightness), so for a -30 % irradiance error the facades' gains come within about 4 % (over
    a month; 7 % in single intervals) of what the simulator's chain gives for the forecast weather, and
    the walls' equivalent temperature within 0.03 K: a forecast of the same weather, as a model-based
    MPC would derive it with a linear sky model."""
    f = np.maximum(0.0, 1.0 + rel)
    out = np.array(w, float, copy=True)
    for o in (0, 8):  # means, then linear parts
        T_out = w[:, :, o]
        T_new = T_out + (dT if o == 0 else 0.0)
        out[:, :, o] = T_new
        for j in (1, 2):  # equivalent outdoor temperatures: T_out + an irradiance term
            out[:, :, o + j] = T_new + (w[:, :, o + j] - T_out) * f
        out[:, :, o + 4:o + 8] = w[:, :, o + 4:o + 8] * f[:, :, None]
    return out


def information_rows(information, n_targets: int) -> list[Information]:
    """``information`` (one :class:`Information`, or one per target) as a list of one per target,
    checked: every entry an Information, as many as the targets, one seed for all."""
    if isinstance(information, Information):
        return [information] * int(n_targets)
    infos = list(information)
    if len(infos) != n_targets or not all(isinstance(i, Information) for i in infos):
        raise ValueError(f"information must be an Information or a list of one per target ({n_targets}), got "
                         f"{len(infos)} entries of types {sorted({type(i).__name__ for i in infos})}")
    if len({i.seed for i in infos}) > 1:
        raise ValueError(f"information: the targets' entries must share one seed, got seeds {sorted({i.seed for i in infos})}")
    return infos


def information_record(rows: list) -> dict:
    """What a closed-loop result records of its controllers' information: ``{}`` where every row's
    was perfect, ``{"information": one dict}`` where all rows had the same, else one dict per row.
    ``rows``: :class:`Information` objects or their dicts."""
    dicts = [dataclasses.asdict(i) if isinstance(i, Information) else dict(i) for i in rows]
    if all(d.get("forecast") == "none" and not d.get("sensor_noise_K") for d in dicts):
        return {}
    return {"information": dicts[0] if all(d == dicts[0] for d in dicts) else dicts}


class NoisyThermometer:
    """A sub-step control law that reads the air temperature through a noisy thermometer.

    ``law(T + e, t)`` with ``e`` Gaussian of sd ``sd`` [K] (a number, or one per row), drawn per
    call for each target and the same
    in every copy of it; the draws follow the calls, so two loops that call as often see the same noise
    (``stream`` tells apart the laws of one loop, e.g. its warm-up and its controller).
    """

    def __init__(self, law, sd, seed: int, n_targets: int, copies: int = 1, stream: int = 0):
        self.law, self.sd = law, np.broadcast_to(np.asarray(sd, float), (int(n_targets) * int(copies),))
        self.n, self.copies = int(n_targets), int(copies)
        self.rng = np.random.default_rng([int(seed), 11, int(stream)])

    def __call__(self, T, t):
        e = np.tile(self.rng.standard_normal(self.n), self.copies) * self.sd
        return self.law(T + e, t)
