"""Rendering the book: the executed chapters with the book's sources, Jupyter Book, vendored MathJax."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from vexcite.cli.chapters import chapter_sources, project_root
from vexcite.cli.runner import run_notebooks

__all__ = ["MATHJAX_VERSION", "ensure_mathjax", "build_book"]

#: the MathJax release vendored from npm for offline math
MATHJAX_VERSION = "3.2.2"


def ensure_mathjax(root: Path | None = None) -> Path:
    """Vendor MathJax 3 (npm package ``mathjax``) into ``book/_static/mathjax`` for offline math."""
    root = root or project_root()
    dest = root / "book" / "_static" / "mathjax"
    if (dest / "tex-mml-chtml.js").is_file():
        return dest
    npm = shutil.which("npm")
    if npm is None:
        raise RuntimeError("npm is needed once to vendor MathJax (npm pack mathjax); install Node.js/npm")
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([npm, "pack", f"mathjax@{MATHJAX_VERSION}", "--silent"], cwd=tmp, check=True,
                       stdout=subprocess.DEVNULL)
        tgz = next(Path(tmp).glob("mathjax-*.tgz"))
        shutil.unpack_archive(str(tgz), tmp)
        staging = dest.with_name(".mathjax.tmp")
        shutil.rmtree(staging, ignore_errors=True)
        shutil.copytree(Path(tmp) / "package" / "es5", staging)
        shutil.rmtree(dest, ignore_errors=True)
        os.replace(staging, dest)
    return dest


def build_book(profile, build_dir: Path | None = None, execute: bool = True,
               strict: bool = True, executor=None) -> Path:
    """Execute the notebooks (unless ``execute=False``; ``executor`` as for :func:`run_notebooks`)
    and render the book; returns the html dir."""
    from vexcite.experiment import get_profile

    p = get_profile(profile)
    root = project_root()
    build_dir = Path(build_dir or root / "_build") / p.name
    if execute:
        run_notebooks(p, build_dir.parent, executor=executor)
    ensure_mathjax(root)
    src = build_dir / "src"
    src.mkdir(parents=True, exist_ok=True)
    for f in ("_config.yml", "_toc.yml"):
        shutil.copy2(root / f, src / f)
    shutil.rmtree(src / "book", ignore_errors=True)
    shutil.copytree(root / "book", src / "book")
    missing = [c.stem for c in chapter_sources(root) if not (src / "notebooks" / f"{c.stem}.ipynb").is_file()]
    if missing:
        raise RuntimeError(f"executed notebooks missing for profile {p.name}: {missing}; run without --no-execute")
    jb = Path(sys.executable).with_name("jupyter-book")
    cmd = [str(jb) if jb.exists() else "jupyter-book", "build", str(src), "--builder", "html"]
    if strict:
        cmd += ["-W", "-n", "--keep-going"]
    print("[vexcite] " + " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    html = build_dir / "html"
    staging = build_dir / ".html.tmp"
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(src / "_build" / "html", staging)
    shutil.rmtree(html, ignore_errors=True)
    os.replace(staging, html)
    print(f"[vexcite] book for profile {p.name}: {html / 'index.html'}", flush=True)
    return html


