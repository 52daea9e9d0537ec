"""Property-based tests of the public API (hypothesis): random valid inputs give finite results
with the invariants that hold; random invalid inputs give the documented error types, naming the
parameter.

Examples are derandomised (the same on every run) and few per property, so the suite runs in
about a minute; raise ``max_examples`` locally to search harder.
"""

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import energy_balance

from vexcite import weather as W
from vexcite.buildings import Building
from vexcite.checks import finite_array, integer, real_number
from vexcite.sim import Simulator, simulate

FEW = settings(max_examples=12, deadline=None, derandomize=True,
               suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
MANY = settings(max_examples=60, deadline=None, derandomize=True)

#: beyond the paper's grid, but inside every field's documented range
buildings = st.builds(
    Building,
    U_wall=st.floats(0.05, 3.0), c_wall=st.floats(5.0, 600.0), f_win=st.floats(0.02, 0.9),
    A_ground=st.floats(10.0, 800.0), city=st.sampled_from(W.CITIES), n_floors=st.integers(1, 5),
    floor_height=st.floats(2.2, 5.0), air_change_rate=st.floats(0.0, 3.0), g_win=st.floats(0.0, 1.0),
    U_floor=st.floats(0.1, 3.0), c_roof=st.floats(1e3, 3e5), c_floor=st.floats(1e4, 1e6),
    T_ground=st.floats(-5.0, 20.0), U_int=st.floats(0.2, 3.0),
    design_temperature=st.one_of(st.none(), st.floats(-30.0, 10.0)),
)


def _weather(b: Building) -> pd.DataFrame:
    return W.synthetic_weather(b.city, 0, 0)  # cached by the generator


# ---- buildings -----------------------------------------------------------------------------------

@MANY
@given(buildings)
def test_valid_buildings_have_positive_finite_physics(b):
    assert b.P_nom > 0 and math.isfinite(b.P_nom)
    for v in b.rc_parameters().values():
        a = np.atleast_1d(np.asarray(v, float))
        assert np.all(np.isfinite(a)) and np.all(a > 0)


#: values outside each field's documented range (besides NaN, inf and values of the wrong type)
_OUT_OF_RANGE = {
    "U_wall": [-1.0, 0.0, 6.0], "c_wall": [-1.0, 0.0], "f_win": [0.0, 1.0, 1.5], "A_ground": [-1.0, 0.0],
    "U_win": [-1.0, 0.0, 5.5], "floor_height": [-1.0, 0.0], "air_change_rate": [-0.1], "g_win": [-0.1, 1.1],
    "design_temperature": [22.0, 40.0, -80.0], "c_roof": [-1.0, 0.0], "U_floor": [0.0, 6.0],
    "c_floor": [-1.0, 0.0], "T_ground": [-80.0, 80.0], "U_int": [0.0, 4.0], "n_floors": [0, -2, 2.5],
}
_WRONG = [float("nan"), float("inf"), "0.5", True, [1.0], None]


@MANY
@given(st.sampled_from(sorted(_OUT_OF_RANGE)).flatmap(
    lambda f: st.tuples(st.just(f), st.sampled_from(_OUT_OF_RANGE[f] + _WRONG))))
def test_invalid_building_fields_raise_and_name_the_field(field_value):
    field, value = field_value
    if value is None and field in ("U_win", "design_temperature"):
        return  # None means "derived" for these two
    args = dict(U_wall=0.4, c_wall=150.0, f_win=0.2, A_ground=90.0, city="Berlin")
    with pytest.raises((TypeError, ValueError)) as e:
        Building(**{**args, field: value})
    assert field in str(e.value)


# ---- simulator -----------------------------------------------------------------------------------

@FEW
@given(st.lists(buildings, min_size=1, max_size=3), st.integers(0, 2**32 - 1))
def test_energy_balance_holds_for_any_building(bs, seed):
    """Heat in = stored + lost through the boundaries, for buildings anywhere in their ranges."""
    frames = [_weather(b) for b in bs]
    sim = Simulator(bs, frames, "2025-01-10", "2025-01-12")
    u = np.random.default_rng(seed).uniform(0, 1, (len(bs), sim.n_steps))
    heat_in, stored, lost = energy_balance(sim, u)
    np.testing.assert_allclose(heat_in, stored + lost, rtol=1e-6, atol=1e-3 * np.abs(heat_in).max())
    assert np.all(np.isfinite(sim.x))


@FEW
@given(st.lists(buildings, min_size=2, max_size=4), st.integers(0, 2**32 - 1))
def test_batched_equals_alone_and_more_heat_is_warmer(bs, seed):
    """Buildings simulated together give each one's result alone; more heating never cools."""
    rng = np.random.default_rng(seed)
    frames = [_weather(b) for b in bs]
    K = 96
    u = rng.uniform(0, 1, (len(bs), K))
    together = simulate(bs, frames, u, "2025-01-05", "2025-01-06")
    assert np.all(np.isfinite(together.T))
    i = int(rng.integers(len(bs)))
    alone = simulate([bs[i]], [frames[i]], u[i:i + 1], "2025-01-05", "2025-01-06")
    np.testing.assert_allclose(together.T[i], alone.T[0], rtol=0, atol=1e-9)
    more = simulate(bs, frames, np.minimum(u + rng.uniform(0, 0.5, u.shape), 1.0), "2025-01-05", "2025-01-06")
    assert np.all(more.T >= together.T - 1e-9)
    assert np.all((together.u >= 0) & (together.u <= 1))


@MANY
@given(st.datetimes(min_value=pd.Timestamp("2000-01-01").to_pydatetime(),
                    max_value=pd.Timestamp("2100-01-01").to_pydatetime()), st.integers(1, 20000))
def test_periods_on_the_grid_pass_and_off_the_grid_are_refused(t, steps):
    start = pd.Timestamp(t)
    end = start.floor("15min") + pd.Timedelta(minutes=15 * steps)
    if start == start.floor("15min"):
        assert W.check_period(start, end) == (start, end)
    else:
        with pytest.raises(ValueError, match="start must lie on the 15-min grid"):
            W.check_period(start, end)
    with pytest.raises(ValueError, match="end must be after start"):
        W.check_period(end, start.floor("15min"))


# ---- the shared checks ---------------------------------------------------------------------------

_ANY = st.one_of(st.none(), st.booleans(), st.text(max_size=5), st.floats(allow_nan=True, allow_infinity=True),
                 st.integers(-10**6, 10**6), st.lists(st.floats(), max_size=3), st.dictionaries(st.text(), st.integers()))


@MANY
@given(_ANY, st.floats(-5, 5), st.floats(0, 10))
def test_real_number_accepts_exactly_finite_reals_within_bounds(value, lo, width):
    hi = lo + width
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
          and lo <= value <= hi)
    if ok:
        assert real_number("x", value, lo=lo, hi=hi) == float(value)
    else:
        with pytest.raises((TypeError, ValueError), match="^x must be"):
            real_number("x", value, lo=lo, hi=hi)


@MANY
@given(_ANY)
def test_integer_refuses_what_is_not_an_integer(value):
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
          and float(value) == int(value))
    if ok:
        assert integer("n", value) == int(value)
    else:
        with pytest.raises(TypeError, match="^n must be an integer"):
            integer("n", value)


@MANY
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=1, max_size=30))
def test_finite_array_names_the_first_bad_element(values):
    a = np.array(values, float)
    if np.all(np.isfinite(a)):
        np.testing.assert_array_equal(finite_array("a", a), a)
    else:
        i = int(np.argmax(~np.isfinite(a)))
        with pytest.raises(ValueError, match=rf"^a must be finite.*at index \({i},\)"):
            finite_array("a", a)


# ---- weather files -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def epw_text(tmp_path_factory):
    p = W.write_epw(W.synthetic_hourly("Zurich", 2, 0), tmp_path_factory.mktemp("p") / "z.epw", city="Zurich")
    return p.read_text().splitlines()


@FEW
@given(st.integers(0, 8759), st.integers(1, 12), st.sampled_from([(6, "99.9"), (13, "9999"), (15, "9999")]))
def test_epw_gaps_are_filled_up_to_six_hours_and_refused_beyond(epw_text, tmp_path_factory, start, length, code):
    field, missing = code
    rows = list(epw_text)
    for h in range(start, start + length):
        f = rows[8 + h % 8760].split(",")
        f[field] = missing
        rows[8 + h % 8760] = ",".join(f)
    path = tmp_path_factory.mktemp("gap") / "g.epw"
    path.write_text("\n".join(rows) + "\n")
    if length <= W.MAX_FILLED_GAP_H:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            frame = W.read_epw(path)
        assert any(issubclass(c.category, W.WeatherFileWarning) for c in caught)
        assert sum(frame.attrs["filled_hours"].values()) == length
        W.check_weather_frame(frame)  # finite, in range
    else:
        with pytest.raises(W.WeatherFileError, match=f"field {field + 1} .* for {length} consecutive hours"):
            W.read_epw(path)


# ---- MPC -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def affine_step():
    from vexcite.buildings import buildings_from_frame, target_population
    from vexcite.mpc.plant import PlantModel

    targets = buildings_from_frame(target_population(3, seed=1))
    w = {c: W.synthetic_weather(c, 2, 0) for c in sorted({b.city for b in targets})}
    sim = Simulator(targets, w, "2025-01-01", "2025-01-03")
    sim.run(np.full(60, 0.3), 60)
    return PlantModel(sim).affine(sim.x, sim.w[:, sim.k:sim.k + 48])


@FEW
@given(st.lists(st.floats(0, 1), min_size=3, max_size=3), st.floats(16.0, 22.0), st.floats(0.0, 5.0),
       st.sets(st.integers(0, 2), max_size=2))
def test_qp_plan_is_feasible_no_worse_than_simple_plans_and_nan_rows_fall_back(affine_step, u_prev, lo, width,
                                                                               nan_rows):
    from vexcite.mpc import QPMPC, cost_numpy

    G, c = affine_step
    G = G.copy()
    for r in nan_rows:
        G[r, 0, 0] = np.nan
    up = np.array(u_prev)
    T_low, T_up = np.full(48, lo), np.full(48, lo + width)
    plan, info = QPMPC(3).solve(G, c, T_low, T_up, up)
    assert np.all(np.isfinite(plan)) and np.all((plan >= 0) & (plan <= 1))
    assert sorted(np.flatnonzero(info["fallback"])) == sorted(nan_rows) or info["fallback"].all()
    ok = ~info["fallback"]
    if ok.any():
        Gs = np.nan_to_num(G)
        cost = lambda p: cost_numpy(np.einsum("nij,nj->ni", Gs, p) + c, p, up, T_low, T_up)  # noqa: E731
        for other in (np.zeros_like(plan), np.ones_like(plan), np.repeat(up[:, None], 48, axis=1)):
            assert np.all(cost(plan)[ok] <= cost(other)[ok] * (1 + 1e-3) + 1e-3)


@FEW
@given(st.lists(st.floats(0, 1), min_size=2, max_size=2), st.floats(17.0, 22.0), st.floats(0.5, 4.0),
       st.integers(0, 2**16))
def test_gradient_mpc_keeps_a_finite_plan_no_worse_than_where_it_started(u_prev, lo, width, seed):
    import torch

    from vexcite.models import ModelSettings, build_model
    from vexcite.mpc import GradientMPC, GradientSettings

    norm = {"T": (20.0, 2.0), "T_out": (0.0, 5.0), "Q_dir": (50.0, 80.0), "Q_dif": (30.0, 40.0), "u": (0.3, 0.3)}
    torch.manual_seed(seed)
    mpc = GradientMPC(build_model(ModelSettings("mlp", hidden=8, layers=1), norm),
                      settings=GradientSettings(iterations=6))
    rng = np.random.default_rng(seed)
    lb = np.concatenate([20 + rng.normal(size=(2, 96, 1)), rng.normal(size=(2, 96, 1)), np.zeros((2, 96, 2)),
                         rng.uniform(0, 1, (2, 96, 1))], axis=2)
    plan, info = mpc.plan(lb, np.zeros((2, 48, 3)), np.full(48, lo), np.full(48, lo + width), np.array(u_prev),
                          record=True)
    assert np.all(np.isfinite(plan)) and np.all((plan >= 0) & (plan <= 1))
    curve = info["curve"]
    assert np.all(np.diff(curve, axis=0) <= 0) and np.all(info["cost"] <= curve[0])


# ---- datasets ------------------------------------------------------------------------------------

@FEW
@given(st.lists(st.integers(144, 400), min_size=1, max_size=4), st.integers(1, 50))
def test_windows_stay_inside_their_series(lengths, stride):
    from vexcite.datasets import DatasetError
    from vexcite.windows import WindowDataset

    frames = []
    for k, n in enumerate(lengths):
        frames.append(pd.DataFrame({"id": f"S{k}", "winter": "A", "time": pd.date_range("2025-01-01", periods=n,
                                                                                         freq="15min"),
                                    "T": 20.0 + k, "u": 0.5, "T_out": np.arange(n, dtype=float), "Q_dir": 0.0,
                                    "Q_dif": 0.0}))
    df = pd.concat(frames, ignore_index=True)
    if len(set(lengths)) > 1:
        with pytest.raises(DatasetError, match="unequal length"):
            WindowDataset(df, "A", stride=stride)
        return
    ds = WindowDataset(df, "A", stride=stride)
    n = lengths[0]
    assert len(ds) == len(lengths) * ((n - 144) // stride + 1)
    b = ds.__getitems__(list(range(len(ds))))
    s = b["building"].numpy()
    # every window holds one series (its T column is the series' constant) and consecutive rows
    assert np.all(b["lookback"][:, :, 0].numpy() == 20.0 + s[:, None])
    t = np.concatenate([b["lookback"][:, :, 1].numpy(), b["future_weather"][:, :, 0].numpy()], axis=1)
    assert np.all(np.diff(t, axis=1) == 1.0)
