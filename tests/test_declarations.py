"""Chapters declare their work and their recorded tables where their stages are defined.

A throw-away chapter 13 is added the way the README's walk-through says (a notebook, a stage module,
a line in ``_toc.yml``, nothing else) and the work plan, the recorded tables and the command line's
chapter list all find it.
"""

from __future__ import annotations

import sys
import textwrap

import pytest

import vexcite.experiment.stages as stages
from vexcite.cli.chapters import chapter_sources
from vexcite.experiment import declarations
from vexcite.experiment.declarations import Chapter, PlanContext, RecordedTable, Resources, WorkItem
from vexcite.experiment.runs.recorded import recorded_chapters, recorded_table, table_part
from vexcite.experiment.runs.work import needed_items, work_items
from vexcite.experiment.store import repo_root

STAGE_MODULE = '''
"""Stages of chapter 13 (a test's throw-away chapter)."""
import functools

from vexcite.experiment.declarations import Chapter, RecordedTable
from vexcite.experiment.stages.loops import closed_loop, closed_loop_item

CH13 = Chapter("13_throwaway", group="13 throw-away", tables=(RecordedTable("ch13_costs"),))


def pi_twice(profile, progress=False):
    return closed_loop(profile, "pi", progress=progress)


@CH13.declares_work
def _work(p, context):
    return [CH13.item("pi again", functools.partial(pi_twice), [closed_loop_item("pi")], cpus=0.5)]
'''


@pytest.fixture
def isolated_registry(monkeypatch):
    """The declarations as they are, restored after the test (a chapter the test declares is forgotten)."""
    declared = stages.declared_chapters()  # every real chapter registered first
    monkeypatch.setattr(declarations, "_CHAPTERS", dict(declarations._CHAPTERS))
    monkeypatch.setattr(declarations, "_WORK", {k: list(v) for k, v in declarations._WORK.items()})
    yield declared
    sys.modules.pop("vexcite.experiment.stages.throwaway", None)


def test_a_new_chapter_touches_its_notebook_its_stage_module_and_the_toc(tmp_path, monkeypatch, isolated_registry):
    before = [it.name for it in work_items("smoke", with_reference=False)]
    # 1. its stage module, in a folder of the stages package (found without being listed anywhere)
    folder = tmp_path / "stages"
    folder.mkdir()
    (folder / "throwaway.py").write_text(textwrap.dedent(STAGE_MODULE))
    monkeypatch.setattr(stages, "__path__", [*stages.__path__, str(folder)])
    # 2. its notebook and 3. its line in _toc.yml (a copy of the project's table of contents)
    root = tmp_path / "project"
    (root / "notebooks").mkdir(parents=True)
    (root / "notebooks" / "13_throwaway.md").write_text("# Chapter 13\n")
    toc = (repo_root() / "_toc.yml").read_text()
    (root / "_toc.yml").write_text(toc.replace("      - file: notebooks/12_inhabited_house",
                                               "      - file: notebooks/12_inhabited_house\n"
                                               "      - file: notebooks/13_throwaway"))

    names = [c.name for c in stages.declared_chapters()]
    assert names[-1] == "13_throwaway" and names[:-1] == [c.name for c in isolated_registry]
    plan = work_items("smoke", with_reference=False)
    assert [it.name for it in plan] == [*before, "pi again"]
    new = plan[-1]
    assert (new.chapter, new.group, new.after, new.resources) == ("13_throwaway", "13 throw-away",
                                                                  ("closed loop pi",), Resources(cpus=0.5))
    assert [it.name for it in needed_items(plan, chapters=["13_throwaway"])] == ["closed loop pi", "pi again"]
    assert [t.name for t in recorded_chapters()["13_throwaway"]] == ["ch13_costs"]
    assert recorded_table("ch13_costs").computed_for(None) and table_part("ch13_costs") is None
    assert [s.name for s in chapter_sources(root)][-3:] == ["12_inhabited_house.md", "13_throwaway.md",
                                                           "99_reproducibility.md"]


def test_every_declared_chapter_is_a_chapter_of_the_book():
    book = {s.stem for s in chapter_sources(repo_root())}
    declared = [c.name for c in stages.declared_chapters()]
    assert declared == sorted(declared) and set(declared) <= book
    assert {"02_excitation_and_source_data", "03_pretraining", "04_mpc", "05_zero_shot_mpc", "08_appendix",
            "10_beyond_the_paper", "11_reference_simulator", "12_inhabited_house"} <= set(declared)
    # the chapters a recorded bundle keeps tables of, as before the declarations moved beside the stages
    assert {c: [t.name for t in ts] for c, ts in recorded_chapters().items()} == {
        "03_pretraining": ["ch03_training_summary", "ch03_training_per_seed", "ch03_response_test"],
        "05_zero_shot_mpc": ["table3_generalized_models", "ch05_per_target"],
        "07_benchmarks": ["table4_benchmarks", "ch07_improvements", "ch07_per_target"],
        "10_beyond_the_paper": ["ch10_levers", "ch10_per_target", "ch10_data_scale", "ch10_across_weathers"]}
    assert [t for t in ("ch10_levers", "ch10_per_target", "ch10_data_scale") if table_part(t) is None] == []


def test_declarations_refuse_what_they_cannot_use(isolated_registry):
    with pytest.raises(TypeError, match="name must be a non-empty string"):
        Chapter("", group="g")
    with pytest.raises(TypeError, match="tables must be a tuple of RecordedTable"):
        Chapter("13_x", group="g", tables=("ch13_costs",))
    Chapter("13_x", group="g")
    with pytest.raises(ValueError, match="declared twice"):
        Chapter("13_x", group="another group")
    ch = Chapter("13_y", group="g")

    @ch.declares_work
    def _wrong(p, context):
        return [WorkItem("x", "g", "05_zero_shot_mpc", print)]

    with pytest.raises(TypeError, match="WorkItems of chapter '13_y'"):
        ch.work(None, PlanContext())
    with pytest.raises(TypeError, match="declares_work decorates a function"):
        ch.declares_work("not a function")
    assert RecordedTable("t", computed_by=lambda p: False).computed_for(None) is False
