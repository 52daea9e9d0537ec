"""A worker process of :class:`~vexcite.sim.fmu_workers.FMUWorkers`: one block of an FMU's instances.

:class:`~vexcite.sim.fmu_workers.FMUWorkers` starts a fresh Python process per block that runs
:func:`serve`; it lives in a module of its own so that the parent's side (imported by
:mod:`vexcite.sim.fmu`) does not import :class:`~vexcite.sim.fmu.FMUBuilding` back.
"""

from __future__ import annotations

import signal
import traceback
from multiprocessing.connection import Connection

import numpy as np

from vexcite.sim.fmu import FMUBuilding

__all__ = ["serve"]


def serve(fd: int) -> None:
    """A worker's life (run in the worker process): take its FMUBuilding's arguments from the
    socket ``fd``, build it, then answer commands until "close" or until the parent is gone."""
    # an interrupt is the parent's to handle (it closes the workers); Ctrl-C in a terminal reaches the
    # whole process group, and a worker must not die mid-step with its instances open
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = Connection(fd)
    try:
        fmu = FMUBuilding(**conn.recv())
    except BaseException as e:  # noqa: BLE001 - the parent raises it
        conn.send(("error", e, traceback.format_exc()))
        conn.close()
        return
    conn.send(("ok", fmu.T, None))

    def law_step(law):
        T, _, _ = fmu.step_controller(law)
        return np.column_stack([T, fmu.substep_u.T]), law  # the law with the state it reached

    commands = {"step": fmu.step, "substep": fmu.substep, "law_step": law_step, "states": fmu.states,
                "weather": fmu.read_weather}
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            break
        if cmd == "close":
            break
        try:
            out = commands[cmd]() if arg is None else commands[cmd](arg)
            conn.send(("ok", out, None))
        except BaseException as e:  # noqa: BLE001 - the parent raises it
            conn.send(("error", e, traceback.format_exc()))
    fmu.close()
    conn.close()
