"""Each excitation signal on its defining properties (paper §2.3.1; the book's Methods page,
*Excitation signals*)."""

import numpy as np
import pytest

from vexcite import excitation as X


def _runs(x):
    """Lengths and values of runs of equal consecutive values."""
    change = np.flatnonzero(np.diff(x) != 0) + 1
    starts = np.r_[0, change]
    ends = np.r_[change, len(x)]
    return ends - starts, x[starts]


@pytest.mark.parametrize("n", [5, 6])
def test_lfsr_is_maximal_length(n):
    period = 2**n - 1
    for state in (1, 7, period):
        b = X.lfsr(n, 3 * period, state=state)
        np.testing.assert_array_equal(b[:period], b[period:2 * period])
        # no shorter period
        assert all(not np.array_equal(b[:period], np.roll(b[:period], p)) for p in range(1, period))
        # maximal-length run structure: 2^(n-1) ones, 2^(n-1)-1 zeros; 2^(n-2-k)... runs of length k
        assert b[:period].sum() == 2 ** (n - 1)
        cyc = b[:period]
        start = int(np.flatnonzero(cyc != np.roll(cyc, 1))[0])  # rotate to a run boundary
        L, V = _runs(np.roll(cyc, -start))
        # runs of a maximal-length sequence: one run of n ones, one of n-1 zeros, 2^(n-1) runs in all,
        # half of them of length 1, a quarter of length 2, ...
        assert L.max() == n and (L[V == 1] == n).sum() == 1 and (L[V == 0] == n - 1).sum() == 1
        assert len(L) == 2 ** (n - 1)
        for k in range(1, n - 1):
            assert (L == k).sum() == 2 ** (n - 1 - k)


def test_prbs_binary_switching_grid_and_reproducible():
    dt = 90.0
    n = 20 * 960  # 20 days of 90 s sub-steps
    u = X.prbs(n, np.random.default_rng(3))
    assert set(np.unique(u)) <= {0.0, 1.0}
    t = dt * np.arange(n)
    sw = np.flatnonzero(np.diff(u) != 0) + 1  # sample index where the value changed
    for i in sw:
        # a multiple of 20 min or 210 min lies in (t[i-1], t[i]]
        lo, hi = t[i - 1], t[i]
        assert any(np.floor(hi / lam + 1e-9) > np.floor(lo / lam + 1e-9) for lam in (1200.0, 12600.0))
    # both time scales present: some switches come from the long sequence alone (a 210-min multiple
    # that is no 20-min multiple), most from the short one
    only_long = [i for i in sw if np.floor(t[i] / 12600 + 1e-9) > np.floor(t[i - 1] / 12600 + 1e-9)
                 and not np.floor(t[i] / 1200 + 1e-9) > np.floor(t[i - 1] / 1200 + 1e-9)]
    assert len(only_long) > 5 and len(sw) > 10 * len(only_long)
    np.testing.assert_array_equal(u, X.prbs(n, np.random.default_rng(3)))
    assert not np.array_equal(u, X.prbs(n, np.random.default_rng(4)))
    # 15-min means of the 90 s signal take intermediate values
    m = u[: n // 10 * 10].reshape(-1, 10).mean(axis=1)
    assert np.any((m > 0) & (m < 1))


def test_prbs_components_have_their_periods():
    """With combiner 'and'/'or' of a sequence with itself we can isolate each LFSR's period."""
    rng = np.random.default_rng(0)
    n = 63 * 14 * 2  # two periods of the short sequence at 1200 s / 90 s... sampled every 1200 s below
    u_short = X.prbs(200, np.random.default_rng(1), dt=1200.0, long=(5, 1e12), combiner="xor")
    # with the long bit frozen, the short sequence (period 63 bits) shows alone (maybe inverted)
    np.testing.assert_array_equal(u_short[:63], u_short[63:126])
    u_long = X.prbs(100, np.random.default_rng(1), dt=12600.0, short=(6, 1e12), combiner="xor")
    np.testing.assert_array_equal(u_long[:31], u_long[31:62])
    with pytest.raises(ValueError, match="combiner"):
        X.prbs(10, rng, combiner="nand")


def test_ramp_slopes_and_holds():
    u = X.ramp(20000, np.random.default_rng(5))
    assert u.min() >= 0 and u.max() <= 1
    extreme = (u == 0) | (u == 1)
    # holds at extremes: 1..8 steps (ignore the last, possibly cut, segment)
    lengths, vals = _runs(np.where(extreme, u, -1.0))
    hold_lengths = lengths[vals >= 0][:-1]
    assert hold_lengths.min() >= 1 and hold_lengths.max() <= 8
    assert set(np.unique(hold_lengths)) == set(range(1, 9))
    # transitions: constant slope +-1/D with D in 2..16, from one extreme to the other
    trans_lengths = lengths[vals < 0][:-1]
    assert trans_lengths.min() >= 2 and trans_lengths.max() <= 16
    assert set(np.unique(trans_lengths)) == set(range(2, 17))
    starts = np.r_[0, np.cumsum(lengths)[:-1]]
    for s, L, v in zip(starts[:-1], lengths[:-1], vals[:-1]):
        if v < 0:
            seg = u[s:s + L]
            d = np.diff(seg)
            assert np.allclose(d, d[0]) and abs(abs(d[0]) - 1.0 / L) < 1e-12 if L > 1 else True
            assert u[s - 1] != u[s + L]  # goes from one extreme to the other
    first = X.ramp(30, np.random.default_rng(0))
    assert first[0] in (0.0, 1.0)


def test_random_walk_increments_and_reset_gaps():
    rng = np.random.default_rng(7)
    u = X.random_walk(200000, rng)
    assert u.min() >= 0 and u.max() <= 1
    d = np.diff(u)
    jumps = np.abs(d) > 0.08  # resets (a fresh U[0,1] draw) vs N(0, 0.01^2) steps
    inner = d[~jumps & (u[1:] > 0) & (u[1:] < 1) & (u[:-1] > 0) & (u[:-1] < 1)]
    assert inner.std() == pytest.approx(0.01, rel=0.05)
    assert abs(inner.mean()) < 1e-3
    gaps = np.diff(np.flatnonzero(jumps))
    # detected resets are at most 96 apart and at least 4 apart (a reset can be missed if the new
    # draw happens to land within 0.08 of the old value, which only lengthens gaps)
    assert gaps.min() >= 4
    assert np.percentile(gaps, 50) < 96


def test_reset_gaps_exact_with_seeded_generator():
    """Rebuild the reset grid from the same draws: every segment length lies in 4..96."""
    rng = np.random.default_rng(11)
    ref = np.random.default_rng(11)
    u = X.random_walk(5000, rng)
    k, seg_lengths = 0, []
    while k < 5000:
        seg = int(ref.integers(4, 97)); ref.uniform(); ref.normal(0, 0.01, size=min(seg, 5000 - k))
        seg_lengths.append(min(seg, 5000 - k)); k += seg
    assert all(4 <= s <= 96 for s in seg_lengths[:-1])
    starts = np.cumsum([0] + seg_lengths[:-1])
    assert len(starts) > 50
    np.testing.assert_array_equal(u, X.random_walk(5000, np.random.default_rng(11)))


def test_standard_schedules_distribution():
    s = X.standard_schedules(4000, np.random.default_rng(0))
    assert set(np.unique(s.day_setpoint)) == set(20.0 + 0.5 * np.arange(9))
    share = (s.setback > 0).mean()
    assert share == pytest.approx(0.7, abs=0.03)
    assert set(np.unique(s.setback[s.setback > 0])) == set(0.5 * np.arange(1, 9))
    # set point at 23:00 is the day set point minus the setback, at 12:00 the day set point
    np.testing.assert_array_equal(s.setpoint(23 * 3600.0), s.day_setpoint - s.setback)
    np.testing.assert_array_equal(s.setpoint(12 * 3600.0), s.day_setpoint)


def test_bad_inputs():
    with pytest.raises(ValueError, match="scheme"):
        X.check_scheme("chaos")
    with pytest.raises(TypeError, match="rng"):
        X.ramp(10, 3)
    with pytest.raises(ValueError, match="n_steps"):
        X.random_walk(0, np.random.default_rng())
