"""Each chapter has one source, a jupytext MyST file: it parses, it is in jupytext's own form (so an
edit in JupyterLab and one in a text editor give the same file), it carries no outputs, and any
notebook copy beside it (a JupyterLab pairing) holds the same cells. Fast: nothing is executed."""

from __future__ import annotations

import subprocess
from pathlib import Path

import jupytext
import nbformat
import pytest

from vexcite import cli

ROOT = Path(__file__).resolve().parents[1]
SOURCES = cli.chapter_sources(ROOT)


def test_every_chapter_in_the_toc_has_its_source():
    assert SOURCES, "no chapters found in _toc.yml"
    missing = [str(s.relative_to(ROOT)) for s in SOURCES if not s.is_file()]
    assert not missing
    on_disk = {p.stem for p in (ROOT / "notebooks").glob("*.md")}
    assert on_disk == {s.stem for s in SOURCES}, "a chapter source is not in _toc.yml (or the reverse)"


@pytest.mark.parametrize("source", SOURCES, ids=[s.stem for s in SOURCES])
def test_source_is_a_canonical_myst_notebook(source):
    text = source.read_text()
    assert text.startswith("---\njupytext:") and "format_name: myst" in text.split("---")[1]
    nb = cli.chapter_notebook(source)
    nbformat.validate(nb)
    # jupytext writes back exactly what is committed (headers' version line aside)
    again = jupytext.writes(nb, fmt="md:myst")
    strip = lambda t: "\n".join(ln for ln in t.splitlines() if "jupytext_version" not in ln)  # noqa: E731
    assert strip(again) == strip(text), f"{source.name} is not in jupytext's form: run `jupytext --to myst` on it"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and "import" in code[0].source, "the first code cell holds the imports"
    params = [c for c in code if "parameters" in c.metadata.get("tags", [])]
    assert len(params) == 1, "exactly one cell tagged `parameters` (papermill)"
    assert params[0].source.strip() == ('profile = "quick"\nweather_dir = None  # a folder of typical-year weather '
                                        'files instead of generated weather')
    assert all(not c.get("outputs") for c in code)


def test_no_notebook_is_committed_and_local_pairs_are_in_sync():
    tracked = subprocess.run(["git", "ls-files", "notebooks/*.ipynb"], cwd=ROOT, capture_output=True,
                             text=True).stdout.split()
    assert not tracked, f"chapters are committed as MyST text only, found notebooks: {tracked}"
    for ipynb in (ROOT / "notebooks").glob("*.ipynb"):
        source = ipynb.with_suffix(".md")
        paired = nbformat.read(ipynb, as_version=4)
        mine = cli.chapter_notebook(source)
        cells = lambda nb: [(c.cell_type, c.source.strip()) for c in nb.cells]  # noqa: E731
        assert cells(paired) == cells(mine), f"{ipynb.name} is out of sync with {source.name}"
