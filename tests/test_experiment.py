"""The experiment layer: profiles, the artifact store, cached stages, corrupt artifacts."""

import numpy as np
import pytest

from vexcite import experiment as ex
from vexcite.datasets import DatasetError


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path))
    return tmp_path


def test_profiles_and_errors():
    assert set(ex.PROFILES) == {"smoke", "quick", "paper"}
    assert ex.get_profile("paper").reductions == ()
    assert all(ex.get_profile(n).reductions for n in ("smoke", "quick"))
    with pytest.raises(ValueError, match="unknown profile"):
        ex.get_profile("fast")
    with pytest.raises(TypeError, match="profile must be a string"):
        ex.get_profile(3)
    # the key of a stage changes exactly when a setting it depends on changes
    p = ex.get_profile("smoke")
    import dataclasses
    q = dataclasses.replace(p, weather_check_years=7)
    assert p.key("dataset", "n_sources") == q.key("dataset", "n_sources")
    assert p.key() != q.key()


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
    r2 = ex.closed_loop("smoke", "pi", progress=False)
    np.testing.assert_array_equal(r1.T, r2.T)
    with pytest.raises(ValueError, match="unknown controller"):
        ex.closed_loop("smoke", "bang-bang", progress=False)
    f = next((store / "smoke" / "loops").glob("pi-*.npz"))
    f.write_bytes(b"not a result")
    with pytest.raises(ValueError, match="corrupt or foreign"):
        ex.closed_loop("smoke", "pi", progress=False)


def test_interrupted_training_resumes_and_corrupt_models_are_refused(store, monkeypatch):
    """An interrupt mid-stage leaves only a checkpoint; the rerun resumes from it and ends where an
    uninterrupted run ends. A corrupt model file is refused with a clear error, never overwritten."""
    import vexcite.training as tr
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
    base = ex.get_profile("smoke")
    assert "weather_dir" not in ex.settings_dict(base) or base.weather_dir is None
    monkeypatch.setenv(ex.WEATHER_DIR_ENV, str(tmp_path))
    p = ex.get_profile("smoke")
    assert p.weather_dir == str(tmp_path.resolve()) and p.name == "smoke"
    a, b, t = ex.source_weather(p, "A"), ex.source_weather(p, "B"), ex.target_weather(p)
    assert a["Berlin"].equals(b["Berlin"])  # one typical year for both winters
    assert a["Berlin"].attrs["source"] == str(tmp_path / "Berlin.mos")
    assert t["Munich"].equals(ex.typical_year_weather(str(tmp_path), ["Munich"])["Munich"])
    assert not t["Munich"].equals(ex.target_weather(base)["Munich"])
    assert p.key("n_targets", "loop") != base.key("n_targets", "loop")  # never mixed with generated weather
    assert "typical-year weather" in ex.banner(p) and "generated weather" in ex.banner(base)
    before = p.key("loop")
    write_mos(synthetic_hourly("Munich", 8, 3), tmp_path / "Munich.mos", city="Munich")
    assert p.key("loop") != before  # other files, other results
    (tmp_path / "Munich.mos").unlink()
    with pytest.raises(FileNotFoundError, match="no weather file for Munich"):
        ex.target_weather(dataclasses.replace(base, weather_dir=str(tmp_path)))
