"""Pairs of profiles in two weathers: which can be compared across weathers, and the cells of their table.

The table across weathers (:mod:`vexcite.experiment.stages.across_weather`) compares chapter 10's
configurations trained in one profile's weather and run in another's; the two profiles must differ in
their weather only (:func:`check_pair`), and the table is recorded a cell at a time
(:func:`across_cell`, :func:`across_cells`).
"""

from __future__ import annotations

import dataclasses

from vexcite.experiment.profiles import PROFILES, Profile, get_profile
from vexcite.experiment.stages.beyond import beyond_plan

__all__ = ["check_pair", "across_cell", "across_counterparts", "across_cells"]


def check_pair(trained: Profile, run: Profile, names) -> None:
    """Refuse (``ValueError`` naming what differs) two profiles that do not share the targets, the loop,
    chapter 10's optimiser and the levers ``names`` (None: any)."""
    differ = [k for k in ("n_targets", "target_seed", "loop") if getattr(trained, k) != getattr(run, k)]
    if beyond_plan(trained) != beyond_plan(run):
        differ.append("chapter 10's MPC plan")
    if names is not None:
        ours = {lv.name: lv for lv in run.beyond.levers}
        theirs = {lv.name: lv for lv in trained.beyond.levers}
        differ += [f"lever {n!r}" for n in names if n not in ours or n not in theirs or ours[n] != theirs[n]]
    if differ:
        raise ValueError(f"profiles {trained.name!r} and {run.name!r} must share their targets, loop, chapter 10 "
                         f"optimiser and the levers compared to be compared across weathers; they differ in {differ}")


def across_cell(trained: str | Profile | None, run: str | Profile) -> str:
    """The name of a cell of the table across weathers: ``"<trained> -> <run>"`` (profile names), or
    ``"- -> <run>"`` for the run weather's baselines (``trained`` None)."""
    return f"{'-' if trained is None else get_profile(trained).name} -> {get_profile(run).name}"


def across_counterparts(profile: str | Profile) -> tuple[Profile, ...]:
    """The registered profiles in the other weather that ``profile`` can be compared with across
    weathers: typical-year files against generated weather, every other setting the same but chapter
    10's list of levers (which must hold ``profile``'s zero-shot levers) and its data-scale plan."""
    p = get_profile(profile)
    names = [lv.name for lv in p.beyond.levers if not lv.finetune]
    free = {"name", "typical_year", "weather_dir", "beyond", "data_scale", "reductions"}
    same = [f.name for f in dataclasses.fields(p) if f.name not in free]
    out = []
    for q in PROFILES.values():
        if q.name == p.name or q.typical_year == p.typical_year or any(getattr(q, k) != getattr(p, k) for k in same):
            continue
        try:
            check_pair(q, p, names)
        except ValueError:
            continue
        out.append(q)
    return tuple(out)


def across_cells(profile: str | Profile) -> tuple[str, ...]:
    """The cells (:func:`across_cell`) of ``profile``'s table across weathers with each of its
    :func:`across_counterparts`: per run weather its baselines, then each weather's models on it."""
    p = get_profile(profile)
    out: list[str] = []
    for q in across_counterparts(p):
        for run in (p, q):
            out += [across_cell(None, run), across_cell(p, run), across_cell(q, run)]
    return tuple(dict.fromkeys(out))
