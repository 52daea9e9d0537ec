"""Model files kept in a recorded bundle and put back into an empty store (vexcite.experiment.runs.recorded_models)."""

import dataclasses
import json

import pytest

from vexcite import experiment as ex
from vexcite.experiment.runs.record_parts import record_models
from vexcite.experiment.runs.recorded import restore_recorded_models, write_bundle
from vexcite.experiment.runs.recorded_models import MODELS_FOLDER, RecordedModelMismatch
from vexcite.io import file_sha256

LEVER = "MLP - Ramp (paper-faithful)"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The smoke profile's paper-faithful models trained in one store and recorded in a bundle."""
    root = tmp_path_factory.mktemp("recorded-models")
    mp = pytest.MonkeyPatch()
    mp.setenv("VEXCITE_ARTIFACTS", str(root / "first-store"))
    folder = record_models("smoke", [LEVER], root=root / "repo", progress=False)
    trained = ex.lever_models("smoke", progress=False, names=[LEVER])
    yield root, folder, trained
    mp.undo()


def test_the_bundle_keeps_every_model_file_with_its_hash(recorded):
    root, folder, trained = recorded
    manifest = json.loads((folder / "manifest.json").read_text())
    files = {tm.path.name: tm.path for by_seed in trained.values() for tm in by_seed.values()}
    assert set(manifest["model_records"]) == set(files) and len(files) == len(ex.get_profile("smoke").training.mlp.seeds)
    for name, rec in manifest["model_records"].items():
        assert rec["sha256"] == file_sha256(files[name]) == file_sha256(folder / MODELS_FOLDER / name)
        assert rec["levers"] == [LEVER] and rec["training_seconds"] > 0 and rec["bytes"] > 10_000
        assert {"commit", "date", "cpu"} <= set(rec)
    assert manifest["tables"] == []  # the tables are left as they were: none here


def test_an_empty_store_starts_from_the_recorded_models(recorded, monkeypatch):
    """A later piece on a machine without the store finds the models the bundle keeps: copied, not trained."""
    root, folder, trained = recorded
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(root / "second-store"))
    copied = restore_recorded_models("smoke", root=root / "repo")
    assert sorted(p.name for p in copied) == sorted(json.loads((folder / "manifest.json").read_text())["model_records"])
    again = ex.lever_models("smoke", progress=False, names=[LEVER])
    for tc, by_seed in again.items():
        for seed, tm in by_seed.items():
            assert tm.path.parent == root / "second-store" / "smoke" / "models"
            assert file_sha256(tm.path) == file_sha256(trained[tc][seed].path)
            assert tm.seconds == trained[tc][seed].seconds  # the recorded training, not a new one
    assert restore_recorded_models("smoke", root=root / "repo") == []  # nothing missing any more


def test_a_damaged_recorded_model_is_refused_by_name(recorded, monkeypatch, tmp_path):
    import shutil

    root, folder, _ = recorded
    copy = tmp_path / "repo" / "data" / "recorded" / "smoke"
    shutil.copytree(folder, copy)
    victim = sorted((copy / MODELS_FOLDER).iterdir())[0]
    victim.write_bytes(victim.read_bytes()[:-1] + b"x")
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path / "store"))
    with pytest.raises(RecordedModelMismatch, match=victim.name):
        restore_recorded_models("smoke", root=tmp_path / "repo")


def test_a_recording_of_other_settings_drops_the_models(recorded, tmp_path):
    import shutil

    root, folder, _ = recorded
    copy = tmp_path / "repo" / "data" / "recorded" / "smoke"
    shutil.copytree(folder, copy)
    other = dataclasses.replace(ex.get_profile("smoke"), n_targets=3)
    write_bundle(other, {}, [], root=tmp_path / "repo")
    assert not list((copy / MODELS_FOLDER).iterdir())
    assert "model_records" not in json.loads((copy / "manifest.json").read_text())


def test_a_piece_can_train_some_seeds_only(monkeypatch, tmp_path):
    """``--seeds``: a shorter piece trains and keeps the models of some seeds; the next piece adds the others
    beside them, and the bundle ends with every seed's file."""
    smoke = ex.get_profile("smoke")
    plan = smoke.training
    two = dataclasses.replace(smoke, name="smoke-two-seeds", training=dataclasses.replace(
        plan, mlp=dataclasses.replace(plan.mlp, seeds=(0, 1))))
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path / "store"))
    first = record_models(two, [LEVER], seeds=[1], root=tmp_path / "repo", progress=False)
    kept = json.loads((first / "manifest.json").read_text())["model_records"]
    assert [r["seed"] for r in kept.values()] == [1]
    record_models(two, [LEVER], seeds=[0], root=tmp_path / "repo", progress=False)
    kept = json.loads((first / "manifest.json").read_text())["model_records"]
    assert sorted(r["seed"] for r in kept.values()) == [0, 1]
    with pytest.raises(ValueError, match=r"seeds must be some of the levers' seeds \[0, 1\], got \[99\]"):
        record_models(two, [LEVER], seeds=[99], root=tmp_path / "repo", progress=False)


def test_fine_tuned_levers_have_no_models_to_record():
    smoke = ex.get_profile("smoke")
    tuned = [lv.name for lv in smoke.beyond.levers if lv.finetune]
    with pytest.raises(ValueError, match="fine-tuned levers keep no zero-shot models"):
        record_models(smoke, tuned[:1], progress=False)
