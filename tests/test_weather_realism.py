"""The winter statistics that hold generated weather to the typical-year files (vexcite.weather.realism)."""

import dataclasses
import itertools

import numpy as np
import pandas as pd
import pytest

from vexcite.builda import WEATHER_DIR, builda_folder
from vexcite.weather import CITIES, synthetic_weather
from vexcite.weather.realism import (STATISTICS, RealismStatistic, realism_table, typical_year_statistics,
                                     winter_statistics)


@pytest.fixture(scope="module")
def munich():
    return synthetic_weather("Munich", 0, 0)


def test_statistics_follow_their_definitions(munich):
    """Each statistic computed directly with pandas on the same frame gives the module's number."""
    st = winter_statistics(munich)
    assert set(st) == {s.key for s in STATISTICS}
    hourly = munich.resample("h").mean()
    winter = hourly[hourly.index.month.isin([12, 1, 2])]
    assert st["T_mean"] == pytest.approx(winter.T_out.mean())
    assert st["T_sd"] == pytest.approx(winter.T_out.std())
    assert st["diffuse_fraction"] == pytest.approx(winter.Q_dif.sum() / winter.Q_glo.sum())
    assert st["ghi_max"] == pytest.approx(winter.Q_glo.max())
    # hour-to-hour changes inside January-February and inside December, never across the year's end
    jf, dec = winter[winter.index.month <= 2].T_out, winter[winter.index.month == 12].T_out
    changes = pd.concat([jf.diff().dropna(), dec.diff().dropna()])
    assert st["dT_hour_sd"] == pytest.approx(changes.std())
    daily = munich.T_out.resample("D").mean()
    cold = daily[daily.index.month.isin([12, 1, 2])] < 0
    runs = [len(list(g)) for block in (cold[cold.index.month <= 2], cold[cold.index.month == 12])
            for k, g in itertools.groupby(block.to_numpy()) if k]
    assert st["cold_spell_days"] == pytest.approx(np.mean(runs))
    assert 0 < st["kd_p10"] < st["kd_p50"] < st["kd_p90"] < 1
    assert -1 <= st["corr_T_ghi"] <= 1 and st["acf_72h"] < st["acf_24h"] < st["acf_1h"] < 1


def test_a_shifted_climate_fails_exactly_where_it_is_shifted(munich):
    """The table marks a statistic failing when the generated mean leaves its tolerance, and only then."""
    st = winter_statistics(munich)
    generated = pd.DataFrame([{"city": "Munich", "year": 0, **st}])
    assert realism_table(pd.DataFrame([{"city": "Munich", **st}]), generated).within.all()
    shifted = {**st, "T_mean": st["T_mean"] + 0.6, "dT_hour_sd": st["dT_hour_sd"] * 1.2, "acf_24h": st["acf_24h"] - 0.09}
    tab = realism_table(pd.DataFrame([{"city": "Munich", **shifted}]), generated).set_index("statistic")
    assert set(tab.index[~tab.within]) == {"T_mean", "dT_hour_sd"}
    assert tab.loc["dT_hour_sd", "allowed"] == pytest.approx(0.15 * shifted["dT_hour_sd"])
    assert tab.loc["T_mean", "tolerance"] == "± 0.5 degC"
    assert RealismStatistic("x", "x", "%", 3.0).tolerance_text == "± 3 points"


def test_bad_input_is_named(munich):
    with pytest.raises(ValueError, match="one year"):
        winter_statistics(munich.iloc[:1000])
    bare = munich.copy()
    bare.attrs = {}
    with pytest.raises(ValueError, match="lat"):
        winter_statistics(bare)
    with pytest.raises(ValueError, match="months"):
        winter_statistics(munich, months=(0, 1))
    st = winter_statistics(munich)
    with pytest.raises(ValueError, match="lacks the columns"):
        realism_table(pd.DataFrame([{"city": "Munich"}]), pd.DataFrame([{"city": "Munich", **st}]))
    with pytest.raises(ValueError, match="without a typical-year row"):
        realism_table(pd.DataFrame([{"city": "Berlin", **st}]), pd.DataFrame([{"city": "Munich", **st}]))
    with pytest.raises(FileNotFoundError, match="not a folder"):
        typical_year_statistics("/nonexistent/weather")


def test_the_committed_statistics_cover_every_city_and_statistic():
    committed = typical_year_statistics()
    assert list(committed.city) == list(CITIES)
    assert [c for c in committed.columns if c != "city"] == [s.key for s in STATISTICS]
    assert "committed" in committed.attrs["source"]
    assert all(dataclasses.is_dataclass(s) for s in STATISTICS)


@pytest.mark.skipif(builda_folder() is None, reason="VEXCITE_BUILDA is not set: no typical-year files to read")
def test_the_committed_statistics_are_the_files():
    """The numbers the book shows without a BuilDa folder are those of the files (regenerate them with
    ``python -m vexcite.weather.realism <BuilDa>/resources/weatherFiles``)."""
    files = typical_year_statistics(builda_folder() / WEATHER_DIR)
    committed = typical_year_statistics()
    pd.testing.assert_frame_equal(files, committed, rtol=1e-5, check_dtype=False)


def test_the_current_revision_misses_only_statistics_with_a_named_reason():
    """Revision 2 against the typical-year files (the committed statistics; 10 years, the quick profile's
    check): every city-statistic outside its tolerance belongs to a statistic whose reason is named, and
    revision 2 misses fewer than half as many as revision 1."""
    from vexcite.weather import WEATHER_REVISION
    from vexcite.weather.realism import NAMED_EXCEPTIONS

    reference = typical_year_statistics()
    tables = {}
    for rev in (1, WEATHER_REVISION):
        gen = pd.DataFrame([{"city": c, "year": y, **winter_statistics(synthetic_weather(c, y, 0, revision=rev))}
                            for c in CITIES for y in range(10)])
        tables[rev] = realism_table(reference, gen)
    now = tables[WEATHER_REVISION]
    assert set(now.statistic[~now.within]) <= set(NAMED_EXCEPTIONS)
    assert (~now.within).sum() <= 12 < 0.5 * (~tables[1].within).sum()


@pytest.mark.skipif(builda_folder() is None, reason="VEXCITE_BUILDA is not set: no typical-year files to read")
def test_the_joint_figures_are_the_files():
    """Revision 2's joint figures (monthly_joint.csv) are those of the typical-year files (regenerate them with
    ``python -m vexcite.weather.joint_figures <BuilDa>/resources/weatherFiles``)."""
    from vexcite.weather.joint_figures import JOINT_FIGURES, joint_figures

    pd.testing.assert_frame_equal(joint_figures(builda_folder() / WEATHER_DIR), pd.read_csv(JOINT_FIGURES),
                                  atol=1e-4, check_dtype=False)


def test_revisions_are_checked_and_revision_1_is_kept():
    from vexcite.weather import WEATHER_REVISIONS, synthetic_hourly

    assert WEATHER_REVISIONS == (1, 2)
    for bad in (0, 3, "2", True, 2.0):
        with pytest.raises(ValueError, match="revision must be one of"):
            synthetic_weather("Munich", 0, 0, revision=bad)
    one, two = synthetic_hourly("Munich", 0, 0, 1), synthetic_hourly("Munich", 0, 0, 2)
    assert not one.equals(two) and one.equals(synthetic_hourly("Munich", 0, 0, revision=1))
    assert "revision=2" in synthetic_weather("Munich", 0, 0).attrs["source"]
    assert "revision" not in synthetic_weather("Munich", 0, 0, revision=1).attrs["source"]
