//! Helpers shared by the physics test files (each file includes this module).
#![allow(dead_code)]

use sandstir::collide::ntc::{Kernel, Ntc, NtcParams};
use sandstir::collide::{Normal, Restitution};
use sandstir::particles::Particles;
use sandstir::rng::{Purpose, stream};
use sandstir::scene::{Scene, apply_override, parse_toml};
use sandstir::sim::Simulation;
use std::ops::ControlFlow;

/// N particles, uniform in the unit box, Gaussian velocities of temperature `t` per component
/// with the sample mean removed (so momentum is zero to rounding).
pub fn maxwellian(n: usize, t: f64, seed: u64) -> Particles {
    let mut r = stream(seed, Purpose::Analysis, 1, 0);
    let mut p = Particles { length: 1.0, ..Default::default() };
    let sd = t.sqrt();
    for i in 0..n {
        p.x.push(r.uniform());
        p.y.push(r.uniform());
        p.vx.push(sd * r.normal());
        p.vy.push(sd * r.normal());
        p.id.push(i as u32);
    }
    remove_mean(&mut p);
    p
}

/// All speeds equal to `speed`, directions uniform (a "ring": kurtosis K0 = 1).
pub fn ring(n: usize, speed: f64, seed: u64) -> Particles {
    let mut r = stream(seed, Purpose::Analysis, 2, 0);
    let mut p = Particles { length: 1.0, ..Default::default() };
    for i in 0..n {
        let phi = std::f64::consts::TAU * r.uniform();
        p.x.push(r.uniform());
        p.y.push(r.uniform());
        p.vx.push(speed * phi.cos());
        p.vy.push(speed * phi.sin());
        p.id.push(i as u32);
    }
    p
}

pub fn remove_mean(p: &mut Particles) {
    let n = p.len() as f64;
    let [mx, my] = p.momentum();
    for v in &mut p.vx {
        *v -= mx / n;
    }
    for v in &mut p.vy {
        *v -= my / n;
    }
}

/// <|v|^4> / <|v|^2>^2 about the mean velocity (2 for a 2D Maxwellian).
pub fn kurtosis(p: &Particles) -> f64 {
    let n = p.len() as f64;
    let [mx, my] = p.momentum();
    let (mx, my) = (mx / n, my / n);
    let (mut m2, mut m4) = (0.0, 0.0);
    for (a, b) in p.vx.iter().zip(&p.vy) {
        let s = (a - mx).powi(2) + (b - my).powi(2);
        m2 += s;
        m4 += s * s;
    }
    (m4 / n) / (m2 / n).powi(2)
}

/// Sum of |v|^2 / 2 (m = 1).
pub fn kinetic(p: &Particles) -> f64 {
    0.5 * p.vx.iter().zip(&p.vy).map(|(a, b)| a * a + b * b).sum::<f64>()
}

/// Disk diameter giving collision frequency `nu` at temperature `t` for N particles in the
/// unit box: nu = 2 n' sigma sqrt(pi T) with n' = (N - 1)/A (docs/model.md 3.3).
pub fn diameter_for(nu: f64, t: f64, n: usize) -> f64 {
    nu / (2.0 * (n as f64 - 1.0) * (std::f64::consts::PI * t).sqrt())
}

/// A single-cell NTC model in the unit box.
pub fn ntc(kernel: Kernel, r: f64, normal: Normal, cells: usize) -> Ntc {
    Ntc::new(NtcParams { kernel, restitution: Restitution { r, tc: None }, normal, cells }, 1.0)
}

/// Least-squares slope and intercept of y against x.
pub fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    (sxy / sxx, my - sxy / sxx * mx)
}

/// Total momentum by Neumaier-compensated summation: its rounding error is about 1e-16 of
/// the result plus N * 1e-32 of sum |v|, so it does not depend on the order of the slots.
pub fn momentum_exact(p: &Particles) -> [f64; 2] {
    let sum = |col: &[f64]| {
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for &v in col {
            let t = s + v;
            c += if s.abs() >= v.abs() { (s - t) + v } else { (v - t) + s };
            s = t;
        }
        s + c
    };
    [sum(&p.vx), sum(&p.vy)]
}

/// A scene from TOML text with dotted-key overrides applied (as `--set` does).
pub fn scene(text: &str, overrides: &[(&str, &str)]) -> sandstir::Result<Scene> {
    let mut t = parse_toml(text)?;
    for (k, v) in overrides {
        apply_override(&mut t, k, v)?;
    }
    Scene::from_table(t)
}

/// Least-squares slope of ln(error) against ln(h).
pub fn fitted_order(h: &[f64], err: &[f64]) -> f64 {
    let n = h.len() as f64;
    let lx: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

/// `steps` steps of `scene` on a pool of `threads` threads (for the thread-count bit-identity
/// tests).
pub fn steps_on_threads(scene: &Scene, threads: usize, steps: u64) -> Simulation {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    pool.install(|| {
        let mut sim = Simulation::new(scene.clone()).expect("builds");
        sim.run_steps(steps, &mut |_, _| ControlFlow::Continue(())).expect("runs");
        sim
    })
}
