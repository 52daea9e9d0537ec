"""The plant protocol: a closed loop runs on a plant of this test's own, neither the built-in simulator
nor an FMU, with every kind of controller, and refuses an object that is no plant."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from vexcite.mpc.loop import LoopSettings, OracleMPC, PIBaseline, run_closed_loop
from vexcite.sim import Simulator
from vexcite.sim.plant import BuiltInPlant, Plant, PlantSession


class WornHeater:
    """An opened plant whose heaters deliver only ``gain`` of what they are told (a worn-out heat
    pump, say): the buildings of the built-in simulator behind it, everything else passed through."""

    def __init__(self, sim: Simulator, gain: float):
        self._sim, self._gain = sim, gain

    def __getattr__(self, name):  # n, n_steps, index, time, weather and the oracle's disc, w, x
        return getattr(self._sim, name)

    def step(self, u):
        return self._sim.step(self._gain * np.asarray(u, float))

    def step_controller(self, controller):
        T, um, u2 = self._sim.step_controller(lambda T, t: self._gain * controller(T, t))
        return T, um / self._gain, u2 / self._gain ** 2  # what was commanded, as the loop logs it


class WornHeaterPlant:
    """A plant of this test's own (the :class:`~vexcite.sim.plant.Plant` protocol)."""

    def __init__(self, gain: float):
        self.gain = gain

    @property
    def name(self) -> str:
        return f"built-in buildings, heaters at {self.gain:.0%}"

    @contextlib.contextmanager
    def open(self, buildings, weather, start, end, *, substeps: int = 10, occupants=None):
        yield WornHeater(Simulator(buildings, weather, start, end, substeps=substeps, occupants=occupants), self.gain)


SETTINGS = LoopSettings(warmup_start="2024-12-29", start="2025-01-01", end="2025-01-03")


def test_a_plant_of_ones_own_meets_the_protocol_and_the_builtin_plant_too():
    assert isinstance(WornHeaterPlant(0.7), Plant) and isinstance(BuiltInPlant(), Plant)
    assert not isinstance(object(), Plant)


@pytest.mark.parametrize("controller", [PIBaseline, OracleMPC])
def test_a_closed_loop_runs_on_a_plant_of_ones_own(controller, bldg_A, bldg_C, weather_AC):
    built_in = run_closed_loop([bldg_A, bldg_C], weather_AC, controller(), SETTINGS, plant=BuiltInPlant())
    whole = run_closed_loop([bldg_A, bldg_C], weather_AC, controller(), SETTINGS, plant=WornHeaterPlant(1.0))
    worn = run_closed_loop([bldg_A, bldg_C], weather_AC, controller(), SETTINGS, plant=WornHeaterPlant(0.6))
    assert worn.extra["plant"] == "built-in buildings, heaters at 60%"
    # the same buildings with whole heaters: the built-in plant's loop to the last digits
    np.testing.assert_allclose(whole.T, built_in.T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(whole.u, built_in.u, rtol=0, atol=1e-9)
    # worn heaters: the controller, acting on what it measures, asks for more heat and still gets colder rooms
    assert worn.u.mean() > built_in.u.mean() and worn.T.mean() < built_in.T.mean()


def test_an_object_that_is_no_plant_is_refused(bldg_A, weather_AC):
    class NoOpen:
        name = "no open"

    with pytest.raises(TypeError, match="plant must be a Plant .* got NoOpen"):
        run_closed_loop([bldg_A], weather_AC, PIBaseline(), SETTINGS, plant=NoOpen())


def test_an_opened_builtin_plant_is_a_plant_session(bldg_A, weather_AC):
    with BuiltInPlant().open([bldg_A], weather_AC, "2025-01-01", "2025-01-02") as sim:
        assert isinstance(sim, PlantSession) and sim.n == 1 and sim.n_steps == 96
