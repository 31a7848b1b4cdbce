//! `sandstir run`: the run loop with its progress bar, Ctrl-C handling and output file.

use crate::cli::RunArgs;
use crate::error::{CliResult, EXIT_INTERRUPTED, Fail, input, runtime};
use crate::output::read::RunFile;
use crate::output::resume::{Continuation, continuation};
use crate::output::swap::SafeWriter;
use crate::output::write::Meta;
use crate::report::num;
use crate::scene_arg;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sandstir::scene;
use sandstir::sim::{Event, RunEnd, Simulation};
use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Sets the global worker pool (threads never change results, only speed).
fn set_threads(threads: Option<usize>) -> CliResult<()> {
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| runtime(format!("cannot start {n} worker threads: {e}")))?;
    }
    Ok(())
}

/// Ctrl-C asks the run to stop at the next record; a second Ctrl-C ends the process at once
/// (the file then holds everything up to the last snapshot).
pub(crate) fn install_interrupt() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    let installed = ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: stopping now");
            std::process::exit(EXIT_INTERRUPTED);
        }
    });
    if let Err(e) = installed {
        eprintln!("warning: Ctrl-C will not stop the run cleanly: {e}");
    }
    flag
}

fn progress(quiet: bool, sim: &Simulation) -> ProgressBar {
    let target = if quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr_with_hz(5)
    };
    let bar = ProgressBar::with_draw_target(Some(sim.plan().steps), target);
    if let Ok(style) =
        ProgressStyle::with_template("{elapsed_precise} [{bar:28}] {percent:>3}% ETA {eta_precise}  {msg}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_position(sim.step_index());
    bar.reset_eta();
    bar
}

fn live_message(sim: &Simulation) -> String {
    let s = sim.series();
    let e = s.energy.last().copied().unwrap_or(f64::NAN);
    let d = s.dispersion.last().copied().unwrap_or(f64::NAN);
    format!("t = {} / {}  E = {}  D = {}", num(sim.time()), num(sim.scene().run.t_end), num(e), num(d))
}

/// What a run starts from.
struct Start {
    sim: Simulation,
    writer: SafeWriter,
    scene_name: String,
    overrides: Vec<String>,
}

fn fresh(args: &RunArgs, spec: &str) -> CliResult<Start> {
    let loaded = scene_arg::load(spec, &args.set, args.seed)?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("{}.h5", loaded.stem)));
    let sim = Simulation::new(loaded.scene)?;
    let writer = SafeWriter::create(&out, args.force)?;
    Ok(Start { sim, writer, scene_name: spec.to_owned(), overrides: loaded.overrides })
}

fn resume(args: &RunArgs, from: &Path) -> CliResult<Start> {
    let rf = RunFile::open(from)?;
    // Everything may be overridden (typically run.t_end).
    let keys: Vec<&str> =
        args.set.iter().filter_map(|kv| kv.split_once('=')).map(|(k, _)| k.trim()).collect();
    let c = continuation(&rf, &keys, |table| {
        for kv in &args.set {
            let (k, v) = scene_arg::split_override(kv)?;
            scene::apply_override(table, k, v).map_err(|e| Fail::from(e).context(format!("--set {kv}")))?;
        }
        if let Some(s) = args.seed {
            let s = i64::try_from(s).map_err(|_| input(format!("--seed {s} is too large")))?;
            scene::apply_override(table, "run.seed", &s.to_string())?;
        }
        Ok::<(), Fail>(())
    })?;
    drop(rf);
    let Continuation { sim, prefix, snapshots, scene_name, mut overrides } = c;
    if sim.step_index() >= sim.plan().steps {
        return Err(input(format!(
            "the run in `{}` already reached t_end = {}; extend it with --set run.t_end=T",
            from.display(),
            num(sim.scene().run.t_end)
        )));
    }
    overrides.extend(args.set.iter().cloned());
    let writer = match &args.out {
        Some(out) if !same_file(out, from) => {
            let mut w = SafeWriter::create(out, args.force)?;
            w.set_prefix(prefix);
            w
        }
        _ => SafeWriter::reopen(from, &snapshots, prefix)?,
    };
    Ok(Start { sim, writer, scene_name, overrides })
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// Runs; returns the exit code (0, or 130 after Ctrl-C).
pub fn run(args: RunArgs, command_line: &str) -> CliResult<i32> {
    set_threads(args.threads)?;
    // Before anything is written: a Ctrl-C that arrives while the file is being created stops
    // the run at its first record instead of killing the process in the middle of a write (and
    // a client that sees the file knows the handler is in place).
    let stop = install_interrupt();
    let Start { mut sim, mut writer, scene_name, overrides } = match (&args.resume, &args.scene) {
        (Some(from), _) => resume(&args, from)?,
        (None, Some(spec)) => fresh(&args, spec)?,
        (None, None) => return Err(input("give a SCENE or --resume FILE.h5")),
    };
    writer.header(
        &sim,
        &Meta { scene_name: &scene_name, command: command_line.to_owned(), overrides: &overrides },
    )?;
    if sim.step_index() == 0 {
        writer.snapshot(&sim)?;
    }
    writer.checkpoint(&sim, false)?;

    let bar = progress(args.quiet, &sim);
    bar.set_message(live_message(&sim));
    let mut write_error: Option<Fail> = None;
    let result = sim.run(&mut |sim, event| {
        match event {
            Event::Record => {
                bar.set_position(sim.step_index());
                bar.set_message(live_message(sim));
                if stop.load(Ordering::SeqCst) {
                    return ControlFlow::Break(());
                }
            }
            Event::Snapshot => {
                if let Err(e) = writer.snapshot(sim).and_then(|()| writer.checkpoint(sim, false)) {
                    write_error = Some(Fail::from(e));
                    return ControlFlow::Break(());
                }
            }
        }
        ControlFlow::Continue(())
    });
    bar.finish_and_clear();
    if let Some(e) = write_error {
        // The message names the file; the file holds everything up to the last checkpoint.
        return Err(e);
    }
    let end = match result {
        Ok(end) => end,
        Err(e) => {
            // Keep what was computed: the file ends at the last good step.
            let _ = writer.checkpoint(&sim, false);
            return Err(Fail::from(e));
        }
    };
    let complete = end == RunEnd::Completed;
    if complete {
        writer.snapshot(&sim)?;
    }
    writer.checkpoint(&sim, complete)?;
    let path = writer.path().to_owned();
    let snaps = writer.snapshots();
    writer.close()?;
    if !args.quiet {
        let totals = sim.totals();
        let s = sim.series();
        eprintln!(
            "{} {}: t = {}, {} snapshots, E = {}, D = {}, {} collisions",
            if complete { "wrote" } else { "interrupted; wrote" },
            path.display(),
            num(sim.time()),
            snaps,
            num(s.energy.last().copied().unwrap_or(f64::NAN)),
            num(s.dispersion.last().copied().unwrap_or(f64::NAN)),
            totals.collisions
        );
        for d in sim.diagnostics() {
            eprintln!("diagnostic at t = {}: {}", num(d.t), d.detail);
        }
        if !complete {
            eprintln!("continue it with: sandstir run --resume {}", path.display());
        }
    }
    Ok(if complete { 0 } else { EXIT_INTERRUPTED })
}
