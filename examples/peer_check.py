#!/usr/bin/env python3
"""Reference numbers for the paper's eight cases from the independent Numba peer.

Runs /work/shared/peers/numba_paper.py (the paper's fixed-rate neighbourhood DSMC, written
separately from sandstir; nothing here reads sandstir) for every case 1a 1b 1c 1d 3a 3b 3c 3d
with seeds 1-4 (3c: seeds 1-16), --init fluid, the case presets (N, T, alpha, tau, tau_c, r,
dt, t_end = 500), one thread, and a '# series' record every DELTA:
DELTA = 0.1 for 1a-1c (T = 10), T/10 for the others (1d, 3d: 0.02; 3a-3c: 0.1).

Record placement: the peer prints a record after every round(DELTA/dt) steps (istep % every
== 0, t = istep dt).  For every preset DELTA is a whole number of steps (1a: 10, 1b/1c: 50,
1d/3d: 10, 3a-3c: 10) and that number divides the period in steps, so the records sit at
exact fixed phases of the sine flow (checked by this script: the header's dt, and every printed
t against k DELTA).

Analysis (MODEL.md 7.1), per run, window 250 <= t < 500 (whole periods; T divides 250):
records are laid out as (periods, T/DELTA phase bins); phase bin 0 is t = kT, the switch at
the start of a period.
* uniform: mean over the phase bins of the per-bin means (= mean of all window records);
* strobe: mean of the bin-0 records;
* error of each: the window's periods are cut into 10 contiguous blocks (numpy.array_split),
  the block value is the same statistic over the block's periods, se = sd(blocks)/sqrt(10);
* profile: per phase bin, the mean over periods and the same 10-block standard error.
Over the k seeds of a case: mean of the seed values, seed-to-seed sd (ddof = 1), and
err = max(sqrt(sum se_i^2)/k, sd/sqrt(k)).  Profiles are combined over seeds the same way.

Outputs: raw series /tmp/peers/CASE_seedK.txt; tables docs/images/repro/peer_summary.tsv,
peer_seeds.tsv and peer_profiles.tsv (paths relative to the repository root).

Command (from the repository root; the venv holds numpy 2.4.6 and numba 0.68.1):

    /tmp/peervenv/bin/python examples/peer_check.py              # run the peer, then analyse
    /tmp/peervenv/bin/python examples/peer_check.py --analyse-only   # re-analyse /tmp/peers

Existing complete raw files are reused unless --rerun is given.  Run time on the shared
2-core machine (one peer process at a time, --threads 1): 44 runs, 21.9 min wall in total
(20-67 s per run); the simulation itself is 4.2 min of that (1b/1c ~20 s per seed, the others
0.6-7 s), the rest is Numba compilation and start-up, ~20-30 s per process.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

PEER = Path("/work/shared/peers/numba_paper.py")
#: Raw peer output, per time-step rule (see --dt).
RAW_DIRS = {"sandstir": Path("/tmp/peers_dt"), "preset": Path("/tmp/peers")}
#: Prefix of the tables written, per time-step rule: the comparison with sandstir reads
#: peer_*.tsv, the runs at the same dt as sandstir's.
PREFIXES = {"sandstir": "peer", "preset": "peer_preset"}
OUT_DIR = Path(__file__).resolve().parent.parent / "docs" / "images" / "repro"
RULE = "sandstir"

T_START = 250.0
T_END = 500.0
N_BLOCKS = 10


@dataclass(frozen=True)
class Case:
    name: str
    period: float
    delta: float
    seeds: tuple[int, ...]
    #: sandstir's automatic dt for the bundled scene (`sandstir check paper/figXX`): the
    #: period over a whole number of steps, at most tau_c/20 with collisions.
    sandstir_dt: float


CASES: tuple[Case, ...] = (
    Case("1a", 10.0, 0.1, (1, 2, 3, 4), 10.0 / 7900),
    Case("1b", 10.0, 0.1, (1, 2, 3, 4), 10.0 / 20000),
    Case("1c", 10.0, 0.1, (1, 2, 3, 4), 10.0 / 20000),
    Case("1d", 0.2, 0.02, (1, 2, 3, 4), 0.2 / 790),
    Case("3a", 1.0, 0.1, (1, 2, 3, 4), 1.0 / 400),
    Case("3b", 1.0, 0.1, (1, 2, 3, 4), 1.0 / 400),
    Case("3c", 1.0, 0.1, tuple(range(1, 17)), 1.0 / 400),
    Case("3d", 0.2, 0.02, (1, 2, 3, 4), 0.2 / 790),
)


@dataclass(frozen=True)
class Stat:
    value: float
    se: float


@dataclass(frozen=True)
class SeedResult:
    seed: int
    d_uniform: Stat
    d_strobe: Stat
    e_uniform: Stat
    e_strobe: Stat
    profile_mean: FloatArray
    profile_se: FloatArray


@dataclass(frozen=True)
class Combined:
    mean: float
    err: float
    seed_sd: float


def raw_path(case: Case, seed: int) -> Path:
    return RAW_DIRS[RULE] / f"{case.name}_seed{seed}.txt"


def is_complete(path: Path) -> bool:
    if not path.exists():
        return False
    lines = path.read_text().splitlines()
    return bool(lines) and lines[-1].startswith("particle_steps_per_s=")


def run_peer(case: Case, seed: int, python: str) -> float:
    """Run one peer process (one thread); return its wall time in seconds."""
    path = raw_path(case, seed)
    cmd = [python, str(PEER), "--case", case.name, "--seed", str(seed), "--init", "fluid",
           "--threads", "1", "--print-every", repr(case.delta)]
    if RULE == "sandstir":
        cmd += ["--dt", repr(case.sandstir_dt)]
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    t0 = time.perf_counter()
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"peer failed ({' '.join(cmd)}):\n{res.stderr}")
    tmp = path.with_suffix(".tmp")
    tmp.write_text(res.stdout)
    tmp.replace(path)
    return wall


_SERIES = re.compile(r"^# series t=(\S+) E=(\S+) T=(\S+) D=(\S+)")
_DT = re.compile(r"\bdt=(\S+)")


def parse(path: Path, case: Case) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(t, E, D) of the '# series' lines; checks that records sit at fixed phases."""
    ts: list[float] = []
    es: list[float] = []
    ds: list[float] = []
    dt = math.nan
    for line in path.read_text().splitlines():
        if line.startswith("# numba_paper"):
            m = _DT.search(line)
            if m is not None:
                dt = float(m.group(1))
        m = _SERIES.match(line)
        if m is not None:
            ts.append(float(m.group(1)))
            es.append(float(m.group(2)))
            ds.append(float(m.group(4)))
    every = round(case.delta / dt)
    per_steps = round(case.period / dt)
    # The header prints dt to 6 significant digits (5e-6 relative), far below the 1/every that a
    # grid off by one step would show; the printed times are checked exactly below.
    if abs(every * dt - case.delta) > 1e-5 * case.delta or per_steps % every != 0:
        raise ValueError(f"{path}: dt = {dt} does not give records at fixed phases "
                         f"(every = {case.delta / dt} steps, period = {case.period / dt})")
    t = np.array(ts, dtype=np.float64)
    k = np.rint(t / case.delta)
    if np.any(np.abs(t - k * case.delta) > 1e-6 * np.maximum(t, 1.0)):
        raise ValueError(f"{path}: printed times are not multiples of {case.delta}")
    return t, np.array(es, dtype=np.float64), np.array(ds, dtype=np.float64)


def window(t: FloatArray, x: FloatArray, case: Case) -> FloatArray:
    """Records with T_START <= t < T_END as a (periods, bins) array; bin 0 is t = kT."""
    nbins = round(case.period / case.delta)
    nper = round((T_END - T_START) / case.period)
    k = np.rint(t / case.delta).astype(np.int64)
    k0 = round(T_START / case.delta)
    sel = (k >= k0) & (k < k0 + nper * nbins)
    kk = k[sel] - k0
    if kk.size != nper * nbins or np.any(kk != np.arange(nper * nbins)):
        raise ValueError(f"{case.name}: incomplete window ({kk.size} of {nper * nbins} records)")
    out: FloatArray = x[sel].reshape(nper, nbins)
    return out


def block_stat(per_period: FloatArray) -> Stat:
    """Mean over periods and the 10-block standard error (blocks of contiguous periods)."""
    blocks = np.array([b.mean() for b in np.array_split(per_period, N_BLOCKS)],
                      dtype=np.float64)
    return Stat(float(per_period.mean()),
                float(blocks.std(ddof=1)) / math.sqrt(N_BLOCKS))


def analyse_run(case: Case, seed: int) -> SeedResult:
    t, e, d = parse(raw_path(case, seed), case)
    dw = window(t, d, case)
    ew = window(t, e, case)
    # phase-uniform mean over a set of whole periods = mean over bins of per-bin means
    prof = [block_stat(dw[:, j]) for j in range(dw.shape[1])]
    return SeedResult(
        seed=seed,
        d_uniform=block_stat(dw.mean(axis=1)),
        d_strobe=block_stat(dw[:, 0]),
        e_uniform=block_stat(ew.mean(axis=1)),
        e_strobe=block_stat(ew[:, 0]),
        profile_mean=np.array([p.value for p in prof], dtype=np.float64),
        profile_se=np.array([p.se for p in prof], dtype=np.float64),
    )


def combine(values: FloatArray, ses: FloatArray) -> Combined:
    k = values.size
    sd = float(values.std(ddof=1)) if k > 1 else math.nan
    err = math.sqrt(float(np.sum(ses ** 2))) / k
    if k > 1:
        err = max(err, sd / math.sqrt(k))
    return Combined(float(values.mean()), err, sd)


def combine_stats(stats: list[Stat]) -> Combined:
    return combine(np.array([s.value for s in stats], dtype=np.float64),
                   np.array([s.se for s in stats], dtype=np.float64))


def fmt(x: float) -> str:
    return f"{x:.6g}"


def analyse() -> None:
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    summary = ["\t".join(["case", "seeds", "D_uniform", "D_uniform_err", "D_uniform_seed_sd",
                          "D_strobe", "D_strobe_err", "E_uniform", "E_uniform_err",
                          "E_strobe", "E_strobe_err"])]
    seeds_rows = ["\t".join(["case", "seed", "D_uniform", "D_uniform_se", "D_strobe",
                             "D_strobe_se", "E_uniform", "E_strobe"])]
    prof_rows = ["\t".join(["case", "phase", "D_mean", "D_err"])]
    for case in CASES:
        res = [analyse_run(case, s) for s in case.seeds]
        du = combine_stats([r.d_uniform for r in res])
        ds = combine_stats([r.d_strobe for r in res])
        eu = combine_stats([r.e_uniform for r in res])
        es = combine_stats([r.e_strobe for r in res])
        summary.append("\t".join([case.name, str(len(res)), fmt(du.mean), fmt(du.err),
                                  fmt(du.seed_sd), fmt(ds.mean), fmt(ds.err), fmt(eu.mean),
                                  fmt(eu.err), fmt(es.mean), fmt(es.err)]))
        for r in res:
            seeds_rows.append("\t".join([case.name, str(r.seed), fmt(r.d_uniform.value),
                                         fmt(r.d_uniform.se), fmt(r.d_strobe.value),
                                         fmt(r.d_strobe.se), fmt(r.e_uniform.value),
                                         fmt(r.e_strobe.value)]))
        means = np.stack([r.profile_mean for r in res])
        ses = np.stack([r.profile_se for r in res])
        for j in range(means.shape[1]):
            c = combine(means[:, j], ses[:, j])
            # The phase as a fraction of the period (0: t = kT), as sandstir.stats reports it.
            prof_rows.append("\t".join([case.name, f"{j / means.shape[1]:.6g}", fmt(c.mean),
                                        fmt(c.err)]))
        print(f"{case.name}: D_uniform = {du.mean:.4f} +- {du.err:.4f} (seed sd {du.seed_sd:.4f})"
              f"  D_strobe = {ds.mean:.4f} +- {ds.err:.4f}"
              f"  E_uniform = {eu.mean:.5g} +- {eu.err:.2g}  E_strobe = {es.mean:.5g}"
              f" +- {es.err:.2g}")
    prefix = PREFIXES[RULE]
    (OUT_DIR / f"{prefix}_summary.tsv").write_text("\n".join(summary) + "\n")
    (OUT_DIR / f"{prefix}_seeds.tsv").write_text("\n".join(seeds_rows) + "\n")
    (OUT_DIR / f"{prefix}_profiles.tsv").write_text("\n".join(prof_rows) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0] if __doc__ else None)
    ap.add_argument("--analyse-only", action="store_true",
                    help="do not run the peer; re-analyse the files in /tmp/peers")
    ap.add_argument("--rerun", action="store_true",
                    help="run the peer even where a complete raw file exists")
    ap.add_argument("--dt", choices=("sandstir", "preset"), default="sandstir",
                    help="time step: sandstir's automatic dt of each scene (default; writes "
                         "peer_*.tsv, raw files in /tmp/peers_dt) or the peer's own preset "
                         "(writes peer_preset_*.tsv, raw files in /tmp/peers)")
    ap.add_argument("--python", default=sys.executable,
                    help="python with numpy and numba for the peer (default: this one)")
    a = ap.parse_args(argv)
    global RULE
    RULE = a.dt
    if not a.analyse_only:
        RAW_DIRS[RULE].mkdir(parents=True, exist_ok=True)
        total = 0.0
        for case in CASES:
            for seed in case.seeds:
                if not a.rerun and is_complete(raw_path(case, seed)):
                    continue
                w = run_peer(case, seed, a.python)
                total += w
                print(f"ran {case.name} seed {seed}: {w:.1f} s (total {total / 60:.1f} min)",
                      flush=True)
    analyse()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
