"""Executors of a plan of work items: one after the other here, or as tasks on a Ray cluster.

>>> from vexcite.experiment.runs.work import work_items
>>> from vexcite.experiment.runs.executors import RayExecutor
>>> RayExecutor(num_cpus=2).run(work_items("smoke"), "smoke")   # doctest: +SKIP

Both executors run every item after the items it depends on and write nothing themselves: each
item's stage function stores its artifacts in the store (atomically, under their keys), so a rerun
finds them and an interrupted or failed item leaves no half-written file. A failed item is tried
again (``attempts``); an item that fails every attempt is reported with its error, the items that
depend on it are not started, the independent ones still run, and the executor raises
:class:`WorkItemsFailed` with the whole report at the end. Progress: one bar per group of items
(items done / total).

On Ray, each item is a task with the resources it asks for (CPU cores, a GPU where the cluster has
one, memory); its torch threads are its cores, and a task given a GPU trains on it (the training's
``device="auto"``). Every machine of the cluster must see the artifact store at the same path (a
shared folder named by ``VEXCITE_ARTIFACTS``) and have vexcite installed; the tasks get the
driver's store, BuilDa folder, weather folder and stage log through their environment.
"""

from __future__ import annotations

import os
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field

from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.store import ARTIFACTS_ENV, artifact_dir
from vexcite.experiment.declarations import WorkItem
from vexcite.experiment.runs.work import check_plan
from vexcite.io import environment
from vexcite.progress import CHAPTER_ENV, RUN_ID_ENV, STAGE_LOG_ENV, bar

__all__ = ["ItemReport", "RunReport", "WorkItemsFailed", "SequentialExecutor", "RayExecutor"]


@dataclass(frozen=True)
class ItemReport:
    """What became of one work item."""

    name: str
    #: "done", "failed" (every attempt failed) or "skipped" (an item it depends on failed)
    status: str
    #: attempts made (0 for a skipped item)
    attempts: int
    #: wall time of its last attempt [s]
    seconds: float = 0.0
    #: the last attempt's error (type, message and where), "" if none
    error: str = ""


@dataclass(frozen=True)
class RunReport:
    """What an executor did with a plan: one :class:`ItemReport` per item, in plan order."""

    items: tuple[ItemReport, ...]
    #: wall time of the whole plan [s]
    seconds: float

    @property
    def failed(self) -> list[ItemReport]:
        """The items that failed every attempt."""
        return [r for r in self.items if r.status == "failed"]

    @property
    def retried(self) -> list[ItemReport]:
        """The items that needed more than one attempt."""
        return [r for r in self.items if r.attempts > 1]

    def summary(self) -> str:
        """A few lines: counts, every retry and failure with its error, the skipped items."""
        n = {s: sum(r.status == s for r in self.items) for s in ("done", "failed", "skipped")}
        lines = [f"{n['done']} of {len(self.items)} work items done in {self.seconds:.1f} s"
                 + (f", {n['failed']} failed, {n['skipped']} not started" if n["failed"] or n["skipped"] else "")]
        lines += [f"  {r.name}: {r.status} after {r.attempts} attempts" + (f": {r.error}" if r.error else "")
                  for r in self.items if r.attempts > 1 or r.status == "failed"]
        skipped = [r.name for r in self.items if r.status == "skipped"]
        if skipped:
            lines.append(f"  not started (an item they depend on failed): {', '.join(skipped)}")
        return "\n".join(lines)


class WorkItemsFailed(RuntimeError):
    """Some work items failed every attempt; ``report`` says which, why, and what was not started."""

    def __init__(self, report: RunReport):
        super().__init__(report.summary())
        self.report = report


def _error_text(e: BaseException) -> str:
    where = traceback.extract_tb(e.__traceback__)[-1:] if e.__traceback__ else []
    at = f" (at {where[0].filename}:{where[0].lineno})" if where else ""
    return f"{type(e).__name__}: {str(e).strip().splitlines()[-1] if str(e).strip() else ''}{at}"


def _check_attempts(attempts) -> int:
    if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
        raise ValueError(f"attempts must be a whole number >= 1 (tries per item), got {attempts!r}")
    return attempts


def _finish(items: Sequence[WorkItem], reports: dict[str, ItemReport], t0: float) -> RunReport:
    """The run's report; raises :class:`WorkItemsFailed` if an item failed every attempt."""
    report = RunReport(tuple(reports[it.name] for it in items), time.perf_counter() - t0)
    if report.failed:
        raise WorkItemsFailed(report)
    return report


def _say_retry(name: str, attempt: int, attempts: int, error: str) -> None:
    print(f"[vexcite] work item {name!r} failed (attempt {attempt} of {attempts}): {error}; retrying", flush=True)


class _Progress:
    """One bar per group of items: items done / total."""

    def __init__(self, items: Sequence[WorkItem], show: bool):
        groups = list(dict.fromkeys(it.group for it in items))
        self.bars = {g: bar(total=sum(it.group == g for it in items), desc=g, unit="item", position=i, leave=True)
                     for i, g in enumerate(groups)} if show else {}

    def done(self, item: WorkItem) -> None:
        if item.group in self.bars:
            self.bars[item.group].update(1)

    def close(self) -> None:
        for b in self.bars.values():
            b.close()


@dataclass(frozen=True)
class SequentialExecutor:
    """Runs the items one after the other in this process, in plan order.

    Attributes
    ----------
    attempts : int
        Tries per item before it is reported failed (default 2: a failed item is retried once).
    """

    attempts: int = 2

    def __post_init__(self):
        _check_attempts(self.attempts)

    def run(self, items: Sequence[WorkItem], profile: str | Profile, progress: bool = True) -> RunReport:
        """Run ``items`` for ``profile`` (a profile or its name; the items get the profile itself, its
        weather folder included); returns the report.

        Raises
        ------
        WorkItemsFailed
            If an item failed every attempt (the independent items still ran).
        """
        items = list(items)
        check_plan(items)
        p = get_profile(profile)
        t0 = time.perf_counter()
        reports: dict[str, ItemReport] = {}
        bars = _Progress(items, progress)
        try:
            for it in items:
                if any(reports[d].status != "done" for d in it.after):
                    reports[it.name] = ItemReport(it.name, "skipped", 0)
                    continue
                for attempt in range(1, self.attempts + 1):
                    t = time.perf_counter()
                    try:
                        with environment({CHAPTER_ENV: it.chapter}):
                            it.run(p)
                        reports[it.name] = ItemReport(it.name, "done", attempt, time.perf_counter() - t)
                        break
                    except Exception as e:  # noqa: BLE001 (reported, and raised at the end)
                        reports[it.name] = ItemReport(it.name, "failed", attempt, time.perf_counter() - t,
                                                      _error_text(e))
                        if attempt < self.attempts:
                            _say_retry(it.name, attempt, self.attempts, reports[it.name].error)
                bars.done(it)
        finally:
            bars.close()
        return _finish(items, reports, t0)


def _task(item: WorkItem, profile: Profile, threads: int | None) -> float:
    """What a Ray task runs: the item with ``threads`` torch threads (None: its cores); returns its
    wall time [s]."""
    import torch

    torch.set_num_threads(threads or max(1, int(item.resources.cpus)))
    t = time.perf_counter()
    with environment({CHAPTER_ENV: item.chapter}):
        item.run(profile)
    return time.perf_counter() - t


@dataclass(frozen=True)
class RayExecutor:
    """Runs the items as Ray tasks, each as soon as the items it depends on are done.

    Attributes
    ----------
    address : str or None
        The Ray cluster to connect to (e.g. ``"auto"`` or ``"ray://head:10001"``); None starts a
        local cluster on this machine for the run (or uses the one this process already started).
    num_cpus, num_gpus : int or None
        Size of a local cluster (None: Ray's default, all of this machine's); not allowed with
        ``address``.
    attempts : int
        Tries per item, counting a task whose worker died (default 2).
    torch_threads : int or None
        Torch threads of every task (None: each task's CPU cores). torch's CPU kernels round
        differently with different numbers of threads, so a plan reproduces a sequential run of
        this machine bit for bit only with that run's number (``torch.get_num_threads()``); with
        fewer, the LSTMs' and Transformers' weights differ in the 8th digit, and their MPC, which
        is not smooth in its model, can move the temperatures of a closed loop by up to a kelvin.
    """

    address: str | None = None
    num_cpus: int | None = None
    num_gpus: int | None = None
    attempts: int = 2
    torch_threads: int | None = None
    #: environment variables the tasks get (beyond the store, BuilDa and weather folders and the stage log)
    env: dict = field(default_factory=dict)

    def __post_init__(self):
        _check_attempts(self.attempts)
        if self.address is not None and not (isinstance(self.address, str) and self.address):
            raise ValueError(f"address must be None (a local cluster) or a Ray address such as 'auto', "
                             f"got {self.address!r}")
        for k in ("num_cpus", "num_gpus"):
            v = getattr(self, k)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < (1 if k == "num_cpus" else 0)):
                raise ValueError(f"{k} must be None or a whole number {'>= 1' if k == 'num_cpus' else '>= 0'}, "
                                 f"got {v!r}")
            if v is not None and self.address is not None:
                raise ValueError(f"{k} sizes a local cluster; with address={self.address!r} the cluster has its size")
        t = self.torch_threads
        if t is not None and (isinstance(t, bool) or not isinstance(t, int) or t < 1):
            raise ValueError(f"torch_threads must be None (each task's cores) or a whole number >= 1, got {t!r}")

    def task_environment(self, profile: str | Profile) -> dict[str, str]:
        """The environment variables every task gets: the store (absolute), the BuilDa folder, the stage
        log and run id where this process has them, and ``env``. (The weather folder travels in the
        profile each task is given.)"""
        from vexcite.builda import ENV as BUILDA_ENV

        store = artifact_dir(profile).parent.resolve()
        out = {ARTIFACTS_ENV: str(store)}
        for k in (BUILDA_ENV, STAGE_LOG_ENV, RUN_ID_ENV):
            if os.environ.get(k):
                out[k] = os.environ[k]
        return {**out, **{str(k): str(v) for k, v in self.env.items()}}

    def run(self, items: Sequence[WorkItem], profile: str | Profile, progress: bool = True) -> RunReport:
        """Run ``items`` for ``profile`` (a profile or its name) on the cluster; returns the report.

        Raises
        ------
        WorkItemsFailed
            If an item failed every attempt (the independent items still ran).
        ImportError
            If Ray is not installed (``pip install 'vexcite[ray]'``).
        """
        try:
            import ray
        except ImportError:
            raise ImportError("the Ray executor needs Ray: pip install 'vexcite[ray]'") from None
        items = list(items)
        check_plan(items)
        p = get_profile(profile)
        env = self.task_environment(p)
        started = not ray.is_initialized()
        if started:
            kw = {"address": self.address} if self.address else {"num_cpus": self.num_cpus, "num_gpus": self.num_gpus}
            ray.init(**kw, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": env})
        try:
            return self._schedule(ray, items, p, env, progress)
        finally:
            if started:
                ray.shutdown()

    def _schedule(self, ray, items: list[WorkItem], profile: Profile, env: dict, progress: bool) -> RunReport:
        has_gpu = ray.cluster_resources().get("GPU", 0) > 0
        remote = ray.remote(_task)
        by_name = {it.name: it for it in items}
        reports: dict[str, ItemReport] = {}
        attempts: dict[str, int] = {}
        running: dict = {}  # object ref -> (item name, start time)
        t0 = time.perf_counter()
        bars = _Progress(items, progress)

        def submit(it: WorkItem) -> None:
            r = it.resources
            opts = {"num_cpus": r.cpus, "num_gpus": 1 if (r.gpu and has_gpu) else 0, "max_retries": 0,
                    "runtime_env": {"env_vars": env}}
            if r.memory_gib is not None:
                opts["memory"] = int(r.memory_gib * 2 ** 30)
            attempts[it.name] = attempts.get(it.name, 0) + 1
            running[remote.options(**opts).remote(it, profile, self.torch_threads)] = (it.name, time.perf_counter())

        def ready() -> list[WorkItem]:
            out = []
            for it in items:
                if it.name in reports or it.name in attempts:
                    continue
                if any(reports.get(d) is not None and reports[d].status != "done" for d in it.after):
                    reports[it.name] = ItemReport(it.name, "skipped", 0)
                    bars.done(it)
                elif all(d in reports for d in it.after):
                    out.append(it)
            return out

        try:
            while True:
                for it in ready():
                    submit(it)
                if not running:  # nothing runs, nothing is ready: every item is done, failed or skipped
                    break
                (ref,), _ = ray.wait(list(running), num_returns=1)
                item_name, t = running.pop(ref)
                it = by_name[item_name]
                try:
                    seconds = ray.get(ref)
                    reports[item_name] = ItemReport(item_name, "done", attempts[item_name], seconds)
                    bars.done(it)
                except Exception as e:  # noqa: BLE001 (a task error or a dead worker: retried, then reported)
                    err = _error_text(getattr(e, "cause", None) or e)
                    if attempts[item_name] < self.attempts:
                        _say_retry(item_name, attempts[item_name], self.attempts, err)
                        submit(it)
                    else:
                        reports[item_name] = ItemReport(item_name, "failed", attempts[item_name],
                                                        time.perf_counter() - t, err)
                        bars.done(it)
        except BaseException:
            for ref in running:
                ray.cancel(ref, force=True)
            raise
        finally:
            bars.close()
        return _finish(items, reports, t0)
