"""Beyond the paper: diagnostics on the plant itself, ensembles, fine-tuning from a model, mixing."""

import numpy as np
import pytest
import torch

from conftest import source_winters

from vexcite.buildings import buildings_from_frame, target_population
from vexcite.datasets import DatasetSettings, WindowDataset, generate_source_data, mix_datasets
from vexcite.diagnostics import causal_sensitivity, plant_step_response, response_test
from vexcite.models import EnsembleMLP, ModelSettings, build_model, stack_models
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
    with pytest.raises(ValueError, match="input_noise and horizon_tau"):
        TrainSettings(horizon_tau=-1.0)
