"""Chapter 10: how the MPC cost depends on the amount of training data.

The levers of a profile's :class:`~vexcite.experiment.profiles.DataScalePlan` are retrained on every
``stride``-th training and validation window of the sources (the rest of the MLP plan unchanged:
up to its epochs with its patience, its seeds), and run in the headline's closed loop; the table
holds the cost per (stride, configuration, seed, target) beside the oracle MPC's. Each stride is
the profile with only the MLP plan's strides, seeds and levers replaced, so its models and loops are
ordinary artifacts of the profile's store (keyed by those settings: stride 1 with the profile's own
seeds is the same file as the profile's own models).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pandas as pd

from vexcite.checks import some_of
from vexcite.evaluation import cost_rows
from vexcite.experiment.stages.beyond import lever_geometry, lever_loops
from vexcite.experiment.controllers import BaselineSpec
from vexcite.experiment.declarations import PlanContext, WorkItem
from vexcite.experiment.profiles import BeyondPlan, Profile, get_profile
from vexcite.experiment.stages.beyond_tables import CH10, LEVERS_ITEM
from vexcite.experiment.stages.loops import closed_loop, closed_loop_item, loop_signature
from vexcite.experiment.stages.models import SOURCE_DATASETS_ITEM
from vexcite.experiment.store import artifact_dir, artifact_key, cached, read_table, write_table
from vexcite.progress import stage

__all__ = ["data_scale_profile", "data_scale_strides", "data_scale_loops", "data_scale_evaluation", "data_scale_item",
           "DATA_SCALE_ITEM"]


def data_scale_strides(profile: str | Profile, strides=None) -> tuple[int, ...]:
    """``strides`` checked against the profile's data-scale plan, in the plan's order (None: all of
    the plan's strides); ``ValueError`` naming the allowed ones otherwise."""
    p = get_profile(profile)
    if p.data_scale is None:
        raise ValueError(f"profile {p.name!r} has no data-scale plan (Profile.data_scale is None)")
    plan = tuple(p.data_scale.strides)
    if strides is None:
        return plan
    given = some_of("strides", strides, plan, f"profile {p.name!r}'s data-scale strides")
    return tuple(s for s in plan if s in given)


def data_scale_profile(profile: str | Profile, stride: int) -> Profile:
    """The profile with its MLPs trained on every ``stride``-th window, the data-scale plan's seeds
    and only the plan's levers in chapter 10 (same name, so the same artifact store)."""
    p = get_profile(profile)
    plan = p.data_scale
    if plan is None:
        raise ValueError(f"profile {p.name!r} has no data-scale plan (Profile.data_scale is None)")
    if stride not in plan.strides:
        raise ValueError(f"stride must be one of the plan's {plan.strides}, got {stride!r}")
    mlp = p.training.mlp
    if plan.seeds > len(mlp.seeds):
        raise ValueError(f"the data-scale plan asks {plan.seeds} seeds, the MLP plan has {len(mlp.seeds)}")
    train = dataclasses.replace(mlp.train, stride=stride, val_stride=stride)
    training = dataclasses.replace(p.training, mlp=dataclasses.replace(mlp, train=train,
                                                                       seeds=tuple(mlp.seeds[:plan.seeds])))
    levers = {lv.name: lv for lv in p.beyond.levers}
    missing = [n for n in plan.levers if n not in levers]
    if missing:
        raise ValueError(f"data-scale levers {missing} are not levers of profile {p.name!r}")
    beyond = BeyondPlan(levers=tuple(dataclasses.replace(levers[n], seeds=None) for n in plan.levers),
                        gradient=p.beyond.gradient, transformer=False)
    return dataclasses.replace(p, training=training, beyond=beyond)


def data_scale_loops(profile: str | Profile, stride: int, progress: bool = True) -> dict[str, dict]:
    """The closed loops of the data-scale plan's configurations trained on every ``stride``-th window.

    Parameters
    ----------
    profile : str or Profile
        A profile with a data-scale plan.
    stride : int
        One of the plan's strides (training windows: every ``stride``-th).
    progress : bool
        Show the stages' progress.

    Returns
    -------
    dict
        ``{lever name: {seed or None (the ensemble): LoopResult}}``:
        :func:`vexcite.experiment.stages.beyond.lever_loops` of :func:`data_scale_profile` (its models
        trained first, as one stacked network).
    """
    return lever_loops(data_scale_profile(profile, stride), progress=progress)


def data_scale_evaluation(profile: str | Profile, progress: bool = True,
                          strides: tuple[int, ...] | None = None) -> pd.DataFrame:
    """Cost per (stride, configuration, seed, target) of the data-scale plan, and the oracle's.

    Parameters
    ----------
    profile : str or Profile
        A profile with a data-scale plan.
    progress : bool
        Show the stages' progress.
    strides : tuple of int, optional
        Only these of the plan's strides (a part of the study, e.g. to record it a stride at a
        time; default: all of them).

    Returns
    -------
    DataFrame
        Columns ``stride`` (0: the oracle), ``train_windows`` (training windows of the
        configuration; 0: the oracle), ``config``, ``seed`` (-1: the oracle or an ensemble),
        ``target`` and the cost columns of :func:`vexcite.evaluation.cost_rows`. Cached as CSV keyed
        by the loops it reads.
    """
    p = get_profile(profile)
    if p.data_scale is None:
        raise ValueError(f"profile {p.name!r} has no data-scale plan (Profile.data_scale is None)")
    chosen = data_scale_strides(p, strides)
    oracle = closed_loop(p, "oracle", progress=progress)
    runs = []
    for stride in chosen:
        q = data_scale_profile(p, stride)
        loops = data_scale_loops(p, stride, progress=progress)
        for lv in q.beyond.levers:
            n_train = lever_geometry(q, lv.training).n_train
            for seed, r in loops[lv.name].items():
                runs.append((stride, n_train, lv.name, -1 if seed is None else int(seed), r))
    key = artifact_key("data-scale", loop_signature(oracle), [[s, n, c, sd, *loop_signature(r)]
                                                              for s, n, c, sd, r in runs])
    w = p.loop.weights

    def compute() -> pd.DataFrame:
        with stage("chapter 10: costs against the amount of training data"):
            rows = cost_rows(oracle, w, labels={"stride": 0, "train_windows": 0, "config": BaselineSpec("oracle").label,
                                                "seed": -1})
            for stride, n_train, config, seed, r in runs:
                rows += cost_rows(r, w, labels={"stride": stride, "train_windows": n_train, "config": config,
                                                "seed": seed})
            return pd.DataFrame(rows)

    return cached(artifact_dir(p) / f"data_scale-{key}.csv", compute, write_table, read_table)


#: the work item of the data-scale table (every stride beside the oracle)
DATA_SCALE_ITEM = "data scale"


def data_scale_item(stride: int) -> str:
    """The name of the work item that trains and runs chapter 10's data-scale configurations on
    every ``stride``-th window (:func:`data_scale_loops`)."""
    return "data scale: every window" if stride == 1 else f"data scale: every {stride}th window"


@CH10.declares_work
def _data_scale_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    if p.data_scale is None:
        return []
    # stride 1's models and loops are the levers' own (the same artifacts): after them; the other
    # strides train and run models of their own on the source datasets
    strides = [CH10.item(data_scale_item(s), functools.partial(data_scale_loops, stride=int(s), progress=False),
                         [LEVERS_ITEM] if s == 1 else [SOURCE_DATASETS_ITEM], gpu=True)
               for s in p.data_scale.strides]
    return [*strides, CH10.item(DATA_SCALE_ITEM, functools.partial(data_scale_evaluation, progress=False),
                                [*(it.name for it in strides), closed_loop_item("oracle")])]
