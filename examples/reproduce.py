"""Reproduce López & Puglisi, "Sand stirred by chaotic advection": the eight panels of figures
1 and 3, the two P(m) panels of figure 2, and the studies of docs/REPRODUCTION.md.

    python examples/reproduce.py --out repro            # full run (about 15 min on 2 cores)
    python examples/reproduce.py --out repro --quick    # smoke test (about 1 min)

Every run goes through ``sandstir.Simulation``; steady state and error bars come from
``sandstir.stats`` (the steady state starts where the energy's relative fluctuation over every
later window of 10 records stays below 5 %, docs/model.md 6 and stats.py). D is block-averaged over
the steady part of each run (10 blocks) and pooled over seeds: the mean of the seed means, with
standard error sqrt(sum se_i^2) / K. A state is "clustered" when D exceeds the null value 1 by
more than 3 se (docs/model.md 7), "homogeneous" when |D - 1| <= 3 se and "sub-Poisson" below.

Written to OUT: fig1a.png ... fig3d.png (positions at t_end, seed 1), fig2.png (P(m) averaged
over the steady state and the seeds, against Poisson(N/M)), table.md / table.csv (the eight
panels), sensitivity.md / .csv / .png (the paper's open choices), elastic.md / .csv / .png
(the sweep over tau/tau_c at r = 1 and 0.99), fig3c.md / .png (what happens to figure 3c),
phase.md / .csv / .png (D over tau/tau_c and tau_c/tau_f at two restitutions; computed here
with a plain loop, examples/phase_diagram.py does the same grid with ``sandstir.sweep``) and
summary.json (everything, for the report). Progress lines go to stderr.

Scenes run in a pool of ``--jobs`` processes with one engine thread each (RAYON_NUM_THREADS=1).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sandstir.stats import regime

import numpy as np

PANELS = ["1a", "1b", "1c", "1d", "3a", "3b", "3c", "3d"]
SCENES = {p: f"paper/fig{p}" for p in PANELS}
COLLISIONAL = ["1b", "1c", "1d", "3b", "3c", "3d"]

#: What the paper says each panel shows (its text and captions, in short).
PAPER_SAYS = {
    "1a": "homogeneous",
    "1b": "clustered",
    "1c": "clustered",
    "1d": "homogeneous",
    "3a": "clustered",
    "3b": "homogeneous",
    "3c": "clustered",
    "3d": "homogeneous",
}

#: Shorthand of the paper's fit lambda T = 1.96 ln(3.35 alpha), as the paper writes it.
def lyapunov_fit(alpha: float, period: float) -> float:
    return 1.96 * math.log(3.35 * alpha) / period


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------------
# Jobs: one simulation (or one Lyapunov measurement) each, run in a worker process.


@dataclass
class Job:
    group: str  # "main", "sens", "elastic", "fig3c", "phase", "lyap"
    key: str  # identifies the job inside its group
    scene: str
    overrides: dict[str, Any]
    seed: int = 1
    pm: bool = False  # accumulate P(m) over the records
    positions: bool = False  # keep the final positions
    probe: bool = False  # record crowding and relative-speed probes (figure 3c)
    dt_factor: float = 1.0  # multiply the automatic time step
    meta: dict[str, Any] = field(default_factory=dict)


def _crowd(sim: Any) -> tuple[float, float, float]:
    """Largest number of particles within the collision radius of one particle, the mean
    number of neighbours, and the median relative speed of neighbour pairs (docs/model.md 8.3).
    Models without a neighbourhood (hard-disk NTC) are probed with the default L / sqrt(pi N)."""
    length = float(sim.scene["box"]["length"])
    radius = sim.plan["radius"] or length / math.sqrt(math.pi * sim.n)
    p = np.array(sim.positions)
    v = np.array(sim.velocities)
    d = p[:, None, :] - p[None, :, :]
    d -= length * np.round(d / length)
    near = (d**2).sum(-1) < radius**2
    np.fill_diagonal(near, False)
    counts = near.sum(1)
    i, j = np.nonzero(np.triu(near))
    g = np.linalg.norm(v[i] - v[j], axis=1) if i.size else np.array([np.nan])
    return float(counts.max() + 1), float(counts.mean()), float(np.median(g))


def run_job(job: Job) -> dict[str, Any]:
    import sandstir
    from sandstir import stats

    out: dict[str, Any] = {"group": job.group, "key": job.key, "seed": job.seed, "meta": job.meta}
    if job.group == "lyap":
        t0 = time.perf_counter()
        lam, se = sandstir.lyapunov(job.scene, job.overrides, seed=job.seed, **job.meta.get("kw", {}))
        out.update(lam=lam, lam_se=se, wall=time.perf_counter() - t0)
        return out
    overrides = dict(job.overrides)
    overrides["run.seed"] = job.seed
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = sandstir.Simulation(job.scene, overrides)
        if job.dt_factor != 1.0:
            overrides["run.dt"] = sim.dt * job.dt_factor
            sim = sandstir.Simulation(job.scene, overrides)
    out["warnings"] = sorted({str(w.message) for w in caught})
    hist_t: list[float] = []
    hists: list[np.ndarray] = []
    probes: list[tuple[float, ...]] = []

    def callback(s: Any) -> None:
        if job.pm:
            hist_t.append(s.t)
            hists.append(np.bincount(s.box_counts().ravel()))
        if job.probe:
            probes.append((s.t, *_crowd(s)))

    t0 = time.perf_counter()
    status = "completed"
    try:
        sim.run(callback=callback if (job.pm or job.probe) else None)
    except sandstir.CollapseError as e:  # only with collisions.on_collapse = "stop"
        status = f"collapse: {e}"
    out["wall"] = time.perf_counter() - t0
    series = sim.series
    # The sine flow forces E and D periodically, and the records sit at fixed phases of its
    # period (docs/model.md Decision 9): the steady-state rule runs on period means, and D and
    # E are phase-uniform averages over whole periods, with their stroboscopic values at the
    # switch (stats.summarize with period=).
    period = stats.flow_period(sim.scene)
    summary = stats.summarize(series, sim.n, period=period)
    # The same numbers over the fixed window [t_end/2, t_end) that examples/peer_check.py uses
    # for the Numba peer (the same sampling in both implementations).
    if period is not None and series["t"][-1] >= 2 * period:
        half = 0.5 * float(series["t"][-1])
        start = math.ceil(half / period - 1e-9) * period
        for key, name in (("dispersion", "D"), ("energy", "E")):
            try:
                prof = stats.phase_profile(series, period, key=key, start=start)
            except ValueError:
                continue
            out[f"{name}_half"] = (prof.uniform.mean, prof.uniform.se)
            out[f"{name}_half_strobe"] = (prof.stroboscopic.mean, prof.stroboscopic.se)
            if key == "dispersion":
                out["profile_half"] = {"phase": np.asarray(prof.phase).tolist(),
                                       "mean": np.asarray(prof.mean).tolist(), "se": np.asarray(prof.se).tolist()}
    out.update(
        status=status,
        n=sim.n,
        t=sim.t,
        dt=sim.dt,
        steps=sim.steps,
        summary=summary.as_row(),
        period=period,
        totals=sim.totals,
        diagnostics=[{k: (str(v) if k == "kind" else v) for k, v in d.items()} for d in sim.diagnostics],
        timescales=sim.timescales,
        radius=sim.plan.get("radius"),
        series={k: np.asarray(v, dtype=float).tolist() for k, v in series.items()},
    )
    if job.pm:
        t_hist = np.asarray(hist_t)
        t_from = summary.steady_from if summary.steady else float(series["t"][series["t"].size // 2])
        width = max(h.size for h in hists)
        acc = np.zeros(width)
        for tt, h in zip(t_hist, hists):
            if tt >= t_from - 1e-9:
                acc[: h.size] += h
        out["pm_boxes"] = acc.tolist()
        out["boxes"] = int(sim.box_counts().size)
    if job.positions:
        out["positions"] = np.array(sim.positions).tolist()
    if job.probe:
        out["probes"] = np.asarray(probes).tolist()
    return out


# ------------------------------------------------------------------------------------------
# Pooled estimates.


def seed_average(runs: list[dict[str, Any]], name: str = "dispersion") -> Any:
    """The seeds' steady-state values of ``name`` combined by ``stats.combine_seeds``: the mean
    of the seed means with the larger of the propagated block error and the seed-to-seed
    standard error, and the bimodality flag (docs/model.md 7.1)."""
    from sandstir import stats

    means = np.array([r["summary"][name] for r in runs], dtype=float)
    ses = np.array([r["summary"].get(f"{name}_se", float("nan")) for r in runs], dtype=float)
    return stats.combine_seeds(means, ses)


def pooled(runs: list[dict[str, Any]], name: str = "dispersion") -> tuple[float, float]:
    """(mean, error) of :func:`seed_average`."""
    a = seed_average(runs, name)
    return float(a.mean), float(a.se)


def truncated(run: dict[str, Any], t_end: float) -> dict[str, Any]:
    """The run's summary as if it had stopped at t_end (same seed, same record grid)."""
    from sandstir import stats

    s = {k: np.asarray(v) for k, v in run["series"].items()}
    keep = s["t"] <= t_end + 1e-9
    s = {k: v[keep] for k, v in s.items()}
    return dict(run, summary=stats.summarize(s, run["n"], period=run.get("period")).as_row())


#: Where examples/peer_check.py writes the Numba peer's numbers.
PEER_DIR = Path(__file__).resolve().parent.parent / "docs" / "images" / "repro"


def read_peer(path: Path) -> dict[str, dict[str, float]]:
    """The peer's rows by case ({} when the file is missing: the comparison is then left out)."""
    if not path.exists():
        return {}
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    head = lines[0].split("\t")
    rows: dict[str, dict[str, float]] = {}
    for ln in lines[1:]:
        cells = dict(zip(head, ln.split("\t")))
        rows[cells["case"]] = {k: float(v) for k, v in cells.items() if k != "case"}
    return rows


def peer_profiles(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The peer's D(phase) by case: (phase, mean, error); {} when the file is missing."""
    if not path.exists():
        return {}
    lines = [ln.split("\t") for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    head, body = lines[0], lines[1:]
    col = {k: i for i, k in enumerate(head)}
    out: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for case in sorted({r[col["case"]] for r in body}):
        rows = [r for r in body if r[col["case"]] == case]
        keys = [k for k in head if k not in ("case",)]
        ph, mean, err = (np.array([float(r[col[k]]) for r in rows]) for k in keys[:3])
        out[case] = (ph, mean, err)
    return out


def half_average(runs: list[dict[str, Any]], key: str) -> tuple[float, float]:
    """A fixed-window statistic of run_job (``D_half``, ...) averaged over the seeds with
    ``stats.combine_seeds``; NaN when a run has none."""
    from sandstir import stats

    if any(key not in r for r in runs):
        return float("nan"), float("nan")
    vals: list[tuple[float, float]] = [r[key] for r in runs]
    a = stats.combine_seeds([v[0] for v in vals], [v[1] for v in vals])
    return float(a.mean), float(a.se)


def peer_outputs(out: Path, rows: list[dict[str, Any]], profiles: dict[str, Any]) -> None:
    """peer.md (sandstir's fixed-window D of every panel against the Numba peer's, run at the
    same dt by examples/peer_check.py) and phase_profile.png. ``rows`` are the main table's,
    ``profiles`` each main run's D(phase) by "panel:seed"; both are in summary.json, so
    ``--peer-only`` redraws these two from it."""
    peer = read_peer(PEER_DIR / "peer_summary.tsv")
    table = []
    for r in rows:
        q = peer.get(r["panel"])
        row = {k: r[k] for k in ("panel", "seeds", "D_half", "D_half_se", "D_half_strobe", "D_half_strobe_se")}
        for name, mine, err, theirs, their_err in (
                ("", r["D_half"], r["D_half_se"], "D_uniform", "D_uniform_err"),
                ("_strobe", r["D_half_strobe"], r["D_half_strobe_se"], "D_strobe", "D_strobe_err")):
            row[f"peer_D_half{name}"] = q[theirs] if q else "-"
            row[f"peer_D_half{name}_err"] = q[their_err] if q else "-"
            row[f"peer_z{name}"] = round(abs(mine - q[theirs]) / math.hypot(err, q[their_err]), 2) if q else "-"
        table.append(row)
    cols = ["panel", "seeds", "D_half", "D_half_se", "peer_D_half", "peer_D_half_err", "peer_z",
            "D_half_strobe", "D_half_strobe_se", "peer_D_half_strobe", "peer_D_half_strobe_err", "peer_z_strobe"]
    (out / "peer.md").write_text(
        "sandstir against the Numba peer (../shared/peers/numba_paper.py via examples/peer_check.py, "
        "at sandstir's dt), the same sampling in both: records every T/10 (every 0.1 for T = 10), "
        "phase-uniform and stroboscopic D over the whole periods of [t_end/2, t_end), errors the "
        "larger of block and seed errors; z = |difference| / combined error.\n\n" + md_table(table, cols))
    log(f"wrote {out / 'peer.md'}")
    phase_figure(out, profiles, peer_profiles(PEER_DIR / "peer_profiles.tsv"))


def phase_figure(out: Path, profiles: dict[str, Any],
                 peer: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
    """D over the phase of the flow period for series 1 and 3 (the second half of each run,
    averaged over the seeds; error bars: the seeds' scatter and block errors), with the peer's
    profile where it exists."""
    fig = figure(figsize=(10, 4.2))
    axes = fig.subplots(1, 2, sharey=False)
    for ax, panels, title in [(axes[0], PANELS[:4], "series 1 (figure 1)"), (axes[1], PANELS[4:], "series 3 (figure 3)")]:
        for k, p in enumerate(panels):
            runs = [v for k, v in profiles.items() if k.split(":")[0] == p and v is not None]
            if not runs:
                continue
            ph = np.asarray(runs[0]["phase"])
            means = np.array([r["mean"] for r in runs])
            ses = np.array([r["se"] for r in runs])
            m = means.mean(axis=0)
            block = np.sqrt(np.nansum(ses**2, axis=0)) / len(runs)
            seed = means.std(axis=0, ddof=1) / math.sqrt(len(runs)) if len(runs) > 1 else block
            err = np.fmax(block, seed)
            ax.errorbar(ph, m, yerr=err, fmt="o-", ms=2.5, lw=0.8, capsize=1.5, color=f"C{k}", label=f"{p} sandstir")
            if p in peer:
                pph, pm, pe = peer[p]
                ax.errorbar(pph, pm, yerr=pe, fmt="s", ms=2.5, lw=0, elinewidth=0.6, color=f"C{k}", alpha=0.5,
                            label=f"{p} Numba peer")
        ax.axhline(1.0, color="0.5", lw=0.8)
        ax.set_xlabel("phase t/T mod 1 (0: the switch at the start of a period)")
        ax.set_title(title, fontsize=10)
        # Series 1 leaves the top middle free; series 3 the band between 1.1 and 2.2.
        if panels == PANELS[:4]:
            ax.legend(fontsize=7, ncol=2, loc="upper center")
        else:
            ax.legend(fontsize=7, ncol=2, loc="center", bbox_to_anchor=(0.5, 0.33))
    axes[0].set_ylabel("D, second half of the run, seeds averaged")
    save(fig, out / "phase_profile.png")


def fmt(d: float, se: float) -> str:
    return f"{d:.3f} ± {se:.3f}"


# ------------------------------------------------------------------------------------------
# The plan: which jobs each part runs.


@dataclass
class Plan:
    seeds: int
    t_end: float
    fig3c_seeds: int
    sens_seeds: int
    sens_t_end: float
    elastic_ratios: list[float]
    elastic_t_end: float
    elastic_seeds: int
    phase_x: list[float]  # tau / tau_c
    phase_y: list[float]  # tau_c / tau_f
    phase_r: list[float]
    phase_t_end: float
    phase_seeds: int
    sens_scenes: dict[str, list[str]]
    fig3c_t_end: float
    lyap_periods_time: float = 50.0


def make_plan(args: argparse.Namespace) -> Plan:
    if args.quick:
        return Plan(
            seeds=args.seeds or 1,
            t_end=50.0,
            fig3c_seeds=4,
            sens_seeds=1,
            sens_t_end=20.0,
            elastic_ratios=[1.0, 10.0],
            elastic_t_end=20.0,
            elastic_seeds=1,
            phase_x=[1.0, 10.0],
            phase_y=[0.3, 3.0],
            phase_r=[0.6, 0.99],
            phase_t_end=20.0,
            phase_seeds=1,
            sens_scenes={k: ["3c"] for k in ("amplitude", "convention", "radius", "init", "dt")},
            fig3c_t_end=20.0,
            lyap_periods_time=5.0,
        )
    return Plan(
        seeds=args.seeds or 4,
        t_end=500.0,
        fig3c_seeds=16,
        sens_seeds=2,
        sens_t_end=200.0,
        elastic_ratios=[0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0],
        elastic_t_end=100.0,
        elastic_seeds=2,
        phase_x=[0.1, 1.0, 10.0, 100.0],
        phase_y=[0.03, 0.1, 0.3, 1.0, 3.0],
        phase_r=[0.6, 0.99],
        phase_t_end=150.0,
        phase_seeds=2,
        sens_scenes={
            "amplitude": PANELS,
            "convention": COLLISIONAL,
            "radius": COLLISIONAL,
            "init": ["1b", "1c", "3a", "3c"],
            "dt": ["1b", "1c", "1d", "3c"],
        },
        fig3c_t_end=500.0,
    )


#: Variants of each open choice (label, overrides, dt factor). The first is sandstir's default.
def sens_variants(study: str, panel: str) -> list[tuple[str, dict[str, Any], float]]:
    import sandstir

    # The scene and its plan without building the particles; the default radius is the plan's.
    resolved = sandstir.resolve(SCENES[panel])
    scene = resolved.scene
    if study == "amplitude":
        return [("paper (U = 2 pi alpha L/T)", {}, 1.0),
                ("displacement (U = 2 alpha L/T)", {"flow.amplitude": "displacement"}, 1.0)]
    if study == "convention":
        tau_c = scene["collisions"]["tau_c"]
        return [("participation (1/tau_c per particle)", {}, 1.0),
                ("initiator (2/tau_c per particle)", {"collisions.tau_c": tau_c / 2}, 1.0)]
    if study == "radius":
        r0 = resolved.plan["radius"]
        return [(f"R = {f:g} L/sqrt(pi N)", {} if f == 1 else {"collisions.radius": f * r0}, 1.0)
                for f in (1.0, 0.5, 2.0)]
    if study == "init":
        return [("fluid", {}, 1.0), ("rest", {"particles.init": "rest"}, 1.0),
                ("maxwell T = 1", {"particles.init": "maxwell", "particles.temperature": 1.0}, 1.0)]
    if study == "dt":
        return [("dt auto", {}, 1.0), ("dt auto / 2", {}, 0.5)]
    raise ValueError(study)


STUDY_TITLES = {
    "amplitude": "Flow amplitude (docs/model.md Decision 1, section 2)",
    "convention": "Collision-rate convention (Decision 2)",
    "radius": "Neighbourhood radius R (Decision 3)",
    "init": "Initial velocities (Decision 5)",
    "dt": "Time step",
}


def base_overrides(plan: Plan, t_end: float) -> dict[str, Any]:
    # Records at the scene's default: fixed phases of the flow period, at least ten per period
    # and one per Stokes time (docs/scenes.md, [output]). The first wave recorded every 1 time
    # unit, which drifted against the period and biased D (issue 17).
    return {"run.t_end": t_end}


def jobs_for(plan: Plan) -> list[Job]:
    jobs: list[Job] = []
    # Main runs: the eight panels, several seeds, with P(m) accumulated.
    for p in PANELS:
        # Figure 3c's seeds fall into distinct states (REPRODUCTION.md): 16 seeds there.
        seeds = max(plan.seeds, plan.fig3c_seeds) if p == "3c" else plan.seeds
        for s in range(1, seeds + 1):
            jobs.append(Job("main", p, SCENES[p], base_overrides(plan, plan.t_end), s, pm=True, positions=(s == 1)))
    # Lyapunov exponents: tracers in both amplitude conventions, and the inertial particles.
    for p in PANELS:
        for amp in ("paper", "displacement"):
            jobs.append(Job("lyap", f"{p}:{amp}", SCENES[p], {"drag.tau": 0.0, "collisions.model": "none",
                            "flow.amplitude": amp}, 1, meta={"kw": {"particles": 500, "periods": 500, "discard": 50}}))
        # Inertial particles: about 200 time units (the tangent dynamics needs the full dt grid).
        period = {"1": 10.0, "3": 1.0}[p[0]] if p not in ("1d", "3d") else 0.2
        periods = max(2.0, plan.lyap_periods_time / period)
        jobs.append(Job("lyap", f"{p}:inertial", SCENES[p], {}, 1,
                        meta={"kw": {"particles": 100, "periods": int(periods), "discard": max(1, int(periods) // 5)}}))
    # Sensitivity: the default variant is the main run truncated at sens_t_end.
    for study, panels in plan.sens_scenes.items():
        for p in panels:
            for i, (label, ov, dtf) in enumerate(sens_variants(study, p)):
                if i == 0:
                    continue
                for s in range(1, plan.sens_seeds + 1):
                    o = dict(base_overrides(plan, plan.sens_t_end), **ov)
                    jobs.append(Job("sens", f"{study}|{p}|{label}", SCENES[p], o, s, dt_factor=dtf,
                                    meta={"study": study, "panel": p, "variant": label}))
    # Elastic limit: tau/tau_c at r = 1 and 0.99, on the flows and Stokes times of 1b and 3b.
    for base in ("1b", "3b"):
        tau = {"1b": 0.1, "3b": 10.0}[base]
        for r in (1.0, 0.99):
            for x in plan.elastic_ratios:
                for s in range(1, plan.elastic_seeds + 1):
                    o = dict(base_overrides(plan, plan.elastic_t_end),
                             **{"collisions.tau_c": tau / x, "collisions.restitution": r})
                    jobs.append(Job("elastic", f"{base}|{r}|{x}", SCENES[base], o, s,
                                    meta={"base": base, "r": r, "x": x}))
    # Figure 3c: crowding probes; stronger dissipation; the hard-disk (NTC) model.
    variants: list[tuple[str, dict[str, Any]]] = [
                      ("paper model, r = 0.75", {}),
                      ("paper model, r = 0.3", {"collisions.restitution": 0.3}),
                      ("paper model, r = 0.1", {"collisions.restitution": 0.1}),
                      ("hard-disk NTC, r = 0.75", {"collisions.model": "hard-disk"})]
    for label, ov in variants:
        o = dict(base_overrides(plan, plan.fig3c_t_end), **ov)
        jobs.append(Job("fig3c", label, SCENES["3c"], o, 1, probe=True, positions=True, meta={"label": label}))
    # Phase diagram (a plain loop; examples/phase_diagram.py runs the same grid with sandstir.sweep).
    for r in plan.phase_r:
        for y in plan.phase_y:
            for x in plan.phase_x:
                for s in range(1, plan.phase_seeds + 1):
                    jobs.append(Job("phase", f"{r}|{x}|{y}", "paper/fig3c", {}, s,
                                    meta={"r": r, "x": x, "y": y, "t_end": plan.phase_t_end}))
    return jobs


def phase_overrides(plan: Plan, tau_f: float, r: float, x: float, y: float) -> dict[str, Any]:
    """Scene of one phase-diagram point: the flow of figure 3 (alpha = 0.5, T = 1, paper
    amplitude), N = 500, tau_c = y tau_f and tau = x tau_c."""
    tau_c = y * tau_f
    return dict(base_overrides(plan, plan.phase_t_end),
                **{"collisions.tau_c": tau_c, "drag.tau": x * tau_c, "collisions.restitution": r})


# ------------------------------------------------------------------------------------------
# Figures and tables.


def figure(**kw: Any) -> Any:
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kw)


def save(fig: Any, path: Path, dpi: int = 90) -> None:
    fig.savefig(path, dpi=dpi)
    log(f"wrote {path}")


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    log(f"wrote {path}")


def md_table(rows: list[dict[str, Any]], cols: list[str]) -> str:
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c]) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def main_outputs(out: Path, plan: Plan, res: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    import sandstir

    main = res["main"]
    lyap = {r["key"]: r for r in res["lyap"]}
    rows: list[dict[str, Any]] = []
    for p in PANELS:
        runs = sorted([r for r in main if r["key"] == p], key=lambda r: r["seed"])
        sc = sandstir.Simulation(SCENES[p], run__t_end=1.0).scene
        avg = seed_average(runs)
        d, se = float(avg.mean), float(avg.se)
        e, ese = pooled(runs, "energy")
        strobe = (seed_average(runs, "dispersion_stroboscopic")
                  if all(math.isfinite(r["summary"].get("dispersion_stroboscopic", math.nan)) for r in runs) else None)
        half = half_average(runs, "D_half")
        half_strobe = half_average(runs, "D_half_strobe")
        seed_means = [r["summary"]["dispersion"] for r in runs]
        coll = sc["collisions"]
        tau_c = coll.get("tau_c")
        alpha, period = sc["flow"]["alpha"], sc["flow"]["period"]
        lp, ld, li = lyap[f"{p}:paper"], lyap[f"{p}:displacement"], lyap[f"{p}:inertial"]
        # stats.summarize counts collisions per particle; each involves two particles.
        part_rate = 2.0 * float(np.mean([r["summary"]["collision_rate"] for r in runs]))
        steady = [r["summary"]["steady_from"] for r in runs]
        tau = sc["drag"]["tau"]
        rows.append({
            "panel": p,
            "N": sc["particles"]["count"],
            "alpha": alpha,
            "T": period,
            "tau": tau,
            "tau_c": tau_c if tau_c is not None else "-",
            "r": coll.get("restitution", "-") if coll["model"] != "none" else "-",
            "seeds": len(runs),
            "D": round(d, 4),
            "D_se": round(se, 4),
            "D_error_from": avg.error_from,
            "D_bimodal": bool(avg.bimodal),
            "D_strobe": round(float(strobe.mean), 4) if strobe is not None else "-",
            "D_strobe_se": round(float(strobe.se), 4) if strobe is not None else "-",
            "D_half": round(half[0], 4),
            "D_half_se": round(half[1], 4),
            "D_half_strobe": round(half_strobe[0], 4),
            "D_half_strobe_se": round(half_strobe[1], 4),
            "D_seed_sd": round(float(np.std(seed_means, ddof=1)) if len(runs) > 1 else float("nan"), 4),
            "D_final_seed1": round(runs[0]["series"]["dispersion"][-1], 3),
            "regime": regime(d, se),
            "paper": PAPER_SAYS[p],
            "E": round(e, 4),
            "E_se": round(ese, 4),
            "coll_rate": round(part_rate, 3),
            "coll_rate_x_tau_c": round(part_rate * tau_c, 3) if tau_c else "-",
            "lonely_frac": round(runs[0]["totals"]["lonely"] / max(1.0, runs[0]["totals"]["initiations"]), 3),
            "inv_lambda_paper": round(1 / lp["lam"], 4),
            "inv_lambda_displ": round(1 / ld["lam"], 4),
            "inv_lambda_fit": round(1 / lyapunov_fit(alpha, period), 4),
            "inv_lambda_inertial": round(1 / li["lam"], 3) if li["lam"] > 0 else "inf",
            "lambda_paper_se_rel": round(lp["lam_se"] / lp["lam"], 4),
            "steady_from": "/".join("-" if not math.isfinite(s) else f"{s:.0f}" for s in steady),
            "dt": f"{runs[0]['dt']:.3g}",
            "wall_s": round(sum(r["wall"] for r in runs), 1),
            "diagnostics": ";".join(sorted({d["kind"] for r in runs for d in r["diagnostics"]})) or "none",
        })
    write_csv(out / "table.csv", rows)
    cols = ["panel", "N", "alpha", "T", "tau", "tau_c", "r", "seeds", "D", "D_se", "D_strobe", "regime",
            "paper", "E", "coll_rate", "inv_lambda_paper", "inv_lambda_fit", "inv_lambda_displ", "steady_from",
            "wall_s"]
    disp = []
    for r in rows:
        flag = " (bimodal)" if r["D_bimodal"] else ""
        strobe = f"{r['D_strobe']:.3f} ± {r['D_strobe_se']:.3f}" if r["D_strobe"] != "-" else "-"
        disp.append(dict(r, D=f"{r['D']:.3f}{flag}", D_se=f"{r['D_se']:.3f} ({r['D_error_from']})",
                         D_strobe=strobe, E=f"{r['E']:.3g} ± {r['E_se']:.2g}"))
    (out / "table.md").write_text(
        f"Steady-state averages over the seeds ({plan.seeds} per panel, {max(plan.seeds, plan.fig3c_seeds)} "
        f"for 3c), t_end = {plan.t_end:g}; D: "
        "phase-uniform over whole periods of each seed's steady part (docs/model.md 7.1), D_strobe: at "
        "the switch (phase 0); errors: the larger of the block error (10 blocks of periods) and the "
        "seed-to-seed standard error, which one in brackets; coll_rate = collisions per particle per "
        "unit time (participation); 1/lambda: tracers, measured in the paper and displacement "
        "amplitudes, and the paper's fit 1.96 ln(3.35 alpha)/T; steady_from per seed ('-': not "
        "steady, second half); wall_s summed over seeds (one thread each).\n\n"
        + md_table(disp, cols))
    log(f"wrote {out / 'table.md'}")
    profiles = {f"{r['key']}:{r['seed']}": r.get("profile_half") for r in main}
    peer_outputs(out, rows, profiles)

    # Snapshots like the paper's figures: dots in the unit box.
    for p in PANELS:
        r0 = next(r for r in main if r["key"] == p and r["seed"] == 1)
        pos = np.asarray(r0["positions"])
        row = next(r for r in rows if r["panel"] == p)
        fig = figure(figsize=(3.6, 3.8))
        ax = fig.add_subplot()
        ax.scatter(pos[:, 0], pos[:, 1], s=3, c="k", linewidths=0)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        ax.set_xticks([0, 0.5, 1])
        ax.set_yticks([0, 0.5, 1])
        ax.set_title(f"fig. {p}: t = {r0['t']:.0f}, D = {r0['series']['dispersion'][-1]:.2f}\n"
                     f"steady D = {row['D']:.2f} ± {row['D_se']:.2f}", fontsize=9)
        save(fig, out / f"fig{p}.png", dpi=80)

    # Figure 2: P(m) over the steady state and the seeds.
    from math import factorial

    fig = figure(figsize=(9, 3.8))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, series_panels, title in [(axes[0], PANELS[:4], "a) figure 1"), (axes[1], PANELS[4:], "b) figure 3")]:
        for p in series_panels:
            runs = [r for r in main if r["key"] == p]
            width = max(len(r["pm_boxes"]) for r in runs)
            acc = np.zeros(width)
            for r in runs:
                acc[: len(r["pm_boxes"])] += r["pm_boxes"]
            frac = acc / acc.sum()
            m = np.arange(width)
            row = next(x for x in rows if x["panel"] == p)
            ok = frac > 0
            ax.plot(m[ok], frac[ok], "o-", ms=3.5, lw=0.8, label=f"{p}: D = {row['D']:.2f}")
        mbar = 5.0
        m = np.arange(0, 60)
        poisson = np.array([math.exp(-mbar) * mbar**k / factorial(int(k)) for k in m])
        ax.plot(m, poisson, "k-", lw=1.5, label="Poisson(5)")
        ax.set_yscale("log")
        ax.set_ylim(1e-5, 0.5)
        ax.set_xlim(-0.5, 50)
        ax.set_xlabel("m (particles in a box, N/M = 5)")
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("P(m), steady state, all seeds")
    save(fig, out / "fig2.png")
    return rows


def sensitivity_outputs(out: Path, plan: Plan, res: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    main = res["main"]
    sens = res["sens"]
    rows: list[dict[str, Any]] = []
    for study, panels in plan.sens_scenes.items():
        for p in panels:
            for i, (label, _, _) in enumerate(sens_variants(study, p)):
                if i == 0:
                    runs = [truncated(r, plan.sens_t_end) for r in main
                            if r["key"] == p and r["seed"] <= plan.sens_seeds]
                else:
                    runs = [r for r in sens if r["key"] == f"{study}|{p}|{label}"]
                d, se = pooled(runs)
                rate = 2.0 * float(np.mean([r["summary"]["collision_rate"] for r in runs]))
                rows.append({"study": study, "panel": p, "variant": label, "D": round(d, 4), "D_se": round(se, 4),
                             "regime": regime(d, se), "E": round(pooled(runs, "energy")[0], 4),
                             "coll_rate": round(rate, 3), "dt": f"{runs[0]['dt']:.3g}",
                             "steady": all(r["summary"]["steady"] for r in runs)})
    write_csv(out / "sensitivity.csv", rows)
    text = [f"Seeds 1..{plan.sens_seeds}, t_end = {plan.sens_t_end:g}, steady-state D ± se; the first "
            "variant of each study is sandstir's default (the main runs, cut at the same t_end).\n"]
    for study in plan.sens_scenes:
        text.append(f"\n### {STUDY_TITLES[study]}\n\n")
        sub = [dict(r, D=fmt(r["D"], r["D_se"])) for r in rows if r["study"] == study]
        text.append(md_table(sub, ["panel", "variant", "D", "regime", "E", "coll_rate", "dt", "steady"]))
    (out / "sensitivity.md").write_text("".join(text))
    log(f"wrote {out / 'sensitivity.md'}")

    studies = list(plan.sens_scenes)
    fig = figure(figsize=(10, 2.6 * math.ceil(len(studies) / 2)))
    axs = fig.subplots(math.ceil(len(studies) / 2), 2, squeeze=False).ravel()
    for ax, study in zip(axs, studies):
        sub = [r for r in rows if r["study"] == study]
        panels = list(dict.fromkeys(r["panel"] for r in sub))
        variants = list(dict.fromkeys(r["variant"] for r in sub))
        w = 0.8 / len(variants)
        for k, v in enumerate(variants):
            xs, ds, es = [], [], []
            for j, p in enumerate(panels):
                r = next((r for r in sub if r["panel"] == p and r["variant"] == v), None)
                if r:
                    xs.append(j + (k - (len(variants) - 1) / 2) * w)
                    ds.append(r["D"])
                    es.append(3 * r["D_se"])
            ax.bar(xs, ds, w, yerr=es, label=v, capsize=2)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xticks(range(len(panels)), panels)
        ax.set_yscale("log")
        ax.set_ylabel("D (±3 se)")
        ax.set_title(STUDY_TITLES[study], fontsize=9)
        ax.legend(fontsize=7)
    for ax in axs[len(studies):]:
        ax.set_visible(False)
    save(fig, out / "sensitivity.png")
    return rows


def elastic_outputs(out: Path, plan: Plan, res: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    el = res["elastic"]
    for base in ("1b", "3b"):
        for r in (1.0, 0.99):
            for x in plan.elastic_ratios:
                runs = [j for j in el if j["meta"]["base"] == base and j["meta"]["r"] == r and j["meta"]["x"] == x]
                d, se = pooled(runs)
                rows.append({"base": base, "r": r, "tau_over_tau_c": x, "tau_c": runs[0]["timescales"]["tau_c"],
                             "D": round(d, 4), "D_se": round(se, 4), "regime": regime(d, se),
                             "E": round(pooled(runs, "energy")[0], 4),
                             "steady": all(j["summary"]["steady"] for j in runs),
                             "wall_s": round(sum(j["wall"] for j in runs), 1)})
    write_csv(out / "elastic.csv", rows)
    sub = [dict(r, D=fmt(r["D"], r["D_se"])) for r in rows]
    (out / "elastic.md").write_text(
        f"tau/tau_c sweep at fixed tau (tau_c varied), seeds 1..{plan.elastic_seeds}, t_end = "
        f"{plan.elastic_t_end:g}; flow, N and tau of panel 1b (tau = 0.1) or 3b (tau = 10).\n\n"
        + md_table(sub, ["base", "r", "tau_over_tau_c", "tau_c", "D", "regime", "E", "steady", "wall_s"]))
    log(f"wrote {out / 'elastic.md'}")
    fig = figure(figsize=(8, 3.5))
    axs = fig.subplots(1, 2, sharey=True)
    for ax, base in zip(axs, ("1b", "3b")):
        for r, mk in ((1.0, "o-"), (0.99, "s--")):
            sub = [x for x in rows if x["base"] == base and x["r"] == r]
            ax.errorbar([x["tau_over_tau_c"] for x in sub], [x["D"] for x in sub],
                        yerr=[3 * x["D_se"] for x in sub], fmt=mk, capsize=2, label=f"r = {r:g}")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("tau / tau_c")
        ax.set_title(f"flow and tau of fig. {base} (tau = {0.1 if base == '1b' else 10:g})", fontsize=9)
        ax.legend(fontsize=8)
    axs[0].set_ylabel("steady D (±3 se)")
    save(fig, out / "elastic.png")
    return rows


def fig3c_outputs(out: Path, plan: Plan, res: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    runs = res["fig3c"]
    fig = figure(figsize=(9, 6.5))
    axs = fig.subplots(2, 2).ravel()
    rows: list[dict[str, Any]] = []
    for r in runs:
        pr = np.asarray(r["probes"])
        s = r["series"]
        label = r["meta"]["label"]
        axs[0].plot(s["t"], s["dispersion"], lw=0.7, label=label)
        axs[1].plot(pr[:, 0], pr[:, 1], lw=0.7, label=label)
        axs[2].plot(pr[:, 0], pr[:, 3], lw=0.7, label=label)
        axs[3].plot(s["t"], s["energy"], lw=0.7, label=label)
        tot = r["totals"]
        rows.append({
            "run": label, "D": fmt(r["summary"]["dispersion"], r["summary"]["dispersion_se"]),
            "max_crowd": int(pr[:, 1].max()), "mean_neighbours": round(float(pr[:, 2].mean()), 2),
            "min_median_g": f"{np.nanmin(pr[:, 3]):.3g}", "E_final": f"{s['energy'][-1]:.3g}",
            "collisions": int(tot["collisions"]), "lonely": int(tot["lonely"]), "still": int(tot["still"]),
            "tc_elastic": int(tot["tc_elastic"]),
            "diagnostics": "; ".join(f"{d['kind']} at t = {d['t']:.3g}" for d in r["diagnostics"]) or "none",
            "t_reached": r["t"], "status": r["status"], "wall_s": round(r["wall"], 1),
        })
    axs[0].set_ylabel("D")
    axs[0].set_yscale("log")
    axs[1].set_ylabel("largest crowd within R")
    axs[1].set_yscale("log")
    axs[1].axhline(250, color="k", ls=":", lw=0.8)
    axs[1].text(0, 260, "crowding diagnostic: N/2", fontsize=7)
    axs[2].set_ylabel("median |g| of neighbour pairs")
    axs[2].set_yscale("log")
    axs[3].set_ylabel("E")
    axs[3].set_yscale("log")
    for ax in axs:
        ax.set_xlabel("t")
    axs[0].legend(fontsize=7)
    save(fig, out / "fig3c_diagnostics.png", dpi=70)
    (out / "fig3c.md").write_text(
        "Figure 3c (N = 500, alpha = 0.5, T = 1, tau = 10, tau_c = 0.1), seed 1; probes at every "
        "record: largest number of particles within the collision radius R of one particle, "
        "mean neighbours, median relative speed |g| of neighbour pairs.\n\n"
        + md_table(rows, list(rows[0])))
    log(f"wrote {out / 'fig3c.md'}")
    return rows


def phase_outputs(out: Path, plan: Plan, res: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for r in plan.phase_r:
        for y in plan.phase_y:
            for x in plan.phase_x:
                runs = [j for j in res["phase"] if j["key"] == f"{r}|{x}|{y}"]
                d, se = pooled(runs)
                ts = runs[0]["timescales"]
                rows.append({"r": r, "tau_over_tau_c": x, "tau_c_over_tau_f": y, "tau": ts["tau"],
                             "tau_c": ts["tau_c"], "stokes": round(ts["stokes"], 3), "D": round(d, 4),
                             "D_se": round(se, 4), "regime": regime(d, se),
                             "steady": all(j["summary"]["steady"] for j in runs),
                             "wall_s": round(sum(j["wall"] for j in runs), 1)})
    write_csv(out / "phase.csv", rows)
    sub = [dict(r, D=fmt(r["D"], r["D_se"])) for r in rows]
    (out / "phase.md").write_text(
        f"Flow of figure 3 (sine, alpha = 0.5, T = 1, paper amplitude, tau_f = 1/lambda measured "
        f"for tracers), N = 500, tau_c = y tau_f, tau = x tau_c; seeds 1..{plan.phase_seeds}, "
        f"t_end = {plan.phase_t_end:g}.\n\n"
        + md_table(sub, ["r", "tau_over_tau_c", "tau_c_over_tau_f", "tau", "tau_c", "stokes", "D", "regime",
                         "steady", "wall_s"]))
    log(f"wrote {out / 'phase.md'}")
    from matplotlib.colors import LogNorm

    fig = figure(figsize=(9, 3.8))
    axs = fig.subplots(1, len(plan.phase_r), squeeze=False).ravel()
    xs, ys = np.array(plan.phase_x), np.array(plan.phase_y)
    vmax = max(2.0, max(r["D"] for r in rows))
    im = None
    for ax, rr in zip(axs, plan.phase_r):
        grid = np.array([[next(r["D"] for r in rows if r["r"] == rr and r["tau_over_tau_c"] == x
                               and r["tau_c_over_tau_f"] == y) for x in xs] for y in ys])
        im = ax.imshow(np.maximum(grid, 0.5), origin="lower", cmap="magma_r",
                       norm=LogNorm(vmin=0.8, vmax=vmax), aspect="auto")
        for iy, y in enumerate(ys):
            for ix, x in enumerate(xs):
                cell = next(c for c in rows if c["r"] == rr and c["tau_over_tau_c"] == x
                            and c["tau_c_over_tau_f"] == y)
                mark = {"clustered": "C", "homogeneous": "h", "sub-Poisson": "s"}.get(cell["regime"], "?")
                if not cell["steady"]:
                    mark += "*"
                ax.text(ix, iy, f"{cell['D']:.2f}\n{mark}", ha="center", va="center", fontsize=7,
                        color="w" if cell["D"] > math.sqrt(vmax) else "k")
        ax.set_xticks(range(xs.size), [f"{x:g}" for x in xs])
        ax.set_yticks(range(ys.size), [f"{y:g}" for y in ys])
        ax.set_xlabel("tau / tau_c")
        ax.set_ylabel("tau_c / tau_f")
        ax.set_title(f"r = {rr:g}: steady D (C clustered, h homogeneous; * not steady)", fontsize=8)
    if im is not None:
        fig.colorbar(im, ax=list(axs), label="D")
    save(fig, out / "phase.png")
    return rows


# ------------------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per paper panel (default 4, quick 1)")
    ap.add_argument("--quick", action="store_true", help="short smoke run (t_end = 50, small studies)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes, one engine thread each")
    ap.add_argument("--peer-only", action="store_true",
                    help="run nothing: redraw peer.md and phase_profile.png from OUT/summary.json "
                         "(after examples/peer_check.py has rewritten the peer's tables)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.peer_only:
        saved = json.loads((args.out / "summary.json").read_text())
        peer_outputs(args.out, saved["main"], saved.get("profiles", {}))
        return
    plan = make_plan(args)
    os.environ["RAYON_NUM_THREADS"] = "1"  # inherited by the workers, read when rayon starts

    t_start = time.perf_counter()
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # no fork of a process that may hold engine threads
    res: dict[str, list[dict[str, Any]]] = {g: [] for g in ("main", "lyap", "sens", "elastic", "fig3c", "phase")}
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx) as pool:
        # tau_f of the phase diagram's flow first (its jobs need it).
        f = pool.submit(run_job, Job("lyap", "phase", "paper/fig3c",
                                     {"drag.tau": 0.0, "collisions.model": "none"}, 1,
                                     meta={"kw": {"particles": 500, "periods": 500, "discard": 50}}))
        tau_f = 1.0 / f.result()["lam"]
        jobs = jobs_for(plan)
        for j in jobs:
            if j.group == "phase":
                j.overrides = phase_overrides(plan, tau_f, j.meta["r"], j.meta["x"], j.meta["y"])
        # Longest first, so that the pool does not end on one long job.
        jobs.sort(key=lambda j: {"main": 0, "fig3c": 1, "elastic": 2, "phase": 3, "sens": 4, "lyap": 5}[j.group])
        log(f"{len(jobs)} jobs on {args.jobs} workers; phase-diagram flow tau_f = {tau_f:.4f}")
        futures = {pool.submit(run_job, j): j for j in jobs}
        done = 0
        for fut in as_completed(futures):
            j = futures[fut]
            r = fut.result()
            res[j.group].append(r)
            done += 1
            if j.group != "lyap":
                s = r["summary"]
                log(f"{done}/{len(jobs)} {j.group} {j.key} seed {j.seed}: D = {s['dispersion']:.3f} ± "
                    f"{s['dispersion_se']:.3f}, wall {r['wall']:.1f} s")
    compute_wall = time.perf_counter() - t_start
    log(f"all runs done in {compute_wall:.0f} s")

    summary: dict[str, Any] = {"plan": plan.__dict__, "jobs": args.jobs, "tau_f_phase": tau_f}
    summary["main"] = main_outputs(args.out, plan, res)
    # Each main run's D(phase) over the fixed window, so that the comparison with the peer can be
    # redrawn from summary.json alone.
    summary["profiles"] = {f"{r['key']}:{r['seed']}": r.get("profile_half") for r in res["main"]}
    summary["sensitivity"] = sensitivity_outputs(args.out, plan, res)
    summary["elastic"] = elastic_outputs(args.out, plan, res)
    summary["fig3c"] = fig3c_outputs(args.out, plan, res)
    summary["phase"] = phase_outputs(args.out, plan, res)
    summary["warnings"] = sorted({w for g in res.values() for r in g for w in r.get("warnings", [])})
    summary["wall_s"] = time.perf_counter() - t_start
    summary["compute_wall_s"] = compute_wall
    summary["cpu_s"] = sum(r["wall"] for g in res.values() for r in g)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    log(f"finished in {summary['wall_s']:.0f} s (sum of run walls {summary['cpu_s']:.0f} s); outputs in {args.out}")


if __name__ == "__main__":
    main()
