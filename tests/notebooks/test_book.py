"""The book as a reader sees it: every notebook executed with the smoke profile by papermill, the
book rendered by Jupyter Book, and the built pages opened in headless Chromium, checking that the
figures, tables and rendered math are on the page."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from vexcite import cli
from vexcite.builda import builda_folder

pytestmark = pytest.mark.slow  # the smoke book: minutes; `pytest -m "not slow"` skips it

ROOT = Path(__file__).resolve().parents[2]
#: figures (PNG outputs) and tables each chapter must show at least
EXPECTED = {
    "01_simulation_environment": {"figures": 5, "tables": 7,
                                  "says": "City-statistics within their tolerance",
                                  "artifacts": ["ch01_reference_check.csv", "table1_buildings.csv", "ch01_weather_realism.csv",
                                                "ch01_fmu_parity.csv", "ch01_fmu_parity.png", "fmu/building_A.fmu",
                                                "ch01_weather_deviation.csv", "ch01_step_response.png",
                                                "ch01_nominal_power.png", "ch01_weather_check.png",
                                                "ch01_january_trajectories.png",
                                                "population_sources.csv", "population_targets.csv"]},
    "02_excitation_and_source_data": {"figures": 2, "tables": 2,
                                      "artifacts": ["fig3_excitation_signals.png", "ch02_coverage.png",
                                                    "ch02_coverage.csv"]},
    "03_pretraining": {"figures": 2, "tables": 3,
                       "artifacts": ["appendixA_hyperparameters.csv", "ch03_training_summary.csv",
                                     "ch03_response_test.csv", "ch03_learning_curves.png",
                                     "ch03_response_test.png"]},
    "04_mpc": {"figures": 1, "tables": 2,
               "artifacts": ["table2_comfort_band.csv", "ch04_closed_loop_costs.csv", "fig7_trajectories.png"]},
    "05_zero_shot_mpc": {"figures": 1, "tables": 1,
                         "artifacts": ["table3_generalized_models.csv", "fig4_cost_boxplots.png",
                                       "ch05_per_target.csv"]},
    "06_accuracy_paradox": {"figures": 1, "tables": 1,
                            "artifacts": ["fig5_accuracy_vs_cost.png", "ch06_prediction_gap.csv"]},
    "07_benchmarks": {"figures": 1, "tables": 2,
                      "artifacts": ["table4_benchmarks.csv", "ch07_improvements.csv",
                                    "fig6_discomfort_vs_heating.png"]},
    "08_appendix": {"figures": 2, "tables": 4,
                    "artifacts": ["appendixB_weights.csv", "appendixC_buildings.csv", "appendixD_linear_mae.csv",
                                  "appendixE_weekly.csv", "appendixD_mae.png", "appendixE_weekly.png"]},
    "09_performance": {"figures": 0, "tables": 3,
                       "artifacts": ["ch09_simulation.csv", "ch09_training.csv", "ch09_mpc_time.csv"]},
    "10_beyond_the_paper": {"figures": 2, "tables": 3, "says": "trained in one, run in the other",
                            "artifacts": ["ch10_levers.csv", "ch10_gap_to_oracle.png", "ch10_per_target.csv",
                                          "ch10_architectures.csv", "ch10_data_scale.csv", "ch10_data_scale.png"]},
    "12_inhabited_house": {"figures": 3, "tables": 2,
                           "artifacts": ["ch12_households.csv", "ch12_households.png", "ch12_forecast_errors.png",
                                         "ch12_per_target.csv", "ch12_scenarios.csv", "ch12_cost_vs_uncertainty.png"],
                           "says": "Perfect information is no bound"},
    # the reductions, then the build's chapter times and stage times (from the stage log the build wrote)
    "99_reproducibility": {"figures": 0, "tables": 3, "artifacts": ["reproducibility_reductions.csv"],
                           "says": "minutes in all"},
}
#: chapter 11 runs the reference FMU where a BuilDa folder is named, and otherwise says how to get it
HAS_BUILDA = builda_folder() is not None
EXPECTED["11_reference_simulator"] = (
    {"figures": 1, "tables": 2, "artifacts": ["ch11_mapping_check.csv", "ch11_plants.csv", "ch11_per_target.csv",
                                             "ch11_trajectories.png"]}
    if HAS_BUILDA else {"figures": 0, "tables": 0, "artifacts": [], "says": "VEXCITE_BUILDA"})
#: chapters with equations: their math must be rendered by the vendored MathJax
MATH = {"01_simulation_environment", "02_excitation_and_source_data", "03_pretraining", "04_mpc",
        "05_zero_shot_mpc", "07_benchmarks", "08_appendix", "10_beyond_the_paper"}
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def test_every_chapter_is_expected():
    names = [p.stem for p in cli.chapter_sources(ROOT)]
    assert names and set(names) == set(EXPECTED)


def test_executed_notebooks_have_outputs_and_no_errors(built):
    for name in EXPECTED:
        d = json.loads((built["src"] / "notebooks" / f"{name}.ipynb").read_text())
        outs = [o for c in d["cells"] if c["cell_type"] == "code" for o in c.get("outputs", [])]
        assert not [o for o in outs if o.get("output_type") == "error"]
        pngs = [o for o in outs if "image/png" in o.get("data", {})]
        assert len(pngs) >= EXPECTED[name]["figures"]
        # papermill injected the profile; neither parameters cell reaches the page
        tagged = [c.get("metadata", {}).get("tags", []) for c in d["cells"]]
        assert any("injected-parameters" in t for t in tagged)
        assert all("remove-cell" in t for t in tagged if "parameters" in t or "injected-parameters" in t)
        # progress bars and warnings went to the terminal, not into the chapter
        streams = "".join("".join(o.get("text", "")) for o in outs if o.get("output_type") == "stream")
        assert "it/s]" not in streams and "epoch/s" not in streams and "step/s" not in streams, name
        assert "Warning:" not in streams, f"{name} shows a warning to the reader: {streams[:300]}"


def test_artifacts_written(built):
    for name, exp in EXPECTED.items():
        for a in exp["artifacts"]:
            f = built["artifacts"] / a
            assert f.is_file() and f.stat().st_size > 40, a
    assert not list(built["artifacts"].glob(".*.tmp"))


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.tables, self.math = [], 0, 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        elif tag == "table":
            self.tables += 1
        elif tag == "mjx-container":
            self.math += 1


def _chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("headless Chromium is required for the book tests: `make test` installs it "
                    "(apt-get install -y chromium)")
    return exe


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_chapter_page_in_headless_chromium(built, name, tmp_path):
    page = built["html"] / "notebooks" / f"{name}.html"
    assert page.is_file()
    cmd = [_chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}",
           "--virtual-time-budget=10000", "--dump-dom", page.as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout
    p = _Page()
    p.feed(dom)
    figs = [s for s in p.imgs if "_images/" in s and s.endswith(".png")]
    assert len(figs) >= EXPECTED[name]["figures"], figs
    for s in figs:
        f = (page.parent / s).resolve()
        assert f.is_file() and f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", s
    assert p.tables >= EXPECTED[name]["tables"]
    if name in MATH:
        assert p.math > 0, "MathJax did not render (is book/_static/mathjax vendored?)"
    # the page says which profile produced it, once, and shows no parameters cell
    text = re.sub(r"\s+", " ", re.sub("<[^>]+>", " ", dom))
    assert re.search(r"profile\s+smoke", text, re.IGNORECASE)
    assert not re.search(r"profile\s*=\s*[\"']", text), "a parameters cell is on the page"
    if "says" in EXPECTED[name]:
        assert EXPECTED[name]["says"] in text
    # and takes a screenshot a person could look at
    shot = tmp_path / "page.png"
    subprocess.run([_chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile2'}",
                    "--virtual-time-budget=10000", "--window-size=1280,2400",
                    f"--screenshot={shot}", page.as_uri()], capture_output=True, timeout=120, check=True)
    assert shot.stat().st_size > 50_000


def test_index_redirects_to_intro(built):
    idx = (built["html"] / "index.html").read_text()
    assert "book/intro.html" in idx


@pytest.mark.parametrize("value,msg", [(3, "profile must be a string"), ("nope", "unknown profile")])
def test_bad_profile_parameter_through_papermill(value, msg, tmp_path):
    import papermill as pm

    source = cli.chapter_sources(ROOT)[0]
    with pytest.raises(pm.PapermillExecutionError, match=msg):
        pm.execute_notebook(cli.chapter_notebook(source), str(tmp_path / "out.ipynb"), parameters={"profile": value},
                            kernel_name="python3", progress_bar=False, cwd=str(source.parent))
