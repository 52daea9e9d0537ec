"""Imperfect information for the controllers: forecast errors that grow with lead time, a noisy
thermometer; checked against the simulator's own input chain and in real closed loops."""

import dataclasses

import numpy as np
import pytest

from vexcite.forecasts import (FORECAST_LEVELS, LEVELS, Forecast, Information, error_sd, perturb_inputs,
                               perturb_weather)
from vexcite.mpc.loop import LinearMPC, LoopSettings, OracleMPC, PIBaseline, run_closed_loop
from vexcite.sim import Simulator

S = LoopSettings(warmup_start="2024-12-18", start="2025-01-01", end="2025-01-03")


def test_errors_grow_with_lead_time_as_documented():
    f = Forecast(Information("medium", seed=2), n_targets=50, copies=2)
    paths = np.stack([f.errors(k, 96)[0] for k in range(200)])  # (steps, rows, lead)
    rel = np.stack([f.errors(k, 96)[1] for k in range(200)])
    np.testing.assert_array_equal(paths[:, :50], paths[:, 50:])  # every copy of a target: the same forecast
    sd = paths[:, :50].std(axis=(0, 1))
    for lead in (1, 4, 48, 96):
        assert sd[lead - 1] == pytest.approx(error_sd(LEVELS["medium"][0], lead), rel=0.08)
    assert rel[:, :50, 95].std() == pytest.approx(0.3, rel=0.08)
    assert sd[0] < sd[3] < sd[47] < sd[95] and abs(paths.mean()) < 0.05
    np.testing.assert_array_equal(f.errors(17, 48)[0], Forecast(Information("medium", seed=2), 50, 2).errors(17, 48)[0])
    assert error_sd(1.5, 4) == pytest.approx(0.45, abs=0.02) and error_sd(1.5, 48) == pytest.approx(1.3, abs=0.05)


def test_the_inputs_forecast_is_the_simulators_chain_on_the_forecast_weather(bldg_A, bldg_C, weather_AC):
    """A constant error of +2 K and -30 % irradiance, mapped onto the model's inputs, matches the
    simulator's own inputs from a weather year with that error applied: exactly for the temperatures
    and the roof, within 5 % for the facades' daily gains and the wall's solar part (the Perez sky model
    is not linear)."""
    sim = Simulator([bldg_A, bldg_C], weather_AC, "2025-01-10", "2025-01-11")
    shifted = {}
    for c, w in weather_AC.items():
        w2 = w.copy()
        w2["T_out"] += 2.0
        w2[["Q_dir", "Q_dif", "Q_glo"]] *= 0.7
        shifted[c] = w2
    sim2 = Simulator([bldg_A, bldg_C], shifted, "2025-01-10", "2025-01-11")
    H = sim.n_steps
    got = perturb_inputs(sim.w, np.full((2, H), 2.0), np.full((2, H), -0.3))
    exact = [0, 2, 3, 8, 10, 11]  # T_out, T_eq_roof, T_ground: means and linear parts
    np.testing.assert_allclose(got[:, :, exact], sim2.w[:, :, exact], rtol=1e-9, atol=1e-9)
    # T_eq_wall [K]: within 5 % of its solar part (T_eq_wall - T_out), which the Perez model makes not linear
    solar_part = np.abs(sim2.w[:, :, 1] - sim2.w[:, :, 0]).max()
    assert np.abs(got[:, :, [1, 9]] - sim2.w[:, :, [1, 9]]).max() < 0.05 * solar_part
    gains = list(range(4, 8)) + list(range(12, 16))
    np.testing.assert_allclose(got[:, :, 4:8].sum(axis=1), sim2.w[:, :, 4:8].sum(axis=1), rtol=0.05)
    assert np.abs(got[:, :, gains] - sim2.w[:, :, gains]).max() < 0.08 * np.abs(sim2.w[:, :, 4:8]).max()
    fw = np.stack([sim.weather["T_out"], sim.weather["Q_dir"], sim.weather["Q_dif"]], axis=2)
    fw2 = perturb_weather(fw, np.full((2, H), 2.0), np.full((2, H), -0.3))
    np.testing.assert_allclose(fw2[:, :, 0], sim2.weather["T_out"])
    np.testing.assert_allclose(fw2[:, :, 1], sim2.weather["Q_dir"], atol=1e-9)


def test_closed_loops_with_imperfect_information(bldg_A, bldg_C, weather_AC):
    perfect = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), S)
    medium = LoopSettings(**{**S.to_dict(), "weights": S.weights, "information": Information("high", seed=1)})
    ce = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), medium)
    cost = lambda r: (np.maximum(0, r.T_low - r.T) ** 2).sum() + (r.u2).sum()  # noqa: E731
    assert cost(ce) > cost(perfect)  # the certainty-equivalent oracle pays for the forecast errors
    assert ce.extra["information"]["forecast"] == "high" and "information" not in perfect.extra
    noisy = LoopSettings(**{**S.to_dict(), "weights": S.weights, "information": Information(sensor_noise_K=0.3)})
    pi, pi_noisy = (run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), x) for x in (S, noisy))
    assert not np.allclose(pi.u, pi_noisy.u) and np.abs(pi.T - pi_noisy.T).max() < 1.5
    again = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), noisy)
    np.testing.assert_array_equal(again.u, pi_noisy.u)  # seeded: reruns are the same
    lin = run_closed_loop([bldg_A, bldg_C], weather_AC, LinearMPC(), noisy)
    assert np.all(np.isfinite(lin.T))
    # the data-driven MPCs get the forecast weather: the linear MPC plans differently under a poor forecast
    poor = LoopSettings(**{**S.to_dict(), "weights": S.weights, "information": Information("high", seed=1)})
    lin_perfect, lin_poor = (run_closed_loop([bldg_A, bldg_C], weather_AC, LinearMPC(), x) for x in (S, poor))
    assert np.abs(lin_perfect.u - lin_poor.u).max() > 0.01


def test_bad_information_is_named():
    with pytest.raises(ValueError, match="forecast must be one of"):
        Information("perfect")
    with pytest.raises(ValueError, match="sensor_noise_K"):
        Information(sensor_noise_K=-0.1)
    with pytest.raises(TypeError, match="information must be an Information"):
        LoopSettings(information="high")
    with pytest.raises(ValueError, match="seed"):
        Information(seed=-1)
    assert FORECAST_LEVELS[0] == "none" and Information().perfect


def test_scenarios_of_several_levels_in_one_batch(bldg_A, bldg_C, weather_AC):
    """Information per target: each row as in a loop of its own level (PI: exactly; the oracle's joint
    QP to its tolerance)."""
    high, noisy = Information("high", 0.2, seed=3), Information("medium", 0.1, seed=3)
    mixed = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), S, information=[high, noisy])
    for i, info in enumerate((high, noisy)):
        alone = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), dataclasses.replace(S, information=info))
        np.testing.assert_array_equal(mixed.T[i], alone.T[i])
    assert mixed.extra["information"][0]["forecast"] == "high"
    mo = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), S, information=[Information(seed=3), high])
    ao = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), dataclasses.replace(S, information=high))
    np.testing.assert_allclose(mo.T[1], ao.T[1], atol=0.02)
    with pytest.raises(ValueError, match="one per target"):
        run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), S, information=[high])
    with pytest.raises(ValueError, match="share one seed"):
        run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), S, information=[high, Information(seed=4)])


def test_scenarios_as_copies_start_from_the_same_december(bldg_A, bldg_C, weather_AC):
    """Copies of the targets with their own information per row: each copy as a loop of its own,
    the random parts drawn per target; nested splits keep the whole batch's row count."""
    from vexcite.mpc.results import split_copies

    high = Information("high", 0.2, seed=3)
    infos = [Information(seed=3)] * 2 + [high] * 2
    both = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), S, copies=2, information=infos)
    perfect = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), S)
    alone = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), dataclasses.replace(S, information=high))
    np.testing.assert_array_equal(both.T[:2], perfect.T)
    np.testing.assert_array_equal(both.T[2:], alone.T)
    first, second = split_copies(both, 2)
    assert "information" not in first.extra and second.extra["information"]["forecast"] == "high"
    inner = split_copies(second, 2)[1]
    assert inner.extra["batch_rows"] == 4 and len(inner.ids) == 1
