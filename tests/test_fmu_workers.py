"""FMU instances in worker processes (vexcite.sim.fmu_workers): the same numbers as one process, bit
for bit, on the exported built-in model and on the paper's reference FMU; control laws split by
buildings; errors of a worker raised in the parent; bad input named."""

import numpy as np
import pytest

from vexcite.buildings import Building
from vexcite.builda import builda_fmu, builda_folder, builda_weather_files
from vexcite.control import PILaw, PLaw, StandardSchedule, join_law, split_law
from vexcite.excitation import ramp
from vexcite.mpc.loop import LoopSettings, PIBaseline, run_closed_loop
from vexcite.sim.fmu import BUILDA, FMUBuilding, export_fmu
from vexcite.sim.fmu_workers import BUILDINGS_PER_WORKER, worker_count
from vexcite.sim.plant import FMUPlant
from vexcite.weather import read_mos, synthetic_weather

A = Building(0.25, 150, 0.16, 100, "Munich", id="A")
C = Building(0.55, 280, 0.19, 70, "Amsterdam", id="C")
D = Building(1.1, 60, 0.18, 65, "Munich", id="D")
needs_builda = pytest.mark.skipif(builda_folder() is None,
                                  reason="VEXCITE_BUILDA is not set: no BuilDa folder with the reference FMU")


def schedule(n):
    return StandardSchedule(np.linspace(20.0, 23.0, n), np.r_[np.zeros(n - n // 2), np.full(n // 2, 2.0)])


def test_a_p_law_splits_by_buildings_and_a_stateful_law_does_not():
    law = PLaw(schedule(5))
    blocks = [np.array([0, 2, 4]), np.array([1, 3])]
    parts = split_law(law, blocks)
    T = np.array([19.0, 21.5, 20.2, 23.9, 18.0])
    for t in (0.0, 23 * 3600.0):  # day and night (the set-back)
        whole = law(T, t)
        for rows, part in zip(blocks, parts):
            np.testing.assert_array_equal(part(T[rows], t), whole[rows])
    assert split_law(PLaw(np.array([20.0, 21.0, 22.0])), [slice(0, 1), slice(1, 3)])[1].setpoint.tolist() == [21, 22]
    assert split_law(PLaw(lambda t: 20.0), blocks) is None  # a set point function of time cannot be split
    assert split_law(PILaw(lambda t: 20.0), blocks) is None


@pytest.mark.parametrize("setpoint", [None, 21.0, "schedule"])
def test_a_pi_law_splits_and_its_integral_is_written_back(setpoint):
    """Parts of a PI law run on their own rows for a while, then join: the same signals and the same
    integral as the whole law, so the law carries on as if it had never been split."""
    sp = schedule(5) if setpoint == "schedule" else setpoint
    whole, split = PILaw(sp), PILaw(sp)
    blocks = [np.array([0, 2, 4]), np.array([1, 3])]
    rng = np.random.default_rng(0)
    for step in range(3):
        parts = split_law(split, blocks)
        for s in range(10):
            T, t = rng.uniform(15, 25, 5), 1.7e9 + 900.0 * step + 90.0 * s
            u = whole(T, t)
            for rows, part in zip(blocks, parts):
                np.testing.assert_array_equal(part(T[rows], t), u[rows])
        join_law(split, blocks, parts)
        np.testing.assert_array_equal(split.integral, whole.integral)
    assert np.abs(whole.integral).max() > 0


def test_worker_count_resolves_and_checks():
    assert worker_count(3, 8) == 3 and worker_count(32, 1) == 1
    assert 1 <= worker_count(4 * BUILDINGS_PER_WORKER, None) <= 4
    assert worker_count(BUILDINGS_PER_WORKER - 1, None) == 1  # too few buildings to be worth a process
    with pytest.raises(ValueError, match="workers"):
        worker_count(4, 0)
    with pytest.raises(TypeError, match="workers"):
        worker_count(4, 1.5)
    with pytest.raises(ValueError, match="workers must be an integer >= 1, got 0"):
        FMUPlant(__file__, workers=0)  # checked when the plant is made, before any FMU starts


def test_exported_fmu_in_workers_equals_one_process(tmp_path):
    weather = synthetic_weather("Munich", 2, 0)
    fmu = export_fmu(A, weather, tmp_path / "A.fmu", validate=False)
    period = ("2025-01-01", "2025-01-03")
    u = ramp(96, np.random.default_rng(1))
    out = []
    for workers in (1, 2):
        with FMUBuilding(fmu, n=3, start=period[0], end=period[1], workers=workers) as f:
            r = f.run(np.tile(u, (3, 1))[:, :48], 48)
            p = f.run(PLaw(schedule(3)), 24)  # split across the workers, one exchange per step
            q = f.run(PILaw(20.0), 24)  # split too, its integral written back after every step
            o = f.run(lambda T, t: np.clip(21.0 - T, 0, 1), 8)  # a law of the user's: one exchange per sub-step
            out.append((r, p, q, o, f.states()))
            if workers == 2:
                with pytest.raises(NotImplementedError, match="worker processes"):
                    f.get_state()
    for a, b in zip(out[0][:4], out[1][:4]):
        for name in ("T", "u", "u2", "T_out", "Q_dir"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(out[0][4], out[1][4])
    assert np.ptp(out[0][1].u) > 0.3  # the P law really acted


def test_a_worker_that_cannot_start_raises_in_the_parent(tmp_path):
    fmu = export_fmu(A, synthetic_weather("Munich", 2, 0), tmp_path / "A.fmu", validate=False)
    with pytest.raises(ValueError, match="lacks the variables|not profile parameters|no entry"):
        FMUBuilding(fmu, [A, C], {"Munich": tmp_path / "none.parquet"}, workers=2)


@needs_builda
def test_reference_fmu_closed_loop_in_workers_equals_one_process():
    """Standard operation (split) then PI (whole) on the reference FMU: workers 1 and 2 agree exactly."""
    files = builda_weather_files(["Munich", "Amsterdam"])
    W = {c: read_mos(p, city=c) for c, p in files.items()}
    s = LoopSettings(warmup_start="2024-12-30", start="2025-01-01", end="2025-01-01 06:00")
    runs = [run_closed_loop([A, C, D], W, PIBaseline(), s, plant=FMUPlant(builda_fmu(), workers=w)) for w in (1, 2)]
    for name in ("T", "u", "u2"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name))
    np.testing.assert_array_equal(runs[0].history["T"], runs[1].history["T"])  # the warm-up too
    with FMUBuilding(builda_fmu(), [A, C, D], files, "2025-01-01", "2025-01-01 02:00", mapping=BUILDA,
                     workers=3) as f:
        f.run(0.5)
        assert f.states().shape == (3, 10) and f.read_weather().shape == (3, len(BUILDA.weather))
