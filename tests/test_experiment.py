"""The experiment layer: profiles, the artifact store, cached stages, corrupt artifacts."""

import numpy as np
import pytest

from vexcite import experiment as ex
from vexcite.datasets import DatasetError


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path))
    return tmp_path


def test_profiles_and_errors(monkeypatch):
    assert set(ex.PROFILES) == {"smoke", "quick", "paper-mlp", "paper", "paper-mlp-typical"}
    assert ex.get_profile("paper").reductions == ()
    assert all(ex.get_profile(n).reductions for n in ("smoke", "quick", "paper-mlp"))
    # paper-mlp: the paper's protocol for the MLPs, quick's for the rest
    pm, quick, paper = ex.get_profile("paper-mlp"), ex.get_profile("quick"), ex.get_profile("paper")
    assert pm.training.mlp == paper.training.mlp and pm.mpc.mlp == paper.mpc.mlp
    assert pm.training.lstm == quick.training.lstm and pm.training.transformer == quick.training.transformer
    assert [lv.seeds for lv in pm.beyond.levers] == [None] * 4 and not pm.beyond.transformer
    with pytest.raises(ValueError, match="unknown profile"):
        ex.get_profile("fast")
    # paper-mlp-typical: paper-mlp on the typical-year files, which it refuses to run without
    monkeypatch.delenv("VEXCITE_BUILDA", raising=False)
    typical = ex.get_profile("paper-mlp-typical")
    assert typical.training == pm.training and typical.mpc == pm.mpc and typical.weather_dir is None
    with pytest.raises(ex.WeatherFilesMissing, match="--weather-dir"):
        typical.settings()
    assert "weather_files" not in typical.settings(weather_files=False)
    with pytest.raises(TypeError, match="profile must be a string"):
        ex.get_profile(3)
    # the key of a stage changes exactly when a setting it depends on changes
    p = ex.get_profile("smoke")
    import dataclasses
    q = dataclasses.replace(p, weather_check_years=7)
    assert ex.artifact_key(p.settings("dataset", "n_sources")) == ex.artifact_key(q.settings("dataset", "n_sources"))
    assert ex.artifact_key(p.settings()) != ex.artifact_key(q.settings())
    with pytest.raises(ValueError, match="no settings"):
        p.settings("n_source")
    # every key holds the physics revision
    import vexcite.sim
    k = ex.artifact_key(p.settings("dataset"))
    monkeypatch.setattr(ex.store, "PHYSICS_REVISION", vexcite.sim.PHYSICS_REVISION + 1)
    assert ex.artifact_key(p.settings("dataset")) != k


def test_cached_computes_once_saves_atomically_and_never_overwrites(tmp_path):
    """``cached``: compute only where the file is missing, nothing half-written on an error, a
    corrupt file raises through the loader; ``cached_together`` computes the missing ones in one go."""
    calls = []

    def compute():
        calls.append(1)
        return "value"

    f = tmp_path / "a.txt"
    save = lambda v, p: p.write_text(v)  # noqa: E731
    assert ex.cached(f, compute, save, lambda p: p.read_text()) == "value"
    assert ex.cached(f, compute, save, lambda p: p.read_text()) == "value" and len(calls) == 1

    def broken(v, p):
        p.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        ex.cached(tmp_path / "b.txt", compute, broken, lambda p: p.read_text())
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]
    batches = []

    def together(missing):
        batches.append(list(missing))
        return {k: k.upper() for k in missing}

    paths = {k: tmp_path / f"{k}.txt" for k in ("a", "x", "y")}
    got = ex.cached_together(paths, together, save, lambda k, p: p.read_text())
    assert got == {"a": "value", "x": "X", "y": "Y"} and batches == [["x", "y"]]
    assert ex.cached_together(paths, together, save, lambda k, p: p.read_text()) == got and len(batches) == 1


def test_cached_stage_recomputes_nothing_and_rejects_corrupt_files(store):
    d1 = ex.source_datasets("smoke", schemes=["ramp"], progress=False)["ramp"]
    files = list((store / "smoke" / "datasets").glob("ramp-*.parquet"))
    assert len(files) == 1
    mtime = files[0].stat().st_mtime_ns
    d2 = ex.source_datasets("smoke", schemes=["ramp"], progress=False)["ramp"]
    assert files[0].stat().st_mtime_ns == mtime  # loaded, not regenerated
    np.testing.assert_array_equal(d1["T"].to_numpy(), d2["T"].to_numpy())
    files[0].write_bytes(b"garbage")
    with pytest.raises(DatasetError, match="delete it"):
        ex.source_datasets("smoke", schemes=["ramp"], progress=False)


def test_closed_loop_stage_is_cached_and_unknown_controller_raises(store):
    r1 = ex.closed_loop("smoke", "pi", progress=False)
    r2 = ex.closed_loop("smoke", ex.BaselineSpec("pi"), progress=False)
    np.testing.assert_array_equal(r1.T, r2.T)
    assert len(list((store / "smoke" / "loops").glob("*.npz"))) == 1
    with pytest.raises(ValueError, match="unknown controller"):
        ex.closed_loop("smoke", "bang-bang", progress=False)
    with pytest.raises(ValueError, match="scheme must be"):
        ex.NeuralMPCSpec("chaos", "mlp", 0)
    with pytest.raises(TypeError, match="controller must be"):
        ex.closed_loop("smoke", ("mpc", "ramp"), progress=False)
    f = next((store / "smoke" / "loops").glob("pi-*.npz"))
    f.write_bytes(b"not a result")
    with pytest.raises(ValueError, match="corrupt or foreign"):
        ex.closed_loop("smoke", "pi", progress=False)


def test_interrupted_training_resumes_and_corrupt_models_are_refused(store, monkeypatch):
    """An interrupt mid-stage leaves only a checkpoint; the rerun resumes from it and ends where an
    uninterrupted run ends. A corrupt model file is refused with a clear error, never overwritten."""
    import vexcite.training.stacked as tr
    from vexcite.models import CheckpointError

    real = tr._evaluate_stacked
    calls = {"n": 0}

    def interrupt_after_first_epoch(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(tr, "_evaluate_stacked", interrupt_after_first_epoch)
    with pytest.raises(KeyboardInterrupt):
        ex.generalized_models("smoke", archs=["mlp"], progress=False)
    d = store / "smoke" / "models"
    assert not list(d.glob("*.pt")) and len(list(d.glob("mlp-group-*.ckpt"))) == 1
    monkeypatch.setattr(tr, "_evaluate_stacked", real)
    resumed = ex.generalized_models("smoke", archs=["mlp"], progress=False)
    assert not list(d.glob("*.ckpt")) and len(list(d.glob("*.pt"))) == 4
    assert all([r["epoch"] for r in m.log] == [0, 1] for m in resumed.values())
    for f in d.glob("*.pt"):
        f.unlink()
    fresh = ex.generalized_models("smoke", archs=["mlp"], progress=False)
    for k, m in fresh.items():
        w1 = np.concatenate([p.detach().numpy().ravel() for p in m.model.parameters()])
        w2 = np.concatenate([p.detach().numpy().ravel() for p in resumed[k].model.parameters()])
        np.testing.assert_array_equal(w1, w2)
    victim = sorted(d.glob("*.pt"))[0]
    victim.write_bytes(b"\x00garbage")
    with pytest.raises(CheckpointError, match="delete it"):
        ex.generalized_models("smoke", archs=["mlp"], progress=False)
    assert victim.read_bytes() == b"\x00garbage"


def test_typical_year_weather_as_a_profile_setting(tmp_path, monkeypatch):
    """A folder of <City>.mos files replaces the generator for sources (both winters) and targets;
    the keys of results on generated weather stay as they were."""
    import dataclasses

    from vexcite import experiment as ex
    from vexcite.weather import CITIES, synthetic_hourly, write_mos

    for c in CITIES:
        write_mos(synthetic_hourly(c, 7, 3), tmp_path / f"{c}.mos", city=c)
    from vexcite.io import settings_dict

    base = ex.get_profile("smoke")
    assert "weather_dir" not in settings_dict(base) or base.weather_dir is None
    p = ex.get_profile("smoke", weather_dir=tmp_path)
    assert p.weather_dir == str(tmp_path.resolve()) and p.name == "smoke"
    assert ex.get_profile("smoke").weather_dir is None  # a profile is a value: naming a folder changed nothing
    assert ex.get_profile(p) is p and ex.get_profile(base, weather_dir=tmp_path) == p
    with pytest.raises(TypeError, match="weather_dir must be the path of a folder"):
        ex.get_profile("smoke", weather_dir=3)
    a, b, t = ex.source_weather(p, "A"), ex.source_weather(p, "B"), ex.target_weather(p)
    assert a["Berlin"].equals(b["Berlin"])  # one typical year for both winters
    assert a["Berlin"].attrs["source"] == str(tmp_path / "Berlin.mos")
    assert t["Munich"].equals(ex.typical_year_weather(str(tmp_path), ["Munich"])["Munich"])
    assert not t["Munich"].equals(ex.target_weather(base)["Munich"])
    key = lambda q, *f: ex.artifact_key(q.settings(*f))  # noqa: E731
    assert key(p, "n_targets", "loop") != key(base, "n_targets", "loop")  # never mixed with generated weather
    assert "typical-year weather" in ex.banner(p) and "generated weather" in ex.banner(base)
    before = key(p, "loop")
    write_mos(synthetic_hourly("Munich", 8, 3), tmp_path / "Munich.mos", city="Munich")
    assert key(p, "loop") != before  # other files, other results
    (tmp_path / "Munich.mos").unlink()
    with pytest.raises(FileNotFoundError, match="no weather file for Munich"):
        ex.target_weather(dataclasses.replace(base, weather_dir=str(tmp_path)))


def test_banner_is_one_line_with_the_reductions_behind_a_toggle():
    import html

    p = ex.get_profile("quick")
    first, _, rest = ex.banner(p).partition("\n")
    assert "Profile `quick`" in first and f"{len(p.reductions)} reductions" in first and "<" not in first
    assert rest.strip().startswith("<details>") and rest.strip().endswith("</details>")
    assert all(html.escape(r) in rest for r in p.reductions)


def test_every_profile_keeps_its_artifact_keys():
    """Options added later (the weather generator's revision, the typical-year flag) leave the keys of the
    profiles that do not use them as they were, so stored artifacts and recorded bundles stay valid: the
    keys below are those of commit 3876b24, before the weather revision existed (but smoke's whole-profile
    key, moved on purpose at 1a4a617 when smoke ran chapter 11 on every 2nd target; its data and targets
    keep theirs)."""
    from vexcite.experiment.stages.models import DATA_SETTINGS, TARGET_SETTINGS

    before = {"smoke": ("6720e9f67430", "715e3a8bf40c", "0840272cfcee", "50f54d79df56"),
              "quick": ("e55714e0ecd1", "d523588c3420", "dca6017ceb91", "e8c9fc46acca"),
              "paper-mlp": ("06c0ffcbf5c3", "d523588c3420", "dca6017ceb91", "e8c9fc46acca"),
              "paper": ("ea87cc388634", "d523588c3420", "dca6017ceb91", "e8c9fc46acca")}
    for name, keys in before.items():
        p = ex.get_profile(name)
        assert p.weather_revision == 1
        now = (ex.artifact_key(p.settings()), ex.artifact_key(p.settings(*DATA_SETTINGS)),
               ex.artifact_key(p.settings(*TARGET_SETTINGS)),
               ex.artifact_key(p.settings("n_sources", "source_seed", "weather_seed", "weather_revision", "dataset")))
        assert now == keys, name
    # revision 2 is another key, and a revision that does not exist is refused by name
    import dataclasses

    smoke = ex.get_profile("smoke")
    r2 = dataclasses.replace(smoke, weather_revision=2)
    assert ex.artifact_key(r2.settings(*DATA_SETTINGS)) != before["smoke"][1]
    with pytest.raises(ValueError, match="revision must be one of"):
        dataclasses.replace(smoke, weather_revision=3)
