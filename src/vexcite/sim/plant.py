"""The plant of a closed loop: the built-in simulator, or a building FMU (the paper's own simulator).

A closed loop (:func:`vexcite.mpc.loop.run_closed_loop`) asks its plant for one thing: "open the
plant for these buildings, this weather and this period", as a context manager that yields an
object with the interface of :class:`vexcite.sim.Simulator`:

- ``n``, ``n_steps``, ``index``, ``time``, ``step_index(time)``;
- ``weather``: the 15-min interval means ``T_out`` [degC], ``Q_dir``, ``Q_dif`` [W/m2] (N, K) that the
  controllers see as measurements and as their perfect forecast;
- ``step(u)`` (u held for 15 min) and ``step_controller(controller)`` (the controller acts every
  sub-step, 90 s), both returning what the simulator returns;
- for model-based controllers that use the plant's own model (the oracle MPC): ``disc`` (the
  discrete model of the built-in simulator), ``w`` (its exogenous inputs (N, K, 16): interval means and linear parts) and ``x``
  (the current state (N, 11) in the model's order).

:class:`Plant` and :class:`PlantSession` state that interface as protocols (``typing.Protocol``): a
closed loop accepts any object with a ``name`` and such an ``open``, so a plant of one's own (a
building of another simulator, a test rig's driver) needs no change of :mod:`vexcite.mpc`.

:class:`BuiltInPlant` opens a :class:`~vexcite.sim.Simulator`. :class:`FMUPlant` opens a
:class:`CoupledFMU`: one FMU instance per building (:class:`~vexcite.sim.fmu.FMUBuilding`) with the
built-in model of the same buildings and weather beside it. The FMU is the plant; the built-in
model supplies what an FMU does not have: the controllers' weather series (computed from the same
weather file the FMU reads, with the reader the FMU uses), and the model an oracle MPC predicts with.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import ContextManager, Protocol, runtime_checkable

import numpy as np
import pandas as pd

from vexcite.sim.fmu_mapping import BUILDA, FMUMapping
from vexcite.sim.fmu_workers import worker_count
from vexcite.sim.simulator import Simulator, resolve_weather

__all__ = ["Plant", "PlantSession", "BuiltInPlant", "FMUPlant", "CoupledFMU", "BUILT_IN_PLANT_NAME"]

#: what the loop's results call the built-in simulator
BUILT_IN_PLANT_NAME = "built-in simulator"


@runtime_checkable
class PlantSession(Protocol):
    """An opened plant, as a closed loop drives it (what :meth:`Plant.open` yields).

    A session of a plant that an oracle MPC runs on also has ``disc`` (a
    :class:`~vexcite.sim.model.Discrete` model of its buildings), ``w`` (its exogenous inputs (N, K, 16)),
    ``x`` (the current state (N, 11)) and ``held_gains`` (the internal gains held over the current
    step (N,) [W]), as :class:`~vexcite.sim.Simulator` has them; other controllers need none of these.
    """

    #: buildings (rows) and 15-min steps of the period
    n: int
    n_steps: int
    #: the start of every step, and the start of the current one
    index: pd.DatetimeIndex
    time: pd.Timestamp
    #: the 15-min interval means ``T_out`` [degC], ``Q_dir`` and ``Q_dif`` [W/m2], each (N, K)
    weather: dict

    def step_index(self, time) -> int:
        """The step that starts at ``time``."""

    def step(self, u) -> np.ndarray:
        """Hold the heating signals ``u`` (N,) in [0, 1] for one step; the air temperatures (N,) [degC]
        at its end."""

    def step_controller(self, controller) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step with ``controller(T, t) -> u`` acting every sub-step: the air temperatures at its
        end, the mean u and the mean u^2 over the step, each (N,)."""


@runtime_checkable
class Plant(Protocol):
    """The plant of a closed loop (:func:`vexcite.mpc.loop.run_closed_loop`): a name for the logs and
    a way to open it for buildings, weather and a period."""

    @property
    def name(self) -> str:
        """What the loop's results call the plant."""

    def open(self, buildings, weather, start, end, *, substeps: int = 10,
             occupants=None) -> ContextManager[PlantSession]:
        """A context manager that yields the opened plant of ``buildings`` (a list of
        :class:`~vexcite.buildings.Building`) in ``weather`` ({city: frame}) over [start, end), the
        controllers acting every ``substeps``-th of a step, with ``occupants`` (None: an empty house)."""


@dataclass(frozen=True)
class BuiltInPlant:
    """The built-in simulator as the plant (the default of every closed loop).

    Attributes
    ----------
    solar_model : {"reference", "pvlib"}
        Solar position of the simulator (see :class:`vexcite.sim.Simulator`); the default is the
        simulator's, the reference FMU's own formulas, as for the source data and the FMU plant's
        built-in model.
    """

    solar_model: str = "reference"

    def __post_init__(self):
        if self.solar_model not in ("reference", "pvlib"):
            raise ValueError(f"solar_model must be 'reference' or 'pvlib', got {self.solar_model!r}")

    @property
    def name(self) -> str:
        return BUILT_IN_PLANT_NAME

    @contextlib.contextmanager
    def open(self, buildings, weather, start, end, *, substeps: int = 10, occupants=None):
        """A :class:`~vexcite.sim.Simulator` of ``buildings`` over [start, end) (with ``occupants``:
        occupancy frames, see :class:`~vexcite.sim.Simulator`)."""
        yield Simulator(buildings, weather, start, end, substeps=substeps, solar_model=self.solar_model,
                        occupants=occupants)


@dataclass(frozen=True)
class FMUPlant:
    """A building FMU as the plant: by default the paper's reference FMU (BuilDa).

    Attributes
    ----------
    fmu : str or Path
        Path of an FMI 2.0 co-simulation FMU.
    mapping : FMUMapping
        What its variables mean (default :data:`vexcite.sim.fmu.BUILDA`).
    weather_files : dict or None
        ``{city: path}`` of the weather files the FMU reads. None: each weather frame's own file
        (``frame.attrs["source"]``, set by :func:`vexcite.weather.read_mos`), so the FMU and the
        controllers read the same file; generated weather then needs files written first
        (:func:`vexcite.weather.write_mos`). Mappings that read weather frames need none.
    profiles : dict or None
        ``{file parameter: path}`` of occupant profiles (see :class:`~vexcite.sim.fmu.FMUBuilding`);
        None: the zero tables (no occupants, windows closed: the paper's setting).
    log : bool
        Show the FMU's log.
    workers : int or None
        Processes the FMU's instances run in (see :class:`~vexcite.sim.fmu.FMUBuilding`): None (the
        default) one per usable core, at most one per 8 buildings; 1: all in this process. The
        results do not depend on it.
    """

    fmu: str | Path
    mapping: FMUMapping = BUILDA
    weather_files: dict | None = None
    profiles: dict | None = field(default=None)
    log: bool = False
    workers: int | None = None

    def __post_init__(self):
        if not isinstance(self.fmu, (str, os.PathLike)):
            raise TypeError(f"fmu must be the path of an FMU, got {type(self.fmu).__name__}")
        if not Path(self.fmu).is_file():
            raise FileNotFoundError(f"FMU file not found: {str(self.fmu)!r}")
        if not isinstance(self.mapping, FMUMapping):
            raise TypeError(f"mapping must be an FMUMapping, got {type(self.mapping).__name__}")
        if self.workers is not None:
            worker_count(1, self.workers)  # checked: an integer >= 1

    @property
    def name(self) -> str:
        return f"FMU {Path(self.fmu).name} ({self.mapping.name} mapping)"

    def files_for(self, buildings, frames: list[pd.DataFrame]) -> list:
        """The weather the FMU gets for each building: frames for mappings that read frames,
        else the file of each building's city (``weather_files``, or the frame's source file)."""
        from vexcite.sim.fmu import FMUError

        if self.mapping.weather_format is not None:
            return list(frames)
        out = []
        for b, f in zip(buildings, frames):
            if self.weather_files is not None:
                if b.city not in self.weather_files:
                    raise ValueError(f"weather_files has no file for the city {b.city!r}; it has "
                                     f"{sorted(self.weather_files)}")
                out.append(Path(self.weather_files[b.city]))
                continue
            src = str(f.attrs.get("source", ""))
            if not src or not Path(src).is_file():
                raise FMUError(f"the {self.mapping.name!r} FMU reads its weather from files, and the weather "
                               f"frame of {b.city} names no file it came from (source: {src or 'none'!r}); "
                               "read the weather with vexcite.weather.read_mos, or give "
                               "FMUPlant(weather_files={city: path})")
            out.append(Path(src))
        return out

    @contextlib.contextmanager
    def open(self, buildings, weather, start, end, *, substeps: int = 10, occupants=None):
        """A :class:`CoupledFMU` of ``buildings`` over [start, end), closed afterwards.

        ``occupants``: one occupancy frame for every building (the FMU's profile tables are one
        pair of files for all instances); it is written as the mapping's tables and given to the
        built-in model beside it too."""
        plant = CoupledFMU(self, buildings, weather, start, end, substeps=substeps, occupants=occupants)
        try:
            yield plant
        finally:
            plant.close()


class _Replay:
    """A controller that replays recorded sub-step signals (to step the companion model)."""

    def __init__(self, U: np.ndarray):
        self.U, self.s = U, 0

    def __call__(self, T, t):
        u = self.U[self.s]
        self.s += 1
        return u


class CoupledFMU:
    """An FMU plant with the built-in model of the same buildings beside it.

    The FMU (:class:`~vexcite.sim.fmu.FMUBuilding`, one instance per building) is stepped with the
    controllers' signals and gives the measured air temperature. The built-in model
    (:class:`~vexcite.sim.Simulator`) of the same buildings and weather supplies the weather series
    the controllers see, the discrete model and its exogenous inputs.

    The state ``x`` (N, 11): where the mapping exposes the FMU's mass temperatures (the reference
    FMU's do), it is the FMU's own state, the air temperature and the ten capacities in the model's
    order, and the built-in model is not stepped (nothing reads its state). Otherwise it is the
    built-in model's state, run alongside with the same signals (every sub-step), with its air
    temperature set to the FMU's measured one after every step (an open-loop observer of the
    masses).
    """

    def __init__(self, spec: FMUPlant, buildings, weather, start, end, *, substeps: int = 10, occupants=None):
        from vexcite.sim.fmu import FMUBuilding
        from vexcite.sim.fmu_mapping import write_occupancy_tables

        profiles = spec.profiles
        self._tmp = None
        if occupants is not None:
            if isinstance(occupants, (list, tuple)):
                if not occupants or any(o is not occupants[0] for o in occupants):
                    raise ValueError("occupants: an FMU plant takes one occupancy frame for all buildings (its "
                                     "profile tables are shared by the instances), got a list of different frames")
                occupants = occupants[0]
            if spec.profiles:
                raise ValueError("occupants and FMUPlant(profiles=...) both give the FMU's profile tables; give one")
            self._tmp = tempfile.TemporaryDirectory(prefix="vexcite-occupants-")
            profiles = write_occupancy_tables(occupants, spec.mapping, self._tmp.name)
        self.model = Simulator(buildings, weather, start, end, substeps=substeps, occupants=occupants)
        frames = resolve_weather(self.model.buildings, weather)
        self.fmu = FMUBuilding(spec.fmu, self.model.buildings, spec.files_for(self.model.buildings, frames),
                               start, end, mapping=spec.mapping, substeps=substeps, T0=20.0,
                               profiles=profiles, log=spec.log, workers=spec.workers)
        if not np.array_equal(self.fmu.index, self.model.index):  # pragma: no cover - same constructor arguments
            raise RuntimeError("FMU and built-in model disagree on the period")
        self.has_states = bool(spec.mapping.states)
        self.name = spec.name

    # ----- the simulator interface ------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.model.n

    @property
    def n_steps(self) -> int:
        return self.model.n_steps

    @property
    def index(self) -> pd.DatetimeIndex:
        return self.model.index

    @property
    def buildings(self):
        return self.model.buildings

    @property
    def k(self) -> int:
        return self.fmu.k

    @property
    def time(self) -> pd.Timestamp:
        return self.fmu.time

    @property
    def T(self) -> np.ndarray:
        """Measured indoor air temperature (N,) [degC] (the FMU's)."""
        return self.fmu.T

    @property
    def weather(self) -> dict:
        return self.model.weather

    @property
    def disc(self):
        return self.model.disc

    @property
    def w(self) -> np.ndarray:
        return self.model.w

    @property
    def gain_step(self) -> np.ndarray | None:
        """The built-in model's response to a held internal gain (None without occupants)."""
        return getattr(self.model, "gain_step", None)

    def held_gains(self, k: int, H: int) -> np.ndarray:
        """The occupants' gains the steps ``k .. k + H - 1`` hold [W] (see :meth:`Simulator.held_gains`)."""
        return self.model.held_gains(k, H)

    @property
    def x(self) -> np.ndarray:
        """Plant state (N, 11) [degC] in the built-in model's order (see the class docstring)."""
        if self.has_states:
            return np.concatenate([self.fmu.T[:, None], self.fmu.states()], axis=1)
        return self.model.x.copy()

    def step_index(self, time) -> int:
        return self.model.step_index(time)

    def step(self, u) -> np.ndarray:
        """One 15-min step of the FMU (and of the observer model) with u held; returns the FMU's T (N,)."""
        T = self.fmu.step(u)
        if not self.has_states:
            self.model.step(u)
            self.model.x[:, 0] = T
        return T

    def step_controller(self, controller):
        """One 15-min step with ``controller`` acting every sub-step on the FMU's temperature."""
        T, um, u2 = self.fmu.step_controller(controller)
        if not self.has_states:
            self.model.step_controller(_Replay(self.fmu.substep_u))
            self.model.x[:, 0] = T
        return T, um, u2

    def close(self) -> None:
        self.fmu.close()
        if self._tmp is not None:
            self._tmp.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
