"""The smoke profile's work items on a local 2-worker Ray cluster give the artifacts the chapters
compute one after the other (the session's smoke book), and the plan covers what they compute.

The tasks run with the book's number of torch threads: torch's CPU kernels round differently with
another number, and the LSTM and Transformer MPC amplify an 8th-digit difference of their weights to
up to a kelvin over the smoke loop's two days (measured: with one thread per task every MLP artifact
was still bitwise equal, the LSTM and Transformer ones were not). Chapter 11's item (the reference
FMU, minutes) is left out here to keep CI short; it is the same mechanism, and its loops were
bitwise equal when run so."""

from __future__ import annotations

import os

import pytest
import torch

pytest.importorskip("ray", reason="the Ray executor needs ray (pip install 'vexcite[ray]')")

from store_compare import artifacts, differences  # noqa: E402
from vexcite.experiment.runs.executors import RayExecutor  # noqa: E402
from vexcite.experiment.runs.work import work_items  # noqa: E402

pytestmark = pytest.mark.slow  # the smoke plan on Ray: minutes


def test_ray_executor_gives_the_sequential_artifacts(built, tmp_path):
    old = os.environ.get("VEXCITE_ARTIFACTS")
    os.environ["VEXCITE_ARTIFACTS"] = str(tmp_path)
    try:
        report = RayExecutor(num_cpus=2, num_gpus=0, torch_threads=torch.get_num_threads()).run(
            work_items("smoke", with_reference=False), "smoke", progress=False)
    finally:
        if old is None:
            os.environ.pop("VEXCITE_ARTIFACTS", None)
        else:
            os.environ["VEXCITE_ARTIFACTS"] = old
    assert not report.failed and all(r.status == "done" for r in report.items)
    ray_store, book_store = tmp_path / "smoke", built["artifacts"]
    on_ray, in_book = artifacts(ray_store), artifacts(book_store)
    # the plan computes every model, closed loop and dataset the chapters compute, and nothing else
    expensive = {a for a in in_book if a.split("/")[0] in ("models", "loops", "datasets")
                 and not a.startswith("loops/reference-")}
    assert not expensive - on_ray, f"the chapters compute what no work item does: {sorted(expensive - on_ray)}"
    assert not on_ray - in_book, f"work items compute what no chapter reads: {sorted(on_ray - in_book)}"
    # equal to the chapters' own: weights, trajectories, tables (all but wall times)
    diffs = [d for a in sorted(on_ray) for d in differences(ray_store, book_store, a)]
    assert not diffs, "\n".join(diffs[:20])
    assert not list(ray_store.rglob(".*.tmp"))
