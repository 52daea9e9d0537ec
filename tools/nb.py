"""Write a notebook from a compact cell list (a helper for authors; notebooks are committed as .ipynb).

Usage in a script: ``write_notebook(path, [("md", "..."), ("code", "..."), ("params", "profile = 'quick'")])``.
"""

from __future__ import annotations

import nbformat


def write_notebook(path, cells):
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    out = []
    for kind, src in cells:
        src = src.strip("\n")
        if kind == "md":
            out.append(nbformat.v4.new_markdown_cell(src))
        elif kind == "params":
            c = nbformat.v4.new_code_cell(src)
            c.metadata["tags"] = ["parameters"]
            out.append(c)
        elif kind == "hide":  # code shown collapsed in the book (tag hide-input)
            c = nbformat.v4.new_code_cell(src)
            c.metadata["tags"] = ["hide-input"]
            out.append(c)
        else:
            out.append(nbformat.v4.new_code_cell(src))
    for i, c in enumerate(out):
        c["id"] = f"c{i:03d}"
    nb.cells = out
    nbformat.validate(nb)
    nbformat.write(nb, str(path))


def profile_cells():
    """The papermill parameters cell and the profile banner every chapter starts with."""
    return [("params", 'profile = "quick"'),
            ("code", "P = ex.get_profile(profile)\ndisplay(Markdown(ex.banner(P)))")]
