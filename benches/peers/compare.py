#!/usr/bin/env python3
"""sandstir beside its plain NumPy peer (numpy_paper.py) on the same scene, in one run.

    python benches/peers/compare.py --n 20000 --t-end 2      # the benchmark (a few minutes)
    python benches/peers/compare.py --quick                  # seconds, for CI

For each seed the scene (default: the bundled paper/fig1b with N and t_end changed) runs in
sandstir with one thread (RAYON_NUM_THREADS=1, set before sandstir is imported, so in a child
process), in sandstir with all threads (another child process), and in the NumPy peer. Both
take every number from the engine's resolved scene and plan (`sim.scene`, `sim.plan`: dt, tau,
tau_c, r, alpha, T, L, R, per_box), so they do the same work: the same N, the same number of
steps, the same collision probability per step. The table gives

  * throughput in particle-steps per second (N * steps / wall time of the run itself; setup
    and the statistics are not timed) and the ratio engine / peer;
  * the statistics at t_end, mean +- standard error over seeds:
      E = <|v|^2>, D = index of dispersion of the box counts (docs/model.md 7), and the collision
      rate per particle per unit time, 2 * (pairs collided) / (N t_end) (participation
      convention, docs/model.md Decision 2: 1/tau_c times the probability of having a neighbour);
    each must agree within 3 combined standard errors (PASS/FAIL; exit status 1 on a FAIL).

Two deterministic checks come first: the free flight alone (collisions off, a short period so
that the run crosses ten sine-flow switches) must match the engine to rounding from the same
initial state, and the peer's box counting must give the engine's D on the engine's positions.
The engine's one-thread and all-thread runs must also be bit-identical (Decision: results
never depend on the thread count).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import numpy_paper  # noqa: E402  (the peer; imports only NumPy)


# ------------------------------------------------------------------------- engine side
def engine_scene(args, seed):
    """The engine's Simulation for one seed. Records only at t_end: the peer records nothing
    along the way, so the engine should not pay for a time series either."""
    import sandstir

    return sandstir.Simulation(
        args.scene,
        particles__count=args.n,
        run__t_end=args.t_end,
        run__seed=seed,
        output__every=args.t_end,
        output__snapshot_every=args.t_end,
    )


def engine_worker(args):
    """Child process: run the engine for every seed and print one JSON line per seed."""
    for seed in args.seed_list:
        sim = engine_scene(args, seed)
        t0 = time.perf_counter()
        sim.run()
        wall = time.perf_counter() - t0
        x, y = np.asarray(sim.x), np.asarray(sim.y)
        order = np.argsort(np.asarray(sim.ids))  # slot order -> particle-id order
        rec = dict(
            seed=seed,
            wall=wall,
            n=sim.n,
            steps=sim.steps,
            t=sim.t,
            energy=sim.energy,
            dispersion=sim.dispersion().d,
            dispersion_peer_formula=numpy_paper.dispersion(
                x, y, sim.scene["box"]["length"], sim.scene["analysis"]["per_box"]),
            totals=sim.totals,
            # A fingerprint of the final state, to check thread-count independence.
            fingerprint=float(np.asarray(sim.vx)[order] @ np.arange(1.0, sim.n + 1)),
        )
        print(json.dumps(rec), flush=True)


def run_engine(args, threads):
    """Runs engine_worker in a child with RAYON_NUM_THREADS = threads (None: all threads)."""
    env = dict(os.environ)
    if threads is None:
        env.pop("RAYON_NUM_THREADS", None)
    else:
        env["RAYON_NUM_THREADS"] = str(threads)
    cmd = [sys.executable, os.path.abspath(__file__), "--_engine-worker",
           "--scene", args.scene, "--n", str(args.n), "--t-end", repr(args.t_end),
           "--seeds", str(args.seeds), "--first-seed", str(args.first_seed)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def flight_check(n=2000, seed=3):
    """Free flight only, same initial state in both: max deviation after 400 steps that cross
    ten switches of the sine flow (T = 0.02, alpha = 0.1, dt = T/80)."""
    import sandstir

    sim = sandstir.Simulation("paper/fig1b", {"collisions": {"model": "none"}},
                              particles__count=n, flow__period=0.02, flow__alpha=0.1,
                              run__t_end=0.1, run__dt=0.00025, run__seed=seed)
    sc = json.loads(json.dumps(sim.scene))
    sc["collisions"] = {"model": "paper", "tau_c": math.inf, "restitution": 1.0}
    peer = numpy_paper.from_scene(sc, dict(sim.plan, radius=None), seed=seed)
    sim.set_state(np.c_[peer.x, peer.y], np.c_[peer.vx, peer.vy])
    sim.run()
    peer.run(sim.t_end)
    o = np.argsort(np.asarray(sim.ids))
    L = sc["box"]["length"]
    dev = 0.0
    for a, b in ((sim.x, peer.x), (sim.y, peer.y)):
        d = np.asarray(a)[o] - b
        dev = max(dev, float(np.abs(d - L * np.round(d / L)).max()))
    for a, b in ((sim.vx, peer.vx), (sim.vy, peer.vy)):
        dev = max(dev, float(np.abs(np.asarray(a)[o] - b).max()))
    return dev, sim.steps, peer.steps


# ------------------------------------------------------------------------- peer side
def run_peer(scene, plan, seed):
    peer = numpy_paper.from_scene(scene, plan, seed=seed)
    t0 = time.perf_counter()
    peer.run(scene["run"]["t_end"])
    wall = time.perf_counter() - t0
    return dict(seed=seed, wall=wall, n=peer.n, steps=peer.steps, t=peer.t,
                energy=peer.energy, dispersion=peer.dispersion(),
                totals=dict(collisions=peer.collisions, initiations=peer.initiations,
                            lonely=peer.lonely, still=peer.still),
                rounds=peer.rounds / max(peer.steps, 1),
                deferred=peer.deferred / max(peer.initiations, 1))


# ------------------------------------------------------------------------- statistics
def stats(runs):
    """Per-seed statistics: E, D, collision rate (participation: 2 pairs / (N t))."""
    out = {"E": [], "D": [], "rate": [], "init": [], "lonely": []}
    for r in runs:
        n, t, tot = r["n"], r["t"], r["totals"]
        out["E"].append(r["energy"])
        out["D"].append(r["dispersion"])
        out["rate"].append(2.0 * tot["collisions"] / (n * t))
        out["init"].append(tot["initiations"] / (n * r["steps"]))
        out["lonely"].append(tot["lonely"] / max(tot["initiations"], 1))
    return {k: np.array(v) for k, v in out.items()}


def mean_se(a):
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="paper/fig1b", help="bundled scene or TOML path")
    ap.add_argument("--n", type=int, default=20000, help="particle count N")
    ap.add_argument("--t-end", type=float, default=2.0, help="simulated time")
    ap.add_argument("--seeds", type=int, default=4, help="number of seeds (>= 2)")
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="N = 2000, t_end = 0.05, 6 seeds (seconds; for CI)")
    ap.add_argument("--no-all-threads", action="store_true",
                    help="skip the engine run with all threads")
    ap.add_argument("--_engine-worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.quick:
        args.n, args.t_end, args.seeds = 2000, 0.05, 6
    if args.seeds < 2:
        ap.error("--seeds must be at least 2 (standard errors over seeds)")
    args.seed_list = list(range(args.first_seed, args.first_seed + args.seeds))
    if args._engine_worker:
        engine_worker(args)
        return 0

    t_start = time.perf_counter()
    import sandstir  # this process only resolves scenes; the engine runs in children

    sim = engine_scene(args, args.first_seed)
    scene, plan = json.loads(json.dumps(sim.scene)), dict(sim.plan)
    scene["run"]["t_end"] = args.t_end
    co = scene["collisions"]
    print(f"scene {args.scene}: N = {args.n}, t_end = {args.t_end}, dt = {plan['dt']:g} "
          f"({plan['steps']} steps), tau = {scene['drag']['tau']:g}, tau_c = {co['tau_c']:g}, "
          f"r = {co['restitution']:g}, alpha = {scene['flow']['alpha']:g}, "
          f"T = {scene['flow']['period']:g}, L = {scene['box']['length']:g}, "
          f"R = {plan['radius']:.6g}, p = {plan['collision_probability']:g}, "
          f"seeds {args.seed_list}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} logical CPUs, load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}; numpy {np.__version__}")
    failed = False

    # Deterministic checks.
    p_peer = plan["dt"] / (2.0 * co["tau_c"])
    if not math.isclose(p_peer, plan["collision_probability"], rel_tol=1e-12):
        print(f"FAIL: collision probability {p_peer} != engine's {plan['collision_probability']}")
        failed = True
    dev, s_eng, s_peer = flight_check()
    ok = dev < 1e-9 and s_eng == s_peer
    failed |= not ok
    print(f"free flight vs engine (collisions off, 10 switches, {s_eng} steps): "
          f"max |diff| = {dev:.2e}  {'PASS' if ok else 'FAIL'}")

    # The runs.
    eng1 = run_engine(args, 1)
    engall = None if args.no_all_threads else run_engine(args, None)
    peer = [run_peer(scene, plan, s) for s in args.seed_list]

    dmax = max(abs(r["dispersion"] - r["dispersion_peer_formula"]) for r in eng1)
    ok = dmax < 1e-12
    failed |= not ok
    print(f"box counting D, peer formula on engine positions: max |diff| = {dmax:.1e}  "
          f"{'PASS' if ok else 'FAIL'}")
    if engall is not None:
        same = all(a["fingerprint"] == b["fingerprint"] and a["totals"] == b["totals"]
                   for a, b in zip(eng1, engall))
        failed |= not same
        print(f"engine 1 thread vs all threads: {'bit-identical PASS' if same else 'differ FAIL'}")
    work_ok = all(p["n"] == e["n"] and p["steps"] == e["steps"] for p, e in zip(peer, eng1))
    failed |= not work_ok
    print(f"same work (N and steps per seed): {'PASS' if work_ok else 'FAIL'}")

    # Throughput.
    def tput(runs):
        ps = sum(r["n"] * r["steps"] for r in runs)
        return ps / sum(r["wall"] for r in runs)

    tp_peer = tput(peer)
    print()
    print("| code | particle-steps/s | wall per seed (s) | engine / peer |")
    print("|---|---|---|---|")
    rows = [("sandstir, 1 thread", eng1)]
    if engall is not None:
        rows.append((f"sandstir, all threads ({os.cpu_count()})", engall))
    rows.append(("NumPy peer", peer))
    for name, runs in rows:
        tp = tput(runs)
        print(f"| {name} | {tp:.3g} | {np.mean([r['wall'] for r in runs]):.2f} | "
              f"{tp / tp_peer:.1f} |")

    # Statistics.
    se, sp = stats(eng1), stats(peer)
    print()
    print(f"statistics at t = {args.t_end:g}, mean +- standard error over {args.seeds} seeds")
    print()
    print("| statistic | sandstir | NumPy peer | diff / combined SE | check |")
    print("|---|---|---|---|---|")
    labels = {"E": "E = <v^2>", "D": "D (box counting)",
              "rate": "collisions / particle / time", "init": "initiations / particle / step",
              "lonely": "fraction of initiators without neighbour"}
    for key in ("E", "D", "rate", "init", "lonely"):
        (me, ee), (mp, ep) = mean_se(se[key]), mean_se(sp[key])
        z = (me - mp) / math.hypot(ee, ep) if (ee or ep) else 0.0
        gated = key in ("E", "D", "rate")
        verdict = ("PASS" if abs(z) <= 3.0 else "FAIL") if gated else "(info)"
        failed |= gated and abs(z) > 3.0
        print(f"| {labels[key]} | {me:.5g} +- {ee:.2g} | {mp:.5g} +- {ep:.2g} | {z:+.2f} | "
              f"{verdict} |")
    print()
    print(f"peer: {np.mean([r['rounds'] for r in peer]):.2f} conflict rounds per step; "
          f"{100 * np.mean([r['deferred'] for r in peer]):.2f} % of initiations deferred to a "
          f"later round (these would be lost without the compensation); "
          f"expected collision rate without clustering (1 - e^-(n pi R^2)) / tau_c = "
          f"{(1 - math.exp(-args.n * math.pi * plan['radius'] ** 2 / scene['box']['length'] ** 2)) / co['tau_c']:.4g}")
    print(f"total wall time {time.perf_counter() - t_start:.0f} s; "
          f"{'FAIL' if failed else 'all checks PASS'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
