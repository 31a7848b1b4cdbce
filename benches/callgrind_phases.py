#!/usr/bin/env python3
"""Instruction counts per phase of a step, from a callgrind profile of `profile_step`.

    cargo build --profile profiling -p sandstir --example profile_step
    RAYON_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file=cg.out \
        target/profiling/examples/profile_step 200000 30 paper
    python3 benches/callgrind_phases.py cg.out 200000 40

Self costs (`callgrind_annotate`, exclusive) are grouped by the function the code was inlined
into, so rayon's worker threads and the calling thread add up. The divisor is N x the number
of steps the example ran (its warm-up included); setup (building the initial state) is listed
apart and not divided.
"""
import re
import subprocess
import sys

PHASES = [
    ("setup (initial state, not per step)", r"Simulation::new|sim::init|initial|Particles::validate|fluid_velocity_fn"),
    ("free flight", r"flight::|fastmath|loop4|loop2|hooked|each4|each2"),
    ("cell keys and counts (fused into the flight)", r"Counter::block|cell_keys"),
    ("cell index (prefix sums, scatter)", r"CellGrid::finish|run_chunks"),
    ("physical reorder (every 8 steps)", r"sort_counted|permute_in_place|gather|reorder::|permute_local|shuffle_"),
    ("second index level (crowded cells)", r"build_sub_index"),
    ("collisions", r"fixed_rate::|ntc::|collide::|rng::|xoshiro|Xoshiro|hypot|log"),
    ("analysis and bookkeeping", r"boxcount|analysis::|record|Simulation::step|totals|series"),
]


def main() -> None:
    path, n, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    out = subprocess.run(
        ["callgrind_annotate", "--inclusive=no", "--auto=no", "--threshold=100", path],
        check=True, capture_output=True, text=True,
    ).stdout
    totals = {name: 0 for name, _ in PHASES}
    other = 0
    grand = 0
    for line in out.splitlines():
        m = re.match(r"\s*([\d,]+) \([ \d.]+%\)\s+(\S.*)$", line)
        if not m or "PROGRAM TOTALS" in line:
            continue
        ir = int(m.group(1).replace(",", ""))
        func = m.group(2).split(":", 1)[-1]
        grand += ir
        for name, pat in PHASES:
            if re.search(pat, func):
                totals[name] += ir
                break
        else:
            other += ir
    per_step = grand - totals[PHASES[0][0]]
    print(f"| phase | instructions per particle-step | share |")
    print(f"|---|---|---|")
    for name, _ in PHASES[1:]:
        print(f"| {name} | {totals[name] / (n * steps):.1f} | {100 * totals[name] / per_step:.1f} % |")
    print(f"| other (runtime, allocation) | {other / (n * steps):.1f} | {100 * other / per_step:.1f} % |")
    print(f"| **total per particle-step** | **{per_step / (n * steps):.1f}** | |")
    print(f"\nsetup: {totals[PHASES[0][0]] / n:.0f} instructions per particle, once")


if __name__ == "__main__":
    main()
