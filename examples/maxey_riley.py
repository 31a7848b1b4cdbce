"""Maxey-Riley particles in sandstir's flows: the pictures of docs/maxey-riley.md.

Runs the three bundled scenes (docs/model.md 1.7) and draws:

- ``sorting.png``: bubbles (beta = 3) and sand in water (rho_p/rho_f = 2.65) in the
  oscillating cellular flow, over the flow's |vorticity|, with the mean |vorticity| at the
  particles against that of uniform points (error bars: the particles are independent without
  collisions, so sd/sqrt(N));
- ``settling.png``: sand settling under gravity through the sine flow with inelastic
  collisions: positions at the end, and the mean vertical velocity against time beside the
  terminal velocity tau (1 - beta) g of still fluid.

    python examples/maxey_riley.py [--out docs/images/maxey-riley] [--t-end T] [--count N]

``--t-end`` and ``--count`` shorten the runs (the test suite uses them).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import sandstir


def vorticity(x: np.ndarray, y: np.ndarray, t: float, scene: dict[str, Any]) -> np.ndarray:
    """omega = -2 U k sin(k (x + b cos(omega t))) sin(k y) of the cellular flow (docs/model.md 1.6)."""
    f = scene["flow"]
    k = f["cells"] * math.pi / scene["box"]["length"]
    shift = f["oscillation"] * math.cos(f["omega"] * t)
    w: np.ndarray = -2.0 * f["speed"] * k * np.sin(k * (x + shift)) * np.sin(k * y)
    return w


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    o: dict[str, Any] = {}
    if args.t_end is not None:
        o["run.t_end"] = args.t_end
    if args.count is not None:
        o["particles.count"] = args.count
    return o


def sorting(args: argparse.Namespace, out: Path) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.4), gridspec_kw={"width_ratios": [1, 1, 0.8]})
    names = [("maxey-riley/bubbles", "bubbles, beta = 3"), ("maxey-riley/sand", "sand in water, beta = 0.48")]
    stats = []
    for ax, (name, label) in zip(axes[:2], names):
        sim = sandstir.Simulation(name, overrides(args))
        sim.run()
        p = sim.positions
        g = np.linspace(0.0, 1.0, 200)
        gx, gy = np.meshgrid(g, g)
        ax.pcolormesh(g, g, np.abs(vorticity(gx, gy, sim.t, sim.scene)), cmap="Greys", shading="auto", alpha=0.5)
        ax.scatter(p[:, 0], p[:, 1], s=1.0, c="tab:blue" if "bubbles" in name else "tab:brown")
        ax.set(title=f"{label}, t = {sim.t:g}", xlim=(0, 1), ylim=(0, 1), aspect="equal", xlabel="x / L", ylabel="y / L")
        w = np.abs(vorticity(p[:, 0], p[:, 1], sim.t, sim.scene))
        stats.append((label, w.mean(), w.std(ddof=1) / math.sqrt(len(w))))
        print(f"{name}: <|omega|> at the particles = {w.mean():.3f} +- {stats[-1][2]:.3f}")
    uniform = 16.0 / math.pi  # 2 U k (2/pi)^2 with U = 1, k = 2 pi
    ax = axes[2]
    labels = [s[0].split(",")[0] for s in stats]
    ax.bar(labels, [s[1] for s in stats], yerr=[s[2] for s in stats], color=["tab:blue", "tab:brown"], capsize=4)
    ax.axhline(uniform, color="k", ls="--", label=f"uniform points, 16/pi = {uniform:.2f}")
    ax.axhline(4.0 * math.pi, color="grey", ls=":", label="vortex centre, 2 U k = 4 pi")
    ax.set(ylabel="mean |vorticity| at the particles", title="where they gather")
    ax.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    path = out / "sorting.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


def settling(args: argparse.Namespace, out: Path) -> None:
    name = "maxey-riley/settling"
    sim = sandstir.Simulation(name, overrides(args))
    sc = sim.scene
    tau, g = sc["drag"]["tau"], sc["forces"]["gravity"][1]
    beta = 3.0 / (1.0 + 2.0 * sc["drag"]["density_ratio"])
    terminal = tau * (1.0 - beta) * g
    period = sc["flow"]["period"]
    times, mean_vy, dispersion = [], [], []
    # One sample per half period, at the switches: the velocities there are just after the kick.
    t_end = sim.t_end
    t = 0.0
    while t < t_end - 1e-9:
        t = min(t + 0.5 * period, t_end)
        sim.run(t_end=t)
        times.append(sim.t)
        v = sim.velocities
        assert v is not None  # inertial particles have velocities
        mean_vy.append(float(v[:, 1].mean()))
        dispersion.append(sim.dispersion().d)
    half = len(mean_vy) // 2
    late = np.array(mean_vy[half:])
    # Samples half a period apart are correlated; the error bar comes from blocks of 8 (4 periods).
    blocks = late[: len(late) // 8 * 8].reshape(-1, 8).mean(axis=1) if len(late) >= 16 else late
    se = blocks.std(ddof=1) / math.sqrt(len(blocks)) if len(blocks) > 1 else float("nan")
    print(f"{name}: <v_y> over the second half = {late.mean():.4f} +- {se:.4f}; still fluid {terminal:.4f}")
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.4))
    p, v = sim.positions, sim.velocities
    assert v is not None
    sc_ = axes[0].scatter(p[:, 0], p[:, 1], s=1.0, c=v[:, 1], cmap="coolwarm", vmin=3 * terminal, vmax=-terminal)
    fig.colorbar(sc_, ax=axes[0], label="v_y")
    axes[0].set(title=f"sand settling through the sine flow, t = {sim.t:g}", xlim=(0, 1), ylim=(0, 1), aspect="equal",
                xlabel="x / L", ylabel="y / L")
    axes[1].plot(times, mean_vy, "o-", ms=2, label="<v_y>, at the switches")
    axes[1].axhline(terminal, color="k", ls="--", label=f"still fluid: tau (1 - beta) g = {terminal:.3f}")
    axes[1].axhline(late.mean(), color="tab:blue", ls=":", label=f"second half: {late.mean():.3f} +- {se:.3f}")
    axes[1].set(xlabel="t", ylabel="mean vertical velocity", title=f"D at the end = {dispersion[-1]:.2f}")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    path = out / "settling.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/images/maxey-riley"))
    ap.add_argument("--t-end", type=float, default=None, help="shorten every run to this time")
    ap.add_argument("--count", type=int, default=None, help="particles per run")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    sorting(args, args.out)
    settling(args, args.out)


if __name__ == "__main__":
    main()
