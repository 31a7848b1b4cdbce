"""examples/turbulence.py: its Navier-Stokes solver against exact results, the script end to end,
and its field file as sandstir reads it (docs/gridded.md)."""

from __future__ import annotations

import importlib.util
import math
import os
import pathlib
import subprocess
import sys
import warnings
from types import ModuleType

import numpy as np
import pytest

from conftest import HANG_GUARD

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "examples" / "turbulence.py"
EPS = np.finfo(np.float64).eps


def load() -> ModuleType:
    spec = importlib.util.spec_from_file_location("turbulence_example", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["turbulence_example"] = mod
    spec.loader.exec_module(mod)
    return mod


ns = load()


@pytest.mark.parametrize("dt", [0.01, 0.5])
def test_a_single_mode_vortex_decays_exactly(dt: float) -> None:
    # psi = sin(kx) sin(ky)/k has omega = 2 k^2 psi: u . grad omega = 0 exactly, so with the
    # forcing off omega(t) = omega(0) exp(-(2 nu k^2 + mu) t). The integrating factor applies
    # that exponential exactly whatever dt (dt = 0.5 is 1.6 decay times 1/(2 nu k^2 + mu) of the
    # mode, where explicit RK4 would be off by ~1.6^5/120 = 9 % per step), and RK4 acts only on
    # the advection term, which is round-off. So the error is rounding alone: each step rounds
    # the product by the exponential (~eps relative),
    # and the pseudo-spectral advection, a few FFTs of relative error ~ eps log2(n) each of
    # |u| |grad omega| ~ k A |omega|, adds ~ eps k A log2(n) per unit time. Bound: 10 eps
    # (steps + k A t log2 n), the 10 for the constants of the FFT error bound. Measured: 25 and
    # 6 eps at dt = 0.01 and 0.5, against bounds of 1800 and 840 eps (38 eps at dt = 1e-3, 1000
    # steps, against 11000). (A much
    # faster decay would not do: the rounding noise of the initial field in the slowest modes
    # grows against the signal as exp((rate - slowest rate) t).)
    g = ns.Grid(32)
    m, nu, mu, amp = 2, 1e-2, 0.1, 1.3
    k = 2 * math.pi * m
    solver = ns.Solver(g, ns.Physics(nu=nu, drag=mu, power=0.0))
    w0 = ns.single_mode(g, m, amp)
    t_end = 1.0
    steps = int(round(t_end / dt))
    w = w0
    for _ in range(steps):
        w = solver.step(w, dt)
    exact = g.to_grid(w0) * math.exp(-(2 * nu * k * k + mu) * t_end)
    got = g.to_grid(w)
    err = float(np.max(np.abs(got - exact)) / np.max(np.abs(exact)))
    bound = 10 * EPS * (steps + k * amp * t_end * math.log2(g.n))
    assert err <= bound, (err, bound)
    # The advection of the vortex is round-off of |u| |grad omega| = 2 k^2 A^2: at most ~eps
    # log2(n) per FFT (measured 6.4 eps at n = 32).
    adv = float(np.max(np.abs(g.to_grid(g.advection(w0)))))
    assert adv <= 10 * EPS * math.log2(g.n) * 2 * k * k * amp * amp, adv


def test_the_forcing_injects_its_power_and_advection_conserves_energy() -> None:
    # Without viscosity and drag, the dealiased (Galerkin) advection keeps E = <|u|^2>/2 and the
    # forcing adds epsilon per unit time by construction, so E(t) = E(0) + epsilon t exactly
    # in the semi-discrete system; what is left is RK4's error, of order p >= 4 in dt. From a
    # run at dt/2: |err(dt)| = |E_dt - E_dt/2| / (1 - 2^-p) <= 16/15 of the difference, and
    # |err(dt/2)| <= 1/15 of it; the factor 2 allows the next term, 1e3 eps the rounding of
    # the energy sums. Measured: err = -1.8e-6 at dt (CFL 0.7, 39 steps) and -5.0e-8 at dt/2
    # (a ratio of 36: the energy error of RK4 on this nearly skew system is of order 5).
    g = ns.Grid(32)
    phys = ns.Physics(nu=0.0, drag=0.0, power=0.5, band=(3.0, 5.0))
    rng = np.random.default_rng(3)
    w0 = ns.random_field(g, rng, 0.5, (1.0, 8.0))
    e0 = g.energy(w0)
    t_end = 0.2

    def energy_at(dt: float) -> float:
        solver = ns.Solver(g, phys)
        w = w0
        for _ in range(int(round(t_end / dt))):
            w = solver.step(w, dt)
        return float(g.energy(w))

    dt = ns.Solver(g, phys).stable_dt(w0, 0.7)
    dt = t_end / math.ceil(t_end / dt)
    e1, e2 = energy_at(dt), energy_at(dt / 2)
    want = e0 + phys.power * t_end
    richardson = abs(e1 - e2) * 16 / 15
    floor = 1e3 * EPS * want
    assert abs(e1 - want) <= 2 * richardson + floor, (e1 - want, richardson)
    assert abs(e2 - want) <= 2 * richardson / 16 + floor, (e2 - want, richardson)
    # And the injection is not a no-op: the energy grew by epsilon t (0.1), not by zero.
    assert abs((e2 - e0) / (phys.power * t_end) - 1) < 1e-5


def test_the_time_scheme_is_fourth_order() -> None:
    # A forced, viscous, turbulent field: halving dt divides the error of the state at t_end
    # (against a run at dt/16) by 2^4 = 16 for RK4 (the integrating factor keeps the order; the
    # forcing's normalisation is smooth in the state). Measured ratios 15.6 to 16.8 (seeds 5,
    # 6, 7); the bounds [12, 20] allow the next term of the error expansion at CFL 0.7.
    g = ns.Grid(32)
    phys = ns.Physics(nu=4e-3, drag=0.3, power=0.3, band=(3.0, 5.0))
    w0 = ns.random_field(g, np.random.default_rng(5), 0.4, (1.0, 8.0))
    t_end = 0.1

    def state(steps: int) -> np.ndarray:
        solver = ns.Solver(g, phys)
        w = w0
        for _ in range(steps):
            w = solver.step(w, t_end / steps)
        return g.to_grid(w)

    base = max(2, math.ceil(t_end / ns.Solver(g, phys).stable_dt(w0, 0.7)))
    ref = state(16 * base)
    e = [float(np.max(np.abs(state(s) - ref))) for s in (base, 2 * base)]
    ratio = e[0] / e[1]
    assert 12 < ratio < 20, (e, ratio)


def test_the_energy_budget_closes() -> None:
    # With everything on (advection, forcing, viscosity, drag) the dealiased system obeys
    # dE/dt = epsilon - 2 mu E - 2 nu Z exactly: advection only moves energy between modes. So
    # r = E(T) - E(0) - epsilon T + int_0^T (2 mu E + 2 nu Z) dt, the integral by Simpson's rule
    # over the steps, holds only RK4's and Simpson's errors, both O(dt^4): a wrong coefficient
    # (a factor 2 in the forcing, a drag left out) would leave a part that does not shrink.
    # If r = c dt^p with p >= 4, then |r(dt)| = |r(dt) - r(dt/2)| / (1 - 2^-p) <= 16/15 of the
    # difference; the factor 2 allows the next term. Measured: r = -5.2e-7 at dt (32 steps,
    # CFL 0.7), -1.4e-8 at dt/2 (E changes by -0.095).
    g = ns.Grid(32)
    phys = ns.default_physics(32, 1.0)
    w0 = ns.random_field(g, np.random.default_rng(7), 0.4, (1.0, 8.0))
    t_end = 0.2

    def residual(steps: int) -> float:
        solver = ns.Solver(g, phys)
        w, dt = w0, t_end / steps
        e, z = [g.energy(w)], [g.enstrophy(w)]
        for _ in range(steps):
            w = solver.step(w, dt)
            e.append(g.energy(w))
            z.append(g.enstrophy(w))
        sink = 2 * phys.drag * np.array(e) + 2 * phys.nu * np.array(z)
        integral = dt / 3 * (sink[0] + sink[-1] + 4 * sink[1:-1:2].sum() + 2 * sink[2:-1:2].sum())
        return float(e[-1] - e[0] - phys.power * t_end + integral)

    steps = 2 * math.ceil(t_end / ns.Solver(g, phys).stable_dt(w0, 0.7) / 2)  # even, for Simpson
    r1, r2 = residual(steps), residual(2 * steps)
    floor = 1e3 * EPS * phys.power * t_end
    assert abs(r1) <= 2 * 16 / 15 * abs(r1 - r2) + floor, (r1, r2)
    assert abs(r2) <= abs(r1) / 8 + floor, (r1, r2)  # at least third order


def run_script(tmp: pathlib.Path) -> str:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="error")
    args = [sys.executable, str(SCRIPT), "--out", str(tmp / "pictures"), "--field", str(tmp / "turbulence.h5"),
            "--n", "32", "--t-end", "0.5", "--frame-dt", "0.05", "--spin-up", "0.5", "--count", "200", "--checks"]
    result = subprocess.run(args, cwd=tmp, env=env, capture_output=True, text=True, timeout=HANG_GUARD, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[pathlib.Path, str]:
    tmp = tmp_path_factory.mktemp("turbulence")
    return tmp, run_script(tmp)


@pytest.mark.examples
def test_the_script_runs_end_to_end(small_run: tuple[pathlib.Path, str]) -> None:
    tmp, out = small_run
    assert "wrote" in out and "mean D over the second half" in out
    assert "blends at mid-interval" in out and "hermite" in out
    for check in ("frames every 0.025", "frames every 0.1", "linear blends in time", "seed 3"):
        assert f"check, {check}: mean D" in out, check
    for label in ("inelastic grains", "elastic grains", "without collisions", "tracers"):
        assert label in out
    for name in ("vorticity.png", "dispersion.png", "solver.png"):
        assert (tmp / "pictures" / name).stat().st_size > 1000, name


@pytest.mark.examples
def test_sandstir_reads_the_field_file(small_run: tuple[pathlib.Path, str]) -> None:
    import h5py

    import sandstir

    tmp, _ = small_run
    path = tmp / "turbulence.h5"
    with h5py.File(path, "r") as f:
        psi, x, y, t = (np.array(f[k]) for k in ("psi", "x", "y", "time"))
    # 0.5 / 0.05 intervals: 11 frames of 32 x 32, the grid without its repeated end point.
    assert psi.shape == (11, 32, 32) and psi.dtype == np.float64
    assert x[0] == 0 and abs(x[-1] + x[1] - 1.0) < 1e-15 and np.array_equal(x, y)
    assert abs(t[-1] - 0.5) < 1e-12
    if hasattr(sandstir, "GriddedFlow"):
        field = sandstir.GriddedFlow.read(path)
        assert tuple(field.shape) == (11, 32, 32)
        # The same arrays handed over in memory are the same field, bit for bit.
        same = sandstir.GriddedFlow(x=x, y=y, psi=psi, times=t)
        assert same.checksum == field.checksum and len(field.checksum) == 16
    # Either way the scene runs on it to its last frame, and not past it. (So few grains make
    # the plan warn that the neighbourhood radius exceeds the mean free path; not checked here.)
    scene = str(SCRIPT.with_name("turbulence.toml"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sandstir.SandstirWarning)
        sim = sandstir.Simulation(scene, {"flow.file": str(path), "run.t_end": 0.5, "particles.count": 100})
        sim.run()
        assert abs(sim.t - 0.5) < 1e-12
        with pytest.raises(sandstir.ParameterError, match="past the field's last frame"):
            sandstir.Simulation(scene, {"flow.file": str(path), "run.t_end": 0.6, "particles.count": 100})
