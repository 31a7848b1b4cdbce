"""Grains in forced two-dimensional turbulence: a gridded flow made by a small spectral solver.

The script has three parts (docs/gridded.md):

1. A pseudo-spectral solver of the 2D Navier-Stokes equations in vorticity form on the periodic
   square [0, L)^2 (L = the scene's box length),

       d omega/dt + u . grad omega = nu lap omega - mu omega + f,    omega = -lap psi,
       u = d psi/dy,  v = -d psi/dx        (sandstir's sign convention for psi),

   with the 2/3 rule against aliasing, an integrating factor that treats viscosity and linear
   drag exactly, classical RK4 for the rest, a time step from an advective CFL number, and a
   forcing that injects a fixed power epsilon into the modes of a wavenumber band. It spins the
   flow up to a statistically steady state, then records psi every ``--frame-dt`` and writes
   the frames as a field file (``psi`` (time, y, x), ``x``, ``y``, ``time``: the layout of
   ``flow.kind = "gridded"``).
2. The scene ``examples/turbulence.toml`` (inelastic grains, r = 0.6, tau = 0.1, the paper's
   collision scheme) run in that field, and three references in the same field: the same
   grains colliding elastically, without collisions, and tracers.
3. Pictures in ``--out``: ``vorticity.png`` (the vorticity with the grains and the tracers on
   top at three times), ``dispersion.png`` (the index of dispersion D against time for the four
   runs) and ``solver.png`` (the flow's energy and enstrophy against time, and its spectrum).

    python examples/turbulence.py [--out docs/images/turbulence] [--field examples/turbulence.h5]
        [--n 128] [--t-end 4] [--frame-dt 0.01] [--spin-up 3] [--count N] [--seed S] [--checks]

The field file goes beside the scene by default, so ``sandstir run examples/turbulence.toml``
works after the script. ``--n``, ``--t-end``, ``--frame-dt``, ``--spin-up`` and ``--count``
shrink the run (the test suite runs it in a few seconds); ``--seed`` picks another flow.
``--checks`` runs the scene's grains five more times: on frames at half and at twice the
interval, with linear blends in time, and with two other seeds. The solver's functions import
without sandstir or matplotlib (tests/python/test_turbulence_example.py checks them against
exact results).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

Real = NDArray[np.float64]
Spectrum = NDArray[np.complex128]

HERE = Path(__file__).resolve().parent
SCENE = HERE / "turbulence.toml"


class Grid:
    """The periodic square [0, L)^2 sampled on n x n nodes, and its Fourier modes.

    Fields on the grid are (y, x) arrays, row j at y = j h, as the field file stores them;
    spectra are their real FFTs along x, complex (n, n/2 + 1) arrays. ``mode`` is |m| for the
    integer wave vector m = k L / (2 pi).
    """

    def __init__(self, n: int, length: float = 1.0) -> None:
        if n < 8 or n % 2:
            raise ValueError(f"n = {n}: the grid needs an even number of nodes, at least 8")
        self.n, self.length = n, length
        self.h = length / n
        self.nodes: Real = np.arange(n, dtype=np.float64) * self.h
        mx, my = np.meshgrid(np.fft.rfftfreq(n, 1.0 / n), np.fft.fftfreq(n, 1.0 / n))
        q = 2.0 * math.pi / length
        self.kx: Real = q * mx
        self.ky: Real = q * my
        self.k2: Real = self.kx**2 + self.ky**2
        self.inv_k2: Real = np.divide(1.0, self.k2, out=np.zeros_like(self.k2), where=self.k2 > 0)
        self.mode: Real = np.hypot(mx, my)
        # 2/3 rule: a product of two modes with |m| < n/3 folds back, if at all, outside them.
        self.dealias: Real = ((np.abs(mx) < n / 3) & (np.abs(my) < n / 3)).astype(np.float64)
        # The real FFT keeps half the plane: columns 0 < m_x < n/2 stand for two modes each.
        w = np.full(mx.shape[1], 2.0)
        w[0] = w[-1] = 1.0
        self._weight: Real = np.broadcast_to(w, mx.shape) / float(n) ** 4
        # From omega to (u, v), dealiased; and the derivatives of Basdevant's form of the
        # advection (below).
        d = self.dealias
        self._to_uv = np.stack([1j * self.ky * self.inv_k2 * d, -1j * self.kx * self.inv_k2 * d])
        self._dxy: Real = self.kx * self.ky * d
        self._dxx_yy: Real = (self.kx**2 - self.ky**2) * d

    def to_grid(self, f_hat: Spectrum) -> Real:
        out: Real = np.fft.irfft2(f_hat)
        return out

    def to_spectral(self, f: Real) -> Spectrum:
        out: Spectrum = np.fft.rfft2(f)
        return out

    def mean_square(self, f_hat: Spectrum) -> float:
        """<f^2> over the box (Parseval)."""
        return float(np.sum(self._weight * (f_hat.real**2 + f_hat.imag**2)))

    def psi(self, w_hat: Spectrum) -> Real:
        """The streamfunction psi (zero mean) of the vorticity omega = -lap psi."""
        return self.to_grid(w_hat * self.inv_k2)

    def velocity(self, w_hat: Spectrum) -> tuple[Real, Real]:
        """u = d psi/dy, v = -d psi/dx."""
        p = w_hat * self.inv_k2
        return self.to_grid(1j * self.ky * p), self.to_grid(-1j * self.kx * p)

    def energy(self, w_hat: Spectrum) -> float:
        """E = <|u|^2>/2."""
        return 0.5 * self.mean_square(w_hat * np.sqrt(self.inv_k2))

    def enstrophy(self, w_hat: Spectrum) -> float:
        """Z = <omega^2>/2."""
        return 0.5 * self.mean_square(w_hat)

    def spectrum(self, w_hat: Spectrum) -> tuple[Real, Real]:
        """Shell-summed energy spectrum: (m, E(m)) for the integer shells m = 1 .. n/2; the sum
        over m is E."""
        shell = np.rint(self.mode).astype(np.int64).ravel()
        e = self._weight * (w_hat.real**2 + w_hat.imag**2) * self.inv_k2 * 0.5
        per = np.bincount(shell, weights=e.ravel(), minlength=self.n // 2 + 1).astype(np.float64)
        return np.arange(1, self.n // 2 + 1, dtype=np.float64), per[1 : self.n // 2 + 1]

    def advection(self, w_hat: Spectrum) -> Spectrum:
        """-(u . grad omega), dealiased, in Basdevant's form for 2D incompressible flow,

            u . grad omega = d2/dxdy (v^2 - u^2) + (d2/dx2 - d2/dy2) (u v),

        which needs two inverse FFTs (u, v) and two forward ones (v^2 - u^2, u v) instead of the
        five of the advective form; it is the same truncated product, to rounding."""
        u, v = np.fft.irfft2(self._to_uv * w_hat)
        a, b = np.fft.rfft2(np.stack([v * v - u * u, u * v]))
        out: Spectrum = self._dxy * a + self._dxx_yy * b
        return out


@dataclass(frozen=True)
class Physics:
    """Coefficients of the vorticity equation (box lengths and scene time units)."""

    nu: float
    """Kinematic viscosity nu (L^2/time)."""
    drag: float = 0.0
    """Linear drag mu (1/time): the bottom friction that takes the energy of the inverse cascade."""
    power: float = 0.0
    """Power epsilon injected per unit area (L^2/time^3); 0 switches the forcing off."""
    band: tuple[float, float] = (3.0, 5.0)
    """Forced shells: modes with band[0] <= |m| < band[1] (m = k L / 2 pi)."""


class Solver:
    """Integrating-factor RK4 for d omega/dt = A(omega) + F(omega) + (-nu k^2 - mu) omega.

    The linear part is integrated exactly (so a mode without advection and forcing decays as
    exp(-(nu k^2 + mu) t) to rounding, whatever the step), the rest with the classical
    fourth-order Runge-Kutta weights.
    """

    def __init__(self, grid: Grid, physics: Physics) -> None:
        self.grid, self.physics = grid, physics
        self.linear: Real = -physics.nu * grid.k2 - physics.drag
        lo, hi = physics.band
        self.forced: Real = ((grid.mode >= lo) & (grid.mode < hi) & (grid.dealias > 0)).astype(np.float64)
        if physics.power > 0 and not self.forced.any():
            raise ValueError(f"the forcing band {physics.band} holds no resolved mode on a {grid.n}^2 grid")
        self._dt = math.nan
        self._half: Real = np.ones(1)
        self._full: Real = np.ones(1)

    def forcing(self, w_hat: Spectrum) -> Spectrum:
        """Feeds the forced modes along themselves, f = epsilon omega_b / (2 E_b), so that the
        energy input sum Re(u_b^* f_u) is exactly epsilon (E_b: the energy in the band)."""
        w_b = w_hat * self.forced
        e_b = self.grid.energy(w_b)
        if self.physics.power == 0.0 or e_b == 0.0:
            return np.zeros_like(w_hat)
        out: Spectrum = (self.physics.power / (2.0 * e_b)) * w_b
        return out

    def tendency(self, w_hat: Spectrum) -> Spectrum:
        return self.grid.advection(w_hat) + self.forcing(w_hat)

    def step(self, w_hat: Spectrum, dt: float) -> Spectrum:
        if dt != self._dt:
            self._dt = dt
            self._half = np.exp(0.5 * dt * self.linear)
            self._full = np.exp(dt * self.linear)
        e1, e2 = self._full, self._half
        a = self.tendency(w_hat)
        b = self.tendency(e2 * (w_hat + 0.5 * dt * a))
        c = self.tendency(e2 * w_hat + 0.5 * dt * b)
        d = self.tendency(e1 * w_hat + dt * (e2 * c))
        out: Spectrum = e1 * w_hat + (dt / 6.0) * (e1 * a + 2.0 * e2 * (b + c) + d)
        return out

    def stable_dt(self, w_hat: Spectrum, cfl: float) -> float:
        """dt with dt (max|u| + max|v|) / h = cfl. RK4 on the spectral advection operator is
        stable up to about 1.35 (2.83 over the largest kept k h = 2 pi/3)."""
        u, v = self.grid.velocity(w_hat)
        speed = float(np.max(np.abs(u)) + np.max(np.abs(v)))
        return math.inf if speed == 0.0 else cfl * self.grid.h / speed

    def advance(self, w_hat: Spectrum, duration: float, cfl: float) -> tuple[Spectrum, int]:
        """Steps through exactly ``duration`` with equal steps no longer than the CFL step at the
        start; returns the field and the step count."""
        steps = max(1, math.ceil(duration / self.stable_dt(w_hat, cfl)))
        dt = duration / steps
        for _ in range(steps):
            w_hat = self.step(w_hat, dt)
        return w_hat, steps


def random_field(grid: Grid, rng: np.random.Generator, energy: float, band: tuple[float, float]) -> Spectrum:
    """Gaussian random vorticity in the shells band[0] <= |m| < band[1], scaled to ``energy``."""
    sel = (grid.mode >= band[0]) & (grid.mode < band[1]) & (grid.dealias > 0)
    w_hat = grid.to_spectral(rng.standard_normal((grid.n, grid.n))) * sel
    out: Spectrum = w_hat * math.sqrt(energy / grid.energy(w_hat))
    return out


def single_mode(grid: Grid, m: int, amplitude: float = 1.0) -> Spectrum:
    """The cellular (Taylor-Green) vortex psi = A sin(k x) sin(k y)/k, k = 2 pi m/L: omega = 2 k^2
    psi is a function of psi, so u . grad omega vanishes and only nu and mu act on it."""
    k = 2.0 * math.pi * m / grid.length
    x = grid.nodes
    psi = amplitude * np.sin(k * x)[None, :] * np.sin(k * x)[:, None] / k
    return grid.to_spectral(2.0 * k * k * psi)


def default_physics(n: int, length: float) -> Physics:
    """The flow of docs/gridded.md: the power epsilon = 0.3 fed into the shells 3 <= |m| < 5,
    drag mu = 0.3, viscosity nu = 1.5e-4 on 128^2 nodes of the unit box (rms speed about 0.9,
    rms vorticity about 17). nu grows as (128/n)^2 on coarser grids, so that viscosity takes over
    at the same fraction of the resolved shells. For a box of side L, nu and epsilon scale as
    L^2: the flow is the same in units of L, with the same time scales."""
    return Physics(nu=1.5e-4 * (128.0 / n) ** 2 * length**2, drag=0.3, power=0.3 * length**2, band=(3.0, 5.0))


@dataclass
class Run:
    """A recorded flow: psi frames (time, y, x), their times, and the solver's diagnostics."""

    grid: Grid
    physics: Physics
    times: Real
    psi: Real
    history: dict[str, Real]
    spectrum: tuple[Real, Real]
    steps: int
    seconds: float
    interpolation_error: dict[str, float]
    midpoints: Real | None = None
    """psi at the midpoint of every frame interval (``generate(..., midpoints=True)``)."""

    def fine(self) -> tuple[Real, Real]:
        """Times and psi of the frames with the midpoints between them: half the interval."""
        if self.midpoints is None:
            raise ValueError("the run kept no midpoints: generate(..., midpoints=True)")
        psi = np.empty((2 * len(self.times) - 1, *self.psi.shape[1:]))
        psi[0::2], psi[1::2] = self.psi, self.midpoints
        times: Real = np.arange(psi.shape[0], dtype=np.float64) * (0.5 * float(self.times[1] - self.times[0]))
        return times, psi


def generate(grid: Grid, physics: Physics, *, spin_up: float, span: float, frame_dt: float,
             cfl: float = 0.7, seed: int = 1, checks: int = 12, midpoints: bool = False) -> Run:
    """Spins the flow up from random vorticity for ``spin_up``, then records psi every
    ``frame_dt`` over ``span`` (frames at 0, frame_dt, ..., span, the clock reset to 0 at the
    first). Each frame interval is stepped in two halves, so that the state at its midpoint is
    a solver state: kept when ``midpoints`` is true (the same flow either way), and, over the
    first ``checks`` intervals, compared with linear and Hermite blends of the frames (with
    sandstir's three-point slopes)."""
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    solver = Solver(grid, physics)
    # Start near the expected steady energy, epsilon/(2 mu) less what viscosity takes.
    e0 = 0.8 * physics.power / (2.0 * physics.drag) if physics.drag > 0 else 0.5 * grid.length**2
    w_hat = random_field(grid, rng, e0, (1.0, 6.0))
    hist: dict[str, list[float]] = {"t": [], "energy": [], "enstrophy": []}
    steps = 0

    def note(t: float) -> None:
        hist["t"].append(t)
        hist["energy"].append(grid.energy(w_hat))
        hist["enstrophy"].append(grid.enstrophy(w_hat))

    t = -spin_up
    note(t)
    chunk = 0.1
    while t < -1e-12:
        d = min(chunk, -t)
        w_hat, k = solver.advance(w_hat, d, cfl)
        steps += k
        t += d
        note(t)
    frames = int(round(span / frame_dt))
    if abs(frames * frame_dt - span) > 1e-9 * max(span, 1.0) or frames < 1:
        raise ValueError(f"span {span} is not a whole number of frame intervals {frame_dt}")
    psi = np.empty((frames + 1, grid.n, grid.n))
    mid_psi = np.empty((frames, grid.n, grid.n)) if midpoints else None
    psi[0] = grid.psi(w_hat)
    mids: list[Spectrum] = []
    for f in range(frames):
        w_hat, k1 = solver.advance(w_hat, 0.5 * frame_dt, cfl)
        if f < checks:
            mids.append(w_hat)
        if mid_psi is not None:
            mid_psi[f] = grid.psi(w_hat)
        w_hat, k2 = solver.advance(w_hat, 0.5 * frame_dt, cfl)
        steps += k1 + k2
        psi[f + 1] = grid.psi(w_hat)
        note((f + 1) * frame_dt)
    times: Real = np.arange(frames + 1, dtype=np.float64) * frame_dt
    errors = interpolation_errors(grid, psi, frame_dt, mids)
    return Run(grid, physics, times, psi, {k: np.array(v) for k, v in hist.items()}, grid.spectrum(w_hat),
               steps, time.perf_counter() - start, errors, mid_psi)


def velocity_of_psi(grid: Grid, psi: Real) -> tuple[Real, Real]:
    p = grid.to_spectral(psi)
    return grid.to_grid(1j * grid.ky * p), grid.to_grid(-1j * grid.kx * p)


def interpolation_errors(grid: Grid, psi: Real, dt: float, mids: list[Spectrum]) -> dict[str, float]:
    """Linear and cubic Hermite blends of the frames at the midpoints of the checked intervals
    against the solver's state there: the largest rms error of the velocity over the rms speed,
    and of the vorticity over the rms vorticity (the strain the grains feel). Hermite takes the
    slope at frame k as (F_{k+1} - F_{k-1}) / (2 dt), so it needs frames k - 1 .. k + 2."""
    out: dict[str, list[float]] = {"linear": [], "hermite": [], "linear_vorticity": [], "hermite_vorticity": []}
    for k in range(1, min(len(mids), psi.shape[0] - 2)):
        true_u, true_v = grid.velocity(mids[k])
        true_w = grid.to_grid(mids[k])
        speed = math.sqrt(float(np.mean(true_u**2 + true_v**2)))
        spin = math.sqrt(float(np.mean(true_w**2)))
        s0 = (psi[k + 1] - psi[k - 1]) / (2 * dt)
        s1 = (psi[k + 2] - psi[k]) / (2 * dt)
        mid_lin = 0.5 * (psi[k] + psi[k + 1])
        mid_her = mid_lin + dt / 8.0 * (s0 - s1)
        for name, blend in (("linear", mid_lin), ("hermite", mid_her)):
            u, v = velocity_of_psi(grid, blend)
            w = vorticity_of_psi(grid, blend)
            out[name].append(math.sqrt(float(np.mean((u - true_u) ** 2 + (v - true_v) ** 2))) / speed)
            out[name + "_vorticity"].append(math.sqrt(float(np.mean((w - true_w) ** 2))) / spin)
    if not out["linear"]:
        return {}
    return {**{k: max(v) for k, v in out.items()}, "intervals": float(len(out["linear"]))}


def write_field(path: Path, run: Run) -> None:
    """Writes the frames in the layout of flow.kind = "gridded" (float64 psi (time, y, x) and the
    coordinates x, y, time as dimension scales, so xarray and netCDF readers see named
    dimensions), under a temporary name first."""
    import h5py  # type: ignore[import-untyped, import-not-found, unused-ignore]

    g, p = run.grid, run.physics
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    with h5py.File(tmp, "w") as f:
        f.attrs["Conventions"] = "CF-1.8"
        f.attrs["title"] = "forced 2D turbulence, examples/turbulence.py"
        f.attrs["source"] = (
            f"pseudo-spectral vorticity solver, {g.n}^2 nodes, 2/3 dealiasing, integrating-factor RK4; "
            f"nu = {p.nu:g}, drag mu = {p.drag:g}, power epsilon = {p.power:g}, forced shells {p.band}"
        )
        axes = {}
        for name, values, units, long in (
            ("x", g.nodes, "L", "x, in box lengths"),
            ("y", g.nodes, "L", "y, in box lengths"),
            ("time", run.times, "scene time unit", "time from the first frame"),
        ):
            ds = f.create_dataset(name, data=values)
            ds.attrs["units"] = units
            ds.attrs["long_name"] = long
            ds.make_scale(name)
            axes[name] = ds
        ds = f.create_dataset("psi", data=run.psi, chunks=(1, g.n, g.n))
        ds.attrs["units"] = "L^2 per scene time unit"
        ds.attrs["long_name"] = "streamfunction (u = dpsi/dy, v = -dpsi/dx)"
        for axis, name in enumerate(("time", "y", "x")):
            ds.dims[axis].attach_scale(axes[name])
    os.replace(tmp, path)


def vorticity_of_psi(grid: Grid, psi: Real) -> Real:
    return grid.to_grid(grid.k2 * grid.to_spectral(psi))


# -- grains -----------------------------------------------------------------------------------

def load_scene() -> dict[str, Any]:
    """examples/turbulence.toml as a dict."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib

    with open(SCENE, "rb") as f:
        return tomllib.load(f)


# The scene's grains and three references in the same field: what each changes in the scene.
VARIANTS: list[tuple[str, dict[str, dict[str, Any]]]] = [
    ("inelastic grains, r = 0.6", {}),
    ("elastic grains, r = 1", {"collisions": {"restitution": 1.0}}),
    ("grains without collisions", {"collisions": {"model": "none"}}),
    ("tracers", {"drag": {"tau": 0.0}, "collisions": {"model": "none"}}),
]


def variant(field: Path, t_end: float, count: int | None, changes: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The scene as a dict, on ``field`` (an absolute path, so the dict needs no folder), to
    ``t_end``; a collision model of "none" replaces the whole table (its keys would be unknown)."""
    scene = load_scene()
    scene["flow"]["file"] = str(field.resolve())
    scene["run"]["t_end"] = t_end
    if count is not None:
        scene["particles"]["count"] = count
    for section, values in changes.items():
        if values.get("model") == "none":
            scene[section] = dict(values)
        else:
            scene.setdefault(section, {}).update(values)
    return scene


def run_one(label: str, scene: dict[str, Any], snap_times: list[float]) -> dict[str, Any]:
    """Runs one scene; returns its series, the positions at ``snap_times``, the final index of
    dispersion and the cost."""
    import warnings

    import sandstir

    start = time.perf_counter()
    # The plan's accuracy warnings (e.g. a neighbourhood radius above the mean free path in a
    # shrunk run) are printed, not raised, so the script also runs with -W error.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = sandstir.Simulation(scene)
    for w in caught:
        print(f"{label}: warning: {w.message}")
    snaps = []
    for t in snap_times:
        sim.run(t_end=t)
        snaps.append(np.array(sim.positions))
    sim.run()
    s = sim.series
    d = sim.dispersion()
    res = {"label": label, "t": s["t"], "D": s["dispersion"], "snaps": snaps, "d_final": d, "n": sim.n,
           "per_box": d.mean_per_box, "seconds": time.perf_counter() - start}
    print(f"{label}: N = {sim.n}, dt = {sim.dt:.3g}, {sim.steps} steps, D(t_end) = {d.d:.2f} "
          f"(uniform: 1 +- {d.sd_null:.2f}), {sim.collisions} collisions, {res['seconds']:.1f} s")
    return res


def run_grains(field: Path, run: Run, args: argparse.Namespace, snap_times: list[float]) -> list[dict[str, Any]]:
    """The scene and its references (VARIANTS) in the field file."""
    t_end = float(run.times[-1])
    return [run_one(label, variant(field, t_end, args.count, changes), snap_times) for label, changes in VARIANTS]


def checks(field: Path, run: Run, args: argparse.Namespace, main: dict[str, Any]) -> None:
    """``--checks``: the scene's grains again on frames at half and at twice the interval,
    with linear blends in time, and with two other seeds (which give the scatter of a
    difference in the same flow). Each mean D over the second half is compared with the main
    run's record by record: every run sees the same flow, so the flow's fluctuations cancel."""
    import dataclasses

    t_end = float(run.times[-1])
    m0, se0 = late_mean(main["t"], main["D"], t_end)
    step = float(run.times[1] - run.times[0])
    cases: list[tuple[str, Path, dict[str, dict[str, Any]]]] = []
    if run.midpoints is not None:
        fine = field.with_name(field.stem + "-half" + field.suffix)
        times, psi = run.fine()
        write_field(fine, dataclasses.replace(run, times=times, psi=psi, midpoints=None))
        cases.append((f"frames every {step / 2:g}", fine, {}))
    if (len(run.times) - 1) % 2 == 0:
        coarse = field.with_name(field.stem + "-double" + field.suffix)
        write_field(coarse, dataclasses.replace(run, times=run.times[::2], psi=run.psi[::2], midpoints=None))
        cases.append((f"frames every {2 * step:g}", coarse, {}))
    cases.append(("linear blends in time", field, {"flow": {"time_interpolation": "linear"}}))
    cases += [(f"seed {seed}", field, {"run": {"seed": seed}}) for seed in (2, 3)]
    try:
        for label, path, changes in cases:
            res = run_one(f"check, {label}", variant(path, t_end, args.count, changes), [])
            m, se = late_mean(res["t"], res["D"], t_end)
            diff = np.interp(main["t"], res["t"], res["D"]) - main["D"]
            dm, dse = late_mean(main["t"], diff, t_end)
            print(f"check, {label}: mean D over the second half = {m:.2f} +- {se:.2f} (the scene: {m0:.2f} +- "
                  f"{se0:.2f}); minus the scene's, record by record: {dm:+.2f} +- {dse:.2f}")
    finally:
        for _, path, _ in cases:
            if path != field:
                path.unlink(missing_ok=True)


def late_mean(t: Real, d: Real, t_end: float) -> tuple[float, float]:
    """Mean of D over the second half of the run, with the standard error of 8 blocks."""
    x = d[t >= 0.5 * t_end]
    if len(x) < 8:
        return float(np.mean(x)), math.nan
    blocks = x[: len(x) // 8 * 8].reshape(8, -1).mean(axis=1)
    return float(blocks.mean()), float(blocks.std(ddof=1) / math.sqrt(8))


def preference(grid: Grid, psi: Real, pos: Real) -> float:
    """<omega^2> at the particles over <omega^2> in the box (nearest node): below 1, the
    particles avoid the vortices."""
    w = vorticity_of_psi(grid, psi)
    i = np.floor(pos[:, 0] / grid.h + 0.5).astype(np.int64) % grid.n
    j = np.floor(pos[:, 1] / grid.h + 0.5).astype(np.int64) % grid.n
    return float(np.mean(w[j, i] ** 2) / np.mean(w**2))


# -- pictures ---------------------------------------------------------------------------------

def frame_index(run: Run, t: float) -> int:
    return int(round(t / float(run.times[1] - run.times[0])))


def draw(out: Path, run: Run, results: list[dict[str, Any]], snap_times: list[float]) -> None:
    """vorticity.png, dispersion.png and solver.png (module docs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = run.grid
    L = g.length
    rows = [results[0], results[-1]]  # the scene's grains and the tracers
    fields = [vorticity_of_psi(g, run.psi[frame_index(run, t)]) for t in snap_times]
    wmax = max(float(np.percentile(np.abs(w), 99.5)) for w in fields)
    fig, axes = plt.subplots(2, len(snap_times), figsize=(3.3 * len(snap_times) + 1.0, 6.9), squeeze=False,
                             layout="constrained")
    image = None
    for r, res in enumerate(rows):
        for c, (t, w) in enumerate(zip(snap_times, fields)):
            ax = axes[r, c]
            # Node (i, j) sits at (i h, j h): its pixel is centred there.
            image = ax.imshow(w, origin="lower", cmap="RdBu_r", vmin=-wmax, vmax=wmax, interpolation="nearest",
                              extent=(-0.5 * g.h, L - 0.5 * g.h, -0.5 * g.h, L - 0.5 * g.h))
            p = res["snaps"][c]
            ax.scatter(p[:, 0], p[:, 1], s=0.8, c="k", linewidths=0)
            ax.set(xlim=(0, L), ylim=(0, L), xticks=[0, L / 2, L], yticks=[0, L / 2, L])
            q = preference(g, run.psi[frame_index(run, t)], p)
            ax.set_title(f"{res['label']}, t = {t:g}\n<omega^2> at them / in the box = {q:.2f}", fontsize=8.5)
    assert image is not None
    fig.colorbar(image, ax=axes, label="vorticity omega (1/time)", shrink=0.7)
    path = out / "vorticity.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    print(f"wrote {path}")

    t_end = float(run.times[-1])
    fig, ax = plt.subplots(figsize=(7.0, 4.2), layout="constrained")
    for k, res in enumerate(results):
        m, se = late_mean(res["t"], res["D"], t_end)
        ax.plot(res["t"], res["D"], lw=1.0, color=f"C{k}", label=f"{res['label']}: {m:.2f} +- {se:.2f}")
    sd = results[0]["d_final"].sd_null
    ax.axhspan(1 - 2 * sd, 1 + 2 * sd, color="grey", alpha=0.25, label="uniform points: 1 +- 2 sd")
    ax.set(xlabel="t", ylabel="index of dispersion D", yscale="log",
           title=f"{results[0]['n']} grains, boxes of {results[0]['per_box']:g} on average")
    ax.legend(fontsize=8, title="mean D over the second half", title_fontsize=8)
    path = out / "dispersion.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 3.8), layout="constrained")
    h = run.history
    after = h["t"] >= 0
    for name, label in (("energy", "energy E = <|u|^2>/2"), ("enstrophy", "enstrophy Z = <omega^2>/2")):
        mean = float(h[name][after].mean())
        a1.plot(h["t"], h[name] / mean, label=f"{label}, mean {mean:.3g}")
    a1.axvline(0.0, color="k", ls=":", lw=0.8)
    a1.set(xlabel="t (spin-up before 0, frames from 0)", ylabel="over its mean over the frames",
           title="spin-up, then the recorded frames")
    a1.legend(fontsize=8)
    shells, spec = run.spectrum
    sel = spec > 0
    a2.loglog(shells[sel], spec[sel], ".-", ms=3, label="E(m) at the last frame")
    lo, hi = run.physics.band
    a2.axvspan(lo, hi, color="C1", alpha=0.2, label="forced shells")
    ref = shells[(shells >= hi) & (shells <= g.n / 3)]
    if len(ref):
        a2.loglog(ref, spec[int(hi) - 1] * (ref / hi) ** -3.0, "k--", lw=0.8, label="m^-3")
    a2.axvline(g.n / 3, color="grey", ls=":", label="2/3 cutoff")
    a2.set(xlabel="shell m = |k| L / 2 pi", ylabel="E(m)", title=f"energy spectrum, {g.n}^2 nodes")
    a2.legend(fontsize=8)
    path = out / "solver.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


def keep_freed_memory() -> None:
    """Asks glibc's malloc to keep freed memory instead of handing the top of its heap back to
    the kernel. A step allocates and frees a few MB of 0.1-0.3 MB temporaries; by default
    glibc trims them away and they fault in again on the next stage, which cost 30 % of the run
    (900 minor page faults per step, measured with /usr/bin/time -v). Elsewhere (no glibc) this
    does nothing."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    mallopt(m_trim_threshold, 1 << 28)
    mallopt(m_mmap_threshold, 1 << 26)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/images/turbulence"), help="folder of the pictures")
    ap.add_argument("--field", type=Path, default=HERE / "turbulence.h5", help="the field file to write")
    ap.add_argument("--n", type=int, default=128, help="nodes per side of the solver's grid")
    ap.add_argument("--t-end", type=float, default=4.0, help="time the frames cover, and the grains run")
    ap.add_argument("--frame-dt", type=float, default=0.01, help="time between two frames")
    ap.add_argument("--spin-up", type=float, default=3.0, help="time the flow runs before the first frame")
    ap.add_argument("--count", type=int, default=None, help="grains per run (default: the scene's)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the initial vorticity")
    ap.add_argument("--checks", action="store_true",
                    help="run the scene's grains again on finer and coarser frames, with linear blends, other seeds")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    keep_freed_memory()

    length = float(load_scene().get("box", {}).get("length", 1.0))
    grid = Grid(args.n, length)
    physics = default_physics(args.n, length)
    print(f"solver: {args.n}^2 nodes, L = {length:g}, nu = {physics.nu:.3g}, mu = {physics.drag:g}, "
          f"epsilon = {physics.power:g}, forced shells {physics.band}")
    run = generate(grid, physics, spin_up=args.spin_up, span=args.t_end, frame_dt=args.frame_dt, seed=args.seed,
                   midpoints=args.checks)
    e = run.history["energy"][run.history["t"] >= 0]
    z = run.history["enstrophy"][run.history["t"] >= 0]
    u_rms, w_rms = math.sqrt(2 * e.mean()), math.sqrt(2 * z.mean())
    print(f"solver: {run.steps} steps in {run.seconds:.1f} s; over the frames u_rms = {u_rms:.3f}, "
          f"omega_rms = {w_rms:.2f}, E from {e.min():.3f} to {e.max():.3f}")
    # In a steady state the power fed in leaves through drag and viscosity.
    sink = 2 * physics.drag * e.mean() + 2 * physics.nu * z.mean()
    print(f"solver: energy budget over the frames, 2 mu <E> + 2 nu <Z> = {sink:.4f} against epsilon = "
          f"{physics.power:g} (of it viscosity {2 * physics.nu * z.mean():.4f})")
    err = run.interpolation_error
    if err:
        print(f"frames every {args.frame_dt:g}, blends at mid-interval against the solver, largest over "
              f"{int(err['intervals'])} intervals: velocity (rms error / rms speed) linear {err['linear']:.1e}, "
              f"hermite {err['hermite']:.1e}; vorticity linear {err['linear_vorticity']:.1e}, "
              f"hermite {err['hermite_vorticity']:.1e}")
    write_field(args.field, run)
    print(f"wrote {args.field} ({run.psi.shape[0]} frames of {args.n} x {args.n}, "
          f"{args.field.stat().st_size / 1e6:.1f} MB)")

    step = args.frame_dt
    snap_times = [round(f * args.t_end / step) * step for f in (1 / 3, 2 / 3, 1.0)]
    results = run_grains(args.field, run, args, snap_times)
    for res in results:
        m, se = late_mean(res["t"], res["D"], args.t_end)
        print(f"{res['label']}: mean D over the second half = {m:.2f} +- {se:.2f}")
    # Every run sees the same flow, so the flow's own fluctuations of D are common to all of
    # them: their differences, taken at each record and then averaged, have smaller errors.
    for res in results[1:]:
        diff = np.interp(results[0]["t"], res["t"], res["D"])
        m, se = late_mean(results[0]["t"], results[0]["D"] - diff, args.t_end)
        print(f"{results[0]['label']} minus {res['label']}: D differs by {m:+.2f} +- {se:.2f} over the second half")
    draw(args.out, run, results, snap_times)
    if args.checks:
        checks(args.field, run, args, results[0])


if __name__ == "__main__":
    main()
