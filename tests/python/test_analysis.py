"""Box counting, P(m), the index of dispersion and Lyapunov exponents."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import sandstir

from conftest import small_scene


def test_box_counts_match_numpy(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    sim.run(0.3)
    counts = sim.box_counts()
    assert counts.dtype == np.uint32 and counts.sum() == sim.n
    ky, kx = counts.shape
    assert kx * ky == round(sim.n / 5)  # analysis.per_box = 5
    ix = np.floor(sim.x * kx).astype(int)
    iy = np.floor(sim.y * ky).astype(int)
    expected = np.zeros((ky, kx), dtype=np.uint32)
    np.add.at(expected, (iy, ix), 1)
    np.testing.assert_array_equal(counts, expected)
    assert sim.box_counts(per_box=20).size == 10


def test_dispersion_matches_its_definition(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    sim.run(0.3)
    counts = sim.box_counts().ravel().astype(float)
    m, n = counts.size, counts.sum()
    mbar = n / m
    d = sim.dispersion()
    assert d.d == pytest.approx(np.sum((counts - mbar) ** 2) / ((m - 1) * mbar), rel=1e-12)
    assert d.mean_null == 1.0 and d.boxes == m and d.mean_per_box == mbar
    assert d.sd_null == pytest.approx(np.sqrt(2 * (1 - 1 / n) / (m - 1)), rel=1e-12)
    assert 0.0 <= d.p_value <= 1.0 and d.ln_p_value <= 0.0
    assert d.z == pytest.approx((d.d - 1) / d.sd_null)
    assert sim.series["dispersion"][-1] == pytest.approx(d.d)
    assert "Dispersion(d=" in repr(d)


def test_dispersion_tells_clusters_from_uniform(scene: dict[str, Any]) -> None:
    # The tolerance bites: a uniform state is within a few sd of 1, a clustered one is not.
    sim = sandstir.Simulation(scene, particles__count=5000)
    rng = np.random.default_rng(1)
    sim.set_state(rng.random((5000, 2)), np.zeros((5000, 2)))
    uniform = sim.dispersion()
    assert abs(uniform.z) < 5 and uniform.p_value > 1e-6
    sim.set_state(0.1 * rng.random((5000, 2)), np.zeros((5000, 2)))
    clustered = sim.dispersion()
    assert clustered.z > 100 and clustered.p_value < 1e-100


def test_pm(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    h = sim.pm()
    counts = sim.box_counts().ravel()
    np.testing.assert_array_equal(h.m, np.arange(counts.max() + 1))
    np.testing.assert_array_equal(h.boxes_with, np.bincount(counts))
    assert h.fraction.sum() == pytest.approx(1.0)
    assert h.boxes == counts.size and h.particles == sim.n
    assert h.poisson[0] == pytest.approx(np.exp(-h.mean_per_box))
    assert h.binomial.shape == h.poisson.shape == h.fraction.shape
    assert h.kl_poisson >= 0 and "Histogram(" in repr(h)


def test_analysis_parameter_errors(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(sandstir.ParameterError, match="per_box"):
            sim.box_counts(per_box=bad)
    with pytest.raises(sandstir.ParameterError):
        sim.dispersion(per_box=sim.n)  # a single box: D divides by M - 1


def test_lyapunov_of_tracers_matches_the_paper_fit() -> None:
    # Tracers in the sine flow with alpha = 1 (paper convention: alpha' = pi alpha):
    # lambda T = 1.96 ln(3.35 pi) (docs/model.md 2). The fit is empirical: allow 5 %.
    scene = small_scene(drag={"tau": 0.0}, collisions={"model": "none"})
    lam, err = sandstir.lyapunov(scene, particles=40, periods=100, seed=2)
    fit = 1.96 * np.log(3.35 * np.pi)
    assert err > 0 and err < 0.05 * lam
    assert lam == pytest.approx(fit, rel=0.05)
    assert sandstir.lyapunov(scene, particles=40, periods=100, seed=2) == (lam, err)
    assert sandstir.lyapunov(scene, particles=40, periods=100, seed=3) != (lam, err)


def test_lyapunov_of_inertial_particles_and_overrides() -> None:
    lam, err = sandstir.lyapunov("paper/fig3c", particles=8, periods=20, drag__tau=1.0)
    assert np.isfinite(lam) and err > 0
    # Collisions are ignored: the scene's collision section makes no difference.
    again = sandstir.lyapunov("paper/fig3c", {"collisions.restitution": 0.1}, particles=8, periods=20, drag__tau=1.0)
    assert again == (lam, err)


def test_lyapunov_errors() -> None:
    still = small_scene(flow={"kind": "still"}, drag={"tau": 0.0})
    with pytest.raises(sandstir.ParameterError, match="flow periods"):
        sandstir.lyapunov(still)
    with pytest.raises(sandstir.ParameterError, match="particles"):
        sandstir.lyapunov("paper/fig1a", particles=1, drag__tau=0.0)
    with pytest.raises(sandstir.ParameterError, match="particles"):
        sandstir.lyapunov("paper/fig1a", particles=10**12, drag__tau=0.0)
    with pytest.raises(sandstir.ParameterError, match="periods"):
        sandstir.lyapunov("paper/fig1a", periods=0, drag__tau=0.0)
    with pytest.raises(sandstir.ParameterError, match="dt"):
        sandstir.lyapunov("paper/fig1a", dt=-1.0)
    with pytest.raises(sandstir.ParameterError, match="tau"):
        sandstir.lyapunov("paper/fig1a", drag__tau=float("inf"))


def test_converge_reports_every_statistic_and_a_verdict() -> None:
    # A short collisional scene (200 grains, t_end = 10, 10 periods) at dt and dt/2, 2 seeds:
    # the structure of the report and its internal consistency (each z is the difference over
    # the combined error of the two values it compares; agrees means z < 2).
    scene = small_scene(run={"t_end": 10.0, "seed": 1})
    r = sandstir.converge(scene, seeds=2)
    assert [v["name"] for v in r["variants"]] == ["reference", "dt/2"]
    ref, half = r["variants"]
    assert half["dt"] == pytest.approx(ref["dt"] / 2, rel=1e-12)
    assert r["seeds"] == [1, 2] and r["period"] == 1.0
    assert set(r["statistics"]) >= {"D", "E", "slip T", "D stroboscopic", "collision rate"}
    for c in r["comparisons"]:
        a = ref["values"][c["statistic"]]
        b = next(v for v in r["variants"] if v["name"] == c["variant"])["values"][c["statistic"]]
        assert c["z"] == pytest.approx(abs(b[0] - a[0]) / np.hypot(a[1], b[1]), rel=1e-9)
        assert c["agrees"] == (c["z"] < 2)
    assert r["converged"] == all(c["agrees"] for c in r["comparisons"])
    assert len(ref["seed_means"]["D"]) == 2
    assert 0 < r["false_alarm"] < 1


def test_converge_errors() -> None:
    with pytest.raises(sandstir.ParameterError, match="seeds"):
        sandstir.converge(small_scene(), seeds=0)
    with pytest.raises(sandstir.InconsistentError, match="cells"):
        sandstir.converge(small_scene(), seeds=1, cells=True)
    with pytest.raises(sandstir.ParameterError, match="restitution"):
        sandstir.converge(small_scene(), {"collisions.restitution": 2.0}, seeds=1)
