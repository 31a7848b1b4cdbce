#!/usr/bin/env python3
"""Statistical half of the work-precision report: a collisional paper scene as dt shrinks.

Runs the paper's figure 1c (sine flow, tau = 0.1, fixed-rate collisions tau_c = 0.01,
r = 0.6) at N particles for several time steps and seeds, and measures over the window
[t_end/2, t_end]: the time-averaged energy E = <v^2>, the time-averaged index of dispersion D
and the collision rate per particle (2 collisions / (N t): each collision involves two). For
each dt: mean and standard error over seeds, and the cost. A weighted straight-line fit in dt
(Lie splitting is first order) gives the dt -> 0 limit; the report prints each dt's
deviation from it in standard errors.

    python3 benches/work_precision_stats.py [--n 5000] [--t-end 10] [--seeds 4] [--png FILE]

Needs the installed package (`pip install .[plot]`).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import sandstir

ROOT = Path(__file__).resolve().parent.parent
TAU_C = 0.01
FRACTIONS = (10, 20, 40, 80)  # dt = tau_c / fraction; the default auto dt is tau_c / 20


def measure(n: int, t_end: float, dt: float, seed: int) -> tuple[float, float, float, float]:
    """(E, D, collision rate, ns per particle-step) of one run."""
    sim = sandstir.Simulation(
        "paper/fig1c",
        particles__count=n,
        run__t_end=t_end,
        run__dt=dt,
        run__seed=seed,
        output__every=dt * max(1, round(0.01 / dt)),
    )
    start = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - start
    s = sim.series
    window = s["t"] >= 0.5 * t_end
    t, e, d, c = s["t"][window], s["energy"][window], s["dispersion"][window], s["collisions"][window]
    rate = 2.0 * float(c[-1] - c[0]) / (n * float(t[-1] - t[0]))
    steps = round(t_end / dt)
    return float(e.mean()), float(d.mean()), rate, wall * 1e9 / (n * steps)


def fit(dts: np.ndarray, mean: np.ndarray, se: np.ndarray) -> tuple[float, float, float]:
    """Weighted least squares mean = a + b dt; returns (a, se of a, b)."""
    w = 1.0 / se**2
    a_mat = np.vstack([np.ones_like(dts), dts]).T
    cov = np.linalg.inv(a_mat.T @ (a_mat * w[:, None]))
    coef = cov @ (a_mat.T @ (w * mean))
    return float(coef[0]), float(np.sqrt(cov[0, 0])), float(coef[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--png", type=Path, default=ROOT / "docs" / "images" / "work_precision_stats.png")
    args = ap.parse_args()

    dts = np.array([TAU_C / f for f in FRACTIONS])
    names = ("E", "D", "collision rate")
    stats = np.zeros((len(dts), 3, 2))  # dt, quantity, (mean, se)
    cost = np.zeros(len(dts))
    for k, dt in enumerate(dts):
        rows = np.array([measure(args.n, args.t_end, dt, seed) for seed in range(1, args.seeds + 1)])
        stats[k, :, 0] = rows[:, :3].mean(axis=0)
        stats[k, :, 1] = rows[:, :3].std(axis=0, ddof=1) / np.sqrt(args.seeds)
        cost[k] = np.median(rows[:, 3])
        print(f"dt = {dt:.3g}: " + ", ".join(f"{m} = {stats[k, q, 0]:.4g} +- {stats[k, q, 1]:.2g}" for q, m in enumerate(names)), file=sys.stderr)

    print(f"Paper fig. 1c scene, N = {args.n}, t_end = {args.t_end}, window [t_end/2, t_end], {args.seeds} seeds\n")
    print("| dt | ns per particle-step | " + " | ".join(f"{m} (mean +- se)" for m in names) + " |")
    print("|---|---|" + "---|" * len(names))
    for k, dt in enumerate(dts):
        cells = " | ".join(f"{stats[k, q, 0]:.4g} +- {stats[k, q, 1]:.2g}" for q in range(3))
        print(f"| {dt:.3g} | {cost[k]:.1f} | {cells} |")
    print("\n| quantity | dt -> 0 limit | slope per unit dt | deviation at dt = tau_c/20 (in se) |")
    print("|---|---|---|---|")
    limits = []
    for q, m in enumerate(names):
        a, sa, b = fit(dts, stats[:, q, 0], stats[:, q, 1])
        limits.append((a, sa, b))
        k20 = FRACTIONS.index(20)
        z = (stats[k20, q, 0] - a) / np.hypot(stats[k20, q, 1], sa)
        print(f"| {m} | {a:.4g} +- {sa:.2g} | {b:.3g} | {z:+.1f} |")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    grid = np.linspace(0, dts.max() * 1.05, 50)
    for q, (ax, m) in enumerate(zip(axes, names)):
        ax.errorbar(dts, stats[:, q, 0], yerr=stats[:, q, 1], fmt="o", capsize=3, label="sandstir (seed mean +- se)")
        a, sa, b = limits[q]
        ax.plot(grid, a + b * grid, "k--", lw=1, label="linear fit")
        ax.errorbar([0], [a], yerr=[sa], fmt="s", color="k", capsize=3, label="dt -> 0")
        ax.axvline(TAU_C / 20, color="grey", lw=0.8, ls=":")
        ax.set_xlabel("dt")
        ax.set_title(m, fontsize=10)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"fig. 1c scene, N = {args.n}: statistics against dt (dotted: default tau_c/20)", fontsize=10)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"\nwrote {args.png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
