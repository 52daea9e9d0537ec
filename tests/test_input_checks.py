"""One regression test per defect of the bad-input audit (issue 16): each failed before the checks.

The property-based suite over the public API is ``test_properties.py``.
"""

import warnings

import numpy as np
import pandas as pd
import pytest

from vexcite import weather as W


@pytest.fixture(scope="module")
def hourly():
    return W.synthetic_hourly("Munich", 3, 0)


@pytest.fixture(scope="module")
def epw_lines(hourly, tmp_path_factory):
    p = W.write_epw(hourly, tmp_path_factory.mktemp("epw") / "m.epw", city="Munich")
    return p.read_text().splitlines()


def _write(tmp_path, name, lines):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _set_field(line: str, field: int, value) -> str:
    f = line.split(",")
    f[field] = str(value)
    return ",".join(f)


# ---- weather files -------------------------------------------------------------------------------

def test_leap_year_epw_is_read_by_its_own_calendar(tmp_path, epw_lines):
    """8784 rows with 29 February: that day is dropped, every other day keeps its own weather
    (read by position, from 1 March every day held the previous day's weather)."""
    plain = W.read_epw(_write(tmp_path, "plain.epw", epw_lines), city="Munich")
    head, data = epw_lines[:8], epw_lines[8:]
    feb28 = data[58 * 24: 59 * 24]  # day 59 (0-based 58) is 28 February
    feb29 = [_set_field(_set_field(r, 2, 29), 6, 35.0) for r in feb28]  # a hot day that must not be used
    leap = head + data[:59 * 24] + feb29 + data[59 * 24:]
    assert len(leap) - 8 == 8784
    frame = W.read_epw(_write(tmp_path, "leap.epw", leap), city="Munich")
    pd.testing.assert_frame_equal(frame, plain, check_like=False, check_exact=True, check_freq=False,
                                  check_names=True, obj="frame", check_flags=True, check_index_type=True)
    assert frame.attrs["dropped_days"] == 1 and plain.attrs["dropped_days"] == 0
    assert frame.loc["2025-12-31"].shape[0] == 96


def test_epw_rows_out_of_calendar_order_are_refused(tmp_path, epw_lines):
    rows = epw_lines[:8] + epw_lines[8 + 24: 8 + 48] + epw_lines[8: 8 + 24] + epw_lines[8 + 48:]
    with pytest.raises(W.WeatherFileError, match="month 1, day 2, hour 1, expected month 1, day 1"):
        W.read_epw(_write(tmp_path, "swapped.epw", rows), city="Munich")


def test_epw_missing_codes_are_filled_or_refused(tmp_path, epw_lines, hourly):
    """EPW's missing-value codes (99.9 dry-bulb, 9999 radiation) are not data: short gaps are
    interpolated with a warning, long ones refused (read as data: 94 degC, 9488 W/m2)."""
    rows = list(epw_lines)
    for h in range(4000, 4003):  # 3 h of missing dry-bulb
        rows[8 + h] = _set_field(rows[8 + h], 6, 99.9)
    noon = 4000 + 12 - 4000 % 24
    for h in (noon, noon + 1):
        rows[8 + h] = _set_field(rows[8 + h], 13, 9999)
    with pytest.warns(W.WeatherFileWarning, match="filled"):
        frame = W.read_epw(_write(tmp_path, "gaps.epw", rows), city="Munich")
    assert frame.attrs["filled_hours"] == {"T_out": 3, "Q_glo": 2}
    assert frame["T_out"].max() < hourly["T_out"].max() + 1 and frame["Q_glo"].max() < hourly["Q_glo"].max() + 50
    T = hourly["T_out"].to_numpy()
    mid = frame["T_out"].to_numpy()[4001 * 4]  # interpolated between the neighbours of the gap
    assert min(T[3999], T[4003]) - 1e-6 <= mid <= max(T[3999], T[4003]) + 1e-6
    long = list(epw_lines)
    for h in range(100, 110):
        long[8 + h] = _set_field(long[8 + h], 6, 99.9)
    with pytest.raises(W.WeatherFileError, match=r"field 7 \(T_out\) is missing .* for 10 consecutive hours"):
        W.read_epw(_write(tmp_path, "long.epw", long), city="Munich")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a complete file is read without a warning
        W.read_epw(_write(tmp_path, "ok.epw", epw_lines), city="Munich")


def test_subhourly_epw_is_refused(tmp_path, epw_lines):
    rows = list(epw_lines)
    rows[7] = "DATA PERIODS,1,4,Data,Wednesday, 1/ 1,12/31"
    with pytest.raises(W.WeatherFileError, match="4 records per hour"):
        W.read_epw(_write(tmp_path, "sub.epw", rows), city="Munich")


def test_mos_time_column_must_be_seconds_of_the_year(tmp_path, hourly):
    """A .mos whose time column is in hours was extrapolated linearly (4e6 degC)."""
    lines = W.write_mos(hourly, tmp_path / "m.mos", city="Munich").read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("double")) + 1
    hours = [str(i) + ln[ln.index("\t"):] for i, ln in enumerate(lines[start:])]
    with pytest.raises(W.WeatherFileError, match=r"time column must be seconds of the year.*row 1 has 1\.0"):
        W.read_mos(_write(tmp_path, "hours.mos", lines[:start] + hours))


def test_writers_refuse_tables_their_readers_refuse(tmp_path, hourly):
    bad = hourly.copy()
    bad.loc[10, "T_out"] = np.nan
    for write in (W.write_mos, W.write_epw):
        with pytest.raises(W.WeatherFileError, match="column T_out .* nan at row 10"):
            write(bad, tmp_path / "x", city="Munich")
        with pytest.raises(W.WeatherFileError, match="8759 hourly rows"):
            write(hourly.iloc[:-1], tmp_path / "x", city="Munich")
    assert not list(tmp_path.iterdir())


# ---- weather frames ------------------------------------------------------------------------------

def test_weather_frame_with_nan_or_missing_column_is_refused(bldg_A):
    from vexcite.sim import simulate

    w = W.synthetic_weather("Munich", 0, 0)
    nan = w.copy()
    nan.iloc[100, 0] = np.nan
    with pytest.raises(ValueError, match=r"weather\['T_out'\] holds 1 value.* nan at row 100"):
        simulate([bldg_A], nan, 0.3, "2025-01-01", "2025-01-03")
    with pytest.raises(ValueError, match=r"weather\['Munich'\] lacks the columns \['Q_dif'\]"):
        simulate([bldg_A], {"Munich": w.drop(columns="Q_dif")}, 0.3, "2025-01-01", "2025-01-03")
    with pytest.raises(ValueError, match="start must lie on the 15-min grid"):
        simulate([bldg_A], w, 0.3, "2025-01-01 00:07", "2025-01-03")


# ---- buildings -----------------------------------------------------------------------------------

_A = dict(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich")


@pytest.mark.parametrize("field, value, error, message", [
    ("U_floor", -0.5, ValueError, r"U_floor must be a finite number > 0, got -0.5"),
    ("c_roof", -1.0, ValueError, r"c_roof must be a finite number > 0"),
    ("c_floor", 0.0, ValueError, r"c_floor must be a finite number > 0"),
    ("T_ground", float("nan"), ValueError, r"T_ground must be a finite number in \[-70, 70\], got nan"),
    ("design_temperature", 25.0, ValueError, r"design_temperature must be a finite number in \[-70, 22\)"),
    ("g_win", "0.7", TypeError, r"g_win must be a real number, got '0.7' \(str\)"),
    ("U_wall", "0.3", TypeError, r"U_wall must be a real number"),
    ("n_floors", 2.5, TypeError, r"n_floors must be an integer, got 2.5"),
    ("n_floors", True, TypeError, r"n_floors must be an integer"),
    ("Rsi_floor", 2.5, ValueError, r"U_floor=0.514 is too high"),
    ("U_int", 4.0, ValueError, r"U_int \(both sides\)=8.0 is too high"),
    ("air_change_rate", float("inf"), ValueError, r"air_change_rate must be a finite number >= 0"),
])
def test_building_checks_every_field(field, value, error, message):
    """Only the Table-1 fields were checked: negative U_floor or c_roof, NaN T_ground, a design
    temperature above the set point (negative nominal power) and strings were accepted."""
    from vexcite.buildings import Building

    with pytest.raises(error, match=message):
        Building(**{**_A, field: value})


def test_building_stores_numbers_as_floats():
    from vexcite.buildings import Building

    b = Building(**{**_A, "g_win": np.float32(0.6), "n_floors": 3.0, "A_ground": 100})
    assert type(b.g_win) is float and type(b.A_ground) is float and b.n_floors == 3 and type(b.n_floors) is int
    assert b.P_nom > 0


# ---- datasets ------------------------------------------------------------------------------------

def _table(lengths, *, gap_at=None):
    rows = []
    for k, n in enumerate(lengths):
        t = pd.date_range("2025-01-01", periods=n, freq="15min")
        if gap_at is not None:
            t = t.where(np.arange(n) < gap_at, t + pd.Timedelta("1h"))
        rng = np.random.default_rng(k)
        rows.append(pd.DataFrame({"id": f"S{k}", "winter": "A", "time": t, "T": 20 + rng.normal(size=n),
                                  "u": rng.uniform(size=n), "T_out": rng.normal(size=n), "Q_dir": 0.0,
                                  "Q_dif": 0.0}))
    return pd.concat(rows, ignore_index=True)


def test_window_dataset_refuses_series_that_windows_would_cross():
    """Series of different lengths (whose total divides evenly) or with time gaps were spliced into
    windows that cross from one building into the next."""
    from vexcite.datasets import DatasetError
    from vexcite.windows import WindowDataset

    WindowDataset(_table([300, 300]), "A")  # equal, gap-free: fine
    with pytest.raises(DatasetError, match=r"unequal length \(200 to 400 rows; series 'S1' has 400"):
        WindowDataset(_table([200, 400]), "A")
    with pytest.raises(DatasetError, match=r"series 'S0' is not on a gap-free 15-min grid: 4500 s from "
                                           r"2025-01-02 13:15:00"):
        WindowDataset(_table([300, 300], gap_at=150), "A")
    nan = _table([300, 300])
    nan.loc[310, "T_out"] = np.nan
    with pytest.raises(DatasetError, match=r"column 'T_out' holds 1 value\(s\) that are not finite, the first in series 'S1'"):
        WindowDataset(nan, "A")


# ---- checkpoints ---------------------------------------------------------------------------------

class _Payload:
    """Unpickling this runs code (it touches a marker file): what a hostile checkpoint would do."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        import pathlib

        return (pathlib.Path.touch, (pathlib.Path(self.marker),))


def test_training_checkpoints_are_read_weights_only(tmp_path):
    """A .ckpt placed in the artifact store ran arbitrary code when training resumed
    (``torch.load(weights_only=False)``); now nothing in it runs, it is set aside and training
    starts over; a truncated checkpoint is set aside the same way."""
    import torch

    from conftest import source_winters
    from vexcite.datasets import DatasetSettings, generate_source_data
    from vexcite.models import ModelSettings
    from vexcite.training import CheckpointWarning, TrainSettings, train
    from vexcite.windows import WindowDataset

    pop, wA, wB = source_winters(2, seed=4)
    data = generate_source_data(pop, wA, wB, schemes=["ramp"],
                                settings=DatasetSettings(start="2025-01-01", end="2025-01-05", warmup_days=1))["ramp"]
    tr, va = WindowDataset(data, "A", stride=40), WindowDataset(data, "B", stride=80)
    ms, ts = ModelSettings("mlp", hidden=8, layers=1), TrainSettings(batch_size=8, epochs=2, device="cpu")
    clean = train(ms, tr, va, ts, progress=False)
    marker, ck = tmp_path / "pwned", tmp_path / "mlp.ckpt"
    torch.save({"key": None, "epoch": 0, "elapsed": 0.0, "x": _Payload(marker)}, ck)
    with pytest.warns(CheckpointWarning, match="not a readable training checkpoint.*moved to mlp.ckpt.corrupt"):
        again = train(ms, tr, va, ts, checkpoint=ck, progress=False)
    assert not marker.exists()
    assert (tmp_path / "mlp.ckpt.corrupt").is_file() and ck.is_file()  # set aside; a fresh one written
    assert [r["val_loss"] for r in again.log] == [r["val_loss"] for r in clean.log]
    ck.write_bytes(ck.read_bytes()[:100])  # truncated
    with pytest.warns(CheckpointWarning):
        train(ms, tr, va, ts, checkpoint=ck, progress=False)


# ---- MPC -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def qp_problem():
    from vexcite.buildings import buildings_from_frame, target_population
    from vexcite.control import epoch_seconds
    from vexcite.mpc import horizon_band
    from vexcite.mpc.plant import PlantModel
    from vexcite.sim import Simulator

    targets = buildings_from_frame(target_population(3, seed=1))
    w = {c: W.synthetic_weather(c, 2, 0) for c in sorted({b.city for b in targets})}
    sim = Simulator(targets, w, "2025-01-01", "2025-01-03")
    sim.run(np.full(60, 0.3), 60)
    G, c = PlantModel(sim).affine(sim.x, sim.w[:, sim.k:sim.k + 48])
    lo, hi = horizon_band(epoch_seconds(sim.time), 48)
    return targets, w, G, c, lo, hi, np.full(3, 0.3)


def test_qp_mpc_row_with_non_finite_model_falls_back_alone(qp_problem):
    """One target's NaN prediction made the whole batch fall back (and counted once); a NaN u_prev
    gave a NaN plan."""
    from vexcite.mpc import QPMPC

    _, _, G, c, lo, hi, up = qp_problem
    ref, _ = QPMPC(3).solve(G, c, lo, hi, up)
    Gb = G.copy()
    Gb[1, 5, 2] = np.nan
    qp = QPMPC(3)
    plan, info = qp.solve(Gb, c, lo, hi, up)
    assert info["fallback"].tolist() == [False, True, False] and qp.n_fallback == 1
    np.testing.assert_array_equal(plan[1], np.full(48, 0.3))  # holds u_prev
    np.testing.assert_allclose(plan[[0, 2]], ref[[0, 2]], atol=1e-3)
    with pytest.raises(ValueError, match=r"u_prev must be finite.*nan at index \(2,\)"):
        QPMPC(3).solve(G, c, lo, hi, np.array([0.3, 0.3, np.nan]))
    with pytest.raises(ValueError, match=r"T_low must be finite"):
        QPMPC(3).solve(G, c, np.full(48, np.nan), hi, up)


def test_gradient_mpc_falls_back_on_nan_state_for_any_architecture():
    """The per-row fallback held for the MLP's written-out path only; an LSTM refused the batch."""
    import itertools

    import torch

    from vexcite.models import ModelSettings, build_model
    from vexcite.mpc import GradientMPC, GradientSettings

    norm = {"T": (20.0, 2.0), "T_out": (0.0, 5.0), "Q_dir": (50.0, 80.0), "Q_dif": (30.0, 40.0), "u": (0.3, 0.3)}
    torch.manual_seed(0)
    lb = np.concatenate([np.full((2, 96, 1), 20.0), np.zeros((2, 96, 3)), np.full((2, 96, 1), 0.3)], axis=2)
    lb[0, 5, 1] = np.nan
    archs = (ModelSettings("lstm", hidden=8, layers=1), ModelSettings("mlp", hidden=8, layers=1),
             ModelSettings("transformer", hidden=8, layers=1, heads=2))
    for s, path in itertools.product(archs, ("auto", "autograd")):  # the written-out paths and autograd
        mpc = GradientMPC(build_model(s, norm), settings=GradientSettings(iterations=2, gradient=path))
        plan, info = mpc.plan(lb, np.zeros((2, 48, 3)), np.full(48, 20.0), np.full(48, 23.0), np.array([0.3, 0.3]))
        assert info["fallback"].tolist() == [True, False] and np.isfinite(plan).all()


def test_gradient_mpc_refuses_nan_inputs_and_falls_back_on_nan_state():
    import torch

    from vexcite.models import ModelSettings, build_model
    from vexcite.mpc import GradientMPC, GradientSettings

    norm = {"T": (20.0, 2.0), "T_out": (0.0, 5.0), "Q_dir": (50.0, 80.0), "Q_dif": (30.0, 40.0), "u": (0.3, 0.3)}
    torch.manual_seed(0)
    model = build_model(ModelSettings("mlp", hidden=8, layers=1), norm)
    mpc = GradientMPC(model, settings=GradientSettings(iterations=3))
    rng = np.random.default_rng(0)
    lb = np.concatenate([20 + rng.normal(size=(2, 96, 1)), rng.normal(size=(2, 96, 1)),
                         np.zeros((2, 96, 2)), np.full((2, 96, 1), 0.3)], axis=2)
    fw = np.zeros((2, 48, 3))
    lo, hi = np.full(48, 20.0), np.full(48, 23.0)
    with pytest.raises(ValueError, match="u_prev must be finite"):
        mpc.plan(lb, fw, lo, hi, np.array([0.3, np.nan]))
    with pytest.raises(ValueError, match="T_up must be finite"):
        mpc.plan(lb, fw, lo, np.full(48, np.inf), np.array([0.3, 0.3]))
    bad = lb.copy()
    bad[1, -1, 0] = np.nan  # a failed sensor in one target's lookback
    plan, info = mpc.plan(bad, fw, lo, hi, np.array([0.3, 0.3]))
    assert info["fallback"].tolist() == [False, True] and np.isfinite(plan).all()
    assert ((plan >= 0) & (plan <= 1)).all()


class _BrokenController:
    """A user's MPC that returns NaN for one target at every step."""

    name = "broken"

    def __init__(self):
        from vexcite.mpc.controllers import ControllerKind

        self.kind = ControllerKind.MPC

    def warmup_steps(self, settings):
        return 0

    def step(self, c):
        from vexcite.mpc.controllers import MPCStep

        plan = np.full((c.sim.n, c.settings.horizon), 0.4)
        plan[0] = np.nan
        return MPCStep(plan, np.full_like(plan, 21.0), {})


def test_closed_loop_holds_the_previous_signal_where_a_plan_is_not_finite(qp_problem):
    """A controller's NaN plan was clipped to NaN and applied: every later temperature NaN."""
    from vexcite.mpc import LoopSettings, run_closed_loop

    targets, w, *_ = qp_problem
    s = LoopSettings(warmup_start="2024-12-30", start="2025-01-01", end="2025-01-01 03:00")
    r = run_closed_loop(targets, w, _BrokenController(), s)
    assert np.isfinite(r.T).all() and r.fallbacks == 12
    assert np.all(r.u[0] == r.u[0, 0]) and np.allclose(r.u[1:], 0.4)


# ---- sizes ---------------------------------------------------------------------------------------

def test_a_period_too_large_for_memory_is_refused_before_allocating(bldg_A):
    """400 buildings over 235 years (about 900 GiB of inputs) are refused with the size they would
    need, before any array is allocated (it used to start allocating)."""
    from vexcite.sim import Simulator

    w = W.synthetic_weather("Munich", 0, 0)
    with pytest.raises(MemoryError, match=r"the inputs of 400 building\(s\) over \d+ 15-min steps would need "
                                          r"\d+\.\d GiB, more than the"):
        Simulator([bldg_A] * 400, w, "2025-01-01", "2260-01-01")


def test_dataset_and_loop_writers_refuse_what_their_readers_refuse(tmp_path, qp_problem):
    from vexcite.datasets import DatasetError, load_dataset, save_dataset
    from vexcite.mpc import LoopSettings, PIBaseline, run_closed_loop
    from vexcite.mpc.results import load_loop, save_loop

    df = _table([300, 300])
    df.attrs["scheme"] = "ramp"
    save_dataset(df, tmp_path / "ok.parquet")
    assert len(load_dataset(tmp_path / "ok.parquet")) == 600
    bad = df.copy()
    bad.loc[7, "u"] = 1.5
    with pytest.raises(DatasetError, match=r"column 'u' holds 1 value\(s\) that are not finite or outside \[0, 1\]"):
        save_dataset(bad, tmp_path / "bad.parquet")
    targets, w, *_ = qp_problem
    r = run_closed_loop(targets, w, PIBaseline(), LoopSettings(warmup_start="2024-12-31", start="2025-01-01",
                                                               end="2025-01-01 02:00"))
    save_loop(r, tmp_path / "ok.npz")
    assert np.array_equal(load_loop(tmp_path / "ok.npz").T, r.T)
    r.T[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"result: T holds 1 value\(s\) that are not finite"):
        save_loop(r, tmp_path / "bad.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.npz", "ok.parquet"]


# ---- settings, control laws, artifact names ------------------------------------------------------

@pytest.mark.parametrize("what, kwargs, error, message", [
    ("LoopSettings", {"start": "2025-01-01 00:05"}, ValueError, "start must lie on the 15-min grid"),
    ("LoopSettings", {"warmup_start": "2025-01-05"}, ValueError, "warmup_start must not be after start"),
    ("LoopSettings", {"horizon": 0}, ValueError, "horizon must be an integer >= 1"),
    ("LoopSettings", {"lookback": 9.5}, TypeError, "lookback must be an integer"),
    ("DatasetSettings", {"prbs_combiner": "nand"}, ValueError, "prbs_combiner must be one of"),
    ("DatasetSettings", {"warmup_days": -1}, ValueError, "warmup_days must be an integer >= 0"),
    ("DatasetSettings", {"start": "2025-01-01 06:00"}, ValueError, "must be midnights"),
    ("PLaw", {"setpoint": 21.0, "k": "1"}, TypeError, r"k must be a real number, got '1'"),
    ("PILaw", {"kp": float("nan")}, ValueError, "kp must be a finite number >= 0"),
])
def test_settings_and_laws_check_their_fields(what, kwargs, error, message):
    """These were accepted (a period off the grid was floored silently; a string gain raised from
    inside numpy)."""
    from vexcite.control import PILaw, PLaw
    from vexcite.datasets import DatasetSettings
    from vexcite.mpc import LoopSettings

    cls = {"LoopSettings": LoopSettings, "DatasetSettings": DatasetSettings, "PLaw": PLaw, "PILaw": PILaw}[what]
    with pytest.raises(error, match=message):
        cls(**kwargs)


def test_artifact_names_and_folders_are_checked(tmp_path, monkeypatch):
    from vexcite.experiment.store import ARTIFACTS_ENV, artifact_dir, save_table

    monkeypatch.setenv(ARTIFACTS_ENV, str(tmp_path / "store"))
    with pytest.raises(ValueError, match=r"artifact name must be .* got '\.\./\.\./escape'"):
        save_table(pd.DataFrame({"a": [1]}), "../../escape", "smoke")
    assert not (tmp_path / "escape.csv").exists()
    save_table(pd.DataFrame({"a": [1]}), "ok_table", "smoke")
    assert (tmp_path / "store" / "smoke" / "ok_table.csv").is_file()
    (tmp_path / "file").write_text("x")
    monkeypatch.setenv(ARTIFACTS_ENV, str(tmp_path / "file"))
    with pytest.raises(NotADirectoryError, match=r"exists and is not a folder"):
        artifact_dir("smoke")
