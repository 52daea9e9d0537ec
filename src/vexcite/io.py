"""Atomic file writes, and the settings dictionaries that key artifacts.

:func:`atomic_write` writes to a temporary file in the target folder, then renames: an
interrupted run never leaves a half-written artifact under its final name. The file gets the
usual permissions (0666 less the umask), not the private 0600 of a temporary file.

:func:`settings_dict` turns a settings dataclass into the plain dictionary that artifact keys hash;
fields declared with :func:`optional_field` (options added after artifacts existed, e.g. the
"beyond the paper" levers) are left out while they hold their default, so adding an option does
not change the keys of what was computed without it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import tempfile
from pathlib import Path
from collections.abc import Iterator
from typing import Any, Callable

__all__ = ["atomic_write", "atomic_write_text", "settings_dict", "optional_field", "environment"]


def optional_field(default: Any):
    """A dataclass field left out of :func:`settings_dict` while it holds ``default``."""
    return dataclasses.field(default=default, metadata={"omit_default": True})


def settings_dict(obj) -> Any:
    """``dataclasses.asdict`` without the :func:`optional_field` fields that hold their default."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {}
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if f.metadata.get("omit_default") and v == f.default:
                continue
            out[f.name] = settings_dict(v)
        return out
    if isinstance(obj, (list, tuple)):
        return type(obj)(settings_dict(x) for x in obj)
    if isinstance(obj, dict):
        return {k: settings_dict(v) for k, v in obj.items()}
    return obj


def atomic_write(path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp_path)`` and rename the result to ``path``; on any error nothing is left."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda p: p.write_text(text))


@contextlib.contextmanager
def environment(variables: dict[str, str]) -> Iterator[None]:
    """Set environment variables (inherited by child processes, e.g. notebook kernels) for the
    duration of a block; their old values (or their absence) are restored afterwards."""
    old = {k: os.environ.get(k) for k in variables}
    os.environ.update(variables)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
