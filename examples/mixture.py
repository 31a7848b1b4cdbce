"""Mixtures of species: the pictures of docs/mixtures.md.

Runs the bundled scene ``mixture/bidisperse`` (docs/model.md 3.8: fine grains with tau = 0.1
and coarse ones twice their diameter, tau x 4 and mass x 8, colliding inelastically with the
paper's scheme) and draws ``bidisperse.png``: the final positions coloured by species, and
each species' index of dispersion D against time with its steady-state phase average.

It also draws ``temperatures.png``: a binary gas of Maxwell molecules (masses 1 and 4, no flow)
relaxing to equal temperatures when elastic, at the rate docs/model.md 3.8 derives, and cooling
with a temperature ratio that is not 1 when inelastic, against the derived ratio.

It prints each species' steady D and E (phase-uniform averages over whole flow periods, with
block errors over periods: ``sandstir.stats.summarize``). ``--checks`` runs the scene again at
dt/2 and with another seed, the two independent checks docs/mixtures.md quotes.

    python examples/mixture.py [--out docs/images/mixture] [--t-end T] [--scale F] [--checks]

``--t-end`` and ``--scale`` (a factor on every species' count) shorten the run (the test suite
uses them).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import sandstir
from sandstir.stats import Summary, flow_period, summarize

SCENE = "mixture/bidisperse"


def scene(args: argparse.Namespace, **changes: Any) -> dict[str, Any]:
    """The bundled scene as a dict, shortened by ``--t-end`` and ``--scale``."""
    sim = sandstir.Simulation(SCENE)
    s = sim.scene
    if args.t_end is not None:
        s["run"]["t_end"] = args.t_end
    for sp in s["species"]:
        sp["count"] = max(10, round(sp["count"] * args.scale))
    s["particles"].pop("count", None)
    for key, value in changes.items():
        section, field = key.split(".")
        s[section][field] = value
    return s


def species_summaries(sim: sandstir.Simulation) -> dict[str, Summary]:
    """The steady-state summary of each species and of all particles."""
    s = sim.series
    period = flow_period(sim.scene)
    out = {"all": summarize(s, sim.n, period=period)}
    for sp in sim.species:
        name = sp["name"]
        cols = {"t": s["t"], "energy": s[f"energy.{name}"], "dispersion": s[f"dispersion.{name}"], "collisions": s["collisions"]}
        out[name] = summarize(cols, sp["count"], period=period)
    return out


def report(label: str, sums: dict[str, Summary]) -> None:
    parts = [f"D {name} = {v.dispersion.mean:.3f} +- {v.dispersion.se:.3f}" for name, v in sums.items()]
    energy = [f"E {name} = {v.energy.mean:.2f}" for name, v in sums.items() if name != "all"]
    print(f"{label}: " + ", ".join(parts) + "; " + ", ".join(energy))


def gas(count: int, restitution: float, t_end: float, temperatures: tuple[float, float]) -> sandstir.Simulation:
    """Maxwell molecules (isotropic normals), masses 1 and 4, no flow and no drag."""
    scene = {
        "particles": {"init": "maxwell"},
        "flow": {"kind": "still"},
        "drag": {"tau": float("inf")},
        "collisions": {"model": "maxwell", "tau_c": 0.1, "restitution": restitution, "normal": "isotropic", "cells": 1},
        "run": {"t_end": t_end},
        "species": [
            {"name": "light", "count": count, "mass": 1.0, "temperature": temperatures[0]},
            {"name": "heavy", "count": count, "mass": 4.0, "temperature": temperatures[1]},
        ],
    }
    sim = sandstir.Simulation(scene)
    sim.run()
    return sim


def cooling_matrix(m: tuple[float, float], n: int, r: float, c: float, tau_c: float) -> np.ndarray:
    """dT/dt = A T for two species of n Maxwell molecules each (docs/model.md 3.8)."""
    a = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):
            nu = (n - (i == j)) / ((2 * n - 1) * tau_c)
            mu_j, mu_i = m[j] / (m[i] + m[j]), m[i] / (m[i] + m[j])
            a[i, i] += nu * c * (1 + r) * mu_j * (-2 + (1 + r) * mu_j)
            a[i, j] += nu * c * (1 + r) ** 2 * mu_j * mu_i
    return a


def temperatures(out: Path, count: int) -> None:
    fig, (ax_e, ax_i) = plt.subplots(1, 2, figsize=(11, 4.2))
    # Elastic: T_1 - T_2 decays at lambda = 4 c mu_1 mu_2 N/((N - 1) tau_c), c = 1/2.
    lam = 4 * 0.5 * 0.2 * 0.8 * (2 * count) / ((2 * count - 1) * 0.1)
    sim = gas(count, 1.0, 1.5, (2.0, 0.5))
    s = sim.series
    t, a, b = s["t"], s["temperature.light"], s["temperature.heavy"]
    mean, half = (a[0] + b[0]) / 2, (a[0] - b[0]) / 2
    ax_e.plot(t, a, color="C0", label="light (m = 1)")
    ax_e.plot(t, b, color="C1", label="heavy (m = 4)")
    theory = half * np.exp(-lam * t)
    ax_e.plot(t, mean + theory, "k--", lw=0.8, label=f"derived, rate {lam:.2f}")
    ax_e.plot(t, mean - theory, "k--", lw=0.8)
    ax_e.set_xlabel("t")
    ax_e.set_ylabel("T of each species, m <|v - <v>|²>/2")
    ax_e.set_title("elastic: equipartition")
    ax_e.legend(fontsize="small")
    # Inelastic, r = 0.8: the ratio settles at A's dominant eigenvector.
    a_m = cooling_matrix((1.0, 4.0), count, 0.8, 0.5, 0.1)
    w, v = np.linalg.eig(a_m)
    k = int(np.argmax(w.real))
    ratio = float(v[0, k].real / v[1, k].real)
    sim = gas(count, 0.8, 3.0, (1.0, 1.0))
    s = sim.series
    measured = s["temperature.light"] / s["temperature.heavy"]
    ax_i.plot(s["t"], measured, color="C2", label="T_light / T_heavy")
    ax_i.axhline(ratio, color="k", ls="--", lw=0.8, label=f"derived {ratio:.4f}")
    ax_i.axhline(1.0, color="0.6", lw=0.8)
    ax_i.set_xlabel("t")
    ax_i.set_title("inelastic (r = 0.8): broken equipartition")
    ax_i.legend(fontsize="small")
    print(f"elastic gas: rate derived {lam:.4f}; inelastic gas: T_light/T_heavy = {measured[-1]:.4f}, derived {ratio:.4f}")
    fig.suptitle(f"binary gas of Maxwell molecules, {count} of each, tau_c = 0.1, one collision cell")
    fig.tight_layout()
    path = out / "temperatures.png"
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/images/mixture"))
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--checks", action="store_true", help="also run at dt/2 and with seed 2")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    sim = sandstir.Simulation(scene(args))
    sim.run()
    sums = species_summaries(sim)
    report(SCENE, sums)
    if args.checks:
        half = sandstir.Simulation(scene(args, **{"run.dt": sim.dt / 2}))
        half.run()
        report(f"{SCENE} at dt/2", species_summaries(half))
        other = sandstir.Simulation(scene(args, **{"run.seed": 2}))
        other.run()
        report(f"{SCENE} with seed 2", species_summaries(other))

    fig, (ax_p, ax_d) = plt.subplots(1, 2, figsize=(11, 5), gridspec_kw={"width_ratios": [1, 1.4]})
    ids = np.asarray(sim.ids)
    x, y = np.asarray(sim.x), np.asarray(sim.y)
    s = sim.series
    for k, sp in enumerate(sim.species):
        sel = (ids >= sp["first"]) & (ids < sp["stop"])
        ax_p.scatter(x[sel], y[sel], s=3, color=f"C{k}", linewidths=0, label=f"{sp['name']} (tau = {sp['tau']:g}, m = {sp['mass']:g})")
        ax_d.plot(s["t"], s[f"dispersion.{sp['name']}"], color=f"C{k}", lw=0.6)
        v = sums[sp["name"]].dispersion
        ax_d.axhline(v.mean, color=f"C{k}", ls="--", label=f"{sp['name']}: steady D = {v.mean:.2f} ± {v.se:.2f}")
    ax_p.set_xlim(0, 1)
    ax_p.set_ylim(0, 1)
    ax_p.set_aspect("equal")
    ax_p.set_title(f"t = {sim.t:g}")
    ax_p.legend(loc="upper right", fontsize="small", markerscale=3)
    ax_d.axhline(1.0, color="0.5", lw=0.8)
    ax_d.set_xlabel("t")
    ax_d.set_ylabel("D of each species (its own box grid, 5 per box)")
    ax_d.set_title("index of dispersion")
    ax_d.legend(fontsize="small")
    fig.suptitle(f"{SCENE}: fine and coarse sand in the sine flow, r = 0.6")
    fig.tight_layout()
    path = args.out / "bidisperse.png"
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    temperatures(args.out, max(100, round(50_000 * args.scale)))


if __name__ == "__main__":
    main()
