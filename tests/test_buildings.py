import numpy as np
import pandas as pd
import pytest

from vexcite.buildings import (SOURCE_GRID, TARGET_GRID, Building, buildings_from_frame, grid_frame,
                               source_population, target_population)


def test_grid_sizes():
    assert len(grid_frame(SOURCE_GRID)) == 450
    assert len(grid_frame(TARGET_GRID)) == 144


def test_populations_are_seeded_samples_without_replacement():
    s = source_population()
    t = target_population()
    assert len(s) == 64 and len(t) == 32
    assert s["id"].is_unique and t["id"].is_unique
    assert s["grid_index"].is_unique
    pd.testing.assert_frame_equal(s, source_population(64, seed=0))
    assert not source_population(64, seed=5)["grid_index"].equals(s["grid_index"])
    for col, vals in SOURCE_GRID.items():
        assert set(s[col]) <= set(vals)
    for col, vals in TARGET_GRID.items():
        assert set(t[col]) <= set(vals)
    # sources and targets never share a city or U-value
    assert not set(s.city) & set(t.city)
    assert not set(s.U_wall) & set(t.U_wall)


def test_round_trip_frame_to_buildings():
    t = target_population()
    bs = buildings_from_frame(t)
    assert [b.id for b in bs] == list(t.id)
    assert np.allclose([b.P_nom for b in bs], t.P_nom)


@pytest.mark.parametrize("name,ref", [("A", 8416.0), ("C", 8152.0)])
def test_nominal_power_matches_reference(name, ref, bldg_A, bldg_C):
    b = bldg_A if name == "A" else bldg_C
    assert b.P_nom == pytest.approx(ref, rel=0.005)


def test_geometry_of_building_A(bldg_A):
    b = bldg_A
    assert b.V_air == pytest.approx(0.76 * 100 * 6.08)
    assert b.A_win == pytest.approx(0.16 * 4 * 10 * 6.08)
    assert b.A_wall + b.A_win == pytest.approx(4 * 10 * 6.08)
    assert b.A_roof == pytest.approx(163.612)
    assert b.U_window == pytest.approx(1.25)
    rc = b.rc_parameters()
    # element resistances add up to (1/U - Rsi - Rse) / A
    assert rc["R_ext"].sum() == pytest.approx((1 / 0.25 - 0.1333 - 0.04) / b.A_wall)
    assert rc["C_ext"].sum() == pytest.approx(150e3 * b.A_wall)
    assert rc["C_roof"].sum() == pytest.approx(81240 * b.A_roof, rel=1e-9)


@pytest.mark.parametrize("kw,match", [
    ({"U_wall": 0.0}, "U_wall"), ({"U_wall": -0.3}, "U_wall"), ({"U_wall": float("nan")}, "U_wall"),
    ({"c_wall": -1}, "c_wall"), ({"A_ground": 0}, "A_ground"),
    ({"f_win": 0.0}, "f_win"), ({"f_win": 1.0}, "f_win"), ({"f_win": 1.5}, "f_win"),
    ({"city": "Atlantis"}, "city"), ({"U_wall": 20.0}, "U_wall"),
])
def test_bad_building_parameters_raise_naming_the_parameter(kw, match):
    base = dict(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich")
    base.update(kw)
    with pytest.raises(ValueError, match=match):
        Building(**base)


def test_population_errors():
    with pytest.raises(ValueError, match="n must be"):
        source_population(451)
    with pytest.raises(ValueError, match="missing the required columns"):
        buildings_from_frame(pd.DataFrame({"U_wall": [0.1]}))
