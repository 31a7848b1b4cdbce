"""Run one panel of Lopez & Puglisi's figures and plot it.

    python examples/paper_panel.py                       # fig. 1b to t = 20
    python examples/paper_panel.py paper/fig3c --t-end 50 --out figures/

Writes <panel>-snapshot.png, <panel>-pm.png and <panel>-series.png into --out and prints the
index of dispersion of the final positions. The paper's runs go to t = 500 (pass --t-end 500).
"""

from __future__ import annotations

import argparse
import pathlib

import sandstir
from sandstir import plot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("panel", nargs="?", default="paper/fig1b", choices=sandstir.scenes())
    parser.add_argument("--t-end", type=float, default=20.0, help="simulated time (paper: 500)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("."), help="output folder")
    parser.add_argument("--progress", action="store_true", help="show a progress bar")
    args = parser.parse_args()

    sim = sandstir.Simulation(args.panel, run__t_end=args.t_end)
    print(sim)
    sim.run(progress=args.progress)

    d = sim.dispersion()
    print(f"t = {sim.t:.4g}: D = {d.d:.3f} (uniform: 1 +- {d.sd_null:.3f}, p = {d.p_value:.3g}), "
          f"E = {sim.energy:.4g}, {sim.collisions} collisions")

    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.panel.replace("/", "-")
    for name, fig in [("snapshot", plot.snapshot(sim)), ("pm", plot.pm(sim)), ("series", plot.series(sim))]:
        path = args.out / f"{stem}-{name}.png"
        fig.savefig(path, dpi=100)
        print("wrote", path)


if __name__ == "__main__":
    main()
