"""Recorded bundles: written from a real stage's table with a manifest, shown beside another profile's
live tables, and marked stale (with the settings that changed) once the profile no longer matches."""

from __future__ import annotations

import dataclasses
import json

import pandas as pd
import pytest

from vexcite import experiment as ex
from vexcite import progress
from vexcite.evaluation import cost_rows
from vexcite.experiment import recorded, timing


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path / "artifacts"))
    return tmp_path


def test_stage_times_are_summed_over_the_pieces_of_a_run(store, monkeypatch):
    log = ex.artifact_dir("smoke") / timing.STAGE_LOG
    monkeypatch.setenv(progress.STAGE_LOG_ENV, str(log))
    monkeypatch.setenv(progress.CHAPTER_ENV, "03_pretraining")
    for piece in range(2):  # a run interrupted once, then resumed
        timing.log_run("smoke")
        with pytest.raises(KeyboardInterrupt) if piece == 0 else progress.stage("never"):
            with progress.stage("train 20 mlp models"):
                if piece == 0:
                    raise KeyboardInterrupt
    log.write_text(log.read_text() + '{"chapter": "03_pretraining", "sta')  # a line cut by a killed run
    rows = {r["stage"]: r for r in timing.stage_seconds("smoke")}
    assert rows["train 20 mlp models"]["pieces"] == 2 and rows["train 20 mlp models"]["seconds"] >= 0
    assert rows["train 20 mlp models"]["chapter"] == "03_pretraining"
    statuses = [json.loads(line).get("status") for line in log.read_text().splitlines()[:4]]
    assert statuses == [None, "interrupted", None, "done"]
    pieces = timing.run_pieces("smoke")
    assert len(pieces) == 2 and all(pc["commit"] and pc["machine"]["cores"] >= 1 for pc in pieces)
    assert pieces[0]["machine"]["torch_threads"] >= 1 and pieces[0]["date"] <= pieces[1]["date"]


def test_bundle_round_trip_beside_another_profile_and_staleness(store):
    smoke = ex.get_profile("smoke")
    res = ex.closed_loop(smoke, "pi")  # a real stage of chapter 4
    table = pd.DataFrame(cost_rows(res, labels={"method": "PI controller"}))
    stages = [{"chapter": "04_mpc", "stage": "closed loop PI", "seconds": 12.5, "pieces": 1}]
    pieces = [{"commit": "0123456789abcdef", "date": "2026-01-01T00:00:00+00:00", "machine": timing.machine_facts()}]
    folder = recorded.write_bundle(smoke, {"table4_benchmarks": table}, stages, pieces, root=store)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["pieces"] == pieces
    assert manifest["profile"] == "smoke" and manifest["profile_key"] == ex.artifact_key(smoke.settings())
    assert manifest["machine"]["cores"] >= 1 and manifest["machine"]["versions"]["torch"]
    assert manifest["stages"] == stages and manifest["commit"]

    b = recorded.load_bundle("smoke", root=store)
    assert b is not None and not b.stale
    pd.testing.assert_frame_equal(b.tables["table4_benchmarks"], pd.read_csv(folder / "table4_benchmarks.csv"))
    assert "recorded run of profile `smoke`" in b.label() and "stale" not in b.label()
    assert "earlier pieces ran at commit 0123456789" in b.label()  # a piece at another commit is named
    # shown beside the live tables of a smaller profile only (here an order in which smoke is the larger)
    beside = recorded.recorded_tables("quick", "table4_benchmarks", root=store, order=("quick", "smoke"))
    assert [bb.profile for bb, _ in beside] == ["smoke"]
    assert recorded.recorded_tables("quick", "table4_benchmarks", root=store) == []  # smoke < quick
    assert recorded.recorded_tables("smoke", "table4_benchmarks", root=store) == []  # never its own live table
    assert recorded.load_bundle("quick", root=store) is None

    # the profile changes after the run: the same bundle is now stale, and says why
    older = dataclasses.replace(smoke, n_targets=5)
    recorded.write_bundle(older, {"table4_benchmarks": table}, stages, root=store)
    b = recorded.load_bundle("smoke", root=store)
    assert b.stale and "n_targets" in b.stale_reason and "stale" in b.label()


def test_a_bundle_recorded_chapter_by_chapter_keeps_the_earlier_tables(store):
    smoke = ex.get_profile("smoke")
    first = pd.DataFrame({"method": ["PI controller"], "cost": [1.0]})
    second = pd.DataFrame({"config": ["ensemble"], "cost": [2.0]})
    folder = recorded.write_bundle(smoke, {"table4_benchmarks": first}, [], root=store)
    m = json.loads((folder / "manifest.json").read_text())  # as if recorded at an earlier commit
    m["table_records"]["table4_benchmarks"] = {"commit": "0123456789abcdef", "date": "2026-12-01T00:00:00+00:00"}
    (folder / "manifest.json").write_text(json.dumps(m))
    recorded.write_bundle(smoke, {"table3_generalized_models": second}, [], root=store)  # a later recording of chapter 5
    b = recorded.load_bundle("smoke", root=store)
    assert sorted(b.tables) == ["table3_generalized_models", "table4_benchmarks"]
    pd.testing.assert_frame_equal(b.tables["table4_benchmarks"], first)
    assert set(b.manifest["table_records"]) == {"table3_generalized_models", "table4_benchmarks"}
    assert "tables recorded in parts: " in b.label() and "table4_benchmarks at 0123456789 (2026-12-01)" in b.label()
    # a recording of other settings does not mix with the earlier one: its tables are removed
    other = dataclasses.replace(smoke, n_targets=5)
    recorded.write_bundle(other, {"table3_generalized_models": second}, [], root=store)
    manifest = json.loads((store / recorded.RECORDED_DIR / "smoke" / "manifest.json").read_text())
    assert manifest["tables"] == ["table3_generalized_models"]
    assert not (store / recorded.RECORDED_DIR / "smoke" / "table4_benchmarks.csv").exists()


def test_the_committed_bundles_still_match_their_profiles():
    """A change that alters a recorded profile's settings (or the key rule) marks its bundle stale in the
    book; that must be a decision (re-record, or accept it here), never an accident of a new option."""
    for name in ex.PROFILES:
        b = recorded.load_bundle(name)
        if b is not None:
            assert not b.stale, f"data/recorded/{name} is stale: {b.stale_reason}"


def test_a_table_recorded_in_parts_keeps_the_other_parts_stages_and_pieces(store):
    """Chapter 10's data-scale table grows a stride at a time, each part possibly from another machine's
    store: the rows, stage times and pieces of the parts recorded before are kept, the shared rows (the
    oracle's, stride 0) come from the newest part, and the bundle says which strides are missing."""
    smoke = ex.get_profile("smoke")  # data-scale strides (96, 48)

    def part(stride, cost):
        return pd.DataFrame({"stride": [0, stride, stride], "train_windows": [0, 10, 10],
                             "config": ["Oracle MPC (true plant)", "ramp", "ramp"], "seed": [-1, 0, 0],
                             "target": [0, 0, 1], "total": [cost, cost + 1, cost + 2]})

    machine_a = {**timing.machine_facts(), "cpu": "machine A"}
    first = [{"commit": "aaaa", "date": "2026-12-01T00:00:00+00:00", "machine": machine_a}]
    stages_a = [{"chapter": "10_beyond_the_paper", "stage": "train 6 beyond models", "seconds": 100.0, "pieces": 1},
                {"chapter": "04_mpc", "stage": "closed loop: Oracle MPC (true plant)", "seconds": 60.0, "pieces": 1}]
    folder = recorded.write_bundle(smoke, {"ch10_data_scale": part(48, 10.0)}, stages_a, first, root=store)
    b = recorded.load_bundle("smoke", root=store)
    assert b.missing_parts("ch10_data_scale") == (96,)
    assert "ch10_data_scale by stride: 48 at" in b.label() and "(stride 96 not recorded yet)" in b.label()

    second = [{"commit": "bbbb", "date": "2026-12-02T00:00:00+00:00", "machine": timing.machine_facts()}]
    stages_b = [{"chapter": "10_beyond_the_paper", "stage": "train 3 beyond models", "seconds": 50.0, "pieces": 1},
                {"chapter": "04_mpc", "stage": "closed loop: Oracle MPC (true plant)", "seconds": 61.0, "pieces": 1}]
    recorded.write_bundle(smoke, {"ch10_data_scale": part(96, 10.5)}, stages_b, second, root=store)
    b = recorded.load_bundle("smoke", root=store)
    t = b.tables["ch10_data_scale"]
    assert t.stride.tolist() == [0, 96, 96, 48, 48]  # the oracle once, then the plan's order
    assert t[t.stride == 0].total.tolist() == [10.5] and t[t.stride == 48].total.tolist() == [11.0, 12.0]
    assert b.missing_parts("ch10_data_scale") == ()
    assert list(b.manifest["part_records"]["ch10_data_scale"]) == ["96", "48"]
    assert "not recorded yet" not in b.label() and "its pieces ran on" in b.label()  # two machines
    stages = {s["stage"]: s["seconds"] for s in b.manifest["stages"]}
    assert stages == {"train 6 beyond models": 100.0, "train 3 beyond models": 50.0,
                      "closed loop: Oracle MPC (true plant)": 61.0}
    assert [pc["commit"] for pc in b.manifest["pieces"]] == ["aaaa", "bbbb"]
    # recording a part again replaces its rows, not the others'
    recorded.write_bundle(smoke, {"ch10_data_scale": part(48, 20.0)}, stages_b, second, root=store)
    t = recorded.load_bundle("smoke", root=store).tables["ch10_data_scale"]
    assert t[t.stride == 48].total.tolist() == [21.0, 22.0] and t[t.stride == 96].total.tolist() == [11.5, 12.5]
    assert (folder / "manifest.json").is_file()


def test_a_typical_year_bundle_names_its_files_and_is_checked_with_or_without_them(store, monkeypatch):
    """The paper's own setting is recorded on the typical-year files: the manifest names every file by its
    sha256; where the files are named the bundle is checked against them (another file: stale), where they
    are not (a user's clone without BuilDa) its other settings are compared and the label says so."""
    import hashlib

    folder = store / "weather"
    folder.mkdir()
    from vexcite.buildings import SOURCE_GRID, TARGET_GRID

    cities = sorted(set(SOURCE_GRID["city"]) | set(TARGET_GRID["city"]))
    for c in cities:
        (folder / f"{c}.mos").write_text(f"#1\n# typical year of {c}\n")
    monkeypatch.delenv("VEXCITE_BUILDA", raising=False)
    typical = ex.get_profile("paper-mlp-typical", weather_dir=folder)
    table = pd.DataFrame({"controller": ["PI controller"], "cost": [1.0]})
    written = recorded.write_bundle(typical, {"table4_benchmarks": table}, [], root=store)
    manifest = json.loads((written / "manifest.json").read_text())
    assert manifest["weather_files"]["Berlin"] == {
        "file": "Berlin.mos", "sha256": hashlib.sha256((folder / "Berlin.mos").read_bytes()).hexdigest()}
    b = recorded.load_bundle(typical, root=store)
    assert not b.stale and b.files_checked and "typical-year files of 8 cities" in b.label()
    (folder / "Berlin.mos").write_text("#1\n# another year\n")
    b = recorded.load_bundle(typical, root=store)
    assert b.stale and "weather_files.Berlin" in b.stale_reason
    b = recorded.load_bundle("paper-mlp-typical", root=store)  # no folder named, no BuilDa folder
    assert not b.stale and not b.files_checked and "not checked here" in b.label()
