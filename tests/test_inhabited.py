"""Chapter 12's stage: the controllers in inhabited houses, with and without an inner loop under the plan
(vexcite.experiment.stages.inhabited)."""

import dataclasses

import numpy as np
import pytest

from vexcite import experiment as ex
from vexcite.experiment.levers import (BEST_CONFIGURATION, PAPER_FAITHFUL, inner_loop_words, with_inner_loop,
                                       with_observer)
from vexcite.experiment.profiles import InhabitedPlan, ReferencePlan
from vexcite.experiment.stages import inhabited as ih
from vexcite.mpc.cascade import InnerLoop, InnerReference

INNER = InnerLoop(InnerReference.PLAN, kp=1.0)


@pytest.fixture(scope="module")
def costs(tmp_path_factory):
    """Smoke's targets for two days, the empty house and a family at the medium forecast, the two
    levers with and without an inner loop."""
    mp = pytest.MonkeyPatch()
    mp.setenv("VEXCITE_ARTIFACTS", str(tmp_path_factory.mktemp("inhabited")))
    p = dataclasses.replace(ex.get_profile("smoke"), inhabited=InhabitedPlan(
        households=("family_two_children",), levels=("medium",), end="2025-01-03", inner=(INNER,), observers=(0.2,),
        added_to=(PAPER_FAITHFUL, BEST_CONFIGURATION)))
    yield p, ih.inhabited_costs(p, progress=False)
    mp.undo()


def test_every_lever_runs_with_and_without_the_inner_loop(costs):
    p, c = costs
    names = [lv.name for lv in ih.inhabited_levers(p)]
    assert names == [PAPER_FAITHFUL, BEST_CONFIGURATION, *(f"{n}, {inner_loop_words(INNER)}"
                                                          for n in (PAPER_FAITHFUL, BEST_CONFIGURATION)),
                     *(f"{n}, disturbance observer (gain 0.2)" for n in (PAPER_FAITHFUL, BEST_CONFIGURATION))]
    assert [(a, b.name) for a, b in ih.added_levers(p)] == list(zip(names[:2] * 2, names[2:]))
    assert set(names) | {ih.ORACLE_SAME, ih.oracle_label(INNER), ih.ORACLE_PERFECT} <= set(c.controller)
    assert set(c[c.oracle].controller) == {ih.ORACLE_SAME, ih.oracle_label(INNER), ih.ORACLE_PERFECT}
    assert len(c) == len(c.groupby(["controller", "seed", "occupancy", "forecast", "target"]))
    plain = c[c.controller == BEST_CONFIGURATION].set_index(["occupancy", "target"]).total
    cascade = c[c.controller == names[3]].set_index(["occupancy", "target"]).total.loc[plain.index]
    assert not np.allclose(plain, cascade)  # the inner loop acts between the plan's steps
    observed = c[c.controller == names[5]].set_index(["occupancy", "target"]).total.loc[plain.index]
    assert not np.allclose(plain, observed)  # the observer moves the plan


def test_each_controller_is_measured_against_the_oracle_with_its_inner_loop(costs):
    p, c = costs
    refs = ih.oracle_references(p)
    assert refs == {f"{n}, {inner_loop_words(INNER)}": ih.oracle_label(INNER) for n in (PAPER_FAITHFUL, BEST_CONFIGURATION)}
    gaps = ih.gaps_to_oracle(c, references=refs).set_index(["occupancy", "controller"])
    assert np.allclose(gaps.xs(ih.ORACLE_SAME, level="controller")["above CE oracle [%]"], 0.0)
    for occ in ("empty", "family_two_children"):  # a cascade's gap: against the oracle with its inner loop
        for name, oracle in refs.items():
            ratio = gaps.loc[(occ, name), "total"] / gaps.loc[(occ, oracle), "total"]
            assert gaps.loc[(occ, name), "above CE oracle [%]"] == pytest.approx(100 * (ratio - 1), abs=1e-6)
    assert np.isfinite(gaps["above CE oracle [%]"]).all()
    assert (gaps["95 % CI low"] <= gaps["above CE oracle [%]"] + 1e-9).all()


def test_what_the_controllers_do_when_a_window_opens(costs):
    """The airing table: one row per (household, controller) at the households' forecast level, heating
    signals in [0, 1], discomfort no more than the controller's whole cost."""
    p, c = costs
    a = ih.airing_response(p, progress=False)
    occupied = c[(c.occupancy != ih.EMPTY) & (c.forecast == p.inhabited.occupied_level)]
    assert set(zip(a.occupancy, a.controller)) == set(zip(occupied.occupancy, occupied.controller))
    assert (a.openings > 0).all()
    for col in ("heating, opening step", "heating, next step"):
        assert a[col].between(0, 1).all()
    assert a["share of the total [%]"].between(0, 100).all()
    # the inner loop heats more than the plan alone in the steps a window opens (it answers the cold)
    g = a.set_index("controller")
    assert g.loc[f"{BEST_CONFIGURATION}, {inner_loop_words(INNER)}", "heating, opening step"] > \
        g.loc[BEST_CONFIGURATION, "heating, opening step"]


def test_the_winner_of_each_scenario_is_a_controller_one_could_deploy(costs):
    _, c = costs
    for metric in ih.WINNER_METRICS:
        w = ih.winners(c, metric)
        assert len(w) == 2 and set(w.metric) == {metric}
        assert not set(w.winner) & set(c[c.oracle].controller)
        assert (w.value <= w.runner_up_value).all() and (w.saving_pct >= 0).all()
        assert ((0 <= w.wins) & (w.wins <= w.targets)).all()
    with pytest.raises(ValueError, match="metric must be one of"):
        ih.winners(c, "comfort")


def test_inner_loops_are_checked_by_name():
    lever = ex.get_profile("smoke").beyond.levers[0]
    with pytest.raises(TypeError, match="inner must be an InnerLoop"):
        with_inner_loop(lever, "plan")
    with pytest.raises(ValueError, match="has an inner loop already"):
        with_inner_loop(with_inner_loop(lever, INNER), INNER)
    with pytest.raises(TypeError, match="inhabited.inner must be a tuple of InnerLoop"):
        InhabitedPlan(inner=[INNER])
    with pytest.raises(ValueError, match="names an inner loop twice"):
        InhabitedPlan(inner=(INNER, INNER))
    with pytest.raises(ValueError, match=r"observers must be a tuple of gains in \(0, 1\]"):
        InhabitedPlan(observers=(0.0,))
    with pytest.raises(ValueError, match="added_to must be a tuple of names of inhabited.levers"):
        InhabitedPlan(added_to=("causal MLP",))
    with pytest.raises(ValueError, match="added_to must be a tuple of names of reference.levers"):
        ReferencePlan(added_to=("causal MLP",))
    with pytest.raises(TypeError, match="reference.inner must be a tuple of InnerLoop"):
        ReferencePlan(inner=INNER)
    from vexcite.experiment.stages.reference import added_lever_names, oracle_with
    assert added_lever_names("quick") == [(BEST_CONFIGURATION, f"{BEST_CONFIGURATION}, inner loop (plan, kp 1, deadband 0.3 K)",
                                           oracle_with(InnerLoop(InnerReference.PLAN, kp=1.0, deadband=0.3)))]
    assert [lv.name for _, lv in ih.added_levers("quick")] == [
        f"{BEST_CONFIGURATION}, inner loop (plan, kp 1, deadband 0.3 K)"]  # the default: the best configuration's cascade
    with pytest.raises(ValueError, match="gain must be a number"):
        with_observer(lever, 1.5)
    with pytest.raises(ValueError, match="observer must be a gain"):
        dataclasses.replace(lever, observer=-0.1)
