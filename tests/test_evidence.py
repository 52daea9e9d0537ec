"""Evidence for a profile's reductions: the reduced stage beside the unreduced one, computed by the
real stages (smoke: 10 optimiser iterations against the paper's 200), recorded with a manifest,
loaded, summarised, and marked stale once the profile changes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from vexcite import experiment as ex
from vexcite.excitation import SCHEMES
from vexcite.experiment import evidence


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path / "artifacts"))
    return tmp_path


def test_mlp_iterations_evidence_is_recorded_loaded_and_goes_stale(store):
    smoke = ex.get_profile("smoke")
    assert smoke.mpc.mlp.gradient.iterations == 10 and evidence.PAPER_ITERATIONS == 200
    folder = ex.record_evidence(smoke, root=store, progress=False, only=("mlp_iterations",))
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["tables"] == ["mlp_iterations"]  # only what was asked for
    assert ex.evidence_tables(smoke) == ("mlp_iterations", "reference_targets", "weather_revision")
    assert manifest["profile_key"] == ex.artifact_key(smoke.settings()) and manifest["machine"]["cores"] >= 1
    assert manifest["reduced"]["mlp_iterations"] == 10 and manifest["unreduced"]["mlp_iterations"] == 200

    b = ex.load_evidence(smoke, root=store)
    assert b is not None and b.stale_reason is None and "smoke" in b.label()
    t = b.tables["mlp_iterations"]
    schemes = [f"MLP-{s}" for s in SCHEMES]
    assert list(t.controller[:len(schemes)]) == schemes and len(t) == len(schemes) + 3  # + PI, oracle, linear
    base = t.iloc[len(schemes):]
    assert (base.kind == "baseline").all() and np.allclose(base["difference [%]"], 0.0)
    mlp = t.iloc[:len(schemes)]
    assert np.isfinite(mlp["mean, 10 iterations"]).all() and np.isfinite(mlp["mean, 200 iterations"]).all()
    # two different runs (not one loaded twice); in closed loop more iterations need not cost less: the
    # plans are optimal for a model, not for the plant
    assert (mlp["mean, 200 iterations"] != mlp["mean, 10 iterations"]).any()
    assert sorted(t["rank, 200 iterations"]) == list(range(1, len(t) + 1))
    said = ex.evidence_summary("mlp_iterations", t)
    assert "at most" in said and "order of the 7 controllers" in said

    changed = dataclasses.replace(smoke, n_targets=3)
    assert "settings changed" in ex.load_evidence(changed, root=store).stale_reason


def test_an_older_weather_revision_is_kept_only_with_its_evidence(store):
    """The smoke profile's generated weather is revision 1: its headline comparisons under revision 1 and
    under the generator's latest, recorded beside the earlier table of the same settings."""
    from vexcite.weather import WEATHER_REVISION

    smoke = ex.get_profile("smoke")
    assert smoke.weather_revision == 1 and WEATHER_REVISION == 2
    ex.record_evidence(smoke, root=store, progress=False, only=("mlp_iterations",))
    folder = ex.record_evidence(smoke, root=store, progress=False, only=("weather_revision",))
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["tables"] == ["mlp_iterations", "weather_revision"]  # the earlier table kept
    assert set(manifest["table_records"]) == {"mlp_iterations", "weather_revision"}
    assert manifest["reduced"]["weather_revision"] == 1 and manifest["unreduced"]["weather_revision"] == 2
    t = ex.load_evidence(smoke, root=store).tables["weather_revision"]
    assert list(t.comparison) == ["chapter 5: MLP random walk against MLP standard operation",
                                  "chapter 7: MLP-ramp against the linear MPC", "chapter 7: MLP-ramp against PI",
                                  "chapter 10: the best configuration against the oracle",
                                  "chapter 10: the best configuration against the linear MPC"]
    for r in (1, 2):
        assert set(t[f"revision {r}: verdict"]) <= {"cheaper", "dearer", "not resolved"}
        assert (t[f"revision {r}: low"] <= t[f"revision {r}: difference [%]"] + 1e-9).all()
    # two weathers, two sets of runs (not one loaded twice)
    assert not np.allclose(t["revision 1: difference [%]"], t["revision 2: difference [%]"])
    assert (t["same verdict"] == (t["revision 1: verdict"] == t["revision 2: verdict"])).all()
    said = ex.evidence_summary("weather_revision", t)
    assert said.startswith("Under revision 1 and revision 2 of the weather generator") and "of the 5 headline" in said
    with pytest.raises(ValueError, match="only must name some of profile 'smoke'"):
        ex.record_evidence(dataclasses.replace(smoke, reference=dataclasses.replace(smoke.reference, target_stride=1)),
                           root=store, progress=False, only=("reference_targets",))  # every target: nothing to measure
    with pytest.raises(ValueError, match="already uses the generator's latest revision"):
        ex.weather_revision_evidence(dataclasses.replace(smoke, weather_revision=2))


def test_a_profile_without_measured_reductions_is_refused(store):
    latest = dataclasses.replace(ex.get_profile("paper"), weather_revision=2)  # the paper's protocol, latest weather
    with pytest.raises(ValueError, match="no reduction with a measured evidence"):
        ex.record_evidence(latest, root=store)
    with pytest.raises(ValueError, match="unknown evidence table 'x'"):
        ex.evidence_summary("x", None)


def test_the_committed_evidence_still_matches_its_profile():
    """The quick profile's reductions are kept on the evidence committed with them; a change of its
    settings must come with a new recording (vexcite evidence --profile quick), never by accident."""
    quick = ex.get_profile("quick")
    b = ex.load_evidence(quick)
    assert b is not None, "data/evidence/quick is missing: record it with vexcite evidence --profile quick"
    assert b.stale_reason is None, f"data/evidence/quick is stale: {b.stale_reason}"
    assert set(b.tables) == set(ex.evidence_tables(quick)) == {"mlp_iterations", "reference_targets", "weather_revision"}
    assert b.manifest["reduced"] == {"mlp_iterations": quick.mpc.mlp.gradient.iterations,
                                     "reference_target_stride": quick.reference.target_stride,
                                     "weather_revision": quick.weather_revision}
    t = b.tables["mlp_iterations"]
    assert len(t) == 7 and "the same under both" in ex.evidence_summary("mlp_iterations", t)
    r = b.tables["reference_targets"]
    said = ex.evidence_summary("reference_targets", r)
    assert said.count("within 2 % yes, same order yes") == 2, said
    w = b.tables["weather_revision"]
    assert len(w) == 5 and "headline verdicts are the same" in ex.evidence_summary("weather_revision", w)


def test_the_reproducibility_page_shows_the_quick_evidence(store):
    """Chapter 99 of the quick profile computes nothing: executed against an empty store it shows the
    committed evidence, each table with its sentence, as a reader of the quick book sees it."""
    from vexcite import cli

    nb = cli.run_notebooks("quick", build_dir=store / "build", only=["99_reproducibility"], progress=False)[0]
    outputs = [o for c in json.loads(nb.read_text())["cells"] for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    shown = "".join("".join(o.get("data", {}).get(k, "")) for o in outputs for k in ("text/markdown", "text/html"))
    assert "Evidence recorded with profile `quick`" in shown
    assert "the order of the 7 controllers is the same under both iteration counts" in shown
    assert shown.count("within 2 % yes, same order yes") == 2
