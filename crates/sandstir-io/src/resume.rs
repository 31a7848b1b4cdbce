//! Continuing a run file: its final state made into a simulation that goes on bit for bit as
//! if the run had never stopped. `sandstir run --resume` and the Python package's
//! `Simulation.load` both start from here.

use crate::error::Error;
use crate::read::{RunFile, SnapMeta};
use sandstir::scene::{self, Scene};
use sandstir::sim::Series;
use sandstir::sim::Simulation;

/// A run file's final state, ready to go on.
#[derive(Debug)]
pub struct Continuation {
    /// The simulation at the file's final state, with its collision counters.
    pub sim: Simulation,
    /// The file's time series up to that state, on the record grid (a record taken only
    /// because the earlier run ended off the grid is dropped, so that the continued series is
    /// the one of an uninterrupted run).
    pub prefix: Series,
    /// The file's snapshots up to that state.
    pub snapshots: Vec<SnapMeta>,
    /// The scene's name as the file records it (a bundled name or a path; may be empty).
    pub scene_name: String,
    /// The overrides the file records, one `key=value` each.
    pub overrides: Vec<String>,
}

/// Rebuilds the run stored in `rf` at its final state.
///
/// The scene is the file's, with its time step, its free-flight scheme and its record and
/// snapshot cadences pinned
/// (so the continuation takes the same steps and records as an uninterrupted run), except for
/// the keys in `overridden`; `edit` then applies the caller's overrides to the scene table
/// (typically `run.t_end`) before it is validated. `edit` fails with the caller's own error
/// type `E` (a file's failures convert into it), so that the caller can tell its own errors
/// from the file's.
pub fn continuation<E: From<Error>>(
    rf: &RunFile,
    overridden: &[&str],
    edit: impl FnOnce(&mut toml::Table) -> std::result::Result<(), E>,
) -> std::result::Result<Continuation, E> {
    crate::field::install();
    let from = rf.path().display().to_string();
    let fin = rf.final_state()?;
    let text = rf.str_attr("scene_toml")?;
    let mut table = scene::parse_toml(&text).map_err(|e| Error::from(e).context(&from))?;
    let every = |key: &str| rf.u64_attr_opt(key).map(|k| format!("{:?}", k as f64 * fin.dt));
    // A file written before outputs were aligned with the flow's period (issue 17) has no
    // `output.phase_align` in its scene: it continues with the cadences it was written with.
    let written_unaligned =
        !table.get("output").and_then(|o| o.as_table()).is_some_and(|o| o.contains_key("phase_align"));
    for (key, value) in [
        ("run.dt", Some(format!("{:?}", fin.dt))),
        // The scheme the run used: with its dt given, "auto" would choose ETD2 (docs/model.md
        // 1.2.2). Files from before issue 22 have no such attribute; their scenes name the
        // scheme, which was ETD2 by default.
        ("drag.scheme", rf.str_attr("scheme").ok().map(|s| format!("{s:?}"))),
        ("output.every", every("record_every")),
        ("output.snapshot_every", every("snapshot_every")),
        ("output.phase_align", written_unaligned.then(|| "false".to_owned())),
        // A gridded flow continues only with the field it started with.
        ("flow.checksum", rf.str_attr("flow_checksum").ok().map(|c| format!("{c:?}"))),
    ] {
        if let Some(v) = value.filter(|_| !overridden.contains(&key)) {
            scene::apply_override(&mut table, key, &v).map_err(|e| Error::from(e).context(&from))?;
        }
    }
    edit(&mut table)?;
    let scene = Scene::from_table(table).map_err(|e| Error::from(e).context(&from))?;
    let mut sim = Simulation::with_state(scene, fin.particles, fin.step)
        .map_err(|e| Error::from(e).context(format!("resuming {from}")))?;
    sim.set_totals(fin.totals);
    let mut prefix = rf.series()?;
    let dt = sim.plan().dt;
    let record_every = sim.plan().record_every;
    let mut keep = prefix.t.iter().take_while(|&&t| t <= fin.t * (1.0 + 1e-12) + 1e-300).count();
    if keep > 1 {
        let last_step = (prefix.t[keep - 1] / dt).round() as u64;
        if !last_step.is_multiple_of(record_every) && last_step != 0 {
            keep -= 1;
        }
    }
    // A simulation at step 0 records its initial state itself.
    if fin.step == 0 {
        keep = 0;
    }
    prefix.truncate(keep);
    let snapshots = rf.snapshots()?.into_iter().filter(|s| s.step <= fin.step).collect();
    Ok(Continuation {
        sim,
        prefix,
        snapshots,
        scene_name: rf.str_attr("scene_name").unwrap_or_default(),
        overrides: rf.str_attr("overrides").unwrap_or_default().lines().map(str::to_owned).collect(),
    })
}
