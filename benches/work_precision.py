#!/usr/bin/env python3
"""Work-precision report of the free-flight schemes: error against cost, with the Pareto front.

Runs the `work_precision` example of the core crate (one thread), then draws one panel per
(flow, tau) with the RMS position error against the cost per particle per unit of simulated
time (ns per particle-step / dt), and prints, per panel and error target, the cheapest scheme.

    python3 benches/work_precision.py [--csv FILE] [--png FILE] [--no-run]

Needs numpy and matplotlib (`pip install .[plot]` brings both).
"""

from __future__ import annotations

import argparse
import csv
import math
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGETS = (1e-3, 1e-6, 1e-9)
COLOURS = {"euler": "tab:red", "rk4": "tab:blue", "exp1": "tab:orange", "etd2": "tab:green", "etd4": "tab:purple"}
# The flows of the work_precision example: max|grad u| and period, from which the automatic dt
# of a collisionless scene follows (docs/model.md 1.2.2): the default, ETD4 at
# min(0.22/max|grad u|, T/16), and the old default, ETD2 at min(0.05/max|grad u|, T/40).
FLOWS = {"sine": (4 * math.pi**2, 10.0), "cellular": (2 * math.pi, 2 * math.pi)}


def run(csv_path: Path) -> None:
    cmd = ["cargo", "run", "--release", "-p", "sandstir", "--example", "work_precision", "--", str(csv_path)]
    subprocess.run(cmd, cwd=ROOT, check=True)


def load(csv_path: Path) -> dict[tuple[str, float], dict[str, list[tuple[float, float, float]]]]:
    """(flow, tau) -> scheme -> [(dt, error, cost per unit time)] for the runs that stayed finite."""
    data: dict[tuple[str, float], dict[str, list[tuple[float, float, float]]]] = defaultdict(lambda: defaultdict(list))
    with open(csv_path, newline="") as f:
        for row in csv.DictReader(f):
            if row["status"] != "ok":
                continue
            dt, err, ns = float(row["dt"]), float(row["rms_error"]), float(row["ns_per_particle_step"])
            data[(row["flow"], float(row["tau"]))][row["scheme"]].append((dt, err, ns / dt))
    return data


def cost_for_error(rows: list[tuple[float, float, float]], err: float) -> float | None:
    """The cost per unit time at which a scheme's error curve reaches `err` (log-log interpolation
    between the rungs that bracket it; the largest such step)."""
    rows = sorted(rows)
    best = None
    for (a, ea, ca), (b, eb, cb) in zip(rows, rows[1:]):
        if min(ea, eb) <= err <= max(ea, eb) and ea != eb:
            w = (math.log(err) - math.log(ea)) / (math.log(eb) - math.log(ea))
            dt = math.exp(math.log(a) + w * (math.log(b) - math.log(a)))
            cost = 0.5 * (ca * a + cb * b) / dt
            best = cost if best is None else min(best, cost)
    return best


def pareto(points: list[tuple[float, float, str, float]]) -> list[tuple[float, float, str, float]]:
    """Points (cost, error, scheme, dt) not beaten in both cost and error by another point."""
    front, best = [], float("inf")
    for p in sorted(points):
        if p[1] < best:
            front.append(p)
            best = p[1]
    return front


def at_dt(rows: list[tuple[float, float, float]], dt: float) -> tuple[float, float] | None:
    """(cost per unit time, error) of a scheme at step dt, interpolated in log-log between rungs."""
    rows = sorted(rows)
    for (a, ea, ca), (b, eb, cb) in zip(rows, rows[1:]):
        if a <= dt <= b:
            w = (math.log(dt) - math.log(a)) / (math.log(b) - math.log(a))
            err = math.exp(math.log(ea) + w * (math.log(eb) - math.log(ea)))
            # The cost per step is the scheme's (the same at every dt); per unit time it is that / dt.
            per_step = 0.5 * (ca * a + cb * b)
            return per_step / dt, err
    return None


def defaults(flow: str) -> dict[str, tuple[str, float]]:
    """The default (auto: ETD4) and the old default (ETD2) with their automatic dt."""
    grad, period = FLOWS[flow]
    return {
        "default": ("etd4", min(0.22 / grad, period / 16)),
        "old default": ("etd2", min(0.05 / grad, period / 40)),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", type=Path, default=ROOT / "target" / "work_precision.csv")
    ap.add_argument("--png", type=Path, default=ROOT / "docs" / "images" / "work_precision.png")
    ap.add_argument("--no-run", action="store_true", help="reuse an existing CSV")
    args = ap.parse_args()
    if not args.no_run:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        run(args.csv)
    data = load(args.csv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted(data)
    flows = sorted({k[0] for k in keys}, reverse=True)
    taus = sorted({k[1] for k in keys})
    fig, axes = plt.subplots(len(flows), len(taus), figsize=(3.2 * len(taus), 3.0 * len(flows)), squeeze=False)
    summary: list[tuple[str, float, str, str, float, float, float, float | None]] = []
    print("| flow | tau | error target | cheapest scheme | dt | cost (ns per particle per unit time) |")
    print("|---|---|---|---|---|---|")
    for r, flow in enumerate(flows):
        for c, tau in enumerate(taus):
            ax = axes[r][c]
            series = data.get((flow, tau), {})
            points = []
            for scheme, rows in sorted(series.items()):
                rows = sorted(rows)
                ax.loglog([q[2] for q in rows], [q[1] for q in rows], "o-", ms=3, color=COLOURS.get(scheme), label=scheme)
                points += [(q[2], q[1], scheme, q[0]) for q in rows]
            front = pareto(points)
            ax.loglog([p[0] for p in front], [p[1] for p in front], "k--", lw=1, label="Pareto front")
            for label, (scheme, dt) in defaults(flow).items():
                got = at_dt(series.get(scheme, []), dt)
                if got is None:
                    continue
                marker = "*" if label == "default" else "x"
                ax.loglog([got[0]], [got[1]], marker, ms=11 if marker == "*" else 8, color="k", label=label)
                # The cheapest point of any scheme that reaches the same error (interpolated on its ladder).
                best = min(
                    (c for sch, rows in series.items() for c in [cost_for_error(rows, got[1])] if c is not None),
                    default=None,
                )
                summary.append((flow, tau, label, scheme, dt, got[1], got[0], best))
            ax.set_title(f"{flow}, tau = {tau:g}", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            if r == len(flows) - 1:
                ax.set_xlabel("ns per particle per unit time")
            if c == 0:
                ax.set_ylabel("RMS position error")
            for target in TARGETS:
                ok = [p for p in points if p[1] <= target]
                if ok:
                    cost, err, scheme, dt = min(ok)
                    print(f"| {flow} | {tau:g} | {target:g} | {scheme} | {dt:.3g} | {cost:.3g} |")
                else:
                    print(f"| {flow} | {tau:g} | {target:g} | none reaches it | - | - |")
    print("\n| flow | tau | scheme | dt | RMS error | cost (ns per particle per unit time) | cheapest cost for that error (any scheme) | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for flow, tau, label, scheme, dt, err, cost, best in summary:
        ratio = f"{cost / best:.2f}" if best else "-"
        print(f"| {flow} | {tau:g} | {label}: {scheme} | {dt:.3g} | {err:.2e} | {cost:.3g} | {best:.3g} | {ratio} |" if best else
              f"| {flow} | {tau:g} | {label}: {scheme} | {dt:.3g} | {err:.2e} | {cost:.3g} | - | - |")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"\nwrote {args.png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
