"""Source-data generation, storage and windowing (paper §2.3.2; the book's Methods page, *Source data*)."""

import numpy as np
import pandas as pd
import pytest

from conftest import source_winters

from vexcite.datasets import (DatasetError, DatasetSettings, generate_source_data, load_dataset, normalization_stats,
                              save_dataset)
from vexcite.windows import StackedInputs, StackedWindows, WindowDataset

SET = DatasetSettings(start="2025-01-01", end="2025-01-11", warmup_days=3)


@pytest.fixture(scope="module")
def small():
    pop, wA, wB = source_winters(6, seed=3)
    return pop, wA, wB, generate_source_data(pop, wA, wB, settings=SET)


def test_tidy_tables_per_scheme(small):
    pop, _, _, data = small
    assert set(data) == {"standard", "prbs", "ramp", "random_walk"}
    for scheme, df in data.items():
        assert len(df) == 6 * 2 * 10 * 96
        assert set(df.winter) == {"A", "B"}
        assert df.time.min() == pd.Timestamp("2025-01-01") and df.time.max() == pd.Timestamp("2025-01-10 23:45")
        assert df.u.between(0, 1).all() and df["T"].notna().all()
        props = df.groupby("id", observed=True)[["U_wall", "c_wall", "f_win", "A_ground"]].first()
        np.testing.assert_allclose(props.loc[pop.id, "U_wall"], pop.U_wall)
    # winters differ in weather, standard operation keeps the schedule in both winters
    st = data["standard"]
    a, b = st[st.winter == "A"], st[st.winter == "B"]
    assert not np.allclose(a.T_out.to_numpy(), b.T_out.to_numpy())
    np.testing.assert_array_equal(a.day_setpoint.to_numpy(), b.day_setpoint.to_numpy())
    # PRBS logged as 15-min means of a 90 s binary signal: intermediate values occur
    u = data["prbs"].u.to_numpy()
    assert np.any((u > 0.05) & (u < 0.95)) and (np.isclose(u, 0) | np.isclose(u, 1)).mean() > 0.5


def test_generation_is_deterministic(small):
    pop, wA, wB, data = small
    again = generate_source_data(pop, wA, wB, schemes=["prbs", "random_walk"], settings=SET)
    for s in again:
        pd.testing.assert_frame_equal(again[s], data[s])
    other = generate_source_data(pop, wA, wB, schemes=["ramp"],
                                 settings=DatasetSettings(**{**SET.to_dict(), "seed": 9}))
    assert not np.allclose(other["ramp"].u, data["ramp"].u)


def test_windows_line_up_with_the_series(small):
    df = small[3]["ramp"]
    ds = WindowDataset(df, "A", lookback=96, horizon=48, stride=1)
    d = df[df.winter == "A"].sort_values(["id", "time"])
    series = {i: g for i, g in d.groupby("id", observed=True)}
    rng = np.random.default_rng(0)
    for i in rng.integers(0, len(ds), 25):
        s, o = ds.window_origin(i)
        g = series[ds.ids[s]]
        w = ds[int(i)]
        np.testing.assert_allclose(w["lookback"].numpy(),
                                   g[["T", "T_out", "Q_dir", "Q_dif", "u"]].to_numpy()[o:o + 96], rtol=1e-6)
        np.testing.assert_allclose(w["future_weather"].numpy(),
                                   g[["T_out", "Q_dir", "Q_dif"]].to_numpy()[o + 96:o + 144], rtol=1e-6)
        np.testing.assert_allclose(w["future_u"].numpy(), g.u.to_numpy()[o + 96:o + 144], rtol=1e-6)
        np.testing.assert_allclose(w["target"].numpy(), g["T"].to_numpy()[o + 96:o + 144], rtol=1e-6)
    assert len(ds) == 6 * (960 - 144 + 1)
    ds4 = WindowDataset(df, "B", stride=4)
    assert len(ds4) == 6 * ((960 - 144) // 4 + 1)
    assert ds4.window_origin(1) == (0, 4)


def test_stacked_inputs_are_bitwise_the_networks_own_normalisation(small):
    """StackedInputs gathers normalised windows straight into the first layer's layout: the same
    bits as normalising a gathered batch inside the stacked network, for members of different
    datasets, strides and window selections."""
    import torch

    from vexcite.models import ModelSettings, build_model
    from vexcite.models.mlp import StackedMLP

    data = small[3]
    sets = [WindowDataset(data["ramp"], "A", stride=3), WindowDataset(data["prbs"], "A", stride=5, n_windows=200),
            WindowDataset(data["ramp"], "A", stride=3)]
    nets = []
    for i, d in enumerate(sets):
        torch.manual_seed(i)
        nets.append(build_model(ModelSettings("mlp", hidden=16, layers=2, output="residual"), d.normalization))
    net = StackedMLP(nets, trainable=True)
    rng = np.random.default_rng(0)
    idx = [rng.choice(min(len(d) for d in sets), 7, replace=False).tolist() for _ in sets]
    raw = StackedWindows(sets)(idx)
    got = StackedInputs(sets, net.mean, net.std)(idx)
    want = net.normalised_inputs(raw["lookback"], raw["future_weather"]).reshape(len(sets) * 7, -1)
    assert torch.equal(got["inputs"], want)
    assert torch.equal(got["future_u"], raw["future_u"]) and torch.equal(got["target"], raw["target"])
    assert torch.equal(got["T_last"], raw["lookback"][:, -1, 0])
    with torch.no_grad():
        assert torch.equal(net.context_from_inputs(got["inputs"]), net.context_normalised(raw["lookback"],
                                                                                           raw["future_weather"]))
    with pytest.raises(ValueError, match=r"mean and std must be \(3, 5\)"):
        StackedInputs(sets, net.mean[:2], net.std[:2])


def test_loader_batches_shuffle_across_buildings(small):
    ds = WindowDataset(small[3]["prbs"], "A", stride=2)
    b1 = next(iter(ds.loader(64, seed=1)))
    b2 = next(iter(ds.loader(64, seed=1)))
    assert b1["lookback"].shape == (64, 96, 5) and b1["future_weather"].shape == (64, 48, 3)
    assert (b1["building"] == b2["building"]).all()
    assert len(set(b1["building"].tolist())) > 3
    total = sum(len(b["target"]) for b in ds.loader(500, shuffle=False))
    assert total == len(ds)


def test_normalization_from_training_split_only(small):
    df = small[3]["random_walk"]
    st = normalization_stats(df)
    a = df[df.winter == "A"]
    assert st["T"][0] == pytest.approx(a["T"].mean()) and st["u"][1] == pytest.approx(a.u.std(ddof=0))
    assert st["T_out"][0] != pytest.approx(df[df.winter == "B"].T_out.mean())


def test_save_load_round_trip_and_interrupted_files(small, tmp_path, monkeypatch):
    df = small[3]["ramp"]
    p = save_dataset(df, tmp_path / "ramp.parquet")
    back = load_dataset(p, scheme="ramp", settings=SET)
    pd.testing.assert_frame_equal(back.drop(columns=[]), df, check_categorical=False)
    assert back.attrs["normalization"]["T"][0] == pytest.approx(normalization_stats(df)["T"][0])
    with pytest.raises(DatasetError, match="scheme"):
        load_dataset(p, scheme="prbs")
    with pytest.raises(DatasetError, match="settings"):
        load_dataset(p, settings=DatasetSettings())
    # a file cut short (as an interrupted copy would leave it) is never read as complete
    raw = p.read_bytes()
    (tmp_path / "cut.parquet").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DatasetError, match="not a complete dataset"):
        load_dataset(tmp_path / "cut.parquet")
    # an interrupted save (the writer dies half-way) leaves nothing under the final name
    import pyarrow.parquet as pq

    real = pq.write_table

    def dies_half_way(table, where, **kw):
        real(table.slice(0, 10), where, **kw)
        raise KeyboardInterrupt

    monkeypatch.setattr(pq, "write_table", dies_half_way)
    with pytest.raises(KeyboardInterrupt):
        save_dataset(df, tmp_path / "never.parquet")
    assert not (tmp_path / "never.parquet").exists() and not list(tmp_path.glob(".*tmp"))


def test_bad_inputs(small):
    pop, wA, wB, data = small
    with pytest.raises(ValueError, match="scheme"):
        generate_source_data(pop, wA, wB, schemes=["chaos"], settings=SET)
    with pytest.raises(ValueError, match="stride"):
        WindowDataset(data["ramp"], "A", stride=0)
    with pytest.raises(ValueError, match="required columns"):
        generate_source_data(pop.drop(columns=["c_wall"]), wA, wB, settings=SET)
    with pytest.raises(ValueError, match="split"):
        WindowDataset(data["ramp"], "C")
