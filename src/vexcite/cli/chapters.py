"""The book's chapters: the sources ``_toc.yml`` lists, their notebooks, and what a run names of them."""

from __future__ import annotations

from pathlib import Path

__all__ = ["project_root", "chapter_sources", "chapter_notebook", "hide_parameter_cells", "format_seconds",
           "NothingSelected"]


def project_root() -> Path:
    """The repository root (:func:`vexcite.experiment.store.repo_root`), imported when first needed so
    that ``vexcite --help`` does not load the experiment and torch."""
    from vexcite.experiment.store import repo_root

    return repo_root()


class NothingSelected(ValueError):
    """A selection of chapters (``--only``, ``--chapters``) that names none of them."""


def chapter_sources(root: Path | None = None) -> list[Path]:
    """The chapters listed in ``_toc.yml``, in reading order: their jupytext MyST sources
    ``notebooks/NN_*.md``."""
    import yaml

    root = root or project_root()
    toc = yaml.safe_load((root / "_toc.yml").read_text())
    files: list[str] = []

    def walk(node):
        if isinstance(node, dict):
            f = node.get("file")
            if isinstance(f, str) and f.startswith("notebooks/"):
                files.append(f)
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(toc)
    return [root / (str(Path(f).with_suffix("")) + ".md") for f in files]


def chapter_notebook(source: Path):
    """The notebook (``nbformat.NotebookNode``, no outputs) that a chapter's MyST source holds."""
    import jupytext

    return jupytext.read(source, fmt="md:myst")


def hide_parameter_cells(nb) -> None:
    """Keep the ``parameters`` cell and papermill's injected copy out of the rendered page."""
    for cell in nb.cells:
        tags = cell.get("metadata", {}).get("tags", [])
        if ("parameters" in tags or "injected-parameters" in tags) and "remove-cell" not in tags:
            cell.metadata["tags"] = [*tags, "remove-cell"]


def format_seconds(seconds: float) -> str:
    """``"3 min 07 s"`` (or ``"42 s"``) for a time in seconds."""
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


