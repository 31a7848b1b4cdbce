//! Convergence of a scene's statistics (docs/model.md 6.1 (i); issue 17): the scene runs at its
//! own resolution and at finer ones (dt/2; optionally 2N particles; for NTC, half and twice
//! the collision cells), several seeds each, and every steady-state statistic of
//! [`super::stats::Summary`] is compared between the reference and each variant in units of
//! their combined standard error. `sandstir converge` and `sandstir.converge` call
//! [`converge`].
//!
//! **What changes.** Only the resolution: every variant but dt/2 keeps the reference's dt, and
//! each variant takes its records as the scene asks at its own dt, as a user's run would. With
//! records at fixed phases of a periodic flow (the default) a phase-uniform average does not
//! depend on which phases are recorded, and dt/2 keeps the alignment (half of a step that
//! divides the period divides it too). A record grid that drifts against the period drifts
//! differently at dt and at dt/2 (an interval rounded to a whole number of steps of each), so
//! its aliased means differ and the comparison fails, as it should; pinning the record interval
//! would make both runs alias alike and hide it. Snapshots are not taken.
//!
//! **Errors.** A statistic of one run has its block error. Over seeds the estimate is the mean
//! of the seed means, and its error the larger of the propagated block error
//! (sqrt(sum se_i^2)/k) and the seed-to-seed standard error (sd/sqrt(k), with two seeds or more):
//! block errors miss what varies only between runs (which of two states a run settles in, say),
//! and the spread of a few seeds is itself uncertain. The collision rate has no block error, so
//! it is compared only with two seeds or more.
//!
//! A combined error below 1e-9 of the statistic's scale (its own size; the reference E for E
//! and the slip temperature) is raised to it: grains relaxed onto a steady phase of the sine
//! flow have a slip of 1e-27 at the switch, with a block error of 1e-30, and the 1e-28 of dt/2
//! is round-off, not a difference.
//!
//! **Verdict.** A statistic passes when the two estimates differ by less than [`Z_PASS`]
//! combined standard errors, the criterion of docs/model.md 6.1 (i). For a converged scheme each
//! comparison fails with probability 4.6 % (two-sided normal tail), so with m comparisons the
//! chance that at least one fails by chance is 1 - 0.954^m; the report gives m and that chance
//! next to the verdict instead of hiding it.

use super::phases::phase_profile;
use super::seeds::combine_seeds;
use super::stats::{
    BLOCKS, Estimate, SteadyRule, Summary, block_average, record_bins, summarize, window_start,
};
use crate::error::{Error, Result};
use crate::scene::{CollisionPlan, Scene, apply_override, phases::forcing_period};
use crate::sim::{Event, Simulation};
use std::ops::ControlFlow;

/// Combined standard errors below which two estimates agree (docs/model.md 6.1 (i)).
pub const Z_PASS: f64 = 2.0;

/// Relative size of a difference that is round-off, not resolution (see [`converge`]).
const ROUNDOFF: f64 = 1e-9;

/// What to vary besides dt.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// Seeds of every variant (at least one).
    pub seeds: Vec<u64>,
    /// Also run with twice the particles.
    pub particles: bool,
    /// Also run with half and twice the NTC cells per side (hard-disk and maxwell only).
    pub cells: bool,
}

/// One resolution of the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// Short name: "reference", "dt/2", "2N", "cells/2", "2 cells".
    pub name: String,
    /// Time step.
    pub dt: f64,
    /// Particles.
    pub particles: usize,
    /// NTC cells per side, for the NTC models.
    pub cells: Option<usize>,
    /// The statistics, combined over the seeds, in the order of [`STATISTICS`] (absent ones,
    /// such as stroboscopic values without a period, are `None`).
    pub values: Vec<Option<Estimate>>,
    /// Per statistic, the seed means (empty when absent).
    pub seed_means: Vec<Vec<f64>>,
    /// Whether the steady-state rule found a steady state in every seed.
    pub steady: bool,
    /// The fewest whole flow periods a seed's phase averages used (0 without a period, or
    /// when a window held none and the records were averaged plainly).
    pub periods: usize,
}

/// A comparison of the reference with one variant for one statistic.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// Index of the variant in [`Report::variants`].
    pub variant: usize,
    /// Index of the statistic in [`STATISTICS`].
    pub statistic: usize,
    /// |variant - reference| / combined standard error.
    pub z: f64,
    /// z < [`Z_PASS`].
    pub pass: bool,
}

/// Everything [`converge`] measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The reference first, then the variants.
    pub variants: Vec<Variant>,
    /// Every comparison that could be made (both estimates with a finite error).
    pub comparisons: Vec<Comparison>,
    /// The seeds used.
    pub seeds: Vec<u64>,
    /// The flow period the phase averages use, if any.
    pub period: Option<f64>,
}

impl Report {
    /// Whether every comparison passed.
    pub fn converged(&self) -> bool {
        self.comparisons.iter().all(|c| c.pass)
    }
    /// The chance that a converged scheme fails at least one of the comparisons by chance.
    pub fn false_alarm(&self) -> f64 {
        // P(|Z| >= 2) for a standard normal Z.
        let p: f64 = 0.0455;
        1.0 - (1.0 - p).powi(self.comparisons.len() as i32)
    }
}

/// The statistics compared, by name: phase-uniform (or plain) D, E and slip temperature
/// <|v - u|^2>/2 ([`Simulation::slip_temperature`]), their stroboscopic values at phase 0 with
/// a flow period, and the collisions per particle per unit time.
pub const STATISTICS: [&str; 7] =
    ["D", "E", "slip T", "D stroboscopic", "E stroboscopic", "slip T stroboscopic", "collision rate"];

/// The slip temperature's average and stroboscopic value over the summary's window.
struct Slip {
    average: Estimate,
    strobe: Option<Estimate>,
}

/// One of the statistics of a run, in the order of [`STATISTICS`].
fn pick(s: &Summary, slip: &Slip, k: usize) -> Option<Estimate> {
    match k {
        0 => Some(s.dispersion),
        1 => Some(s.energy),
        2 => Some(slip.average),
        3 => s.dispersion_stroboscopic,
        4 => s.energy_stroboscopic,
        5 => slip.strobe,
        // One run gives the rate without an error bar.
        _ => s.collision_rate.is_finite().then_some(Estimate {
            mean: s.collision_rate,
            se: f64::NAN,
            blocks: 1,
        }),
    }
}

/// The slip temperatures `x` recorded at times `t`, averaged as the summary averages E: over
/// the records from the window's start `from`, phase-uniformly over whole periods when the
/// flow has one (super::phases).
fn slip_summary(t: &[f64], x: &[f64], from: f64, period: Option<f64>) -> Result<Slip> {
    if let Some(p) = period
        && let Ok(prof) = phase_profile(t, x, p, from, record_bins(t, p), 0.0, BLOCKS)
    {
        return Ok(Slip { average: prof.uniform, strobe: Some(prof.strobe) });
    }
    let first = t.partition_point(|&s| s < from);
    Ok(Slip { average: block_average(&x[first..], BLOCKS)?, strobe: None })
}

/// The estimate over seeds: the mean of the seed means, with the larger of the propagated block
/// error and the seed-to-seed standard error ([`super::seeds::combine_seeds`], module docs).
fn over_seeds(per_seed: &[Estimate]) -> Result<Estimate> {
    let means: Vec<f64> = per_seed.iter().map(|e| e.mean).collect();
    let ses: Vec<f64> = per_seed.iter().map(|e| e.se).collect();
    let a = combine_seeds(&means, &ses)?;
    Ok(Estimate { mean: a.mean, se: a.se, blocks: per_seed.iter().map(|e| e.blocks).sum() })
}

/// The scene with `overrides` applied (dotted keys, as `--set`).
fn edited(base: &toml::Table, overrides: &[(String, String)]) -> Result<Scene> {
    let mut t = base.clone();
    for (k, v) in overrides {
        apply_override(&mut t, k, v)?;
    }
    Scene::from_table(t)
}

/// Runs one resolution for every seed and summarizes it.
fn measure(
    name: &str,
    base: &toml::Table,
    overrides: &[(String, String)],
    req: &Request,
    rule: &SteadyRule,
    progress: &mut dyn FnMut(&str, u64, f64) -> ControlFlow<()>,
) -> Result<Option<Variant>> {
    let mut summaries = Vec::new();
    let mut slips = Vec::new();
    let (mut dt, mut particles, mut cells) = (f64::NAN, 0, None);
    for &seed in &req.seeds {
        let mut o = overrides.to_vec();
        o.push(("run.seed".into(), seed.to_string()));
        let scene = edited(base, &o)?;
        let mut sim = Simulation::new(scene)?;
        (dt, particles, cells) = (sim.plan().dt, sim.particles().len(), sim.plan().cells());
        let steps = sim.plan().steps.max(1) as f64;
        let mut stopped = false;
        // The slip temperature at every record (the first one, at t = 0, is taken before the
        // run starts).
        let (mut ts, mut slip) = (vec![sim.time()], vec![sim.slip_temperature()]);
        sim.run(&mut |s, event| {
            if event == Event::Record {
                ts.push(s.time());
                slip.push(s.slip_temperature());
            }
            let r = progress(name, seed, s.step_index() as f64 / steps);
            stopped = r.is_break();
            r
        })?;
        if stopped {
            return Ok(None);
        }
        let series = sim.series();
        let (i0, _) = window_start(&series.t, &series.energy, Some(&series.dispersion), rule)?;
        slips.push(slip_summary(&ts, &slip, series.t[i0], rule.period)?);
        summaries.push(summarize(series, particles as u64, BLOCKS, rule)?);
    }
    let mut values = Vec::new();
    let mut seed_means = Vec::new();
    for k in 0..STATISTICS.len() {
        let per: Option<Vec<Estimate>> = summaries.iter().zip(&slips).map(|(s, sl)| pick(s, sl, k)).collect();
        values.push(per.as_ref().map(|p| over_seeds(p)).transpose()?);
        seed_means.push(per.map(|p| p.iter().map(|e| e.mean).collect()).unwrap_or_default());
    }
    Ok(Some(Variant {
        name: name.into(),
        dt,
        particles,
        cells,
        values,
        seed_means,
        steady: summaries.iter().all(|s| s.steady),
        periods: summaries.iter().map(|s| s.periods).min().unwrap_or(0),
    }))
}

/// Runs the scene `base` (a scene table, overrides applied) at its resolution and at the finer
/// ones `req` asks for, and compares their statistics (module docs). `progress(variant, seed,
/// fraction)` is called at every record; returning `Break` stops the measurement (`Ok(None)`).
pub fn converge(
    base: &toml::Table,
    req: &Request,
    progress: &mut dyn FnMut(&str, u64, f64) -> ControlFlow<()>,
) -> Result<Option<Report>> {
    if req.seeds.is_empty() {
        return Err(Error::param("seeds", 0, "at least one seed is needed"));
    }
    let scene = Scene::from_table(base.clone())?;
    // The reference's plan without building its particles (the same t0 as the run's).
    let plan = crate::sim::plan_of(&scene)?;
    // The reference's own dt pinned for every variant but dt/2; the records follow the
    // scene's rule at each dt (module docs); snapshots off (an interval past the end).
    // The scheme is pinned too: with dt given, "auto" would choose ETD2 (docs/model.md 1.2.2),
    // and the comparison is of the scene's own scheme at dt and dt/2.
    let pinned = vec![
        ("run.dt".to_owned(), format!("{:?}", plan.dt)),
        ("drag.scheme".to_owned(), format!("{:?}", plan.scheme.name())),
        ("output.snapshot_every".to_owned(), format!("{:?}", 2.0 * scene.run.t_end)),
    ];
    let with = |extra: &[(&str, String)]| {
        let mut o = pinned.clone();
        for (k, v) in extra {
            o.retain(|(key, _)| key != k);
            o.push(((*k).to_owned(), v.clone()));
        }
        o
    };
    let mut variants: Vec<(String, Vec<(String, String)>)> = vec![
        ("reference".into(), with(&[])),
        ("dt/2".into(), with(&[("run.dt", format!("{:?}", plan.dt / 2.0))])),
    ];
    if req.particles {
        let n = scene.particles.count;
        let doubled = n.checked_mul(2).filter(|d| *d < u32::MAX as usize - 1).ok_or_else(|| {
            Error::param("particles.count", n, "cannot be doubled (at most 2^32 - 2 particles)")
        })?;
        variants.push(("2N".into(), with(&[("particles.count", doubled.to_string())])));
    }
    if req.cells {
        let c = match plan.collisions {
            CollisionPlan::HardDisk { cells, .. } | CollisionPlan::Maxwell { cells, .. } => cells,
            _ => {
                return Err(Error::Inconsistent(
                    "converge: varying the collision cells needs collisions.model = \"hard-disk\" \
                     or \"maxwell\""
                        .into(),
                ));
            }
        };
        if c >= 2 {
            variants.push(("cells/2".into(), with(&[("collisions.cells", (c / 2).to_string())])));
        }
        variants.push(("2 cells".into(), with(&[("collisions.cells", (2 * c).to_string())])));
    }
    let period = forcing_period(&scene).filter(|_| plan.steps_per_period.is_some());
    let rule = SteadyRule { period, ..SteadyRule::default() };
    let mut out = Vec::new();
    for (name, overrides) in &variants {
        match measure(name, base, overrides, req, &rule, progress)? {
            Some(v) => out.push(v),
            None => return Ok(None),
        }
    }
    let mut comparisons = Vec::new();
    // The scale of each statistic, below whose 1e-9 a difference is round-off: D and the rate
    // their own size, E and the slip temperature the reference's E (grains relaxed onto the
    // fluid have a slip of 1e-27, and 1e-28 at dt/2 is no difference).
    let energy = out[0].values[1].map(|e| e.mean.abs()).unwrap_or(0.0);
    for (v, var) in out.iter().enumerate().skip(1) {
        for k in 0..STATISTICS.len() {
            if let (Some(a), Some(b)) = (out[0].values[k], var.values[k]) {
                if a.se == 0.0 && b.se == 0.0 && a.mean == b.mean {
                    continue; // a constant, such as the slip of tracers
                }
                let scale = match STATISTICS[k] {
                    "E" | "slip T" | "E stroboscopic" | "slip T stroboscopic" => energy,
                    _ => a.mean.abs().max(b.mean.abs()),
                };
                // Without an error bar on either side (the rate of a single seed) no comparison;
                // f64::max would drop the NaN.
                let se = a.se.hypot(b.se);
                let se = if se.is_nan() { se } else { se.max(ROUNDOFF * scale) };
                if se.is_finite() && se > 0.0 {
                    let z = (b.mean - a.mean).abs() / se;
                    comparisons.push(Comparison { variant: v, statistic: k, z, pass: z < Z_PASS });
                }
            }
        }
    }
    Ok(Some(Report { variants: out, comparisons, seeds: req.seeds.clone(), period }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_take_the_larger_error() {
        let e = |mean, se| Estimate { mean, se, blocks: 10 };
        // Block errors 0.01 each: propagated 0.01/sqrt(2) = 0.00707; seed means 1 and 2: sd
        // 0.707, se 0.5, which wins.
        let s = over_seeds(&[e(1.0, 0.01), e(2.0, 0.01)]).unwrap();
        assert!((s.mean - 1.5).abs() < 1e-15 && (s.se - 0.5).abs() < 1e-12 && s.blocks == 20);
        // Equal seed means: the block error wins.
        let s = over_seeds(&[e(1.0, 0.01), e(1.0, 0.01)]).unwrap();
        assert!((s.se - 0.01 / 2f64.sqrt()).abs() < 1e-15);
        // One seed: its block error; a rate without block error and one seed: NaN.
        assert_eq!(over_seeds(&[e(1.0, 0.01)]).unwrap().se, 0.01);
        assert!(over_seeds(&[e(1.0, f64::NAN)]).unwrap().se.is_nan());
    }
}
