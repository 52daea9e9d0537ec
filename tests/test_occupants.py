"""Occupants in the built-in model: internal gains and window airing (the reference FMU's physics,
checked against the FMU itself in test_builda.py), occupancy frames and their checks."""

import numpy as np
import pandas as pd
import pytest

from vexcite.control import PILaw
from vexcite.occupants import PROFILE_STEPS_PER_YEAR, check_occupancy_frame, empty_household, profile_index
from vexcite.sim import Simulator
from vexcite.sim.fmu_mapping import write_year_closed_profile
from vexcite.sim.occupancy import window_coefficient

PERIOD = ("2025-01-01", "2025-01-08")


def household(gain=0.0, window_hours=(), year=2025):
    """An occupancy frame: a constant gain [W], windows open in the given hours of every day."""
    df = empty_household(year)
    df["Q_int"] = float(gain)
    df.loc[df.index.hour.isin(list(window_hours)), "window"] = 1.0
    return df


def test_an_empty_household_is_the_paper_setting(bldg_A, bldg_C, weather_AC):
    u = np.full((2, 7 * 96), 0.3)
    plain = Simulator([bldg_A, bldg_C], weather_AC, *PERIOD).run(u)
    empty = Simulator([bldg_A, bldg_C], weather_AC, *PERIOD, occupants=empty_household()).run(u)
    np.testing.assert_array_equal(plain.T, empty.T)
    law_plain = Simulator([bldg_A], weather_AC, *PERIOD).run(PILaw(n=1), 96)
    law_empty = Simulator([bldg_A], weather_AC, *PERIOD, occupants=empty_household()).run(PILaw(n=1), 96)
    np.testing.assert_array_equal(law_plain.T, law_empty.T)


def test_gains_enter_linearly_and_warm_the_house(bldg_A, weather_AC):
    """Superposition: the warming by a gain doubles with the gain. Once steady, a watt of gains warms
    the air a little less than a watt of heating: the radiative part that lands on the windows
    (5 % of the 60 % for building A) leaves through them without passing the air."""
    u = np.full((1, 7 * 96), 0.2)
    run = {g: Simulator([bldg_A], weather_AC, *PERIOD, occupants=household(g)).run(u).T for g in (0.0, 400.0, 800.0)}
    d1, d2 = run[400.0] - run[0.0], run[800.0] - run[0.0]
    np.testing.assert_allclose(d2, 2 * d1, rtol=1e-9, atol=1e-9)
    assert np.all(d1[:, 4:] > 0)
    ss = Simulator([bldg_A], weather_AC, *PERIOD).model
    steady_gain = -np.linalg.solve(ss.A[0], ss.B_gain[0])[0]  # [K/W]
    steady_heat = -np.linalg.solve(ss.A[0], ss.B[0][:, -1])[0] / ss.P_nom[0]  # [K/W]
    assert 0.9 * steady_heat < steady_gain < steady_heat


def test_open_windows_cool_the_air_fast(bldg_A, weather_AC):
    """An open window at 20 K indoor-outdoor difference: about 20 air changes per hour (VDI 2078 as
    the reference has it), so the air falls by several kelvin within the step and recovers after."""
    occ = household(0.0, window_hours=(8,))
    u = np.full((1, 96), 0.4)
    shut = Simulator([bldg_A], weather_AC, *PERIOD).run(u, 96).T[0]
    aired = Simulator([bldg_A], weather_AC, *PERIOD, occupants=occ).run(u, 96).T[0]
    k8 = 8 * 4  # the steps of 08:00-09:00 end at rows 32..35
    assert np.all(aired[:k8] == shut[:k8])
    assert np.all(shut[k8:k8 + 4] - aired[k8:k8 + 4] > 3.0)
    assert 0 < shut[-1] - aired[-1] < shut[k8] - aired[k8]  # the mass cooled a little; the air recovers
    # the flow: the reference FMU's dV = 37280.74 m3/h x sqrt(dT / T_out[K]) for building A (read off the FMU)
    k = window_coefficient([bldg_A])[0]
    assert k / (1.05 * 1005 / 3600) == pytest.approx(37280.744, rel=1e-6)


def test_a_step_holds_the_profiles_at_its_start(bldg_A, weather_AC):
    """As the reference FMU at its communication points: a window open 08:05-08:15 is not seen by a
    15-min step from 08:00, but a PI law's 90 s sub-steps see it."""
    occ = empty_household()
    occ.loc[(occ.index.hour == 8) & (occ.index.minute == 5), "window"] = 1.0
    occ.loc[(occ.index.hour == 8) & (occ.index.minute == 10), "window"] = 1.0
    u = np.full((1, 96), 0.4)
    np.testing.assert_array_equal(Simulator([bldg_A], weather_AC, *PERIOD, occupants=occ).run(u, 96).T,
                                  Simulator([bldg_A], weather_AC, *PERIOD).run(u, 96).T)
    law = Simulator([bldg_A], weather_AC, *PERIOD, occupants=occ).run(PILaw(n=1), 96).T[0]
    plain = Simulator([bldg_A], weather_AC, *PERIOD).run(PILaw(n=1), 96).T[0]
    assert plain[32] - law[32] > 1.0


def test_bad_occupancy_frames_are_named(bldg_A, weather_AC):
    good = empty_household()
    with pytest.raises(TypeError, match="occupancy frame"):
        check_occupancy_frame(np.zeros(PROFILE_STEPS_PER_YEAR))
    with pytest.raises(ValueError, match="lacks the columns"):
        check_occupancy_frame(good.drop(columns="window"))
    with pytest.raises(ValueError, match="one year of 5-min rows"):
        check_occupancy_frame(good.iloc[:-1])
    for col, value in (("Q_int", np.nan), ("Q_int", -5.0), ("Q_int", 1e6), ("window", 1.5)):
        bad = good.copy()
        bad.iloc[7, bad.columns.get_loc(col)] = value
        with pytest.raises(ValueError, match=rf"\['{col}'\].*row 7"):
            check_occupancy_frame(bad)
    shifted = good.copy()
    shifted.index = shifted.index + pd.Timedelta("5min")
    with pytest.raises(ValueError, match="indexed by the 5-min interval starts"):
        check_occupancy_frame(shifted)
    with pytest.raises(ValueError, match="one per building"):
        Simulator([bldg_A], weather_AC, *PERIOD, occupants=[good, good])
    with pytest.raises(ValueError, match=r"occupants\['Q_int'\]"):
        bad = good.copy()
        bad["Q_int"] = np.nan
        Simulator([bldg_A], weather_AC, *PERIOD, occupants=bad)
    assert len(profile_index()) == PROFILE_STEPS_PER_YEAR


def test_a_profile_table_gets_its_year_closed(tmp_path):
    """BuilDa's tables end one 5-min row before the year's end; the FMU repeats a table with its own
    span, so the driver's copy ends with the first row's value at minute 525,600."""
    src = tmp_path / "gains.txt"
    t = np.arange(0, 525600, 5)
    src.write_text("#1 minute gains\ndouble heatGain(%d,2)\n" % len(t)
                   + "\n".join(f"{a}\t{100 + (a // 5) % 7}" for a in t) + "\n")
    out = write_year_closed_profile(src, "heatGain", tmp_path / "closed.txt", time_unit_s=60.0)
    rows = np.loadtxt(out, skiprows=2)
    assert rows.shape == (len(t) + 1, 2) and rows[-1, 0] == 525600 and rows[-1, 1] == rows[0, 1]
    np.testing.assert_array_equal(rows[:-1, 1], 100 + (t // 5) % 7)
    late = tmp_path / "late.txt"
    late.write_text("#1\ndouble heatGain(2,2)\n5\t1\n600000\t1\n")
    with pytest.raises(ValueError, match="must start at time 0"):
        write_year_closed_profile(late, "heatGain", tmp_path / "x.txt", time_unit_s=60.0)


def test_generated_households_follow_their_figures():
    from vexcite.occupants import HOUSEHOLD_TYPES, generate_household, hourly_means, household_type, profile_statistics

    for kind in HOUSEHOLD_TYPES:
        t = household_type(kind)
        g = generate_household(kind, seed=3)
        check_occupancy_frame(g)
        hm = hourly_means(g)
        # the day's shape and level as the type's (single hours of one drawn year vary by up to ~16 %)
        for day in ("workday", "weekend"):
            fig = np.asarray(getattr(t, f"{day}_W"))
            assert np.corrcoef(hm[day], fig)[0, 1] > 0.95
            assert hm[day].mean() == pytest.approx(fig.mean(), rel=0.1)
        st = profile_statistics(g)
        assert st["openings_per_day"] == pytest.approx(t.openings_per_day, rel=0.2)
        assert 12 < st["opening_minutes"] < 23 and set(np.unique(g.window)) == {0.0, 1.0}
        assert st["weekend_W"] > st["workday_W"] and st["evening_to_night"] > 2
        away = pd.Timestamp(g.attrs["away"])
        assert pd.Timestamp("2025-03-01") <= away <= pd.Timestamp("2025-10-18")
        held = g.loc[away:away + pd.Timedelta(days=14) - pd.Timedelta("5min")]
        assert len(held) == 14 * 288
        assert np.all(held.Q_int == t.base_W) and np.all(held.window == 0)
    a, b = generate_household("couple_at_work", 1), generate_household("couple_at_work", 1)
    pd.testing.assert_frame_equal(a, b)  # deterministic
    assert not generate_household("couple_at_work", 2).Q_int.equals(a.Q_int)
    with pytest.raises(ValueError, match="kind must be a household type, one of"):
        generate_household("bachelor")
    with pytest.raises(ValueError, match="seed"):
        generate_household("couple_at_work", seed=-1)


def test_a_closed_loop_in_an_inhabited_house(bldg_A, bldg_C, weather_AC):
    """The households act on the plant only: PI heats less when a family's gains help, and airing
    costs comfort; the oracle MPC, not told of them, still runs."""
    from vexcite.mpc.loop import LoopSettings, OracleMPC, PIBaseline, run_closed_loop
    from vexcite.occupants import generate_household

    s = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-03")
    fam = generate_household("family_two_children", seed=0)
    empty = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), s)
    lived = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), s, occupants=fam)
    assert np.all(lived.u.mean(axis=1) < empty.u.mean(axis=1))
    oracle = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), s, occupants=[fam, fam], copies=1)
    assert np.all(np.isfinite(oracle.T)) and oracle.fallbacks == 0
    twice = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), s, occupants=fam, copies=2)
    np.testing.assert_array_equal(twice.T[:2], lived.T)  # every copy of a target: the same household
    np.testing.assert_array_equal(twice.T[2:], lived.T)
    with pytest.raises(ValueError, match="one per target"):
        run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), s, occupants=[fam])


def test_an_oracle_told_of_the_gains_plans_with_them(bldg_A, bldg_C, weather_AC):
    """With perfect information (the gains of its horizon) the oracle heats less and keeps comfort
    better than the oracle not told of them."""
    from vexcite.evaluation import costs
    from vexcite.mpc.loop import LoopSettings, OracleMPC, run_closed_loop
    from vexcite.occupants import generate_household

    s = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-04")
    occ = household(1500.0)  # a large steady gain, windows closed: the told oracle's model is exact
    told = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(knows_occupants=True), s, occupants=occ)
    blind = run_closed_loop([bldg_A, bldg_C], weather_AC, OracleMPC(), s, occupants=occ)
    c_told, c_blind = (costs(r.T, r.u2, r.T_low, r.T_up).total.to_numpy() for r in (told, blind))
    assert np.all(c_told < c_blind)
    fam = run_closed_loop([bldg_A], weather_AC, OracleMPC(knows_occupants=True), s,
                          occupants=generate_household("family_two_children", 0))
    assert np.all(np.isfinite(fam.T))
    with pytest.raises(ValueError, match=r"knows_occupants=True.*no occupants"):
        run_closed_loop([bldg_A], weather_AC, OracleMPC(knows_occupants=True), s)


def test_a_short_profile_table_is_left_to_repeat(tmp_path):
    """A day's table (not a year one row short) is copied as it is: it repeats with its own span."""
    day = tmp_path / "day.txt"
    day.write_text("#1\ndouble heatGain(3,2)\n0\t100\n720\t300\n1435\t100\n")
    rows = np.loadtxt(write_year_closed_profile(day, "heatGain", tmp_path / "out.txt", time_unit_s=60.0), skiprows=2)
    np.testing.assert_array_equal(rows, [[0, 100], [720, 300], [1435, 100]])


def test_opening_intervals_are_those_a_window_opens_in():
    """Chapter 12's table of what the controllers do when a window opens counts the 15-min interval in
    which a window goes from closed to open, not the intervals it stays open in."""
    from vexcite.experiment.stages.inhabited import opening_intervals

    index = pd.date_range("2025-01-01", "2025-01-03", freq="15min", inclusive="left")
    occ = household(window_hours=(8,))  # open 08:00-09:00 on each day
    occ.loc["2025-01-01 12:20":"2025-01-01 12:24", "window"] = 0.5  # a 5-min opening within 12:15-12:30
    opens = opening_intervals([occ, empty_household()], index)
    assert opens.shape == (2, len(index)) and not opens[1].any()
    starts = {str(t) for t in index[opens[0]]}
    assert starts == {"2025-01-01 08:00:00", "2025-01-01 12:15:00", "2025-01-02 08:00:00"}


def test_airing_intervals_are_those_with_a_window_open():
    """Chapter 12 leaves the airing's discomfort out on the intervals with a window open at some time."""
    from vexcite.experiment.stages.inhabited import airing_intervals, gaps_to_oracle

    index = pd.date_range("2025-01-01", "2025-01-03", freq="15min", inclusive="left")
    occ = household(window_hours=(8,))
    occ.loc["2025-01-01 09:05":"2025-01-01 09:09", "window"] = 0.5  # one 5-min row of the next hour
    mask = airing_intervals([occ, empty_household()], index)
    assert mask.shape == (2, len(index)) and not mask[1].any()
    expected = (index.hour == 8) | ((index >= "2025-01-01 09:00") & (index < "2025-01-01 09:15"))
    np.testing.assert_array_equal(mask[0], expected)
    with pytest.raises(ValueError, match="column must be"):
        gaps_to_oracle(pd.DataFrame(), "discomfort")
