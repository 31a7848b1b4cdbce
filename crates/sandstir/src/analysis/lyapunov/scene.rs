//! The Lyapunov exponent of a scene's free flight: flow period, default dt, renormalisation
//! interval and work bounds chosen here once, for `sandstir lyapunov` and `sandstir.lyapunov`.
//! Collisions play no part (the caller passes the scene without them, or they are ignored).

use super::{LyapunovConfig, inertial_spectrum, tracer_exponent};
use crate::error::{Error, Result};
use crate::flow::Flow;
use crate::flow::MaxeyRiley;
use crate::scene::{FlowSpec, Plan, Scene};
use crate::sim::engine::{AnyFlow, make_flow, with_flow};

/// Largest number of steps of one measurement (about an hour for 50 particles).
pub const MAX_STEPS: f64 = 1e9;
/// Largest number of flow periods measured or discarded.
pub const MAX_PERIODS: usize = 1_000_000;
/// Largest number of initial conditions.
pub const MAX_PARTICLES: usize = 1 << 24;

/// What to measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Request {
    /// Initial conditions (at least 2: the standard error needs two).
    pub particles: usize,
    /// Flow periods measured.
    pub periods: usize,
    /// Flow periods discarded first.
    pub discard: usize,
    /// Seed of the initial conditions; `None`: the scene's run.seed.
    pub seed: Option<u64>,
    /// Time step; `None`: T/2 for tracers in the sine flow (exact there, docs/model.md 1.3),
    /// the scene's automatic dt otherwise.
    pub dt: Option<f64>,
}

impl Default for Request {
    fn default() -> Self {
        Request { particles: 50, periods: 50, discard: 10, seed: None, dt: None }
    }
}

/// The largest exponent of a scene's free flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exponent {
    /// Largest exponent lambda, in inverse time units.
    pub exponent: f64,
    /// Its standard error over the initial conditions.
    pub stderr: f64,
    /// Flow period T (multiply lambda by it for the dimensionless lambda T).
    pub period: f64,
    /// Time step used.
    pub dt: f64,
}

/// Measures the largest Lyapunov exponent of `scene`'s free flight: the tracer map's for tracers
/// (drag.tau = 0), the largest of the 4-D inertial spectrum otherwise. `scene.collisions` is
/// ignored; `scene.run.t_end` is set to the measured span when the automatic dt is used.
pub fn scene_exponent(scene: &Scene, req: &Request) -> Result<Exponent> {
    if scene.is_mixture() {
        return Err(Error::param(
            "species",
            scene.species.len(),
            "lyapunov measures one kind of particle: give the species' tau and beta in [drag] \
             (the exponent does not depend on collisions or on the other species)",
        ));
    }
    let period = match &scene.flow {
        FlowSpec::Sine { period, .. } => *period,
        FlowSpec::Cellular { omega, .. } if *omega > 0.0 => 2.0 * std::f64::consts::PI / omega,
        FlowSpec::Gridded { period: Some(p), .. } => *p,
        _ => {
            return Err(Error::param(
                "flow",
                "steady",
                "lyapunov counts time in flow periods, so it needs the sine flow, a cellular \
                 flow with omega > 0 or a gridded flow with flow.period",
            ));
        }
    };
    // One result is kept per particle: bound the count so that a typo cannot ask for an
    // allocation beyond memory.
    if req.particles > MAX_PARTICLES {
        return Err(Error::param(
            "particles",
            req.particles,
            format!("at most {MAX_PARTICLES} initial conditions"),
        ));
    }
    if req.periods == 0 {
        return Err(Error::param("periods", 0, "must be at least 1"));
    }
    // The driver cannot be interrupted: bound the work (10^6 periods is far beyond convergence).
    for (name, v) in [("periods", req.periods), ("discard", req.discard)] {
        if v > MAX_PERIODS {
            return Err(Error::param(name, v, format!("at most {MAX_PERIODS} flow periods")));
        }
    }
    let tracer = scene.drag.tau == 0.0;
    let sine = matches!(scene.flow, FlowSpec::Sine { .. });
    let dt = match req.dt {
        Some(d) if d.is_finite() && d > 0.0 => d,
        Some(d) => return Err(Error::param("dt", d, "must be a finite number > 0")),
        None if tracer && sine => 0.5 * period,
        None => {
            let mut s = scene.clone();
            s.collisions = Default::default();
            s.run.t_end = period * req.periods as f64;
            Plan::new(&s, 0.0)?.dt
        }
    };
    let per_period = ((period / dt).round() as usize).max(1);
    // A step longer than the sine flow's half period is split at every switch it contains
    // (docs/model.md 1.3), so a huge dt costs as much as a tiny one: count the pieces too.
    let (periods, discard) = (req.periods, req.discard);
    let steps = (periods + discard) as f64 * (period / dt).round().max(1.0);
    let pieces = if sine { steps * ((dt / (0.5 * period)).floor() + 1.0) } else { steps };
    if steps > MAX_STEPS {
        return Err(Error::param(
            "dt",
            dt,
            format!(
                "{periods} + {discard} periods of T = {period} would take {steps:e} steps, more than {MAX_STEPS:e}"
            ),
        ));
    }
    if pieces > MAX_STEPS {
        return Err(Error::param(
            "dt",
            dt,
            format!(
                "each step is split at the flow's switches every T/2 = {}, so {periods} + {discard} \
                 periods would take {pieces:e} sub-steps, more than {MAX_STEPS:e}; use dt <= T/2 (T/2 \
                 is exact for tracers in the sine flow)",
                0.5 * period
            ),
        ));
    }
    // Renormalise once a period for tracers; inertial particles have a strongly contracting
    // direction (rate 1/tau), so every min(T, tau) there.
    let spr = if tracer {
        per_period
    } else {
        (((scene.drag.tau.min(period)) / dt).round() as usize).clamp(1, per_period)
    };
    let total = periods.saturating_mul(per_period);
    let cfg = LyapunovConfig {
        particles: req.particles,
        renormalisations: total.div_ceil(spr),
        discard: discard.saturating_mul(per_period).div_ceil(spr),
        steps_per_renormalisation: spr,
        dt,
        // "auto" is ETD2 here: the inertial spectrum needs a scheme with a tangent map, and
        // this driver sets its own dt (docs/model.md 2).
        scheme: scene.drag.scheme.given().unwrap_or(crate::flight::Scheme::Etd2),
        seed: req.seed.unwrap_or(scene.run.seed),
    };
    let (exponent, stderr) = with_flow!(scene, |f| measure(&f, scene, &cfg))?;
    Ok(Exponent { exponent, stderr, period, dt })
}

/// (exponent, stderr): the largest exponent, for tracers or for inertial particles.
fn measure<F: Flow>(flow: &F, scene: &Scene, cfg: &LyapunovConfig) -> Result<(f64, f64)> {
    let tau = scene.drag.tau;
    if tau == 0.0 {
        let e = tracer_exponent(flow, scene.domain.length, cfg)?;
        Ok((e.exponent, e.stderr))
    } else {
        let s = inertial_spectrum(flow, scene.domain.length, tau, cfg)?;
        Ok((s.exponents[0], s.stderr[0]))
    }
}
