"""The stage log: chapter and stage times of every run, the machine, the last build and estimates."""

import pytest

from vexcite import experiment as ex, progress
from vexcite.experiment import timing


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path / "artifacts"))
    monkeypatch.setenv(progress.STAGE_LOG_ENV, str(ex.artifact_dir("smoke") / timing.STAGE_LOG))
    return tmp_path


def _chapter(monkeypatch, name: str, stages: list[str], status: str = "done", seconds: float = 1.0,
             run_id: str | None = None):
    """What ``vexcite run`` logs for one chapter: the kernel's stages, then the chapter's end."""
    monkeypatch.setenv(progress.CHAPTER_ENV, name)
    if run_id:
        monkeypatch.setenv(progress.RUN_ID_ENV, run_id)
    for s in stages:
        with progress.stage(s):
            pass
    timing.log_chapter("smoke", name, seconds, status, run_id)


def test_latest_build_keeps_each_chapters_last_run_with_its_stages(store, monkeypatch):
    first = timing.log_run("smoke")
    assert first["run"]["fresh"] is True  # nothing of the profile in the store yet
    assert first["run"]["machine"]["cores"] >= 1 and first["run"]["machine"]["torch_threads"] >= 1
    _chapter(monkeypatch, "01_simulation", ["simulate"], seconds=60.0)
    _chapter(monkeypatch, "03_pretraining", ["train 4 mlp models"], status="interrupted", seconds=30.0)
    (ex.artifact_dir("smoke") / "population_sources.csv").write_text("id\n")  # the store is no longer empty
    second = timing.log_run("smoke")
    assert second["run"]["fresh"] is False
    _chapter(monkeypatch, "03_pretraining", ["train 4 mlp models", "response test"], seconds=600.0)

    bt = timing.latest_build("smoke")
    assert list(bt.chapters.chapter) == ["01_simulation", "03_pretraining"]
    ch = bt.chapters.set_index("chapter")
    assert ch.loc["03_pretraining", "seconds"] == 600.0 and ch.loc["03_pretraining", "status"] == "done"
    assert bool(ch.loc["01_simulation", "fresh"]) and not bool(ch.loc["03_pretraining", "fresh"])
    stages = bt.stages[bt.stages.chapter == "03_pretraining"]
    assert list(stages.stage) == ["train 4 mlp models", "response test"]  # the last run's only
    assert bt.seconds() == {"01_simulation": 60.0, "03_pretraining": 600.0}
    # the stage sums count every piece, the interrupted one too
    sums = {r["stage"]: r for r in timing.stage_seconds("smoke")}
    assert sums["train 4 mlp models"]["pieces"] == 2
    assert [pc["fresh"] for pc in timing.run_pieces("smoke")] == [True, False]


def test_estimate_sums_the_last_build_and_names_the_chapters_without_a_time():
    seconds, unknown = timing.estimate(["01", "02", "03"], {"01": 60.0, "03": 240.0})
    assert seconds == 300.0 and unknown == ["02"]
    assert timing.estimate([], {}) == (0.0, [])


def test_log_chapter_rejects_an_unknown_status(store):
    with pytest.raises(ValueError, match="status must be 'done', 'failed' or 'interrupted', got 'ok'"):
        timing.log_chapter("smoke", "01_simulation", 1.0, "ok")


def test_reference_times_need_a_complete_fresh_build_and_scale_with_the_calibration(store, monkeypatch):
    chapters = ["01_simulation", "03_pretraining"]
    timing.log_run("smoke")
    _chapter(monkeypatch, "01_simulation", ["simulate"], seconds=60.0)
    with pytest.raises(ValueError, match=r"did not finish chapters \['03_pretraining'\]"):
        timing.save_reference_times("smoke", chapters, root=store)
    _chapter(monkeypatch, "03_pretraining", ["train"], seconds=600.0)
    path = timing.save_reference_times("smoke", chapters, root=store)
    ref = timing.reference_times("smoke", root=store)
    assert path.is_file() and ref.chapters == {"01_simulation": 60.0, "03_pretraining": 600.0}
    assert ref.calibration["total"] > 0 and ref.machine["cores"] >= 1
    twice = {"total": 2 * ref.calibration["total"]}
    assert ref.scaled(twice) == pytest.approx({"01_simulation": 120.0, "03_pretraining": 1200.0})
    assert timing.reference_times("quick", root=store) is None
    # a chapter rerun with its results in the store is no reference
    (ex.artifact_dir("smoke") / "population_sources.csv").write_text("id\n")
    timing.log_run("smoke")
    _chapter(monkeypatch, "03_pretraining", [], seconds=2.0)
    with pytest.raises(ValueError, match="need a build from an empty store"):
        timing.save_reference_times("smoke", chapters, root=store)


def test_a_build_whose_work_ran_first_is_no_reference(tmp_path, monkeypatch):
    """With an executor (e.g. --executor ray) the chapters only read the store: their times are no reference."""
    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path / "artifacts"))
    monkeypatch.setenv(progress.STAGE_LOG_ENV, str(ex.artifact_dir("smoke") / timing.STAGE_LOG))
    run = timing.log_run("smoke", work_first=True)["run"]
    assert run["fresh"] is True and run["work_first"] is True
    assert "work_first" not in timing.log_run("quick")["run"]
    for c in ("01_simulation", "03_pretraining"):
        _chapter(monkeypatch, c, [], seconds=2.0, run_id=run["id"])
    with pytest.raises(ValueError, match="ran its work items first"):
        timing.save_reference_times("smoke", ["01_simulation", "03_pretraining"], root=tmp_path)
    # nor a base for a later build's estimate: it keeps the times of the last build that computed
    earlier = timing.log_run("smoke")["run"]["id"]
    _chapter(monkeypatch, "01_simulation", [], seconds=40.0, run_id=earlier)
    later = timing.log_run("smoke", work_first=True)["run"]["id"]
    _chapter(monkeypatch, "01_simulation", [], seconds=1.0, run_id=later)
    bt = timing.latest_build("smoke")
    assert bt.seconds()["01_simulation"] == 40.0 and "03_pretraining" not in bt.seconds()
    assert bt.chapters.set_index("chapter").loc["01_simulation", "seconds"] == 1.0  # still the latest run shown


def test_stages_and_chapters_are_matched_to_their_run_by_id(store, monkeypatch):
    """Two runs logging at once (e.g. two chapters run side by side): each chapter gets its own run's
    stages and machine; an interrupted last attempt keeps the earlier finished time for estimates."""
    a = timing.log_run("smoke")["run"]["id"]
    (ex.artifact_dir("smoke") / "population_sources.csv").write_text("id\n")
    b = timing.log_run("smoke")["run"]["id"]
    monkeypatch.setenv(progress.CHAPTER_ENV, "03_pretraining")
    monkeypatch.setenv(progress.RUN_ID_ENV, a)
    with progress.stage("train"):  # run a's stage, logged after run b started
        pass
    _chapter(monkeypatch, "10_beyond_the_paper", ["levers"], seconds=50.0, run_id=b)
    timing.log_chapter("smoke", "03_pretraining", 300.0, "done", a)
    bt = timing.latest_build("smoke")
    ch = bt.chapters.set_index("chapter")
    assert ch.loc["03_pretraining", "run_id"] == a and bool(ch.loc["03_pretraining", "fresh"])
    assert ch.loc["10_beyond_the_paper", "run_id"] == b and not bool(ch.loc["10_beyond_the_paper", "fresh"])
    assert list(bt.stages[bt.stages.chapter == "03_pretraining"].stage) == ["train"]
    assert list(bt.stages[bt.stages.chapter == "10_beyond_the_paper"].stage) == ["levers"]
    _chapter(monkeypatch, "03_pretraining", [], status="interrupted", seconds=5.0, run_id=b)
    bt = timing.latest_build("smoke")
    assert bt.chapters.set_index("chapter").loc["03_pretraining", "status"] == "interrupted"
    assert bt.seconds() == {"03_pretraining": 300.0, "10_beyond_the_paper": 50.0}
