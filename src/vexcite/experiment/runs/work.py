"""The experiment's expensive work as items with dependencies: what an executor runs before the chapters.

The chapters compute what they show as they run, one after the other (the default, sequential
way). On a cluster the same work can run in parallel first: :func:`work_items` lists a profile's
expensive computations (the source datasets, each training group, each closed-loop batch, the
sweeps, chapter 10's configurations, chapters 11 and 12) as
:class:`~vexcite.experiment.declarations.WorkItem` s, each a call of the very stage function a
chapter calls, with the same arguments, so it computes the same batches and writes the same
artifacts to the store. The items are declared beside the stages they call, in each chapter's stage
module (:mod:`vexcite.experiment.declarations`); this module only collects and checks them. An executor
(:mod:`vexcite.experiment.runs.executors`) runs them, each after the items it depends on; the chapters
then find everything in the store and only draw their figures and tables.

Dependencies keep the batches the chapters would form: an item that reads artifacts another item
writes (a model, a closed loop it reuses) runs after it, so nothing is computed twice or in a
different batch.
"""

from __future__ import annotations

from collections.abc import Sequence

from vexcite.experiment.declarations import PlanContext, WorkItem
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.stages import declared_chapters

__all__ = ["work_items", "needed_items", "check_plan"]


def work_items(profile: str | Profile, *, with_reference: bool | None = None) -> list[WorkItem]:
    """The expensive work of ``profile``'s chapters as items with dependencies, in chapter order.

    Each chapter's stage module declares its items
    (:meth:`vexcite.experiment.declarations.Chapter.declares_work`); the plan is theirs, chapter by
    chapter, checked (:func:`check_plan`).

    Parameters
    ----------
    profile : str or Profile
        The profile; an executor calls every item with the profile it is given (the same one, its
        weather folder included: ``executor.run(items, profile)``).
    with_reference : bool or None
        Include chapter 11's runs on the reference FMU (None: where a BuilDa folder is named, as
        the chapter does).

    Returns
    -------
    list of WorkItem
        Every item's dependencies come before it.
    """
    from vexcite.builda import builda_folder

    p = get_profile(profile)
    if with_reference is None:
        with_reference = builda_folder() is not None
    context = PlanContext(with_reference=bool(with_reference))
    items = [it for chapter in declared_chapters() for it in chapter.work(p, context)]
    check_plan(items)
    return items


def check_plan(items: list[WorkItem]) -> None:
    """Check that ``items`` is a plan an executor can run: unique names, every dependency an earlier item.

    Raises
    ------
    ValueError
        Naming the duplicate item, or the item and the dependency that is not before it.
    """
    seen: set[str] = set()
    for it in items:
        if not isinstance(it, WorkItem):
            raise TypeError(f"a plan holds WorkItems, got {type(it).__name__}")
        if it.name in seen:
            raise ValueError(f"work item {it.name!r} appears twice in the plan")
        missing = [d for d in it.after if d not in seen]
        if missing:
            raise ValueError(f"work item {it.name!r} depends on {missing}, which are not earlier items of the plan")
        seen.add(it.name)


def needed_items(items: list[WorkItem], chapters: Sequence[str] = (), names: Sequence[str] = ()) -> list[WorkItem]:
    """The items a run of some chapters (or some items) needs.

    Parameters
    ----------
    items : list of WorkItem
        A plan (:func:`work_items`).
    chapters : sequence of str
        Chapter names such as ``"05_zero_shot_mpc"``.
    names : sequence of str
        Names of items of the plan (e.g. :func:`vexcite.experiment.stages.data_scale.data_scale_item`).

    Returns
    -------
    list of WorkItem
        The items of ``chapters``, those named, and every item they depend on, in plan order. A
        chapter that owns no item (6, 7, 9 read what others compute) adds none: run it with the
        chapters it reads.

    Raises
    ------
    ValueError
        If a name is not an item of the plan.
    """
    by_name = {it.name: it for it in items}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(f"names {unknown} are not items of the plan; its items are {list(by_name)}")
    want = {it.name for it in items if it.chapter in chapters} | set(names)
    todo = list(want)
    while todo:
        for d in by_name[todo.pop()].after:
            if d not in want:
                want.add(d)
                todo.append(d)
    return [it for it in items if it.name in want]
