"""Display labels are written once: the code and the chapters find rows through typed names.

Every label a table shows for a controller, a lever or a row of the paper's tables is a string
literal in exactly one place of ``src/`` and in no chapter's code: the chapters and the stages refer
to it through its constant (``ex.PAPER_ROWS.linear``, ``ex.PAPER_FAITHFUL``, ``BaselineSpec("pi").label``).
"""

from __future__ import annotations

import ast
from collections import Counter
from pathlib import Path

import jupytext
import pytest

from vexcite import experiment as ex
from vexcite.experiment.stages import inhabited, reference

ROOT = Path(__file__).resolve().parents[1]


def _labels() -> set[str]:
    rows = ex.PAPER_ROWS
    return {*(getattr(rows, f) for f in rows.__dataclass_fields__), *ex.BASELINE_LABELS.values(),
            *(lv.name for lv in ex.default_levers()), ex.LSTM_AS_IT_IS, ex.TRANSFORMER_FAITHFUL, ex.CAUSAL_TRANSFORMER,
            inhabited.ORACLE_PERFECT, inhabited.ORACLE_SAME, *reference.PLANT_LABELS}


def _string_literals(tree: ast.AST) -> list[str]:
    """Every string constant of a module, docstrings left out (prose may name a row)."""
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    return [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            and id(n) not in docs]


def _source_literals() -> Counter:
    out: Counter = Counter()
    for f in (ROOT / "src" / "vexcite").rglob("*.py"):
        out.update(_string_literals(ast.parse(f.read_text())))
    return out


def _chapter_literals() -> dict[str, Counter]:
    out = {}
    for md in sorted((ROOT / "notebooks").glob("*.md")):
        nb = jupytext.read(md, fmt="md:myst")
        found: Counter = Counter()
        for cell in nb.cells:
            if cell.cell_type == "code":
                code = "\n".join(line for line in cell.source.splitlines() if not line.lstrip().startswith(("%", "!")))
                found.update(_string_literals(ast.parse(code)))
        out[md.stem] = found
    return out


def test_every_display_label_is_written_once_in_the_library():
    labels = _labels()
    assert len(labels) > 25  # the paper's rows, the baselines, chapter 10's levers and rows, chapters 11 and 12
    counts = _source_literals()
    assert {lab: counts[lab] for lab in labels if counts[lab] != 1} == {}


def test_no_chapter_spells_a_display_label():
    # chapters 1 and 9 head a column of their own tables "reference FMU" (not a row of chapter 11's plants)
    labels = _labels() - set(reference.PLANT_LABELS)
    spelled = {ch: sorted(lab for lab in labels if found[lab]) for ch, found in _chapter_literals().items()}
    assert {ch: labs for ch, labs in spelled.items() if labs} == {}


@pytest.mark.parametrize("kind", ["pi", "oracle", "linear", "standard"])
def test_a_baseline_is_found_by_its_kind_and_shown_by_its_label(kind):
    spec = ex.BaselineSpec(kind)
    assert spec.label == ex.BASELINE_LABELS[kind] and ex.controller_spec(kind) == spec
    assert ex.PAPER_ROWS.versus(ex.PAPER_ROWS.mlp_ramp, ex.PAPER_ROWS.pi) == "MLP - Ramp vs PI controller"


def test_counts_read_as_english_ordinals():
    from vexcite.experiment import ordinal

    assert [ordinal(n) for n in (1, 2, 3, 4, 11, 12, 13, 21, 22, 23, 101, 111, 112)] == [
        "1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "23rd", "101st", "111th", "112th"]
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="ordinal takes an integer >= 1"):
            ordinal(bad)
