"""Generalized models and their training on small real problems (paper §2.3.2, Appendix A)."""

import dataclasses

import numpy as np
import pytest
import torch

from conftest import source_winters

from vexcite.datasets import DatasetSettings, generate_source_data
from vexcite.windows import WindowDataset
from vexcite.models import CheckpointError, ModelSettings, PAPER_SETTINGS, build_model, load_model, save_model
from vexcite.training import TrainSettings, train

ARCH = {
    "mlp": ModelSettings("mlp", hidden=32, layers=2),
    "lstm": ModelSettings("lstm", hidden=24, layers=2),
    "transformer": ModelSettings("transformer", hidden=32, layers=2, heads=4),
}


@pytest.fixture(scope="module")
def data():
    pop, wA, wB = source_winters(3, seed=4)
    s = DatasetSettings(start="2025-01-01", end="2025-01-09", warmup_days=2)
    return generate_source_data(pop, wA, wB, schemes=["ramp"], settings=s)["ramp"]


@pytest.fixture(scope="module")
def batch(data):
    ds = WindowDataset(data, "A", stride=7)
    return ds, ds.__getitems__(list(range(16)))


@pytest.mark.parametrize("arch", list(ARCH))
def test_overfits_a_tiny_dataset(arch, data):
    ds = WindowDataset(data, "A", stride=97)  # a handful of windows
    assert len(ds) <= 24
    torch.manual_seed(0)
    m = build_model(ARCH[arch], ds.normalization)
    b = ds.__getitems__(list(range(len(ds))))
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    tgt = m.normalised_target(b["target"], b["lookback"])
    first = None
    for i in range(400):
        out = m.forward_normalised(b["lookback"], b["future_weather"], b["future_u"])
        loss = ((out - tgt) ** 2).mean()
        first = float(loss.detach()) if first is None else first
        opt.zero_grad(); loss.backward(); opt.step()
    assert float(loss.detach()) < first / 100


@pytest.mark.parametrize("arch", list(ARCH))
def test_encode_predict_equals_forward_and_gradient_matches_fd(arch, batch):
    ds, b = batch
    torch.manual_seed(1)
    m = build_model(ARCH[arch], ds.normalization).double().eval()
    lb, fw = b["lookback"].double(), b["future_weather"].double()
    u = b["future_u"].double().clone().requires_grad_(True)
    ctx = m.encode(lb, fw)
    y = m.predict(ctx, u)
    torch.testing.assert_close(y, m(lb, fw, u), rtol=0, atol=1e-12)
    assert y.shape == (16, 48)
    w = torch.linspace(-1, 1, 48, dtype=torch.float64)
    (y * w).sum().backward()
    g = u.grad[0].clone()
    eps = 1e-6
    with torch.no_grad():
        for j in (0, 5, 20, 47):
            up, dn = u.detach().clone(), u.detach().clone()
            up[0, j] += eps; dn[0, j] -= eps
            fd = ((m.predict(ctx, up)[0] - m.predict(ctx, dn)[0]) * w).sum() / (2 * eps)
            assert float(fd) == pytest.approx(float(g[j]), rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("arch", list(ARCH))
def test_save_load_round_trip_bit_exact(arch, batch, tmp_path):
    ds, b = batch
    torch.manual_seed(2)
    m = build_model(ARCH[arch], ds.normalization).eval()
    p = save_model(m, tmp_path / f"{arch}.pt", extra={"log": [1, 2]})
    m2, extra = load_model(p, ARCH[arch])
    assert extra == {"log": [1, 2]}
    for (k, v), (k2, v2) in zip(m.state_dict().items(), m2.state_dict().items()):
        assert k == k2 and torch.equal(v, v2)
    with torch.no_grad():
        assert torch.equal(m(b["lookback"], b["future_weather"], b["future_u"]),
                           m2(b["lookback"], b["future_weather"], b["future_u"]))


def test_wrong_checkpoint_and_inputs_raise(batch, tmp_path):
    ds, b = batch
    m = build_model(ARCH["mlp"], ds.normalization)
    p = save_model(m, tmp_path / "m.pt")
    with pytest.raises(CheckpointError, match="other settings"):
        load_model(p, ARCH["lstm"])
    with pytest.raises(CheckpointError, match="other settings"):
        load_model(p, ModelSettings("mlp", hidden=33, layers=2))
    (tmp_path / "junk.pt").write_bytes(b"not a model")
    with pytest.raises(CheckpointError):
        load_model(tmp_path / "junk.pt")
    with pytest.raises(ValueError, match="lookback must have shape"):
        m(b["lookback"][:, :50], b["future_weather"], b["future_u"])
    bad = b["lookback"].clone(); bad[0, 3, 1] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        m(bad, b["future_weather"], b["future_u"])
    with pytest.raises(ValueError, match="u must have shape"):
        m(b["lookback"], b["future_weather"], b["future_u"][:, :10])


def test_paper_settings_are_appendix_A():
    mlp, lstm, tf = (PAPER_SETTINGS[a] for a in ("mlp", "lstm", "transformer"))
    assert (mlp[0].hidden, mlp[0].layers, mlp[1], mlp[2]) == (125, 3, 64, 1e-3)
    assert (lstm[0].hidden, lstm[0].layers, lstm[1], lstm[2]) == (192, 3, 96, 1e-3)
    assert (tf[0].hidden, tf[0].layers, tf[0].heads, tf[1], tf[2]) == (192, 3, 4, 128, 4e-4)


def _weights(m):
    return torch.cat([p.detach().flatten() for p in m.parameters()])


@pytest.mark.parametrize("arch", ["mlp", "transformer"])
def test_training_is_deterministic_and_resumable(arch, data, tmp_path):
    tr = WindowDataset(data, "A", stride=25)
    va = WindowDataset(data, "B", stride=50)
    ts = TrainSettings(batch_size=8, lr=1e-3, epochs=4, patience=10, seed=3, device="cpu")
    a = train(ARCH[arch], tr, va, ts, progress=False)
    b = train(ARCH[arch], tr, va, ts, progress=False)
    assert torch.equal(_weights(a.model), _weights(b.model))
    assert [r["val_loss"] for r in a.log] == [r["val_loss"] for r in b.log]
    assert a.log[-1]["train_loss"] < a.log[0]["train_loss"]
    ck = tmp_path / "ck.pt"
    part = train(ARCH[arch], tr, va, ts, checkpoint=ck, progress=False, stop_after=2)
    assert len(part.log) == 2
    rest = train(ARCH[arch], tr, va, ts, checkpoint=ck, progress=False)
    assert len(rest.log) == 4
    assert torch.equal(_weights(rest.model), _weights(a.model))
    c = train(ARCH[arch], tr, va, TrainSettings(**{**ts.to_dict(), "seed": 4}), progress=False)
    assert not torch.equal(_weights(c.model), _weights(a.model))


def test_early_stopping_keeps_best_checkpoint(data):
    tr = WindowDataset(data, "A", stride=25)
    va = WindowDataset(data, "B", stride=50)
    r = train(ARCH["mlp"], tr, va, TrainSettings(batch_size=8, lr=0.05, epochs=40, patience=2,
                                                  seed=0, device="cpu"), progress=False)
    vals = [x["val_loss"] for x in r.log]
    assert r.best_epoch == int(np.argmin(vals)) and r.best_val == min(vals)
    assert len(vals) <= r.best_epoch + 3  # stopped `patience` epochs after the best
    from vexcite.training import evaluate
    assert evaluate(r.model, va)["mse"] == pytest.approx(r.best_val, rel=1e-5)


@pytest.mark.parametrize("arch", ["mlp", "lstm", "transformer"])
def test_stacked_models_equal_each_model(arch, batch):
    """The stack of each architecture (batched networks for MLPs and Transformers, the generic
    one-call-per-model stack for LSTMs) predicts what each member does."""
    from vexcite.models import StackedMLP, StackedPredictor, StackedTransformer, stack_models

    ds, b = batch
    models = []
    for seed in range(3):
        torch.manual_seed(seed)
        models.append(build_model(ARCH[arch], {k: (v[0] + seed, v[1] * (1 + seed)) for k, v in
                                               ds.normalization.items()}).double().eval())
    st = stack_models(models).double()
    assert isinstance(st, {"mlp": StackedMLP, "lstm": StackedPredictor, "transformer": StackedTransformer}[arch])
    lb = torch.cat([b["lookback"].double()] * 3)
    fw = torch.cat([b["future_weather"].double()] * 3)
    u = torch.rand(48 * 0 + 48, dtype=torch.float64).expand(48, 48)[:16].clone()
    u = torch.cat([u, u.flip(1), u * 0.5])
    with torch.no_grad():
        y = st(lb, fw, u)
        for m, model in enumerate(models):
            ref = model(lb[m * 16:(m + 1) * 16], fw[m * 16:(m + 1) * 16], u[m * 16:(m + 1) * 16])
            torch.testing.assert_close(y[m * 16:(m + 1) * 16], ref, rtol=1e-10, atol=1e-10)


def test_stacked_training_equals_separate_training(data, tmp_path):
    """train_stacked gives each member what train() gives it alone, and resumes like train()."""
    from vexcite.training import train_stacked

    tr = WindowDataset(data, "A", stride=25)
    va = WindowDataset(data, "B", stride=50)
    s = ModelSettings("mlp", hidden=32, layers=3, output="residual")
    ts = [TrainSettings(batch_size=8, lr=1e-2, epochs=5, patience=10, seed=3, device="cpu"),
          TrainSettings(batch_size=8, lr=1e-2, epochs=5, patience=0, seed=5, device="cpu"),
          TrainSettings(batch_size=8, lr=1e-2, epochs=3, patience=10, seed=7, device="cpu")]
    alone = [train(s, tr, va, t, progress=False) for t in ts]
    together = train_stacked(s, [(tr, va, t) for t in ts], progress=False)
    for a, b in zip(alone, together):
        assert b.best_epoch == a.best_epoch and len(b.log) == len(a.log)
        np.testing.assert_allclose([r["val_loss"] for r in b.log], [r["val_loss"] for r in a.log], rtol=1e-4)
        torch.testing.assert_close(_weights(b.model), _weights(a.model), rtol=1e-4, atol=1e-5)
        assert b.model.normalization == a.model.normalization
    assert len(alone[2].log) == 3 and len(alone[0].log) == 5
    ck = tmp_path / "group.ckpt"
    part = train_stacked(s, [(tr, va, t) for t in ts], checkpoint=ck, progress=False, stop_after=2)
    for p, a in zip(part, together):
        assert [r["val_loss"] for r in p.log] == [r["val_loss"] for r in a.log][:2]
    rest = train_stacked(s, [(tr, va, t) for t in ts], checkpoint=ck, progress=False)
    for a, b in zip(together, rest):
        assert torch.equal(_weights(a.model), _weights(b.model))
    with pytest.raises(ValueError, match="share lr"):
        train_stacked(s, [(tr, va, ts[0]), (tr, va, TrainSettings(**{**ts[1].to_dict(), "lr": 1e-3}))],
                      progress=False)
    with pytest.raises(ValueError, match="equal length"):
        train_stacked(s, [(tr, va, ts[0]), (WindowDataset(data, "A", stride=30), va, ts[1])], progress=False)
    with pytest.raises(ValueError, match="share fused_adam"):
        train_stacked(s, [(tr, va, ts[0]), (tr, va, TrainSettings(**{**ts[1].to_dict(), "fused_adam": False}))],
                      progress=False)


def test_a_member_that_stops_leaves_the_stack_without_changing_the_others(data, tmp_path):
    """Stopped members leave the training stack; the others' training is bitwise what it is when
    every member stays to the end, also across a resume from a checkpoint of the smaller stack."""
    from vexcite.training import train_stacked

    tr = WindowDataset(data, "A", stride=25)
    va = WindowDataset(data, "B", stride=50)
    s = ModelSettings("mlp", hidden=32, layers=3)
    ts = lambda seed, epochs: TrainSettings(batch_size=8, lr=1e-2, epochs=epochs, patience=10, seed=seed,  # noqa: E731
                                            device="cpu")
    long = train_stacked(s, [(tr, va, ts(1, 4)), (tr, va, ts(2, 4)), (tr, va, ts(3, 4))], progress=False)
    ck = tmp_path / "group.ckpt"
    short = [(tr, va, ts(1, 1)), (tr, va, ts(2, 4)), (tr, va, ts(3, 2))]  # members 1 and 3 leave early
    train_stacked(s, short, checkpoint=ck, progress=False, stop_after=3)
    resumed = train_stacked(s, short, checkpoint=ck, progress=False)
    assert [len(r.log) for r in resumed] == [1, 4, 2]
    assert torch.equal(_weights(resumed[1].model), _weights(long[1].model))
    assert [r["val_loss"] for r in resumed[1].log] == [r["val_loss"] for r in long[1].log]
    assert [r["val_loss"] for r in resumed[2].log] == [r["val_loss"] for r in long[2].log][:2]


def test_fused_adam_is_the_same_algorithm(data):
    """Adam's fused kernel and its per-tensor loop train the same model up to float rounding."""
    tr = WindowDataset(data, "A", stride=25)
    va = WindowDataset(data, "B", stride=50)
    s = ModelSettings("mlp", hidden=32, layers=3)
    ts = TrainSettings(batch_size=8, lr=1e-2, epochs=1, seed=3, device="cpu")
    fused, loop = (train(s, tr, va, dataclasses.replace(ts, fused_adam=f), progress=False) for f in (True, False))
    assert not torch.equal(_weights(fused.model), _weights(loop.model))  # rounded differently ...
    torch.testing.assert_close(_weights(fused.model), _weights(loop.model), rtol=1e-3, atol=1e-5)  # ... same steps
    with pytest.raises(ValueError, match="fused_adam must be True or False"):
        TrainSettings(fused_adam=1)


def test_causal_mlp_has_exactly_zero_acausal_sensitivity(batch, data):
    """T_hat_k of a causal MLP does not move with u_j, j > k: alone, stacked, and after training."""
    from vexcite.diagnostics import causal_sensitivity
    from vexcite.models import stack_models
    from vexcite.training import train_stacked

    ds, b = batch
    s = ModelSettings("mlp", hidden=40, layers=3, causal=True)
    torch.manual_seed(0)
    m = build_model(s, ds.normalization)
    u = torch.rand(16, 48)
    cs = causal_sensitivity(m, b["lookback"], b["future_weather"], u)
    J = cs["jacobian"]
    assert np.all(J[:, np.triu_indices(48, 1)[0], np.triu_indices(48, 1)[1]] == 0.0)
    assert np.abs(np.diagonal(J, axis1=1, axis2=2)).sum() > 0  # the causal part is alive
    plain = causal_sensitivity(build_model(ModelSettings("mlp", hidden=40, layers=3), ds.normalization),
                               b["lookback"], b["future_weather"], u)
    assert plain["acausal_mean"] > 0
    # the written-out MPC gradient of the stacked (frozen) model has the same structure
    st = stack_models([m])
    ctx = st.encode(b["lookback"], b["future_weather"])
    T, vjp = st.predict_vjp(ctx, u)
    torch.testing.assert_close(T, m.predict(m.encode(b["lookback"], b["future_weather"]), u))
    g = torch.zeros(16, 48)
    g[:, 5] = 1.0  # d T_hat_5 / du: zero beyond j = 5
    assert torch.all(vjp(g)[:, 6:] == 0) and torch.any(vjp(g)[:, :6] != 0)
    # training keeps the zeros (masks applied in the trainable stack)
    tr = WindowDataset(data, "A", stride=25)
    va = WindowDataset(data, "B", stride=50)
    r = train_stacked(s, [(tr, va, TrainSettings(batch_size=8, lr=1e-2, epochs=2, seed=1, device="cpu"))],
                      progress=False)[0]
    J2 = causal_sensitivity(r.model, b["lookback"], b["future_weather"], u)["jacobian"]
    assert np.all(J2[:, np.triu_indices(48, 1)[0], np.triu_indices(48, 1)[1]] == 0.0)
    assert r.log[-1]["train_loss"] < r.log[0]["train_loss"] * 1.5
