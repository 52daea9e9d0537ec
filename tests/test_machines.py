"""Machine records: this machine's costs of a profile written and read back, the evidence bundle read
as one more record of the same quantity, and the spread between records."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from vexcite import experiment as ex
from vexcite.excitation import SCHEMES


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("machines")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VEXCITE_ARTIFACTS", str(root / "artifacts"))
        ex.record_evidence("smoke", root=root, progress=False, only=("mlp_iterations",))  # the table a record meets
        path = ex.record_machine("smoke", root=root, progress=False)
        records = ex.machine_records("smoke", root=root)
    return root, path, records


def test_a_machine_record_is_written_with_its_manifest_and_read_back(recorded):
    root, path, records = recorded
    manifest = json.loads(path.with_suffix(".json").read_text())
    smoke = ex.get_profile("smoke")
    assert manifest["profile_key"] == ex.artifact_key(smoke.settings()) and manifest["machine"]["cores"] >= 1
    costs = pd.read_csv(path)
    n_targets, n_seeds = smoke.n_targets, len(smoke.training.mlp.seeds)
    assert len(costs) == (len(SCHEMES) * n_seeds + 3) * n_targets  # every MLP run, then PI, oracle, linear
    assert set(costs.controller) == {f"MLP-{s}" for s in SCHEMES} | {"PI", "oracle MPC", "linear MPC"}
    assert np.isfinite(costs.total).all() and (costs.total > 0).all()
    assert len(records) == 2 and all(r.stale_reason is None for r in records)
    assert "evidence" in records[0].manifest["source"] and "machine-check" in records[1].manifest["source"]


def test_the_evidence_bundle_holds_the_same_quantity_as_a_machine_record(recorded):
    # on one machine and one artifact store both are the same closed loops: no difference at all, which
    # a mismatch of what is averaged (targets, seeds, the iteration count) would show
    _, _, records = recorded
    spread = ex.machine_spread(records)
    assert list(spread.controller) == list(records[0].summary.controller)
    assert np.allclose(spread["difference [%]"], 0.0, atol=1e-9)
    # smoke trains one seed per scheme: no sd over seeds to measure the difference by
    assert len(ex.get_profile("smoke").training.mlp.seeds) == 1 and spread["difference / sd over seeds"].isna().all()


def test_the_spread_names_each_machine_and_measures_against_the_first(recorded):
    _, _, records = recorded
    a = records[1]
    moved = a.summary.copy()
    moved.loc[moved.kind == "MLP MPC", "mean"] *= 1.04  # another CPU's MLPs, 4 % dearer
    b = dataclasses.replace(a, manifest={**a.manifest, "machine": {"cpu": "Other CPU"}}, summary=moved)
    spread = ex.machine_spread([a, b]).set_index("controller")
    assert a.label() in spread.columns and "Other CPU, " + a.label().split(", ")[-1] in spread.columns
    assert np.allclose(spread.loc[spread.kind == "MLP MPC", "difference [%]"], 4.0)
    assert np.allclose(spread.loc[spread.kind == "baseline", "difference [%]"], 0.0)
    three = ex.machine_spread([a, b, b])
    assert sum(c.startswith("difference [%], ") for c in three.columns) == 2


def test_a_changed_profile_marks_its_records_stale_and_one_record_is_refused(recorded):
    root, _, records = recorded
    changed = dataclasses.replace(ex.get_profile("smoke"), n_targets=3)
    assert all("settings changed" in r.stale_reason for r in ex.machine_records(changed, root=root))
    with pytest.raises(ValueError, match="at least two machine records"):
        ex.machine_spread(records[:1])
