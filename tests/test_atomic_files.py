"""Atomic writes: a writer killed mid-write leaves a temporary file that names it, and the store
removes it once the writer is gone (never a file a live writer is still writing)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vexcite.experiment.store import cached
from vexcite.io import atomic_write, remove_dead_temporaries

WRITER = """
import sys, time
from vexcite.io import atomic_write

def write(tmp):
    tmp.write_text("half of it")
    print("writing", flush=True)
    time.sleep(60)

atomic_write(sys.argv[1], write)
"""


def _killed_writer(path: Path) -> list[Path]:
    """Start a process that writes ``path`` atomically, kill it (SIGKILL) mid-write: what it left."""
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    return sorted(path.parent.glob(f".{path.name}.*.tmp"))


def test_a_killed_writer_leaves_a_named_temporary_file_that_is_removed(tmp_path):
    target = tmp_path / "models" / "mlp.ckpt"
    left = _killed_writer(target)
    assert len(left) == 1 and not target.exists()  # never the half-written file under its final name
    assert f"-{os.getpid()}." not in left[0].name  # named by its writer, the killed process
    live = target.parent / f".{target.name}.x.tmp"
    live.write_text("old format, fresh")
    assert remove_dead_temporaries(tmp_path) == left  # recursive; the fresh file of unknown writer stays
    assert live.exists()
    old = time.time() - 2 * 24 * 3600
    os.utime(live, (old, old))
    assert remove_dead_temporaries(tmp_path, max_age_s=24 * 3600) == [live]


def test_a_live_writers_temporary_file_is_kept(tmp_path):
    seen = []

    def write(tmp):
        tmp.write_text("in progress")
        seen.append(remove_dead_temporaries(tmp_path))  # the cleaner runs while this process writes
        assert tmp.exists()

    atomic_write(tmp_path / "table.csv", write)
    assert seen == [[]] and (tmp_path / "table.csv").read_text() == "in progress"
    assert list(tmp_path.glob(".*.tmp")) == []


def test_a_store_miss_removes_what_a_killed_try_of_the_same_artifact_left(tmp_path):
    target = tmp_path / "stage.csv"
    other = tmp_path / "other.csv"
    assert len(_killed_writer(target)) == 1 and len(_killed_writer(other)) == 1
    assert cached(target, lambda: "done", lambda v, p: Path(p).write_text(v), lambda p: p.read_text()) == "done"
    assert list(tmp_path.glob(f".{target.name}.*.tmp")) == []
    assert len(list(tmp_path.glob(f".{other.name}.*.tmp"))) == 1  # another artifact's: left to its own miss


def test_bad_age_is_refused(tmp_path):
    with pytest.raises(ValueError, match="max_age_s must be > 0 seconds, got 0"):
        remove_dead_temporaries(tmp_path, max_age_s=0)
    assert remove_dead_temporaries(tmp_path / "missing") == []
