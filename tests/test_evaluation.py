"""Bootstrap intervals of the verdicts: over targets, and over targets and seeds together."""

import numpy as np
import pytest

from vexcite.evaluation import bootstrap_ci, bootstrap_ci_seeds


def test_seed_bootstrap_reduces_to_the_target_bootstrap_for_one_seed():
    rng = np.random.default_rng(3)
    bench = rng.uniform(500, 900, 32)
    model = bench * rng.uniform(0.8, 1.0, 32)
    assert bootstrap_ci_seeds(bench, model[:, None]) == pytest.approx(bootstrap_ci(bench, model))
    est, lo, hi = bootstrap_ci_seeds(bench, model)
    assert lo < est < hi and est == pytest.approx((bench.mean() - model.mean()) / bench.mean())


def test_disagreeing_seeds_widen_the_interval():
    rng = np.random.default_rng(4)
    bench = rng.uniform(500, 900, 32)
    per_target = bench * 0.9
    agree = np.repeat(per_target[:, None], 5, axis=1)
    offsets = np.array([-200.0, -100.0, 0.0, 100.0, 200.0])  # seeds far apart, same mean
    disagree = per_target[:, None] + offsets[None, :]
    e1, lo1, hi1 = bootstrap_ci_seeds(bench, agree)
    e2, lo2, hi2 = bootstrap_ci_seeds(bench, disagree)
    assert e1 == pytest.approx(e2)
    assert (hi2 - lo2) > 3 * (hi1 - lo1)


@pytest.mark.parametrize("model", [np.ones(3), np.ones((4, 2, 1)), np.array([1.0, np.nan, 1.0, 1.0])])
def test_bad_shapes_and_values_are_refused(model):
    with pytest.raises(ValueError, match="model must be finite costs"):
        bootstrap_ci_seeds(np.ones(4), model)
