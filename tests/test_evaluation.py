"""Bootstrap intervals of the verdicts: over targets, and over targets and seeds together."""

import numpy as np
import pytest

from vexcite.evaluation import bootstrap_ci, bootstrap_ci_seeds


def test_seed_bootstrap_reduces_to_the_target_bootstrap_for_one_seed():
    rng = np.random.default_rng(3)
    bench = rng.uniform(500, 900, 32)
    model = bench * rng.uniform(0.8, 1.0, 32)
    assert bootstrap_ci_seeds(bench, model[:, None]) == pytest.approx(bootstrap_ci(bench, model))
    est, lo, hi = bootstrap_ci_seeds(bench, model)
    assert lo < est < hi and est == pytest.approx((bench.mean() - model.mean()) / bench.mean())


def test_disagreeing_seeds_widen_the_interval():
    rng = np.random.default_rng(4)
    bench = rng.uniform(500, 900, 32)
    per_target = bench * 0.9
    agree = np.repeat(per_target[:, None], 5, axis=1)
    offsets = np.array([-200.0, -100.0, 0.0, 100.0, 200.0])  # seeds far apart, same mean
    disagree = per_target[:, None] + offsets[None, :]
    e1, lo1, hi1 = bootstrap_ci_seeds(bench, agree)
    e2, lo2, hi2 = bootstrap_ci_seeds(bench, disagree)
    assert e1 == pytest.approx(e2)
    assert (hi2 - lo2) > 3 * (hi1 - lo1)


@pytest.mark.parametrize("model", [np.ones(3), np.ones((4, 2, 1)), np.array([1.0, np.nan, 1.0, 1.0])])
def test_bad_shapes_and_values_are_refused(model):
    with pytest.raises(ValueError, match="model must be finite costs"):
        bootstrap_ci_seeds(np.ones(4), model)


def test_boptest_kpis_of_a_closed_loop(bldg_A, bldg_C, weather_AC):
    """KPIs in physical units from a real PI loop: the energy is P_nom x u integrated over the floor
    area, the discomfort integral in K h, peak power the largest 15-min mean."""
    from vexcite.kpis import KPI_COLUMNS, kpi_rows, kpis
    from vexcite.mpc.loop import LoopSettings, PIBaseline, run_closed_loop, split_copies

    settings = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-04")
    res = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), settings, progress=False)
    k = kpis(res, [bldg_A, bldg_C])
    assert list(k.columns) == list(KPI_COLUMNS) and list(k.index) == res.ids
    for i, b in enumerate((bldg_A, bldg_C)):
        area = b.n_floors * b.A_floor
        assert k.ener_kWh_m2.iloc[i] == pytest.approx(b.P_nom * res.u[i].sum() * 0.25 / 1000 / area)
        assert k.peak_kW.iloc[i] == pytest.approx(b.P_nom * res.u[i].max() / 1000)
        dev = np.maximum(0, np.maximum(res.T_low - res.T[i], res.T[i] - res.T_up))
        assert k.tdis_Kh.iloc[i] == pytest.approx(dev.sum() / 4)
    assert 20 < k.ener_kWh_m2.mean() * 365 / 3 < 400  # a plausible yearly figure for January heating
    assert k.time_rat.iloc[0] == pytest.approx(res.seconds.mean() / 2 / 900)
    rows = kpi_rows(res, [bldg_A, bldg_C], labels={"method": "PI"})
    assert rows[0]["method"] == "PI" and rows[1]["target"] == res.ids[1]
    twice = run_closed_loop([bldg_A, bldg_C], weather_AC, PIBaseline(), settings, copies=2)
    rows2 = kpi_rows(twice, [bldg_A, bldg_C] * 2)  # ids repeat over the copies: rows by position
    assert len(rows2) == 4 and all(isinstance(r["tdis_Kh"], float) for r in rows2)
    assert rows2[2]["ener_kWh_m2"] == pytest.approx(rows[0]["ener_kWh_m2"])
    part = split_copies(twice, 2)[0]
    assert kpis(part, [bldg_A, bldg_C]).time_rat.iloc[0] == pytest.approx(twice.seconds.mean() / 4 / 900)
    with pytest.raises(ValueError, match="the run's 2 buildings"):
        kpis(res, [bldg_A])


def test_a_comparison_states_the_median_the_worst_target_and_the_wins():
    """Two controllers on 5 targets where one target fails: the mean is pulled by it, the median is not,
    the worst target is named, and the wins count targets (seed means)."""
    from vexcite.evaluation import compare

    bench = np.array([100.0, 100.0, 100.0, 100.0, 100.0])
    model = np.array([90.0, 95.0, 92.0, 98.0, 300.0])  # T4's closed loop fails
    c = compare(bench, model, ids=["T0", "T1", "T2", "T3", "T4"])
    assert c.improvement == pytest.approx((500 - 675) / 500)
    assert c.median == pytest.approx(0.05) and c.worst_target == "T4" and c.worst == pytest.approx(-2.0)
    assert (c.wins, c.targets, c.seeds) == (4, 5, 1) and c.low <= c.improvement <= c.high
    seeds = np.stack([model, model - 2.0], axis=1)
    cs = compare(bench, seeds)
    assert cs.seeds == 2 and cs.worst_target == 4 and cs.median == pytest.approx(0.06)
    assert "cheaper on 4 of 5 targets (2 seeds)" in cs.text("MLP", "PI")
    with pytest.raises(ValueError, match="ids must name the 5 targets"):
        compare(bench, model, ids=["T0"])
    with pytest.raises(ValueError, match="bench must be a cost > 0"):
        compare(np.zeros(5), model)
