"""Steady-state detection and block averages (python/sandstir/stats.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sandstir import stats


def test_block_average_error_bar_matches_the_sample_size() -> None:
    # 200 independent N(0, 1) draws in 10 blocks: the block means have sd 1/sqrt(20), so the
    # standard error of their mean is 1/sqrt(200) = 0.0707. The estimate of it from 10 blocks has
    # relative sd 1/sqrt(2 * 9) = 0.24, so over 400 seeds its mean lies within 3 * 0.24/20 = 3.5 %
    # of the truth (plus a small-sample bias of c4(10) = 0.973, allowed for below).
    rng = np.random.default_rng(1)
    ses = [stats.block_average(rng.standard_normal(200), 10).se for _ in range(400)]
    c4 = 0.9727
    assert abs(np.mean(ses) / (c4 / np.sqrt(200)) - 1) < 0.035


def test_block_average_rejects_empty_and_bad_blocks() -> None:
    with pytest.raises(ValueError, match="empty"):
        stats.block_average([], 5)
    with pytest.raises(ValueError, match="blocks = 0"):
        stats.block_average([1.0], 0)
    one = stats.block_average([2.0, 4.0], 1)
    assert one.mean == 3.0 and np.isnan(one.se)


def test_steady_start_finds_the_end_of_a_relaxation() -> None:
    # E relaxes as 1 + 4 exp(-t/10) with 1 % noise: it is within 5 % of its limit (and its
    # 10-record windows quiet) once 4 exp(-t/10) < ~0.05, i.e. after t = 10 ln(80) = 43.8.
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 300.0, 1.0)
    e = 1 + 4 * np.exp(-t / 10) + 0.01 * rng.standard_normal(t.size)
    i = stats.steady_start(t, e)
    assert i is not None
    assert 30 <= t[i] <= 50


def test_steady_start_none_for_a_drift_and_for_short_series() -> None:
    t = np.arange(100.0)
    assert stats.steady_start(t, 1 + 0.05 * t) is None
    assert stats.steady_start(t[:15], np.ones(15)) is None
    assert stats.steady_start(t, np.zeros(100)) == 0


def test_period_means_find_the_steady_state_of_a_periodic_series() -> None:
    # The same relaxation under periodic forcing: E oscillates by 9 % within each period T = 1
    # (as in the paper's series 1), sampled 10 times per period. Every 10-record window then has
    # a relative sd of 0.09/sqrt(2) = 6.4 % > 5 %: the raw rule never declares it steady. The
    # period means cancel the oscillation (10 equally spaced samples of a sine sum to zero), so
    # the period rule finds the relaxation's end as above (t = 10 ln(80) = 43.8, within the
    # 10-period window), at the first record of a period.
    rng = np.random.default_rng(3)
    t = np.round(np.arange(0.0, 300.0, 0.1), 10)
    e = (1 + 4 * np.exp(-t / 10)) * (1 + 0.09 * np.sin(2 * np.pi * t)) + 0.005 * rng.standard_normal(t.size)
    assert stats.steady_start(t, e) is None
    i = stats.steady_start(t, e, period=1.0)
    assert i is not None
    assert 30 <= t[i] <= 50
    assert abs(t[i] - round(t[i])) < 1e-9, "the steady state starts with a period"
    s = stats.summarize({"t": t, "energy": e, "dispersion": np.ones_like(t), "collisions": t}, 10, period=1.0)
    assert s.steady and s.steady_from == t[i]
    # The oscillation averages out of E's steady mean (E -> 1): within 3 se of 1.
    assert abs(s.energy.mean - 1.0) < 3 * s.energy.se + 1e-3
    with pytest.raises(ValueError, match="period = 0"):
        stats.steady_start(t, e, period=0.0)
    with pytest.raises(ValueError, match="non-decreasing"):
        stats.steady_start(t[::-1], e, period=1.0)
    # Fewer than 2 * window whole periods: never steady.
    assert stats.steady_start(t[:150], e[:150], period=1.0) is None


def test_summarize_rates_and_fallback() -> None:
    t = np.arange(0.0, 101.0)
    series = {
        "t": t,
        "energy": np.ones_like(t),
        "dispersion": np.full_like(t, 2.0),
        "collisions": 50.0 * t,  # 50 collisions per unit time among 10 particles
    }
    s = stats.summarize(series, 10)
    assert s.steady and s.steady_from == 0.0
    assert s.collision_rate == pytest.approx(5.0, rel=1e-12)
    assert s.dispersion.mean == 2.0
    row = s.as_row()
    assert row["dispersion"] == 2.0 and row["dispersion_se"] == 0.0
    drifting = dict(series, energy=1 + t)
    s2 = stats.summarize(drifting, 10)
    assert not s2.steady and np.isnan(s2.steady_from) and s2.records == 51


def test_regime_uses_three_standard_errors() -> None:
    assert stats.regime(1.31, 0.1) == "clustered"
    assert stats.regime(1.29, 0.1) == "homogeneous"
    assert stats.regime(0.69, 0.1) == "sub-Poisson"
    assert stats.regime(float("nan"), 0.1) == "undetermined"


def test_phase_profile_recovers_a_periodic_statistic_and_names_its_averages() -> None:
    # x = f(phase) exactly, records at 10 fixed phases of T = 2 from t = 0 to 60: every bin is
    # f at its phase to round-off, the uniform average is the mean of the ten values and the
    # stroboscopic value is f(0) = 4 (docs/model.md 7.1).
    def f(s: np.ndarray) -> np.ndarray:
        return 1 + 3 * np.exp(-s / 0.02) + 0.2 * np.sin(2 * np.pi * s)

    period = 2.0
    t = np.arange(301) * period / 10
    x = f((t / period) % 1.0)
    series = {"t": t, "energy": np.ones_like(t), "dispersion": x, "collisions": np.zeros_like(t)}
    p = stats.phase_profile(series, period)
    assert p.mean.shape == (10,) and p.periods == 30 and p.start == 0.0
    np.testing.assert_allclose(p.mean, f(np.arange(10) / 10), atol=1e-12)
    assert p.uniform.mean == pytest.approx(f(np.arange(10) / 10).mean(), abs=1e-12)
    assert p.stroboscopic.mean == pytest.approx(4.0, abs=1e-12)
    # summarize with the period reports the same two numbers, each under its own name.
    s = stats.summarize(series, 10, period=period)
    assert s.dispersion == p.uniform and s.dispersion_stroboscopic == p.stroboscopic and s.periods == 30
    row = s.as_row()
    assert row["dispersion_stroboscopic"] == pytest.approx(4.0) and "dispersion_stroboscopic_se" in row
    plain = stats.summarize(series, 10).as_row()
    assert np.isnan(plain["dispersion_stroboscopic"]) and plain["periods"] == 0
    # Another phase, coarser bins.
    half = stats.phase_profile(series, period, bins=2, strobe_phase=0.5)
    assert half.mean.shape == (2,) and half.strobe_phase == 0.5


def test_phase_profile_refuses_bad_arguments_with_their_names() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    series = {"t": t, "energy": np.ones_like(t), "dispersion": np.ones_like(t)}
    with pytest.raises(ValueError, match="key = 'temperature'"):
        stats.phase_profile(series, 1.0, key="temperature")
    with pytest.raises(ValueError, match="bins = 0"):
        stats.phase_profile(series, 1.0, bins=0)
    with pytest.raises(ValueError, match="strobe_phase"):
        stats.phase_profile(series, 1.0, strobe_phase=1.0)
    with pytest.raises(ValueError, match="period"):
        stats.phase_profile(series, -1.0)
    with pytest.raises(ValueError, match="no whole period"):
        stats.phase_profile(series, 100.0)


def test_a_default_run_of_a_sine_flow_summarizes_by_phase() -> None:
    import sandstir

    sim = sandstir.Simulation("paper/fig1d", run__t_end=2.0)
    sim.run()
    period = sim.timescales["period"]
    phases = sim.plan["record_phases"]
    assert sim.plan["steps_per_period"] is not None and phases is not None and phases >= 10
    s = stats.summarize(sim.series, sim.n, period=period)
    assert s.periods > 0 and s.dispersion_stroboscopic is not None
    p = stats.phase_profile(sim.series, period)
    assert p.mean.shape == (phases,) and p.uniform == s.dispersion
