"""Building FMUs in the loop (FMI 2.0 co-simulation through fmpy), and the built-in model as an FMU.

- :class:`FMUBuilding` runs one instance of an FMU per building behind the interface of
  :class:`vexcite.sim.Simulator` (``step``, ``step_controller``, ``run``, ``get_state``/``set_state``,
  ``T``, ``time``), so the project's controllers and logs work on any building FMU. What the FMU's
  variables mean is a :class:`FMUMapping`: the control input, the indoor air temperature and the
  weather outputs (with units: K is converted to degC), inputs and parameters held fixed, the
  parameters derived from a :class:`~vexcite.buildings.Building` and the weather-file parameter.
- :data:`BUILDA` is the mapping of the paper's reference FMU (BuilDa): input ``ctrSignalHeating``,
  outputs ``thermalZone.TAir`` [K] and ``weaBus.*``, parameters set from a Building with the same
  SPEC §2b formulas the built-in model uses (:func:`builda_parameters`).
- :func:`export_fmu` packs the built-in model of one Building and a weather year into an FMI 2.0
  co-simulation FMU with pythonfmu (input ``u``, outputs ``T_air``, the ten mass temperatures and the
  weather; every Building field a parameter), and :data:`VEXCITE` is its mapping. The exported FMU
  integrates exactly like the simulator (ZOH pieces between 15-min boundaries), so both agree to
  float rounding; it needs a Python host with vexcite installed (fmpy is one).

FMU time is seconds since 1 January 00:00 of a non-leap year (BuilDa: 1 December = 28857600) and the
weather year repeats; the controller gets epoch seconds as with the built-in simulator.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from vexcite.buildings import Building
from vexcite.control import epoch_seconds
from vexcite.sim.simulator import SimulationResult, _as_buildings, _check_u, _check_u_array
from vexcite.weather import STEP_S, year_positions

__all__ = ["FMUError", "FMUMapping", "BUILDA", "VEXCITE", "builda_parameters", "vexcite_parameters",
           "FMUBuilding", "export_fmu", "fmu_variables"]

FACADES = ("S", "W", "N", "E")


class FMUError(ValueError):
    """An FMU file that cannot be used as asked (not FMI 2.0 co-simulation, missing variables...)."""


def builda_parameters(b: Building) -> dict[str, float]:
    """BuilDa (reference FMU) parameter values of a Building, from the SPEC §2b formulas.

    Facade index 1..4 = S, W, N, E (the order of the built-in model). RC chains inside to outside.
    """
    rc = b.rc_parameters()
    tz = "thermalZone."
    p: dict[str, float] = {"heatingPower": b.P_nom}
    for j in range(4):
        p[f"{tz}AExt[{j + 1}]"] = float(b.A_wall_facade[j])
        p[f"{tz}AWin[{j + 1}]"] = float(b.A_win_facade[j])
        p[f"{tz}ATransparent[{j + 1}]"] = float(b.A_transparent[j])
        p[f"eqAirTemp.wfWall[{j + 1}]"] = float(b.A_wall_facade[j] / b.A_wall)
        p[f"eqAirTemp.wfWin[{j + 1}]"] = float(b.A_win_facade[j] / b.A_win)
    p[tz + "AFloor"] = b.A_floor
    p[tz + "ARoof"] = b.A_roof
    p[tz + "AInt"] = b.A_int
    p[tz + "VAir"] = b.V_air
    for name, key in (("Ext", "ext"), ("Roof", "roof"), ("Floor", "floor")):
        R, C = rc[f"R_{key}"], rc[f"C_{key}"]
        for i in range(3):
            p[f"{tz}R{name}[{i + 1}]"] = float(R[i])
            p[f"{tz}C{name}[{i + 1}]"] = float(C[i])
        p[f"{tz}R{name}Rem"] = float(R[3])
    for i in range(3):
        p[f"{tz}RInt[{i + 1}]"] = float(rc["R_int"][i])
        p[f"{tz}CInt[{i + 1}]"] = float(rc["C_int"][i])
    p[tz + "RWin"] = float(rc["R_win"])
    p[tz + "gWin"] = b.g_win
    p["corGDouPan.UWin"] = b.U_window
    p["airChangeRate"] = b.air_change_rate
    return p


def vexcite_parameters(b: Building) -> dict:
    """Parameters of an FMU made by :func:`export_fmu`: every Building field (optional ones resolved)."""
    return {k: v for k, (_, v) in _building_spec(b).items()}


def _building_spec(b: Building) -> dict:
    out = {}
    for f in dataclasses.fields(b):
        if f.name == "id":
            continue
        v = {"U_win": b.U_window, "design_temperature": b.theta_e}.get(f.name, getattr(b, f.name))
        if isinstance(v, str):
            out[f.name] = ("string", v)
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool):
            out[f.name] = ("integer", int(v))
        else:
            out[f.name] = ("real", float(v))
    return out


@dataclass(frozen=True)
class FMUMapping:
    """What an FMU's variables mean to vexcite.

    control : input variable of the heating signal u in [0, 1]
    T_air : output variable of the indoor air temperature; ``T_air_unit`` "K" or "degC"
    weather : output variables of the weather ``{"T_out", "Q_dir", "Q_dif", "Q_glo"}`` (any subset;
        ``T_out`` in ``weather_T_unit``), logged like the simulator's weather
    states : further outputs logged as the state (e.g. mass temperatures), in ``T_air_unit``
    fixed_inputs / fixed_parameters : values set once (e.g. cooling and window signals held at 0)
    parameters : Building -> {parameter: value} for FMUs whose parameter names are known
    weather_file : string parameter naming the weather file; ``weather_format`` the file type
        written from weather frames ("parquet"), or None where only files can be given ("mos")
    initial_temperature : parameter of the initial temperature [degC], if the FMU has one
    """

    name: str
    control: str
    T_air: str
    T_air_unit: str = "degC"
    weather: dict = field(default_factory=dict)
    weather_T_unit: str = "degC"
    states: tuple = ()
    fixed_inputs: dict = field(default_factory=dict)
    fixed_parameters: dict = field(default_factory=dict)
    parameters: Callable[[Building], dict] | None = None
    weather_file: str | None = None
    weather_format: str | None = None
    initial_temperature: str | None = None

    def __post_init__(self):
        for u in (self.T_air_unit, self.weather_T_unit):
            if u not in ("K", "degC"):
                raise ValueError(f"temperature units must be 'K' or 'degC', got {u!r}")
        bad = set(self.weather) - {"T_out", "Q_dir", "Q_dif", "Q_glo"}
        if bad:
            raise ValueError(f"weather keys must be T_out, Q_dir, Q_dif, Q_glo; got {sorted(bad)}")

    def names(self, building: Building | None = None) -> list[str]:
        """Every FMU variable the mapping uses (with the Building parameters if a building is given)."""
        out = [self.control, self.T_air, *self.weather.values(), *self.states, *self.fixed_inputs,
               *self.fixed_parameters]
        out += [n for n in (self.weather_file, self.initial_temperature) if n]
        if building is not None and self.parameters is not None:
            out += list(self.parameters(building))
        return list(dict.fromkeys(out))


#: the paper's reference FMU (BuilDa, Modelica/AixLib FourElements)
BUILDA = FMUMapping(
    name="BuilDa",
    control="ctrSignalHeating", T_air="thermalZone.TAir", T_air_unit="K",
    weather={"T_out": "weaBus.TDryBul", "Q_dir": "weaBus.HDirNor", "Q_dif": "weaBus.HDifHor",
             "Q_glo": "weaBus.HGloHor"}, weather_T_unit="K",
    fixed_inputs={"ctrSignalCooling": 0.0, "ctrSignalWindowOpening": 0.0},
    fixed_parameters={"UseInternalController.k": 0},
    parameters=builda_parameters, weather_file="weaDat.filNam", weather_format=None)

_STATE_NAMES = ("wall1", "wall2", "wall3", "roof1", "roof2", "floor1", "floor2", "int1", "int2", "int3")
#: FMUs exported by :func:`export_fmu`
VEXCITE = FMUMapping(
    name="vexcite",
    control="u", T_air="T_air",
    weather={"T_out": "T_out", "Q_dir": "Q_dir", "Q_dif": "Q_dif", "Q_glo": "Q_glo"},
    states=tuple(f"T_{s}" for s in _STATE_NAMES),
    parameters=vexcite_parameters, weather_file="weather_file", weather_format="parquet",
    initial_temperature="T0")


# ---------------------------------------------------------------------------------------------
def _read(path):
    from fmpy import read_model_description

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"FMU file not found: {str(path)!r}")
    if not zipfile.is_zipfile(path):
        raise FMUError(f"{path.name} is not an FMU (an FMU is a zip archive with a modelDescription.xml)")
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (KeyError, ET.ParseError) as e:
        raise FMUError(f"{path.name} has no readable modelDescription.xml ({e})") from None
    version = root.get("fmiVersion")
    if version != "2.0":
        kinds = [k for k in ("CoSimulation", "ModelExchange", "ScheduledExecution") if root.find(k) is not None]
        raise FMUError(f"{path.name} is an FMI {version} FMU ({', '.join(kinds) or 'no interface'}); "
                       "FMUBuilding runs FMI 2.0 co-simulation FMUs")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as e:
        raise FMUError(f"{path.name}: cannot read its modelDescription.xml ({e})") from None
    kinds = [k for k, v in (("co-simulation", md.coSimulation), ("model exchange", md.modelExchange)) if v]
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise FMUError(f"{path.name} is an FMI {md.fmiVersion} FMU for {' and '.join(kinds) or 'nothing'}; "
                       "FMUBuilding runs FMI 2.0 co-simulation FMUs")
    return md


def fmu_variables(path) -> pd.DataFrame:
    """The variables of an FMU: name, type, causality, variability, unit, start, description."""
    md = _read(path)
    return pd.DataFrame([{"name": v.name, "type": v.type, "causality": v.causality, "variability": v.variability,
                          "unit": v.unit, "start": v.start, "description": v.description}
                         for v in md.modelVariables])


def _available(md, limit: int = 60) -> str:
    names = sorted(v.name for v in md.modelVariables)
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


class FMUBuilding:
    """N buildings, one FMU instance each, behind the :class:`vexcite.sim.Simulator` interface.

    Parameters
    ----------
    fmu : path of an FMI 2.0 co-simulation FMU
    buildings : Building, list or population frame, or None (then ``n`` instances with the FMU's
        own parameters). With a mapping that knows the parameter names, each instance gets its
        building's parameters.
    weather : None (the FMU's own weather), a weather frame, ``{city: frame}``, a list of frames,
        or a file path / ``{city: path}`` given to the mapping's weather-file parameter. Frames are
        written to files of the mapping's ``weather_format``.
    start, end : period (15-min steps, ``end`` exclusive), like the simulator
    mapping : :class:`FMUMapping` (default :data:`VEXCITE`)
    substeps : controller sub-steps per 15 min (10: 90 s)
    T0 : initial temperature of every state [degC], set where the mapping has a parameter for it
    parameters : further ``{name: value}`` set on every instance
    """

    def __init__(self, fmu, buildings=None, weather=None, start="2025-01-01", end="2025-01-08", *,
                 mapping: FMUMapping = None, substeps: int = 10, n: int | None = None, T0: float | None = 20.0,
                 parameters: dict | None = None):
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        self.mapping = mapping = mapping or VEXCITE
        self.path = Path(fmu)
        md = self._md = _read(self.path)
        if buildings is None:
            if not isinstance(n, (int, np.integer)) or n < 1:
                raise ValueError("give buildings, or n (the number of instances) >= 1")
            self.buildings = None
            self._n = int(n)
        else:
            self.buildings = _as_buildings(buildings)
            self._n = len(self.buildings)
        if not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.index = pd.date_range(pd.Timestamp(start), pd.Timestamp(end), freq="15min", inclusive="left")
        if len(self.index) == 0:
            raise ValueError(f"the period [start, end) is empty: start={start}, end={end}")
        self.start = self.index[0]
        self._vars = {v.name: v for v in md.modelVariables}
        b0 = self.buildings[0] if self.buildings else None
        wanted = mapping.names(b0) + list(parameters or {})
        missing = [x for x in wanted if x not in self._vars]
        if missing:
            raise FMUError(f"{self.path.name} lacks the variables {missing} of the {mapping.name!r} mapping; "
                           f"it has: {_available(md)}")
        for name, want in ((mapping.control, "input"), (mapping.T_air, "output")):
            if self._vars[name].causality != want:
                raise FMUError(f"{self.path.name}: {name!r} is a {self._vars[name].causality} variable, "
                               f"the mapping needs an {want}")
        files = self._weather_files(weather)
        self._tmp = Path(tempfile.mkdtemp(prefix="vexcite-fmu-"))
        self._unzip = extract(str(self.path), unzipdir=str(self._tmp / "fmu"))
        self._t_fmu0 = float(year_positions([self.start])[0] * STEP_S)
        self._t_epoch0 = epoch_seconds(self.start)
        self._inst = []
        try:
            for i in range(self._n):
                fmu_i = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip,
                                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"vexcite{i}")
                fmu_i.instantiate()
                self._inst.append(fmu_i)
                vals = dict(mapping.fixed_parameters)
                if self.buildings is not None and mapping.parameters is not None:
                    vals.update(mapping.parameters(self.buildings[i]))
                if files is not None:
                    vals[mapping.weather_file] = str(files[i])
                if T0 is not None and mapping.initial_temperature:
                    vals[mapping.initial_temperature] = float(T0)
                vals.update(parameters or {})
                vals.update(mapping.fixed_inputs)
                vals[mapping.control] = 0.0
                fmu_i.setupExperiment(startTime=self._t_fmu0)
                self._set(fmu_i, vals)
                fmu_i.enterInitializationMode()
                fmu_i.exitInitializationMode()
        except BaseException:
            self.close()
            raise
        self._vr_u = [self._vars[mapping.control].valueReference]
        self._vr_T = [self._vars[mapping.T_air].valueReference]
        self._wkeys = list(mapping.weather)
        self._vr_w = [self._vars[mapping.weather[k]].valueReference for k in self._wkeys]
        self._vr_x = [self._vars[s].valueReference for s in mapping.states]
        self.k = 0
        self._T = self._read_T()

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

    def _read_weather(self) -> np.ndarray:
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
        x = np.array([inst.getReal(self._vr_x) for inst in self._inst], float).reshape(self._n, len(self._vr_x))
        return self._temp(x, self.mapping.T_air_unit)

    def _check_k(self, n: int = 1) -> None:
        if self.k + n > self.n_steps:
            raise ValueError(f"the period ends at step {self.n_steps}; cannot advance {n} step(s) from step {self.k}")

    def _do(self, t: float, h: float) -> None:
        for i, inst in enumerate(self._inst):
            status = inst.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            if status not in (None, 0):
                raise RuntimeError(f"{self.path.name} instance {i}: doStep at t={t} s returned status {status}")

    def step(self, u) -> np.ndarray:
        """Advance one 15-min step with u held over it; returns T at the end (N,)."""
        self._check_k()
        u = _check_u(u, self._n)
        for inst, v in zip(self._inst, u):
            inst.setReal(self._vr_u, [float(v)])
        self._do(self._fmu_time(self.k), STEP_S)
        self.k += 1
        self._T = self._read_T()
        return self.T

    def step_controller(self, controller) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One 15-min step with ``controller(T, t)`` acting every sub-step (as the simulator's)."""
        self._check_k()
        S, dt = self.substeps, STEP_S / self.substeps
        U = np.zeros((S, self._n))
        for s in range(S):
            u = np.asarray(controller(self._T, self._t_epoch0 + self.k * STEP_S + s * dt), float)
            U[s] = _check_u(u, self._n)
            for inst, v in zip(self._inst, U[s]):
                inst.setReal(self._vr_u, [float(v)])
            self._do(self._fmu_time(self.k, s), dt)
            self._T = self._read_T()
        self.k += 1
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
        u_arr = None if callable(control) else _check_u_array(control, self._n, n_steps)
        for i in range(n_steps):
            if cols:
                W[:, i, cols] = self._read_weather()
            if u_arr is None:
                T[:, i], U[:, i], U2[:, i] = self.step_controller(control)
            else:
                T[:, i] = self.step(u_arr[:, i])
                U[:, i] = U2[:, i] = u_arr[:, i]
                U2[:, i] **= 2
        x_end = np.concatenate([self._T[:, None], self.states()], axis=1) if self._vr_x else None
        return SimulationResult(index=self.index[k0:k0 + n_steps], ids=self.ids, T=T, u=U, T_out=W[..., 0],
                                Q_dir=W[..., 1], Q_dif=W[..., 2], x_end=x_end, u2=U2)

    def get_state(self) -> dict:
        """The FMU instances' states (``fmi2GetFMUstate``) and the step counter."""
        if not self._md.coSimulation.canGetAndSetFMUstate:
            raise NotImplementedError(f"{self.path.name} cannot save its state (canGetAndSetFMUstate is false)")
        return {"fmu": [inst.getFMUstate() for inst in self._inst], "k": self.k, "T": self._T.copy()}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (it stays valid for further restores)."""
        if not self._md.coSimulation.canGetAndSetFMUstate:
            raise NotImplementedError(f"{self.path.name} cannot restore a state (canGetAndSetFMUstate is false)")
        if len(state.get("fmu", ())) != self._n:
            raise ValueError(f"state must hold {self._n} FMU states, got {len(state.get('fmu', ()))}")
        for inst, s in zip(self._inst, state["fmu"]):
            inst.setFMUstate(s)
        self.k = int(state["k"])
        self._T = np.asarray(state["T"], float).copy()

    def close(self) -> None:
        """Terminate and free the instances and remove the extracted files."""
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


# ---------------------------------------------------------------------------------------------
def export_fmu(building: Building, weather: pd.DataFrame, path, *, validate: bool = True) -> Path:
    """Export the built-in model of ``building`` with the weather year ``weather`` as an FMI 2.0
    co-simulation FMU (pythonfmu); returns the path. Written atomically; checked with fmpy's
    validation unless ``validate=False``. Run it with :class:`FMUBuilding` and :data:`VEXCITE`.
    """
    from pythonfmu import FmuBuilder

    if not isinstance(building, Building):
        raise TypeError(f"building must be a Building, got {type(building).__name__}")
    if not isinstance(weather, pd.DataFrame):
        raise TypeError(f"weather must be a weather frame (pandas DataFrame), got {type(weather).__name__}")
    path = Path(path)
    if path.suffix != ".fmu":
        raise ValueError(f"path must end in .fmu, got {str(path)!r}")
    with tempfile.TemporaryDirectory(prefix="vexcite-export-") as tmp:
        tmp = Path(tmp)
        src = tmp / "src"
        src.mkdir()
        script = src / "vexcite_building.py"
        shutil.copy2(Path(__file__).with_name("_fmu_slave.py"), script)
        spec = {"fields": _building_spec(building), "weather_file": "weather.parquet", "id": building.id}
        (src / "building.json").write_text(json.dumps(spec, indent=1))
        weather.to_parquet(src / "weather.parquet")
        out = FmuBuilder.build_FMU(script, dest=tmp / "VexciteBuilding.fmu",
                                   project_files=[src / "building.json", src / "weather.parquet"],
                                   canGetAndSetFMUstate=True)
        if validate:
            from fmpy.validation import validate_fmu

            problems = validate_fmu(str(out))
            if problems:
                raise FMUError(f"the exported FMU does not validate: {problems}")
        path.parent.mkdir(parents=True, exist_ok=True)
        staged = path.with_name(f".{path.name}.tmp")
        shutil.copy2(out, staged)
        os.replace(staged, path)
    return path
