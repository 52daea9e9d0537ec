"""The cascade: a fast inner loop under an MPC's 15-min plan (vexcite.mpc.cascade)."""

import numpy as np
import pytest

from vexcite.mpc import CascadeMPC, InnerLoop, InnerReference, LoopSettings, OracleMPC, PIBaseline, run_closed_loop
from vexcite.occupants import empty_household

SETTINGS = LoopSettings(warmup_start="2024-12-30", start="2025-01-01", end="2025-01-02")


def aired(hours=(8,)):
    """An empty house whose windows are open in the given hours of every day."""
    df = empty_household(2025)
    df.loc[df.index.hour.isin(list(hours)), "window"] = 1.0
    return df


class Recorded:
    """The inner law, its calls recorded (time, temperature, heating signal)."""

    def __init__(self, law):
        self.law, self.calls = law, []

    def follow(self, *args):
        self.law.follow(*args)

    def __call__(self, T, t):
        u = self.law(T, t)
        self.calls.append((float(t), np.array(T, float), np.array(u, float), self.law.u_plan.copy()))
        return u


@pytest.mark.parametrize("reference", [InnerReference.BAND_FLOOR, InnerReference.PLAN_BELOW, InnerReference.PLAN])
def test_the_inner_loop_answers_an_open_window_within_a_few_substeps(bldg_A, weather_AC, reference):
    """A window opened at 08:00: the plain oracle holds its plan for the step, the cascade adds heat
    within three sub-steps (4.5 min) of the room falling 0.2 K below its reference, and ends the
    interval warmer."""
    plain = run_closed_loop([bldg_A], weather_AC, OracleMPC(), SETTINGS, occupants=aired())
    cascade = CascadeMPC(OracleMPC(), InnerLoop(reference))
    cascade.inner_law = Recorded(cascade.inner_law)
    fast = run_closed_loop([bldg_A], weather_AC, cascade, SETTINGS, occupants=aired())
    t_open = plain.index.get_loc(plain.index[plain.index.hour == 8][0])
    assert fast.T[0, t_open] > plain.T[0, t_open] + 0.1  # the first aired interval ends warmer
    assert fast.u[0, t_open] > plain.u[0, t_open] + 0.05  # with more heat over it
    calls = [c for c in cascade.inner_law.calls if 8 * 3600 <= c[0] % 86400 < 8 * 3600 + 900]
    assert len(calls) == SETTINGS.substeps
    T_first = calls[0][1][0]
    cold = [i for i, c in enumerate(calls) if c[1][0] < T_first - 0.2]
    assert cold, "the open window should cool the room by 0.2 K within the step"
    answer = [i for i, c in enumerate(calls) if c[2][0] > c[3][0] + 0.05]  # heat above the plan's first value
    assert answer and answer[0] <= cold[0] + 2


def test_an_inner_loop_with_nothing_to_correct_is_the_plain_mpc(bldg_A, bldg_C, weather_AC):
    """A band floor 2 K below the band is never reached in an empty house: the cascade's loop is the
    plain oracle's (the sub-steps' integration of a held signal equals the step's to rounding)."""
    plain = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), SETTINGS)
    idle = run_closed_loop([bldg_A, bldg_C], weather_AC,
                           CascadeMPC(OracleMPC(), InnerLoop(InnerReference.BAND_FLOOR, margin=-2.0)), SETTINGS)
    np.testing.assert_allclose(idle.T, plain.T, atol=1e-8)
    np.testing.assert_allclose(idle.u, plain.u, atol=1e-8)
    assert idle.controller == "oracle MPC + inner loop (band_floor)"


def test_a_deadband_leaves_the_plan_alone_where_it_is_right(bldg_A, bldg_C, weather_AC):
    """Tracking the plan's straight line two-sided corrects the room's own curve over every step; with a
    deadband wider than that curve's gap the cascade is the plain oracle again in an empty house, and
    still answers an open window."""
    plain = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), SETTINGS)
    tracking = run_closed_loop([bldg_A, bldg_C], weather_AC, CascadeMPC(OracleMPC(), InnerLoop()), SETTINGS)
    banded = run_closed_loop([bldg_A, bldg_C], weather_AC, CascadeMPC(OracleMPC(), InnerLoop(deadband=0.5)), SETTINGS)
    assert np.abs(tracking.u - plain.u).max() > 1e-4
    np.testing.assert_allclose(banded.u, plain.u, atol=1e-8)
    aired_plain = run_closed_loop([bldg_A], weather_AC, OracleMPC(), SETTINGS, occupants=aired())
    aired_banded = run_closed_loop([bldg_A], weather_AC, CascadeMPC(OracleMPC(), InnerLoop(deadband=0.5)), SETTINGS,
                                   occupants=aired())
    t_open = aired_plain.index.get_loc(aired_plain.index[aired_plain.index.hour == 8][0])
    assert aired_banded.u[0, t_open] > aired_plain.u[0, t_open] + 0.05


def test_bad_inner_loops_are_named():
    with pytest.raises(TypeError, match="reference must be an InnerReference"):
        InnerLoop("plan")
    with pytest.raises(ValueError, match="kp"):
        InnerLoop(kp=0.0)
    with pytest.raises(ValueError, match="margin is a setting of the BAND_FLOOR"):
        InnerLoop(InnerReference.PLAN, margin=0.5)
    with pytest.raises(ValueError, match="deadband"):
        InnerLoop(deadband=-0.1)
    with pytest.raises(TypeError, match="mpc must be an MPC controller"):
        CascadeMPC(PIBaseline())
    with pytest.raises(TypeError, match="inner must be an InnerLoop"):
        CascadeMPC(OracleMPC(), inner={"kp": 0.5})
