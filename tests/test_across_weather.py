"""Zero-shot configurations trained in one weather and run in another (vexcite.experiment.across_weather)."""

import dataclasses

import numpy as np
import pytest

from vexcite import experiment as ex
from vexcite.experiment.across_weather import across_weather_loops, across_weather_table

LEVERS = ["MLP - Ramp (paper-faithful)", "causal, mixed schemes: ensemble, spread in the objective"]


@pytest.fixture(scope="module")
def two_weathers(tmp_path_factory):
    """The smoke profile on generated weather and on a folder of typical-year files (here: other generated
    years written as .mos files, read as a user's files are), each with its own artifact store."""
    from vexcite.weather import CITIES, synthetic_hourly, write_mos

    root = tmp_path_factory.mktemp("across")
    folder = root / "weather"
    folder.mkdir()
    for c in CITIES:
        write_mos(synthetic_hourly(c, 7, 3), folder / f"{c}.mos", city=c)
    mp = pytest.MonkeyPatch()
    mp.setenv("VEXCITE_ARTIFACTS", str(root / "store"))
    smoke = ex.get_profile("smoke")
    typical = dataclasses.replace(smoke, name="smoke-typical", weather_dir=str(folder), typical_year=True)
    yield smoke, typical
    mp.undo()


def test_models_trained_in_one_weather_run_in_the_other(two_weathers):
    """The 2 x 2 table holds every configuration trained in each weather and run in each, beside each run
    weather's baselines; the loop of a model run in its own weather is chapter 10's loop of that model
    (the same models, targets and weather), and a model run in the other weather meets that weather."""
    smoke, typical = two_weathers
    tab = across_weather_table(smoke, typical, names=LEVERS, progress=False)
    cells = tab[tab.trained_in != "-"]
    assert len(cells) == 2 * 2 * len(LEVERS)
    assert set(tab.run_in) == {"generated (revision 1)", "typical-year files"}
    base = tab[tab.trained_in == "-"]
    assert len(base) == 2 * 3 and (base[base.configuration == "Oracle MPC"].above_oracle_pct.abs() < 1e-9).all()
    assert (tab.low <= tab.above_oracle_pct + 1e-9).all() and (tab.above_oracle_pct <= tab.high + 1e-9).all()
    own = across_weather_loops(smoke, smoke, names=LEVERS[:1], progress=False)[LEVERS[0]][0]
    ch10 = ex.lever_loops(smoke, progress=False, names=LEVERS[:1])[LEVERS[0]][0]
    np.testing.assert_allclose(own.T, ch10.T, atol=1e-6)
    crossed = across_weather_loops(smoke, typical, names=LEVERS[:1], progress=False)[LEVERS[0]][0]
    assert not np.allclose(crossed.history["T_out"], own.history["T_out"])


def test_profiles_that_differ_in_more_than_their_weather_are_refused(two_weathers):
    smoke, typical = two_weathers
    other = dataclasses.replace(typical, n_targets=3)
    with pytest.raises(ValueError, match=r"differ in \['n_targets'\]"):
        across_weather_loops(smoke, other, names=LEVERS[:1], progress=False)
