//! What the engine derives from a scene before running it: the time step (the `auto` rule and
//! the hard limits on a user's dt), the collision model's derived constants, the record
//! cadence, and the time scales that decide the physical regime.
//!
//! **The `auto` time step** is the smallest of
//! - 0.05 / max|grad u|: the fluid strains a particle's neighbourhood by at most 5 % per step
//!   (0.22 for the fourth-order schemes, ETD4 and RK4: the same error, `accuracy`);
//! - T/40 for the sine flow and 2 pi/(40 omega) for the cellular flow (T/16 for fourth order);
//! - tau/2 for inertial particles when they collide (the Lie splitting of drag and collisions
//!   then resolves velocity relaxation), and for the explicit reference schemes (stability);
//! - tau_c/20 for the paper's scheme (collision probability dt/(2 tau_c) = 0.025 per step);
//!   0.02 tau_c for NTC and Maxwell (nu dt = 0.02, docs/model.md 3.5);
//! - t_end/100;
//!
//! then shortened so that T/2 is a whole number of steps for the sine flow (steps never
//! straddle a switch) or t_end is, otherwise. For a periodic flow (the sine flow, the
//! oscillating cellular flow) the period is a whole number of steps instead, and the record
//! and snapshot intervals fit it, so that outputs sit at fixed phases ([`super::phases`],
//! docs/model.md Decision 9).
//!
//! **The `auto` scheme** (`drag.scheme`, the default) gives ETD2 and ETD4 each its automatic
//! dt and takes the one with fewer flow evaluations per unit time (`choose_scheme`,
//! docs/model.md 1.2.2).

use super::phases::{self, PhaseGrid};
use super::{CollisionSpec, FlowSpec, Inelastic, Scene};
use crate::error::{Error, Result};
use crate::flight::Scheme;
use std::f64::consts::PI;

/// The physical time scales of a scene (docs/model.md 8; the paper's tau, tau_c, T and tau_f).
#[derive(Clone, Debug, PartialEq)]
pub struct TimeScales {
    /// Stokes time tau (0 = tracers, inf = no drag).
    pub tau: f64,
    /// Mean time between collisions of one particle (at the reference temperature for NTC).
    pub tau_c: Option<f64>,
    /// Flow period (sine: T; cellular: 2 pi/omega).
    pub period: Option<f64>,
    /// Lyapunov exponent of the flow from the paper's fit lambda T = 1.96 ln(3.35 alpha'), with
    /// alpha' = alpha (displacement convention) or pi alpha (paper convention), docs/model.md 2.
    /// Only for the sine flow with 3.35 alpha' > 1.
    pub lyapunov: Option<f64>,
    /// Largest fluid speed.
    pub max_speed: f64,
    /// Largest velocity-gradient entry of the flow.
    pub max_gradient: f64,
    /// A gridded flow's shortest interval between frames (`None` for the other flows and for
    /// a steady field).
    pub frame_interval: Option<f64>,
    /// Initial granular temperature `T0 = <|v - <v>|^2>/2`.
    pub initial_temperature: f64,
}

impl TimeScales {
    /// tau_f = 1/lambda.
    pub fn tau_f(&self) -> Option<f64> {
        self.lyapunov.map(|l| 1.0 / l)
    }
    /// Stokes number tau/tau_f.
    pub fn stokes(&self) -> Option<f64> {
        self.tau_f().map(|tf| self.tau / tf)
    }
    /// tau/tau_c.
    pub fn tau_over_tau_c(&self) -> Option<f64> {
        self.tau_c.map(|tc| self.tau / tc)
    }
}

/// The collision model as the engine builds it: every derived constant resolved once, here, so
/// that nothing downstream unwraps an option or falls back to a default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CollisionPlan {
    /// No collisions.
    None,
    /// The paper's fixed-rate neighbourhood scheme (docs/model.md 3.4).
    FixedRate {
        /// Mean time between two collisions of one particle.
        tau_c: f64,
        /// Neighbourhood radius R (the scene's, or L/sqrt(pi N), Decision 3).
        radius: f64,
    },
    /// Bird's NTC for hard disks (docs/model.md 3.5).
    HardDisk {
        /// Disk diameter sigma.
        diameter: f64,
        /// Cells per side.
        cells: usize,
        /// Temperature at which the scene's tau_c holds (None when the diameter was given).
        reference_temperature: Option<f64>,
        /// The cells' repeat index (see [`repeat_index`]); `None` for a gas at rest.
        repeat_index: Option<f64>,
    },
    /// NTC with inelastic Maxwell molecules (docs/model.md 3.6).
    Maxwell {
        /// Pair rate constant K = 1/(tau_c n').
        k: f64,
        /// Cells per side.
        cells: usize,
        /// The cells' repeat index (see [`repeat_index`]); `None` for a gas at rest.
        repeat_index: Option<f64>,
    },
}

/// Derived run parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Time step.
    pub dt: f64,
    /// Which limit chose dt (or "given by run.dt").
    pub dt_reason: String,
    /// The free-flight scheme: the scene's, or the one `drag.scheme = "auto"` chose.
    pub scheme: Scheme,
    /// Why: "given by drag.scheme", or the costs that decided the automatic choice.
    pub scheme_reason: String,
    /// Steps to reach t_end (the run ends at steps * dt >= t_end).
    pub steps: u64,
    /// Steps between time-series records.
    pub record_every: u64,
    /// Steps between snapshots.
    pub snapshot_every: u64,
    /// Steps per flow period when the outputs sit at fixed phases of a periodic flow
    /// (docs/model.md Decision 9); `None` for a steady flow, with `output.phase_align = false`,
    /// or when a given dt does not divide the period.
    pub steps_per_period: Option<u64>,
    /// The collision model with its derived constants.
    pub collisions: CollisionPlan,
    /// What every collision model shares (restitution, TC guard, normal, on_collapse); `None`
    /// without collisions.
    pub inelastic: Option<Inelastic>,
    /// Collision probability per step: dt/(2 tau_c) (paper) or nu dt (NTC, Maxwell).
    pub collision_probability: Option<f64>,
    /// Time scales.
    pub timescales: TimeScales,
    /// Accuracy warnings (not errors).
    pub warnings: Vec<String>,
}

impl Plan {
    /// The number of distinct record phases per period: P / record_every when the record
    /// interval divides the period, 1 when it is a whole number of periods; `None` when the
    /// records are not at fixed phases.
    pub fn record_phases(&self) -> Option<u64> {
        let p = self.steps_per_period?;
        let r = self.record_every;
        if p.is_multiple_of(r) {
            Some(p / r)
        } else if r.is_multiple_of(p) {
            Some(1)
        } else {
            None
        }
    }
    /// Fixed-rate scheme: neighbourhood radius R.
    pub fn radius(&self) -> Option<f64> {
        match self.collisions {
            CollisionPlan::FixedRate { radius, .. } => Some(radius),
            _ => None,
        }
    }
    /// NTC and Maxwell: cells per side.
    pub fn cells(&self) -> Option<usize> {
        match self.collisions {
            CollisionPlan::HardDisk { cells, .. } | CollisionPlan::Maxwell { cells, .. } => Some(cells),
            _ => None,
        }
    }
    /// NTC and Maxwell: the repeat index of the cells ([`repeat_index`]); `None` otherwise or
    /// for a gas at rest.
    pub fn repeat_index(&self) -> Option<f64> {
        match self.collisions {
            CollisionPlan::HardDisk { repeat_index, .. } | CollisionPlan::Maxwell { repeat_index, .. } => {
                repeat_index
            }
            _ => None,
        }
    }
    /// Hard disks: diameter sigma.
    pub fn diameter(&self) -> Option<f64> {
        match self.collisions {
            CollisionPlan::HardDisk { diameter, .. } => Some(diameter),
            _ => None,
        }
    }
    /// Maxwell model: pair rate constant K.
    pub fn maxwell_k(&self) -> Option<f64> {
        match self.collisions {
            CollisionPlan::Maxwell { k, .. } => Some(k),
            _ => None,
        }
    }
    /// Hard disks: temperature at which the scene's tau_c holds.
    pub fn reference_temperature(&self) -> Option<f64> {
        match self.collisions {
            CollisionPlan::HardDisk { reference_temperature, .. } => reference_temperature,
            _ => None,
        }
    }

    /// Derives the plan; `t0` is the initial temperature of the actual initial state.
    ///
    /// The steps, in order (the order of the limits and of the warnings is part of the result):
    /// the flow's scales, the collision model's constants and its limit on dt, the other limits,
    /// the time step and its reason, the hard limits on that step, and the step counts.
    pub fn new(scene: &Scene, t0: f64) -> Result<Plan> {
        let flow = FlowScales::of(scene)?;
        let mut warnings = Vec::new();
        let model = ModelPlan::of(scene, t0, &flow, &mut warnings)?;
        // The time step for a scheme: its limits (every species' own in a mixture, the
        // collision model's first), on the grid of the flow's phases or of T/2 and t_end.
        let step_for = |scheme: Scheme, warnings: &mut Vec<String>| {
            let limits = if scene.is_mixture() {
                let mut all: Vec<Limit> = model.limit.clone().into_iter().collect();
                for (k, sp) in scene.species.iter().enumerate() {
                    let view = scene.species_scene(k);
                    for (dt, why) in dt_limits(&view, &flow, None, scheme) {
                        all.push((dt, format!("species {}: {why}", sp.name)));
                    }
                }
                all
            } else {
                dt_limits(scene, &flow, model.limit.clone(), scheme)
            };
            let half = step_grid(scene, &flow);
            match phase_period(scene) {
                Some(period) => aligned_time_step(scene, &limits, period, half, flow.multiple, warnings),
                None => {
                    let (dt, why) = time_step(scene, &limits, half);
                    (dt, why, None)
                }
            }
        };
        let (scheme, scheme_reason, (dt, dt_reason, grid)) = match scene.drag.scheme.given() {
            Some(s) => (s, "given by drag.scheme".to_owned(), step_for(s, &mut warnings)),
            None if scene.run.dt.value().is_some() => (
                Scheme::Etd2,
                "auto: ETD2, as run.dt is given (ETD4 pays for its five flow evaluations per \
                 step only through a longer automatic step)"
                    .to_owned(),
                step_for(Scheme::Etd2, &mut warnings),
            ),
            None => choose_scheme(&step_for, &mut warnings),
        };
        let half = step_grid(scene, &flow);
        if scene.tracers() && (scene.drag.added_mass() != 0.0 || scene.forces.gravity() != [0.0; 2]) {
            warnings.push(
                "drag.tau = 0 makes the particles tracers, which move with the fluid: added mass \
                 (beta) and gravity have no effect on them"
                    .into(),
            );
        }
        let collision_probability = collision_probability(scene, dt, model.tau_c, &mut warnings)?;
        if scene.is_mixture() {
            for k in 0..scene.species.len() {
                check_drag_stability(&scene.species_scene(k), scheme, dt)?;
            }
        } else {
            check_drag_stability(scene, scheme, dt)?;
        }
        check_half_period(half, dt, &mut warnings)?;
        check_step_count(scene, dt, &dt_reason)?;
        let cadence = Cadence::of(scene, dt, grid);
        check_frame_span(scene, &flow, cadence.steps, dt)?;

        Ok(Plan {
            dt,
            dt_reason,
            scheme,
            scheme_reason,
            steps: cadence.steps,
            record_every: cadence.record_every,
            snapshot_every: cadence.snapshot_every,
            steps_per_period: grid.map(|g| g.steps_per_period),
            collisions: model.collisions,
            inelastic: scene.collisions.inelastic(),
            collision_probability,
            timescales: TimeScales {
                tau: scene.smallest_tau(),
                tau_c: model.tau_c,
                period: flow.period,
                lyapunov: flow.lyapunov,
                max_speed: flow.max_speed,
                max_gradient: flow.max_gradient,
                frame_interval: flow.frame_interval,
                initial_temperature: t0,
            },
            warnings,
        })
    }
}

/// A candidate limit on the automatic time step, with the reason shown when it is the smallest.
type Limit = (f64, String);

/// What the flow alone sets: its speed and gradient scales, its period and, for the sine flow,
/// the Lyapunov exponent of the paper's fit; for a gridded flow its frames.
struct FlowScales {
    max_speed: f64,
    max_gradient: f64,
    period: Option<f64>,
    lyapunov: Option<f64>,
    /// The shortest interval between frames of a gridded flow.
    frame_interval: Option<f64>,
    /// The interval of evenly spaced frames (every interval, the periodic wrap included, the
    /// same to 1e-9): the automatic dt divides it, so that steps end on frame times.
    even_frames: Option<f64>,
    /// The factor of the steps per period of a phase-aligned grid (2 for the sine flow, the
    /// frame count of evenly spaced periodic frames, else 1).
    multiple: u64,
    /// The time the frames cover from the first (infinite for steady and periodic fields).
    span: f64,
}

impl FlowScales {
    fn of(scene: &Scene) -> Result<FlowScales> {
        if let Some(g) = scene.flow_grid()? {
            let interval = g.frame_interval();
            let even = interval.filter(|&d| g.evenly_spaced(d));
            let multiple = match (&scene.flow, even) {
                (FlowSpec::Gridded { period: Some(_), .. }, Some(_)) => g.frames() as u64,
                _ => 1,
            };
            let period = match &scene.flow {
                FlowSpec::Gridded { period, .. } => *period,
                _ => None,
            };
            return Ok(FlowScales {
                max_speed: g.max_speed(),
                max_gradient: g.max_gradient(),
                period,
                lyapunov: None,
                frame_interval: interval,
                even_frames: even,
                multiple,
                span: g.time_span(),
            });
        }
        let l = scene.domain.length;
        let (max_speed, max_gradient, period, lyapunov) = match &scene.flow {
            FlowSpec::Sine { alpha, period, amplitude } => {
                let u = amplitude.speed(*alpha, *period, l);
                let a_eff = match amplitude {
                    crate::flow::Amplitude::Displacement => *alpha,
                    crate::flow::Amplitude::Paper => PI * alpha,
                };
                let lam = (3.35 * a_eff.abs() > 1.0).then(|| 1.96 * (3.35 * a_eff.abs()).ln() / period);
                (u.abs(), u.abs() * 2.0 * PI / l, Some(*period), lam)
            }
            FlowSpec::Cellular { speed, cells, omega, .. } => {
                let k = *cells as f64 * PI / l;
                let per = (*omega > 0.0).then(|| 2.0 * PI / omega);
                (speed.abs(), speed.abs() * k, per, None)
            }
            FlowSpec::Still {} => (0.0, 0.0, None, None),
            FlowSpec::Uniform { velocity } => (velocity[0].hypot(velocity[1]), 0.0, None, None),
            FlowSpec::Gridded { .. } => unreachable!("a gridded flow has a grid (returned above)"),
        };
        let multiple = if matches!(scene.flow, FlowSpec::Sine { .. }) { 2 } else { 1 };
        Ok(FlowScales {
            max_speed,
            max_gradient,
            period,
            lyapunov,
            frame_interval: None,
            even_frames: None,
            multiple,
            span: f64::INFINITY,
        })
    }
}

/// The collision model's part of the plan: its derived constants, its tau_c (given, or 1/nu at
/// the temperature scale for hard disks given by diameter) and its limit on the automatic dt.
struct ModelPlan {
    collisions: CollisionPlan,
    tau_c: Option<f64>,
    limit: Option<Limit>,
}

/// What the collision models' constants are derived from.
struct ModelInputs {
    /// Box side L.
    l: f64,
    /// Number of particles N.
    n: f64,
    /// Density of collision partners n' = max(N - 1, 1)/L^2.
    partner_density: f64,
    /// Initial temperature of the actual initial state.
    t0: f64,
    /// Temperature scale for collision rates: T0, or U^2/4 when the initial state is cold.
    t_scale: f64,
    /// Whether the fluid velocity varies in space (then NTC cells are at most L/50).
    sheared: bool,
}

impl ModelPlan {
    /// Resolves the scene's collision model; the fixed-rate scheme may add a warning.
    fn of(scene: &Scene, t0: f64, flow: &FlowScales, warnings: &mut Vec<String>) -> Result<ModelPlan> {
        let max_speed = flow.max_speed;
        let l = scene.domain.length;
        let n = scene.particles.count as f64;
        let partner_density = (n - 1.0).max(1.0) / (l * l);
        // Temperature scale for collision rates when the initial state is cold.
        let t_scale = if t0 > 0.0 { t0 } else { 0.25 * max_speed * max_speed };
        let inputs = ModelInputs { l, n, partner_density, t0, t_scale, sheared: flow.max_gradient > 0.0 };
        match &scene.collisions {
            CollisionSpec::None {} => {
                Ok(ModelPlan { collisions: CollisionPlan::None, tau_c: None, limit: None })
            }
            CollisionSpec::FixedRate { tau_c, radius, .. } => {
                Ok(fixed_rate(*tau_c, radius.value(), &inputs, warnings))
            }
            CollisionSpec::HardDisk { tau_c, diameter, reference_temperature, cells, .. } => {
                // A mixture's species may have larger disks than the model's: the rate bound
                // and the mean free path of the automatic cells use the largest.
                let largest = scene
                    .species
                    .iter()
                    .filter_map(|s| s.diameter)
                    .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d))));
                hard_disk(
                    *tau_c,
                    *diameter,
                    *reference_temperature,
                    cells.value(),
                    largest,
                    &inputs,
                    warnings,
                )
            }
            CollisionSpec::Maxwell { tau_c, cells, .. } => {
                Ok(maxwell(*tau_c, cells.value(), &inputs, warnings))
            }
        }
    }
}

/// The paper's scheme: R given or L/sqrt(pi N) (Decision 3), dt limited to tau_c/20, and a
/// warning when R exceeds the mean free path estimate.
fn fixed_rate(tc: f64, radius: Option<f64>, inputs: &ModelInputs, warnings: &mut Vec<String>) -> ModelPlan {
    let ModelInputs { l, n, t_scale, .. } = *inputs;
    let rr = radius.unwrap_or(l / (PI * n).sqrt());
    let limit = (tc / 20.0, "collision probability dt/(2 tau_c) = 0.025 (tau_c/20)".into());
    let mfp = (PI * t_scale / 2.0).sqrt() * tc;
    if t_scale > 0.0 && rr > mfp {
        warnings.push(format!(
            "neighbourhood radius R = {rr:.4} exceeds the mean free path estimate {mfp:.4} \
             (mean speed at T = {t_scale:.4} times tau_c); the paper asks for R below it"
        ));
    }
    ModelPlan {
        collisions: CollisionPlan::FixedRate { tau_c: tc, radius: rr },
        tau_c: Some(tc),
        limit: Some(limit),
    }
}

/// NTC for hard disks: the diameter given, or from tau_c at the reference temperature
/// (default: the initial one); nu = 2 n' sigma sqrt(pi T) sets the limit nu dt = 0.02. In a
/// mixture whose species have their own diameters, the largest (`largest`, when it exceeds
/// the model's) bounds the rate and the mean free path: a particle meets no partner faster
/// than one of all-largest disks would.
#[allow(clippy::too_many_arguments)] // the model's keys, the mixture's largest disk and the inputs
fn hard_disk(
    tc: Option<f64>,
    d: Option<f64>,
    tr: Option<f64>,
    c: Option<usize>,
    largest: Option<f64>,
    inputs: &ModelInputs,
    warnings: &mut Vec<String>,
) -> Result<ModelPlan> {
    let ModelInputs { partner_density, t0, t_scale, .. } = *inputs;
    let mut reference_temperature = None;
    let sigma = match (tc, d) {
        (Some(tc), _) => {
            let tref = match tr {
                Some(t) => t,
                None if t0 > 0.0 => t0,
                None => {
                    return Err(Error::Inconsistent(
                        "collisions: the hard-disk rate scales as sqrt(T), so tau_c needs \
                         a reference temperature, but the initial temperature is 0; give \
                         collisions.reference_temperature or collisions.diameter"
                            .into(),
                    ));
                }
            };
            reference_temperature = Some(tref);
            1.0 / (2.0 * partner_density * tc * (PI * tref).sqrt())
        }
        (None, Some(d)) => d,
        (None, None) => unreachable!("validated: one of tau_c and diameter"),
    };
    // nu = 2 n' sigma sqrt(pi T) (docs/model.md 3.3) at the temperature scale.
    let nu = 2.0 * partner_density * sigma * (PI * t_scale).sqrt();
    let tc_eff = if nu > 0.0 { 1.0 / nu } else { f64::INFINITY };
    let sigma_model = sigma;
    let sigma = largest.map_or(sigma, |d| d.max(sigma));
    let nu = 2.0 * partner_density * sigma * (PI * t_scale).sqrt();
    let limit = (nu > 0.0).then(|| (0.02 / nu, "nu dt = 0.02 (docs/model.md 3.5)".into()));
    // l = 1/(2 sqrt(2) n' sigma) (docs/model.md 3.3), whatever the temperature; infinite for
    // point disks, which never collide.
    let mfp = 1.0 / (2.0 * 2f64.sqrt() * partner_density * sigma);
    let (cells, repeat_index) = ntc_cells(c, mfp.is_finite().then_some(mfp), inputs, warnings);
    Ok(ModelPlan {
        collisions: CollisionPlan::HardDisk {
            diameter: sigma_model,
            cells,
            reference_temperature,
            repeat_index,
        },
        tau_c: Some(tc.unwrap_or(tc_eff)),
        limit,
    })
}

/// Inelastic Maxwell molecules: K = 1/(tau_c n'), dt limited by nu dt = 0.02.
fn maxwell(tc: f64, c: Option<usize>, inputs: &ModelInputs, warnings: &mut Vec<String>) -> ModelPlan {
    let ModelInputs { partner_density, t_scale, .. } = *inputs;
    let limit = (0.02 * tc, "nu dt = 0.02 (docs/model.md 3.5)".into());
    // The mean speed sqrt(pi T/2) of a 2D Maxwellian times the mean free time.
    let mfp = (t_scale > 0.0).then(|| (PI * t_scale / 2.0).sqrt() * tc);
    let (cells, repeat_index) = ntc_cells(c, mfp, inputs, warnings);
    ModelPlan {
        collisions: CollisionPlan::Maxwell { k: 1.0 / (tc * partner_density), cells, repeat_index },
        tau_c: Some(tc),
        limit: Some(limit),
    }
}

/// The largest repeat index the automatic NTC cells allow: about 0.2 % less cooling than the
/// Haff rate (docs/model.md 3.5, "Automatic cells": 0.22 % per 0.01 of index, measured).
pub const REPEAT_INDEX_MAX: f64 = 0.01;

/// A repeat index above which `sandstir check` warns (a cooling-rate bias near 1 %).
const REPEAT_INDEX_WARN: f64 = 0.05;

/// Most NTC cells per side.
const MAX_CELLS: usize = 4096;

/// Fewest NTC cells per side in a flow with gradients (side <= L/50, docs/model.md 3.5).
const SHEARED_CELLS: usize = 50;

/// The repeat index of `cells` NTC cells per side for N particles of mean free path `mfp` in a
/// box of side L: rho = L c/(N l) = (h/l)/N_c, the collisions one particle has while it crosses
/// a cell of side h divided by the particles N_c sharing it, i.e. the expected number of times a
/// given pair of the same cell collides while both stay in it. DSMC draws partners without
/// looking at positions, so two particles that just collided and are flying apart may collide
/// again as long as they share a cell; with rho near 1 a large share of all collisions are such
/// repeats among a few neighbours whose velocities the earlier collisions made alike, and the
/// gas cools too slowly (10 % at rho = 1, docs/model.md 3.5).
pub fn repeat_index(cells: usize, n: f64, l: f64, mfp: f64) -> f64 {
    l * cells as f64 / (n * mfp)
}

/// NTC cells per side and their repeat index: the scene's, or automatic. The automatic grid
/// is the finest that keeps the repeat index at most [`REPEAT_INDEX_MAX`], and never finer than
/// a third of the mean free path (Bird's rule) or [`MAX_CELLS`]; in a flow with gradients it is
/// at least [`SHEARED_CELLS`] per side whatever the repeat index, because a coarser grid lets
/// particles collide across the flow's velocity differences (docs/model.md 3.5). Without a mean
/// free path (a gas at rest) the grid is the flow's minimum. A repeat index above
/// [`REPEAT_INDEX_WARN`] is a warning.
fn ntc_cells(
    given: Option<usize>,
    mfp: Option<f64>,
    inputs: &ModelInputs,
    warnings: &mut Vec<String>,
) -> (usize, Option<f64>) {
    let ModelInputs { l, n, sheared, .. } = *inputs;
    let floor = if sheared { SHEARED_CELLS } else { 1 };
    let cells = given.unwrap_or_else(|| match mfp {
        Some(m) => {
            let by_mfp = (3.0 * l / m).ceil().min(MAX_CELLS as f64);
            let by_repeat = (REPEAT_INDEX_MAX * n * m / l).floor();
            (by_mfp.min(by_repeat).max(floor as f64)) as usize
        }
        None => floor,
    });
    let rho = mfp.map(|m| repeat_index(cells, n, l, m));
    if let (Some(rho), Some(m)) = (rho, mfp)
        && rho > REPEAT_INDEX_WARN
    {
        let fewer = ((REPEAT_INDEX_WARN * n * m / l).floor() as usize).max(1);
        // rho = L c/(N l): at the same tau_c (so the same l), N particles lower it.
        let more = (l * cells as f64 / (REPEAT_INDEX_WARN * m)).ceil();
        let (why, advice) = if given.is_some() && (!sheared || fewer >= SHEARED_CELLS) {
            ("collisions.cells", format!("at most {fewer} cells per side keep it below {REPEAT_INDEX_WARN}"))
        } else if given.is_some() {
            (
                "collisions.cells",
                format!(
                    "below {SHEARED_CELLS} per side the flow's velocity differences across a cell are \
                     dissipated, so only more particles at the same tau_c lower it: N >= {more}"
                ),
            )
        } else {
            (
                "the flow needs at least 50 per side",
                format!("only more particles at the same tau_c lower it: N >= {more}"),
            )
        };
        warnings.push(format!(
            "NTC cells: {cells} per side ({why}) give a repeat index of {rho:.3} (> {REPEAT_INDEX_WARN}): \
             pairs that just collided meet again in their cell, and the gas cools too slowly \
             (about 1 % at 0.05, 4 % at 0.25, 10 % at 1; docs/model.md 3.5); {advice}"
        ));
    }
    (cells, rho)
}

/// Whether a free-flight scheme is one of the explicit reference schemes.
fn is_explicit(scheme: Scheme) -> bool {
    matches!(scheme, Scheme::Euler | Scheme::Rk4)
}

/// The flow's accuracy limits on the automatic dt for a scheme of the given order: the largest
/// strain per step (of the fluid, of the Maxey-Riley target, or the settling distance in units
/// of the flow's length scale) and the steps per flow period.
///
/// The second-order values, 0.05 and 40 (a phase step omega h = 2 pi/40 = 0.157), are the
/// original rule. A fourth-order scheme makes the same error per unit time, C4 (lambda h4)^4
/// against C2 (lambda h2)^2, at lambda h4 = sqrt(lambda h2) (C2/C4)^(1/4); with C2 = C4
/// that is sqrt(0.05) = 0.224 and sqrt(0.157) = 0.396 = 2 pi/15.9, hence 0.22 and 16 steps
/// per period. The measured constants make ETD4 more accurate still: in every panel of the
/// work-precision report ETD4 needs lambda h <= 0.53-0.93, not 0.22, to match ETD2's error
/// at lambda h = 0.05 (docs/model.md 1.2.2, BENCHMARKS.md), a margin of 30 or more in error.
fn accuracy(scheme: Scheme) -> (f64, f64, &'static str) {
    match scheme {
        Scheme::Etd4 | Scheme::Rk4 => (0.22, 16.0, "fourth-order"),
        _ => (0.05, 40.0, "second-order"),
    }
}

/// The automatic choice between ETD2 and ETD4 (`drag.scheme = "auto"`, docs/model.md 1.2.2):
/// each gets the automatic dt of its own accuracy limits, and the one with fewer flow
/// evaluations per particle per unit of time wins (ETD2 makes 2 per step, ETD4 5; on a tie,
/// ETD2). Where collisions or drag relaxation set the step, both get the same dt and ETD2
/// wins; where the flow sets it, ETD4's step is up to 4.4 times longer (0.22/0.05) at no
/// larger error. The count leaves out the collision step, which costs the same per step
/// whichever the scheme: counting it would favour the longer step, so the rule errs towards
/// ETD2 (and keeps collisional scenes as they were) where the two are close.
#[allow(clippy::type_complexity)] // the step closure's result: dt, reason, phase grid
fn choose_scheme(
    step_for: &dyn Fn(Scheme, &mut Vec<String>) -> (f64, String, Option<PhaseGrid>),
    warnings: &mut Vec<String>,
) -> (Scheme, String, (f64, String, Option<PhaseGrid>)) {
    let (mut w2, mut w4) = (warnings.clone(), warnings.clone());
    let second = step_for(Scheme::Etd2, &mut w2);
    let fourth = step_for(Scheme::Etd4, &mut w4);
    let (c2, c4) = (2.0 / second.0, 5.0 / fourth.0);
    // The limit that holds ETD4's step, from its dt reason ("auto: <limit>, on the grid ...").
    let held_by =
        fourth.1.trim_start_matches("auto: ").split(", on the grid").next().unwrap_or("").to_owned();
    if c4 < c2 {
        *warnings = w4;
        let why = format!(
            "auto: ETD4, as the flow sets the step: {} flow evaluations per particle per unit time \
             at dt = {}, against {} for ETD2 at dt = {} (docs/model.md 1.2.2)",
            fmt_g(c4),
            fmt_g(fourth.0),
            fmt_g(c2),
            fmt_g(second.0)
        );
        (Scheme::Etd4, why, fourth)
    } else {
        *warnings = w2;
        let why = format!(
            "auto: ETD2, as ETD4's step would be held to dt = {} by {held_by}: {} flow evaluations \
             per particle per unit time at dt = {}, against {} for ETD4 (docs/model.md 1.2.2)",
            fmt_g(fourth.0),
            fmt_g(c2),
            fmt_g(second.0),
            fmt_g(c4)
        );
        (Scheme::Etd2, why, second)
    }
}

/// A number in at most four significant digits, without trailing zeros.
fn fmt_g(x: f64) -> String {
    let s = format!("{x:.4e}");
    let v: f64 = s.parse().unwrap_or(x);
    format!("{v}")
}

/// Every limit of the automatic dt for `scheme`, the collision model's first (on a tie the
/// first wins).
fn dt_limits(scene: &Scene, flow: &FlowScales, collision: Option<Limit>, scheme: Scheme) -> Vec<Limit> {
    let (strain, per_period, order) = accuracy(scheme);
    let tau = scene.drag.tau;
    let mut limits: Vec<Limit> = Vec::new();
    limits.extend(collision);
    let beta = scene.drag.added_mass();
    let inertial = tau > 0.0 && tau.is_finite();
    if flow.max_gradient > 0.0 && inertial && beta != 0.0 {
        // The particles relax to w = u + tau beta Du/Dt + ..., whose gradient is about
        // |grad u| (1 + tau beta |grad u|) (|grad Du/Dt| ~ |grad u|^2; docs/model.md 1.7).
        let g = flow.max_gradient * (1.0 + tau * beta * flow.max_gradient);
        limits.push((
            strain / g,
            format!(
                "strain of the Maxey-Riley target per step {strain} for a {order} scheme \
                 ({strain}/(|grad u| (1 + tau beta |grad u|)))"
            ),
        ));
    } else if flow.max_gradient > 0.0 {
        limits.push((
            strain / flow.max_gradient,
            format!("fluid strain per step {strain} for a {order} scheme ({strain}/max|grad u|)"),
        ));
    }
    let gravity = scene.forces.gravity();
    let settling = if inertial { tau * (1.0 - beta).abs() * gravity[0].hypot(gravity[1]) } else { 0.0 };
    if flow.max_gradient > 0.0 && settling > 0.0 {
        // Grains settling at v_s cross the flow's length scale U/|grad u| in U/(|grad u| v_s).
        let scale = flow.max_speed / flow.max_gradient;
        limits.push((
            strain * scale / settling,
            format!(
                "settling across {strain} of the flow's length scale per step for a {order} \
                 scheme ({strain} U/(|grad u| v_s))"
            ),
        ));
    }
    if let Some(p) = flow.period {
        limits.push((
            p / per_period,
            format!(
                "{} steps per half period of the flow for a {order} scheme (T/{per_period})",
                per_period / 2.0
            ),
        ));
    }
    if let Some(d) = flow.frame_interval {
        limits.push((d, "a step crosses at most one frame time (the shortest frame interval)".into()));
    }
    if tau > 0.0 && tau.is_finite() && (scene.has_collisions() || is_explicit(scheme)) {
        limits.push((tau / 2.0, "drag relaxation resolved (tau/2)".into()));
    }
    let t_end = scene.run.t_end;
    limits.push((t_end / 100.0, "at least 100 steps (t_end/100)".into()));
    limits
}

/// The grid of the automatic dt besides t_end: T/2 for the sine flow (also the longest step
/// allowed), the frame interval of a gridded flow whose frames are evenly spaced.
#[derive(Clone, Copy, Debug)]
enum StepGrid {
    HalfPeriod(f64),
    Frames(f64),
}

impl StepGrid {
    fn length(self) -> f64 {
        match self {
            StepGrid::HalfPeriod(h) | StepGrid::Frames(h) => h,
        }
    }
    fn name(self) -> &'static str {
        match self {
            StepGrid::HalfPeriod(_) => "T/2",
            StepGrid::Frames(_) => "the frame interval",
        }
    }
}

fn step_grid(scene: &Scene, flow: &FlowScales) -> Option<StepGrid> {
    match &scene.flow {
        FlowSpec::Sine { period, .. } => Some(StepGrid::HalfPeriod(0.5 * period)),
        _ => flow.even_frames.map(StepGrid::Frames),
    }
}

/// A gridded flow whose frames do not repeat ends at its last frame: a run must not go past it.
fn check_frame_span(scene: &Scene, flow: &FlowScales, steps: u64, dt: f64) -> Result<()> {
    let end = steps as f64 * dt;
    if end > flow.span * (1.0 + 1e-9) {
        return Err(Error::param(
            "run.t_end",
            scene.run.t_end,
            format!(
                "the run reaches t = {end} ({steps} steps of dt = {dt}), past the field's last \
                 frame at t = {} (time from the first frame): shorten the run, or give \
                 flow.period if the frames repeat",
                flow.span
            ),
        ));
    }
    Ok(())
}

/// The smallest limit (the first on a tie) and its reason.
fn smallest(limits: &[Limit], t_end: f64) -> Limit {
    limits.iter().min_by(|a, b| a.0.total_cmp(&b.0)).cloned().unwrap_or((t_end / 100.0, "t_end/100".into()))
}

/// The flow period the outputs are aligned with: a periodic flow's, unless the scene turns
/// alignment off.
fn phase_period(scene: &Scene) -> Option<f64> {
    phases::forcing_period(scene).filter(|_| scene.output.phase_align)
}

/// A periodic flow: the user's dt (on the phase grid when T/dt is whole), or the smallest
/// limit shortened so that the period is a whole number of steps that the output intervals
/// fit (scene::phases).
fn aligned_time_step(
    scene: &Scene,
    limits: &[Limit],
    period: f64,
    half: Option<StepGrid>,
    multiple: u64,
    warnings: &mut Vec<String>,
) -> (f64, String, Option<PhaseGrid>) {
    match scene.run.dt.value() {
        Some(dt) => (dt, "given by run.dt".to_owned(), phases::given_grid(scene, period, dt, warnings)),
        None => {
            let (raw, why) = smallest(limits, scene.run.t_end);
            let p_min = (period / raw * (1.0 - 1e-12)).ceil().max(1.0);
            if p_min.is_nan() || p_min > phases::MAX_STEPS_PER_PERIOD as f64 {
                warnings.push(format!(
                    "the flow period T = {period} is {p_min:.3e} steps of the automatic dt: outputs are \
                     not aligned with its phases (at most {} steps per period are)",
                    phases::MAX_STEPS_PER_PERIOD
                ));
                let (dt, why) = time_step(scene, limits, half);
                return (dt, why, None);
            }
            let grid = phases::auto_grid(scene, period, p_min as u64, multiple, warnings);
            let p = grid.steps_per_period;
            (
                period / p as f64,
                format!("auto: {why}, on the grid T / {p} (outputs at fixed phases of the period)"),
                Some(grid),
            )
        }
    }
}

/// The user's dt, or the smallest limit shortened onto the grid T/2 (sine flow) or t_end.
fn time_step(scene: &Scene, limits: &[Limit], half: Option<StepGrid>) -> (f64, String) {
    let t_end = scene.run.t_end;
    match scene.run.dt.value() {
        Some(dt) => (dt, "given by run.dt".to_owned()),
        None => {
            let (raw, why) = smallest(limits, t_end);
            let grid = half.map_or(t_end, StepGrid::length);
            let k = (grid / raw * (1.0 - 1e-12)).ceil().max(1.0);
            (grid / k, format!("auto: {why}, on the grid {} / {k}", half.map_or("t_end", StepGrid::name)))
        }
    }
}

/// Collision probability per step, refused above 1 and warned about above 0.05.
fn collision_probability(
    scene: &Scene,
    dt: f64,
    tau_c: Option<f64>,
    warnings: &mut Vec<String>,
) -> Result<Option<f64>> {
    match &scene.collisions {
        CollisionSpec::None {} => Ok(None),
        CollisionSpec::FixedRate { tau_c: tc, .. } => {
            let p = dt / (2.0 * tc);
            if p > 1.0 {
                return Err(Error::TimeStep {
                    dt,
                    limit: format!(
                        "the collision probability per step dt/(2 tau_c) = {p:.4} exceeds 1 by {:.4}; \
                         use dt <= 2 tau_c = {} (tau_c/20 = {} is accurate)",
                        p - 1.0,
                        2.0 * tc,
                        tc / 20.0
                    ),
                });
            }
            if p > 0.05 {
                warnings.push(format!(
                    "collision probability per step {p:.3} > 0.05: the splitting error is O(p); \
                     dt <= tau_c/20 keeps it near 1 %"
                ));
            }
            Ok(Some(p))
        }
        CollisionSpec::HardDisk { .. } | CollisionSpec::Maxwell { .. } => {
            let nu = 1.0 / tau_c.unwrap_or(f64::INFINITY);
            let p = nu * dt;
            if p > 1.0 {
                return Err(Error::TimeStep {
                    dt,
                    limit: format!(
                        "nu dt = {p:.4} exceeds 1 by {:.4}: particles would collide more than once per \
                         step on average; use dt <= 0.02/nu = {}",
                        p - 1.0,
                        0.02 / nu
                    ),
                });
            }
            if p > 0.05 {
                warnings.push(format!("nu dt = {p:.3} > 0.05: the DSMC time-step bias is O(nu dt)"));
            }
            Ok(Some(p))
        }
    }
}

/// The explicit reference schemes are refused beyond their stability bound on dt/tau.
fn check_drag_stability(scene: &Scene, scheme: Scheme, dt: f64) -> Result<()> {
    let tau = scene.drag.tau;
    if tau > 0.0 && tau.is_finite() && is_explicit(scheme) {
        let (bound, name) = if scheme == Scheme::Euler { (2.0, "explicit Euler") } else { (2.785, "RK4") };
        if dt / tau >= bound {
            return Err(Error::TimeStep {
                dt,
                limit: format!(
                    "{name} is unstable for dt/tau >= {bound}, and dt/tau = {:.4}; use dt < {} or \
                     drag.scheme = \"etd4\" (fourth order like RK4, stable for any dt/tau)",
                    dt / tau,
                    bound * tau
                ),
            });
        }
    }
    Ok(())
}

/// Sine flow: no step longer than T/2, and a warning when dt does not divide it.
fn check_half_period(half: Option<StepGrid>, dt: f64, warnings: &mut Vec<String>) -> Result<()> {
    if let Some(StepGrid::Frames(d)) = half {
        let k = d / dt;
        if k >= 1.0 && (k - k.round()).abs() > 1e-9 * k {
            warnings.push(format!(
                "dt does not divide the frame interval {d}: free flight is split exactly at each \
                 frame time, which costs a second pass over the particles in those steps"
            ));
        }
        return Ok(());
    }
    if let Some(h) = half.map(StepGrid::length) {
        if dt > h * (1.0 + 1e-12) {
            return Err(Error::TimeStep {
                dt,
                limit: format!("a step may not be longer than the half period T/2 = {h} of the sine flow"),
            });
        }
        let k = h / dt;
        if (k - k.round()).abs() > 1e-9 * k {
            warnings.push(format!(
                "dt does not divide T/2 = {h}: free flight is split exactly at each flow switch, \
                 but collisions still happen once per step"
            ));
        }
    }
    Ok(())
}

/// Steps of `dt` that reach time `t`: the first step grid point at or past `t`, with a relative
/// slack of 1e-12 so that t = k dt computed in floating point lands on k, not k + 1. As f64, so
/// that callers can refuse counts beyond u64.
pub fn steps_to(t: f64, dt: f64) -> f64 {
    ((t / dt) * (1.0 - 1e-12)).ceil()
}

/// Whole steps of `dt` nearest the interval `every` (records, snapshots, callbacks); 0 when
/// `every` < dt/2, which callers raise to 1.
pub fn steps_per(every: f64, dt: f64) -> u64 {
    (every / dt).round() as u64
}

/// Most steps a run may take: step times are k dt, exact only while k < 2^53.
pub const MAX_STEPS: f64 = 9_007_199_254_740_992.0;

/// Refuses a run of more than [`MAX_STEPS`] steps (a flow, a force or a dt that is off by
/// orders of magnitude), naming what set dt, instead of starting a run that cannot end.
fn check_step_count(scene: &Scene, dt: f64, why: &str) -> Result<()> {
    let steps = steps_to(scene.run.t_end, dt);
    if steps.is_nan() || steps > MAX_STEPS {
        return Err(Error::param(
            "run.t_end",
            scene.run.t_end,
            format!(
                "with dt = {dt:e} ({why}) the run would take {steps:e} steps, more than 2^53 \
                 (step times k dt stop being exact); check the scene's speeds, forces and dt"
            ),
        ));
    }
    Ok(())
}

/// The step count and the record and snapshot cadences, in steps.
struct Cadence {
    steps: u64,
    record_every: u64,
    snapshot_every: u64,
}

impl Cadence {
    fn of(scene: &Scene, dt: f64, grid: Option<PhaseGrid>) -> Cadence {
        let t_end = scene.run.t_end;
        let steps = steps_to(t_end, dt).max(1.0) as u64;
        if let Some(g) = grid {
            return Cadence {
                steps,
                record_every: g.record_every.clamp(1, steps),
                snapshot_every: g.snapshot_every.clamp(1, steps),
            };
        }
        let every = |spec: Option<f64>, default: f64| -> u64 {
            steps_per(spec.unwrap_or(default), dt).clamp(1, steps)
        };
        let record_every = every(scene.output.every.value(), t_end / 500.0);
        let snapshot_every = every(scene.output.snapshot_every.value(), t_end / 10.0);
        Cadence { steps, record_every, snapshot_every }
    }
}
