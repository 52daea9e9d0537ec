"""FMI 2.0 co-simulation slave of one vexcite building (packed into an FMU by
:func:`vexcite.sim.fmu.export_fmu` with pythonfmu; not imported by the library itself).

Input ``u`` (heating signal, 0..1, held over each communication step). Parameters: every field of
:class:`vexcite.buildings.Building` (start values: the exported building), ``T0`` (initial temperature
of every state [degC]) and ``weather_file`` (a 15-min weather year as ``.parquet`` written by vexcite, or
a ``.mos``/``.epw`` file; a relative name is looked up in the FMU's resources, where the exported
weather lies). Outputs: ``T_air`` and the ten mass temperatures ``T_<state>`` [degC], and the weather
of the current 15-min interval ``T_out`` [degC], ``Q_dir`` (DNI), ``Q_dif`` (DHI), ``Q_glo`` (GHI) [W/m2].

Time is seconds since 1 January 00:00 of a non-leap year (1 December = 28857600, BuilDa's
convention) and the weather year repeats yearly. Integration is the library's own
(:func:`vexcite.sim.model.discretize`): a communication step is cut at the 15-min boundaries and
each piece is integrated exactly with ``u`` held and the exogenous inputs linear in time, each
piece seeing its own part of its interval's straight line (mean ``w + s tau_mid`` and linear part
``s piece / 900 s``, ``tau_mid`` the piece's midpoint on the interval's ``tau`` axis from -1 to 1),
as the simulator's sub-steps do; so the FMU reproduces :class:`vexcite.sim.Simulator` to float
rounding. The FMU needs a Python host with vexcite installed (fmpy is one).
"""

import json
import math
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from vexcite.weather import STEP_S

__all__ = ["VexciteBuilding"]

#: the 15-min interval of the weather and the model [s], and the intervals of a (non-leap) weather year
STEP = float(STEP_S)
YEAR_STEPS = 365 * 86400 // STEP_S


class VexciteBuilding(Fmi2Slave):
    author = "vexcite"
    description = "vexcite building model (VDI 6007-1 FourElements, 11 states, exact discretisation)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from vexcite.sim.model import STATES

        res = Path(self.resources) if self.resources else Path(".")
        spec = json.loads((res / "building.json").read_text())
        self._fields = spec["fields"]
        self.u = 0.0
        self.T0 = 20.0
        self.weather_file = spec.get("weather_file", "weather.parquet")
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="heating signal, fraction of the nominal power [0..1]"))
        self.register_variable(Real("T0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description="initial temperature of every state [degC]"))
        self.register_variable(String("weather_file", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed,
                                      description="weather year (.parquet from vexcite, .mos or .epw)"))
        for name, (kind, value) in self._fields.items():
            setattr(self, name, value)
            cls = {"real": Real, "integer": Integer, "string": String}[kind]
            self.register_variable(cls(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                       description=f"vexcite.buildings.Building.{name}"))
        self._states = STATES
        self.T_air = 20.0
        for s in STATES[1:]:
            setattr(self, f"T_{s}", 20.0)
        for w in ("T_out", "Q_dir", "Q_dif", "Q_glo"):
            setattr(self, w, 0.0)
        for name in ("T_air",) + tuple(f"T_{s}" for s in STATES[1:]) + ("T_out", "Q_dir", "Q_dif", "Q_glo"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact))
        self._x = None
        self._t = 0.0
        self._disc = {}

    # ----- set-up -------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t = float(start_time)

    def exit_initialization_mode(self):
        import pandas as pd

        from vexcite.buildings import Building
        from vexcite.sim.model import N_EXO, N_STATES, state_space
        from vexcite.sim.simulator import exogenous_inputs
        from vexcite.weather import read_epw, read_mos

        b = Building(**{k: getattr(self, k) for k in self._fields})
        path = Path(self.weather_file)
        if not path.is_absolute():
            path = Path(self.resources) / path
        if path.suffix == ".parquet":
            frame = pd.read_parquet(path)
        elif path.suffix == ".mos":
            frame = read_mos(path)
        elif path.suffix == ".epw":
            frame = read_epw(path)
        else:
            raise ValueError(f"weather_file must be .parquet, .mos or .epw, got {path.name!r}")
        year = 2025  # any non-leap year: rows are looked up by month, day and time of day
        w, _, logged = exogenous_inputs([b], frame, f"{year}-01-01", f"{year + 1}-01-01", slopes=True)
        self._w = w[0, :, :N_EXO]  # interval means (35040, 8)
        self._s = w[0, :, N_EXO:]  # their linear parts within the interval
        self._logged = np.stack([logged[k][0] for k in ("T_out", "Q_dir", "Q_dif", "Q_glo")], axis=1)
        self._model = state_space([b])
        self._x = np.full(N_STATES, float(self.T0))
        self._publish()

    # ----- stepping -----------------------------------------------------------------------
    def _matrices(self, dt):
        key = round(dt, 6)
        if key not in self._disc:
            from vexcite.sim.model import N_EXO, discretize

            d = discretize(self._model, dt)
            self._disc[key] = (d.Ad[0], d.Bd[0, :, :N_EXO], d.Bd1[0, :, :N_EXO], d.Bd[0, :, N_EXO])
        return self._disc[key]

    def _row(self, t):
        return int(math.floor(t / STEP + 1e-9)) % YEAR_STEPS

    def _publish(self):
        x = self._x
        self.T_air = float(x[0])
        for i, s in enumerate(self._states[1:], start=1):
            setattr(self, f"T_{s}", float(x[i]))
        self.T_out, self.Q_dir, self.Q_dif, self.Q_glo = (float(v) for v in self._logged[self._row(self._t)])

    def do_step(self, current_time, step_size):
        u = float(self.u)
        if not (0.0 <= u <= 1.0) or not math.isfinite(u):
            self.log(f"u = {u} outside [0, 1]", status=Fmi2Status.error)
            return False
        t, end = float(current_time), float(current_time) + float(step_size)
        while end - t > 1e-6:
            k = math.floor(t / STEP + 1e-9)
            piece = min((k + 1) * STEP, end) - t
            Ad, Bw, B1w, bu = self._matrices(piece)
            row = int(k) % YEAR_STEPS
            w, s = self._w[row], self._s[row]
            tau_mid = (2.0 * (t - k * STEP) + piece) / STEP - 1.0  # the piece's midpoint, -1..1
            self._x = Ad @ self._x + Bw @ (w + tau_mid * s) + B1w @ (s * (piece / STEP)) + bu * u
            t += piece
        self._t = end
        self._publish()
        return True

    # ----- state (canGetAndSetFMUstate) -----------------------------------------------------
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_x"] = None if self._x is None else self._x.tolist()
        state["_t"] = self._t
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        x = state.pop("_x", None)
        self._t = float(state.pop("_t", self._t))
        super()._set_fmu_state({k: v for k, v in state.items() if k not in ("_t",)})
        self._x = None if x is None else np.asarray(x, float)
        if self._x is not None:
            self._publish()

