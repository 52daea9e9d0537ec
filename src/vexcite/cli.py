"""``vexcite`` command line: run the notebooks of a profile with papermill, build the book.

- ``vexcite run --profile quick``: executes every chapter notebook (in ``_toc.yml`` order) with
  papermill into ``_build/<profile>/src/notebooks/``;
- ``vexcite book --profile quick``: the same, then stages the book sources beside the executed
  notebooks and renders them with Jupyter Book into ``_build/<profile>/html`` (open ``index.html``).

Committed notebooks carry no outputs; the book always shows freshly executed copies.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["main", "run_notebooks", "build_book", "chapter_notebooks", "ensure_mathjax"]

MATHJAX_VERSION = "3.2.2"


def _root() -> Path:
    from vexcite.experiment import repo_root

    return repo_root()


def chapter_notebooks(root: Path | None = None) -> list[Path]:
    """The notebooks listed in ``_toc.yml``, in reading order."""
    import yaml

    root = root or _root()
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
    return [root / (f if f.endswith(".ipynb") else f + ".ipynb") for f in files]


def run_notebooks(profile: str, build_dir: Path | None = None, only: list[str] | None = None,
                  progress: bool = True) -> list[Path]:
    """Execute the chapter notebooks with papermill; returns the executed notebooks' paths."""
    import papermill as pm

    from vexcite.experiment import get_profile

    p = get_profile(profile)
    root = _root()
    build_dir = Path(build_dir or root / "_build") / p.name
    out_dir = build_dir / "src" / "notebooks"
    out_dir.mkdir(parents=True, exist_ok=True)
    done = []
    for nb in chapter_notebooks(root):
        if only and not any(o in nb.name for o in only):
            continue
        t0 = time.perf_counter()
        print(f"[vexcite] {nb.name} (profile {p.name}) ...", flush=True)
        target = out_dir / nb.name
        for stale in out_dir.glob(f".{nb.stem}.*.ipynb"):  # left by a run that was killed outright
            stale.unlink()
        fd, tmp = tempfile.mkstemp(prefix=f".{nb.stem}.", suffix=".ipynb", dir=out_dir)
        os.close(fd)
        try:
            for attempt in (1, 2):
                try:
                    pm.execute_notebook(str(nb), tmp, parameters={"profile": p.name},
                                        kernel_name="python3", cwd=str(nb.parent),
                                        progress_bar=progress, log_output=False)
                    break
                except pm.PapermillExecutionError:
                    raise  # a cell failed: a real error, no retry
                except Exception as e:  # the kernel failed to start (e.g. a port race): retry once
                    if attempt == 2:
                        raise
                    print(f"[vexcite] kernel start failed ({type(e).__name__}: {e}); retrying", flush=True)
            os.replace(tmp, target)
        except BaseException:
            failed = out_dir / f"{nb.stem}.failed.ipynb"
            if Path(tmp).exists():
                os.replace(tmp, failed)
                print(f"[vexcite] {nb.name} failed; the partial output is in {failed}", file=sys.stderr)
            raise
        print(f"[vexcite] {nb.name} done in {time.perf_counter() - t0:.0f} s", flush=True)
        done.append(target)
    return done


def ensure_mathjax(root: Path | None = None) -> Path:
    """Vendor MathJax 3 (npm package ``mathjax``) into ``book/_static/mathjax`` for offline math."""
    root = root or _root()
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


def build_book(profile: str, build_dir: Path | None = None, execute: bool = True,
               strict: bool = True) -> Path:
    """Execute the notebooks (unless ``execute=False``) and render the book; returns the html dir."""
    from vexcite.experiment import get_profile

    p = get_profile(profile)
    root = _root()
    build_dir = Path(build_dir or root / "_build") / p.name
    if execute:
        run_notebooks(p.name, build_dir.parent)
    ensure_mathjax(root)
    src = build_dir / "src"
    src.mkdir(parents=True, exist_ok=True)
    for f in ("_config.yml", "_toc.yml"):
        shutil.copy2(root / f, src / f)
    shutil.rmtree(src / "book", ignore_errors=True)
    shutil.copytree(root / "book", src / "book")
    missing = [nb.name for nb in chapter_notebooks(root) if not (src / "notebooks" / nb.name).is_file()]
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="vexcite", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, hlp in (("run", "execute the chapter notebooks with papermill"),
                      ("book", "execute the notebooks and render the Jupyter Book")):
        s = sub.add_parser(name, help=hlp)
        s.add_argument("--profile", default="quick", help="smoke, quick (default) or paper")
        s.add_argument("--build-dir", type=Path, default=None, help="default: <repo>/_build")
        s.add_argument("--weather-dir", type=Path, default=None,
                       help="a folder of typical-year weather files <City>.mos or <City>.epw (e.g. a BuilDa "
                            "clone's resources/weatherFiles) used instead of generated weather, for sources "
                            "and targets")
        if name == "run":
            s.add_argument("--only", nargs="*", help="run only notebooks whose name contains one of these")
        else:
            s.add_argument("--no-execute", action="store_true", help="reuse executed notebooks")
    a = ap.parse_args(argv)
    from vexcite.experiment import WEATHER_DIR_ENV, get_profile, weather_fingerprint

    if a.weather_dir is not None:  # the notebooks' kernels inherit it
        os.environ[WEATHER_DIR_ENV] = str(a.weather_dir.expanduser().resolve())
    try:
        p = get_profile(a.profile)
        if p.weather_dir is not None:
            weather_fingerprint(p.weather_dir)  # every city's file is there
    except (ValueError, TypeError, FileNotFoundError) as e:
        ap.error(str(e))
    if a.cmd == "run":
        run_notebooks(a.profile, a.build_dir, a.only)
    else:
        build_book(a.profile, a.build_dir, execute=not a.no_execute)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
