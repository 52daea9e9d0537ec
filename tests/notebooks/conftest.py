"""The smoke book, built once per test session (chapters executed by papermill, rendered by Jupyter
Book) into a temporary artifact store: the book tests read its pages, the executor tests compare
their artifacts with its store."""

from __future__ import annotations

import os

import pytest

from vexcite import cli


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """``{"html": rendered book, "src": executed sources, "artifacts": the smoke store's folder}``."""
    build = tmp_path_factory.mktemp("build")
    art = tmp_path_factory.mktemp("artifacts")
    old = os.environ.get("VEXCITE_ARTIFACTS")
    os.environ["VEXCITE_ARTIFACTS"] = str(art)
    try:
        html = cli.build_book("smoke", build_dir=build, strict=True)
    finally:
        if old is None:
            os.environ.pop("VEXCITE_ARTIFACTS", None)
        else:
            os.environ["VEXCITE_ARTIFACTS"] = old
    return {"html": html, "src": build / "smoke" / "src", "artifacts": art / "smoke"}
