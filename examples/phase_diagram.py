"""Phase diagram of the index of dispersion D over tau/tau_c and tau_c/tau_f at two
restitutions, computed with the sweep tool ``sandstir.sweep`` (docs/REPRODUCTION.md, "Beyond
the paper").

    python examples/phase_diagram.py --out phase            # the grid of docs/REPRODUCTION.md
    python examples/phase_diagram.py --out phase --quick    # 2 x 2 points, t_end = 20
    python examples/phase_diagram.py --out phase --scheduler tcp://host:8786   # on a Dask cluster

The grid is that of ``examples/reproduce.py`` (which computes it with a plain loop over
``Simulation``, so the report has it before the sweep tool exists): the flow of the paper's
figure 3 (sine flow, alpha = 0.5, T = 1, amplitude "paper", N = 500, the paper's collision
model), tau_f = 1/lambda measured for tracers, and at each point tau_c = y tau_f and
tau = x tau_c, for x = tau/tau_c in {0.1, 1, 10, 100}, y = tau_c/tau_f in
{0.03, 0.1, 0.3, 1, 3}, r in {0.6, 0.99}, seeds 1 and 2, t_end = 150. About 10 minutes on
2 cores.

The sweep tool's axes are scene keys, so a rectangular grid in (x, y) is one sweep per value of
y (tau_c fixed) over drag.tau = x tau_c and the restitution; the rows are concatenated.
Writes OUT/phase_sweep.csv (the concatenated ``.table``) and OUT/phase_sweep.png.

Each row is ``sandstir.sweep(base, axes, out=DIR, client=None, seeds=..., overrides=...)``
(docs/sweeps.md); its ``.table`` has one column per axis plus ``seed``, ``dispersion``,
``dispersion_se``, ``energy``, ``collision_rate`` and ``status``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from sandstir.stats import regime

X = [0.1, 1.0, 10.0, 100.0]  # tau / tau_c
Y = [0.03, 0.1, 0.3, 1.0, 3.0]  # tau_c / tau_f
R = [0.6, 0.99]
SEEDS = [1, 2]
T_END = 150.0
BASE = "paper/fig3c"  # N = 500, alpha = 0.5, T = 1, the paper's collision model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true", help="2 x 2 points per restitution, t_end = 20, one seed")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (default: local processes)")
    args = ap.parse_args()

    import numpy as np
    import pandas as pd  # type: ignore[import-untyped, import-not-found, unused-ignore]

    import sandstir

    sweep = sandstir.sweep
    client = None
    if args.scheduler:
        from dask.distributed import Client  # type: ignore[import-not-found, import-untyped, unused-ignore]

        client = Client(args.scheduler)  # type: ignore[no-untyped-call, unused-ignore]
    xs, ys, seeds, t_end = (X, Y, SEEDS, T_END) if not args.quick else ([1.0, 10.0], [0.3, 3.0], [1], 20.0)
    lam, _ = sandstir.lyapunov(BASE, {"drag.tau": 0.0, "collisions.model": "none"},
                               particles=500, periods=500, discard=50, seed=1)
    tau_f = 1.0 / lam
    frames: list[Any] = []
    for y in ys:
        tau_c = y * tau_f
        overrides = {"collisions.tau_c": tau_c, "run.t_end": t_end, "output.every": 1.0 if not args.quick else 0.2}
        axes = {
            "collisions.restitution": R,
            "drag.tau": [x * tau_c for x in xs],
        }
        res = sweep(BASE, axes, out=args.out / f"tau_c_{y:g}", client=client, seeds=seeds, overrides=overrides)
        t = res.table.copy()
        # drag.tau / tau_c is x only up to rounding: map each run back to its grid value.
        t["tau_over_tau_c"] = [min(xs, key=lambda x: abs(math.log(v / (x * tau_c)))) for v in t["drag.tau"]]
        t["tau_c_over_tau_f"] = y
        frames.append(t)
    table = pd.concat(frames, ignore_index=True)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "phase_sweep.csv", index=False)

    # Pool the seeds as examples/reproduce.py does: mean of the seed means, se = sqrt(sum se^2)/K.
    g = table.groupby(["collisions.restitution", "tau_c_over_tau_f", "tau_over_tau_c"])
    pooled = g.apply(lambda f: pd.Series({
        "D": f["dispersion"].mean(),
        "D_se": float(np.sqrt((f["dispersion_se"] ** 2).sum()) / len(f)),
    })).reset_index()
    pooled["regime"] = [regime(d, s) for d, s in zip(pooled["D"], pooled["D_se"])]
    print(pooled.to_string(index=False))

    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.8), layout="constrained")
    axs = fig.subplots(1, len(R))
    vmax = max(2.0, float(pooled["D"].max()))
    for ax, r in zip(axs, R):
        sub = pooled[pooled["collisions.restitution"] == r]
        grid = sub.pivot(index="tau_c_over_tau_f", columns="tau_over_tau_c", values="D").to_numpy()
        im = ax.imshow(np.maximum(grid, 0.5), origin="lower", cmap="magma_r", norm=LogNorm(0.8, vmax), aspect="auto")
        ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
        ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
        ax.set_xlabel("tau / tau_c")
        ax.set_ylabel("tau_c / tau_f")
        ax.set_title(f"r = {r:g}")
    fig.colorbar(im, ax=list(axs), label="steady D")
    fig.savefig(args.out / "phase_sweep.png", dpi=90)
    print("wrote", args.out / "phase_sweep.csv", args.out / "phase_sweep.png")


if __name__ == "__main__":
    main()
