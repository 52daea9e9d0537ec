"""Atomic file writes, and the settings dictionaries that key artifacts.

:func:`atomic_write` writes to a temporary file in the target folder, then renames: an
interrupted run never leaves a half-written artifact under its final name. The file gets the
usual permissions (0666 less the umask), not the private 0600 of a temporary file. A process killed
mid-write (SIGKILL, a machine's power) cannot remove its temporary file; the file's name carries the
writer's host and process id, and :func:`remove_dead_temporaries` removes those whose writer is gone.

:func:`settings_dict` turns a settings dataclass into the plain dictionary that artifact keys hash;
fields declared with :func:`optional_field` (options added after artifacts existed, e.g. the
"beyond the paper" levers) are left out while they hold their default, so adding an option does
not change the keys of what was computed without it.
"""

from __future__ import annotations

import contextlib
import hashlib
import dataclasses
import os
import re
import socket
import tempfile
import time
from pathlib import Path
from collections.abc import Iterator
from typing import Any, Callable

__all__ = ["file_sha256", "atomic_write", "atomic_write_text", "remove_dead_temporaries", "settings_dict", "optional_field",
           "environment"]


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
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{_writer()}.", suffix=".tmp", dir=path.parent)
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


#: how long a temporary file of another host (or of an older name format) may live [s]: no write lasts a day
TEMPORARY_MAX_AGE_S = 24 * 3600.0
#: ``.<name>.<host>-<pid>.<random>.tmp``, as :func:`atomic_write` names its temporary files
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<host>[A-Za-z0-9_-]+)-(?P<pid>\d+)\.[^.]+\.tmp$")


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname()) or "host"


def _writer() -> str:
    """This process, as named in its temporary files: ``<host>-<pid>``."""
    return f"{_host()}-{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def remove_dead_temporaries(folder, name: str | None = None, max_age_s: float = TEMPORARY_MAX_AGE_S) -> list[Path]:
    """Remove the temporary files that killed writers of :func:`atomic_write` left in ``folder`` (and
    below it).

    Parameters
    ----------
    folder : path
        Where to look; a missing folder holds none.
    name : str, optional
        Only the temporary files of the artifact of this file name, beside it in ``folder`` (default:
        every one in ``folder`` and below it).
    max_age_s : float
        A temporary file whose writer cannot be checked (another host, a shared folder, or a file of
        an older name format ``.<name>.<random>.tmp``) is removed once it is this old [s].

    Returns
    -------
    list of Path
        The files removed. A file of this host's live process (a write in progress) is kept.
    """
    if max_age_s <= 0:
        raise ValueError(f"max_age_s must be > 0 seconds, got {max_age_s!r}")
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = folder.glob(f".{name}.*.tmp") if name is not None else folder.rglob(".*.tmp")
    removed, here, now = [], _host(), time.time()
    for tmp in found:
        if not tmp.is_file():
            continue
        m = _TEMPORARY.match(tmp.name)
        try:
            if m is not None and m["host"] == here:
                dead = not _alive(int(m["pid"]))
            else:
                dead = now - tmp.stat().st_mtime > max_age_s
            if dead:
                tmp.unlink()
                removed.append(tmp)
        except FileNotFoundError:  # renamed or removed meanwhile
            continue
    return removed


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


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes, as 64 hex digits (read in blocks of 1 MiB)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
