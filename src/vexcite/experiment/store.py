"""The artifact store: where a profile's results live, how they are keyed, how a stage caches them.

Artifacts (datasets, models, closed-loop results, tables as CSV, figures as PNG) live under
``data/artifacts/<profile>/`` (override the root with the environment variable
``VEXCITE_ARTIFACTS``). Every file a stage computes is named by :func:`artifact_key` of what it
depends on and goes through :func:`cached`: loaded if present, else computed, saved atomically
(temporary file, then rename) and reloaded, so a run never leaves a half-written artifact and a
second run returns exactly what the first one stored. A corrupt or foreign file is never silently
overwritten: its loader raises and names it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

from vexcite.experiment.profiles import Profile, get_profile
from vexcite.io import atomic_write, remove_dead_temporaries, settings_dict
from vexcite.sim import PHYSICS_REVISION

__all__ = ["ARTIFACTS_ENV", "repo_root", "artifact_dir", "artifact_key", "check_artifact_name", "cached", "cached_together",
           "served_artifacts", "save_table", "save_figure", "read_table", "write_table", "paper_table"]

#: environment variable naming the root of the artifact store (default ``data/artifacts``)
ARTIFACTS_ENV = "VEXCITE_ARTIFACTS"

#: the sets :func:`served_artifacts` is filling (one per open block)
_SERVED: list[set[Path]] = []

K = TypeVar("K")
V = TypeVar("V")
R = TypeVar("R")


def repo_root() -> Path:
    """The checkout this package is installed from (editable install), else the working directory."""
    here = Path(__file__).resolve().parents[3]
    if (here / "pyproject.toml").is_file():
        return here
    return Path.cwd()


def artifact_dir(profile: str | Profile) -> Path:
    """``data/artifacts/<profile>/`` (created); the root is ``$VEXCITE_ARTIFACTS`` where set.

    Raises
    ------
    NotADirectoryError
        If the root (or the profile's folder) exists and is not a folder, naming it.
    """
    p = get_profile(profile)
    env = os.environ.get(ARTIFACTS_ENV)
    root = Path(env) if env else repo_root() / "data" / "artifacts"
    d = root / p.name
    for q in (root, d):
        if q.exists() and not q.is_dir():
            src = f" (from ${ARTIFACTS_ENV})" if env and q == root else ""
            raise NotADirectoryError(f"the artifact store {str(q)!r}{src} exists and is not a folder")
    d.mkdir(parents=True, exist_ok=True)
    return d


#: Names a stage may give a table or figure: letters, digits, ``_``, ``-``, ``.`` and ``=``; no
#: leading dot, no path separators (an artifact never lands outside its profile's folder).
_NAME = re.compile(r"[A-Za-z0-9_=\-][A-Za-z0-9_.=\-]*")


def check_artifact_name(name) -> str:
    """``name`` if it can name a file in the store (see ``_NAME``), else ``ValueError`` naming it."""
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        raise ValueError(f"artifact name must be letters, digits, '_', '-', '.', '=' (no path, no leading dot), "
                         f"got {name!r}")
    return name


def artifact_key(*parts: Any) -> str:
    """The key of an artifact: 12 hex digits of the SHA-256 of everything it depends on.

    ``parts``: settings dataclasses (hashed as :func:`vexcite.io.settings_dict`, so options added
    later and left at their default do not change the keys of what was computed without them),
    dicts (e.g. :meth:`Profile.settings`), lists, strings and numbers; arrays, tables and sets are
    refused (``TypeError``: their text is a summary or unordered, so different values would share
    a key; pass a digest of their contents). Every key also holds
    :data:`vexcite.sim.PHYSICS_REVISION`, so results of older physics are recomputed.
    """
    doc = {"parts": [settings_dict(x) for x in parts], "physics_revision": PHYSICS_REVISION}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=_key_text).encode()).hexdigest()[:12]


def _key_text(x) -> str:
    """The text of a value JSON does not encode: ``str(x)`` (numpy scalars, timestamps, paths), but
    never for values whose ``str`` is a summary or varies between processes (two different arrays
    would share a key)."""
    if isinstance(x, (np.ndarray, pd.DataFrame, pd.Series, pd.Index, set, frozenset, bytes, bytearray)):
        raise TypeError(f"artifact_key cannot key a {type(x).__name__} by its text (a summary, or unordered); "
                        "pass a digest of its contents, e.g. hashlib.sha256(a.tobytes()).hexdigest()")
    return str(x)


def cached(path: Path, compute: Callable[[], V], save: Callable[[V, Path], Any], load: Callable[[Path], R]) -> R:
    """The artifact at ``path``: ``load(path)`` if the file exists; else ``compute()``, written by
    ``save(value, tmp)`` to a temporary file renamed to ``path``, then ``load(path)``.

    ``load`` must raise on a corrupt or foreign file (it is never overwritten). On a miss, the temporary
    files of ``path`` that a killed earlier run left are removed first
    (:func:`vexcite.io.remove_dead_temporaries`).
    """
    path = Path(path)
    for served in _SERVED:
        served.add(path.resolve())
    if not path.is_file():
        remove_dead_temporaries(path.parent, path.name)  # what a killed earlier try of it left
        value = compute()
        atomic_write(path, lambda tmp: save(value, tmp))
    return load(path)


@contextlib.contextmanager
def served_artifacts():
    """Collect the artifacts :func:`cached` serves while the block runs, loaded or computed.

    Yields a set that receives the resolved path of every artifact asked for inside the block (also
    through :func:`cached_together`): run a plan's work items over a complete store in it, and it says
    which of the store's artifacts the plan covers, without computing anything again.
    """
    served: set[Path] = set()
    _SERVED.append(served)
    try:
        yield served
    finally:
        _SERVED.remove(served)


def cached_together(paths: Mapping[K, Path], compute: Callable[[list[K]], Mapping[K, V]],
                    save: Callable[[V, Path], Any], load: Callable[[K, Path], R]) -> dict[K, R]:
    """:func:`cached` for artifacts computed in one batch: ``compute(missing keys)`` runs once, for
    all keys whose files are missing (if any), before anything is loaded; returns ``{key: load(key, path)}``
    in the order of ``paths``."""
    missing = [k for k, p in paths.items() if not Path(p).is_file()]
    fresh = dict(compute(missing)) if missing else {}
    return {k: cached(p, lambda k=k: fresh[k], save, lambda q, k=k: load(k, q)) for k, p in paths.items()}


def write_table(df: pd.DataFrame, path: Path) -> None:
    """Write ``df`` as CSV without its index (the store's table format)."""
    df.to_csv(path, index=False)


def read_table(path: Path) -> pd.DataFrame:
    """Read a table written by :func:`write_table`."""
    return pd.read_csv(path)


def save_table(df: pd.DataFrame, name: str, profile: str | Profile, *, index: bool = False) -> Path:
    """Write a table as ``<artifacts>/<profile>/<name>.csv`` atomically; returns the path."""
    path = artifact_dir(profile) / f"{check_artifact_name(name)}.csv"
    return atomic_write(path, lambda p: df.to_csv(p, index=index))


def save_figure(fig, name: str, profile: str | Profile, *, dpi: int = 110) -> Path:
    """Stamp the figure with its profile and write ``<artifacts>/<profile>/<name>.png`` atomically."""
    p = get_profile(profile)
    fig.text(0.995, 0.005, f"vexcite · profile: {p.name}", ha="right", va="bottom", fontsize=7,
             color="0.45")
    path = artifact_dir(p) / f"{check_artifact_name(name)}.png"
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png"))


def paper_table(name: str) -> pd.DataFrame:
    """The paper's reference values ``data/paper/<name>.csv`` (table3, table4, appendixB, appendixC,
    appendixD, headline, timings)."""
    path = repo_root() / "data" / "paper" / f"{name}.csv"
    if not path.is_file():
        avail = sorted(p.stem for p in path.parent.glob("*.csv"))
        raise FileNotFoundError(f"no paper table {name!r}; available: {avail}")
    return pd.read_csv(path)
