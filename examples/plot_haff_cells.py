"""The cooling rate of a moving inelastic gas against the NTC cells' repeat index
(docs/model.md 3.5, "Automatic cells"): the picture docs/images/haff_cells.png.

    cargo run --release -p sandstir --example haff_cells -- 20000 0.8 \\
        1 2 5 8 12 20 31 45 60 100 160 239 --seeds 4 > docs/images/haff_cells.tsv
    cargo run --release -p sandstir --example haff_cells -- 20000 0.8 20 60 239 \\
        --seeds 4 --shuffle > docs/images/haff_cells_shuffled.tsv
    python examples/plot_haff_cells.py

The two tables took about 10 minutes on 2 cores. Each row is the mean over 4 seeds of the
slope of T^-1/2 against t (0.15 < t < 0.6, about 20 collisions per particle), divided by the
Sonine-corrected Haff rate, with its standard error over the seeds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent.parent / "docs" / "images"

#: The automatic grid's bound and the warning threshold (crates/sandstir/src/scene/plan.rs).
REPEAT_INDEX_MAX = 0.01
REPEAT_INDEX_WARN = 0.05


def read(path: Path) -> list[dict[str, float]]:
    """The rows of a table written by the haff_cells example."""
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    head = lines[0].split("\t")
    return [dict(zip(head, map(float, ln.split("\t")))) for ln in lines[1:]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=HERE, help="folder of the two tables")
    ap.add_argument("--out", type=Path, default=HERE / "haff_cells.png")
    args = ap.parse_args()
    moving = read(args.data / "haff_cells.tsv")
    shuffled = read(args.data / "haff_cells_shuffled.tsv")
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    ax.axhspan(0.99, 1.01, color="0.9", label="T4.1 tolerance (1 %)")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.errorbar([r["rho"] for r in moving], [r["slope/theory"] for r in moving],
                yerr=[r["se"] for r in moving], fmt="o-", color="C0", capsize=3,
                label="particles move (the physics)")
    ax.errorbar([r["rho"] for r in shuffled], [r["slope/theory"] for r in shuffled],
                yerr=[r["se"] for r in shuffled], fmt="s", color="C1", capsize=3,
                label="positions redrawn every step (control)")
    for r in moving:
        ax.annotate(f"{int(r['cells'])}", (r["rho"], r["slope/theory"]), textcoords="offset points",
                    xytext=(0, -13), ha="center", fontsize=7, color="C0")
    ax.axvline(REPEAT_INDEX_MAX, color="C2", ls="--", lw=1, label="automatic cells: rho <= 0.01")
    ax.axvline(REPEAT_INDEX_WARN, color="C3", ls=":", lw=1, label="sandstir check warns: rho > 0.05")
    ax.set_xscale("log")
    ax.set_xlabel("repeat index rho = L c / (N l)   (numbers: cells per side c)")
    ax.set_ylabel("cooling rate / Haff (slope of T^-1/2)")
    ax.set_title("Free cooling, hard disks, N = 2e4, r = 0.8, l = L/80: 4 seeds per point", fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
