"""What a chapter declares where its stages are defined: its expensive work and the tables it keeps.

Each chapter's stage module holds one :class:`Chapter`, named like the chapter's notebook, and
declares there, once:

- its **work**: the expensive computations a run can do before the chapter (in parallel, on a
  cluster), each a :class:`WorkItem` that calls one of the module's stage functions with the
  arguments the chapter uses, with its :class:`Resources` and the items it follows
  (``@CHAPTER.declares_work`` on a function of the profile that returns them);
- its **recorded tables**: the CSV tables a recorded bundle of a longer profile keeps for it
  (:class:`RecordedTable`: optional for some profiles, recorded in parts for others).

The run machinery reads these declarations and nothing else: the work plan
(:func:`vexcite.experiment.runs.work.work_items`), the recorded bundles
(:mod:`vexcite.experiment.runs.recorded`) and the parts of chapter 10 recorded one at a time. A new
chapter touches its notebook, its stage module in :mod:`vexcite.experiment.stages` and ``_toc.yml``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from vexcite.checks import real_number

if TYPE_CHECKING:
    from vexcite.experiment.profiles import Profile

__all__ = ["Resources", "WorkItem", "PlanContext", "TablePart", "RecordedTable", "Chapter", "registered_chapters"]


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


@dataclass(frozen=True)
class PlanContext:
    """What a plan is made for beyond the profile.

    Attributes
    ----------
    with_reference : bool
        Whether the plan includes the runs on BuilDa's reference FMU (chapter 11).
    """

    with_reference: bool = False


@dataclass(frozen=True)
class TablePart:
    """How a table is recorded in parts: the rows of one part share a value of ``column``."""

    #: the column whose value names a row's part
    column: str
    #: the part values a profile's settings ask for
    wanted: Callable[[Profile], tuple]
    #: values of rows every part carries (e.g. the oracle's): taken from the newest part
    shared: tuple = ()


@dataclass(frozen=True)
class RecordedTable:
    """A table a recorded bundle keeps for its chapter (``<artifacts>/<profile>/<name>.csv``).

    Attributes
    ----------
    name : str
        The table's file name without ``.csv``.
    computed_by : callable or None
        ``computed_by(profile)``: whether the chapter computes the table for a profile (None: it
        always does). A table no chapter run writes (recorded by a command of its own) says
        ``lambda p: False``.
    parts : TablePart or None
        How the table is recorded a part at a time (None: whole).
    """

    name: str
    computed_by: Callable[[Profile], bool] | None = None
    parts: TablePart | None = None

    def computed_for(self, profile: Profile) -> bool:
        """Whether a run of the chapter on ``profile`` writes the table."""
        return True if self.computed_by is None else bool(self.computed_by(profile))


#: chapter name -> its declaration, in the order the stage modules were imported
_CHAPTERS: dict[str, "Chapter"] = {}
#: chapter name -> its work functions, in the order they were declared
_WORK: dict[str, list[Callable[[Profile, PlanContext], Iterable[WorkItem]]]] = {}


@dataclass(frozen=True)
class Chapter:
    """A chapter as its stage module declares it.

    Constructing one registers it (one declaration per chapter name; the same chapter split over a
    few modules imports it from the first).

    Attributes
    ----------
    name : str
        Its notebook's name, e.g. ``"05_zero_shot_mpc"`` (``notebooks/<name>.md``, listed in ``_toc.yml``).
    group : str
        The progress bar its work items share, e.g. ``"05 zero-shot MPC"``.
    tables : tuple of RecordedTable
        The tables a recorded bundle keeps for it (none: a bundle keeps nothing of it).
    """

    name: str
    group: str
    tables: tuple[RecordedTable, ...] = field(default=())

    def __post_init__(self):
        for k in ("name", "group"):
            if not isinstance(getattr(self, k), str) or not getattr(self, k):
                raise TypeError(f"{k} must be a non-empty string, got {getattr(self, k)!r}")
        if not isinstance(self.tables, tuple) or not all(isinstance(t, RecordedTable) for t in self.tables):
            raise TypeError(f"tables must be a tuple of RecordedTable, got {self.tables!r}")
        if self.name in _CHAPTERS and _CHAPTERS[self.name] != self:
            raise ValueError(f"chapter {self.name!r} is declared twice; import its Chapter from the first module")
        _CHAPTERS.setdefault(self.name, self)
        _WORK.setdefault(self.name, [])

    def item(self, name: str, call: Callable, after: Sequence[str] = (), **resources) -> WorkItem:
        """A work item of this chapter: ``call(profile)`` after the items named ``after``, asking
        for ``resources`` (the fields of :class:`Resources`)."""
        return WorkItem(name, self.group, self.name, call, tuple(after), Resources(**resources))

    def declares_work(self, items: Callable[[Profile, PlanContext], Iterable[WorkItem]]):
        """Decorator: ``items(profile, context)`` lists work items of this chapter (made with
        :meth:`item`), in the order they run; their ``after`` names items of earlier chapters or
        earlier items of this one."""
        if not callable(items):
            raise TypeError(f"declares_work decorates a function of the profile and the plan, got {items!r}")
        _WORK[self.name].append(items)
        return items

    def work(self, profile: Profile, context: PlanContext) -> list[WorkItem]:
        """The chapter's work items for ``profile`` (in declaration order)."""
        out = []
        for fn in _WORK[self.name]:
            for it in fn(profile, context):
                if not isinstance(it, WorkItem) or it.chapter != self.name:
                    raise TypeError(f"{fn.__qualname__} must return WorkItems of chapter {self.name!r} "
                                    f"(made with Chapter.item), got {it!r}")
                out.append(it)
        return out


def registered_chapters() -> list[Chapter]:
    """The chapters declared so far, by name (the notebooks' order); the stage modules declare
    theirs when imported (:func:`vexcite.experiment.stages.declared_chapters` imports them all)."""
    return [_CHAPTERS[k] for k in sorted(_CHAPTERS)]
