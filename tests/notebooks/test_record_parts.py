"""Chapter 10's data-scale study recorded a stride at a time from the smoke book's store: the parts
together are the table the chapter computes in one go."""

from __future__ import annotations

import os

import pandas as pd
import pytest

from vexcite.experiment import get_profile, load_bundle
from vexcite.experiment.record_parts import record_data_scale
from vexcite.experiment.timing import STAGE_LOG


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
    with pytest.raises(ValueError, match="data-scale strides \\(96, 48\\)"):
        record_data_scale("smoke", [4], root=tmp_path, progress=False)
