"""The instances of a building FMU stepped in worker processes, so that an FMU plant uses every core.

An FMU integrates each instance on its own (BuilDa's reference FMU runs CVODE inside every
``fmi2DoStep``, about 0.1-0.2 ms per instance and 90 s sub-step on one core of this project's
machines), and the instances of different buildings share nothing, so N buildings split into
blocks (every k-th building), each block an :class:`~vexcite.sim.fmu.FMUBuilding` of its own in a worker
process, give the same numbers as one process, bit for bit, in about 1/workers of the time where
the FMU is the cost. :class:`FMUWorkers` is the parent's side: it starts one fresh Python process
per block (:func:`vexcite.sim.fmu_serve.serve`, over a socket pair; fresh, so a parent that has started torch's threads
is safe and a script needs no ``if __name__ == "__main__"`` guard), sends every block the same
command (advance one step or sub-step with these u, read the states, read the weather, close),
lets them work at the same time and gathers the answers in the buildings' order.

Processes, not threads: an FMU is not required to be safe against calls of two of its instances
at the same time from one process (FMI 2.0 promises separate instances, not re-entrant code), and
a process gets a core of its own with no shared state to race on.

:class:`~vexcite.sim.fmu.FMUBuilding` uses this module when given ``workers`` > 1
(:func:`worker_count` resolves ``workers=None`` to one per core, at most one per 8 buildings).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from multiprocessing.connection import Connection

import numpy as np

from vexcite.checks import integer

__all__ = ["FMUWorkers", "worker_count", "BUILDINGS_PER_WORKER"]

#: fewest buildings per worker that ``workers=None`` gives a worker of their own (below it, starting
#: a process, about a second, costs more than it saves)
BUILDINGS_PER_WORKER = 8


def worker_count(n: int, workers: int | None) -> int:
    """The number of worker processes for ``n`` FMU instances.

    Parameters
    ----------
    n : int
        Number of instances (buildings).
    workers : int or None
        Asked for: an integer >= 1 (1: no worker processes, every instance in this process), or
        None: one per usable core (``os.sched_getaffinity``), at most one per
        :data:`BUILDINGS_PER_WORKER` buildings.

    Returns
    -------
    int
        Between 1 and ``n``.

    Raises
    ------
    ValueError, TypeError
        If ``workers`` is not None or an integer >= 1.
    """
    if workers is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        return max(1, min(cores, n // BUILDINGS_PER_WORKER))
    return min(integer("workers", workers, lo=1), n)


def _blocks(n: int, workers: int) -> list[np.ndarray]:
    """The rows of each worker: every ``workers``-th building, so that buildings that cost the FMU
    more (they come in runs in a grid of targets) are shared out."""
    return [np.arange(j, n, workers) for j in range(workers)]


class FMUWorkers:
    """Blocks of one FMU's instances, each an :class:`~vexcite.sim.fmu.FMUBuilding` in a process.

    Parameters
    ----------
    n : int
        Number of instances in all.
    workers : int
        Number of processes (>= 2; worker j holds the buildings j, j + workers, ...).
    block_arguments : callable
        ``block_arguments(rows: array of int) -> dict``: the keyword arguments of the block's
        FMUBuilding (its buildings, weather files, period, mapping...; ``workers=1``).

    Raises
    ------
    Exception
        Whatever a block's FMUBuilding raised while it started (the first such), with the
        worker's traceback in its notes.
    """

    def __init__(self, n: int, workers: int, block_arguments):
        self.n = int(n)
        #: the rows (indices of the buildings) of each worker
        self.blocks = _blocks(self.n, workers)
        self._conns, self._procs = [], []
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        try:
            for b in self.blocks:
                mine, theirs = socket.socketpair()
                fd = theirs.fileno()
                code = f"from vexcite.sim.fmu_serve import serve; serve({fd})"
                proc = subprocess.Popen([sys.executable, "-c", code], pass_fds=(fd,), env=env, stdin=subprocess.DEVNULL)
                theirs.close()
                self._conns.append(Connection(mine.detach()))
                self._procs.append(proc)
                self._conns[-1].send(block_arguments(b))
            self.T0 = np.empty(n)
            for rows, T in zip(self.blocks, self._gather()):
                self.T0[rows] = T
        except BaseException:
            self.close()
            raise

    def _gather(self) -> list:
        answers = []
        for conn, p in zip(self._conns, self._procs):
            try:
                answers.append(conn.recv())
            except (EOFError, OSError):
                answers.append(("error", RuntimeError(f"the FMU worker process {p.pid} ended unexpectedly "
                                                      f"(exit code {p.poll()})"), ""))
        for status, value, trace in answers:
            if status == "error":
                if trace:
                    value.add_note(f"in the FMU worker process:\n{trace}")
                raise value
        return [value for _, value, _ in answers]

    def call(self, command: str, u: np.ndarray | None = None) -> np.ndarray:
        """Send ``command`` to every block at once and return their answers stacked in the
        buildings' order: "step", "substep" with the heating signal ``u`` (N,) split into the
        blocks' rows; "states", "weather" with nothing."""
        for rows, conn in zip(self.blocks, self._conns):
            conn.send((command, None if u is None else u[rows]))
        return self._stacked(self._gather())

    def law_step(self, parts: list) -> tuple[np.ndarray, list]:
        """One 15-min step with one control law per block (:func:`vexcite.control.split_law`)
        acting every sub-step in the workers: returns (N, 1 + substeps), T at the end of the step,
        then the signal of every sub-step, and the laws with the state they reached."""
        for part, conn in zip(parts, self._conns):
            conn.send(("law_step", part))
        answers = self._gather()
        return self._stacked([a for a, _ in answers]), [law for _, law in answers]

    def _stacked(self, answers: list) -> np.ndarray:
        out = np.empty((self.n, *answers[0].shape[1:]), dtype=answers[0].dtype)
        for rows, a in zip(self.blocks, answers):
            out[rows] = a
        return out

    def close(self) -> None:
        """Ask every worker to close its instances, then end the processes."""
        for conn in self._conns:
            try:
                conn.send(("close", None))
            except (OSError, ValueError):
                pass
        for p in self._procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover - a worker stuck in the FMU
                p.kill()
                p.wait(timeout=5)
        for conn in self._conns:
            conn.close()
        self._conns, self._procs = [], []
