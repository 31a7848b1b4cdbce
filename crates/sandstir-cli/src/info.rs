//! `sandstir info FILE.h5`: what a run file, or a field file of a gridded flow, holds, in a
//! few lines.

use crate::error::CliResult;
use crate::output::read::RunFile;
use crate::output::xdmf;
use crate::report::{bytes, num};
use std::fmt::Write as _;
use std::path::Path;

/// The summary text.
pub fn info(path: &Path) -> CliResult<String> {
    if sandstir_io::field::is_field_file(path) {
        return field_info(path);
    }
    let rf = RunFile::open(path)?;
    let mut o = String::new();
    let size = std::fs::metadata(path).map(|m| m.len() as f64).unwrap_or(f64::NAN);
    let version = rf.str_attr("engine_version").unwrap_or_else(|_| "?".into());
    let _ = writeln!(o, "file        {} ({}), written by sandstir {version}", path.display(), bytes(size));
    let name = rf.str_attr("scene_name").unwrap_or_default();
    let desc = rf.str_attr("description").unwrap_or_default();
    let _ = writeln!(
        o,
        "scene       {}{}",
        if name.is_empty() { "(unnamed)" } else { &name },
        if desc.is_empty() { String::new() } else { format!(": {desc}") }
    );
    let overrides = rf.str_attr("overrides").unwrap_or_default();
    if !overrides.is_empty() {
        let _ = writeln!(o, "overrides   {}", overrides.lines().collect::<Vec<_>>().join(", "));
    }
    let n = rf.u64_attr_opt("particles").unwrap_or(0);
    let _ = writeln!(
        o,
        "model       N = {n}; flow {}; collisions {}",
        rf.str_attr("flow")?,
        rf.str_attr("collisions")?
    );
    let t_end = rf.f64_attr("t_end")?;
    let t = rf.f64_attr("t_reached").unwrap_or(f64::NAN);
    let complete = rf.u64_attr_opt("complete").unwrap_or(0) != 0
        || rf.file().attr("complete").and_then(|a| a.read_scalar::<u8>()).map(|c| c != 0).unwrap_or(false);
    // Asked once: the answer is about this moment, and both lines below must agree.
    let running = !complete && rf.being_written();
    let seed = rf.u64_attr_opt("seed").unwrap_or(0);
    let _ = writeln!(
        o,
        "run         seed {seed}, dt = {}, t = {} of {} ({})",
        num(rf.f64_attr("dt")?),
        num(t),
        num(t_end),
        if complete {
            "complete"
        } else if running {
            "running: a sandstir run is writing it; this is its last checkpoint"
        } else {
            "stopped early; `sandstir run --resume` continues it"
        }
    );
    let s = rf.series()?;
    let last = |v: &[f64]| v.last().copied().map(num).unwrap_or_else(|| "-".into());
    let _ = writeln!(
        o,
        "series      {} records (t, energy, temperature, dispersion, collisions, dissipated); last E = {}, D = {}",
        s.len(),
        last(&s.energy),
        last(&s.dispersion)
    );
    if let Some(line) = steady_line(&rf, &s, n) {
        let _ = writeln!(o, "steady D    {line}");
    }
    let snaps = rf.snapshots()?;
    match (snaps.first(), snaps.last()) {
        (Some(a), Some(b)) => {
            let what =
                if snaps.iter().any(|s| s.velocities) { "positions and velocities" } else { "positions" };
            let _ =
                writeln!(o, "snapshots   {} from t = {} to t = {} ({what})", snaps.len(), num(a.t), num(b.t));
        }
        _ => {
            let _ = writeln!(o, "snapshots   none");
        }
    }
    if let Some(pm) = rf.pm()? {
        let _ = writeln!(
            o,
            "P(m)        at t = {} over {} x {} boxes, index of dispersion D = {} (1 for uniform positions)",
            num(pm.t),
            pm.kx,
            pm.ky,
            num(pm.dispersion)
        );
    }
    if let Ok(fin) = rf.final_state() {
        let _ = writeln!(
            o,
            "final       {} particles at step {} (t = {}), {} collisions{}",
            fin.particles.len(),
            fin.step,
            num(fin.t),
            fin.totals.collisions,
            if fin.complete {
                ""
            } else if running {
                " so far"
            } else {
                " so far (a checkpoint to resume from)"
            }
        );
    }
    let diag = rf.str_attr("diagnostics").unwrap_or_default();
    for d in diag.lines() {
        let _ = writeln!(o, "diagnostic  {d}");
    }
    let side = xdmf::sidecar(path);
    if side.exists() {
        let _ = writeln!(o, "sidecar     {} (open it in ParaView)", side.display());
    }
    Ok(o)
}

/// A field file (docs/gridded.md): its grid, frames, value range and checksum, and the scene
/// lines that use it.
fn field_info(path: &Path) -> CliResult<String> {
    let data = sandstir_io::field::read(path)?;
    let mut o = String::new();
    let size = std::fs::metadata(path).map(|m| m.len() as f64).unwrap_or(f64::NAN);
    let _ = writeln!(o, "file        {} ({}), a field file for a gridded flow", path.display(), bytes(size));
    let (h, x0) = (data.spacing, data.origin);
    let _ = writeln!(
        o,
        "grid        {} on {} x {} nodes (nx x ny), spacing {} x {}, first node at ({}, {}): a box of {} x {}",
        match data.values.name() {
            "psi" => "streamfunction psi",
            _ => "velocity u, v",
        },
        data.nx,
        data.ny,
        num(h[0]),
        num(h[1]),
        num(x0[0]),
        num(x0[1]),
        num(h[0] * data.nx as f64),
        num(h[1] * data.ny as f64)
    );
    let t = &data.times;
    if t.len() == 1 {
        let _ = writeln!(o, "frames      1 (a steady field)");
    } else {
        let gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let (lo, hi) = gaps.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &g| (a.min(g), b.max(g)));
        let _ = writeln!(
            o,
            "frames      {} at t = {} .. {}, interval {}",
            t.len(),
            num(t[0]),
            num(t[t.len() - 1]),
            if hi - lo <= 1e-9 * hi { num(lo) } else { format!("{} .. {} (uneven)", num(lo), num(hi)) }
        );
    }
    for (name, v) in data.values.arrays() {
        let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        let _ = writeln!(o, "values      {name} from {} to {}", num(lo), num(hi));
    }
    let _ = writeln!(o, "checksum    {} (the scene key flow.checksum)", data.checksum());
    let name = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let _ = writeln!(
        o,
        "use         [flow] kind = \"gridded\", file = \"{name}\"{} (docs/gridded.md)",
        if t.len() > 1 { ", and period = ... if the frames repeat" } else { "" }
    );
    Ok(o)
}

/// The steady-state D of the series, named as what it is: for a periodic flow the
/// phase-uniform average over whole periods and the stroboscopic value at phase 0
/// (`analysis::stats::summarize`, docs/model.md 7.1); `None` for a series too short to say.
fn steady_line(rf: &RunFile, s: &sandstir::sim::Series, n: u64) -> Option<String> {
    use sandstir::analysis::stats::{self, SteadyRule};
    let period = rf.forcing_period();
    let rule = SteadyRule { period, ..SteadyRule::default() };
    let sum = stats::summarize(s, n.max(1), stats::BLOCKS, &rule).ok()?;
    let d = sum.dispersion;
    let window = if sum.steady {
        format!("steady state from t = {}", num(sum.steady_from))
    } else {
        "second half, no steady state found".into()
    };
    Some(match sum.dispersion_stroboscopic {
        Some(st) => format!(
            "{} +- {} phase-uniform over {} periods, {} +- {} stroboscopic at phase 0 ({window})",
            num(d.mean),
            num(d.se),
            sum.periods,
            num(st.mean),
            num(st.se)
        ),
        None => format!("{} +- {} over the records ({window})", num(d.mean), num(d.se)),
    })
}
