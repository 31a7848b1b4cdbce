"""Figure 3c over many seeds: the seed average of D with an honest error bar, and the two
states the seeds fall into (docs/REPRODUCTION.md, "Figure 3c: two states, 16 seeds").

    python examples/fig3c_states.py RUNS [--seeds 1-20] [--run] [--window 25] [--levels 2.6,4.5]

RUNS holds one run file per seed, ``seed<K>.h5``, as written by
``sandstir run paper/fig3c --seed K --out RUNS/seed<K>.h5``; ``--run`` makes the missing ones
in this process, one after the other (``Simulation.save``, the same file). For every seed the
script prints the steady-state summary (``sandstir.stats.summarize`` with the flow period:
phase-uniform D and E over whole periods, the stroboscopic D, the collision rate), then the
seed average of D (``sandstir.stats.combine_seeds``) with its best two-group split, and for
each group: its seeds, mean E, collision rate and D over the phase of the flow. Last, the time
series: D, E and the collision rate over windows of ``--window`` time units, each window in
the state whose range of D (cut at ``--levels``) holds it, and how often a run changes state.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import sandstir
from sandstir import stats


@dataclass
class Seed:
    seed: int
    summary: stats.Summary
    n: int
    t: np.ndarray
    d: np.ndarray
    e: np.ndarray
    c: np.ndarray
    profile: stats.PhaseProfile | None


def _seeds(spec: str) -> list[int]:
    lo, _, hi = spec.partition("-")
    first, last = int(lo), int(hi or lo)
    if first < 0 or last < first:
        raise SystemExit(f"error: --seeds = {spec!r}: expected K or K-L with 0 <= K <= L")
    return list(range(first, last + 1))


def load(runs: Path, seeds: list[int], make: bool, t_end: float | None) -> list[Seed]:
    out = []
    for k in seeds:
        path = runs / f"seed{k}.h5"
        if not path.exists():
            if not make:
                raise SystemExit(f"error: {path} is missing (make it with --run, or with `sandstir run paper/fig3c --seed {k} --out {path}`)")
            over: dict[str, float] = {"run.seed": k}
            if t_end is not None:
                over["run.t_end"] = t_end
            sim = sandstir.Simulation("paper/fig3c", over)
            sim.run()
            sim.save(path)
        f = sandstir.open(path)
        series = f.series
        period = stats.flow_period(f.scene)
        summary = stats.summarize(series, f.n, period=period)
        profile = stats.phase_profile(series, period) if period is not None else None
        col = {key: np.asarray(series[key], dtype=float) for key in ("t", "dispersion", "energy", "collisions")}
        out.append(Seed(k, summary, f.n, col["t"], col["dispersion"], col["energy"], col["collisions"], profile))
    return out


def windows(s: Seed, width: float, skip: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Start times of the whole windows of ``width`` time units from ``skip`` on, and in each
    the mean D, the mean E and the collision rate (collisions per particle per unit time)."""
    edges = np.arange(skip, s.t[-1] - width + 1e-9, width)
    d, e, rate = [], [], []
    for a in edges:
        m = (s.t >= a) & (s.t < a + width)
        i, j = np.flatnonzero(m)[[0, -1]]
        d.append(s.d[m].mean())
        e.append(s.e[m].mean())
        rate.append((s.c[j] - s.c[i]) / (s.n * (s.t[j] - s.t[i])))
    return edges, np.array(d), np.array(e), np.array(rate)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path, help="directory of seed<K>.h5 run files")
    ap.add_argument("--seeds", default="1-16", help="K-L, inclusive (default 1-16)")
    ap.add_argument("--run", action="store_true", help="make missing run files")
    ap.add_argument("--t-end", type=float, default=None, help="with --run: shorter runs (default: the scene's 500)")
    ap.add_argument("--window", type=float, default=25.0, help="time units per window of D (default 25)")
    ap.add_argument("--skip", type=float, default=50.0, help="time units left out at the start (default 50)")
    ap.add_argument("--levels", default="2.6,4.5", help="D values that separate the states (default 2.6,4.5)")
    args = ap.parse_args()
    if not args.window > 0:
        raise SystemExit(f"error: --window = {args.window}: must be > 0")
    if not args.skip >= 0:
        raise SystemExit(f"error: --skip = {args.skip}: must be >= 0")
    args.runs.mkdir(parents=True, exist_ok=True)
    seeds = load(args.runs, _seeds(args.seeds), args.run, args.t_end)

    print("seed  steady_from  D (phase-uniform)   D (stroboscopic)   E                  collisions/particle/time")
    for s in seeds:
        m = s.summary
        st = m.dispersion_stroboscopic
        print(f"{s.seed:4d}  {m.steady_from:11.1f}  {m.dispersion!s:18}  {st!s:18}  {m.energy!s:18} {m.collision_rate:.3f}")

    d = stats.combine_seeds([s.summary.dispersion.mean for s in seeds], [s.summary.dispersion.se for s in seeds])
    print(f"\nD over {d.n} seeds: {d}")
    print(f"  block se {d.block_se:.3g}, seed sd {d.seed_sd:.3g}, seed se {d.seed_se:.3g}")
    if d.low:
        print(f"  best split: {len(d.low)} seeds at {d.low_mean:.3f}, {len(d.high)} at {d.high_mean:.3f}, "
              f"separation {d.separation:.2f}, p = {d.p_bimodal:.2g}, bimodal: {d.bimodal}")
        for name, group in (("lower", d.low), ("upper", d.high)):
            members = [seeds[i] for i in group]
            e = stats.combine_seeds([s.summary.energy.mean for s in members], [s.summary.energy.se for s in members])
            rate = np.array([s.summary.collision_rate for s in members])
            strobe = [s.summary.dispersion_stroboscopic for s in members]
            print(f"  {name} group, seeds {[s.seed for s in members]}:")
            print(f"    E = {e}, collision rate {rate.mean():.4f} +- {rate.std(ddof=1) / np.sqrt(len(rate)):.2g}")
            if all(x is not None for x in strobe):
                sm = stats.combine_seeds([x.mean for x in strobe if x is not None], [x.se for x in strobe if x is not None])
                print(f"    stroboscopic D = {sm}")
            profiles = [s.profile for s in members if s.profile is not None]
            if profiles and len({len(p.mean) for p in profiles}) == 1:
                prof = np.mean([p.mean for p in profiles], axis=0)
                print("    D(phase) " + " ".join(f"{v:.2f}" for v in prof) + f"  (phases {profiles[0].phase[0]:.1f} ... {profiles[0].phase[-1]:.1f})")
    # The time series: windows of D (after the first --skip time units), each in the state
    # whose D range holds it (--levels cut D into ranges), with its E and collision rate.
    cuts = [float(v) for v in args.levels.split(",")] if args.levels else []
    names = "ABCDEFGH"[: len(cuts) + 1]
    print(f"\nwindows of {args.window:g} time units from t = {args.skip:g}, states by D: "
          + ", ".join(f"{n} {r}" for n, r in zip(names, _ranges(cuts))))
    per_state: dict[str, list[tuple[float, float, float]]] = {n: [] for n in names}
    for s in seeds:
        _, w, we, rate = windows(s, args.window, args.skip)
        states = "".join(names[int(np.searchsorted(cuts, v))] for v in w)
        for state, dv, ev, rv in zip(states, w, we, rate):
            per_state[state].append((dv, ev, rv))
        switches = sum(a != b for a, b in zip(states, states[1:]))
        print(f"  seed {s.seed:3d}: {states}  ({switches} changes)")
    total = sum(len(v) for v in per_state.values())
    for n, v in per_state.items():
        if v:
            arr = np.array(v)
            print(f"  state {n}: {len(v) / total:.0%} of windows, D {arr[:, 0].mean():.2f}, "
                  f"E {arr[:, 1].mean():.3f} (sd {arr[:, 1].std(ddof=1) if len(v) > 1 else float('nan'):.3f}), "
                  f"collision rate {arr[:, 2].mean():.3f} (sd {arr[:, 2].std(ddof=1) if len(v) > 1 else float('nan'):.3f})")


def _ranges(cuts: list[float]) -> list[str]:
    edges = ["0"] + [f"{c:g}" for c in cuts] + ["inf"]
    return [f"[{a}, {b})" for a, b in zip(edges, edges[1:])]

if __name__ == "__main__":
    main()
