"""The smoke profile's plan of work items against the smoke book the session built one chapter after
the other: the plan covers every expensive artifact the chapters compute and nothing else, and its
items on a local 2-worker Ray cluster give the same artifacts bit for bit.

Coverage is checked without computing anything again: the whole plan runs in this process over a copy
of the book's store (every artifact served from it, :func:`vexcite.experiment.store.served_artifacts`
recording which): it asks for every closed loop the chapters computed and computes nothing. The Ray run computes the items the zero-shot chapter needs (the source datasets,
every training group, the MLP, LSTM and Transformer MPC batches) and PI's closed loop (a sub-step law)
in an empty store: the executor's mechanism for every kind of artifact, in a few minutes instead of
the whole plan's quarter of an hour on 2 cores.

The tasks run with the book's number of torch threads: torch's CPU kernels round differently with
another number, and the LSTM and Transformer MPC amplify an 8th-digit difference of their weights to
up to a kelvin over the smoke loop's two days (measured: with one thread per task every MLP artifact
was still bitwise equal, the LSTM and Transformer ones were not). Chapter 11's item (the reference
FMU, minutes) is left out here to keep CI short; it is the same mechanism, and its loops were
bitwise equal when run so."""

from __future__ import annotations

import os
import shutil

import pytest
import torch

pytest.importorskip("ray", reason="the Ray executor needs ray (pip install 'vexcite[ray]')")

from store_compare import artifacts, differences  # noqa: E402
from vexcite.experiment.runs.executors import RayExecutor, SequentialExecutor  # noqa: E402
from vexcite.experiment.runs.work import needed_items, work_items  # noqa: E402
from vexcite.experiment.store import served_artifacts  # noqa: E402

pytestmark = pytest.mark.slow  # part of the smoke plan on Ray: minutes

#: the items the Ray run computes (with every item they depend on)
RAY_ITEMS = ("neural MPC mlp", "neural MPC lstm", "neural MPC transformer", "closed loop pi")


def expensive(names: set[str]) -> set[str]:
    """The store's computed artifacts among ``names``: models, closed loops, datasets (chapter 11's
    reference loops left out with its item)."""
    return {a for a in names if a.split("/")[0] in ("models", "loops", "datasets") and not a.startswith("loops/reference-")}


class artifacts_root:
    """``VEXCITE_ARTIFACTS`` set to a folder for the block, restored after it."""

    def __init__(self, root):
        self.root, self.old = str(root), os.environ.get("VEXCITE_ARTIFACTS")

    def __enter__(self):
        os.environ["VEXCITE_ARTIFACTS"] = self.root

    def __exit__(self, *exc):
        if self.old is None:
            os.environ.pop("VEXCITE_ARTIFACTS", None)
        else:
            os.environ["VEXCITE_ARTIFACTS"] = self.old


def test_the_plan_covers_what_the_chapters_compute(built, tmp_path):
    book_store = built["artifacts"]
    store = tmp_path / "smoke"
    shutil.copytree(book_store, store)
    in_book = expensive(artifacts(store))
    with artifacts_root(tmp_path), served_artifacts() as served:
        report = SequentialExecutor(attempts=1).run(work_items("smoke", with_reference=False), "smoke", progress=False)
    assert not report.failed and all(r.status == "done" for r in report.items)
    # the plan asked for every closed loop the chapters computed (a model or a dataset is asked for only
    # where what is made from it is not in the store yet: the loops of a complete store are, so the
    # models they need are computed by the plan too on an empty store, as the Ray run below shows for
    # chapters 2, 3 and 5) ...
    by_plan = {str(p.relative_to(store.resolve())) for p in served if p.is_relative_to(store.resolve())}
    loops = {a for a in in_book if a.startswith("loops/")}
    assert loops, "the smoke book computed no closed loop"
    assert not loops - by_plan, f"the chapters compute closed loops no work item does: {sorted(loops - by_plan)}"
    # ... and computed nothing: everything it asked for was in the book's store
    assert expensive(artifacts(store)) == in_book, \
        f"work items compute what no chapter reads: {sorted(expensive(artifacts(store)) - in_book)}"


def test_ray_executor_gives_the_sequential_artifacts(built, tmp_path):
    items = needed_items(work_items("smoke", with_reference=False), names=RAY_ITEMS)
    assert {it.chapter for it in items} >= {"02_excitation_and_source_data", "03_pretraining", "05_zero_shot_mpc"}
    with artifacts_root(tmp_path):
        report = RayExecutor(num_cpus=2, num_gpus=0, torch_threads=torch.get_num_threads()).run(items, "smoke",
                                                                                               progress=False)
    assert not report.failed and all(r.status == "done" for r in report.items)
    ray_store, book_store = tmp_path / "smoke", built["artifacts"]
    on_ray, in_book = artifacts(ray_store), artifacts(book_store)
    computed = expensive(on_ray)
    assert {a.split("/")[0] for a in computed} == {"models", "loops", "datasets"}
    assert not on_ray - in_book, f"the Ray items computed what the chapters did not: {sorted(on_ray - in_book)}"
    # equal to the chapters' own: weights, trajectories, tables (all but wall times)
    diffs = [d for a in sorted(on_ray) for d in differences(ray_store, book_store, a)]
    assert not diffs, "\n".join(diffs[:20])
    assert not list(ray_store.rglob(".*.tmp"))
