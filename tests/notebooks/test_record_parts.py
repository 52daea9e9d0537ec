"""Chapter 10 recorded a part at a time from the smoke book's store (its data-scale study a stride at a
time, its levers a configuration at a time): the parts together are the tables the chapter computes in
one go."""

from __future__ import annotations

import os

import pandas as pd
import pytest

from vexcite.experiment import (BASELINE_CONFIGS, beyond_configurations, get_profile, lever_loops, load_bundle,
                                neural_loops)
from vexcite.experiment.runs.record_parts import record_data_scale, record_levers
from vexcite.experiment.runs.timing import STAGE_LOG


@pytest.fixture
def smoke_store(built, tmp_path):
    """A store reading the smoke book's artifacts (linked) with a stage log of its own."""
    store = tmp_path / "artifacts" / "smoke"
    store.mkdir(parents=True)
    for f in built["artifacts"].iterdir():
        if f.name != STAGE_LOG:
            (store / f.name).symlink_to(f)
    old = os.environ.get("VEXCITE_ARTIFACTS")
    os.environ["VEXCITE_ARTIFACTS"] = str(store.parent)
    try:
        yield store
    finally:
        if old is None:
            os.environ.pop("VEXCITE_ARTIFACTS", None)
        else:
            os.environ["VEXCITE_ARTIFACTS"] = old


def test_the_data_scale_study_recorded_a_stride_at_a_time(built, smoke_store, tmp_path):
    strides = get_profile("smoke").data_scale.strides
    whole = pd.read_csv(built["artifacts"] / "ch10_data_scale.csv")  # as chapter 10 computed it
    record_data_scale("smoke", [strides[-1]], root=tmp_path, progress=False)
    b = load_bundle("smoke", root=tmp_path)
    part = b.tables["ch10_data_scale"]
    want = whole[whole.stride.isin([0, strides[-1]])].reset_index(drop=True)
    pd.testing.assert_frame_equal(part, want)
    assert b.missing_parts("ch10_data_scale") == strides[:-1] and "not recorded yet" in b.label()
    assert any("data-scale" in s["stage"] or "training data" in s["stage"] for s in b.manifest["stages"])

    record_data_scale("smoke", list(strides[:-1]), root=tmp_path, progress=False)
    b = load_bundle("smoke", root=tmp_path)
    pd.testing.assert_frame_equal(b.tables["ch10_data_scale"], whole)
    assert b.missing_parts("ch10_data_scale") == () and len(b.manifest["pieces"]) == 2
    assert not list(smoke_store.glob(".*.tmp"))  # nothing half-written
    with pytest.raises(ValueError, match="data-scale strides \\[96, 48\\]"):
        record_data_scale("smoke", [4], root=tmp_path, progress=False)


def test_the_levers_recorded_a_configuration_at_a_time(built, smoke_store, tmp_path):
    configs = beyond_configurations("smoke")
    whole = {n: pd.read_csv(built["artifacts"] / f"{n}.csv") for n in ("ch10_per_target", "ch10_levers")}
    first = [configs[3]]
    record_levers("smoke", first, root=tmp_path, progress=False)
    b = load_bundle("smoke", root=tmp_path)
    for name, col in (("ch10_per_target", "config"), ("ch10_levers", "configuration")):
        want = whole[name][whole[name][col].isin([*BASELINE_CONFIGS, *first])].reset_index(drop=True)
        pd.testing.assert_frame_equal(b.tables[name], want)
    assert b.missing_parts("ch10_levers") == tuple(c for c in configs if c not in first)
    assert "(configuration " in b.label() and "not recorded yet" in b.label()

    record_levers("smoke", [c for c in configs if c not in first], root=tmp_path, progress=False)
    b = load_bundle("smoke", root=tmp_path)
    for name in whole:  # the parts in the chapter's order, the baselines once
        pd.testing.assert_frame_equal(b.tables[name], whole[name])
    assert b.missing_parts("ch10_levers") == () and b.missing_parts("ch10_per_target") == ()
    with pytest.raises(ValueError, match="chapter-10 configurations"):
        record_levers("smoke", ["no such lever"], root=tmp_path, progress=False)


def test_the_paper_faithful_lever_is_chapter_4s_loop_where_the_optimisers_agree(built, smoke_store):
    """smoke's chapter 10 uses chapter 4's optimiser: its paper-faithful configuration is chapter 4's
    closed loop of each seed, not a second run of it."""
    faithful = lever_loops("smoke", progress=False, names=["MLP - Ramp (paper-faithful)"])
    ch4 = neural_loops("smoke", "mlp", schemes=["ramp"], progress=False)
    for seed, r in faithful["MLP - Ramp (paper-faithful)"].items():
        assert r.T.shape == ch4[("ramp", seed)].T.shape and (r.T == ch4[("ramp", seed)].T).all()
