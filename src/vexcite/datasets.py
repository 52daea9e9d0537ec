"""Source datasets (paper §2.3.2): generation and storage (windowing: :mod:`vexcite.windows`).

See the book's Methods page, *Source data*, for the protocol and the choices the paper leaves open.

Generation
    :func:`generate_source_data` simulates a source population over two winters (A: training,
    B: validation; different weather years; 1 Jan - 31 Mar, each after a 14-day warm-up that is
    simulated but not kept) under one excitation scheme, for all buildings and both winters in one
    batch. The signal of building row ``i`` in winter ``w`` is drawn from :func:`signal_rng`. The
    result is a *tidy table*: one row per building, winter and 15-min step with the logged series
    (``T``, ``u``, ``T_out``, ``Q_dir``, ``Q_dif``) and the building's properties.

Storage
    :func:`save_dataset` writes the table as Parquet (columnar, zstd) atomically, with its settings,
    row count and the training split's normalisation statistics in the file's metadata;
    :func:`load_dataset` checks them, so a file left by an interrupted run (it never gets its final
    name) or a foreign file is never read as complete.

"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.buildings import buildings_from_frame
from vexcite.checks import integer
from vexcite.control import PLaw, SignalLaw, epoch_seconds
from vexcite.excitation import COMBINERS, SCHEMES, check_scheme, prbs, ramp, random_walk, standard_schedules
from vexcite.io import atomic_write
from vexcite.progress import bar
from vexcite.weather import STEP_S, check_period

__all__ = ["DatasetSettings", "signal_rng", "generate_source_data", "save_dataset", "load_dataset",
           "normalization_stats", "LOOKBACK_FEATURES", "FUTURE_FEATURES", "DatasetError", "SERIES",
           "check_dataset_table",
           "PROPERTY_COLUMNS", "mix_datasets", "plan_mean_range"]

#: Logged series of a dataset: T [degC] (end of the interval), u [-] (interval mean), T_out [degC],
#: Q_dir, Q_dif [W/m2] (interval means)
SERIES = ("T", "u", "T_out", "Q_dir", "Q_dif")
#: Columns of a window's lookback, in order
LOOKBACK_FEATURES = ("T", "T_out", "Q_dir", "Q_dif", "u")
#: Columns of a window's known future weather (perfect forecast), in order
FUTURE_FEATURES = ("T_out", "Q_dir", "Q_dif")
#: Building properties repeated on every row of a dataset (units as :meth:`Building.to_dict`)
PROPERTY_COLUMNS = ("U_wall", "c_wall", "f_win", "A_ground", "city", "P_nom")
FORMAT_VERSION = 1


class DatasetError(ValueError):
    """A dataset file is incomplete, corrupt or was made with other settings."""


@dataclass(frozen=True)
class DatasetSettings:
    """Settings of source-data generation (paper §2.3.1, §2.3.2).

    See the book's Methods page, *Excitation signals* and *Source data*.

    Attributes
    ----------
    start, end : str
        First kept day and the day after the last kept day of each winter, local standard time
        (default 1 January to 31 March 00:00: 89 days).
    warmup_days : int
        Warm-up simulated before ``start`` under the scheme's signal and discarded [days] (14).
    seed : int
        Base seed of the excitation signals and schedules (0).
    substeps : int
        Controller sub-steps per 15 min (10 = BuilDa's 90 s).
    prbs_combiner : {"xor", "or", "and"}
        How the two PRBS are combined (see :data:`vexcite.excitation.COMBINERS`).
    """

    #: first kept day and the day after the last kept day of each winter (89 days)
    start: str = "2025-01-01"
    end: str = "2025-03-31"
    #: warm-up simulated before ``start`` and discarded [days]
    warmup_days: int = 14
    #: base seed of the excitation signals and schedules
    seed: int = 0
    #: controller sub-steps per 15 min (10 = BuilDa's 90 s)
    substeps: int = 10
    #: how the two PRBS are combined (see :data:`vexcite.excitation.COMBINERS`)
    prbs_combiner: str = "xor"

    def __post_init__(self) -> None:
        start, end = check_period(self.start, self.end)
        if start != start.normalize() or end != end.normalize():
            raise ValueError(f"start and end must be midnights (whole days), got {start} and {end}")
        for name, t in (("start", self.start), ("end", self.end)):
            if not isinstance(t, str):  # stored as text (the settings go into JSON metadata and keys)
                object.__setattr__(self, name, str(pd.Timestamp(t)))
        for name, lo in (("warmup_days", 0), ("seed", 0), ("substeps", 1)):
            object.__setattr__(self, name, integer(name, getattr(self, name), lo=lo))
        if self.prbs_combiner not in COMBINERS:
            raise ValueError(f"prbs_combiner must be one of {sorted(COMBINERS)}, got {self.prbs_combiner!r}")

    def to_dict(self) -> dict:
        """The settings as a plain dict (stored in dataset files and compared on load)."""
        return asdict(self)


def signal_rng(settings: DatasetSettings, scheme: str, row: int, winter: int) -> np.random.Generator:
    """The random generator of one source building's excitation signal in one winter.

    Parameters
    ----------
    settings : DatasetSettings
        Its ``seed`` is the base seed.
    scheme : str
        One of :data:`vexcite.excitation.SCHEMES` (the PRBS, ramp and random-walk signals use it).
    row : int
        Row of the building in the population table (0-based).
    winter : int
        0 for winter A (training), 1 for winter B (validation).

    Returns
    -------
    numpy.random.Generator
        ``numpy.random.default_rng([seed, SCHEMES.index(scheme), row, winter])``: regenerates
        exactly the signal :func:`generate_source_data` applied.
    """
    return np.random.default_rng([settings.seed, SCHEMES.index(check_scheme(scheme)), integer("row", row, lo=0),
                                  integer("winter", winter, lo=0)])


def _check_population(population: pd.DataFrame) -> pd.DataFrame:
    if not isinstance(population, pd.DataFrame):
        raise TypeError(f"population must be a DataFrame, got {type(population).__name__}")
    need = ("id", "U_wall", "c_wall", "f_win", "A_ground", "city")
    missing = [c for c in need if c not in population.columns]
    if missing:
        raise ValueError(f"population is missing the required columns {missing}; it needs {list(need)}")
    if not population["id"].is_unique:
        raise ValueError("population ids must be unique")
    return population.reset_index(drop=True)


def generate_source_data(population: pd.DataFrame, weather_A, weather_B,
                         schemes=SCHEMES, settings: DatasetSettings = DatasetSettings(),
                         progress: bool = False) -> dict[str, pd.DataFrame]:
    """Simulate the population over winters A and B under each scheme; one tidy table per scheme.

    All buildings and both winters advance together in one :class:`vexcite.sim.Simulator` (2N
    rows), reused for every scheme; each run starts ``settings.warmup_days`` before
    ``settings.start`` with every state at 20 degC, under the scheme's own signal, and keeps
    ``[start, end)``. Standard operation uses each building's schedule in both winters; every other
    signal is drawn per building and winter from :func:`signal_rng`.

    Parameters
    ----------
    population : pandas.DataFrame
        Source buildings (:func:`vexcite.buildings.source_population`); needs unique ``id`` and the
        columns ``U_wall``, ``c_wall``, ``f_win``, ``A_ground``, ``city``.
    weather_A, weather_B : dict of str to pandas.DataFrame
        ``{city: weather frame}`` of winter A (training) and winter B (validation) (or anything
        :func:`vexcite.sim.resolve_weather` accepts: one frame for all, a list with one per building).
    schemes : str or sequence of str
        Schemes to simulate (default all four, :data:`vexcite.excitation.SCHEMES`).
    settings : DatasetSettings
        Period, warm-up, seed, controller sub-steps and PRBS combiner.
    progress : bool
        Show a progress bar over the schemes.

    Returns
    -------
    dict of str to pandas.DataFrame
        Per scheme, one row per building, winter and 15-min step of ``[start, end)``: ``id``,
        ``winter`` (``"A"``/``"B"``), ``time`` (interval start), the :data:`SERIES` (``T`` [degC]
        at the end of the interval, ``u`` [-] its mean, ``T_out`` [degC], ``Q_dir``, ``Q_dif``
        [W/m2]), the :data:`PROPERTY_COLUMNS` and, for standard operation, ``day_setpoint``
        [degC] and ``night_setback`` [K]. ``attrs`` hold the scheme, settings, number of buildings
        and steps per series.
    """
    from vexcite.sim import Simulator
    from vexcite.sim.simulator import resolve_weather

    pop = _check_population(population)
    schemes = [check_scheme(s) for s in ([schemes] if isinstance(schemes, str) else schemes)]
    bs = buildings_from_frame(pop)
    N = len(bs)
    rows = bs + bs
    frames = resolve_weather(bs, weather_A) + resolve_weather(bs, weather_B)  # checked, named
    start = pd.Timestamp(settings.start)
    s0 = start - pd.Timedelta(days=settings.warmup_days)
    sim = Simulator(rows, frames, s0, settings.end, substeps=settings.substeps)
    k_keep = sim.step_index(start)
    K = sim.n_steps
    S = sim.substeps
    init = sim.get_state()
    out = {}
    it = bar(schemes, desc="schemes", unit="scheme") if progress else schemes
    for scheme in it:
        sim.set_state(init)
        extra = {}
        if scheme == "standard":
            sched = standard_schedules(N, np.random.default_rng([settings.seed, 0, 10**6]))
            # one schedule per building, the same in both winters
            sched2 = type(sched)(np.tile(sched.day_setpoint, 2), np.tile(sched.setback, 2))
            res = sim.run(PLaw(sched2))
            extra = {"day_setpoint": sched2.day_setpoint, "night_setback": sched2.setback}
        elif scheme == "prbs":
            u = np.stack([prbs(K * S, signal_rng(settings, scheme, i % N, i // N), dt=STEP_S / S,
                               combiner=settings.prbs_combiner) for i in range(2 * N)])
            res = sim.run(SignalLaw(u, epoch_seconds(s0), STEP_S / S))
        else:
            gen = ramp if scheme == "ramp" else random_walk
            u = np.stack([gen(K, signal_rng(settings, scheme, i % N, i // N)) for i in range(2 * N)])
            res = sim.run(u)
        keep = slice(k_keep, K)
        n_keep = K - k_keep
        cols = {
            "id": np.repeat(np.tile(pop["id"].astype(str).to_numpy(), 2), n_keep),
            "winter": np.repeat(np.array(["A"] * N + ["B"] * N), n_keep),
            "time": np.tile(res.index[keep].to_numpy(), 2 * N),
        }
        for name in SERIES:
            cols[name] = getattr(res, name)[:, keep].ravel()
        df = pd.DataFrame(cols)
        props = pd.DataFrame([b.to_dict() for b in bs])
        for c in PROPERTY_COLUMNS:
            df[c] = np.repeat(np.tile(props[c].to_numpy(), 2), n_keep)
        for c, v in extra.items():
            df[c] = np.repeat(v, n_keep)
        df["id"] = df["id"].astype("category")
        df["city"] = df["city"].astype("category")
        df["winter"] = df["winter"].astype("category")
        df.attrs = {"scheme": scheme, "settings": settings.to_dict(), "n_buildings": N,
                    "steps_per_series": n_keep}
        out[scheme] = df
    return out


def normalization_stats(df: pd.DataFrame, split: str = "A") -> dict[str, tuple[float, float]]:
    """Mean and standard deviation of each model feature over one split (the training winter A).

    Parameters
    ----------
    df : pandas.DataFrame
        A dataset table (:func:`generate_source_data`).
    split : str
        The winter whose rows count (default ``"A"``), or several letters (``"AB"``: both).

    Returns
    -------
    dict of str to (float, float)
        ``{feature: (mean, std)}`` for each of :data:`LOOKBACK_FEATURES`, in the feature's unit
        (degC, W/m2 or -); the population standard deviation, 1.0 where it is 0.
    """
    check_dataset_table(df, "df")
    have = sorted(map(str, pd.unique(df["winter"])))
    if not isinstance(split, str) or not split or any(w not in have for w in split):
        raise DatasetError(f"split must be one or several of the dataset's winters {have} (e.g. 'A' or 'AB'), "
                           f"got {split!r}")
    d = df[df["winter"].isin(list(split))]
    return {c: (float(d[c].mean()), float(d[c].std(ddof=0)) or 1.0) for c in LOOKBACK_FEATURES}


def mix_datasets(frames: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """One dataset from several schemes' datasets (beyond the paper: mixed excitation).

    Parameters
    ----------
    frames : dict of str to pandas.DataFrame
        ``{scheme: dataset}``, at least one.

    Returns
    -------
    pandas.DataFrame
        All rows; ids become ``"<scheme>:<id>"``; ``attrs["normalization"]`` is recomputed over the
        mixed training split (:func:`normalization_stats`).
    """
    if not frames:
        raise ValueError("frames must hold at least one scheme's dataset")
    parts = []
    for scheme, df in frames.items():
        d = df.copy()
        d["id"] = scheme + ":" + d["id"].astype(str)
        parts.append(d)
    out = pd.concat(parts, ignore_index=True)
    out.attrs = {"scheme": "+".join(frames), "normalization": normalization_stats(out)}
    return out


def plan_mean_range(df: pd.DataFrame, split: str = "A", horizon: int = 48,
                    quantiles: tuple[float, float] = (0.01, 0.99)) -> tuple[float, float]:
    """Range of the horizon means of ``u`` in a dataset (the MPC trust region's band).

    Parameters
    ----------
    df : pandas.DataFrame
        A dataset table.
    split : str
        Winter letters whose series count (``"A"``, or e.g. ``"AB"``).
    horizon : int
        Window length [15-min steps] (48).
    quantiles : (float, float)
        Lower and upper quantile, ``0 <= lo < hi <= 1`` (default 1 % and 99 %).

    Returns
    -------
    (float, float)
        Those quantiles of the mean of u [-] over every ``horizon``-step window of the series.
    """
    check_dataset_table(df, "df")
    if not isinstance(quantiles, (tuple, list)) or len(quantiles) != 2 or not (0 <= quantiles[0] < quantiles[1] <= 1):
        raise ValueError(f"quantiles must be (lo, hi) with 0 <= lo < hi <= 1, got {quantiles!r}")
    have = sorted(map(str, pd.unique(df["winter"])))
    if not isinstance(split, str) or not split or any(w not in have for w in split):
        raise ValueError(f"split must be one or several of the dataset's winters {have}, got {split!r}")
    d = df[df["winter"].isin(list(split))].sort_values(["winter", "id", "time"], kind="stable")
    sizes = d.groupby(["winter", "id"], observed=True).size().to_numpy()
    if sizes.min() != sizes.max():
        raise DatasetError(f"split {split!r}: series of unequal length ({sizes.min()} to {sizes.max()} rows)")
    horizon = integer("horizon", horizon, lo=1, hi=int(sizes[0]))
    n_series = len(sizes)
    u = d["u"].to_numpy(float).reshape(n_series, -1)
    c = np.cumsum(np.pad(u, ((0, 0), (1, 0))), axis=1)
    means = (c[:, horizon:] - c[:, :-horizon]) / horizon
    lo, hi = np.quantile(means, quantiles)
    return float(lo), float(hi)


def check_dataset_table(df, name: str = "dataset") -> None:
    """Raise :class:`DatasetError` unless ``df`` is a dataset table: a DataFrame with the columns
    ``id``, ``winter``, ``time`` and :data:`SERIES`, the series finite, ``u`` in [0, 1].

    Parameters
    ----------
    df : object
        The table.
    name : str
        How the messages name it (a file name, for a file's table).
    """
    if not isinstance(df, pd.DataFrame):
        raise DatasetError(f"{name} must be a dataset table (DataFrame), got {type(df).__name__}")
    missing = [c for c in ("id", "winter", "time", *SERIES) if c not in df.columns]
    if missing:
        raise DatasetError(f"{name} lacks the dataset columns {missing}")
    if not pd.api.types.is_datetime64_any_dtype(df["time"]):
        raise DatasetError(f"{name}: column 'time' must hold timestamps, got dtype {df['time'].dtype}")
    for c in SERIES:
        if not pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c]):
            raise DatasetError(f"{name}: column {c!r} must be numeric, got dtype {df[c].dtype}")
        v = df[c].to_numpy(float)
        bad = ~np.isfinite(v) | (((v < 0) | (v > 1)) if c == "u" else False)
        if bad.any():
            i = int(np.argmax(bad))
            raise DatasetError(f"{name}: column {c!r} holds {int(bad.sum())} value(s) that are not finite"
                               f"{' or outside [0, 1]' if c == 'u' else ''}; the first {float(v[i])!r} at row {i}")


def save_dataset(df: pd.DataFrame, path) -> Path:
    """Write a source dataset as Parquet (zstd) atomically, with settings, row count and statistics.

    Parameters
    ----------
    df : pandas.DataFrame
        A dataset table from :func:`generate_source_data` (its ``attrs`` go into the metadata).
    path : str or pathlib.Path
        Target file; written under a temporary name and renamed, so it is never half-written.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    DatasetError
        If the table is not one :func:`load_dataset` would accept (:func:`check_dataset_table`).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    check_dataset_table(df, "df")
    meta = {
        "format_version": FORMAT_VERSION,
        "scheme": df.attrs.get("scheme"),
        "settings": df.attrs.get("settings"),
        "n_rows": len(df),
        "n_buildings": df.attrs.get("n_buildings"),
        "steps_per_series": df.attrs.get("steps_per_series"),
        "normalization": normalization_stats(df),
    }
    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"vexcite": json.dumps(meta).encode()})
    return atomic_write(path, lambda p: pq.write_table(table, p, compression="zstd"))


def load_dataset(path, *, scheme: str | None = None, settings: DatasetSettings | None = None) -> pd.DataFrame:
    """Read a dataset written by :func:`save_dataset`, checking it is complete and the expected one.

    Parameters
    ----------
    path : str or pathlib.Path
        The Parquet file.
    scheme : str, optional
        If given, the file must hold this scheme.
    settings : DatasetSettings, optional
        If given, the file must have been generated with these settings.

    Returns
    -------
    pandas.DataFrame
        The table, with ``attrs`` ``scheme``, ``settings``, ``n_buildings``, ``steps_per_series``
        and ``normalization`` (training-split statistics).

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    DatasetError
        The file is truncated, not a vexcite dataset, of another format version, scheme or
        settings, its row count disagrees with its metadata, or its table fails
        :func:`check_dataset_table`.
    """
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"dataset not found: {str(path)!r}")
    try:
        pf = pq.ParquetFile(path)
        raw = (pf.schema_arrow.metadata or {}).get(b"vexcite")
    except Exception as e:  # truncated or not Parquet at all
        raise DatasetError(f"{path.name} is not a complete dataset file ({e})") from None
    if raw is None:
        raise DatasetError(f"{path.name} is not a vexcite dataset (no metadata)")
    meta = json.loads(raw)
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{path.name}: format version {meta.get('format_version')}, expected {FORMAT_VERSION}")
    if scheme is not None and meta.get("scheme") != scheme:
        raise DatasetError(f"{path.name} holds scheme {meta.get('scheme')!r}, expected {scheme!r}")
    if settings is not None and meta.get("settings") != settings.to_dict():
        raise DatasetError(f"{path.name} was generated with other settings: {meta.get('settings')}")
    if pf.metadata.num_rows != meta["n_rows"]:
        raise DatasetError(f"{path.name}: {pf.metadata.num_rows} rows, metadata says {meta['n_rows']}")
    try:
        df = pf.read().to_pandas()
    except Exception as e:
        raise DatasetError(f"{path.name} could not be read completely ({e})") from None
    check_dataset_table(df, path.name)
    df.attrs = {k: meta[k] for k in ("scheme", "settings", "n_buildings", "steps_per_series")}
    df.attrs["normalization"] = {k: tuple(v) for k, v in meta["normalization"].items()}
    return df
