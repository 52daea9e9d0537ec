import numpy as np
import pandas as pd
import pytest

from vexcite import weather as W


def _stats(city, years):
    rows = []
    for y in years:
        f = W.synthetic_weather(city, y, 0)
        m = f.index.month
        d = f["T_out"].resample("D").mean()
        dm = d.index.month
        rows.append(pd.DataFrame({
            "T": f.T_out.groupby(m).mean(), "GHI": f.Q_glo.groupby(m).mean(),
            "DNI": f.Q_dir.groupby(m).mean(), "DHI": f.Q_dif.groupby(m).mean(),
            "std": d.groupby(dm).std(),
            "ac": d.groupby(dm).apply(lambda x: W.lag1_autocorr((x - x.mean()).to_numpy())),
        }))
    return sum(rows) / len(rows)


@pytest.mark.parametrize("city", W.CITIES)
def test_generator_reproduces_city_figures(city):
    """Averaged over 20 generated years (issue 2 tolerances)."""
    r = _stats(city, range(20))
    c = W.monthly_climate(city)
    assert np.all(np.abs(r["T"] - c.T_mean_C) < 0.3)
    assert np.all(np.abs(r["std"] / c.T_dailymean_std_K - 1) < 0.15)
    assert np.all(np.abs(r["ac"] - c.T_dailymean_anom_lag1_autocorr) < 0.1)
    assert np.all(np.abs(r["GHI"] / c.GHI_mean_Wm2 - 1) < 0.05)
    assert np.all(np.abs(r["DNI"] / c.DNI_mean_Wm2 - 1) < 0.10)
    assert np.all(np.abs(r["DHI"] / c.DHI_mean_Wm2 - 1) < 0.10)


def test_generator_is_pure_and_years_differ():
    a = W.synthetic_weather("Berlin", 3, 7)
    W.clear_synthetic_cache()
    b = W.synthetic_weather("Berlin", 3, 7)
    pd.testing.assert_frame_equal(a, b)
    c = W.synthetic_weather("Berlin", 4, 7)
    assert not np.allclose(a.T_out, c.T_out)
    assert list(a.columns) == ["T_out", "Q_dir", "Q_dif", "Q_glo"]
    assert len(a) == 35040 and a.index[0] == pd.Timestamp("2025-01-01")
    assert (a[["Q_dir", "Q_dif", "Q_glo"]] >= 0).all().all()
    # continuity: no jumps larger than a few K between 15-min rows
    assert np.abs(np.diff(a.T_out)).max() < 1.5


def test_mos_and_epw_round_trip(tmp_path):
    h = W.synthetic_hourly("Zurich", 1, 0)
    ref = W.synthetic_weather("Zurich", 1, 0)
    m = W.read_mos(W.write_mos(h, tmp_path / "z.mos", city="Zurich"))
    e = W.read_epw(W.write_epw(h, tmp_path / "z.epw", city="Zurich"))
    assert m.attrs["city"] == "Zurich" and e.attrs["lat"] == pytest.approx(47.3781)
    np.testing.assert_allclose(m.to_numpy(), ref.to_numpy(), atol=0.02)
    np.testing.assert_allclose(e.to_numpy(), ref.to_numpy(), atol=0.02)


def test_reader_interpolation_follows_reference():
    """Dry-bulb at t, radiation at t + 1800 s, Akima, end-slope extrapolation to 1 Jan 00:00."""
    t = 3600.0 * np.arange(8760)
    T = np.sin(2 * np.pi * t / 86400.0)
    rad = np.where(np.arange(8760) == 12, 100.0, 0.0)  # one hourly value at row 12 (12:00)
    tab = pd.DataFrame({"time": t, "T_out": T, "Q_glo": rad, "Q_dir": rad, "Q_dif": rad})
    f = W.weather_from_hourly(tab, city="London")
    # row 12 (12:00) holds the hour ending 12:00: with the +1800 s shift it peaks around 11:30
    peak = f.Q_glo.idxmax()
    assert peak in (pd.Timestamp("2025-01-01 11:15"), pd.Timestamp("2025-01-01 11:30"))
    # dry-bulb is read at t: the 15-min mean around the sine is close to the sine
    mid = (np.arange(96) * W.STEP_S + W.STEP_S / 2) / 86400.0
    np.testing.assert_allclose(f.T_out.to_numpy()[:96], np.sin(2 * np.pi * mid), atol=2e-3)


def test_slice_weather_wraps_the_year():
    f = W.synthetic_weather("Munich", 0, 0)
    s = W.slice_weather(f, "2024-12-30", "2025-01-02")
    assert len(s) == 3 * 96
    np.testing.assert_array_equal(s.loc["2024-12-30"].T_out.to_numpy(), f.loc["2025-12-30"].T_out.to_numpy())
    np.testing.assert_array_equal(s.loc["2025-01-01"].T_out.to_numpy(), f.loc["2025-01-01"].T_out.to_numpy())


def test_cor_g_diffuse_values():
    # the reference's double-pane window model (VDI 6007-3; the book's Methods page, *The building model*):
    # CorG_diff = 0.8690, 0.8669, 0.8648, 0.8626 at U_win = 1.25, 1.55, 1.85, 2.15
    for u, ref in zip((1.25, 1.55, 1.85, 2.15), (0.8690, 0.8669, 0.8648, 0.8626)):
        assert float(W.cor_g(None, u)) == pytest.approx(ref, abs=1e-4)
    # direct light at normal incidence transmits more than at grazing incidence
    assert W.cor_g(0.0, 1.25) > W.cor_g(60.0, 1.25) > W.cor_g(85.0, 1.25)


def test_solar_models_agree():
    t = np.arange(0, 86400 * 365, 3600.0) + 1800
    z1, a1 = W.solar_position(t, 48.13, 11.7, 1.0, model="pvlib")
    z2, a2 = W.solar_position(t, 48.13, 11.7, 1.0, model="reference")
    up = z1 < 85
    assert np.abs(z1 - z2)[up].max() < 1.5  # the reference's declination is simplified
    assert np.abs(z1 - z2)[up].mean() < 0.5
    assert np.abs(((a1 - a2 + 180) % 360) - 180)[up].mean() < 0.5


def test_bad_weather_input(tmp_path):
    with pytest.raises(ValueError, match="city"):
        W.synthetic_weather("Atlantis")
    with pytest.raises(ValueError, match="year"):
        W.synthetic_weather("Munich", -1)
    with pytest.raises(FileNotFoundError, match="weather file not found"):
        W.read_mos(tmp_path / "missing.mos")
    h = W.synthetic_hourly("Munich", 0, 0)
    p = W.write_mos(h, tmp_path / "m.mos", city="Munich")
    lines = p.read_text().splitlines()
    (tmp_path / "trunc.mos").write_text("\n".join(lines[:5000]))
    with pytest.raises(W.WeatherFileError, match="truncated"):
        W.read_mos(tmp_path / "trunc.mos")
    (tmp_path / "noheader.mos").write_text("\n".join(l for l in lines if not l.startswith("double")))
    with pytest.raises(W.WeatherFileError, match="tab1"):
        W.read_mos(tmp_path / "noheader.mos")
    bad = lines[:]
    bad[100] = "0\tabc\t1"
    (tmp_path / "bad.mos").write_text("\n".join(bad))
    with pytest.raises(W.WeatherFileError, match="malformed"):
        W.read_mos(tmp_path / "bad.mos")
    e = W.write_epw(h, tmp_path / "m.epw", city="Munich")
    el = e.read_text().splitlines()
    (tmp_path / "trunc.epw").write_text("\n".join(el[:100]))
    with pytest.raises(W.WeatherFileError, match="truncated"):
        W.read_epw(tmp_path / "trunc.epw")
    (tmp_path / "x.epw").write_text("nonsense\n" * 9000)
    with pytest.raises(W.WeatherFileError, match="LOCATION"):
        W.read_epw(tmp_path / "x.epw")
    # nothing half-written is left behind by the writers or readers
    assert not list(tmp_path.glob(".*.tmp"))


def test_package_lists_what_it_offers():
    """Every name in the package's and its modules' ``__all__`` exists; the grid is 15 min."""
    from vexcite.weather import cities, epw, frames, generator, io, solar

    for mod in (W, cities, epw, frames, generator, io, solar):
        missing = [n for n in mod.__all__ if not hasattr(mod, n)]
        assert not missing, (mod.__name__, missing)
    assert W.STEP_S == 900 and W.STEPS_PER_YEAR == 35040
    assert len(W.year_index()) == W.STEPS_PER_YEAR
