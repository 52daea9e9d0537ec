"""MPC, baselines and the closed loop on small real problems (paper §2.2-§2.4; the book's Methods
page, *MPC*)."""

import numpy as np
import pandas as pd
import pytest
import torch

from vexcite.buildings import buildings_from_frame, target_population
from vexcite.control import PILaw, epoch_seconds
from vexcite.evaluation import bootstrap_ci, costs, prediction_mae
from vexcite.models.linear import LAGS, arx_design, fit_arx
from vexcite.mpc import (GradientMPC, GradientSettings, LinearMPC, LoopSettings, NeuralMPC, OracleMPC,
                         PIBaseline, QPMPC, Weights, cost_numpy, horizon_band, run_closed_loop)
from vexcite.mpc.plant import PlantModel
from vexcite.sim import Simulator, simulate
from vexcite.weather import synthetic_weather


@pytest.fixture(scope="module")
def targets():
    return buildings_from_frame(target_population(4, seed=1))


@pytest.fixture(scope="module")
def tweather(targets):
    return {c: synthetic_weather(c, 2, 0) for c in sorted({b.city for b in targets})}


@pytest.fixture(scope="module")
def problem(targets, tweather):
    """A real MPC step: the plant's affine prediction at 2 Jan 05:00 after a day at u = 0.3."""
    sim = Simulator(targets, tweather, "2025-01-01", "2025-01-04")
    sim.run(np.full(116, 0.3), 116)
    pm = PlantModel(sim)
    G, c = pm.affine(sim.x, sim.w[:, sim.k:sim.k + 48])
    lo, hi = horizon_band(epoch_seconds(sim.time), 48)
    return G, c, lo, hi, np.full(4, 0.3)


class AffinePredictor(torch.nn.Module):
    """T_hat = G u + c as a torch predictor (a user-side wrapper of an affine model)."""

    def __init__(self, G, c):
        super().__init__()
        self.G = torch.tensor(G)
        self.c = torch.tensor(c)

    def encode(self, lookback, future_weather):
        return {}

    def predict(self, ctx, u):
        return torch.einsum("nij,nj->ni", self.G.to(u.dtype), u) + self.c.to(u.dtype)


def test_qp_in_blocks_equals_one_problem_to_its_tolerance(problem):
    """Independent OSQP problems of a few buildings each: the same optimum, each block's own status."""
    G, c, lo, hi, up = problem
    one, _ = QPMPC(4).solve(G, c, lo, hi, up)
    qp = QPMPC(4, rows_per_solve=3)
    blocks, info = qp.solve(G, c, lo, hi, up)
    assert len(qp.blocks) == 2 and info["status"] == "solved" and info["fallback"].shape == (4,)
    np.testing.assert_allclose(blocks, one, atol=2e-3)
    assert qp.last_solution.shape == (4, 2, 48) and qp.n_solves == 1
    Gb = G.copy()
    Gb[3, 5, 2] = np.nan  # a bad row falls back alone, in its own block
    plan, info = qp.solve(Gb, c, lo, hi, up)
    assert info["fallback"].tolist() == [False, False, False, True] and qp.n_fallback == 1
    with pytest.raises(ValueError, match="rows_per_solve"):
        QPMPC(4, rows_per_solve=0)


def test_qp_optimum_respects_constraints(problem):
    G, c, lo, hi, up = problem
    qp = QPMPC(4)
    plan, info = qp.solve(G, c, lo, hi, up)
    assert info["status"] == "solved" and not info["fallback"].any()
    assert plan.min() >= 0 and plan.max() <= 1
    z = qp.last_solution
    assert z[:, 1].min() >= -1e-6  # eps >= 0
    T = np.einsum("nij,nj->ni", G, plan) + c
    eps = np.maximum(0, np.maximum(lo - T, T - hi))
    np.testing.assert_allclose(z[:, 1], eps, atol=2e-3)  # slack equals the violation at the optimum
    # the QP's optimum is no worse than nearby perturbations (convexity + optimality)
    base = cost_numpy(T, plan, up, lo, hi)
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = np.clip(plan + rng.normal(0, 0.02, plan.shape), 0, 1)
        assert np.all(cost_numpy(np.einsum("nij,nj->ni", G, p) + c, p, up, lo, hi) >= base - 1e-4)


def test_qp_meets_a_reachable_band_exactly(problem):
    G, c, lo, hi, up = problem
    # a band the plant reaches with u = 0.5 held: centred on that trajectory, 1 K wide
    T_half = np.einsum("nij,nj->ni", G, np.full((4, 48), 0.5)) + c
    # with discomfort dominating the objective the optimum sits inside the band
    plan, _ = QPMPC(4, weights=Weights(1e6, 1.0, 0.0)).solve(G, c, T_half - 0.5, T_half + 0.5, up)
    T = np.einsum("nij,nj->ni", G, plan) + c
    assert np.all(T >= T_half - 0.5 - 1e-3) and np.all(T <= T_half + 0.5 + 1e-3)


def test_gradient_mpc_reaches_the_qp_optimum_on_a_linear_predictor(problem):
    G, c, lo, hi, up = problem
    qp_plan, _ = QPMPC(4).solve(G, c, lo, hi, up)
    qp_cost = cost_numpy(np.einsum("nij,nj->ni", G, qp_plan) + c, qp_plan, up, lo, hi)
    mpc = GradientMPC(AffinePredictor(G, c), settings=GradientSettings(iterations=200))
    plan, info = mpc.plan(np.zeros((4, 96, 5)), np.zeros((4, 48, 3)), lo, hi, up)
    g_cost = cost_numpy(np.einsum("nij,nj->ni", G, plan) + c, plan, up, lo, hi)
    assert plan.min() >= 0 and plan.max() <= 1
    assert np.all(g_cost <= qp_cost * 1.02 + 1e-6)
    np.testing.assert_allclose(info["cost"], g_cost, rtol=1e-4)  # float32 vs float64


def test_gradient_mpc_keeps_the_best_iterate_and_warm_starts(problem):
    G, c, lo, hi, up = problem
    mpc = GradientMPC(AffinePredictor(G, c), settings=GradientSettings(iterations=30))
    _, info = mpc.plan(np.zeros((4, 96, 5)), np.zeros((4, 48, 3)), lo, hi, up, record=True)
    curve = info["curve"]
    assert np.all(np.diff(curve, axis=0) <= 1e-9)  # best-so-far never increases
    first = mpc.initial_plan(4)
    np.testing.assert_allclose(first[:, :-1], mpc._prev[:, 1:])  # shifted previous plan


def test_arx_recovers_known_coefficients():
    rng = np.random.default_rng(5)
    N, K = 3, 3000
    theta = np.zeros((N, 19))
    theta[:, 0] = 0.5
    theta[:, 1:7] = [0.8, 0.3, 0.1, 0.05, 0.02, 0.01]
    theta[:, 7:10] = [0.02, 0.01, 0.005]
    theta[:, 10:14] = [1e-3, 5e-4, 2e-4, 1e-4]
    theta[:, 14:18] = [2e-3, 1e-3, 5e-4, 2e-4]
    theta[:, 18] = 0.95
    s = {"u": rng.uniform(0, 1, (N, K)), "T_out": rng.normal(0, 5, (N, K)),
         "Q_dir": rng.uniform(0, 500, (N, K)), "Q_dif": rng.uniform(0, 200, (N, K)), "T": np.zeros((N, K))}
    s["T"][:, :10] = 20.0
    for k in range(10, K):
        x = arx_design(s, np.array([k]))[:, 0]
        s["T"][:, k] = (x * theta).sum(1) + rng.normal(0, 1e-4, N)
    m = fit_arx(s, K, 1152)
    np.testing.assert_allclose(m.theta, theta, atol=2e-3)
    # rolled out over a horizon, the affine form equals the recursion
    past = {k: v[:, :K - 48] for k, v in s.items()}
    fut = {k: s[k][:, K - 48:] for k in ("T_out", "Q_dir", "Q_dif")}
    G, cc = m.rollout_matrices({k: v[:, -8:] for k, v in past.items()}, fut, 48)
    pred = np.einsum("nij,nj->ni", G, s["u"][:, K - 48:]) + cc
    np.testing.assert_allclose(pred, s["T"][:, K - 48:], atol=0.05)
    assert np.allclose(np.triu(G[0], 1), 0)  # causal


def test_pi_holds_a_constant_set_point_in_steady_conditions(targets, tweather):
    steady = {}
    for city, f in tweather.items():
        g = f.assign(T_out=0.0, Q_dir=0.0, Q_dif=0.0, Q_glo=0.0)
        g.attrs = dict(f.attrs)
        steady[city] = g
    r = simulate(targets, steady, PILaw(21.0), "2025-01-01", "2025-01-15", warmup="30D")
    assert np.all(np.abs(r.T[:, -96:] - 21.0) < 0.01)
    assert np.all(r.u[:, -96:].std(axis=1) < 0.01)


def test_costs_on_a_hand_made_trajectory():
    T = np.array([[20.5, 19.0, 22.0, 25.0]])
    u2 = np.array([[0.25, 1.0, 0.0, 0.04]])
    lo = np.array([20.0, 20.0, 17.0, 17.0])
    hi = np.array([21.0, 21.0, 24.0, 24.0])
    c = costs(T, u2, lo, hi, Weights(2.0, 1.0, 10.0))
    assert c.discomfort[0] == pytest.approx(0 + 1.0 + 0 + 1.0)
    assert c.heating[0] == pytest.approx(1.29)
    assert c.total[0] == pytest.approx(2 * 2.0 + 1.29)
    assert c.normalized[0] == pytest.approx((2 * 2.0 + 1.29) / 2)
    est, lo_, hi_ = bootstrap_ci(np.array([10.0, 12, 11, 9]), np.array([8.0, 9, 10, 8]))
    assert est == pytest.approx((42 - 35) / 42) and lo_ <= est <= hi_


def test_bad_inputs(problem):
    G, c, lo, hi, up = problem
    with pytest.raises(ValueError, match="w1"):
        Weights(1.0, -1.0, 10.0)
    with pytest.raises(ValueError, match="T_low > T_up"):
        QPMPC(4).solve(G, c, hi, lo, up)
    with pytest.raises(ValueError, match="T_low > T_up"):
        costs(np.zeros((1, 2)), np.zeros((1, 2)), [21, 21], [20, 20])
    with pytest.raises(ValueError, match="iterations"):
        GradientSettings(iterations=0)
    with pytest.raises(ValueError, match="start"):
        run_closed_loop(target_population(2, seed=1), {}, PIBaseline(),
                        LoopSettings(start="2025-02-01", end="2025-01-15"))


class NaNForOne(AffinePredictor):
    def predict(self, ctx, u):
        y = super().predict(ctx, u)
        return torch.cat([y[:1] * float("nan"), y[1:]])


def test_nan_predictor_falls_back_and_the_run_goes_on(targets, tweather):
    s = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-01 06:00")
    G = np.tile(np.tril(np.full((48, 48), 0.1)), (4, 1, 1))
    ctrl = NeuralMPC(NaNForOne(G, np.full((4, 48), 20.0)), settings=GradientSettings(iterations=5))
    r = run_closed_loop(targets, tweather, ctrl, s)
    assert r.fallbacks == 24  # building 0 at each of the 24 steps
    assert np.all(np.isfinite(r.T)) and np.all((r.u >= 0) & (r.u <= 1))


def test_closed_loop_short_run_orders_the_controllers(targets, tweather):
    """Two days of January: the oracle MPC costs no more than PI and the linear MPC."""
    s = LoopSettings(start="2025-01-01", end="2025-01-03")
    res = {C.__name__: run_closed_loop(targets, tweather, C(), s) for C in (PIBaseline, OracleMPC, LinearMPC)}
    tot = {k: costs(r.T, r.u2, r.T_low, r.T_up).total.mean() for k, r in res.items()}
    assert tot["OracleMPC"] <= tot["PIBaseline"] and tot["OracleMPC"] <= tot["LinearMPC"] * 1.001
    o = res["OracleMPC"]
    assert o.predictions.shape == (4, 192, 48) and o.fallbacks == 0
    # the oracle's 1-step predictions are exact
    np.testing.assert_allclose(o.predictions[:, :, 0], o.T, atol=1e-4)
    # PI's logged u2 is the 90 s mean of u^2 (>= the square of the mean)
    p = res["PIBaseline"]
    assert np.all(p.u2 >= p.u**2 - 1e-12)
    # prediction_mae lines up the 1 h-ahead target: a persistence forecast T_hat = T_now gives
    # exactly the mean |T[k-1] - T[k+3]| over the evaluated steps
    mae = prediction_mae(lambda lb, fw, u: lb[:, -1, :1] + 0 * u, p.history, p.k0, p.k0 + 192)
    T = p.history["T"]
    ks = np.arange(p.k0, p.k0 + 192 - 48 + 1)
    np.testing.assert_allclose(mae, np.abs(T[:, ks - 1] - T[:, ks + 3]).mean(axis=1))


def test_stacked_batch_equals_separate_runs(targets, tweather):
    """Models sharing one MPC batch (copies of the targets) give each model's own closed loop."""
    from vexcite.models import ModelSettings, build_model, stack_models
    from vexcite.mpc.loop import split_copies

    norm = {"T": (21.0, 2.0), "T_out": (2.0, 5.0), "Q_dir": (40.0, 100.0), "Q_dif": (30.0, 50.0), "u": (0.5, 0.3)}
    ms = []
    for seed in (0, 1):
        torch.manual_seed(seed)
        ms.append(build_model(ModelSettings("mlp", hidden=16, layers=2), norm).double())
    s = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-01 12:00")
    g = GradientSettings(iterations=10, dtype="float64")
    single = [run_closed_loop(targets, tweather, NeuralMPC(m, settings=g), s) for m in ms]
    both = run_closed_loop(targets, tweather, NeuralMPC(stack_models(ms), settings=g), s, copies=2)
    for a, b in zip(single, split_copies(both, 2)):
        np.testing.assert_allclose(b.T, a.T, atol=1e-8)
        np.testing.assert_allclose(b.u, a.u, atol=1e-8)


def test_row_weights_equal_separate_weight_runs(problem):
    G, c, lo, hi, up = problem
    pred = AffinePredictor(np.concatenate([G, G]), np.concatenate([c, c]))
    w_a, w_b = Weights(1, 1, 10), Weights(100, 1, 10)
    rw = np.array([[1, 1, 10]] * 4 + [[100, 1, 10]] * 4, float)
    both, _ = GradientMPC(pred, settings=GradientSettings(iterations=50, dtype="float64")).plan(
        np.zeros((8, 96, 5)), np.zeros((8, 48, 3)), lo, hi, np.concatenate([up, up]), row_weights=rw)
    for k, w in enumerate((w_a, w_b)):
        one, _ = GradientMPC(AffinePredictor(G, c), weights=w,
                             settings=GradientSettings(iterations=50, dtype="float64")).plan(
            np.zeros((4, 96, 5)), np.zeros((4, 48, 3)), lo, hi, up)
        np.testing.assert_allclose(both[4 * k:4 * (k + 1)], one, atol=1e-10)


@pytest.mark.parametrize("output", ["absolute", "residual"])
def test_written_out_mlp_gradient_equals_autograd(problem, output):
    """The MLP's predict_vjp path gives autograd's plans (single and stacked, per-row weights)."""
    from vexcite.models import ModelSettings, build_model, stack_models
    from vexcite.mpc.objective import cost_and_grads_torch, cost_torch

    _, _, lo, hi, up = problem
    norm = {"T": (21.0, 2.0), "T_out": (2.0, 5.0), "Q_dir": (40.0, 100.0), "Q_dif": (30.0, 50.0), "u": (0.5, 0.3)}
    ms = []
    for seed in (0, 1):
        torch.manual_seed(seed)
        ms.append(build_model(ModelSettings("mlp", hidden=24, layers=3, output=output), norm).double())
    rng = np.random.default_rng(0)
    lb = np.concatenate([rng.normal(21, 1, (4, 96, 1)), rng.normal(2, 4, (4, 96, 1)), rng.uniform(0, 300, (4, 96, 2)),
                         rng.uniform(0, 1, (4, 96, 1))], axis=2)
    fw = np.concatenate([rng.normal(2, 4, (4, 48, 1)), rng.uniform(0, 300, (4, 48, 2))], axis=2)
    # the cost's written-out partials equal autograd's
    T = torch.tensor(rng.normal(21, 2, (4, 48)), requires_grad=True)
    u = torch.tensor(rng.uniform(0, 1, (4, 48)), requires_grad=True)
    a = [torch.tensor(x) for x in (up, lo, hi)]
    gT, gu = torch.autograd.grad(cost_torch(T, u, *a).sum(), (T, u))
    J, gT2, gu2 = cost_and_grads_torch(T.detach(), u.detach(), *a)
    torch.testing.assert_close(J, cost_torch(T, u, *a).detach())
    torch.testing.assert_close(gT2, gT)
    torch.testing.assert_close(gu2, gu)
    for pred, B in ((ms[0], 4), (stack_models(ms), 8)):
        args = (np.concatenate([lb] * (B // 4)), np.concatenate([fw] * (B // 4)), lo, hi,
                np.concatenate([up] * (B // 4)))
        rw = np.tile([[1, 1, 10], [30, 1, 10]], (B // 2, 1)).astype(float)
        plans = {}
        for mode in ("auto", "autograd"):
            mpc = GradientMPC(pred, settings=GradientSettings(iterations=40, dtype="float64", gradient=mode))
            assert (mpc._vjp_model is not None) == (mode == "auto")
            plans[mode] = [mpc.plan(*args, row_weights=rw)[0] for _ in range(2)]  # the second warm-started
        for x, y in zip(plans["auto"], plans["autograd"]):
            np.testing.assert_allclose(x, y, atol=1e-9)
        assert np.ptp(plans["auto"][0]) > 0.01  # a non-trivial plan


def test_controllers_declare_their_kind_and_warmup_through_the_protocol(targets, tweather):
    """A controller of one's own runs through the protocol; the loop refuses what does not follow it."""
    from vexcite.mpc import ControllerKind, StandardOperationBaseline

    class HalfPower:
        name, kind = "half power", ControllerKind.SUBSTEP

        def warmup_steps(self, settings):
            return 0

        def law(self, warmup):
            return lambda T, t: np.full(T.shape, 0.5)

    s = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-01 06:00")
    r = run_closed_loop(targets, tweather, HalfPower(), s)
    assert r.controller == "half power" and r.predictions is None
    np.testing.assert_array_equal(r.u, 0.5)
    # standard operation continues the warm-up's law: its u follows the warm-up's P control
    std = run_closed_loop(targets, tweather, StandardOperationBaseline(), s)
    assert std.controller == "standard operation" and not np.allclose(std.u, 0.5)
    with pytest.raises(TypeError, match="controller protocol"):
        run_closed_loop(targets, tweather, object(), s)
    # the linear MPC needs 12 days of history before its first fit: a 3-day warm-up is refused
    assert LinearMPC().warmup_steps(s) == 12 * 96 + 8
    with pytest.raises(ValueError, match="has 288 15-min steps, 'linear MPC' reads 1160"):
        run_closed_loop(targets, tweather, LinearMPC(), s)


def test_a_disturbance_observer_removes_a_persistent_prediction_error(targets, tweather):
    """A model that predicts every room 3 K colder than it is: the observer's filtered 15-min error takes
    the offset out of the predictions the plan optimises (and the loop logs), and the plan heats less."""
    s = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-01 12:00")
    G = np.tile(np.tril(np.full((48, 48), 0.1)), (4, 1, 1))
    model = AffinePredictor(G, np.full((4, 48), 17.0))
    g = GradientSettings(iterations=20)
    plain = run_closed_loop(targets, tweather, NeuralMPC(model, settings=g), s)
    observed = run_closed_loop(targets, tweather, NeuralMPC(model, settings=g, observer_gain=0.5), s)

    def error(r):  # the logged 15-min prediction against the reading it predicted, after the first hour
        return np.abs(r.predictions[:, 4:, 0] - r.T[:, 4:]).mean()

    assert error(observed) < 0.25 * error(plain)
    assert observed.u.mean() < plain.u.mean()
    with pytest.raises(ValueError, match="observer_gain"):
        NeuralMPC(model, observer_gain=1.5)
