"""The simulator against the reference FMU's figures (the book's Methods page, *The building
model*), physics identities and exact integration."""

import numpy as np
import pandas as pd
import pytest

from conftest import energy_balance

import vexcite.builda
from vexcite.buildings import Building, buildings_from_frame, source_population
from vexcite.control import PLaw, PILaw, draw_standard_schedules
from vexcite.sim import Simulator, discretize, simulate, state_space
from vexcite.sim.model import N_EXO

# the reference FMU (the book's Methods page, *The building model*): steady rise per unit u [K],
# step u 0 -> 0.5 at +15 min, +1 h, +24 h [K], t63 [h]
REF = {
    "A": dict(rise=36.93, step=(2.75, 3.26, 5.55), t63=132.25),
    "C": dict(rise=30.91, step=(3.33, 3.79, 6.25), t63=79.50),
}


@pytest.fixture(scope="module")
def step_runs(bldg_A, bldg_C, weather_AC):
    """(run with a step u 0 -> 0.5) minus (free-float run), both with real weather; 40 days."""
    start, end = pd.Timestamp("2025-01-01"), pd.Timestamp("2025-02-10")
    K = int((end - start) / pd.Timedelta("15min"))
    free = simulate([bldg_A, bldg_C], weather_AC, np.zeros(K), start, end)
    step = simulate([bldg_A, bldg_C], weather_AC, np.full(K, 0.5), start, end)
    return step.T - free.T


@pytest.mark.parametrize("i,name", [(0, "A"), (1, "C")])
def test_steady_rise_per_unit_u(i, name, bldg_A, bldg_C):
    ss = state_space([bldg_A, bldg_C])
    rise = -np.linalg.solve(ss.A[i], ss.B[i][:, N_EXO])[0]
    assert rise == pytest.approx(REF[name]["rise"], rel=0.01)


@pytest.mark.parametrize("i,name", [(0, "A"), (1, "C")])
def test_step_response_and_t63(i, name, step_runs, bldg_A, bldg_C):
    d = step_runs[i]
    for k, ref in zip((0, 3, 95), REF[name]["step"]):
        assert d[k] == pytest.approx(ref, rel=0.03)
    ss = state_space([bldg_A, bldg_C])
    final = 0.5 * -np.linalg.solve(ss.A[i], ss.B[i][:, N_EXO])[0]
    k63 = int(np.argmax(d >= 0.632 * final))
    assert (k63 + 1) * 0.25 == pytest.approx(REF[name]["t63"], rel=0.05)


def test_discretisation_matches_fine_explicit_integration(bldg_A, bldg_C):
    """Exact ZOH over 900 s vs classical RK4 at 5 s on the continuous model, inputs held."""
    ss = state_space([bldg_A, bldg_C])
    d = discretize(ss, 900.0)
    rng = np.random.default_rng(3)
    x = np.full((2, 11), 20.0)
    xr = x.copy()
    for _ in range(96):  # one day of random inputs
        w = np.concatenate([rng.normal(0, 5, (2, 3)), np.full((2, 1), 9.85),
                            rng.uniform(0, 800, (2, 4)), rng.uniform(0, 1, (2, 1))], axis=1)
        x = np.einsum("nij,nj->ni", d.Ad, x) + np.einsum("nij,nj->ni", d.Bd, w)
        f = lambda y: np.einsum("nij,nj->ni", ss.A, y) + np.einsum("nij,nj->ni", ss.B, w)
        h = 5.0
        for _ in range(180):
            k1 = f(xr); k2 = f(xr + h / 2 * k1); k3 = f(xr + h / 2 * k2); k4 = f(xr + h * k3)
            xr = xr + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x, xr, atol=1e-7)


def test_discretisation_is_exact_for_inputs_linear_over_the_step(bldg_A, bldg_C):
    """Mean + linear part (x+ = Ad x + Bd w + Bd1 s) over 900 s vs RK4 at 5 s with the inputs' ramps."""
    ss = state_space([bldg_A, bldg_C])
    d = discretize(ss, 900.0)
    rng = np.random.default_rng(4)
    x = np.full((2, 11), 20.0)
    xr = x.copy()
    for _ in range(48):
        w = np.concatenate([rng.normal(0, 5, (2, 3)), np.full((2, 1), 9.85),
                            rng.uniform(0, 800, (2, 4)), rng.uniform(0, 1, (2, 1))], axis=1)
        s = np.concatenate([rng.normal(0, 2, (2, 3)), np.zeros((2, 1)), rng.uniform(-300, 300, (2, 4)),
                            rng.uniform(-0.2, 0.2, (2, 1))], axis=1)
        x = (np.einsum("nij,nj->ni", d.Ad, x) + np.einsum("nij,nj->ni", d.Bd, w)
             + np.einsum("nij,nj->ni", d.Bd1, s))
        f = lambda y, t: (np.einsum("nij,nj->ni", ss.A, y)  # noqa: E731
                          + np.einsum("nij,nj->ni", ss.B, w + s * (2 * t / 900.0 - 1)))
        h = 5.0
        for i in range(180):
            t = i * h
            k1 = f(xr, t); k2 = f(xr + h / 2 * k1, t + h / 2); k3 = f(xr + h / 2 * k2, t + h / 2)
            k4 = f(xr + h * k3, t + h)
            xr = xr + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x, xr, atol=1e-7)
    np.testing.assert_allclose(discretize(ss, 900.0, integrals=True).Bd1, d.Bd1, atol=1e-12)


def test_weather_inputs_carry_their_linear_part(bldg_A, weather_AC):
    """The interval's straight line joins the neighbouring intervals' lines almost continuously."""
    sim = Simulator([bldg_A], weather_AC, "2025-01-01", "2025-01-08")
    w, s = sim.w_mean[0], sim.w_slope[0]
    assert sim.w.shape == (1, sim.n_steps, 2 * N_EXO)
    assert np.all(s[:, 3] == 0) and np.abs(s[:, 0]).max() > 0.01  # T_ground flat, T_out not
    end, start = w[:-1] + s[:-1], w[1:] - s[1:]  # value at the end of k and at the start of k + 1
    jump = np.abs(end - start)
    scale = np.abs(s[1:]).max(axis=0) + 1e-9
    assert np.all(np.median(jump, axis=0) <= 0.2 * scale)


def test_energy_balance_over_a_month(bldg_A, bldg_C, weather_AC):
    """Heat in (heater + transmitted solar) = stored + lost through all boundary links, to 1e-6."""
    sim = Simulator([bldg_A, bldg_C], weather_AC, "2025-01-01", "2025-02-01")
    u = np.random.default_rng(1).uniform(0, 1, (2, sim.n_steps))
    heat_in, stored, lost = energy_balance(sim, u)
    np.testing.assert_allclose(heat_in, stored + lost, rtol=1e-6)
    assert np.all(heat_in > 0) and np.all(lost > 0)


def test_substeps_compose_to_the_full_step(bldg_A, bldg_C, weather_AC):
    a = Simulator([bldg_A, bldg_C], weather_AC, "2025-01-01", "2025-01-03")
    b = Simulator([bldg_A, bldg_C], weather_AC, "2025-01-01", "2025-01-03")
    u = np.linspace(0, 1, a.n_steps)
    ra = a.run(u)
    it = iter(np.repeat(u, 10))
    rb = b.run(lambda T, t: np.full(2, next(it)))
    np.testing.assert_allclose(ra.T, rb.T, atol=1e-9)
    np.testing.assert_allclose(ra.u, rb.u, atol=1e-12)


def test_state_save_and_restore(bldg_A, weather_AC):
    sim = Simulator([bldg_A], weather_AC, "2025-01-01", "2025-01-05")
    sim.run(np.full(96, 0.3), 96)
    st = sim.get_state()
    t1 = sim.run(np.full(10, 0.8), 10).T
    sim.set_state(st)
    t2 = sim.run(np.full(10, 0.8), 10).T
    np.testing.assert_array_equal(t1, t2)
    with pytest.raises(ValueError, match="shape"):
        sim.set_state({"x": np.zeros((3, 11)), "k": 0})


def test_batching_equals_one_by_one(weather_AC):
    pop = source_population(6, seed=2).assign(city=["Munich", "Amsterdam"] * 3)
    bs = buildings_from_frame(pop)
    u = np.random.default_rng(0).uniform(0, 1, (6, 192))
    all_ = simulate(bs, weather_AC, u, "2025-01-10", "2025-01-12")
    for i, b in enumerate(bs):
        one = simulate([b], weather_AC, u[i], "2025-01-10", "2025-01-12")
        np.testing.assert_allclose(all_.T[i], one.T[0], atol=1e-10)


def test_solar_gains_warm_the_building_and_solar_models_agree(bldg_A, weather_AC):
    w_dark = {c: f.assign(Q_dir=0.0, Q_dif=0.0, Q_glo=0.0) for c, f in weather_AC.items()}
    for f, src in zip(w_dark.values(), weather_AC.values()):
        f.attrs = dict(src.attrs)
    K = 31 * 96
    sun = simulate([bldg_A], weather_AC, np.zeros(K), "2025-01-01", "2025-02-01", warmup="14D")
    dark = simulate([bldg_A], w_dark, np.zeros(K), "2025-01-01", "2025-02-01", warmup="14D")
    assert (sun.T - dark.T).mean() > 0.5
    ref = simulate([bldg_A], weather_AC, PILaw(20.0), "2025-01-01", "2025-02-01",
                   warmup="14D", solar_model="reference")
    pv = simulate([bldg_A], weather_AC, PILaw(20.0), "2025-01-01", "2025-02-01",
                  warmup="14D")
    assert np.sqrt(np.mean((ref.T - pv.T) ** 2)) < 0.02


def test_pi_reproduces_reference_mean_u_and_holds_set_point(bldg_A, bldg_C, weather_AC):
    """As in the reference FMU: PI tracking 20 degC in January needs a mean u of about 0.42 for A and C."""
    r = simulate([bldg_A, bldg_C], weather_AC, PILaw(20.0), "2025-01-01", "2025-02-01",
                 warmup="31D")
    assert np.all(np.abs(r.u.mean(axis=1) - 0.42) < 0.03)
    assert np.all(np.abs(r.T.mean(axis=1) - 20.0) < 0.01)
    K = 31 * 96
    c = simulate([bldg_A, bldg_C], weather_AC, np.full(K, 0.5), "2025-01-01", "2025-02-01",
                 warmup="31D", warmup_control=0.5)
    np.testing.assert_allclose(c.T.mean(axis=1), [22.6, 22.3], atol=0.6)


def test_p_controller_tracks_schedule_with_offset(bldg_A, weather_AC):
    sch = draw_standard_schedules(1, np.random.default_rng(4))
    r = simulate([bldg_A], weather_AC, PLaw(sch), "2025-01-01", "2025-01-15", warmup="14D")
    hour = r.index.hour
    day = (hour >= 7) & (hour < 21)
    # proportional control without integral: below the set point by roughly the load / gain
    off = sch.day_setpoint[0] - r.T[0, day]
    assert 0.0 < off.mean() < 1.0


def test_bad_control_input(bldg_A, weather_AC):
    with pytest.raises(ValueError, match="shape"):
        simulate([bldg_A], weather_AC, np.zeros(5), "2025-01-01", "2025-01-02")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        simulate([bldg_A], weather_AC, np.full(96, 1.5), "2025-01-01", "2025-01-02")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        simulate([bldg_A], weather_AC, np.full(96, np.nan), "2025-01-01", "2025-01-02")
    with pytest.raises(ValueError, match="cities"):
        simulate([bldg_A], {"London": weather_AC["Amsterdam"]}, np.zeros(96), "2025-01-01", "2025-01-02")
    sim = Simulator([bldg_A], weather_AC, "2025-01-01", "2025-01-01 01:00")
    sim.run(np.zeros(4))
    with pytest.raises(ValueError, match="period ends"):
        sim.step(0.0)
    with pytest.raises(ValueError, match="substeps"):
        Simulator([bldg_A], weather_AC, "2025-01-01", "2025-01-02", substeps=0)


REFERENCE_BUILDINGS = [Building(0.2, 290, 0.18, 100, "Bratislava", id="Bratislava"),
                       Building(0.21, 136, 0.19, 70, "Amsterdam", id="Amsterdam")]


@pytest.mark.skipif(vexcite.builda.builda_folder() is None,
                    reason="VEXCITE_BUILDA is not set: no BuilDa folder with the reference FMU")
@pytest.mark.parametrize("control", ["u=0.5", "PI at 90 s"])
def test_the_reference_fmu_is_matched_to_millikelvin(control):
    """Dec-Feb from 20 degC, the BuilDa typical years: u = 0.5 held, and a PI controller acting
    every 90 s on both (the FMU stepped at 90 s): RMSE <= 0.005 K (holding the weather at its
    interval means alone gives 0.010-0.015 K)."""
    from vexcite.sim.fmu import BUILDA, FMUBuilding
    from vexcite.weather import read_mos

    files = vexcite.builda.builda_weather_files([b.city for b in REFERENCE_BUILDINGS])
    weather = {c: read_mos(p, city=c) for c, p in files.items()}
    period = ("2024-12-01", "2025-03-01")
    ctrl = (lambda: 0.5) if control == "u=0.5" else (lambda: PILaw(20.0))
    ref = Simulator(REFERENCE_BUILDINGS, weather, *period).run(ctrl())
    with FMUBuilding(vexcite.builda.builda_fmu(), REFERENCE_BUILDINGS, files, *period, mapping=BUILDA) as f:
        got = f.run(ctrl())
    rmse = np.sqrt(np.mean((got.T - ref.T) ** 2, axis=1))
    assert np.all(rmse <= 0.005), rmse
    assert np.ptp(ref.T) > 2
    if control != "u=0.5":
        assert np.abs(got.u - ref.u).mean() < 1e-3 and 0.1 < ref.u.mean() < 0.9


def test_the_closed_loop_plant_uses_the_simulators_solar_model():
    """The built-in plant of every closed loop simulates like the source data and like the model beside
    an FMU plant: the simulator's default solar position (the reference FMU's formulas)."""
    import inspect

    from vexcite.sim.plant import BuiltInPlant

    default = inspect.signature(Simulator).parameters["solar_model"].default
    assert default == "reference" and BuiltInPlant().solar_model == default
    with pytest.raises(ValueError, match="solar_model must be 'reference' or 'pvlib', got 'spa'"):
        BuiltInPlant(solar_model="spa")
