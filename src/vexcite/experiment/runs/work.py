"""The experiment's expensive work as items with dependencies: what an executor runs before the chapters.

The chapters compute what they show as they run, one after the other (the default, sequential
way). On a cluster the same work can run in parallel first: :func:`work_items` lists a profile's
expensive computations (the source datasets, each training group, each closed-loop batch, the
sweeps, chapter 10's configurations, chapters 11 and 12) as :class:`WorkItem` s, each a call of
the very stage function a chapter calls, with the same arguments, so it computes the same batches
and writes the same artifacts to the store. An executor
(:mod:`vexcite.experiment.runs.executors`) runs them, each after the items it depends on; the chapters
then find everything in the store and only draw their figures and tables.

Dependencies keep the batches the chapters would form: an item that reads artifacts another item
writes (a model, a closed loop it reuses) runs after it, so nothing is computed twice or in a
different batch.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from vexcite.checks import real_number
from vexcite.excitation import SCHEMES
from vexcite.experiment.stages.beyond_tables import architecture_evaluation, beyond_evaluation
from vexcite.experiment.stages.data_scale import data_scale_evaluation, data_scale_loops
from vexcite.experiment.controllers import BASELINES
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.stages.loops import closed_loop, neural_loops, ten_weeks, weight_sweep, zero_shot_evaluation
from vexcite.experiment.stages.models import generalized_models, source_datasets, validation_metrics
from vexcite.models import ARCHS

__all__ = ["Resources", "WorkItem", "work_items", "data_scale_item", "needed_items", "check_plan"]

#: the baselines' closed loops the chapters show (chapters 4, 5, 7, 8, 9)
BASELINE_LOOPS = (*BASELINES, "standard")


@dataclass(frozen=True)
class Resources:
    """What one work item asks of the machine that runs it.

    Attributes
    ----------
    cpus : float
        CPU cores (its torch threads; default 1).
    gpu : bool
        Whether it uses a GPU where the cluster has one (one whole GPU; its tensors go to the GPU
        its task is given, else to the CPU).
    memory_gib : float or None
        Memory it needs [GiB] (None: no request).
    """

    cpus: float = 1.0
    gpu: bool = False
    memory_gib: float | None = None

    def __post_init__(self):
        real_number("cpus", self.cpus, lo=0.0, lo_open=True)
        if not isinstance(self.gpu, bool):
            raise TypeError(f"gpu must be True or False, got {self.gpu!r}")
        if self.memory_gib is not None:
            real_number("memory_gib", self.memory_gib, lo=0.0, lo_open=True)


@dataclass(frozen=True)
class WorkItem:
    """One expensive computation of a profile: a stage function called on the profile.

    Attributes
    ----------
    name : str
        Unique within the plan, e.g. ``"train lstm ramp s0"``.
    group : str
        What the item belongs to, e.g. ``"03 models"`` (an executor shows one progress bar per group).
    chapter : str
        The chapter whose stage log receives its stages (e.g. ``"03_pretraining"``).
    call : callable
        ``call(profile)`` (a :class:`~vexcite.experiment.profiles.Profile` or its name) computes and
        stores the item's artifacts (a picklable function:
        a module-level function or a :func:`functools.partial` of one); what it returns is not kept.
    after : tuple of str
        Names of the items that must be done first.
    resources : Resources
        What it asks of the machine.
    """

    name: str
    group: str
    chapter: str
    call: Callable[[str], object]
    after: tuple[str, ...] = ()
    resources: Resources = Resources()

    def __post_init__(self):
        for k in ("name", "group", "chapter"):
            if not isinstance(getattr(self, k), str) or not getattr(self, k):
                raise TypeError(f"{k} must be a non-empty string, got {getattr(self, k)!r}")
        if not callable(self.call):
            raise TypeError(f"call must be callable (a function of the profile), got {self.call!r}")
        if not isinstance(self.after, tuple) or not all(isinstance(d, str) for d in self.after):
            raise TypeError(f"after must be a tuple of item names, got {self.after!r}")
        if not isinstance(self.resources, Resources):
            raise TypeError(f"resources must be Resources, got {type(self.resources).__name__}")

    def run(self, profile: str | Profile) -> None:
        """Compute the item's artifacts for ``profile`` (a profile, or its name)."""
        self.call(profile)


def _validation(profile: str, progress: bool = False) -> None:
    """Chapter 3's validation metrics of every generalized model (as the chapter computes them)."""
    validation_metrics(profile, generalized_models(profile, progress=progress))


def _reference(profile: str, progress: bool = False) -> None:
    from vexcite.experiment.stages.reference import mapping_check, reference_costs

    mapping_check(profile)
    reference_costs(profile, progress=progress)


def _inhabited(profile: str, progress: bool = False) -> None:
    from vexcite.experiment.stages.inhabited import inhabited_costs

    inhabited_costs(profile, progress=progress)


def work_items(profile: str | Profile, *, with_reference: bool | None = None) -> list[WorkItem]:
    """The expensive work of ``profile``'s chapters as items with dependencies, in chapter order.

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
    items: list[WorkItem] = []

    def add(item_name, group, chapter, call, after=(), **resources):
        items.append(WorkItem(item_name, group, chapter, call, tuple(after), Resources(**resources)))
        return item_name

    data = add("source datasets", "02 data", "02_excitation_and_source_data",
               functools.partial(source_datasets, progress=False), cpus=1)
    trained: dict[str, list[str]] = {a: [] for a in ARCHS}
    for arch in ARCHS:
        plan = p.training.get(arch)
        if arch == "mlp":  # all MLPs as one stacked network, as chapter 3 trains them
            trained[arch].append(add("train mlp (stacked)", "03 models", "03_pretraining",
                                     functools.partial(generalized_models, archs=["mlp"], progress=False),
                                     [data], cpus=2, gpu=True))
            continue
        for scheme in SCHEMES:
            for seed in plan.seeds:  # one by one, as chapter 3 trains them
                trained[arch].append(add(f"train {arch} {scheme} s{seed}", "03 models", "03_pretraining",
                                         functools.partial(generalized_models, schemes=[scheme], archs=[arch],
                                                           seeds=[int(seed)], progress=False),
                                         [data], cpus=1, gpu=True))
    models = [n for a in ARCHS for n in trained[a]]
    add("validation metrics", "03 models", "03_pretraining", functools.partial(_validation, progress=False), models)
    base = {c: add(f"closed loop {c}", "04 baselines", "04_mpc", functools.partial(closed_loop, controller=c,
                                                                                   progress=False))
            for c in BASELINE_LOOPS}
    # the neural MPC runs where its task's resources put it (NeuralMPC's device "auto": a GPU where
    # the cluster gives one)
    mpc = {a: add(f"neural MPC {a}", "05 zero-shot MPC", "05_zero_shot_mpc",
                  functools.partial(neural_loops, arch=a, progress=False), trained[a], cpus=1, gpu=True)
           for a in ARCHS}
    add("zero-shot evaluation", "05 zero-shot MPC", "05_zero_shot_mpc",
        functools.partial(zero_shot_evaluation, progress=False), [*mpc.values(), base["standard"], *models])
    add("weight sweep", "08 appendix", "08_appendix", functools.partial(weight_sweep, progress=False),
        [*trained["mlp"], base["linear"]])
    add("ten weeks", "08 appendix", "08_appendix", functools.partial(ten_weeks, progress=False), trained["mlp"])
    levers = add("levers", "10 beyond the paper", "10_beyond_the_paper",
                 functools.partial(beyond_evaluation, progress=False),
                 [*trained["mlp"], mpc["mlp"], base["oracle"], base["linear"], base["pi"]], cpus=1, gpu=True)
    if p.data_scale is not None:
        # stride 1's models and loops are the levers' own (the same artifacts): after them; the other
        # strides train and run models of their own on the source datasets
        strides = [add(data_scale_item(s), "10 beyond the paper", "10_beyond_the_paper",
                       functools.partial(data_scale_loops, stride=int(s), progress=False),
                       [levers] if s == 1 else [data], gpu=True)
                   for s in p.data_scale.strides]
        add("data scale", "10 beyond the paper", "10_beyond_the_paper",
            functools.partial(data_scale_evaluation, progress=False), [*strides, base["oracle"]])
    add("architectures", "10 beyond the paper", "10_beyond_the_paper",
        functools.partial(architecture_evaluation, progress=False),
        [levers, *trained["lstm"], *trained["transformer"], mpc["lstm"], mpc["transformer"]], gpu=True)
    if with_reference:  # its FMU plant starts a worker process per core of the machine it runs on
        add("reference simulator", "11 reference simulator", "11_reference_simulator",
            functools.partial(_reference, progress=False), [levers, *base.values()], cpus=2)
    add("inhabited house", "12 inhabited house", "12_inhabited_house", functools.partial(_inhabited, progress=False),
        [levers])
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


def data_scale_item(stride: int) -> str:
    """The name of the work item that trains and runs chapter 10's data-scale configurations on
    every ``stride``-th window (:func:`vexcite.experiment.data_scale_loops`)."""
    return "data scale: every window" if stride == 1 else f"data scale: every {stride}th window"


def needed_items(items: list[WorkItem], chapters: Sequence[str] = (), names: Sequence[str] = ()) -> list[WorkItem]:
    """The items a run of some chapters (or some items) needs.

    Parameters
    ----------
    items : list of WorkItem
        A plan (:func:`work_items`).
    chapters : sequence of str
        Chapter names such as ``"05_zero_shot_mpc"``.
    names : sequence of str
        Names of items of the plan (e.g. :func:`data_scale_item`).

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
