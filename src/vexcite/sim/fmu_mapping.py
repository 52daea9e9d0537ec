"""What a building FMU's variables mean to vexcite: :class:`FMUMapping`, the paper's reference FMU
(:data:`BUILDA`) and the FMUs exported from the built-in model (:data:`VEXCITE`), and the profile
tables (internal gains, window opening) an FMU reads from files.

The reference FMU of the paper (BuilDa, Modelica/AixLib "FourElements", exported by OpenModelica)
has no outputs at all: the air temperature ``thermalZone.TAir``, the mass temperatures and the
weather bus are local variables, which an FMI 2.0 co-simulation master may read with ``getReal``.
It reads three files at initialisation: the weather (``weaDat.filNam``, a Modelica ``.mos`` table),
the occupants' internal gains (``internalGain.fileName``, table ``heatGain``) and their window
opening (``hygienicalWindowOpening.fileName``, table ``hygienicalWindowOpening``); the two profile
parameters default to paths on the authors' machine, so a driver must always set them.
The paper's setting is no occupants and closed windows: :func:`write_zero_profile` writes the
two-row zero table that gives exactly that.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from vexcite.buildings import Building
from vexcite.occupants.tables import read_modelica_table, write_modelica_table

__all__ = ["FMUMapping", "BUILDA", "VEXCITE", "builda_parameters", "vexcite_parameters", "building_spec",
           "write_zero_profile", "write_year_closed_profile", "write_occupancy_tables", "check_profile_file", "READABLE", "BUILDA_STATE_VARIABLES"]

#: causalities of FMI 2.0 variables a co-simulation master can read as time-varying values
READABLE = ("output", "local")

#: seconds of a non-leap year: the span of a yearly profile table
YEAR_S = 31536000


def builda_parameters(b: Building) -> dict[str, float]:
    """BuilDa (reference FMU) parameter values of a Building, from the model's formulas.

    The geometry, the RC chains (inside to outside) and the nominal power are those of
    :meth:`vexcite.buildings.Building.rc_parameters` (paper §2.1, Table 1; VDI 6007-1).
    Facade index 1..4 = S, W, N, E (the order of the built-in model).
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


def building_spec(b: Building) -> dict:
    """Every Building field but ``id`` as ``{name: (FMI type, value)}`` (optional ones resolved)."""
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


def vexcite_parameters(b: Building) -> dict:
    """Parameters of an FMU made by :func:`vexcite.sim.fmu.export_fmu`: every Building field."""
    return {k: v for k, (_, v) in building_spec(b).items()}


@dataclass(frozen=True)
class FMUMapping:
    """What an FMU's variables mean to vexcite.

    Attributes
    ----------
    name : str
        Label used in messages.
    control : str
        Input variable of the heating signal u in [0, 1].
    T_air : str
        Readable variable (output or local) of the indoor air temperature, in ``T_air_unit``
        ("K" or "degC").
    weather : dict
        Readable variables of the weather ``{"T_out", "Q_dir", "Q_dif", "Q_glo"}`` (any subset;
        ``T_out`` in ``weather_T_unit``), logged like the simulator's weather.
    states : tuple of str
        Readable variables of the built-in model's ten mass temperatures in its order
        (:data:`vexcite.sim.model.STATES` after the air), in ``T_air_unit``; empty if the FMU has
        no such states. With them the plant's full state is known, e.g. to the oracle MPC.
    fixed_inputs, fixed_parameters : dict
        Values set once (e.g. cooling and window signals held at 0, the internal controller off).
    parameters : callable or None
        Building -> {parameter: value}, for FMUs whose parameter names are known.
    weather_file : str or None
        String parameter naming the weather file; ``weather_format`` the file type written from
        weather frames ("parquet"), or None where only files can be given (".mos").
    initial_temperature : str or None
        Parameter of the initial temperature of every state [degC], if the FMU has one.
    profiles : dict
        ``{file parameter: table name}`` of the profile tables the FMU reads at initialisation
        (internal gains, window opening). Each gets the zero table unless the caller gives a file.
    profile_time_unit_s : float
        The unit of the profile tables' time column [s] (the reference FMU reads minutes: 60).
    profile_columns : dict
        ``{file parameter: occupancy-frame column}``: which profile table holds the internal gains
        (``"Q_int"``) and which the window signal (``"window"``), so that an occupancy frame can be
        written as the FMU's tables (:func:`write_occupancy_tables`).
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
    profiles: dict = field(default_factory=dict)
    profile_time_unit_s: float = 1.0
    profile_columns: dict = field(default_factory=dict)

    def __post_init__(self):
        for u in (self.T_air_unit, self.weather_T_unit):
            if u not in ("K", "degC"):
                raise ValueError(f"temperature units must be 'K' or 'degC', got {u!r}")
        bad = set(self.weather) - {"T_out", "Q_dir", "Q_dif", "Q_glo"}
        if bad:
            raise ValueError(f"weather keys must be T_out, Q_dir, Q_dif, Q_glo; got {sorted(bad)}")
        if not (isinstance(self.profile_time_unit_s, (int, float)) and self.profile_time_unit_s > 0):
            raise ValueError(f"profile_time_unit_s must be a number of seconds > 0, got {self.profile_time_unit_s!r}")
        bad = {k: v for k, v in self.profile_columns.items() if k not in self.profiles or v not in ("Q_int", "window")}
        if bad:
            raise ValueError(f"profile_columns must map profile parameters ({sorted(self.profiles)}) to 'Q_int' or "
                             f"'window', got {bad}")
        if self.states and len(self.states) != 10:
            raise ValueError(f"states must name the ten mass temperatures of the built-in model "
                             f"(or none), got {len(self.states)}")

    def readable(self) -> list[str]:
        """The variables read every step: the air temperature, the weather and the states."""
        return [self.T_air, *self.weather.values(), *self.states]

    def names(self, building: Building | None = None) -> list[str]:
        """Every FMU variable the mapping uses (with the Building parameters if a building is given)."""
        out = [self.control, *self.readable(), *self.fixed_inputs, *self.fixed_parameters, *self.profiles]
        out += [n for n in (self.weather_file, self.initial_temperature) if n]
        if building is not None and self.parameters is not None:
            out += list(self.parameters(building))
        return list(dict.fromkeys(out))


#: the reference FMU's capacities in the built-in model's state order (the roof's and the floor's
#: third capacities, 0.001 of the element, are massless nodes in the built-in model)
BUILDA_STATE_VARIABLES = tuple(
    [f"thermalZone.extWallRC.thermCapExt[{i}].T" for i in (1, 2, 3)]
    + [f"thermalZone.roofRC.thermCapExt[{i}].T" for i in (1, 2)]
    + [f"thermalZone.floorRC.thermCapExt[{i}].T" for i in (1, 2)]
    + [f"thermalZone.intWallRC.thermCapInt[{i}].T" for i in (1, 2, 3)])

#: the paper's reference FMU (BuilDa, Modelica/AixLib FourElements)
BUILDA = FMUMapping(
    name="BuilDa",
    control="ctrSignalHeating", T_air="thermalZone.TAir", T_air_unit="K",
    weather={"T_out": "weaBus.TDryBul", "Q_dir": "weaBus.HDirNor", "Q_dif": "weaBus.HDifHor",
             "Q_glo": "weaBus.HGloHor"}, weather_T_unit="K",
    states=BUILDA_STATE_VARIABLES,
    fixed_inputs={"ctrSignalCooling": 0.0, "ctrSignalWindowOpening": 0.0},
    fixed_parameters={"UseInternalController.k": 0},
    parameters=builda_parameters, weather_file="weaDat.filNam", weather_format=None,
    profiles={"internalGain.fileName": "heatGain",
              "hygienicalWindowOpening.fileName": "hygienicalWindowOpening"},
    profile_time_unit_s=60.0,
    profile_columns={"internalGain.fileName": "Q_int", "hygienicalWindowOpening.fileName": "window"})

_STATE_NAMES = ("wall1", "wall2", "wall3", "roof1", "roof2", "floor1", "floor2", "int1", "int2", "int3")
#: FMUs exported by :func:`vexcite.sim.fmu.export_fmu`
VEXCITE = FMUMapping(
    name="vexcite",
    control="u", T_air="T_air",
    weather={"T_out": "T_out", "Q_dir": "Q_dir", "Q_dif": "Q_dif", "Q_glo": "Q_glo"},
    states=tuple(f"T_{s}" for s in _STATE_NAMES),
    parameters=vexcite_parameters, weather_file="weather_file", weather_format="parquet",
    initial_temperature="T0")


# ---------------------------------------------------------------------------------------------
# profile tables (Modelica CombiTimeTable text files)
# ---------------------------------------------------------------------------------------------


def write_zero_profile(path, table: str, time_unit_s: float = 1.0) -> Path:
    """Write the two-row zero table ``table`` (0 at the start and at the end of the year, in the
    table's time unit ``time_unit_s`` [s]) to ``path``.

    In a profile parameter of the reference FMU it means no internal gains, or windows closed.
    """
    return write_modelica_table(path, table, np.array([[0.0, 0.0], [YEAR_S / time_unit_s, 0.0]]))


def write_year_closed_profile(source, table: str, path, time_unit_s: float = 1.0) -> Path:
    """Copy the profile table ``table`` of ``source`` to ``path``, closing the year if it ends early.

    The reference FMU repeats a table with the period of its own time span (periodic
    extrapolation), so a table whose last row is one profile step before the year's end (BuilDa's
    households end at minute 525,595 of 525,600) would repeat 5 min early and drift 5 min a year:
    after New Year the FMU's households would act 5 min ahead of the calendar. A row at the year's end
    with the first row's value makes the period exactly one year. Only a table that ends one row
    spacing (or less) before the year's end is closed; a shorter table (a day's profile, say) is
    copied as it is and repeats with its own span.
    """
    _, data = read_modelica_table(source, table)
    year_end = YEAR_S / time_unit_s
    if data[0, 0] != 0.0 or data[-1, 0] > year_end:
        raise ValueError(f"{source}: table {table!r} must start at time 0 and end by the year's end ({year_end:g} in "
                         f"its unit of {time_unit_s:g} s); it spans {data[0, 0]:g} to {data[-1, 0]:g}")
    gap = year_end - data[-1, 0]
    spacing = data[-1, 0] - data[-2, 0] if len(data) > 1 else 0.0
    if 0.0 < gap <= spacing * (1 + 1e-9):  # a year's table one row short: close it
        data = np.vstack([data, np.r_[year_end, data[0, 1:]]])
    # a shorter table (e.g. one day) repeats with its own span, as the user wrote it
    return write_modelica_table(path, table, data)


def write_occupancy_tables(frame, mapping: FMUMapping, folder) -> dict[str, str]:
    """Write an occupancy frame (:mod:`vexcite.occupants`) as the profile tables of ``mapping``'s FMU.

    Returns ``{file parameter: path}`` for :class:`vexcite.sim.fmu.FMUBuilding`'s ``profiles``:
    one table per column, each row the value from that 5-min row's start (minutes or seconds as the
    mapping's ``profile_time_unit_s`` says), the year closed by a last row at its end.
    """
    from vexcite.occupants.profiles import PROFILE_STEP_S, check_occupancy_frame

    check_occupancy_frame(frame)
    if not mapping.profile_columns:
        raise ValueError(f"the {mapping.name!r} mapping names no profile tables for occupants (profile_columns)")
    t = np.arange(len(frame) + 1) * PROFILE_STEP_S / mapping.profile_time_unit_s
    out = {}
    for param, column in mapping.profile_columns.items():
        v = frame[column].to_numpy(float)
        path = Path(folder) / f"{mapping.profiles[param]}.txt"
        write_modelica_table(path, mapping.profiles[param], np.column_stack([t, np.r_[v, v[0]]]))
        out[param] = str(path)
    return out


def check_profile_file(path, table: str, parameter: str) -> Path:
    """Check that ``path`` is a readable Modelica table file holding the table ``table``
    (:func:`vexcite.occupants.read_modelica_table`: a ``#1`` line, a ``double <table>(rows, cols)``
    header, ``rows`` rows of ``cols`` finite numbers, column 1 the time in the mapping's
    ``profile_time_unit_s``, non-decreasing).

    Raises ``FileNotFoundError`` or ``ValueError`` naming ``parameter``, the file and what is wrong;
    returns the resolved path.
    """
    read_modelica_table(path, table, name=f"{parameter} = {str(Path(path))!r}")
    return Path(path).resolve()
