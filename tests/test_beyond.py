"""Beyond the paper: diagnostics on the plant itself, ensembles, fine-tuning from a model, mixing."""

import numpy as np
import pytest
import torch

from conftest import source_winters

from vexcite.buildings import buildings_from_frame, target_population
from vexcite.datasets import (DatasetSettings, generate_source_data, mix_datasets, plan_mean_range)
from vexcite.windows import StackedWindows, WindowDataset
from vexcite.diagnostics import causal_sensitivity, plant_step_response, response_test
from vexcite import experiment as ex
from vexcite.experiment import PAPER_TRAINING, Lever
from vexcite.models import EnsembleMLP, ModelSettings, build_model
from vexcite.mpc import GradientMPC, GradientSettings, cost_torch
from vexcite.mpc.plant import PlantModel
from vexcite.sim import Simulator
from vexcite.training import TrainSettings, train_stacked
from vexcite.weather import synthetic_weather


class PlantPredictor(torch.nn.Module):
    """The plant's own linear model as a predictor: T_hat = G u + c (G from the true dynamics)."""

    def __init__(self, G, c):
        super().__init__()
        self.G, self.c = torch.tensor(G), torch.tensor(c)

    def encode(self, lookback, future_weather):
        return {"c": self.c}

    def predict(self, ctx, u):
        return torch.einsum("nij,nj->ni", self.G, u.double()) + ctx["c"]


def test_diagnostics_on_the_plant_give_zero_acausality_and_the_true_response():
    blds = buildings_from_frame(target_population(3, seed=1))
    w = {c: synthetic_weather(c, 2, 0) for c in {b.city for b in blds}}
    sim = Simulator(blds, w, "2025-01-01", "2025-01-04")
    sim.run(np.full(60, 0.3), 60)
    G, c = PlantModel(sim).affine(sim.x, sim.w[:, sim.k:sim.k + 48])
    pred = PlantPredictor(G, c)
    lb, fw = torch.zeros(3, 96, 5, dtype=torch.float64), torch.zeros(3, 48, 3, dtype=torch.float64)
    cs = causal_sensitivity(pred, lb, fw, torch.full((3, 48), 0.4, dtype=torch.float64))
    assert cs["acausal_mean"] == 0.0 and cs["gain_0"] > 0
    true = plant_step_response(blds)
    rt = response_test(pred, lb, fw, true)
    np.testing.assert_allclose(rt["predicted"], true, rtol=1e-9, atol=1e-9)


@pytest.fixture(scope="module")
def data():
    pop, wA, wB = source_winters(3, seed=4)
    s = DatasetSettings(start="2025-01-01", end="2025-01-09", warmup_days=2)
    return generate_source_data(pop, wA, wB, schemes=["ramp", "prbs"], settings=s)


def _models(ds, n, causal=False):
    out = []
    for seed in range(n):
        torch.manual_seed(seed)
        out.append(build_model(ModelSettings("mlp", hidden=24, layers=3, causal=causal), ds.normalization).double().eval())
    return out


def test_ensemble_of_identical_models_equals_the_model_and_means_members(data):
    ds = WindowDataset(data["ramp"], "A", stride=11)
    b = ds.__getitems__(list(range(6)))
    lb, fw = b["lookback"].double(), b["future_weather"].double()
    u = torch.rand(6, 48, dtype=torch.float64)
    m, m2, m3 = _models(ds, 3)
    with torch.no_grad():
        one = m.predict(m.encode(lb, fw), u)
        ens = EnsembleMLP([[m, m, m]]).double()
        torch.testing.assert_close(ens(lb, fw, u), one, rtol=1e-12, atol=1e-12)
        # two configurations in one batch: a single model, and the mean of three members
        mixed = EnsembleMLP([[m2], [m, m2, m3]]).double()
        y = mixed(torch.cat([lb, lb]), torch.cat([fw, fw]), torch.cat([u, u]))
        mean3 = sum(x.predict(x.encode(lb, fw), u) for x in (m, m2, m3)) / 3
        torch.testing.assert_close(y[:6], m2.predict(m2.encode(lb, fw), u))
        torch.testing.assert_close(y[6:], mean3)
    # the written-out gradient equals autograd through the mean
    ctx = mixed.encode(torch.cat([lb, lb]), torch.cat([fw, fw]))
    uu = torch.cat([u, u]).requires_grad_(True)
    g_T = torch.randn(12, 48, dtype=torch.float64)
    (ref,) = torch.autograd.grad((mixed.predict(ctx, uu) * g_T).sum(), uu)
    T, vjp = mixed.predict_vjp(ctx, uu.detach())
    torch.testing.assert_close(vjp(g_T), ref)
    torch.testing.assert_close(T, y)


def test_finetuning_starts_from_the_given_models_and_mixing_keeps_every_series(data):
    tr, va = WindowDataset(data["ramp"], "A", stride=25), WindowDataset(data["ramp"], "B", stride=50)
    ts = TrainSettings(batch_size=8, lr=1e-2, epochs=3, seed=0, device="cpu")
    s = ModelSettings("mlp", hidden=24, layers=3)
    base = train_stacked(s, [(tr, va, ts)], progress=False)[0]
    other = WindowDataset(data["prbs"], "A", stride=25), WindowDataset(data["prbs"], "B", stride=50)
    ft = train_stacked(s, [(*other, TrainSettings(**{**ts.to_dict(), "lr": 1e-9, "epochs": 1}))],
                       init=[base.model], progress=False)[0]
    assert ft.model.normalization == base.model.normalization  # the source model's units are kept
    w0 = torch.cat([p.flatten() for p in base.model.parameters()])
    w1 = torch.cat([p.flatten() for p in ft.model.parameters()])
    assert torch.allclose(w0, w1, atol=1e-6)  # a negligible step from the given weights
    with pytest.raises(ValueError, match="one model per member"):
        train_stacked(s, [(tr, va, ts)], init=[], progress=False)
    mixed = mix_datasets(data)
    assert len(mixed) == len(data["ramp"]) + len(data["prbs"])
    assert {i.split(":")[0] for i in mixed["id"]} == {"ramp", "prbs"}
    assert len(WindowDataset(mixed, "A")) == 2 * len(WindowDataset(data["ramp"], "A"))


def test_lever_options_keep_paper_faithful_keys_and_train():
    ts = TrainSettings()
    assert "input_noise" not in ts.to_dict() and "horizon_tau" not in ts.to_dict()
    assert TrainSettings(input_noise=0.1).to_dict()["input_noise"] == 0.1
    assert "acausal_penalty" not in ts.to_dict()
    with pytest.raises(ValueError, match="horizon_tau must be"):
        TrainSettings(horizon_tau=-1.0)
    with pytest.raises(ValueError, match="acausal_penalty must be"):
        TrainSettings(acausal_penalty=-1.0)


def _w(r):
    return torch.cat([p.detach().flatten() for p in r.model.parameters()])


def test_a_mixed_stacked_group_trains_each_member_as_if_alone(data):
    """Causal and plain members, input noise, horizon weights and other strides in one group:
    every member ends where training it alone ends (its masks, draws and data are its own)."""
    tr, va = WindowDataset(data["ramp"], "A", stride=25), WindowDataset(data["ramp"], "B", stride=50)
    n_tr, n_va = len(tr), len(va)
    mixed = mix_datasets(data)
    tr_m = WindowDataset(mixed, "A", stride=49, n_windows=n_tr)
    va_m = WindowDataset(mixed, "B", stride=99, n_windows=n_va)
    base = dict(batch_size=8, lr=1e-2, epochs=2, patience=2, device="cpu")
    plain, causal = ModelSettings("mlp", hidden=24, layers=3), ModelSettings("mlp", hidden=24, layers=3, causal=True)
    members = [(plain, tr, va, TrainSettings(seed=0, **base)),
               (causal, tr, va, TrainSettings(seed=1, **base)),
               (plain, tr, va, TrainSettings(seed=2, input_noise=0.1, **base)),
               (causal, tr_m, va_m, TrainSettings(seed=3, horizon_tau=6.0, **base))]
    together = train_stacked([m[0] for m in members], [m[1:] for m in members], progress=False)
    for (ms, a, b, ts), r in zip(members, together):
        alone = train_stacked(ms, [(a, b, ts)], progress=False)[0]
        torch.testing.assert_close(_w(r), _w(alone), rtol=1e-5, atol=1e-6)
        assert r.model.settings.causal == ms.causal
    with pytest.raises(ValueError, match="differ in 'causal' only"):
        train_stacked([plain, ModelSettings("mlp", hidden=16, layers=3)], [m[1:] for m in members[:2]], progress=False)


def test_acausal_penalty_is_zero_for_a_causal_model_and_shrinks_acausal_sensitivity(data):
    tr, va = WindowDataset(data["ramp"], "A", stride=5), WindowDataset(data["ramp"], "B", stride=50)
    base = dict(batch_size=32, lr=3e-3, epochs=3, patience=3, device="cpu", seed=0)
    causal = ModelSettings("mlp", hidden=24, layers=3, causal=True)
    r0, r1 = train_stacked(causal, [(tr, va, TrainSettings(**base)), (tr, va, TrainSettings(acausal_penalty=50.0, **base))],
                           progress=False)
    torch.testing.assert_close(_w(r0), _w(r1))  # the penalty of a causal model is exactly zero
    plain = ModelSettings("mlp", hidden=24, layers=3)
    p0, p1 = train_stacked(plain, [(tr, va, TrainSettings(**base)), (tr, va, TrainSettings(acausal_penalty=50.0, **base))],
                           progress=False)
    b = va.__getitems__(list(range(0, len(va), max(1, len(va) // 16))))
    u = torch.rand(len(b["lookback"]), 48)
    a0 = causal_sensitivity(p0.model, b["lookback"], b["future_weather"], u)["acausal_mean"]
    a1 = causal_sensitivity(p1.model, b["lookback"], b["future_weather"], u)["acausal_mean"]
    assert a1 < 0.5 * a0


def test_window_selection_both_winters_and_mixed_geometry_fetch(data):
    df = data["ramp"]
    full = WindowDataset(df, "A", stride=3)
    sel = WindowDataset(df, "A", stride=3, n_windows=len(full) // 3)
    assert len(sel) == len(full) // 3
    i = len(sel) - 1
    torch.testing.assert_close(sel[i]["target"], full[int(sel._map[i])]["target"])
    ab = WindowDataset(df, "AB", stride=3)
    assert len(ab) == len(full) + len(WindowDataset(df, "B", stride=3))
    assert ab.ids[0].startswith("A:") and ab.ids[-1].startswith("B:")
    with pytest.raises(ValueError, match="n_windows"):
        WindowDataset(df, "A", stride=3, n_windows=len(full) + 1)
    with pytest.raises(ValueError, match="split"):
        WindowDataset(df, "AC")
    # one gather from datasets of different strides, selections and series counts
    other = WindowDataset(mix_datasets(data), "B", stride=7, n_windows=len(sel))
    fetch = StackedWindows([sel, other, ab])
    idx = [[0, 5, len(sel) - 1], [1, 2, 3], [4, len(ab) - 1, 9]]
    got = fetch(idx)
    want = torch.cat([d.__getitems__(i)["lookback"] for d, i in zip((sel, other, ab), idx)])
    torch.testing.assert_close(got["lookback"], want)
    lo, hi = plan_mean_range(df)
    assert 0.0 <= lo < hi <= 1.0


def test_scenario_objective_is_the_mean_of_the_members_objectives(data):
    ds = WindowDataset(data["ramp"], "A", stride=11)
    b = ds.__getitems__(list(range(4)))
    lb, fw = b["lookback"].double(), b["future_weather"].double()
    ms = _models(ds, 3)
    ens = EnsembleMLP([[ms[0]], ms, ms], scenarios=[False, True, False]).double()
    lb3, fw3 = torch.cat([lb] * 3), torch.cat([fw] * 3)
    ctx = ens.encode(lb3, fw3)
    u = torch.rand(4, 48, dtype=torch.float64).repeat(3, 1)  # the same plans in every configuration
    up = torch.rand(4, dtype=torch.float64).repeat(3)
    lo, hi = torch.full((12, 48), 20.0, dtype=torch.float64), torch.full((12, 48), 22.0, dtype=torch.float64)
    from vexcite.mpc.objective import cost_and_grads_torch

    c, g = ens.scenario_cost_and_grad(ctx, u, lambda T, E: cost_and_grads_torch(T, E(u), E(up), E(lo), E(hi)))
    uu = u.clone().requires_grad_(True)
    preds = [m.predict(m.encode(lb, fw), uu[4:8]) for m in ms]
    want_scen = sum(cost_torch(T, uu[4:8], up[4:8], lo[4:8], hi[4:8]) for T in preds) / 3
    with torch.no_grad():
        mean_pred = ens.predict(ctx, u)
    want_mean = cost_torch(mean_pred, u, up, lo, hi)
    torch.testing.assert_close(c[4:8], want_scen.detach())
    torch.testing.assert_close(c[:4], want_mean[:4])
    torch.testing.assert_close(c[8:], want_mean[8:])
    assert torch.all(c[4:8] >= c[8:] - 1e-9)  # Jensen: the spread costs
    (ref,) = torch.autograd.grad(want_scen.sum(), uu)
    torch.testing.assert_close(g[4:8], ref[4:8])
    # identical members: scenarios change nothing
    same = EnsembleMLP([[ms[0]] * 3], scenarios=True).double()
    c1, _ = same.scenario_cost_and_grad(same.encode(lb, fw), u[:4],
                                        lambda T, E: cost_and_grads_torch(T, E(u[:4]), E(up[:4]), E(lo[:4]), E(hi[:4])))
    torch.testing.assert_close(c1, cost_torch(ms[0].predict(ms[0].encode(lb, fw), u[:4]), u[:4], up[:4], lo[:4], hi[:4]))
    with pytest.raises(ValueError, match="gradient='auto'"):
        GradientMPC(same, settings=GradientSettings(gradient="autograd"))


def test_trust_region_keeps_the_plan_mean_in_its_band(data):
    ds = WindowDataset(data["ramp"], "A", stride=11)
    b = ds.__getitems__(list(range(4)))
    m = _models(ds, 1)[0].float()
    lo, hi = np.full(48, 15.0), np.full(48, 16.0)  # a band far below: the MPC wants u = 0
    free = GradientMPC(m, settings=GradientSettings(iterations=60))
    u0, _ = free.plan(b["lookback"], b["future_weather"], lo, hi, np.zeros(4))
    tr = GradientMPC(m, settings=GradientSettings(iterations=60), trust_rows=np.tile([1000.0, 0.6, 0.8], (4, 1)))
    u1, _ = tr.plan(b["lookback"], b["future_weather"], lo, hi, np.zeros(4))
    assert u0.mean(1).max() < 0.45 and np.all(u1.mean(1) > 0.57)
    # the autograd path gives the same plans
    ag = GradientMPC(m, settings=GradientSettings(iterations=60, gradient="autograd"), trust_rows=tr.trust_rows)
    u2, _ = ag.plan(b["lookback"], b["future_weather"], lo, hi, np.zeros(4))
    np.testing.assert_allclose(u2, u1, atol=1e-4)


def test_levers_are_checked():
    assert Lever("x").paper_faithful and not Lever("x", causal=True).paper_faithful
    assert Lever("x").training == PAPER_TRAINING and Lever("x", input_noise=0.1).training.input_noise == 0.1
    assert Lever("x", data="mix", causal=True).training.file_stem == "mix-causal"
    assert "name" not in Lever("x").settings() and "seeds" not in Lever("x", seeds=2).settings()
    for bad, msg in ((dict(data="chaos"), "data must be"), (dict(winters="C"), "winters"),
                     (dict(scenarios=True), "scenarios needs ensemble"), (dict(finetune=True, causal=True), "finetune"),
                     (dict(ensemble=True, seeds=1), "seeds"), (dict(trust=-1.0), "trust")):
        with pytest.raises(ValueError, match=msg):
            Lever("bad", **bad)


def test_causal_transformer_has_no_acausal_sensitivity(data):
    ds = WindowDataset(data["ramp"], "A", stride=11)
    b = ds.__getitems__(list(range(3)))
    torch.manual_seed(0)
    m = build_model(ModelSettings("transformer", hidden=16, layers=1, heads=2, causal=True), ds.normalization)
    cs = causal_sensitivity(m, b["lookback"], b["future_weather"], torch.rand(3, 48))
    J = cs["jacobian"]
    assert np.all(J[:, np.triu_indices(48, 1)[0], np.triu_indices(48, 1)[1]] == 0.0) and cs["gain_0"] != 0


def test_data_scale_profiles_change_only_the_mlp_windows_seeds_and_levers():
    import dataclasses

    p = ex.get_profile("paper-mlp")
    q = ex.data_scale_profile(p, 16)
    assert q.name == p.name  # the same artifact store
    assert q.training.mlp.train == dataclasses.replace(p.training.mlp.train, stride=16, val_stride=16)
    assert q.training.mlp.seeds == p.training.mlp.seeds[:3] and q.training.lstm == p.training.lstm
    assert [lv.name for lv in q.beyond.levers] == list(p.data_scale.levers)
    assert (q.loop, q.mpc, q.dataset, q.n_targets) == (p.loop, p.mpc, p.dataset, p.n_targets)
    full = ex.data_scale_profile(p, 1)
    n = {s: ex.lever_geometry(ex.data_scale_profile(p, s), full.beyond.levers[0].training).n_train
         for s in p.data_scale.strides}
    assert n[1] > n[2] > n[4] > n[8] > n[16] and 15 < n[1] / n[16] < 17
    with pytest.raises(ValueError, match="stride must be one of"):
        ex.data_scale_profile(p, 3)
    with pytest.raises(ValueError, match="no data-scale plan"):
        ex.data_scale_profile("quick", 16)
    with pytest.raises(ValueError, match="strides must be integers"):
        ex.DataScalePlan(strides=(0,))


def test_chapter_10_configurations_are_chosen_by_name_and_checked():
    p = ex.get_profile("paper-mlp")
    configs = ex.beyond_configurations(p)
    assert configs[0] == ex.control_row_label(p) == "MLP - Ramp, 200 iterations (chapter 4)"
    assert list(configs[1:]) == [lv.name for lv in p.beyond.levers]
    assert ex.beyond_selection(p, ["mixed schemes", configs[0]]) == (configs[0], "mixed schemes")  # table order
    assert ex.beyond_selection(p) == configs
    assert [lv.name for lv in ex.levers_named(p, ["mixed schemes", configs[1]])] == ["mixed schemes", configs[1]]
    for bad in (["no such lever"], []):
        with pytest.raises(ValueError, match="chapter-10 configurations"):
            ex.beyond_selection(p, bad)
        with pytest.raises(ValueError, match="levers"):
            ex.levers_named(p, bad)
    with pytest.raises(TypeError, match="configs must be a sequence of profile .paper-mlp..s chapter-10 configurations"):
        ex.beyond_selection(p, "mixed schemes")
    with pytest.raises(ValueError, match="not fine-tuned"):
        ex.lever_configurations("quick", ["fine-tuned on the target's December"], progress=False)


def test_a_paper_faithful_lever_whose_mpc_is_chapter_4s_reads_chapter_4s_loop():
    """Where chapter 10's optimiser, targets and period are chapter 4's (paper-mlp), a seed's
    paper-faithful configuration is chapter 4's closed loop of that model; in quick (25 warm-started
    iterations against chapter 4's 50) it is a loop of its own, and so is any other lever."""
    def config(profile, name, seed=0):
        lv = next(lv for lv in ex.get_profile(profile).beyond.levers if lv.name == name)
        return ex.LeverConfiguration(lv, seed, [], ex.TrustRegion(0.0, 0.0, 1.0))

    faithful = "MLP - Ramp (paper-faithful)"
    assert ex.is_chapter4_loop(ex.get_profile("paper-mlp"), config("paper-mlp", faithful))
    assert not ex.is_chapter4_loop(ex.get_profile("quick"), config("quick", faithful))
    assert not ex.is_chapter4_loop(ex.get_profile("paper-mlp"), config("paper-mlp", "mixed schemes"))
    assert not ex.is_chapter4_loop(ex.get_profile("paper-mlp"),
                                   config("paper-mlp", "causal ensemble, spread in the objective", None))
    trust = next(lv for lv in ex.get_profile("quick").beyond.levers if lv.trust)
    assert not ex.is_chapter4_loop(ex.get_profile("smoke"), ex.LeverConfiguration(trust, 0, [], ex.TrustRegion(
        trust.trust, 0.0, 1.0)))
