//! Work-precision data of the free-flight schemes (performance issue, "speed against error").
//!
//! For each flow (the paper's sine flow, the cellular flow), response time tau and scheme
//! (Euler, RK4, EXP1, ETD2, ETD4), a ladder of time steps: the RMS position error of 1000 particles
//! against a tight reference, and the cost per particle-step of the same scheme on 1e5
//! particles on one thread. Output: one CSV row per (flow, tau, scheme, dt).
//!
//! `cargo run --release -p sandstir --example work_precision -- work_precision.csv`
//! (`benches/work_precision.py` runs this and draws the picture).
//!
//! - Sine flow: alpha = 10, T = 10 (the paper's figures), paper amplitude; the interval
//!   [4, 6] contains the switch at t = 5, which every dt of the ladder hits exactly.
//! - Cellular flow: U = 1, n = 2, b = 0.1, omega = 1 over [0, 2].
//! - Initial velocities are the fluid's; the reference is RK4 at dt = span/2^16 (its error there,
//!   estimated from RK4 at twice that step, is printed as the reference floor).

use sandstir::flight::{self, Drag, Scheme};
use sandstir::flow::{Amplitude, Cellular, Field, Flow, Sine};
use sandstir::particles::{Particles, min_image};
use sandstir::rng::{Purpose, stream};
use std::io::Write;
use std::time::Instant;

const SCHEMES: [(Scheme, &str); 5] = [
    (Scheme::Euler, "euler"),
    (Scheme::Rk4, "rk4"),
    (Scheme::Exp1, "exp1"),
    (Scheme::Etd2, "etd2"),
    (Scheme::Etd4, "etd4"),
];
const TAUS: [f64; 5] = [0.0, 0.01, 0.1, 1.0, 10.0];
const ACCURACY_PARTICLES: usize = 1000;
const COST_PARTICLES: usize = 100_000;

fn initial<F: Flow>(flow: &F, t0: f64, n: usize, tau: f64, seed: u64) -> Particles {
    let mut r = stream(seed, Purpose::Analysis, 0, 0);
    let mut p = Particles { length: 1.0, ..Default::default() };
    let field = flow.field(t0, t0 + 1e-9);
    for i in 0..n {
        let (x, y) = (r.uniform(), r.uniform());
        p.x.push(x);
        p.y.push(y);
        if tau > 0.0 {
            let u = field.velocity(x, y);
            p.vx.push(u[0]);
            p.vy.push(u[1]);
        }
        p.id.push(i as u32);
    }
    p
}

fn integrate<F: Flow>(flow: &F, p: &mut Particles, t0: f64, t1: f64, dt: f64, tau: f64, scheme: Scheme) {
    let steps = ((t1 - t0) / dt).round() as u64;
    for k in 0..steps {
        let t = t0 + k as f64 * dt;
        flight::advance(p, flow, t, dt, Drag::from_tau(tau), scheme, true);
    }
}

fn rms_error(a: &Particles, b: &Particles) -> f64 {
    let s: f64 = (0..a.len())
        .map(|i| {
            let dx = min_image(a.x[i] - b.x[i], 1.0, 1.0);
            let dy = min_image(a.y[i] - b.y[i], 1.0, 1.0);
            dx * dx + dy * dy
        })
        .sum();
    (s / a.len() as f64).sqrt()
}

/// Nanoseconds per particle-step of `scheme` (best of three runs of 20 steps).
fn cost<F: Flow>(flow: &F, t0: f64, dt: f64, tau: f64, scheme: Scheme) -> f64 {
    let mut p = initial(flow, t0, COST_PARTICLES, tau, 7);
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let start = Instant::now();
        for k in 0..20 {
            flight::advance(&mut p, flow, t0 + k as f64 * dt, dt, Drag::from_tau(tau), scheme, true);
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e9 / (20.0 * COST_PARTICLES as f64));
    }
    best
}

fn study<F: Flow>(out: &mut impl Write, name: &str, flow: &F, t0: f64, t1: f64) -> std::io::Result<()> {
    let span = t1 - t0;
    for &tau in &TAUS {
        let start = initial(flow, t0, ACCURACY_PARTICLES, tau, 1);
        let dt_ref = span / 65_536.0;
        // RK4 (fourth order) at dt_ref: stable for every tau here (dt/tau < 2.785). Its own
        // error is about 1/15 of its distance to RK4 at 2 dt_ref, printed as the floor.
        let mut reference = start.clone();
        integrate(flow, &mut reference, t0, t1, dt_ref, tau, Scheme::Rk4);
        let mut check = start.clone();
        integrate(flow, &mut check, t0, t1, 2.0 * dt_ref, tau, Scheme::Rk4);
        let floor = rms_error(&reference, &check) / 15.0;
        eprintln!(
            "{name} tau = {tau}: reference error (RK4 at dt = {dt_ref:.2e}, vs 2 dt, / 15) {floor:.2e}"
        );
        for &(scheme, label) in &SCHEMES {
            // Tracers have no velocity state: Euler/EXP1, ETD2, RK4 and ETD4 reduce to their
            // tracer limits (Euler, Heun, RK4, ETD4's five-stage method), all listed under
            // their own names.
            let c = cost(flow, t0, span / 64.0, tau, scheme);
            for k in 1..=12 {
                let dt = span / f64::from(1u32 << k);
                let mut p = start.clone();
                integrate(flow, &mut p, t0, t1, dt, tau, scheme);
                let finite = p.x.iter().chain(&p.y).chain(&p.vx).chain(&p.vy).all(|v| v.is_finite());
                let err = if finite { rms_error(&p, &reference).min(0.5) } else { 0.5 };
                writeln!(
                    out,
                    "{name},{tau},{label},{dt:e},{err:e},{c:.3},{}",
                    if finite { "ok" } else { "diverged" }
                )?;
            }
        }
    }
    Ok(())
}

fn main() -> std::io::Result<()> {
    let path = std::env::args().nth(1).unwrap_or_else(|| "work_precision.csv".into());
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&path)?);
    writeln!(out, "flow,tau,scheme,dt,rms_error,ns_per_particle_step,status")?;
    pool.install(|| -> std::io::Result<()> {
        let sine = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
        study(&mut out, "sine", &sine, 4.0, 6.0)?;
        let cellular = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 1.0, length: 1.0 };
        study(&mut out, "cellular", &cellular, 0.0, 2.0)
    })?;
    out.flush()?;
    eprintln!("wrote {path}");
    Ok(())
}
