"""The fused evaluation of the P and PI laws in the simulator's sub-step loop
(:mod:`vexcite.sim.fused`): the same trajectories, to the bit, as the laws called as functions, with
and without occupants, and the same errors for what it does not take."""

import numpy as np
import pytest

from vexcite.buildings import Building
from vexcite.control import PILaw, PLaw, StandardSchedule, draw_standard_schedules
from vexcite.occupants import empty_household
from vexcite.sim import Simulator
from vexcite.sim.fused import PIKernel, PKernel, fused_law

PERIOD = ("2025-01-06 12:00", "2025-01-09")  # weekdays: day, evening and night set points
#: u = 1 over one 90 s sub-step heats the air of c and d by 2.7-2.9 K: under a P law of gain 1 /K
#: their loop is chaotic between the clip's bounds (see test_the_p_loop_of_a_strong_heater_is_chaotic)
BUILDINGS = [Building(0.1, 30, 0.2, 60, "Munich", id="a"), Building(0.7, 165, 0.15, 100, "Amsterdam", id="b"),
             Building(1.0, 300, 0.15, 120, "Munich", id="c"), Building(1.3, 300, 0.15, 80, "Amsterdam", id="d"),
             Building(0.4, 80, 0.18, 70, "Munich", id="e"), Building(0.25, 150, 0.16, 100, "Munich", id="f")]
N = len(BUILDINGS)


def households():
    """Every building's household: its own gain, and a window open for a few minutes each morning and evening."""
    out = []
    for i in range(N):
        df = empty_household(2025)
        df["Q_int"] = 80.0 + 40.0 * i
        h, m = df.index.hour, df.index.minute
        df.loc[((h == 7 + i % 3) | (h == 19)) & (m < 5 * (1 + i % 3)), "window"] = 1.0
        out.append(df)
    return out


@pytest.fixture(scope="module")
def sims(weather_AC):
    """Simulators of the buildings without and with occupants (reset to their start before each use)."""
    return {False: Simulator(BUILDINGS, weather_AC, *PERIOD), True: Simulator(BUILDINGS, weather_AC, *PERIOD,
                                                                              occupants=households())}


def fresh(sim):
    sim.set_state({"x": np.full((N, 11), 20.0), "k": 0})
    return sim


def schedule():
    return draw_standard_schedules(N, np.random.default_rng(5))


LAWS = {
    "P schedule": lambda: PLaw(schedule()),
    "P fixed": lambda: PLaw(21.0, k=0.7),
    "P per building": lambda: PLaw(np.linspace(19.0, 23.0, N), k=2.0),
    "PI comfort band": lambda: PILaw(),
    "PI schedule": lambda: PILaw(schedule(), n=N),
    "PI per building": lambda: PILaw(np.linspace(19.0, 22.0, N), kp=0.8, ki=0.002),
}


def called(law):
    """The law behind a plain function: the simulator cannot tell it from any other controller."""
    return lambda T, t: law(T, t)


def run_both(sim, make_law):
    """The law fused and called, each from the simulator's start: [(result, law), (result, law)]."""
    out = []
    for wrap in (lambda law: law, called):
        law = make_law()
        out.append((fresh(sim).run(wrap(law)), law))
    return out


def test_the_p_loop_of_a_strong_heater_is_chaotic(sims):
    """Why the fused laws keep the simulator's own matrix products: 1e-13 K at the start grows to
    kelvins within two days where the heater's step over a sub-step exceeds twice the gain's inverse."""
    sim = sims[False]
    assert np.all(sim.disc_sub.Bd[2:4, 0, -1] > 2.0)  # K per sub-step at u = 1, buildings c and d
    base = fresh(sim).run(PLaw(21.0))
    sim.set_state({"x": np.full((N, 11), 20.0 + 1e-13), "k": 0})
    nudged = sim.run(PLaw(21.0))
    assert np.abs(nudged.T - base.T)[2:4].max() > 0.1


@pytest.mark.parametrize("name", sorted(LAWS))
@pytest.mark.parametrize("with_occupants", [False, True])
def test_the_fused_laws_give_the_called_laws_trajectories_to_the_bit(sims, name, with_occupants):
    (fused, law_f), (plain, law_p) = run_both(sims[with_occupants], LAWS[name])
    assert fused_law(law_f, N) is not None
    for field in ("T", "u", "u2", "x_end"):
        np.testing.assert_array_equal(getattr(fused, field), getattr(plain, field), err_msg=field)
    if isinstance(law_f, PILaw):
        np.testing.assert_array_equal(law_f.integral, law_p.integral)
    assert 0.0 < fused.u.mean() < 1.0  # the laws acted
    if with_occupants:
        assert sims[True].occupancy.window[:, :sims[True].n_steps].max() == 1.0  # windows opened


def test_a_pi_laws_integral_passes_between_the_paths(weather_AC):
    """Stepped fused, then called, then fused again: the integral carries over as with the law alone."""
    sims = [Simulator(BUILDINGS, weather_AC, *PERIOD) for _ in range(2)]
    laws = [PILaw(), PILaw()]
    for k in range(60):
        a = sims[0].step_controller(laws[0] if k < 20 or k >= 40 else called(laws[0]))
        b = sims[1].step_controller(called(laws[1]))
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(laws[0].integral, laws[1].integral)
    # state save and restore of the law and the simulator: the same continuation
    state, law_state = sims[0].get_state(), laws[0].get_state()
    first = sims[0].run(laws[0], 10)
    sims[0].set_state(state)
    laws[0].set_state(law_state)
    np.testing.assert_array_equal(sims[0].run(laws[0], 10).T, first.T)


def test_what_gets_a_kernel():
    sch = schedule()
    assert isinstance(fused_law(PLaw(sch), N), PKernel)
    assert isinstance(fused_law(PLaw(20.0), N), PKernel)
    assert isinstance(fused_law(PILaw(), N), PIKernel)
    assert isinstance(fused_law(PILaw(np.full(N, 20.0)), N), PIKernel)

    class Offset(PLaw):  # a subclass with its own law: called
        def __call__(self, T, t):
            return np.clip(super().__call__(T, t) + 0.1, 0.0, 1.0)

    class Named(PILaw):  # a subclass that keeps the law: fused
        pass

    assert fused_law(Offset(sch), N) is None
    per_building_gain = PLaw(sch)
    per_building_gain.k = np.full(N, 0.8)
    assert fused_law(per_building_gain, N) is None
    assert isinstance(fused_law(Named(), N), PIKernel)
    for other in (PLaw(lambda t: np.full(N, 20.0)), PILaw(sch.setpoint), called(PLaw(sch)), PLaw(sch.rows(slice(0, 2))),
                  PLaw(np.full(N + 1, 20.0)), PILaw(np.full(2, 20.0)), "P", None):
        assert fused_law(other, N) is None


def test_the_laws_not_taken_raise_their_own_errors(sims):
    sim = fresh(sims[False])
    with pytest.raises(ValueError, match=r"the set point has shape \(2,\), the buildings' temperatures \(6,\)"):
        sim.step_controller(PLaw(np.array([20.0, 21.0])))
    with pytest.raises(ValueError, match=r"the set point has shape \(3,\)"):
        sim.step_controller(PILaw(StandardSchedule(np.full(3, 21.0), np.zeros(3))))
    with pytest.raises(ValueError, match=r"returned u of shape \(2,\)"):
        sim.step_controller(lambda T, t: np.zeros(2))
    with pytest.raises(ValueError, match=r"outside \[0, 1\]: 1.5 for building 0 at sub-step 0 of step 0"):
        sim.step_controller(lambda T, t: np.full(N, 1.5))
    with pytest.raises(ValueError, match=r"outside \[0, 1\]: nan"):
        sim.step_controller(lambda T, t: np.full(N, np.nan))
    assert sim.k == 0  # a failed step advances nothing
    sim.run(PLaw(21.0), sim.n_steps)
    with pytest.raises(ValueError, match="period ends"):
        sim.step_controller(PLaw(21.0))


def test_a_pi_integral_of_another_size_restarts_from_zero_as_the_law_does(sims):
    runs = []
    for wrap in (lambda law: law, called):
        law = PILaw()
        law.integral = np.ones(N + 2)
        runs.append((fresh(sims[False]).run(wrap(law), 8), law))
    np.testing.assert_array_equal(runs[0][0].u, runs[1][0].u)
    np.testing.assert_array_equal(runs[0][1].integral, runs[1][1].integral)
    assert runs[0][1].integral.shape == (N,)


def test_the_fused_law_reads_the_laws_current_gain(sims):
    """A law's public settings changed between steps take effect, as when it is called."""
    out = []
    for wrap in (lambda law: law, called):
        sim, law = fresh(sims[False]), PLaw(schedule())
        T = [sim.step_controller(wrap(law))[0] for _ in range(4)]
        law.k = 0.5
        T += [sim.step_controller(wrap(law))[0] for _ in range(4)]
        out.append(np.array(T))
    np.testing.assert_array_equal(out[0], out[1])


def test_a_signal_of_minus_zero_keeps_its_sign_as_the_laws_clip_does(sims):
    """A PI law without gains signals clip(-0.0) = -0.0 above its set point: the fused path too, bit for bit."""
    (fused, _), (plain, _) = run_both(sims[False], lambda: PILaw(21.0, kp=0.0, ki=0.0))
    np.testing.assert_array_equal(np.signbit(fused.u), np.signbit(plain.u))


def test_a_laws_set_point_is_read_only():
    """Checked once when the law is built (so the fused path and the called law cannot part)."""
    for law in (PLaw(21.0), PILaw()):
        with pytest.raises(AttributeError):
            law.setpoint = 30.0
