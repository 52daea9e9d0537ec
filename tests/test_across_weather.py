"""Zero-shot configurations trained in one weather and run in another (vexcite.experiment.stages.across_weather)."""

import dataclasses

import numpy as np
import pytest

from vexcite import experiment as ex
from vexcite.experiment.stages.across_weather import across_weather_loops, across_weather_table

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
    levers = tuple(lv for lv in smoke.beyond.levers if lv.name in LEVERS)  # as paper-mlp-typical: two levers
    typical = dataclasses.replace(smoke, name="smoke-typical", weather_dir=str(folder), typical_year=True,
                                  beyond=dataclasses.replace(smoke.beyond, levers=levers))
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
    # why, in every cell: the response test, the causal sensitivity and the 15-min bias of its runs
    assert np.isfinite(cells[["response_ratio", "acausal_sensitivity", "bias_15min"]].to_numpy()).all()
    assert (cells.response_ratio > 0).all() and base[["response_ratio", "bias_15min"]].isna().all().all()
    causal = cells[cells.configuration == LEVERS[1]]  # causal MLPs: no sensitivity to later inputs, in any weather
    assert (causal.acausal_sensitivity < 1e-6).all()
    assert (cells[cells.configuration == LEVERS[0]].acausal_sensitivity > 1e-4).all()


def test_profiles_that_differ_in_more_than_their_weather_are_refused(two_weathers):
    smoke, typical = two_weathers
    other = dataclasses.replace(typical, n_targets=3)
    with pytest.raises(ValueError, match=r"differ in \['n_targets'\]"):
        across_weather_loops(smoke, other, names=LEVERS[:1], progress=False)


def test_the_table_is_recorded_in_the_typical_year_bundle(two_weathers, tmp_path):
    """``vexcite record --across-weathers``: the table goes into the typical-year profile's bundle, whose
    manifest names the weather files, beside the counterpart's name."""
    import json

    from vexcite.experiment.runs.record_parts import ACROSS_TABLE, record_across_weathers

    smoke, typical = two_weathers
    folder = record_across_weathers(typical, smoke, root=tmp_path, progress=False)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["tables"] == [ACROSS_TABLE] and set(manifest["weather_files"]) >= {"Munich", "Berlin"}
    import pandas as pd

    tab = pd.read_csv(folder / f"{ACROSS_TABLE}.csv")
    assert len(tab) == 2 * 3 + 2 * 2 * len(LEVERS) and set(tab.counterpart) == {"smoke"}
    from vexcite.experiment.stages.across_weather import across_weather_sentences

    said = across_weather_sentences(tab)
    assert len(said) == 2 * 2 * len(LEVERS) and all("above the oracle (95 % interval" in t for t in said)
    assert sum("so the other weather's training costs" in t for t in said) == 2 * len(LEVERS)
    assert all("Why: its 12-h response to a heating step is" in t for t in said)
    with pytest.raises(ValueError, match="another profile"):
        record_across_weathers(typical, typical, root=tmp_path, progress=False)


def test_the_command_refuses_what_it_cannot_record(capsys):
    from vexcite import cli

    for argv, says in ((["record", "--profile", "smoke", "--across-weathers", "smoke"], "another profile"),
                       (["record", "--profile", "smoke", "--across-weathers", "quick", "--chapters", "10"],
                        "a recording of its own"),
                       (["record", "--profile", "smoke", "--across-weathers", "nowhere"], "unknown profile")):
        with pytest.raises(SystemExit) as e:
            cli.main(argv)
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_the_table_is_recorded_a_cell_at_a_time(two_weathers, tmp_path):
    """``--cells``: each piece records its cells with its run weather's baselines; the cells recorded before
    are kept, and the manifest names the commit of each cell."""
    import json

    import pandas as pd

    from vexcite.experiment.runs.record_parts import ACROSS_TABLE, record_across_weathers
    from vexcite.experiment.stages.weather_pairs import across_cell, across_cells

    smoke, typical = two_weathers
    record_across_weathers(typical, smoke, cells=[("smoke", typical.name)], root=tmp_path, progress=False)
    folder = record_across_weathers(typical, smoke, cells=[(typical, smoke)], root=tmp_path, progress=False)
    tab = pd.read_csv(folder / f"{ACROSS_TABLE}.csv")
    got = set(tab.cell)
    assert got == {across_cell(smoke, typical), across_cell(None, typical), across_cell(typical, smoke),
                   across_cell(None, smoke)}
    assert len(tab) == 2 * 3 + 2 * len(LEVERS)
    whole = across_weather_table(typical, smoke, names=LEVERS, progress=False)
    for cell in got:  # a cell recorded alone holds the numbers of the whole table's run
        np.testing.assert_allclose(tab[tab.cell == cell].cost.to_numpy(), whole[whole.cell == cell].cost.to_numpy())
    manifest = json.loads((folder / "manifest.json").read_text())
    assert set(manifest["part_records"][ACROSS_TABLE]) == got
    assert set(across_cells(typical)) >= got | {across_cell(smoke, smoke), across_cell(typical, typical)}
    with pytest.raises(ValueError, match=r"cells: \('smoke', 'quick'\) is not a cell"):
        across_weather_table(typical, smoke, cells=[("smoke", "quick")], progress=False)
    with pytest.raises(ValueError, match="each cell is a pair"):
        across_weather_table(typical, smoke, cells=["smoke"], progress=False)


def test_cells_on_the_command_line_are_checked(capsys):
    from vexcite import cli

    for argv, says in ((["record", "--profile", "smoke", "--cells", "smoke:quick"], "use it with --across-weathers"),
                       (["record", "--profile", "smoke", "--across-weathers", "quick", "--cells", "smoke"],
                        "each cell is TRAINED:RUN"),
                       (["record", "--profile", "smoke", "--models", "--across-weathers", "quick"],
                        "a recording of its own"),
                       (["record", "--profile", "smoke", "--seeds", "0"], "use it with --models")):
        with pytest.raises(SystemExit) as e:
            cli.main(argv)
        assert e.value.code == 2 and says in capsys.readouterr().err
