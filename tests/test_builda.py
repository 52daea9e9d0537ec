"""The paper's reference FMU (BuilDa) in the loop: the mapping, agreement with the built-in simulator,
closed loops on both plants, and clear errors. Needs a BuilDa folder named by VEXCITE_BUILDA
(CI points it at the shared subset); skipped with the reason where it is absent."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from vexcite.builda import builda_fmu, builda_folder, builda_weather_files
from vexcite.buildings import Building
from vexcite.evaluation import costs
from vexcite.excitation import ramp
from vexcite.control import PILaw
from vexcite.mpc.loop import LoopSettings, OracleMPC, PIBaseline, run_closed_loop
from vexcite.occupants import builda_households, read_builda_household
from vexcite.occupants.profiles import GAINS_DIR, WINDOWS_DIR
from vexcite.sim import Simulator
from vexcite.sim.fmu import BUILDA, FMUBuilding, FMUError
from vexcite.sim.plant import FMUPlant
from vexcite.weather import read_mos, synthetic_weather

pytestmark = pytest.mark.skipif(builda_folder() is None,
                                reason="VEXCITE_BUILDA is not set: no BuilDa folder with the reference FMU")

A = Building(0.25, 150, 0.16, 100, "Munich", id="A")
C = Building(0.55, 280, 0.19, 70, "Amsterdam", id="C")
TWO_MONTHS = ("2024-12-01", "2025-02-01")


@pytest.fixture(scope="module")
def files():
    return builda_weather_files(["Munich", "Amsterdam"])


@pytest.fixture(scope="module")
def weather(files):
    return {c: read_mos(p, city=c) for c, p in files.items()}


def test_the_builda_mapping_runs_the_reference_fmu(files, capfd):
    with FMUBuilding(builda_fmu(), [A, C], files, "2025-01-01", "2025-01-02", mapping=BUILDA) as f:
        assert np.allclose(f.T, 20.0) and np.allclose(f.states(), 20.0)  # every state starts at 20 degC
        r = f.run(1.0)
        x = f.states()
    assert capfd.readouterr().out == ""  # quiet by default: no solver chatter
    assert np.all(np.diff(r.T, axis=1)[:, :8] > 0)  # full heating warms the air
    assert x.shape == (2, 10) and np.abs(x - 20.0).max() > 0.1  # the capacities are read, and move
    assert np.all((x > r.T_out.min()[None]) & (x < r.T.max()))
    assert np.all(r.T_out < 15) and np.all(r.Q_dir >= 0)  # January weather read off the bus, in degC
    with FMUBuilding(builda_fmu(), [A], files, "2025-01-01", "2025-01-02", mapping=BUILDA, log=True):
        pass
    assert "CVODE" in capfd.readouterr().out  # log=True shows what the FMU says


@pytest.mark.parametrize("control", ["u=0.5", "ramp"])
def test_two_months_agree_with_the_builtin_simulator(files, weather, control):
    """Buildings A and C, 1 December to 1 February from 20 degC, real typical-year weather."""
    sim = Simulator([A, C], weather, *TWO_MONTHS)
    u = (np.full((2, sim.n_steps), 0.5) if control == "u=0.5"
         else np.stack([ramp(sim.n_steps, np.random.default_rng(i)) for i in range(2)]))
    ref = sim.run(u)
    with FMUBuilding(builda_fmu(), [A, C], files, *TWO_MONTHS, mapping=BUILDA) as f:
        got = f.run(u)
        x_fmu = got.x_end
    rmse = np.sqrt(np.mean((got.T - ref.T) ** 2, axis=1))
    assert np.all(rmse <= 0.005), rmse  # the issue asked for 0.05 K; the inputs' linear parts give 1 mK
    assert np.ptp(ref.T) > (5 if control == "ramp" else 2)  # the signal really moves the temperature
    assert np.abs(x_fmu - sim.x).max() < 0.01  # the capacities too


def household_files(name):
    root = builda_folder()
    return {"internalGain.fileName": str(root / GAINS_DIR / f"{name}_power_with_human_heat.txt"),
            "hygienicalWindowOpening.fileName": str(root / WINDOWS_DIR / f"{name}_window_opening.txt")}


@pytest.mark.parametrize("household,control", [("CHR27_Family_both_at_work_2_children", "u=0.3"),
                                               ("CHR01_Couple_both_at_Work", "ramp")])
def test_two_months_with_a_household_agree_with_the_builtin_simulator(files, weather, household, control):
    """A household's internal gains and window openings (BuilDa's 5-min profiles), 1 December to
    1 February across New Year: the built-in model with the same profiles against the FMU."""
    assert household in builda_households()
    occ = read_builda_household(household)
    sim = Simulator([A, C], weather, *TWO_MONTHS, occupants=occ)
    u = (np.full((2, sim.n_steps), 0.3) if control == "u=0.3"
         else np.stack([ramp(sim.n_steps, np.random.default_rng(i)) for i in range(2)]))
    ref = sim.run(u)
    empty = Simulator([A, C], weather, *TWO_MONTHS).run(u)
    with FMUBuilding(builda_fmu(), [A, C], files, *TWO_MONTHS, mapping=BUILDA, profiles=household_files(household)) as f:
        got = f.run(u)
    rmse = np.sqrt(np.mean((got.T - ref.T) ** 2, axis=1))
    assert np.all(rmse <= 0.01), rmse  # the issue asked for 0.05 K; about 2-3 mK
    assert np.all(np.sqrt(np.mean((got.T - empty.T) ** 2, axis=1)) > 1.0)  # the occupants matter: ~2-2.7 K
    assert np.sum(occ.window.to_numpy() > 0) > 100  # the windows were opened


def test_a_pi_law_with_a_household_agrees_on_both_plants(files, weather):
    """At a control law's 90 s sub-steps the FMU samples the profiles every 90 s; so does the simulator."""
    household = "CHR52_Student_Flatsharing"
    period = ("2024-12-25", "2025-01-08")
    ref = Simulator([A, C], weather, *period, occupants=read_builda_household(household)).run(PILaw(n=2))
    with FMUBuilding(builda_fmu(), [A, C], files, *period, mapping=BUILDA, profiles=household_files(household)) as f:
        got = f.run(PILaw(n=2))
    assert np.all(np.sqrt(np.mean((got.T - ref.T) ** 2, axis=1)) <= 0.01)  # about 4 mK
    np.testing.assert_allclose(got.u.mean(axis=1), ref.u.mean(axis=1), atol=1e-3)


@pytest.mark.parametrize("controller", [PIBaseline, OracleMPC])
def test_closed_loop_costs_agree_on_both_plants(weather, controller):
    """2 targets x 3 days of January after a December warm-up: total cost within 1 %."""
    s = LoopSettings(warmup_start="2024-12-15", start="2025-01-01", end="2025-01-04")
    total = {}
    for plant in (None, FMUPlant(builda_fmu())):
        r = run_closed_loop([A, C], weather, controller(), s, plant=plant)
        total[r.extra["plant"]] = costs(r.T, r.u2, r.T_low, r.T_up, s.weights).total.to_numpy()
    (a, b) = total.values()
    assert len(total) == 2 and np.all(a > 5)
    np.testing.assert_allclose(b, a, rtol=0.01)


@pytest.mark.parametrize("controller", [PIBaseline, OracleMPC])
def test_closed_loops_in_an_inhabited_house_agree_on_both_plants(weather, controller):
    """A generated household on both plants (written as the FMU's own profile tables): the same
    closed-loop cost within 1 %, as for the empty house."""
    from vexcite.occupants import generate_household

    occ = generate_household("students_flatshare", seed=1)
    s = LoopSettings(warmup_start="2024-12-25", start="2025-01-01", end="2025-01-04")
    runs = [run_closed_loop([A, C], weather, controller(), s, plant=plant, occupants=occ)
            for plant in (None, FMUPlant(builda_fmu()))]
    a, b = (costs(r.T, r.u2, r.T_low, r.T_up, s.weights).total.to_numpy() for r in runs)
    assert np.all(a > 5)
    np.testing.assert_allclose(b, a, rtol=0.01)
    assert np.sqrt(np.mean((runs[0].T - runs[1].T) ** 2)) < 0.01


def test_bad_input_is_named(files, tmp_path):
    fmu = builda_fmu()
    lacking = dataclasses.replace(BUILDA, T_air="thermalZone.TAirr")
    with pytest.raises(FMUError, match=r"lacks the variables \['thermalZone.TAirr'\]"):
        FMUBuilding(fmu, [A], files, mapping=lacking)
    with pytest.raises(FMUError, match="'heatingPower' is a parameter variable; the mapping reads it"):
        FMUBuilding(fmu, [A], files, mapping=dataclasses.replace(BUILDA, T_air="heatingPower"))
    with pytest.raises(FileNotFoundError, match="internalGain.fileName = .*profile file not found"):
        FMUBuilding(fmu, [A], files, mapping=BUILDA, profiles={"internalGain.fileName": tmp_path / "none.txt"})
    bad = tmp_path / "gains.txt"
    bad.write_bytes(b"#1\ndouble heatGain(3,2)\n0 0\n300 x\n")
    with pytest.raises(ValueError, match="internalGain.fileName = .*malformed row in table 'heatGain'"):
        FMUBuilding(fmu, [A], files, mapping=BUILDA, profiles={"internalGain.fileName": bad})
    bad.write_text("#1\ndouble gains(2,2)\n0 0\n31536000 0\n")
    with pytest.raises(ValueError, match=r"has no table 'heatGain' \(tables found: \['gains'\]\)"):
        FMUBuilding(fmu, [A], files, mapping=BUILDA, profiles={"internalGain.fileName": bad})
    with pytest.raises(ValueError, match="not profile parameters"):
        FMUBuilding(fmu, [A], files, mapping=BUILDA, profiles={"weaDat.filNam": bad})
    with pytest.raises(FMUError, match="(?s)could not start .*the FMU said:.*Not possible to open file"):
        FMUBuilding(fmu, [A], {"Munich": Path(files["Munich"]).with_name("Munich.mos")}, mapping=BUILDA,
                    parameters={"weaDat.filNam": str(tmp_path / "missing.mos")})
    # generated weather names no file the FMU could read: said, not silently replaced
    s = LoopSettings(warmup_start="2024-12-15", start="2025-01-01", end="2025-01-02")
    with pytest.raises(FMUError, match="names no file it came from"):
        run_closed_loop([A], {"Munich": synthetic_weather("Munich", 2, 0)}, PIBaseline(), s,
                        plant=FMUPlant(fmu))
    with pytest.raises(FileNotFoundError, match="FMU file not found"):
        FMUPlant(tmp_path / "no.fmu")


def test_generated_households_resemble_builda_s():
    """The generator's figures come from BuilDa's three households: a generated year of each type has
    their mean gain (within 10 %), their workday/weekend ratio and their openings per day."""
    from vexcite.occupants import HOUSEHOLD_TYPES, generate_household, household_type, profile_statistics

    for kind in HOUSEHOLD_TYPES:
        real = profile_statistics(read_builda_household(household_type(kind).builda_household))
        gen = profile_statistics(generate_household(kind, seed=0))
        assert gen["mean_W"] == pytest.approx(real["mean_W"], rel=0.1)
        assert gen["weekend_W"] / gen["workday_W"] == pytest.approx(real["weekend_W"] / real["workday_W"], rel=0.1)
        assert gen["openings_per_day"] == pytest.approx(real["openings_per_day"], rel=0.2)
        assert gen["evening_to_night"] == pytest.approx(real["evening_to_night"], rel=0.15)
