#!/usr/bin/env python3
"""Statistics against dt for a collisionless inertial scene: the paper's figure 3a with ETD2 and ETD4.

Runs `paper/fig3a` (sine flow, alpha = 0.5, T = 1, tau = 10, no collisions) at N particles with
dt = T/P for a ladder of P and both schemes, several seeds each, and measures over the window
[t_end/2, t_end] the phase-averaged index of dispersion D and energy E = <|v|^2> (the records
sit at ten fixed phases of the period) and the wall time. It prints a table, marks the
automatic choice (ETD4 at T/90) and the old default (ETD2 at T/400), and draws D and E against
dt for both schemes (docs/model.md 1.2.2, BENCHMARKS.md).

Without collisions the seeds differ only in the initial positions, and every scheme flies the
same particles: the differences between schemes at equal seeds are the integration error, and
the spread between seeds the statistical one. The reference for each seed is ETD4 at the
finest step; position errors are taken after one period, since chaos (a Lyapunov time of
0.3 T) makes every scheme's positions differ at O(1) by t_end.

    python3 benches/work_precision_fig3a.py [--n 5000] [--t-end 100] [--seeds 4] [--png FILE]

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
LADDER = (30, 50, 90, 200, 400, 1600)  # steps per period T = 1 (record interval 0.1 = T/10)
SCHEMES = ("etd2", "etd4")


def positions(n: int, scheme: str, p: int, seed: int) -> np.ndarray:
    """x and y after one period (chaos makes later positions differ at O(1) for any scheme)."""
    sim = sandstir.Simulation(
        "paper/fig3a", particles__count=n, run__t_end=1.0, run__dt=1.0 / p, run__seed=seed, drag__scheme=scheme
    )
    sim.run()
    return np.stack([sim.x, sim.y])


def measure(n: int, t_end: float, scheme: str, p: int, seed: int) -> tuple[float, float, float, np.ndarray]:
    """(D, E, ns per particle-step, x and y after one period) of one run."""
    sim = sandstir.Simulation(
        "paper/fig3a",
        particles__count=n,
        run__t_end=t_end,
        run__dt=1.0 / p,
        run__seed=seed,
        drag__scheme=scheme,
    )
    start = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - start
    s = sim.series
    window = s["t"] >= 0.5 * t_end
    d, e = float(s["dispersion"][window].mean()), float(s["energy"][window].mean())
    return d, e, wall * 1e9 / (n * round(t_end * p)), positions(n, scheme, p, seed)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--png", type=Path, default=ROOT / "docs" / "images" / "work_precision_fig3a.png")
    args = ap.parse_args()

    auto = sandstir.Simulation("paper/fig3a", particles__count=args.n, run__t_end=args.t_end)
    print(f"auto: {auto.plan['scheme']} at dt = {auto.dt:.6g} ({auto.plan['scheme_reason']})", file=sys.stderr)
    runs: dict[tuple[str, int], list[tuple[float, float, float, np.ndarray]]] = {}
    for scheme in SCHEMES:
        for p in LADDER:
            runs[(scheme, p)] = [measure(args.n, args.t_end, scheme, p, seed) for seed in range(1, args.seeds + 1)]
            d = [r[0] for r in runs[(scheme, p)]]
            print(f"{scheme} T/{p}: D = {np.mean(d):.4f}", file=sys.stderr)
    finest = runs[("etd4", LADDER[-1])]

    def wrap(a: np.ndarray) -> np.ndarray:
        return a - np.round(a)

    print(f"Paper fig. 3a scene, N = {args.n}, t_end = {args.t_end}, window [t_end/2, t_end], {args.seeds} seeds\n")
    print(
        "| scheme | dt | ns per particle-step | flow evaluations per particle per unit time | "
        "D (mean +- se over seeds) | D - D_ref (mean +- se) | E (mean +- se) | RMS position error after one period |"
    )
    print("|---|---|---|---|---|---|---|---|")
    rows = {}
    for scheme in SCHEMES:
        for p in LADDER:
            rs = runs[(scheme, p)]
            d = np.array([r[0] for r in rs])
            e = np.array([r[1] for r in rs])
            dd = d - np.array([r[0] for r in finest])
            pos = np.sqrt(np.mean([np.mean(wrap(r[3] - f[3]) ** 2) * 2 for r, f in zip(rs, finest)]))
            cost = float(np.median([r[2] for r in rs]))
            evals = (2 if scheme == "etd2" else 5) * p
            se = lambda v: float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")  # noqa: E731
            rows[(scheme, p)] = (d.mean(), se(d), dd.mean(), se(dd), e.mean(), se(e), pos, cost)
            mark = " (auto)" if (scheme, p) == ("etd4", 90) else " (old default)" if (scheme, p) == ("etd2", 400) else ""
            print(
                f"| {scheme}{mark} | T/{p} | {cost:.1f} | {evals} | {d.mean():.4f} +- {se(d):.4f} | "
                f"{dd.mean():+.2e} +- {se(dd):.1e} | {e.mean():.4f} +- {se(e):.4f} | {pos:.2e} |"
            )

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    colours = {"etd2": "tab:green", "etd4": "tab:purple"}
    for scheme in SCHEMES:
        dts = np.array([1.0 / p for p in LADDER])
        r = np.array([rows[(scheme, p)] for p in LADDER])
        axes[0].errorbar(dts, r[:, 0], yerr=r[:, 1], fmt="o-", ms=4, capsize=3, color=colours[scheme], label=scheme)
        axes[1].errorbar(dts, r[:, 4], yerr=r[:, 5], fmt="o-", ms=4, capsize=3, color=colours[scheme], label=scheme)
        ok = r[:, 6] > 0
        axes[2].loglog(dts[ok], r[ok, 6], "o-", ms=4, color=colours[scheme], label=scheme)
    for ax in axes:
        ax.axvline(1 / 90, color="tab:purple", lw=0.8, ls=":")
        ax.axvline(1 / 400, color="tab:green", lw=0.8, ls=":")
        ax.set_xlabel("dt (dotted: auto ETD4 T/90, old ETD2 T/400)")
    axes[0].set_xscale("log")
    axes[1].set_xscale("log")
    axes[0].set_title("D (phase average over the window,\nseed mean +- se)", fontsize=9)
    axes[1].set_title("E = <|v|^2>", fontsize=9)
    axes[2].set_title("RMS position error after one period\n(against ETD4 at T/1600)", fontsize=9)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"fig. 3a scene (no collisions, tau = 10), N = {args.n}, t_end = {args.t_end}", fontsize=10)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"\nwrote {args.png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
