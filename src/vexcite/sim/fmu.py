"""Building FMUs in the loop (FMI 2.0 co-simulation through fmpy), and the built-in model as an FMU.

- :class:`FMUBuilding` runs one instance of an FMU per building behind the interface of
  :class:`vexcite.sim.Simulator` (``step``, ``step_controller``, ``run``, ``get_state``/``set_state``,
  ``T``, ``time``), so the project's controllers and logs work on any building FMU. What the FMU's
  variables mean is a :class:`~vexcite.sim.fmu_mapping.FMUMapping` (:mod:`vexcite.sim.fmu_mapping`):
  the control input, the indoor air temperature, the weather and the mass temperatures (outputs or
  local variables; K is converted to degC), inputs and parameters held fixed, the parameters derived
  from a :class:`~vexcite.buildings.Building`, the weather file and the profile tables it reads.
- :data:`BUILDA` is the mapping of the paper's reference FMU (BuilDa): input ``ctrSignalHeating``,
  the locals ``thermalZone.TAir`` [K], the capacities' temperatures and ``weaBus.*``, parameters set
  from a Building with the formulas the built-in model uses, and zero internal-gain and
  window-opening tables (the paper's setting) unless real profiles are given.
- :func:`export_fmu` packs the built-in model of one Building and a weather year into an FMI 2.0
  co-simulation FMU with pythonfmu (input ``u``, outputs ``T_air``, the ten mass temperatures and the
  weather; every Building field a parameter), and :data:`VEXCITE` is its mapping. The exported FMU
  integrates exactly like the simulator (each piece of a communication step with its share of the
  interval's inputs), so both agree to float rounding; it needs a Python host with vexcite installed (fmpy is one).

FMU time is seconds since 1 January 00:00 of a non-leap year (BuilDa: 1 December = 28857600) and the
weather year repeats; the controller gets epoch seconds as with the built-in simulator.

FMUs are quiet: the solver chatter some FMUs print (OpenModelica writes it to the process's standard
output, past the FMI logger) is captured while instances start, and shown only with ``log=True``
or in the message of an :class:`FMUError` when an FMU fails to start.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import sys
import tempfile
from collections import deque
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.control import epoch_seconds, join_law, split_law
from vexcite.sim.fmu_description import FMUError, fmu_variables, read_description, variable_list
from vexcite.sim.fmu_export import export_fmu
from vexcite.sim.fmu_mapping import (BUILDA, READABLE, VEXCITE, FMUMapping, builda_parameters, check_profile_file,
                                     vexcite_parameters, write_year_closed_profile, write_zero_profile)
from vexcite.sim.fmu_workers import FMUWorkers, worker_count
from vexcite.sim.checks import as_buildings, check_u, check_u_array
from vexcite.sim.simulator import SimulationResult
from vexcite.weather import STEP_S, year_positions

__all__ = ["FMUError", "FMUMapping", "BUILDA", "VEXCITE", "builda_parameters", "vexcite_parameters",
           "FMUBuilding", "export_fmu", "fmu_variables"]


@contextlib.contextmanager
def _captured_c_output(sink: Path, echo: bool):
    """Send what C code writes to file descriptors 1 and 2 to ``sink`` while the block runs
    (echoed to ``sys.stdout`` afterwards if ``echo``)."""
    libc = ctypes.CDLL(None)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(sink, "ab") as f:
        try:
            os.dup2(f.fileno(), 1)
            os.dup2(f.fileno(), 2)
            yield
        finally:
            libc.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
    if echo:
        sys.stdout.write(Path(sink).read_text(errors="replace"))


def _last_lines(path: Path, n: int = 6) -> str:
    """The last ``n`` lines the FMU printed, its informational solver lines left out."""
    if not path.is_file():
        return ""
    lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip() and "| info" not in ln]
    return "\n".join(lines[-n:])


class FMUBuilding:
    """N buildings, one FMU instance each, behind the :class:`vexcite.sim.Simulator` interface.

    Parameters
    ----------
    fmu : path
        An FMI 2.0 co-simulation FMU.
    buildings : Building, list or population frame, or None
        With a mapping that knows the parameter names, each instance gets its building's
        parameters; None: ``n`` instances with the FMU's own parameters.
    weather : None, frame, ``{city: frame}``, list of frames, path or ``{city: path}``
        None: the FMU's own weather. Frames are written to files of the mapping's
        ``weather_format``; paths are given to the mapping's weather-file parameter as they are
        (the reference FMU reads Modelica ``.mos`` files).
    start, end : timestamp-like
        Period (15-min steps, ``end`` exclusive), like the simulator.
    mapping : FMUMapping
        What the FMU's variables mean (default :data:`VEXCITE`; :data:`BUILDA` for the reference FMU).
    substeps : int
        Controller sub-steps per 15 min (10: 90 s).
    T0 : float or None
        Initial temperature of every state [degC]. Set where the mapping has a parameter for it;
        otherwise the FMU's own initial air temperature must equal it (checked), so that a run
        never starts from another state than asked. None: whatever the FMU starts with.
    parameters : dict or None
        Further ``{name: value}`` set on every instance.
    profiles : dict or None
        ``{file parameter: path}`` of profile tables (e.g. a household's internal gains
        ``"internalGain.fileName"``); every file parameter of the mapping not given here gets the
        zero table (no occupants, windows closed). Each file is checked before the FMU reads it.
    log : bool
        Show the FMU's log (FMI logging on, and what the FMU prints while it starts). Off by default.
    workers : int or None
        Processes the instances run in (:mod:`vexcite.sim.fmu_workers`): 1 (the default) all in
        this one; k > 1: k worker processes (worker j holds the buildings j, j + k, ...), stepped at
        the same time (the same numbers, bit for bit, in about 1/k of the FMU's time where the loads
        balance); None: one per usable core, at most one per 8 buildings. With workers,
        :meth:`get_state` is not available.

    Raises
    ------
    FileNotFoundError
        If the FMU (or a weather file) does not exist.
    FMUError
        If the file is not an FMI 2.0 co-simulation FMU, lacks a variable of the mapping, has the
        control or a read variable with the wrong causality, cannot start, or starts at another
        temperature than ``T0`` that the mapping cannot set.
    ValueError
        If ``substeps``, ``n``, the period, the weather or ``profiles`` do not fit.

    Notes
    -----
    FMU time is seconds since 1 January 00:00 of a non-leap year (the weather year repeats); the
    control laws get epoch seconds, as with the built-in simulator. Each 15-min step is one
    ``fmi2DoStep`` with u held, or ``substeps`` of them for a control law (:meth:`substep`
    advances one with u held); temperatures the FMU gives in K are converted to degC. The log of
    :meth:`run` is a :class:`~vexcite.sim.SimulationResult`, as the simulator's.
    """

    def __init__(self, fmu, buildings=None, weather=None, start="2025-01-01", end="2025-01-08", *,
                 mapping: FMUMapping = None, substeps: int = 10, n: int | None = None, T0: float | None = 20.0,
                 parameters: dict | None = None, profiles: dict | None = None, log: bool = False,
                 workers: int | None = 1):
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        self.mapping = mapping = mapping or VEXCITE
        if not isinstance(mapping, FMUMapping):
            raise TypeError(f"mapping must be an FMUMapping, got {type(mapping).__name__}")
        self.path = Path(fmu)
        self.log = bool(log)
        md = self._md = read_description(self.path)
        if buildings is None:
            if not isinstance(n, (int, np.integer)) or n < 1:
                raise ValueError("give buildings, or n (the number of instances) >= 1")
            self.buildings = None
            self._n = int(n)
        else:
            self.buildings = as_buildings(buildings)
            self._n = len(self.buildings)
        if not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.index = pd.date_range(pd.Timestamp(start), pd.Timestamp(end), freq=pd.Timedelta(seconds=STEP_S),
                                   inclusive="left")
        if len(self.index) == 0:
            raise ValueError(f"the period [start, end) is empty: start={start}, end={end}")
        self.start = self.index[0]
        self._vars = {v.name: v for v in md.modelVariables}
        profiles = dict(profiles or {})
        unknown = sorted(set(profiles) - set(mapping.profiles))
        if unknown:
            raise ValueError(f"profiles names {unknown}, which are not profile parameters of the {mapping.name!r} "
                             f"mapping; it has {sorted(mapping.profiles) or 'none'}")
        b0 = self.buildings[0] if self.buildings else None
        wanted = mapping.names(b0) + list(parameters or {})
        missing = [x for x in wanted if x not in self._vars]
        if missing:
            raise FMUError(f"{self.path.name} lacks the variables {missing} of the {mapping.name!r} mapping; "
                           f"it has: {variable_list(md)}")
        if self._vars[mapping.control].causality != "input":
            raise FMUError(f"{self.path.name}: the control {mapping.control!r} is a "
                           f"{self._vars[mapping.control].causality} variable; the mapping needs an input")
        for name in mapping.readable():
            if self._vars[name].causality not in READABLE:
                raise FMUError(f"{self.path.name}: {name!r} is a {self._vars[name].causality} variable; the "
                               f"mapping reads it every step, so it must be one of {list(READABLE)}")
        files = self._weather_files(weather)
        self._t_fmu0 = float(year_positions([self.start])[0] * STEP_S)
        self._t_epoch0 = epoch_seconds(self.start)
        self._wkeys = list(mapping.weather)
        self._workers, self._inst, self._tmp = None, [], None
        self.k, self._s = 0, 0
        self.substep_u = None
        n_workers = worker_count(self._n, workers)
        if n_workers > 1:
            def block_arguments(rows: np.ndarray) -> dict:
                blds = None if self.buildings is None else [self.buildings[i] for i in rows]
                return dict(fmu=self.path, buildings=blds, weather=None if files is None else [files[i] for i in rows],
                            start=start, end=end, mapping=mapping, substeps=self.substeps,
                            n=len(rows) if blds is None else None, T0=T0, parameters=parameters, profiles=profiles,
                            log=log, workers=1)

            self.profiles = {k: str(v) for k, v in profiles.items()}
            self._workers = FMUWorkers(self._n, n_workers, block_arguments)
            self._T = self._workers.T0
            return
        self._tmp = Path(tempfile.mkdtemp(prefix="vexcite-fmu-"))
        try:
            profile_files = {}
            unit = mapping.profile_time_unit_s
            for param, table in mapping.profiles.items():
                if param in profiles:  # checked, then copied with the year closed (see write_year_closed_profile)
                    source = check_profile_file(profiles[param], table, param)
                    profile_files[param] = write_year_closed_profile(source, table, self._tmp / f"{table}.txt", unit)
                else:
                    profile_files[param] = write_zero_profile(self._tmp / f"zero-{table}.txt", table, unit)
            self.profiles = {k: str(v) for k, v in profile_files.items()}
            self._unzip = extract(str(self.path), unzipdir=str(self._tmp / "fmu"))
        except BaseException:
            self.close()
            raise
        self._messages: deque = deque(maxlen=50)
        self._callbacks = self._make_callbacks()
        chatter = self._tmp / "fmu-output.txt"
        stage = "instantiate"
        try:
            with _captured_c_output(chatter, echo=self.log):
                for i in range(self._n):
                    stage = f"instance {i}: fmi2Instantiate"
                    fmu_i = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip,
                                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"vexcite{i}")
                    fmu_i.instantiate(callbacks=self._callbacks, loggingOn=self.log)
                    self._inst.append(fmu_i)
                    vals = dict(mapping.fixed_parameters)
                    if self.buildings is not None and mapping.parameters is not None:
                        vals.update(mapping.parameters(self.buildings[i]))
                    if files is not None:
                        vals[mapping.weather_file] = str(files[i])
                    if T0 is not None and mapping.initial_temperature:
                        vals[mapping.initial_temperature] = float(T0)
                    vals.update(profile_files)
                    vals.update(parameters or {})
                    vals.update(mapping.fixed_inputs)
                    vals[mapping.control] = 0.0
                    fmu_i.setupExperiment(startTime=self._t_fmu0)
                    self._set(fmu_i, vals)
                    stage = f"instance {i}: fmi2EnterInitializationMode/fmi2ExitInitializationMode"
                    fmu_i.enterInitializationMode()
                    fmu_i.exitInitializationMode()
        except FMUError:
            self.close()
            raise
        except Exception as e:
            said = "\n".join(m for m in [*self._messages, _last_lines(chatter)] if m)
            self.close()
            raise FMUError(f"{self.path.name} could not start ({stage}): {e}"
                           + (f"\nthe FMU said:\n{said}" if said else "")) from None
        except BaseException:
            self.close()
            raise
        self._vr_u = [self._vars[mapping.control].valueReference]
        self._vr_T = [self._vars[mapping.T_air].valueReference]
        self._vr_w = [self._vars[mapping.weather[k]].valueReference for k in self._wkeys]
        self._vr_x = [self._vars[s].valueReference for s in mapping.states]
        self._T = self._read_T()
        if T0 is not None and not mapping.initial_temperature and np.abs(self._T - T0).max() > 1e-6:
            found = float(self._T[np.argmax(np.abs(self._T - T0))])
            self.close()
            raise FMUError(f"{self.path.name} starts at {found:.4g} degC and the {mapping.name!r} mapping has no "
                           f"initial-temperature parameter, so T0={T0} cannot be set; pass T0=None to accept "
                           "the FMU's own initial state")

    def _make_callbacks(self):
        """FMI callbacks whose logger keeps the last messages (and prints them with ``log=True``)."""
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        labels = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")

        def logger(env, instance, status, category, message):
            text = (f"[{labels[status] if 0 <= status < len(labels) else status}] "
                    f"{(message or b'').decode('utf-8', 'replace')}")
            self._messages.append(text)
            if self.log:
                print(text, flush=True)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        return cb

    # ----- helpers ------------------------------------------------------------------------
    def _weather_files(self, weather):
        m = self.mapping
        if weather is None:
            return None
        if m.weather_file is None:
            raise FMUError(f"the {m.name!r} mapping has no weather-file parameter; pass weather=None")
        n = self._n
        cities = [b.city for b in self.buildings] if self.buildings else [None] * n
        if isinstance(weather, (str, os.PathLike)):
            items = [weather] * n
        elif isinstance(weather, pd.DataFrame):
            items = [weather] * n
        elif isinstance(weather, dict):
            missing = sorted({c for c in cities if c not in weather})
            if missing:
                raise ValueError(f"weather has no entry for the cities {missing}; it has {sorted(weather)}")
            items = [weather[c] for c in cities]
        else:
            items = list(weather)
            if len(items) != n:
                raise ValueError(f"weather must give one entry per building ({n}), got {len(items)}")
        out, written = [], {}
        for it in items:
            if isinstance(it, (str, os.PathLike)):
                p = Path(it)
                if not p.is_file():
                    raise FileNotFoundError(f"weather file not found: {str(p)!r}")
                out.append(p.resolve())
                continue
            if not isinstance(it, pd.DataFrame):
                raise TypeError(f"weather entries must be frames or file paths, got {type(it).__name__}")
            if m.weather_format != "parquet":
                raise FMUError(f"the {m.name!r} FMU reads {m.weather_format or 'its own'} weather files; "
                               "pass file paths (e.g. .mos files written with vexcite.weather.write_mos)")
            if id(it) not in written:
                d = Path(tempfile.mkdtemp(prefix="vexcite-weather-"))
                p = d / "weather.parquet"
                it.to_parquet(p)
                written[id(it)] = p
                self._weather_dirs = getattr(self, "_weather_dirs", []) + [d]
            out.append(written[id(it)])
        return out

    def _set(self, inst, values: dict) -> None:
        for name, v in values.items():
            var = self._vars[name]
            vr = [var.valueReference]
            if var.type == "Real":
                inst.setReal(vr, [float(v)])
            elif var.type in ("Integer", "Enumeration"):
                inst.setInteger(vr, [int(v)])
            elif var.type == "Boolean":
                inst.setBoolean(vr, [bool(v)])
            elif var.type == "String":
                inst.setString(vr, [str(v)])
            else:  # pragma: no cover - FMI 2.0 has no other types
                raise FMUError(f"cannot set {name!r} of type {var.type}")

    def _temp(self, values, unit):
        a = np.asarray(values, float)
        return a - 273.15 if unit == "K" else a

    def _read_T(self) -> np.ndarray:
        return self._temp([inst.getReal(self._vr_T)[0] for inst in self._inst], self.mapping.T_air_unit)

    def read_weather(self) -> np.ndarray:
        """The mapping's weather outputs now (N, len(mapping.weather)); T_out in degC."""
        if self._workers is not None:
            return self._workers.call("weather")
        w = np.array([inst.getReal(self._vr_w) for inst in self._inst], float).reshape(self._n, len(self._vr_w))
        if "T_out" in self._wkeys:
            j = self._wkeys.index("T_out")
            w[:, j] = self._temp(w[:, j], self.mapping.weather_T_unit)
        return w

    def _fmu_time(self, k: int, s: int = 0) -> float:
        return self._t_fmu0 + k * STEP_S + s * STEP_S / self.substeps

    # ----- the Simulator interface ----------------------------------------------------------
    @property
    def n(self) -> int:
        return self._n

    @property
    def n_steps(self) -> int:
        return len(self.index)

    @property
    def ids(self) -> list[str]:
        return [b.id for b in self.buildings] if self.buildings else [f"fmu{i}" for i in range(self._n)]

    @property
    def T(self) -> np.ndarray:
        """Current indoor air temperature (N,) [degC]."""
        return self._T.copy()

    @property
    def time(self) -> pd.Timestamp:
        return self.start + pd.Timedelta(seconds=STEP_S * self.k)

    def states(self) -> np.ndarray:
        """The mapping's state outputs (N, len(states)) [degC], e.g. the mass temperatures."""
        if self._workers is not None:
            return self._workers.call("states")
        x = np.array([inst.getReal(self._vr_x) for inst in self._inst], float).reshape(self._n, len(self._vr_x))
        return self._temp(x, self.mapping.T_air_unit)

    def _check_k(self, n: int = 1) -> None:
        if self.k + n > self.n_steps:
            raise ValueError(f"the period ends at step {self.n_steps}; cannot advance {n} step(s) from step {self.k}")

    def _do(self, t: float, h: float) -> None:
        for i, inst in enumerate(self._inst):
            try:
                status = inst.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            except Exception as e:
                said = "\n".join(list(self._messages)[-6:])
                raise RuntimeError(f"{self.path.name} instance {i}: doStep at t={t} s failed ({e})"
                                   + (f"; the FMU said:\n{said}" if said else "")) from None
            if status not in (None, 0):
                raise RuntimeError(f"{self.path.name} instance {i}: doStep at t={t} s returned status {status}")

    def _advance(self, u: np.ndarray, seconds: float) -> np.ndarray:
        """Hold u (checked) over the next ``seconds`` from the current (step, sub-step); T after."""
        for inst, v in zip(self._inst, u):
            inst.setReal(self._vr_u, [float(v)])
        self._do(self._fmu_time(self.k, self._s), seconds)
        return self._read_T()

    def step(self, u) -> np.ndarray:
        """Advance one 15-min step with u held over it; returns T at the end (N,)."""
        self._check_k()
        if self._s:
            raise ValueError(f"step {self.k} is {self._s} sub-step(s) in; finish it with substep() first")
        u = check_u(u, self._n)
        self._T = self._workers.call("step", u) if self._workers is not None else self._advance(u, STEP_S)
        self.k += 1
        return self.T

    def substep(self, u) -> np.ndarray:
        """Advance one sub-step (15 min / ``substeps``) with u (N,) held; returns T at its end
        (N,) [degC]. The step counter ``k`` advances with the last sub-step of a step."""
        self._check_k()
        u = check_u(u, self._n)
        if self._workers is not None:
            self._T = self._workers.call("substep", u)
        else:
            self._T = self._advance(u, STEP_S / self.substeps)
        self._s += 1
        if self._s == self.substeps:
            self.k, self._s = self.k + 1, 0
        return self.T

    def step_controller(self, controller) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One 15-min step with the control law ``controller(T, t)`` acting every sub-step (as the
        simulator's); returns (T at the end (N,) [degC], mean u (N,), mean u^2 (N,)); the signal of
        every sub-step is left in ``substep_u`` (substeps, N).

        With workers, a law that :func:`vexcite.control.split_law` can split (standard operation's
        P law, the PI law) runs in the workers, one exchange per step, its state written back
        (:func:`vexcite.control.join_law`); any other law here, one exchange per sub-step."""
        self._check_k()
        if self._s:
            raise ValueError(f"step {self.k} is {self._s} sub-step(s) in; finish it with substep() first")
        S, dt = self.substeps, STEP_S / self.substeps
        laws = None if self._workers is None else split_law(controller, self._workers.blocks)
        if laws is not None:
            out, reached = self._workers.law_step(laws)  # (N, 1 + S): T at the end, then the sub-steps' u
            join_law(controller, self._workers.blocks, reached)
            self._T, U = out[:, 0].copy(), out[:, 1:].T.copy()
            self.k += 1
        else:
            U = np.zeros((S, self._n))
            for s in range(S):
                t = self._t_epoch0 + self.k * STEP_S + s * dt
                U[s] = check_u(np.asarray(controller(self._T, t), float), self._n)
                self.substep(U[s])
        #: the heating signal of every sub-step of the last step_controller (substeps, N)
        self.substep_u = U
        return self.T, U.mean(axis=0), (U * U).mean(axis=0)

    def run(self, control, n_steps: int | None = None) -> SimulationResult:
        """Run ``n_steps`` steps (default: to the end) with an array of u or a controller; the log
        is a :class:`~vexcite.sim.SimulationResult` with the FMU's weather outputs (NaN where the
        mapping has none)."""
        n_steps = self.n_steps - self.k if n_steps is None else int(n_steps)
        self._check_k(n_steps)
        k0 = self.k
        T, U, U2 = (np.zeros((self._n, n_steps)) for _ in range(3))
        W = np.full((self._n, n_steps, 4), np.nan)
        cols = [("T_out", "Q_dir", "Q_dif", "Q_glo").index(k) for k in self._wkeys]
        u_arr = None if callable(control) else check_u_array(control, self._n, n_steps)
        for i in range(n_steps):
            if cols:
                W[:, i, cols] = self.read_weather()
            if u_arr is None:
                T[:, i], U[:, i], U2[:, i] = self.step_controller(control)
            else:
                T[:, i] = self.step(u_arr[:, i])
                U[:, i] = U2[:, i] = u_arr[:, i]
                U2[:, i] **= 2
        x_end = np.concatenate([self._T[:, None], self.states()], axis=1) if self.mapping.states else None
        return SimulationResult(index=self.index[k0:k0 + n_steps], ids=self.ids, T=T, u=U, T_out=W[..., 0],
                                Q_dir=W[..., 1], Q_dif=W[..., 2], x_end=x_end, u2=U2)

    def get_state(self) -> dict:
        """The FMU instances' states (``fmi2GetFMUstate``) and the step counter."""
        if not self._md.coSimulation.canGetAndSetFMUstate:
            raise NotImplementedError(f"{self.path.name} cannot save its state (canGetAndSetFMUstate is false)")
        if self._workers is not None:
            raise NotImplementedError("get_state: the instances run in worker processes (workers > 1), whose FMU "
                                      "states cannot leave them; use workers=1")
        return {"fmu": [inst.getFMUstate() for inst in self._inst], "k": self.k, "s": self._s, "T": self._T.copy()}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (it stays valid for further restores)."""
        if not self._md.coSimulation.canGetAndSetFMUstate:
            raise NotImplementedError(f"{self.path.name} cannot restore a state (canGetAndSetFMUstate is false)")
        if self._workers is not None:
            raise NotImplementedError("set_state: the instances run in worker processes (workers > 1); use workers=1")
        if len(state.get("fmu", ())) != self._n:
            raise ValueError(f"state must hold {self._n} FMU states, got {len(state.get('fmu', ()))}")
        for inst, s in zip(self._inst, state["fmu"]):
            inst.setFMUstate(s)
        self.k, self._s = int(state["k"]), int(state.get("s", 0))
        self._T = np.asarray(state["T"], float).copy()

    def close(self) -> None:
        """Terminate and free the instances (and end the worker processes), remove the extracted files."""
        if getattr(self, "_workers", None) is not None:
            self._workers.close()
            self._workers = None
        for inst in getattr(self, "_inst", []):
            try:
                inst.terminate()
                inst.freeInstance()
            except Exception:  # pragma: no cover - best effort on teardown
                pass
        self._inst = []
        for d in [getattr(self, "_tmp", None), *getattr(self, "_weather_dirs", [])]:
            if d is not None:
                shutil.rmtree(d, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):  # pragma: no cover - garbage collection
        try:
            self.close()
        except Exception:
            pass
