"""The plan of work items and its executors: dependencies, retries, failures reported, bad settings refused."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

from vexcite.experiment.runs.executors import RayExecutor, SequentialExecutor, WorkItemsFailed
from vexcite.experiment.declarations import Resources, WorkItem
from vexcite.experiment.runs.work import check_plan, needed_items, work_items


def _write(profile, folder: str, name: str, after: tuple = ()) -> None:
    """A toy item: writes ``<folder>/<name>`` holding the profile's name (an item is called with the
    profile itself), after checking its inputs exist."""
    for a in after:
        assert (Path(folder) / a).is_file(), f"{name} ran before {a}"
    (Path(folder) / name).write_text(profile.name)


def _flaky(profile, folder: str) -> None:
    """Fails on its first call, succeeds on the second."""
    mark = Path(folder) / "tried"
    if not mark.exists():
        mark.write_text("1")
        raise OSError("a transient failure")
    (Path(folder) / "flaky").write_text(profile.name)


def _broken(profile) -> None:
    raise ValueError(f"item of {profile.name} is broken")


def _toy_plan(folder: Path) -> list[WorkItem]:
    w = functools.partial
    return [WorkItem("a", "g1", "01_x", w(_write, folder=str(folder), name="a")),
            WorkItem("flaky", "g1", "01_x", w(_flaky, folder=str(folder))),
            WorkItem("broken", "g2", "02_y", _broken),
            WorkItem("b", "g2", "02_y", w(_write, folder=str(folder), name="b", after=("a",)), after=("a",)),
            WorkItem("after broken", "g2", "02_y", w(_write, folder=str(folder), name="c"), after=("broken", "b")),
            WorkItem("after that", "g2", "02_y", w(_write, folder=str(folder), name="d"), after=("after broken",))]


def _check_report(e: WorkItemsFailed, folder: Path) -> None:
    status = {r.name: (r.status, r.attempts) for r in e.value.report.items}
    assert status == {"a": ("done", 1), "flaky": ("done", 2), "broken": ("failed", 2), "b": ("done", 1),
                      "after broken": ("skipped", 0), "after that": ("skipped", 0)}
    text = str(e.value)
    assert "broken: failed after 2 attempts: ValueError: item of smoke is broken" in text
    assert "flaky: done after 2 attempts" in text and "not started" in text and "after that" in text
    assert (folder / "a").read_text() == "smoke" and (folder / "flaky").is_file() and (folder / "b").is_file()
    assert not (folder / "c").exists() and not (folder / "d").exists()


def test_sequential_executor_retries_reports_and_skips_dependents(tmp_path):
    with pytest.raises(WorkItemsFailed) as e:
        SequentialExecutor().run(_toy_plan(tmp_path), "smoke", progress=False)
    _check_report(e, tmp_path)


def test_ray_executor_retries_reports_and_skips_dependents(tmp_path):
    ray = pytest.importorskip("ray", reason="the Ray executor needs ray (pip install 'vexcite[ray]')")
    import sys

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the toy items live in this test file
    with pytest.raises(WorkItemsFailed) as e:
        RayExecutor(num_cpus=2, num_gpus=0).run(_toy_plan(tmp_path), "smoke", progress=False)
    _check_report(e, tmp_path)


def test_plans_are_checked():
    item = WorkItem("a", "g", "01_x", _broken)
    with pytest.raises(ValueError, match="'a' appears twice"):
        check_plan([item, item])
    with pytest.raises(ValueError, match=r"'b' depends on \['c'\]"):
        check_plan([item, WorkItem("b", "g", "01_x", _broken, after=("c",))])
    with pytest.raises(TypeError, match="WorkItems"):
        check_plan(["a"])
    with pytest.raises(ValueError, match="cpus must be"):
        Resources(cpus=0)
    with pytest.raises(TypeError, match="cpus must be a real number"):
        Resources(cpus=True)
    with pytest.raises(ValueError, match="memory_gib must be"):
        Resources(memory_gib=float("inf"))
    with pytest.raises(TypeError, match="after must be a tuple of item names"):
        WorkItem("a", "g", "01_x", _broken, after="b")
    with pytest.raises(TypeError, match="gpu must be True or False"):
        Resources(gpu=1)
    with pytest.raises(ValueError, match="memory_gib"):
        Resources(memory_gib=-1)
    with pytest.raises(ValueError, match="attempts must be a whole number"):
        SequentialExecutor(attempts=0)
    with pytest.raises(ValueError, match="num_cpus sizes a local cluster"):
        RayExecutor(address="auto", num_cpus=2)
    with pytest.raises(ValueError, match="num_gpus must be None or a whole number"):
        RayExecutor(num_gpus=-1)
    with pytest.raises(ValueError, match="address must be None"):
        RayExecutor(address="")
    with pytest.raises(ValueError, match="torch_threads must be None"):
        RayExecutor(torch_threads=0)


def test_the_profiles_plan():
    """Every chapter with expensive work has items; a chapter's items come with what they depend on."""
    items = work_items("quick", with_reference=True)
    chapters = {it.chapter for it in items}
    assert {"02_excitation_and_source_data", "03_pretraining", "04_mpc", "05_zero_shot_mpc", "08_appendix",
            "10_beyond_the_paper", "11_reference_simulator", "12_inhabited_house"} <= chapters
    assert "11_reference_simulator" not in {it.chapter for it in work_items("quick", with_reference=False)}
    only = needed_items(items, ["05_zero_shot_mpc"])
    names = [it.name for it in only]
    assert "zero-shot evaluation" in names and "train mlp (stacked)" in names and "source datasets" in names
    assert "levers" not in names and "ten weeks" not in names
    check_plan(only)
    # chapter 10's levers read the MLP-ramp loops of chapter 4's batch: they come after it
    levers = next(it for it in items if it.name == "levers")
    assert "neural MPC mlp" in levers.after
    import dataclasses

    from vexcite.experiment import get_profile

    # a plan of a profile on typical-year files: the same work, which the executor runs with that profile
    on_files = dataclasses.replace(get_profile("quick"), weather_dir="/any/folder")
    assert [it.name for it in work_items(on_files, with_reference=True)] == [it.name for it in items]


def test_the_data_scale_strides_as_items():
    """Stride 1 shares the levers' models and loops, so it runs after them; the other strides need only
    the source datasets, so a part of the study can run (and be recorded) without the levers."""
    from vexcite.experiment.stages.data_scale import data_scale_item

    items = {it.name: it for it in work_items("paper-mlp", with_reference=False)}
    assert items[data_scale_item(1)].after == ("levers",)
    for s in (16, 8, 4, 2):
        assert items[data_scale_item(s)].after == ("source datasets",)
    part = [it.name for it in needed_items(list(items.values()), names=[data_scale_item(16), "closed loop oracle"])]
    assert part == ["source datasets", "closed loop oracle", data_scale_item(16)]
    assert data_scale_item(1) == "data scale: every window" and data_scale_item(8) == "data scale: every 8th window"
    with pytest.raises(ValueError, match="names \\['data scale: every 3th window'\\] are not items"):
        needed_items(list(items.values()), names=[data_scale_item(3)])


def test_cli_refuses_an_address_without_ray(capsys):
    from vexcite import cli

    with pytest.raises(SystemExit):
        cli.main(["run", "--profile", "smoke", "--address", "auto"])
    assert "--address names a Ray cluster" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["run", "--profile", "smoke", "--executor", "dask"])
    assert "invalid choice: 'dask'" in capsys.readouterr().err


def test_cli_refuses_a_part_of_chapter_10_it_cannot_record(capsys):
    """``vexcite record --levers`` names configurations of the profile's chapter 10, and records a
    part of chapter 10 only (checked before anything is computed)."""
    from vexcite import cli

    for argv, msg in ((["--levers", "no such lever"], "chapter-10 configurations"),
                      (["--levers", "mixed schemes", "--chapters", "05"], "leave out --chapters"),
                      (["--levers", "mixed schemes", "--data-scale", "16"], "one after the other"),
                      (["--levers", "mixed schemes", "--executor", "ray"], "leave out --executor ray")):
        with pytest.raises(SystemExit):
            cli.main(["record", "--profile", "paper-mlp", *argv])
        assert msg in capsys.readouterr().err


def test_cli_refuses_a_selection_of_no_chapter(capsys, tmp_path, monkeypatch):
    """``--only`` and ``--chapters`` that name no chapter stop with a message and a non-zero exit
    before anything runs, never a silent success."""
    from vexcite import cli

    monkeypatch.setenv("VEXCITE_ARTIFACTS", str(tmp_path / "artifacts"))
    for argv, msg in ((["run", "--profile", "smoke", "--only", "no-such-chapter"], "selects no chapter"),
                      (["record", "--profile", "smoke", "--chapters", "42"], "name none of the recorded chapters")):
        with pytest.raises(SystemExit) as stop:
            cli.main([*argv, "--build-dir", str(tmp_path / "build")])
        assert stop.value.code != 0 and msg in capsys.readouterr().err
    assert not (tmp_path / "artifacts").exists()  # nothing ran
