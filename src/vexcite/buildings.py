"""Buildings of the study: parameters, geometry, the source/target grids and nominal power.

A :class:`Building` holds the four parameters the paper varies (paper §2.1, Table 1: ``U_wall``,
``c_wall``, ``f_win``, ``A_ground``) plus its weather city, and exposes every derived quantity of
the single-zone VDI 6007-1 "FourElements" model that BuilDa uses (see the book's Methods page,
*The building model*): geometry, element areas, RC parameters and the nominal heating power. Every
other constant of that model is a field, so a user can build buildings outside the paper's grid.

Populations are pandas DataFrames, one row per building with an ``id`` column
(:func:`source_population`, :func:`target_population`); :func:`buildings_from_frame` turns such a
table back into :class:`Building` objects and :func:`population_frame` makes one from them.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from vexcite.checks import integer, real_number
from vexcite.weather import CITIES, T_OUT_RANGE, city_info

__all__ = [
    "Building",
    "SOURCE_GRID",
    "TARGET_GRID",
    "FACADES",
    "FACADE_AZIMUTH",
    "grid_frame",
    "source_population",
    "target_population",
    "buildings_from_frame",
    "population_frame",
]

#: Parameter grid of the source buildings (paper Table 1; ``U_wall`` [W/(m2 K)], ``c_wall``
#: [kJ/(m2 K)], ``f_win`` [-], ``A_ground`` [m2], weather city). 5 x 3 x 2 x 3 x 5 = 450 buildings.
SOURCE_GRID: dict[str, tuple] = {
    "U_wall": (0.1, 0.4, 0.7, 1.0, 1.3),
    "c_wall": (30.0, 165.0, 300.0),
    "f_win": (0.15, 0.2),
    "A_ground": (60.0, 90.0, 120.0),
    "city": ("Belgrade", "Prague", "Berlin", "London", "Zurich"),
}
#: Parameter grid of the target buildings (paper Table 1, units as :data:`SOURCE_GRID`).
#: 4 x 3 x 2 x 2 x 3 = 144 buildings.
TARGET_GRID: dict[str, tuple] = {
    "U_wall": (0.25, 0.55, 0.85, 1.15),
    "c_wall": (40.0, 150.0, 280.0),
    "f_win": (0.16, 0.19),
    "A_ground": (70.0, 100.0),
    "city": ("Munich", "Amsterdam", "Bratislava"),
}

#: Facade order used everywhere in the package.
FACADES = ("S", "W", "N", "E")
#: Azimuth of each facade [deg clockwise from north] (pvlib's convention).
FACADE_AZIMUTH = {"S": 180.0, "W": 270.0, "N": 0.0, "E": 90.0}

# Roof and floor constructions of BuilDa (the book's Methods page, *The building model*): capacity
# and resistance shares inside to outside, normalised in Building.rc_parameters.
_ROOF_C_SPLIT = (22440.0, 58800.0, 0.001)
_ROOF_R_SPLIT = (1.1085, 1.1085, 0.1, 0.0001)
_FLOOR_C_SPLIT = (478800.0, 5040.0, 0.001)
_FLOOR_R_SPLIT = (0.0525, 0.0525, 0.1579, 0.0001)

#: Allowed range of every real-valued field of :class:`Building` (keyword arguments of
#: :func:`vexcite.checks.real_number`): U-values, capacities, areas and heights positive, the
#: design temperature below the 22 degC of the sizing (else the nominal power is not positive).
_FIELD_RANGES = {
    "U_wall": {"lo": 0.0, "lo_open": True}, "c_wall": {"lo": 0.0, "lo_open": True},
    "f_win": {"lo": 0.0, "hi": 1.0, "lo_open": True, "hi_open": True}, "A_ground": {"lo": 0.0, "lo_open": True},
    "U_win": {"lo": 0.0, "lo_open": True}, "floor_height": {"lo": 0.0, "lo_open": True},
    "air_change_rate": {"lo": 0.0}, "g_win": {"lo": 0.0, "hi": 1.0},
    "design_temperature": {"lo": T_OUT_RANGE[0], "hi": 22.0, "hi_open": True},
    "Rsi_wall": {"lo": 0.0}, "Rse_wall": {"lo": 0.0}, "Rsi_roof": {"lo": 0.0}, "Rse_roof": {"lo": 0.0},
    "c_roof": {"lo": 0.0, "lo_open": True}, "U_floor": {"lo": 0.0, "lo_open": True}, "Rsi_floor": {"lo": 0.0},
    "c_floor": {"lo": 0.0, "lo_open": True}, "T_ground": {"lo": T_OUT_RANGE[0], "hi": T_OUT_RANGE[1]},
    "U_int": {"lo": 0.0, "lo_open": True}, "Rse_win": {"lo": 0.0},
}


@dataclass(frozen=True)
class Building:
    """One single-zone building of BuilDa's VDI 6007-1 FourElements family.

    The four parameters of paper §2.1 (Table 1) and the city come first; every other field is a
    constant of BuilDa's construction with its default (see the book's Methods page, *The building
    model*). The dataclass is frozen and validated on construction, every field: a value outside
    its range raises ``ValueError``, a value that is not a real number (a string, a bool)
    ``TypeError``, naming the field, the value and the range. Numbers are stored as floats.

    Parameters
    ----------
    U_wall : float
        Exterior-wall U-value [W/(m2 K)], > 0 and small enough that every element keeps a positive
        conduction resistance (see Notes; with the default window, < 4.45). The roof uses the same
        value. Table 1: 0.1-1.3.
    c_wall : float
        Area-specific heat capacity of the exterior wall [kJ/(m2 K)], > 0 (Table 1: 30-300).
    f_win : float
        Window-to-facade area ratio [-], in the open interval (0, 1) (Table 1: 0.15-0.2).
    A_ground : float
        Ground (footprint) area [m2], > 0; the footprint is square (Table 1: 60-120).
    city : str
        Weather city, one of :data:`vexcite.weather.CITIES`; sets the design temperature.
    id : str
        Free label, carried into populations and logs (default ``""``).
    U_win : float or None
        Window U-value [W/(m2 K)], > 0 and below ``1 / (Rsi_wall + Rse_win)`` (about 5.45);
        ``None`` (default) means ``1 + U_wall`` (paper §2.1).
    n_floors : int
        Number of storeys, an integer >= 1 (2).
    floor_height : float
        Storey height [m], > 0 (3.04).
    air_change_rate : float
        Ventilation air changes per hour [1/h], >= 0 (0.3).
    g_win : float
        Solar energy transmittance of the glazing at normal incidence [-], in [0, 1] (0.7).
    design_temperature : float or None
        Outdoor design temperature theta_e [degC] of the nominal power, in [-70, 22) (below the
        22 degC of the sizing, so the nominal power is positive); ``None`` (default) takes the
        city's, the lowest hourly dry-bulb of its typical weather year.
    Rsi_wall : float
        Inner surface resistance of exterior walls, windows and interior walls [m2 K/W] (0.1333).
        All surface resistances are >= 0, capacities and U-values > 0.
    Rse_wall : float
        Outer surface resistance of the exterior wall [m2 K/W] (0.04).
    Rsi_roof : float
        Inner surface resistance of the roof [m2 K/W] (0.1).
    Rse_roof : float
        Outer surface resistance of the roof [m2 K/W] (0.04).
    c_roof : float
        Area-specific heat capacity of the roof [J/(m2 K)] (81240).
    U_floor : float
        U-value of the ground floor [W/(m2 K)] (0.514).
    Rsi_floor : float
        Inner surface resistance of the floor [m2 K/W] (0.1754); its outer one is 0.
    c_floor : float
        Area-specific heat capacity of the floor [J/(m2 K)] (483840).
    T_ground : float
        Ground temperature below the floor [degC], constant, in [-70, 70] (9.85).
    U_int : float
        U-value of an interior wall seen from one side [W/(m2 K)] (1.0); the interior mass has
        ``R = (1 / (2 U_int) - Rsi_wall) / (A_int + 2 A_floor (n_floors - 1))``.
    Rse_win : float
        Outer surface resistance of the windows [m2 K/W] (0.05).

    Notes
    -----
    Every element must keep a positive conduction resistance, ``1 / U > Rsi + Rse``: the exterior
    wall ``U_wall < 1 / (Rsi_wall + Rse_wall)`` (about 5.77), the roof ``U_wall < 1 / (Rsi_roof +
    Rse_roof)`` (about 7.14), the window ``U_win < 1 / (Rsi_wall + Rse_win)`` (about 5.45), the
    floor ``U_floor < 1 / Rsi_floor`` and the interior walls ``2 U_int < 1 / Rsi_wall``; a U-value
    too high for that raises ``ValueError`` with the bound.

    Examples
    --------
    >>> b = Building(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich", id="A")
    >>> round(b.P_nom)
    8416
    """

    U_wall: float
    c_wall: float
    f_win: float
    A_ground: float
    city: str
    id: str = ""
    U_win: float | None = None
    n_floors: int = 2
    floor_height: float = 3.04
    air_change_rate: float = 0.3
    g_win: float = 0.7
    design_temperature: float | None = None

    # constants of BuilDa's construction (see the docstring); fields so that they are visible and settable
    Rsi_wall: float = field(default=0.1333, repr=False)
    Rse_wall: float = field(default=0.04, repr=False)
    Rsi_roof: float = field(default=0.1, repr=False)
    Rse_roof: float = field(default=0.04, repr=False)
    c_roof: float = field(default=81240.0, repr=False)
    U_floor: float = field(default=0.514, repr=False)
    Rsi_floor: float = field(default=0.1754, repr=False)
    c_floor: float = field(default=483840.0, repr=False)
    T_ground: float = field(default=9.85, repr=False)
    U_int: float = field(default=1.0, repr=False)
    Rse_win: float = field(default=0.05, repr=False)

    def __post_init__(self) -> None:
        set_ = lambda name, v: object.__setattr__(self, name, v)  # noqa: E731 - frozen dataclass
        for name, kw in _FIELD_RANGES.items():
            v = getattr(self, name)
            if v is None and name in ("U_win", "design_temperature"):
                continue
            set_(name, real_number(name, v, **kw))
        set_("n_floors", integer("n_floors", self.n_floors, lo=1))
        if not isinstance(self.city, str) or self.city not in CITIES:
            raise ValueError(f"city must be one of {sorted(CITIES)}, got {self.city!r}")
        # every element must keep a positive conduction resistance
        for name, u, rs in (
            ("U_wall", self.U_wall, self.Rsi_wall + self.Rse_wall),
            ("U_wall (roof)", self.U_wall, self.Rsi_roof + self.Rse_roof),
            ("U_win", self.U_window, self.Rsi_wall + self.Rse_win),
            ("U_floor", self.U_floor, self.Rsi_floor),
            ("U_int (both sides)", 2.0 * self.U_int, self.Rsi_wall),
        ):
            if 1.0 / u <= rs:
                raise ValueError(
                    f"{name}={u} is too high: 1/U must exceed the surface resistances {rs:.4f} m2K/W "
                    f"(U < {1 / rs:.2f} W/(m2K))"
                )
        if not isinstance(self.id, str):
            set_("id", str(self.id))

    # ----- geometry (the book's Methods page, *The building model*) ---------------------------
    @property
    def U_window(self) -> float:
        """Window U-value [W/(m2 K)]: ``U_win`` if given, else ``1 + U_wall``."""
        return self.U_wall + 1.0 if self.U_win is None else float(self.U_win)

    @property
    def length(self) -> float:
        """Side of the square footprint [m]."""
        return math.sqrt(self.A_ground)

    @property
    def height(self) -> float:
        """Building height [m] (n_floors x floor_height)."""
        return self.n_floors * self.floor_height

    @property
    def V_air(self) -> float:
        """Air volume [m3]: 0.76 x L x W x H."""
        return 0.76 * self.A_ground * self.height

    @property
    def A_facade(self) -> np.ndarray:
        """Gross facade areas S, W, N, E [m2]."""
        a = self.length * self.height
        return np.full(4, a)

    @property
    def A_win_facade(self) -> np.ndarray:
        """Window areas per facade S, W, N, E [m2]."""
        return self.f_win * self.A_facade

    @property
    def A_transparent(self) -> np.ndarray:
        """Transparent (glazed) areas per facade [m2]: 0.9 x window area."""
        return 0.9 * self.A_win_facade

    @property
    def A_wall_facade(self) -> np.ndarray:
        """Net exterior-wall areas per facade [m2] (facade minus window)."""
        return self.A_facade - self.A_win_facade

    @property
    def A_wall(self) -> float:
        """Total net exterior-wall area [m2]."""
        return float(self.A_wall_facade.sum())

    @property
    def A_win(self) -> float:
        """Total window area [m2]."""
        return float(self.A_win_facade.sum())

    @property
    def A_floor(self) -> float:
        """Ground-floor area [m2]."""
        return self.A_ground

    @property
    def A_roof(self) -> float:
        """Roof area [m2]: 1.63612 x floor area (pitched roof)."""
        return 1.63612 * self.A_ground

    @property
    def A_int(self) -> float:
        """Interior-wall area [m2]: 1.238235 x the sum of gross facades."""
        return 1.238235 * float(self.A_facade.sum())

    @property
    def theta_e(self) -> float:
        """Design outdoor temperature [degC] used for the nominal power."""
        if self.design_temperature is not None:
            return float(self.design_temperature)
        return float(city_info(self.city)["design_temperature_C"])

    @property
    def P_nom(self) -> float:
        """Nominal (maximum) heating power [W], the heater's power at ``u = 1``.

        Sized from the envelope's design heat loss (paper §2.1, after DIN EN 12831):
        ``P_nom = (22 - theta_e) [U_wall A_wall + U_win A_win + 0.6 U_floor A_f + U_wall A_roof
        + 0.3 V 0.34]`` with ``theta_e`` [degC] (:attr:`theta_e`), U-values [W/(m2 K)], areas
        [m2] and the air volume ``V`` [m3].
        """
        H = (
            self.U_wall * self.A_wall
            + self.U_window * self.A_win
            + 0.6 * self.U_floor * self.A_floor
            + self.U_wall * self.A_roof
            + 0.3 * self.V_air * 0.34
        )
        return (22.0 - self.theta_e) * H

    # ----- RC parameters (the book's Methods page, *The building model*) ----------------------
    def rc_parameters(self) -> dict[str, np.ndarray | float]:
        """RC chains of the four elements, inside to outside.

        Each element of U-value ``U`` [W/(m2 K)], surface resistances ``Rsi``, ``Rse`` [m2 K/W],
        specific capacity ``c`` [J/(m2 K)] and area ``A`` [m2] has ``R_tot = (1/U - Rsi - Rse) / A``
        and ``C_tot = c A``, split in BuilDa's shares (equal parts for the exterior wall and the
        interior mass).

        Returns
        -------
        dict
            ``R_ext`` (4 resistances [K/W]: R1, R2, R3 and the remaining resistance to the outside),
            ``C_ext`` (3 capacities [J/K]); ``R_roof``/``C_roof`` and ``R_floor``/``C_floor`` the
            same (their third capacity is tiny and treated as massless by the model);
            ``R_int``/``C_int`` (3 each, adiabatic at the centre); ``R_win`` [K/W] (float), the
            windows' conduction resistance without the outdoor film.
        """
        def chain(U, Rsi, Rse, c, area, c_split, r_split):
            R_tot = (1.0 / U - Rsi - Rse) / area
            C_tot = c * area
            cs = np.asarray(c_split, float)
            rs = np.asarray(r_split, float)
            return R_tot * rs / rs.sum(), C_tot * cs / cs.sum()

        R_ext, C_ext = chain(self.U_wall, self.Rsi_wall, self.Rse_wall, self.c_wall * 1e3,
                             self.A_wall, (1, 1, 1), (1, 1, 1, 1))
        R_roof, C_roof = chain(self.U_wall, self.Rsi_roof, self.Rse_roof, self.c_roof,
                               self.A_roof, _ROOF_C_SPLIT, _ROOF_R_SPLIT)
        R_floor, C_floor = chain(self.U_floor, self.Rsi_floor, 0.0, self.c_floor,
                                 self.A_floor, _FLOOR_C_SPLIT, _FLOOR_R_SPLIT)
        extra = self.n_floors - 1
        R_int_tot = (1.0 / (2.0 * self.U_int) - self.Rsi_wall) / (self.A_int + 2 * self.A_floor * extra)
        C_int_tot = (145154.0 * self.A_int + extra * self.A_floor * 483840.0
                     + 2230.0 * self.A_floor * self.n_floors)
        R_win = (1.0 / self.U_window - self.Rsi_wall - self.Rse_win) / self.A_win
        return {
            "R_ext": R_ext, "C_ext": C_ext,
            "R_roof": R_roof, "C_roof": C_roof,
            "R_floor": R_floor, "C_floor": C_floor,
            "R_int": np.full(3, R_int_tot / 3.0), "C_int": np.full(3, C_int_tot / 3.0),
            "R_win": R_win,
        }

    def replace(self, **changes) -> "Building":
        """A copy with some fields changed, validated again.

        Parameters
        ----------
        **changes
            Field values, as for the constructor (units and ranges there).

        Returns
        -------
        Building
        """
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """One row of a population table.

        Returns
        -------
        dict
            ``id``, ``U_wall`` [W/(m2 K)], ``c_wall`` [kJ/(m2 K)], ``f_win`` [-], ``A_ground``
            [m2], ``city``, ``U_win`` [W/(m2 K)] (the window's, default ``1 + U_wall``),
            ``theta_e`` [degC] and ``P_nom`` [W].
        """
        return {
            "id": self.id,
            "U_wall": self.U_wall,
            "c_wall": self.c_wall,
            "f_win": self.f_win,
            "A_ground": self.A_ground,
            "city": self.city,
            "U_win": self.U_window,
            "theta_e": self.theta_e,
            "P_nom": self.P_nom,
        }


_REQUIRED = ("U_wall", "c_wall", "f_win", "A_ground", "city")


def grid_frame(grid: dict[str, tuple]) -> pd.DataFrame:
    """Full factorial grid of building parameters, one row per combination.

    Parameters
    ----------
    grid : dict of str to tuple
        Values of each parameter, e.g. :data:`SOURCE_GRID` or :data:`TARGET_GRID`.

    Returns
    -------
    pandas.DataFrame
        One column per key of ``grid`` (in its order), ``prod(len(v))`` rows in
        :func:`itertools.product` order; the row number is a building's ``grid_index``.
    """
    if not isinstance(grid, dict) or not grid:
        raise TypeError(f"grid must be a non-empty dict of parameter name to values, got {type(grid).__name__}")
    for k, v in grid.items():
        if isinstance(v, (str, bytes)) or not isinstance(v, (tuple, list, np.ndarray)) or len(v) == 0:
            raise TypeError(f"grid[{k!r}] must be a non-empty tuple or list of values, got {v!r}")
    rows = list(itertools.product(*grid.values()))
    return pd.DataFrame(rows, columns=list(grid.keys()))


def _sample(grid: dict[str, tuple], n: int, seed: int, prefix: str) -> pd.DataFrame:
    full = grid_frame(grid)
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not (1 <= n <= len(full)):
        raise ValueError(f"n must be an integer in [1, {len(full)}] (the grid size), got {n!r}")
    rng = np.random.default_rng(integer("seed", seed, lo=0))
    idx = np.sort(rng.choice(len(full), size=int(n), replace=False))
    df = full.iloc[idx].reset_index(drop=True)
    df.insert(0, "id", [f"{prefix}{i:03d}" for i in range(len(df))])
    df["grid_index"] = idx
    return population_frame(buildings_from_frame(df)).assign(grid_index=idx)


def source_population(n: int = 64, seed: int = 0) -> pd.DataFrame:
    """Source buildings drawn without replacement from the 450-point source grid (paper Table 1).

    Parameters
    ----------
    n : int
        Number of buildings, in [1, 450] (the paper: 64).
    seed : int
        Seed of the draw (default 0).

    Returns
    -------
    pandas.DataFrame
        One row per building, in grid order: ``id`` (``S000``, ``S001``, ...), the columns of
        :meth:`Building.to_dict` (``U_wall`` [W/(m2 K)], ``c_wall`` [kJ/(m2 K)], ``f_win`` [-],
        ``A_ground`` [m2], ``city``, ``U_win`` [W/(m2 K)], ``theta_e`` [degC], ``P_nom`` [W]) and
        ``grid_index`` (row of :func:`grid_frame` of :data:`SOURCE_GRID`).
    """
    return _sample(SOURCE_GRID, n, seed, "S")


def target_population(n: int = 32, seed: int = 1) -> pd.DataFrame:
    """Target buildings drawn without replacement from the 144-point target grid (paper Table 1).

    Parameters
    ----------
    n : int
        Number of buildings, in [1, 144] (the paper: 32).
    seed : int
        Seed of the draw (default 1).

    Returns
    -------
    pandas.DataFrame
        As :func:`source_population`, with ids ``T000``, ``T001``, ... and ``grid_index`` into
        :data:`TARGET_GRID`.
    """
    return _sample(TARGET_GRID, n, seed, "T")


def buildings_from_frame(df: pd.DataFrame) -> list[Building]:
    """Turn a population table back into :class:`Building` objects (validated).

    Parameters
    ----------
    df : pandas.DataFrame
        Needs the columns ``U_wall`` [W/(m2 K)], ``c_wall`` [kJ/(m2 K)], ``f_win`` [-],
        ``A_ground`` [m2] and ``city``; ``id`` is optional (default ``B000``, ``B001``, ...).
        The columns :func:`population_frame` derives are read back: ``U_win`` [W/(m2 K)] and
        ``theta_e`` [degC] set ``U_win`` and ``design_temperature`` where they differ from the
        defaults, and a ``P_nom`` [W] column must equal the rebuilt building's (it does not when
        the table lacks fields that a building had, e.g. ``n_floors``). Every other field takes
        its default.

    Raises
    ------
    ValueError
        If a column is missing, a value is invalid (see :class:`Building`), or ``P_nom``
        disagrees with the rebuilt building.

    Returns
    -------
    list of Building
        One per row, in row order.
    """
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"population must be a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in _REQUIRED if c not in df.columns]
    if missing:
        raise ValueError(f"population is missing the required columns {missing}; it needs {list(_REQUIRED)}")
    ids = df["id"].astype(str).tolist() if "id" in df.columns else [f"B{i:03d}" for i in range(len(df))]
    u_win = df["U_win"].to_numpy(float) if "U_win" in df.columns else None
    theta = df["theta_e"].to_numpy(float) if "theta_e" in df.columns else None
    p_nom = df["P_nom"].to_numpy(float) if "P_nom" in df.columns else None
    out = []
    for i, row in enumerate(df[list(_REQUIRED)].itertuples(index=False)):
        b = Building(U_wall=row.U_wall, c_wall=row.c_wall, f_win=row.f_win, A_ground=row.A_ground, city=row.city,
                     id=ids[i])
        # the derived columns of population_frame: kept where they differ from the defaults they derive from
        extra = {}
        if u_win is not None and not math.isclose(u_win[i], b.U_window, rel_tol=1e-12, abs_tol=1e-12):
            extra["U_win"] = u_win[i]
        if theta is not None and not math.isclose(theta[i], b.theta_e, rel_tol=1e-12, abs_tol=1e-12):
            extra["design_temperature"] = theta[i]
        if extra:
            b = b.replace(**extra)
        if p_nom is not None and not math.isclose(p_nom[i], b.P_nom, rel_tol=1e-9):
            raise ValueError(f"population row {i} ({ids[i]}): P_nom {p_nom[i]:.6g} W in the table, {b.P_nom:.6g} W "
                             "from its columns; the table lacks fields of the building (n_floors, g_win, ...): "
                             "keep the Building objects, or drop the P_nom column to accept the defaults")
        out.append(b)
    return out


def population_frame(buildings: list[Building]) -> pd.DataFrame:
    """Population table from buildings.

    Parameters
    ----------
    buildings : list of Building

    Returns
    -------
    pandas.DataFrame
        One row per building, the columns of :meth:`Building.to_dict`.
    """
    if isinstance(buildings, Building) or not hasattr(buildings, "__iter__"):
        raise TypeError(f"buildings must be a list of Building, got {type(buildings).__name__}")
    buildings = list(buildings)
    for b in buildings:
        if not isinstance(b, Building):
            raise TypeError(f"buildings must be Building objects, got {type(b).__name__}")
    return pd.DataFrame([b.to_dict() for b in buildings])
