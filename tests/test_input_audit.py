"""Regression tests of the second bad-input audit (issue 16): one per silent wrong result or
deep exception it found; each failed before the fix. (The first audit's are in
``test_input_checks.py``.)"""

import numpy as np
import pandas as pd
import pytest

from vexcite import weather as W
from vexcite.buildings import Building


@pytest.fixture(scope="module")
def munich():
    return W.synthetic_weather("Munich", 0, 0)


@pytest.fixture(scope="module")
def house():
    return Building(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich", id="A")


# ---- signals and laws ----------------------------------------------------------------------------

def test_signal_generators_refuse_ranges_that_never_advance():
    """``ramp(hold=(0, 0), transition=(0, 0))`` and ``random_walk(reset=(0, 0))`` never returned."""
    from vexcite.excitation import prbs, ramp, random_walk

    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"hold\[0\] must be an integer >= 1, got 0"):
        ramp(10, rng, hold=(0, 0), transition=(0, 0))
    with pytest.raises(ValueError, match=r"reset\[0\] must be an integer >= 1, got 0"):
        random_walk(10, rng, reset=(0, 0))
    with pytest.raises(ValueError, match="hold must satisfy min <= max"):
        ramp(10, rng, hold=(5, 1))
    with pytest.raises(ValueError, match="dt must be a finite number > 0, got nan"):
        prbs(10, rng, dt=float("nan"))


def test_a_control_law_cannot_reach_the_simulator_state(house, munich):
    """The law got a writable view of the state: changing it in place changed the physics."""
    from vexcite.sim import simulate

    def meddling(T, t):
        T -= 1.0
        return np.full(T.shape, 0.3)

    a = simulate([house], munich, meddling, "2025-01-06", "2025-01-07")
    b = simulate([house], munich, lambda T, t: np.full(T.shape, 0.3), "2025-01-06", "2025-01-07")
    np.testing.assert_array_equal(a.T, b.T)


def test_comfort_band_refuses_timestamps_and_non_finite_times():
    """A DatetimeIndex was read as seconds (it is ns): the band was wrong at half the instants."""
    from vexcite.control import comfort_band_seconds, epoch_seconds

    idx = pd.date_range("2025-01-06", periods=8, freq="3h")
    with pytest.raises(TypeError, match="convert timestamps with vexcite.control.epoch_seconds"):
        comfort_band_seconds(idx)
    with pytest.raises(ValueError, match="t must be finite"):
        comfort_band_seconds(np.nan)
    lo, hi = comfort_band_seconds(epoch_seconds(idx))
    assert lo[3] == 17.0 and hi[3] == 24.0  # Monday 09:00
    with pytest.raises(ValueError, match="time must be a timestamp"):
        epoch_seconds(1.5)


def test_schedules_refuse_negative_setbacks():
    from vexcite.control import StandardSchedule

    with pytest.raises(ValueError, match=r"setback must be finite and in \[0, 30\]"):
        StandardSchedule(np.array([20.0]), np.array([-5.0]))


# ---- weather frames and files --------------------------------------------------------------------

def test_weather_frame_rows_must_be_in_calendar_order(house, munich):
    """A reversed frame ran 6 January on 31 December's weather."""
    from vexcite.sim import simulate

    with pytest.raises(ValueError, match="must be indexed by the 15-min interval starts of one non-leap year"):
        simulate([house], munich.iloc[::-1], 0.5, "2025-01-06", "2025-01-06 02:00")


def test_weather_frame_location_is_checked(house, munich):
    """A NaN latitude gave NaN temperatures with no error."""
    from vexcite.sim import simulate

    w = munich.copy()
    w.attrs = dict(munich.attrs, lat=float("nan"))
    with pytest.raises(ValueError, match=r"weather.attrs\['lat'\] must be a finite number in \[-90, 90\]"):
        simulate([house], w, 0.5, "2025-01-06", "2025-01-06 02:00")
    with pytest.raises(ValueError, match=r"lat must be a finite number in \[-90, 90\], got 200"):
        W.weather_from_hourly(W.synthetic_hourly("Munich", 0, 0), lat=200, lon=10, utc_offset=1)


def test_location_names_cannot_mislabel_a_file(tmp_path):
    """``write_mos(..., name="Foo,Bar")`` read back with lat = 108660; a Munich file named Berlin
    read back as Berlin with Berlin's coordinates."""
    h = W.synthetic_hourly("Munich", 0, 0)
    with pytest.raises(W.WeatherFileError, match="without commas"):
        W.write_mos(h, tmp_path / "a.mos", city="Munich", name="Foo,Bar")
    with pytest.raises(W.WeatherFileError, match="another city"):
        W.write_mos(h, tmp_path / "b.mos", city="Munich", name="Berlin")
    lines = W.write_mos(h, tmp_path / "c.mos", city="Munich").read_text().splitlines()
    lines[1] = lines[1].replace("Munich", "Berlin", 1)
    (tmp_path / "d.mos").write_text("\n".join(lines))
    with pytest.raises(W.WeatherFileError, match="LOCATION names Berlin but gives lat 48"):
        W.read_mos(tmp_path / "d.mos")


def test_slice_weather_refuses_times_off_the_grid(munich):
    """Rows labelled 00:07 held the 00:00 interval."""
    with pytest.raises(ValueError, match="start must lie on the 15-min grid"):
        W.slice_weather(munich, "2025-01-01 00:07", "2025-01-01 01:00")


# ---- buildings and populations -------------------------------------------------------------------

def test_population_round_trip_keeps_custom_buildings():
    """U_win and design_temperature were dropped: P_nom 10406 W came back as 8416 W."""
    from vexcite.buildings import buildings_from_frame, population_frame

    b = Building(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich", U_win=2.0, design_temperature=-20)
    back = buildings_from_frame(population_frame([b]))[0]
    assert back.U_win == 2.0 and back.design_temperature == -20.0 and back.P_nom == pytest.approx(b.P_nom)
    default = Building(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich")
    again = buildings_from_frame(population_frame([default]))[0]
    assert again.U_win is None and again.design_temperature is None  # defaults stay defaults
    tall = default.replace(n_floors=3)
    with pytest.raises(ValueError, match="P_nom .* the table lacks fields of the building"):
        buildings_from_frame(population_frame([tall]))


# ---- MPC and closed loop -------------------------------------------------------------------------

def test_controllers_without_weights_plan_with_the_loops(munich):
    """``LoopSettings.weights`` was ignored: ``OracleMPC()`` planned with the default weights."""
    from vexcite.buildings import target_population
    from vexcite.mpc import LoopSettings, OracleMPC, Weights, run_closed_loop

    w = {c: W.synthetic_weather(c, 0, 0) for c in ("Munich", "Amsterdam", "Bratislava")}
    kw = dict(warmup_start="2025-01-05", start="2025-01-06 06:00", end="2025-01-06 09:00")
    comfort = Weights(1000.0, 1.0, 10.0)
    a = run_closed_loop(target_population(2), w, OracleMPC(), LoopSettings(**kw, weights=comfort))
    b = run_closed_loop(target_population(2), w, OracleMPC(comfort), LoopSettings(**kw))
    c = run_closed_loop(target_population(2), w, OracleMPC(), LoopSettings(**kw))
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.allclose(a.u, c.u)


def test_neural_mpc_takes_the_predictors_horizon(munich):
    """NeuralMPC always planned 48 steps: a model of horizon 4 failed deep inside the optimiser."""
    from vexcite.buildings import target_population
    from vexcite.models import FEATURES, ModelSettings, build_model
    from vexcite.mpc import GradientSettings, LoopSettings, NeuralMPC, run_closed_loop

    m = build_model(ModelSettings("mlp", 8, lookback=8, horizon=4), {f: (0.0, 1.0) for f in FEATURES})
    ctrl = NeuralMPC(m, settings=GradientSettings(iterations=3))
    s = LoopSettings(warmup_start="2025-01-05", start="2025-01-06", end="2025-01-06 01:00", horizon=4, lookback=8)
    r = run_closed_loop(target_population(2), {c: W.synthetic_weather(c, 0, 0) for c in ("Munich", "Amsterdam",
                                                                                      "Bratislava")}, ctrl, s)
    assert r.predictions.shape == (2, 4, 4) and np.isfinite(r.T).all()
    with pytest.raises(ValueError, match="the loop's horizon 48 and lookback 96 must be the predictor's"):
        NeuralMPC(m).warmup_steps(LoopSettings())


def test_settings_store_the_integers_they_check():
    """``seed=1.0`` passed the check and failed later inside numpy."""
    from vexcite.datasets import DatasetSettings
    from vexcite.mpc import LoopSettings

    d = DatasetSettings(seed=1.0, substeps=10.0, start=pd.Timestamp("2025-01-01"))
    assert type(d.seed) is int and type(d.substeps) is int and isinstance(d.start, str)
    assert type(LoopSettings(horizon=4.0).horizon) is int


def test_predictor_refuses_inputs_of_different_batch_sizes():
    """One u was broadcast over a batch of three."""
    import torch

    from vexcite.models import FEATURES, ModelSettings, build_model

    m = build_model(ModelSettings("mlp", 8, lookback=4, horizon=2), {f: (0.0, 1.0) for f in FEATURES})
    with pytest.raises(ValueError, match="same batch size"):
        m(torch.zeros(3, 4, 5), torch.zeros(3, 2, 3), torch.zeros(1, 2))


def test_load_model_blames_a_bad_device_not_the_file(tmp_path):
    from vexcite.models import FEATURES, ModelSettings, build_model, load_model, save_model

    p = save_model(build_model(ModelSettings("mlp", 8), {f: (0.0, 1.0) for f in FEATURES}), tmp_path / "m.pt")
    with pytest.raises(ValueError, match="map_location must be a torch device"):
        load_model(p, map_location="gpu")


# ---- evaluation and keys -------------------------------------------------------------------------

def test_bootstrap_refuses_unpaired_costs():
    """The estimate used 4 model costs and the interval 3."""
    from vexcite.evaluation import bootstrap_ci, relative_improvement

    with pytest.raises(ValueError, match="same targets as bench"):
        bootstrap_ci(np.array([10.0, 12, 9]), np.array([8.0, 11, 9.5, 1000]))
    with pytest.raises(ValueError, match=r"level must be a finite number in \(0, 1\)"):
        bootstrap_ci(np.array([10.0, 12, 9]), np.array([8.0, 11, 9.5]), level=95)
    with pytest.raises(ValueError, match="cost_benchmark must be a finite number > 0"):
        relative_improvement(0.0, 1.0)


def test_prediction_errors_refuse_windows_before_the_run():
    """A lookback before the start wrapped to the end of the run."""
    from vexcite.evaluation import prediction_errors

    rng = np.random.default_rng(0)
    hist = {k: rng.normal(size=(2, 40)) for k in ("T", "u", "T_out", "Q_dir", "Q_dif")}
    pf = lambda lb, fw, u: np.zeros((len(lb), fw.shape[1]))  # noqa: E731
    with pytest.raises(ValueError, match="k_from must be an integer >= 8, got 2"):
        prediction_errors(pf, hist, 2, 30, lookback=8, horizon=4)
    with pytest.raises(ValueError, match=r"step must be an integer in \[1, 4\], got 5"):
        prediction_errors(pf, hist, 10, 30, lookback=8, horizon=4, step=5)


def test_artifact_keys_refuse_values_whose_text_is_a_summary():
    """Two arrays of 5000 values that differ in the middle got the same key."""
    from vexcite.experiment.store import artifact_key

    with pytest.raises(TypeError, match="cannot key a ndarray by its text"):
        artifact_key(np.arange(5000.0))
    with pytest.raises(TypeError, match="cannot key a set"):
        artifact_key({"alpha", "beta"})
    assert artifact_key({"a": 1, "b": [1, 2]}) == artifact_key({"b": [1, 2], "a": 1})


def test_a_building_on_another_citys_weather_is_warned(house):
    """A Munich building ran on Berlin's weather without a word."""
    from vexcite.sim import simulate

    with pytest.warns(UserWarning, match=r"weather of another city .*\('Munich', 'Berlin'\)"):
        simulate([house], W.synthetic_weather("Berlin", 0, 0), 0.3, "2025-01-06", "2025-01-06 02:00")


def test_p_law_refuses_a_set_point_per_building_of_another_length(house, munich):
    from vexcite.control import PLaw
    from vexcite.sim import simulate

    with pytest.raises(ValueError, match=r"the set point has shape \(3,\), the buildings' temperatures \(1,\)"):
        simulate([house], munich, PLaw([20.0, 21.0, 22.0]), "2025-01-06", "2025-01-06 02:00")
