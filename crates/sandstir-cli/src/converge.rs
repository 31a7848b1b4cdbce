//! `sandstir converge`: a scene's statistics at dt and dt/2 (and optionally 2N particles and
//! half and twice the collision cells), compared by the core's `analysis::converge`, the
//! function `sandstir.converge` calls too.

use crate::cli::ConvergeArgs;
use crate::error::{CliResult, EXIT_INTERRUPTED, input};
use crate::report::num;
use crate::run::install_interrupt;
use crate::scene_arg;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sandstir::analysis::converge::{Report, Request, STATISTICS, Z_PASS, converge as measure};
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::sync::atomic::Ordering;

/// Runs the comparison, prints the report, and returns the exit code (0; 130 after Ctrl-C).
pub fn converge(a: &ConvergeArgs) -> CliResult<i32> {
    if a.seeds == 0 {
        return Err(input("--seeds 0: at least one seed is needed"));
    }
    let (text, _) = scene_arg::scene_text(&a.scene)?;
    let table = scene_arg::table_edited(&text, &a.set, None, |_| {}).map_err(|e| e.context(&a.scene))?;
    // Validated here, so that a bad scene is an input error before anything runs.
    sandstir::scene::Scene::from_table(table.clone())
        .map_err(|e| crate::error::Fail::from(e).context(&a.scene))?;
    let req = Request { seeds: (1..=a.seeds).collect(), particles: a.particles, cells: a.cells };
    let runs = (2 + usize::from(a.particles) + 2 * usize::from(a.cells)) as u64 * a.seeds;
    let target = if a.quiet || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr_with_hz(5)
    };
    let bar = ProgressBar::with_draw_target(Some(1000 * runs), target);
    if let Ok(style) =
        ProgressStyle::with_template("{elapsed_precise} [{bar:28}] {percent:>3}% ETA {eta_precise}  {msg}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    let stop = install_interrupt();
    let (mut last, mut done) = (String::new(), 0u64);
    let report = measure(&table, &req, &mut |variant, seed, frac| {
        let key = format!("{variant}, seed {seed}");
        if key != last {
            if !last.is_empty() {
                done += 1;
            }
            bar.set_message(key.clone());
            last = key;
        }
        bar.set_position(1000 * done + (1000.0 * frac) as u64);
        if stop.load(Ordering::SeqCst) { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    })?;
    bar.finish_and_clear();
    let Some(report) = report else {
        eprintln!("interrupted: no report");
        return Ok(EXIT_INTERRUPTED);
    };
    print!("{}", words(&a.scene, &report));
    Ok(0)
}

/// The report as text: the resolutions, the statistics of each, the comparisons, the verdict.
pub fn words(scene: &str, r: &Report) -> String {
    let mut s = String::new();
    let seeds: Vec<String> = r.seeds.iter().map(|k| k.to_string()).collect();
    let _ = writeln!(s, "sandstir converge {scene}: seeds {} per resolution", seeds.join(", "));
    match r.period {
        Some(p) if r.variants.iter().all(|v| v.periods > 0) => {
            let _ = writeln!(
                s,
                "D and E: phase-uniform averages over whole periods T = {} of the steady part; \
                 stroboscopic: at phase 0",
                num(p)
            );
        }
        Some(p) => {
            let _ = writeln!(
                s,
                "D and E: plain averages over the steady part (some windows hold no whole period \
                 T = {}: run longer for phase averages)",
                num(p)
            );
        }
        None => {
            let _ = writeln!(s, "D and E: averages over the steady part");
        }
    }
    let _ = writeln!(s, "errors: the larger of the block error and the seed-to-seed standard error\n");
    let _ =
        writeln!(s, "{:<10} {:>14} {:>10} {:>7} {:>7}", "resolution", "dt", "particles", "cells", "steady");
    for v in &r.variants {
        let cells = v.cells.map(|c| c.to_string()).unwrap_or_else(|| "-".into());
        let steady = if v.steady { "yes" } else { "no" };
        let _ =
            writeln!(s, "{:<10} {:>14} {:>10} {:>7} {:>7}", v.name, num(v.dt), v.particles, cells, steady);
    }
    let _ = writeln!(s);
    let mut head = format!("{:<16}", "statistic");
    for v in &r.variants {
        let _ = write!(head, " {:>22}", v.name);
    }
    let _ = writeln!(s, "{head}");
    for (k, name) in STATISTICS.iter().enumerate() {
        if r.variants.iter().all(|v| v.values[k].is_none()) {
            continue;
        }
        let mut line = format!("{name:<16}");
        for v in &r.variants {
            let cell = match v.values[k] {
                Some(e) if e.se.is_finite() => format!("{} +- {}", num(e.mean), num(e.se)),
                Some(e) => num(e.mean),
                None => "-".into(),
            };
            let _ = write!(line, " {cell:>22}");
        }
        let _ = writeln!(s, "{line}");
    }
    let _ = writeln!(s);
    for c in &r.comparisons {
        let _ = writeln!(
            s,
            "{:<16} {:<10} vs reference: {:>5.2} se  {}",
            STATISTICS[c.statistic],
            r.variants[c.variant].name,
            c.z,
            if c.pass { "agrees" } else { "DIFFERS" }
        );
    }
    let m = r.comparisons.len();
    let failed = r.comparisons.iter().filter(|c| !c.pass).count();
    let chance = format!(
        "(a converged scene fails at least one of {m} comparisons by chance with probability {:.0} %)",
        100.0 * r.false_alarm()
    );
    let verdict = if m == 0 {
        "no comparison possible: no statistic has an error bar (run longer or with more seeds)".to_string()
    } else if failed == 0 {
        format!("converged: every statistic agrees within {Z_PASS} combined se {chance}")
    } else {
        format!("NOT converged: {failed} of {m} comparisons differ by {Z_PASS} combined se or more {chance}")
    };
    let _ = writeln!(s, "\nverdict: {verdict}");
    if r.variants.iter().any(|v| !v.steady) {
        let _ = writeln!(
            s,
            "note: some runs never reached the steady state; their numbers are averages over the second half"
        );
    }
    s
}
