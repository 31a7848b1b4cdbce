//! The simulation of one scene: [`Simulation`] holds the particles, the [`Plan`], the engine
//! (`engine.rs`: the step, monomorphised for the scene's flow) and the bookkeeping (collision
//! totals, the time series and the collapse diagnostics, `record.rs`), and runs the loop
//! ([`Simulation::step`], [`Simulation::run_steps`], [`Simulation::run`]) with an observer
//! called at every record and snapshot. The initial state is drawn in `initial.rs`; [`memory`]
//! refuses a scene that would not fit before anything is allocated.
//!
//! One time step is free flight over [t_n, t_n + dt] (split at flow switches), then one
//! collision step (Lie splitting, docs/model.md Decisions 7). The engine is generic over the
//! flow, and picks the drag regime, the scheme and the collision model once per step, so the
//! inner loops are monomorphised and a scene without collisions never sorts or draws a random
//! number after the initial state.

pub(crate) mod engine;
mod initial;
pub mod memory;
mod record;

pub use initial::{initial_state, initial_temperature, plan_of};
pub use record::{Diagnostic, DiagnosticKind, Event, SPECIES_QUANTITIES, Series, Totals, species_columns};

use crate::analysis::boxcount::{BoxGrid, Dispersion};
use crate::collide::CollisionStats;
use crate::error::{Error, Result};
use crate::particles::Particles;
use crate::scene::{OnCollapse, Plan, RecordMeasure, Scene};
use engine::Stepper;
use std::ops::ControlFlow;

/// How a call to [`Simulation::run`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunEnd {
    /// The requested number of steps was done.
    Completed,
    /// The observer asked to stop (e.g. Ctrl-C); the state is consistent at a step boundary.
    Stopped,
}

/// A running simulation of one scene.
#[derive(Debug)]
pub struct Simulation {
    scene: Scene,
    plan: Plan,
    particles: Particles,
    stepper: Box<dyn Stepper>,
    step: u64,
    totals: Totals,
    series: Series,
    diagnostics: Vec<Diagnostic>,
    boxes: BoxGrid,
    velocity_scale: f64,
}

impl Clone for Simulation {
    fn clone(&self) -> Self {
        Simulation {
            scene: self.scene.clone(),
            plan: self.plan.clone(),
            particles: self.particles.clone(),
            stepper: self.stepper.clone_box(),
            step: self.step,
            totals: self.totals,
            series: self.series.clone(),
            diagnostics: self.diagnostics.clone(),
            boxes: self.boxes,
            velocity_scale: self.velocity_scale,
        }
    }
}

impl Simulation {
    /// Validates the scene, draws the initial state and derives the plan.
    pub fn new(scene: Scene) -> Result<Simulation> {
        scene.validate()?;
        let particles = initial_state(&scene)?;
        Simulation::with_state(scene, particles, 0)
    }

    /// A simulation of `scene` starting from `particles` at step `step` (resume, set_state).
    /// The plan is derived from the scene and the temperature of `particles` at step 0, or of
    /// the scene's own initial state otherwise.
    pub fn with_state(scene: Scene, mut particles: Particles, step: u64) -> Result<Simulation> {
        scene.validate()?;
        particles.length = scene.domain.length;
        particles.validate()?;
        let tracer = scene.tracers();
        if tracer != particles.vx.is_empty() {
            return Err(Error::State(if tracer {
                "tracers (drag.tau = 0) carry no velocities, but velocities were given".into()
            } else {
                "particles with inertia need velocities".into()
            }));
        }
        if particles.len() != scene.particles.count {
            return Err(Error::State(format!(
                "the state holds {} particles but particles.count = {}",
                particles.len(),
                scene.particles.count
            )));
        }
        if scene.is_mixture() {
            // Slots of species s hold the ids of species s (docs/model.md 3.8); a state that
            // mixes them (not written by sandstir) would fly particles with another's tau.
            let mut start = 0;
            for (k, s) in scene.species.iter().enumerate() {
                let ids = start as u32..(start + s.count) as u32;
                if let Some(slot) = (start..start + s.count).find(|&i| !ids.contains(&particles.id[i])) {
                    return Err(Error::State(format!(
                        "slot {slot} holds particle {} but belongs to species {k} ({}, ids {}..{}): \
                         a mixture's state lists its species in order, each in its own slots",
                        particles.id[slot],
                        s.name,
                        ids.start,
                        ids.end - 1
                    )));
                }
                start += s.count;
            }
        }
        let t0 = if step == 0 { particles.temperature() } else { initial_temperature(&scene)? };
        let plan = Plan::new(&scene, t0)?;
        let tc = scene.collisions.inelastic().and_then(|c| c.tc);
        if tc.is_some() && particles.last_collision.len() != particles.len() {
            particles.last_collision = vec![f64::NEG_INFINITY; particles.len()];
        } else if tc.is_none() {
            particles.last_collision = Vec::new();
        }
        let stepper = engine::build(&scene, &plan)?;
        let boxes = BoxGrid::for_particles(particles.len(), scene.analysis.per_box)?;
        let velocity_scale = plan.timescales.max_speed.max((2.0 * t0).sqrt()).max(f64::MIN_POSITIVE);
        let mut sim = Simulation {
            scene,
            plan,
            particles,
            stepper,
            step,
            totals: Totals::default(),
            series: Series::default(),
            diagnostics: Vec::new(),
            boxes,
            velocity_scale,
        };
        if step == 0 {
            sim.record();
        }
        Ok(sim)
    }

    /// The scene as given (with defaults filled in).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// Derived run parameters (dt, steps, collision constants, time scales).
    pub fn plan(&self) -> &Plan {
        &self.plan
    }
    /// The particle state. Slots are reordered by cell in collision scenes; see `id`.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }
    /// Steps done so far.
    pub fn step_index(&self) -> u64 {
        self.step
    }
    /// Simulated time t = step * dt.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.plan.dt
    }
    /// Collision counters since the start (or the last resume).
    pub fn totals(&self) -> &Totals {
        &self.totals
    }
    /// Restores the counters of the steps before a resume, so that the cumulative counters
    /// (and the recorded series) continue exactly as in a run that never stopped.
    pub fn set_totals(&mut self, totals: Totals) {
        self.totals = totals;
    }
    /// Measured mean time between two collisions of one particle since the start,
    /// N t / (2 collisions); `None` before the first collision.
    pub fn mean_collision_time(&self) -> Option<f64> {
        (self.totals.collisions > 0)
            .then(|| self.particles.len() as f64 * self.time() / (2.0 * self.totals.collisions as f64))
    }
    /// The recorded time series.
    pub fn series(&self) -> &Series {
        &self.series
    }
    /// Collapse and crowding diagnostics raised so far.
    pub fn diagnostics(&self) -> &[Diagnostic] {
        &self.diagnostics
    }
    /// The box-counting grid (docs/model.md Decisions 8).
    pub fn box_grid(&self) -> &BoxGrid {
        &self.boxes
    }
    /// E = <|v|^2>, the paper's energy (for tracers, the fluid's at the particles).
    pub fn energy(&self) -> f64 {
        if self.particles.has_velocity() {
            self.particles.mean_square_speed()
        } else {
            let t = self.time();
            let n = self.particles.len().max(1) as f64;
            (0..self.particles.len())
                .map(|i| {
                    let u = self.stepper.fluid_velocity(self.particles.x[i], self.particles.y[i], t, t);
                    u[0] * u[0] + u[1] * u[1]
                })
                .sum::<f64>()
                / n
        }
    }
    /// The slip temperature <|v - u(x, t)|^2>/2 (docs/model.md 6.1): how far the grains are from
    /// following the fluid, with the fluid velocity of the step that ended at the current time
    /// (at a switch of the sine flow, the phase that just ended, or with added mass, whose
    /// velocities are kicked at the switch, the phase that starts; at t = 0, the first step's).
    /// 0 for tracers, which move with the fluid.
    pub fn slip_temperature(&self) -> f64 {
        let p = &self.particles;
        if p.vx.is_empty() {
            return 0.0;
        }
        let t = self.time();
        let half = 0.5 * self.plan.dt;
        // After a kick at a switch the velocities belong to the phase that starts there.
        // One summation over the slots in order, each species' range with its own phase.
        let s: f64 = self
            .stepper
            .kicks(p.len())
            .into_iter()
            .flat_map(|(slots, kicks)| {
                let phase_time = if self.step > 0 && !kicks { t - half } else { t + half };
                slots.map(move |i| {
                    let u = self.stepper.fluid_velocity(p.x[i], p.y[i], t, phase_time);
                    (p.vx[i] - u[0]).powi(2) + (p.vy[i] - u[1]).powi(2)
                })
            })
            .sum();
        0.5 * s / p.len() as f64
    }
    /// The index of dispersion of the current positions (docs/model.md 7).
    pub fn dispersion(&self) -> Result<Dispersion> {
        self.boxes.dispersion(&self.particles.x, &self.particles.y, self.particles.length)
    }
    /// Total momentum sum m v (m = 1 for a scene of one kind), summed species by species in
    /// slot order; `None` for tracers.
    pub fn momentum(&self) -> Option<[f64; 2]> {
        let p = &self.particles;
        if p.vx.is_empty() {
            return None;
        }
        if !self.scene.is_mixture() {
            return Some(p.momentum());
        }
        let mut sum = [0.0; 2];
        for (_, r, m) in self.species_slots() {
            sum[0] += m * p.vx[r.clone()].iter().sum::<f64>();
            sum[1] += m * p.vy[r].iter().sum::<f64>();
        }
        Some(sum)
    }
    /// Memory held by the engine (state and work buffers), in bytes.
    pub fn bytes(&self) -> usize {
        self.particles.bytes() + self.stepper.bytes()
    }

    /// Replaces positions (and velocities, for particles with inertia) at the current time.
    pub fn set_state(&mut self, x: Vec<f64>, y: Vec<f64>, vx: Vec<f64>, vy: Vec<f64>) -> Result<()> {
        let n = x.len();
        let mut p = Particles {
            length: self.particles.length,
            x,
            y,
            vx,
            vy,
            id: (0..n as u32).collect(),
            last_collision: if self.particles.last_collision.is_empty() {
                Vec::new()
            } else {
                vec![f64::NEG_INFINITY; n]
            },
        };
        if n != self.particles.len() {
            return Err(Error::State(format!("expected {} particles, got {n}", self.particles.len())));
        }
        p.validate()?;
        if self.particles.vx.is_empty() != p.vx.is_empty() {
            return Err(Error::State(if p.vx.is_empty() {
                "particles with inertia need velocities".into()
            } else {
                "tracers (drag.tau = 0) carry no velocities".into()
            }));
        }
        std::mem::swap(&mut self.particles, &mut p);
        Ok(())
    }

    /// One time step. Returns the collision counters of the step.
    pub fn step(&mut self) -> Result<CollisionStats> {
        let dt = self.plan.dt;
        let t0 = self.time();
        let stats = self.stepper.step(&mut self.particles, t0, dt, self.step, self.scene.run.seed);
        self.step += 1;
        self.totals.add(&stats);
        self.check_collapse(&stats)?;
        Ok(stats)
    }

    /// Runs `steps` more steps, recording the time series every `plan.record_every` steps and
    /// calling `observer` after each record and snapshot time. Stops early when the observer
    /// returns `Break`.
    pub fn run_steps(
        &mut self,
        steps: u64,
        observer: &mut dyn FnMut(&Simulation, Event) -> ControlFlow<()>,
    ) -> Result<RunEnd> {
        let end = self.step.saturating_add(steps);
        while self.step < end {
            self.step()?;
            let rec = self.step.is_multiple_of(self.plan.record_every) || self.step == end;
            if rec {
                self.record();
                if !self.series.energy.last().is_some_and(|e| e.is_finite()) {
                    return Err(Error::State(format!(
                        "the energy became non-finite at t = {}; this is a bug, please report the scene",
                        self.time()
                    )));
                }
                if observer(self, Event::Record).is_break() {
                    return Ok(RunEnd::Stopped);
                }
            }
            if self.step.is_multiple_of(self.plan.snapshot_every)
                && observer(self, Event::Snapshot).is_break()
            {
                return Ok(RunEnd::Stopped);
            }
        }
        Ok(RunEnd::Completed)
    }

    /// Runs to the scene's `t_end` (plan.steps steps in all).
    pub fn run(&mut self, observer: &mut dyn FnMut(&Simulation, Event) -> ControlFlow<()>) -> Result<RunEnd> {
        let left = self.plan.steps.saturating_sub(self.step);
        self.run_steps(left, observer)
    }

    fn record(&mut self) {
        let d = self.dispersion().map(|d| d.d).unwrap_or(f64::NAN);
        let e = self.energy();
        let t = self.time();
        let temp = self.particles.temperature();
        self.series.push(t, e, temp, d, &self.totals);
        let asked = &self.scene.analysis.record;
        if !asked.is_empty() {
            let values = crate::analysis::clustering::record_values(&self.particles, asked);
            self.series.push_clustering(&values);
        }
        if self.scene.is_mixture() {
            let values = self.species_values();
            self.series.push_species(&values);
        }
    }

    /// The slots of each species of a mixture (contiguous, docs/model.md 3.8), with its name
    /// and mass; one range of every slot for a scene of one kind (name "", mass 1).
    pub fn species_slots(&self) -> Vec<(&str, std::ops::Range<usize>, f64)> {
        if !self.scene.is_mixture() {
            return vec![("", 0..self.particles.len(), 1.0)];
        }
        let mut start = 0;
        self.scene
            .species
            .iter()
            .map(|s| {
                let r = start..start + s.count;
                start = r.end;
                (s.name.as_str(), r, s.mass)
            })
            .collect()
    }

    /// One record of the per-species columns ([`Series::species`]).
    fn species_values(&self) -> Vec<(String, f64)> {
        let p = &self.particles;
        let mut out = Vec::new();
        for (name, r, mass) in self.species_slots() {
            let (vx, vy) = (&p.vx[r.clone()], &p.vy[r.clone()]);
            let n = vx.len() as f64;
            let e = vx.iter().zip(vy).map(|(a, b)| a * a + b * b).sum::<f64>() / n;
            let (mx, my) = (vx.iter().sum::<f64>() / n, vy.iter().sum::<f64>() / n);
            let spread = vx.iter().zip(vy).map(|(a, b)| (a - mx).powi(2) + (b - my).powi(2)).sum::<f64>();
            let t = 0.5 * mass * spread / n;
            let d = BoxGrid::for_particles(r.len(), self.scene.analysis.per_box.min(r.len() as f64))
                .and_then(|g| g.dispersion(&p.x[r.clone()], &p.y[r.clone()], p.length))
                .map_or(f64::NAN, |d| d.d);
            for (q, v) in SPECIES_QUANTITIES.iter().zip([e, t, d]) {
                out.push((format!("{q}.{name}"), v));
            }
            // The clustering columns the scene records, per species, in the order of
            // `species_columns` (RecordMeasure::ALL).
            let asked: Vec<RecordMeasure> =
                RecordMeasure::ALL.into_iter().filter(|m| self.scene.analysis.record.contains(m)).collect();
            if !asked.is_empty() {
                let values = crate::analysis::clustering::measure_values(
                    &p.x[r.clone()],
                    &p.y[r.clone()],
                    p.length,
                    &asked,
                );
                for (q, v) in values {
                    out.push((format!("{q}.{name}"), v));
                }
            }
        }
        out
    }

    fn check_collapse(&mut self, s: &CollisionStats) -> Result<()> {
        if s.initiations == 0 && s.candidates == 0 {
            return Ok(());
        }
        let n = self.particles.len();
        let mut fired = Vec::new();
        let resolved = self.stepper.resolves_neighbourhoods();
        if resolved && n >= 20 && s.max_crowd as f64 >= 0.5 * n as f64 {
            fired.push((
                DiagnosticKind::Crowding,
                format!(
                    "{} of {n} particles share one collision neighbourhood; collisions stay O(1) per \
                     initiation, but the state is a single dense cluster",
                    s.max_crowd
                ),
            ));
        }
        // Only steps in which some initiator found neighbours say anything about their speeds.
        if s.collisions + s.still > 0 && s.max_g < 1e-12 * self.velocity_scale {
            fired.push((
                DiagnosticKind::VelocityCollapse,
                format!(
                    "the largest relative speed of colliding pairs fell to {:.3e}, below 1e-12 of the \
                     velocity scale {:.3e}; collisions are being skipped ({} so far)",
                    s.max_g, self.velocity_scale, self.totals.still
                ),
            ));
        }
        let stop = self.scene.collisions.inelastic().is_some_and(|c| c.on_collapse == OnCollapse::Stop);
        let t = self.time();
        for (kind, detail) in fired {
            if !self.diagnostics.iter().any(|d| d.kind == kind) {
                self.diagnostics.push(Diagnostic { t, step: self.step, kind, detail: detail.clone() });
            }
            if stop {
                return Err(Error::Collapse {
                    t,
                    detail: format!(
                        "{detail}. Set collisions.on_collapse = \"continue\" to go on, or use the TC \
                         model (collisions.tc) or a larger restitution"
                    ),
                });
            }
        }
        Ok(())
    }
}
