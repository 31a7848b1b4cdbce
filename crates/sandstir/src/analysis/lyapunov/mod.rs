//! Lyapunov exponents of the free flight, measured with the Jacobian of the numerical one-step
//! map (docs/model.md 2).
//!
//! Each particle carries tangent vectors that are multiplied by the exact Jacobian of the
//! scheme's one-step map (chain rule through the stages; see [`InertialStep::jacobian`]) and
//! renormalised every `steps_per_renormalisation` steps. For tracers one vector suffices: the tracer map is area
//! preserving for a divergence-free flow, so its two exponents are ±lambda. For inertial
//! particles the phase space is (x, y, vx, vy) and four vectors are re-orthonormalised by a QR
//! decomposition (Benettin's method); the logarithms of the diagonal of R accumulate the whole
//! spectrum, whose sum is the volume contraction, -2/tau for the ODE.
//!
//! Steps are split at flow switches exactly as [`flight::advance`](crate::flight::advance)
//! splits them (docs/model.md 1.3), so any dt is allowed and the map is the one the simulator uses.
//!
//! Particle k starts from `rng::stream(seed, Purpose::Lyapunov, 0, k)`: a position uniform in
//! the box, and for inertial particles the fluid velocity there (docs/model.md Decisions 5). With the
//! `parallel` feature particles run on rayon threads; results are collected and averaged in
//! particle order, so the estimates are bit-identical for any thread count.
//!
//! Units: exponents and their standard errors are in inverse units of the flow's time (multiply
//! by the period T for the dimensionless lambda T of docs/model.md 2); `dt` and `time` are in units
//! of time.

pub mod scene;
mod tangent;

pub use tangent::{InertialScheme, InertialStep};

use crate::error::{Error, Result};
use crate::flight::{Coefficients, Piece, Scheme};
use crate::flow::{Field, Flow};
use crate::particles::wrap;
use crate::rng::{self, Purpose};
use nalgebra::{Matrix4, Vector2};

/// How a Lyapunov measurement is run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LyapunovConfig {
    /// Number of independent particles (initial conditions); at least 2 for a standard error.
    pub particles: usize,
    /// Renormalisation intervals that are measured (after the discarded ones); at least 1.
    pub renormalisations: usize,
    /// Renormalisation intervals run first and not measured, so that the tangent vectors align
    /// with the Lyapunov directions (docs/model.md 2 suggests 50–100 periods).
    pub discard: usize,
    /// Time steps per renormalisation interval; at least 1. Strongly contracting directions
    /// (h/tau large) need short intervals so that the tangent vectors stay well conditioned.
    pub steps_per_renormalisation: usize,
    /// Time step dt (units of time); any positive value, split at flow switches.
    pub dt: f64,
    /// Free-flight scheme whose one-step map is analysed.
    pub scheme: Scheme,
    /// Seed of the particles' initial conditions.
    pub seed: u64,
}

impl LyapunovConfig {
    /// Checks every field; the error names the field, its value and the valid range.
    pub fn validate(&self) -> Result<()> {
        if self.particles < 2 {
            return Err(Error::param(
                "lyapunov.particles",
                self.particles,
                "must be at least 2 (the standard error is taken over particles)",
            ));
        }
        if self.renormalisations < 1 {
            return Err(Error::param(
                "lyapunov.renormalisations",
                self.renormalisations,
                "must be at least 1",
            ));
        }
        if self.steps_per_renormalisation < 1 {
            return Err(Error::param(
                "lyapunov.steps_per_renormalisation",
                self.steps_per_renormalisation,
                "must be at least 1",
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::param("lyapunov.dt", self.dt, "must be finite and > 0"));
        }
        let total = self
            .discard
            .checked_add(self.renormalisations)
            .and_then(|r| r.checked_mul(self.steps_per_renormalisation));
        // Step times are computed as n * dt; beyond 2^53 steps n is no longer exact.
        if total.is_none_or(|n| n as u64 > 1 << 53) {
            return Err(Error::param(
                "lyapunov.renormalisations",
                self.renormalisations,
                "(discard + renormalisations) * steps_per_renormalisation must stay below 2^53 steps",
            ));
        }
        Ok(())
    }

    /// Measured time per particle, renormalisations * steps_per_renormalisation * dt.
    pub fn measured_time(&self) -> f64 {
        (self.renormalisations * self.steps_per_renormalisation) as f64 * self.dt
    }
}

/// Largest Lyapunov exponent of tracers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LyapunovEstimate {
    /// Mean over particles of ln(growth of the tangent vector) / time (1 / time).
    pub exponent: f64,
    /// Standard error of that mean over particles (1 / time).
    pub stderr: f64,
    /// Measured time per particle (time).
    pub time: f64,
}

/// Lyapunov spectrum of inertial particles in the 4D phase space (x, y, vx, vy).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpectrumEstimate {
    /// The four exponents in Benettin order (asymptotically decreasing), mean over particles
    /// (1 / time).
    pub exponents: [f64; 4],
    /// Standard error of each exponent over particles (1 / time).
    pub stderr: [f64; 4],
    /// Mean over particles of the sum of the four exponents (1 / time): the phase-space
    /// contraction rate, -2/tau for the ODE (docs/model.md 2).
    pub sum: f64,
    /// Standard error of `sum` over particles (1 / time).
    pub sum_stderr: f64,
    /// Measured time per particle (time).
    pub time: f64,
}

fn check_length(length: f64) -> Result<()> {
    if length.is_finite() && length > 0.0 {
        Ok(())
    } else {
        Err(Error::param("box.length", length, "must be finite and > 0"))
    }
}

/// Largest Lyapunov exponent of tracers (tau = 0) advected by `flow` in the periodic box of
/// side `length`, for the one-step map of `cfg.scheme` (Euler and EXP1 share the forward-Euler
/// tracer map, ETD2's is Heun's).
///
/// For the sine flow with `dt = T/2` every scheme's map is exact (docs/model.md 1.3) and the
/// Jacobian is J1 or J2 of docs/model.md 2, renormalised every `steps_per_renormalisation` half
/// periods.
pub fn tracer_exponent<F: Flow>(flow: &F, length: f64, cfg: &LyapunovConfig) -> Result<LyapunovEstimate> {
    cfg.validate()?;
    check_length(length)?;
    check_substeps(flow, cfg)?;
    let per_particle = per_particle(cfg.particles, |k| tracer_particle(flow, length, cfg, k))?;
    let (exponent, stderr) = mean_stderr(per_particle.iter().copied());
    Ok(LyapunovEstimate { exponent, stderr, time: cfg.measured_time() })
}

/// Lyapunov spectrum of inertial particles with response time `tau` (0 < tau < inf), for the
/// one-step map of `cfg.scheme` (EXP1 or ETD2), with the Jacobians of
/// [`InertialStep::jacobian`].
pub fn inertial_spectrum<F: Flow>(
    flow: &F,
    length: f64,
    tau: f64,
    cfg: &LyapunovConfig,
) -> Result<SpectrumEstimate> {
    inertial_spectrum_with(flow, length, tau, cfg, InertialStep::jacobian)
}

/// [`inertial_spectrum`] with the Jacobian of each sub-step supplied by `jacobian`, for checking
/// another tangent code against the same driver (the validation suite uses it to show that a
/// wrong Jacobian is detected). The map itself is always the flight kernel's.
pub fn inertial_spectrum_with<F, J>(
    flow: &F,
    length: f64,
    tau: f64,
    cfg: &LyapunovConfig,
    jacobian: J,
) -> Result<SpectrumEstimate>
where
    F: Flow,
    J: Fn(&InertialStep<F::Field>) -> Matrix4<f64> + Sync,
{
    cfg.validate()?;
    check_length(length)?;
    check_substeps(flow, cfg)?;
    if !(tau.is_finite() && tau > 0.0) {
        return Err(Error::param(
            "particles.tau",
            tau,
            "the inertial spectrum needs 0 < tau < inf (use tracer_exponent for tau = 0)",
        ));
    }
    let scheme = InertialScheme::try_from(cfg.scheme)?;
    let per_particle =
        per_particle(cfg.particles, |k| inertial_particle(flow, length, tau, scheme, cfg, k, &jacobian))?;
    let mut exponents = [0.0; 4];
    let mut stderr = [0.0; 4];
    for i in 0..4 {
        (exponents[i], stderr[i]) = mean_stderr(per_particle.iter().map(|l| l[i]));
    }
    let (sum, sum_stderr) = mean_stderr(per_particle.iter().map(|l| l.iter().sum::<f64>()));
    Ok(SpectrumEstimate { exponents, stderr, sum, sum_stderr, time: cfg.measured_time() })
}

/// Runs `f` for particles 0..n (on rayon threads with the `parallel` feature) and returns the
/// results in particle order; the first failing particle's error, in particle order, wins.
fn per_particle<T: Send>(n: usize, f: impl Fn(u64) -> Result<T> + Sync) -> Result<Vec<T>> {
    #[cfg(feature = "parallel")]
    let results: Vec<Result<T>> = {
        use rayon::prelude::*;
        (0..n as u64).into_par_iter().map(&f).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let results: Vec<Result<T>> = (0..n as u64).map(&f).collect();
    results.into_iter().collect()
}

/// Mean and standard error of the mean (n >= 2), summed in the iterator's order.
fn mean_stderr(xs: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let (mut n, mut s) = (0usize, 0.0);
    for x in xs.clone() {
        n += 1;
        s += x;
    }
    let mean = s / n as f64;
    let ss: f64 = xs.map(|x| (x - mean) * (x - mean)).sum();
    (mean, (ss / ((n - 1) as f64 * n as f64)).sqrt())
}

/// Refuses a run whose steps, split at the flow's switches, would add up to more than 2^53
/// pieces. A step longer than the interval between switches is cut at every switch in it
/// (docs/model.md 1.3), so a huge dt costs as much as a tiny one, and beyond 2^53 pieces the
/// switch times stop being distinct doubles (the split loop would make no progress).
fn check_substeps<F: Flow>(flow: &F, cfg: &LyapunovConfig) -> Result<()> {
    let first = flow.next_switch(0.0);
    if !first.is_finite() {
        return Ok(());
    }
    let gap = flow.next_switch(first) - first;
    // validate() bounds the steps by 2^53, so this product is finite.
    let steps = ((cfg.discard + cfg.renormalisations) * cfg.steps_per_renormalisation) as f64;
    let pieces = steps * ((cfg.dt / gap).floor() + 2.0);
    if !(gap > 0.0 && pieces <= (1u64 << 53) as f64) {
        return Err(Error::param(
            "lyapunov.dt",
            cfg.dt,
            format!(
                "each step is cut at the flow's switches every {gap}, so the run would take                  {pieces:e} sub-steps, more than 2^53; use dt <= {gap}"
            ),
        ));
    }
    Ok(())
}

/// Calls `sub(t, h)` for the pieces of [t0, t0 + dt] between flow switches and `switch(s)` at
/// every switch, by the rule of `flight::advance` ([`flight::pieces`](crate::flight)).
#[inline]
fn for_each_substep<F: Flow>(
    flow: &F,
    t0: f64,
    dt: f64,
    mut sub: impl FnMut(f64, f64),
    mut switch: impl FnMut(f64),
) {
    crate::flight::pieces(flow, t0, dt, true, |piece| match piece {
        Piece::Fly { t, h, .. } => sub(t, h),
        Piece::Switch(s) => switch(s),
        Piece::Rest => {}
    });
}

/// A uniform position in the box from the particle's stream.
fn initial_position(s: &mut rng::Stream, length: f64) -> [f64; 2] {
    let inv = 1.0 / length;
    [wrap(s.uniform() * length, length, inv), wrap(s.uniform() * length, length, inv)]
}

fn overflow(cfg: &LyapunovConfig, k: u64, interval: usize) -> Error {
    Error::TimeStep {
        dt: cfg.dt,
        limit: format!(
            "the tangent vectors of particle {k} stopped being finite and independent in \
             renormalisation interval {interval}; lower lyapunov.steps_per_renormalisation \
             (now {}) or dt",
            cfg.steps_per_renormalisation
        ),
    }
}

/// Advances one tracer over [t0, t0 + dt] (splitting at switches) and its tangent vector.
#[inline]
fn tracer_full_step<F: Flow>(
    flow: &F,
    scheme: Scheme,
    length: f64,
    t0: f64,
    dt: f64,
    pos: &mut [f64; 2],
    w: &mut Vector2<f64>,
) {
    let inv = 1.0 / length;
    for_each_substep(
        flow,
        t0,
        dt,
        |t, h| {
            let (p, jac) = tangent::tracer_step(flow, scheme, t, h, *pos);
            *pos = [wrap(p[0], length, inv), wrap(p[1], length, inv)];
            *w = jac * *w;
        },
        |_| {},
    );
}

/// Time-averaged ln-growth rate of one tracer's tangent vector.
fn tracer_particle<F: Flow>(flow: &F, length: f64, cfg: &LyapunovConfig, k: u64) -> Result<f64> {
    let mut s = rng::stream(cfg.seed, Purpose::Lyapunov, 0, k);
    let mut pos = initial_position(&mut s, length);
    let angle = std::f64::consts::TAU * s.uniform();
    let mut w = Vector2::new(angle.cos(), angle.sin());
    let mut step = 0u64;
    let mut growth = 0.0;
    for r in 0..cfg.discard + cfg.renormalisations {
        for _ in 0..cfg.steps_per_renormalisation {
            tracer_full_step(flow, cfg.scheme, length, step as f64 * cfg.dt, cfg.dt, &mut pos, &mut w);
            step += 1;
        }
        let norm = w.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(overflow(cfg, k, r));
        }
        if r >= cfg.discard {
            growth += norm.ln();
        }
        w /= norm;
    }
    Ok(growth / cfg.measured_time())
}

/// Advances one inertial particle over [t0, t0 + dt] (splitting at switches) and its tangent
/// vectors `q` (columns).
#[inline]
fn inertial_full_step<F, J>(
    flow: &F,
    scheme: InertialScheme,
    tau: f64,
    length: f64,
    full: &Coefficients,
    t0: f64,
    state: &mut [f64; 4],
    q: &mut Matrix4<f64>,
    jacobian: &J,
) where
    F: Flow,
    J: Fn(&InertialStep<F::Field>) -> Matrix4<f64>,
{
    let inv = 1.0 / length;
    let beta = flow.added_mass();
    // Both closures change the state and the tangent vectors, one at a time.
    let cell = std::cell::RefCell::new((state, q));
    for_each_substep(
        flow,
        t0,
        full.h,
        |t, h| {
            let (state, q) = &mut *cell.borrow_mut();
            let mid = t + 0.5 * h;
            let step = InertialStep {
                scheme,
                start: flow.field(t, mid),
                end: flow.field(t + h, mid),
                coefficients: if h == full.h { *full } else { Coefficients::new(h, tau) },
                state: **state,
            };
            let [x, y, vx, vy] = step.map();
            **q = jacobian(&step) * **q;
            **state = [wrap(x, length, inv), wrap(y, length, inv), vx, vy];
        },
        |s| {
            if beta == 0.0 {
                return;
            }
            let Some((before, after)) = flow.jump(s) else { return };
            let (state, q) = &mut *cell.borrow_mut();
            let (kick, jac) = tangent::kick(&before, &after, beta, **state);
            **state = kick;
            **q = jac * **q;
        },
    );
}

/// Time-averaged ln|R_ii| of one inertial particle (Benettin QR).
fn inertial_particle<F, J>(
    flow: &F,
    length: f64,
    tau: f64,
    scheme: InertialScheme,
    cfg: &LyapunovConfig,
    k: u64,
    jacobian: &J,
) -> Result<[f64; 4]>
where
    F: Flow,
    J: Fn(&InertialStep<F::Field>) -> Matrix4<f64>,
{
    let mut s = rng::stream(cfg.seed, Purpose::Lyapunov, 0, k);
    let [x, y] = initial_position(&mut s, length);
    // Fluid velocity at t = 0, in the phase of the first step's interval.
    let first = cfg.dt.min(flow.next_switch(0.0));
    let u = flow.field(0.0, 0.5 * first).fluid_velocity(x, y);
    let mut state = [x, y, u[0], u[1]];
    let mut q = Matrix4::identity();
    // Coefficients of a whole step, computed once. Each piece uses Coefficients::new(piece)
    // as flight::advance does, and the cached value only when the piece is exactly dt long.
    let full = Coefficients::new(cfg.dt, tau);
    let mut step = 0u64;
    let mut growth = [0.0; 4];
    for r in 0..cfg.discard + cfg.renormalisations {
        for _ in 0..cfg.steps_per_renormalisation {
            inertial_full_step(
                flow,
                scheme,
                tau,
                length,
                &full,
                step as f64 * cfg.dt,
                &mut state,
                &mut q,
                jacobian,
            );
            step += 1;
        }
        let (qn, rn) = q.qr().unpack();
        let diag = [rn[(0, 0)], rn[(1, 1)], rn[(2, 2)], rn[(3, 3)]];
        if diag.iter().any(|d| !(d.is_finite() && *d != 0.0)) {
            return Err(overflow(cfg, k, r));
        }
        if r >= cfg.discard {
            for i in 0..4 {
                growth[i] += diag[i].abs().ln();
            }
        }
        q = qn;
    }
    let time = cfg.measured_time();
    Ok(growth.map(|g| g / time))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::{Drag, advance};
    use crate::flow::{Amplitude, Cellular, Sine};
    use crate::particles::Particles;

    fn cfg(scheme: Scheme, dt: f64) -> LyapunovConfig {
        LyapunovConfig {
            particles: 8,
            renormalisations: 20,
            discard: 2,
            steps_per_renormalisation: 4,
            dt,
            scheme,
            seed: 3,
        }
    }

    fn one(x: f64, y: f64, v: Option<[f64; 2]>) -> Particles {
        Particles {
            length: 1.0,
            x: vec![x],
            y: vec![y],
            vx: v.map_or(vec![], |v| vec![v[0]]),
            vy: v.map_or(vec![], |v| vec![v[1]]),
            id: vec![0],
            last_collision: vec![],
        }
    }

    #[test]
    fn maps_are_bit_identical_to_flight_advance() {
        // dt = 0.07 does not divide T/2 = 0.5, so some steps are split at a switch.
        let flow = Sine { speed: 2.0, period: 1.0, length: 1.0 };
        let dt = 0.07;
        for scheme in [Scheme::Euler, Scheme::Exp1, Scheme::Etd2, Scheme::Rk4, Scheme::Etd4] {
            let mut p = one(0.3, 0.8, None);
            let (mut pos, mut w) = ([0.3, 0.8], Vector2::new(1.0, 0.0));
            for n in 0..40 {
                let t = n as f64 * dt;
                advance(&mut p, &flow, t, dt, Drag::Tracer, scheme, true);
                tracer_full_step(&flow, scheme, 1.0, t, dt, &mut pos, &mut w);
                assert_eq!([p.x[0], p.y[0]], pos, "{scheme:?}, step {n}");
            }
        }
        let tau = 0.1;
        inertial_maps_match(&flow, tau, dt);
        // With added mass the sine flow kicks the velocities at its switches, and the
        // Lyapunov map must kick at the same instants: with dt = 0.07 inside a step, and with
        // dt = 0.05, at a step's end.
        for dt in [0.07, 0.05] {
            inertial_maps_match(&crate::flow::MaxeyRiley::new(flow, tau, 3.0, [0.0, -1.0]), tau, dt);
        }
    }

    fn inertial_maps_match<F: Flow>(flow: &F, tau: f64, dt: f64) {
        for scheme in [Scheme::Exp1, Scheme::Etd2] {
            let mut p = one(0.3, 0.8, Some([0.5, -1.0]));
            let mut state = [0.3, 0.8, 0.5, -1.0];
            let mut q = Matrix4::identity();
            let full = Coefficients::new(dt, tau);
            let is = InertialScheme::try_from(scheme).expect("exponential scheme");
            for n in 0..40 {
                let t = n as f64 * dt;
                advance(&mut p, flow, t, dt, Drag::Stokes(tau), scheme, true);
                inertial_full_step(flow, is, tau, 1.0, &full, t, &mut state, &mut q, &InertialStep::jacobian);
                assert_eq!([p.x[0], p.y[0], p.vx[0], p.vy[0]], state, "{scheme:?}, step {n}");
            }
        }
    }

    #[test]
    fn split_steps_keep_the_sine_determinant() {
        // Sub-steps h1 + h2 = dt contract volumes by e^{-2 h1/tau} e^{-2 h2/tau}: the sum of
        // the spectrum stays -2/tau with dt = 0.07 not dividing T/2. Error budget as in the
        // validation suite (T2.2): rounding of a few 1e-16 per QR over 88 intervals of 0.28,
        // far below 1e-10.
        let flow = Sine::new(1.0, 1.0, 1.0, Amplitude::Displacement);
        for scheme in [Scheme::Exp1, Scheme::Etd2] {
            let est = inertial_spectrum(&flow, 1.0, 0.1, &cfg(scheme, 0.07)).expect("valid");
            assert!((est.sum + 20.0).abs() < 1e-10, "{scheme:?}: sum {}", est.sum);
        }
    }

    #[cfg(feature = "parallel")]
    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let sine = Sine { speed: 2.0, period: 1.0, length: 1.0 };
        let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            pool.install(|| {
                (
                    tracer_exponent(&sine, 1.0, &cfg(Scheme::Etd2, 0.125)).expect("valid"),
                    inertial_spectrum(&cell, 1.0, 0.5, &cfg(Scheme::Etd2, 0.05)).expect("valid"),
                )
            })
        };
        assert_eq!(run(1), run(2));
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn invalid_configurations_are_rejected_with_the_field_named() {
        let flow = Sine { speed: 2.0, period: 1.0, length: 1.0 };
        let good = cfg(Scheme::Exp1, 0.5);
        assert!(good.validate().is_ok());
        let cases: [(LyapunovConfig, &str); 5] = [
            (LyapunovConfig { particles: 1, ..good }, "lyapunov.particles"),
            (LyapunovConfig { renormalisations: 0, ..good }, "lyapunov.renormalisations"),
            (LyapunovConfig { steps_per_renormalisation: 0, ..good }, "lyapunov.steps_per_renormalisation"),
            (LyapunovConfig { dt: f64::NAN, ..good }, "lyapunov.dt"),
            (LyapunovConfig { dt: -0.5, ..good }, "lyapunov.dt"),
        ];
        for (c, field) in cases {
            let msg = tracer_exponent(&flow, 1.0, &c).err().map(|e| e.to_string()).unwrap_or_default();
            assert!(msg.starts_with(field), "{field}: {msg}");
        }
        let msg = |r: Result<SpectrumEstimate>| r.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(msg(inertial_spectrum(&flow, 1.0, 0.0, &good)).starts_with("particles.tau"));
        assert!(msg(inertial_spectrum(&flow, 0.0, 1.0, &good)).starts_with("box.length"));
        let rk4 = LyapunovConfig { scheme: Scheme::Rk4, ..good };
        assert!(msg(inertial_spectrum(&flow, 1.0, 1.0, &rk4)).starts_with("lyapunov.scheme"));
        // dt = 1e300 in a flow switching every 0.5 would be 2e300 sub-steps per step: refused
        // at once, for tracers and inertial particles alike, not run; a steady flow has no
        // switches and takes any dt (one piece per step).
        let huge = LyapunovConfig { dt: 1e300, ..good };
        let e = tracer_exponent(&flow, 1.0, &huge).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.starts_with("lyapunov.dt") && e.contains("use dt <= 0.5"), "{e}");
        assert!(msg(inertial_spectrum(&flow, 1.0, 1.0, &huge)).starts_with("lyapunov.dt"));
        let still = crate::flow::Still;
        assert!(check_substeps(&still, &huge).is_ok());
        assert!(check_substeps(&flow, &good).is_ok());
    }

    #[test]
    fn overflowing_tangents_are_reported_not_averaged() {
        // Explicit Euler tracers in the cellular flow with dt = 5 (h U k = 31) grow by about 30
        // per step; 400 steps between renormalisations overflow f64.
        let flow = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
        let c = LyapunovConfig { steps_per_renormalisation: 400, ..cfg(Scheme::Euler, 5.0) };
        assert!(matches!(tracer_exponent(&flow, 1.0, &c), Err(Error::TimeStep { .. })));
    }
}
