"""Building FMUs: the exported built-in model run through FMUBuilding, parity, state, bad input."""

import zipfile

import numpy as np
import pytest

from vexcite.buildings import Building
from vexcite.control import PILaw
from vexcite.excitation import ramp
from vexcite.sim import Simulator
from vexcite.sim.fmu import (BUILDA, VEXCITE, FMUBuilding, FMUError, builda_parameters, export_fmu,
                             fmu_variables)
from vexcite.weather import synthetic_weather

A = Building(0.25, 150, 0.16, 100, "Munich", id="A")
C = Building(0.55, 280, 0.19, 70, "Amsterdam", id="C")
WEEK = ("2025-01-01", "2025-01-08")


@pytest.fixture(scope="module")
def weather():
    return {"Munich": synthetic_weather("Munich", 2, 0), "Amsterdam": synthetic_weather("Amsterdam", 2, 0)}


@pytest.fixture(scope="module")
def fmu_A(weather, tmp_path_factory):
    return export_fmu(A, weather["Munich"], tmp_path_factory.mktemp("fmu") / "A.fmu")  # validated by fmpy


def test_exported_fmu_describes_itself(fmu_A):
    v = fmu_variables(fmu_A).set_index("name")
    assert v.loc["u", "causality"] == "input"
    assert {"T_air", "T_wall1", "T_int3", "T_out", "Q_dir"} <= set(v.index[v.causality == "output"])
    assert float(v.loc["U_wall", "start"]) == 0.25 and v.loc["city", "start"] == "Munich"
    from fmpy import read_model_description

    md = read_model_description(str(fmu_A))
    assert md.fmiVersion == "2.0" and md.coSimulation.canGetAndSetFMUstate


def test_parity_with_the_simulator_under_pi_and_ramp(fmu_A, weather):
    """A week of PI control (90 s) and a week of ramp excitation (15-min holds) agree to 1e-6 K."""
    with FMUBuilding(fmu_A, [A], None, *WEEK) as f:
        a = f.run(PILaw(20.0))
        x_fmu = a.x_end
    sim = Simulator([A], weather["Munich"], *WEEK)
    b = sim.run(PILaw(20.0))
    assert np.abs(a.T - b.T).max() < 1e-6
    assert np.abs(a.u - b.u).max() < 1e-6 and 0.1 < b.u.mean() < 0.9  # the controller really acts
    assert np.abs(x_fmu - sim.x).max() < 1e-6  # the mass temperatures too
    np.testing.assert_allclose(a.T_out, b.T_out, atol=1e-9)
    np.testing.assert_allclose(a.Q_dir, b.Q_dir, atol=1e-9)
    u = ramp(len(sim.index), np.random.default_rng(3))
    with FMUBuilding(fmu_A, [A], None, *WEEK) as f:
        c = f.run(u)
    d = Simulator([A], weather["Munich"], *WEEK).run(u)
    assert np.abs(c.T - d.T).max() < 1e-6 and np.ptp(d.T) > 5


def test_parameters_and_weather_set_from_buildings(fmu_A, weather):
    """One exported FMU, two instances with other buildings' parameters and weather files."""
    start = "2024-12-20"  # across the year end: the weather year repeats
    with FMUBuilding(fmu_A, [C, A.replace(U_wall=0.4, id="A2")], weather, start, "2025-01-03") as f:
        a = f.run(0.35)
    b = Simulator([C, A.replace(U_wall=0.4, id="A2")], weather, start, "2025-01-03").run(0.35)
    assert a.ids == ["C", "A2"]
    assert np.abs(a.T - b.T).max() < 1e-6
    assert np.abs(a.T[0] - a.T[1]).max() > 0.5  # the instances really are different buildings


def test_state_save_and_restore(fmu_A):
    with FMUBuilding(fmu_A, [A], None, *WEEK) as f:
        f.run(0.5, 96)
        s = f.get_state()
        first = f.run(0.2, 48).T
        f.set_state(s)
        assert f.k == 96
        again = f.run(0.2, 48).T
    np.testing.assert_array_equal(first, again)


def test_bad_input(fmu_A, tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        FMUBuilding(tmp_path / "none.fmu", [A])
    junk = tmp_path / "junk.fmu"
    junk.write_text("not a zip")
    with pytest.raises(FMUError, match="not an FMU"):
        FMUBuilding(junk, [A])
    # an FMI 2.0 model-exchange-only FMU and an FMI 3.0 FMU
    for version, kind in (("2.0", "ModelExchange"), ("3.0", "CoSimulation")):
        me = tmp_path / f"me{version}.fmu"
        with zipfile.ZipFile(me, "w") as z:
            z.writestr("modelDescription.xml", (
                f'<?xml version="1.0"?><fmiModelDescription fmiVersion="{version}" modelName="m" '
                f'guid="{{0}}" instantiationToken="{{0}}"><{kind} modelIdentifier="m"/><ModelVariables>'
                '<ScalarVariable name="x" valueReference="0"><Real/></ScalarVariable></ModelVariables>'
                '<ModelStructure/></fmiModelDescription>'))
        with pytest.raises(FMUError, match="FMI 2.0 co-simulation"):
            FMUBuilding(me, [A])
    # the BuilDa mapping on an FMU that lacks its variables: the error lists what the FMU has
    with pytest.raises(FMUError, match=r"lacks the variables \['ctrSignalHeating'.*it has: .*T_air"):
        FMUBuilding(fmu_A, [A], mapping=BUILDA)
    with pytest.raises(FMUError, match="lacks the variables"):
        FMUBuilding(fmu_A, [A], parameters={"no_such_parameter": 1.0})
    with FMUBuilding(fmu_A, [A], None, *WEEK) as f:
        with pytest.raises(ValueError, match="u must be finite and lie in"):
            f.step(1.5)
        f.run(0.0)
        with pytest.raises(ValueError, match="period ends"):
            f.step(0.0)
    with pytest.raises(ValueError, match="path must end in .fmu"):
        export_fmu(A, synthetic_weather("Munich", 0, 0), tmp_path / "x.zip")


def test_builda_preset_follows_the_building_formulas():
    p = builda_parameters(A)
    rc = A.rc_parameters()
    assert p["heatingPower"] == pytest.approx(8415.6, abs=0.5)  # Methods page, *The building model*
    assert sum(p[f"thermalZone.AExt[{j}]"] for j in range(1, 5)) == pytest.approx(A.A_wall)
    assert sum(p[f"eqAirTemp.wfWall[{j}]"] for j in range(1, 5)) == pytest.approx(1.0)
    assert sum(p[f"eqAirTemp.wfWin[{j}]"] for j in range(1, 5)) == pytest.approx(1.0)
    assert p["thermalZone.RExtRem"] == rc["R_ext"][3] and p["thermalZone.CRoof[2]"] == rc["C_roof"][1]
    assert p["corGDouPan.UWin"] == pytest.approx(1.25) and p["airChangeRate"] == 0.3
    names = set(BUILDA.names(A))
    assert {"ctrSignalHeating", "thermalZone.TAir", "weaBus.HGloHor", "weaDat.filNam",
            "UseInternalController.k", "thermalZone.VAir", "thermalZone.RIntRem"} - names == {"thermalZone.RIntRem"}
    assert VEXCITE.control == "u"
