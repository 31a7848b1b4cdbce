//! docs/model.md 4-6: homogeneous cooling (Haff's law with and without drag, the Maxwell model,
//! the fixed-rate scheme's exponential cooling), elastic relaxation to the Maxwellian, and
//! the Langevin-driven steady state.

#[path = "common/mod.rs"]
mod common;

use common::*;
use sandstir::collide::fixed_rate::{FixedRate, FixedRateParams};
use sandstir::collide::ntc::Kernel;
use sandstir::collide::{Normal, Restitution};
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::Still;
use sandstir::rng::{Purpose, stream};
use std::f64::consts::PI;

/// T4.1: free cooling of inelastic hard disks (single cell, N = 20000, nu0 = 1).
/// (a) the slope of T^{-1/2} against t between 15 and 60 collisions per particle is within 1 %
/// of (1 - r^2) n' sigma sqrt(pi) (1 + 3 a2/16)/2 with the DSMC a2 of docs/model.md 4.1 (their
/// run gave 0.9988 and 1.0040 of it); (b) the kurtosis averaged over the same window is 1.937
/// (r = 0.9) or 2.064 (r = 0.6) within 0.015 at N = 2e4 (docs/model.md T4.1).
/// The step is dt = 0.01/nu(T): nu dt = 0.01 throughout, as in the reference runs.
#[test]
fn haff_law_with_sonine_correction() {
    for (r, a2, k_hcs) in [(0.9, -0.0317, 1.937), (0.6, 0.0319, 2.064)] {
        let n = 20_000;
        let mut p = maxwellian(n, 1.0, 41);
        let t0 = p.temperature();
        let sigma = diameter_for(1.0, t0, n);
        let np = n as f64 - 1.0;
        let nu_of = |t: f64| 2.0 * np * sigma * (PI * t).sqrt();
        let mut model = ntc(Kernel::HardDisk { diameter: sigma }, r, Normal::UniformImpact, 1);
        let (mut t, mut coll) = (0.0, 0.0);
        let (mut ts, mut ys, mut ks) = (Vec::new(), Vec::new(), Vec::new());
        let mut step = 0u64;
        while coll < 60.0 {
            let temp = p.temperature();
            let dt = 0.01 / nu_of(temp);
            let s = model.step(&mut p, dt, t, step, 77);
            t += dt;
            step += 1;
            coll += 2.0 * s.collisions as f64 / n as f64;
            if coll > 15.0 && step.is_multiple_of(20) {
                ts.push(t);
                ys.push(p.temperature().powf(-0.5));
                ks.push(kurtosis(&p));
            }
        }
        let (slope, _) = fit_line(&ts, &ys);
        let theory = (1.0 - r * r) * np * sigma * PI.sqrt() * (1.0 + 3.0 * a2 / 16.0) / 2.0;
        assert!((slope / theory - 1.0).abs() < 0.01, "r = {r}: slope/theory = {}", slope / theory);
        let k = ks.iter().sum::<f64>() / ks.len() as f64;
        assert!((k - k_hcs).abs() < 0.015, "r = {r}: HCS kurtosis {k} vs {k_hcs}");
    }
}

/// The drag-then-collide cycle used by T4.2 and T4.3: exact drag toward a fluid at rest
/// (EXP1 is exact for uniform u, docs/model.md 1.1), then a single-cell collision step.
fn drag_and_collide(
    n: usize,
    kernel: Kernel,
    normal: Normal,
    r: f64,
    tau: f64,
    dt: f64,
    checkpoints: &[f64],
) -> Vec<(f64, f64)> {
    let mut p = maxwellian(n, 1.0, 5);
    let t0 = p.temperature();
    let mut model = ntc(kernel, r, normal, 1);
    let mut out = Vec::new();
    let mut step = 0u64;
    for &tc in checkpoints {
        while (step as f64) * dt < tc - 1e-9 {
            let t = step as f64 * dt;
            advance(&mut p, &Still, t, dt, Drag::Stokes(tau), Scheme::Exp1, true);
            model.step(&mut p, dt, t + dt, step, 31);
            step += 1;
        }
        out.push((tc, p.temperature() / t0));
    }
    out
}

/// T4.2: Haff with Stokes drag toward a fluid at rest has the closed form
/// T = T0 e^{-2t/tau} / [1 + (zeta0 tau/2)(1 - e^{-t/tau})]^2, zeta0 = (1-r^2) n' sigma
/// sqrt(pi T0) (a2 ~ 0 here: only 1-2 collisions per particle). N = 1e5, r = 0.6, tau = 2,
/// dt = 0.02: the O(nu dt) splitting bias is about 0.2-0.6 % (docs/model.md 4.3), statistical
/// error 0.2 %: tolerance 1 %.
#[test]
fn haff_with_drag_closed_form() {
    let n = 100_000;
    let (r, tau) = (0.6, 2.0);
    let sigma = diameter_for(1.0, 1.0, n);
    let zeta0 = (1.0 - r * r) * (n as f64 - 1.0) * sigma * PI.sqrt();
    let got = drag_and_collide(
        n,
        Kernel::HardDisk { diameter: sigma },
        Normal::UniformImpact,
        r,
        tau,
        0.02,
        &[2.0, 4.0, 6.0],
    );
    for (t, ratio) in got {
        let theory = (-2.0 * t / tau).exp() / (1.0 + 0.5 * zeta0 * tau * (1.0 - (-t / tau).exp())).powi(2);
        assert!((ratio / theory - 1.0).abs() < 0.01, "t = {t}: T/T_theory = {}", ratio / theory);
    }
}

/// T4.3: Maxwell molecules with drag: d<|v|^2>/dt = -(2/tau + (1-r^2) nu/4) <|v|^2>, linear
/// (drag and Maxwell collisions commute in expectation). The DSMC collision step is explicit:
/// each step multiplies E by 1 - c dt with c = (1-r^2) nu/4 = 0.16, a rate bias of c dt/2;
/// at dt = 0.01 that is 0.05 % of T at t = 6. Collision noise: over six seeds at N = 1e5 the
/// ratio scattered with sd 0.4 %, so the 0.5 % of docs/model.md T4.3 would be 1.2 sd there;
/// N = 6.4e5 brings the sd to 0.16 % and the tolerance to 3 sd.
#[test]
fn maxwell_with_drag_is_exponential() {
    let n = 640_000;
    let (r, tau) = (0.6, 2.0);
    let k = 1.0 / (n as f64 - 1.0);
    let got = drag_and_collide(n, Kernel::Maxwell { k }, Normal::Isotropic, r, tau, 0.01, &[2.0, 4.0, 6.0]);
    for (t, ratio) in got {
        let theory = (-(2.0 / tau + (1.0 - r * r) / 4.0) * t).exp();
        assert!((ratio / theory - 1.0).abs() < 0.005, "t = {t}: T/T_theory = {}", ratio / theory);
    }
}

/// T4.4: the fixed-rate scheme cools exponentially, T0 exp(-kappa (1-r^2) nu_p t), with
/// kappa = 0.4576 (hard-disk normal) and nu_p = 1/tau_c; fitted rate within 3 % (docs/model.md
/// measured 1.016 and 1.005 of it). R covers the box, N = 5000, positions frozen. The fit runs
/// over the first e-fold of T, where the velocity law is still close to the Maxwellian
/// behind kappa. The same fit applied to a Haff-like algebraic decay would drift with the
/// window; the check on the second half of the window guards against that.
#[test]
fn fixed_rate_exponential_cooling() {
    for r in [0.9, 0.6] {
        let n = 5000;
        let tau_c = 1.0;
        let mut p = maxwellian(n, 1.0, 13);
        let params = FixedRateParams {
            tau_c,
            radius: 1.0,
            restitution: Restitution { r, tc: None },
            normal: Normal::UniformImpact,
        };
        let mut model = FixedRate::new(params, 1.0, n);
        let rate = 0.4576 * (1.0 - r * r) / tau_c;
        let dt = 0.02;
        let t0 = p.temperature();
        let (mut ts, mut ys) = (Vec::new(), Vec::new());
        let mut step = 0u64;
        while (step as f64) * dt < 1.0 / rate {
            model.step(&mut p, dt, step as f64 * dt, step, 3);
            step += 1;
            ts.push(step as f64 * dt);
            ys.push((p.temperature() / t0).ln());
        }
        let (slope, _) = fit_line(&ts, &ys);
        assert!((-slope / rate - 1.0).abs() < 0.03, "r = {r}: rate/theory = {}", -slope / rate);
        let half = ts.len() / 2;
        let (late, _) = fit_line(&ts[half..], &ys[half..]);
        assert!((late / slope - 1.0).abs() < 0.1, "r = {r}: decay not exponential ({late} vs {slope})");
    }
}

/// T5.x: elastic relaxation from a ring (K0 = 1). Maxwell model (isotropic normal):
/// K(t) = 2 - (2 - K0) e^{-nu t/4} exactly; within 0.02 at t = 1..12 (3 sd of the estimator,
/// 2/sqrt(N) = 0.0063 at N = 1e5). Hard disks: within 0.025 of the reference curve of
/// docs/model.md 5. Energy conserved to 1e-12 relative, momentum to 1e-12 N max|v|.
#[test]
fn elastic_relaxation_to_the_maxwellian() {
    let n = 100_000;
    let speed = 2f64.sqrt(); // T = |v|^2/2 = 1
    let hard_ref = [1.265, 1.479, 1.639, 1.756, 1.838, 1.892, 1.929, 1.953, 1.967, 1.974, 1.981, 1.989];
    for maxwell in [true, false] {
        let mut p = ring(n, speed, 8);
        let (kernel, normal) = if maxwell {
            (Kernel::Maxwell { k: 1.0 / (n as f64 - 1.0) }, Normal::Isotropic)
        } else {
            (Kernel::HardDisk { diameter: diameter_for(1.0, 1.0, n) }, Normal::UniformImpact)
        };
        let mut model = ntc(kernel, 1.0, normal, 1);
        let e0 = kinetic(&p);
        let m0 = momentum_exact(&p);
        let dt = 0.01;
        for s in 0..1200u64 {
            model.step(&mut p, dt, s as f64 * dt, s, 2);
            if (s + 1) % 100 == 0 {
                let t = (s + 1) as f64 * dt;
                let k = kurtosis(&p);
                let (expected, tol) = if maxwell {
                    (2.0 - (-t / 4.0).exp(), 0.02)
                } else {
                    (hard_ref[(s + 1) as usize / 100 - 1], 0.025)
                };
                assert!((k - expected).abs() < tol, "maxwell = {maxwell}, t = {t}: K = {k} vs {expected}");
            }
        }
        assert!((kinetic(&p) / e0 - 1.0).abs() < 1e-12);
        let vmax = p.vx.iter().chain(&p.vy).fold(0.0f64, |m, v| m.max(v.abs()));
        let m1 = momentum_exact(&p);
        assert!((m1[0] - m0[0]).abs() < 1e-12 * n as f64 * vmax);
        assert!((m1[1] - m0[1]).abs() < 1e-12 * n as f64 * vmax);
        if !maxwell {
            // Continue to t = 30 (2 - K ~ e^{-0.37 t} < 1e-4) and test |v|^2/(2T) ~ Exp(1):
            // the 99 % Kolmogorov-Smirnov bound is 1.63/sqrt(N) = 0.0052.
            for s in 1200..3000u64 {
                model.step(&mut p, dt, s as f64 * dt, s, 2);
            }
            let t = p.temperature();
            let mut e: Vec<f64> = p.vx.iter().zip(&p.vy).map(|(a, b)| (a * a + b * b) / (2.0 * t)).collect();
            e.sort_by(f64::total_cmp);
            let nn = e.len() as f64;
            let d = e
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    let f = 1.0 - (-x).exp();
                    (f - i as f64 / nn).abs().max((f - (i + 1) as f64 / nn).abs())
                })
                .fold(0.0, f64::max);
            assert!(d < 1.63 / nn.sqrt(), "KS distance {d}");
        }
    }
}

/// T6.1: Langevin thermostat (exact OU update per component) plus inelastic hard disks.
/// The stationary theta = T/T_b solves 1 - theta = (1-r^2) nu_b tau theta^{3/2}/4 (a2 = 0);
/// N = 20000, nu_b dt = 0.005, r = 0.6, tau = 10, average over 60 < t < 240: within 0.6 %
/// (docs/model.md measured 0.9971 of the a2 = 0 root at nu dt = 0.005).
#[test]
fn langevin_steady_state() {
    let n = 20_000;
    let (r, tau, tb): (f64, f64, f64) = (0.6, 10.0, 1.0);
    let mut p = maxwellian(n, tb, 19);
    let sigma = diameter_for(1.0, tb, n);
    let mut model = ntc(Kernel::HardDisk { diameter: sigma }, r, Normal::UniformImpact, 1);
    let dt: f64 = 0.005;
    let e = (-dt / tau).exp();
    let kick = (tb * (1.0 - e * e)).sqrt();
    let (mut sum, mut count) = (0.0, 0.0);
    for s in 0..(240.0 / dt) as u64 {
        let mut rng = stream(99, Purpose::Analysis, s, 0);
        for v in p.vx.iter_mut().chain(p.vy.iter_mut()) {
            *v = *v * e + kick * rng.normal();
        }
        model.step(&mut p, dt, s as f64 * dt, s, 4);
        if (s + 1) as f64 * dt > 60.0 && (s + 1) % 20 == 0 {
            sum += p.temperature() / tb;
            count += 1.0;
        }
    }
    // Root of 1 - theta - c theta^{3/2} = 0 with c = (1-r^2) nu_b tau/4, by bisection.
    let c = (1.0 - r * r) * tau / 4.0;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if 1.0 - mid - c * mid.powf(1.5) > 0.0 { lo = mid } else { hi = mid }
    }
    let ratio = sum / count / lo;
    assert!((ratio - 1.0).abs() < 0.006, "T/T_theory = {ratio}");
}

/// A moving gas of N = 2e4 inelastic particles (r = 0.8) cooling freely in a fluid at rest,
/// as a user writes it: automatic dt and automatic NTC cells unless `cells` says otherwise.
const FREE_COOLING: &str = r#"
[particles]
count = 20000
init = "maxwell"
temperature = 1.0
[flow]
kind = "still"
[drag]
tau = inf
[collisions]
restitution = 0.8
[run]
t_end = 0.6
"#;

/// Runs FREE_COOLING with `model` and its keys; returns (t, T) and the plan's diameter, cells
/// and repeat index.
fn free_cooling(extra: &[(&str, &str)], seed: u64) -> (Vec<f64>, Vec<f64>, sandstir::scene::Plan) {
    let seed = seed.to_string();
    let mut keys = vec![("run.seed", seed.as_str())];
    keys.extend_from_slice(extra);
    let mut sim = sandstir::sim::Simulation::new(scene(FREE_COOLING, &keys).expect("scene")).expect("sim");
    sim.run(&mut |_, _| std::ops::ControlFlow::Continue(())).expect("run");
    let s = sim.series();
    (s.t.clone(), s.temperature.clone(), sim.plan().clone())
}

/// Least-squares slope of f(T) against t over t0 < t.
fn slope_after(t: &[f64], temp: &[f64], t0: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (x, y): (Vec<f64>, Vec<f64>) =
        t.iter().zip(temp).filter(|(t, _)| **t > t0).map(|(t, v)| (*t, f(*v))).unzip();
    fit_line(&x, &y).0
}

/// Issue 17, docs/model.md 3.5 "Automatic cells": Haff's law holds with `cells = "auto"` in a
/// moving gas at N = 2e4 (tau_c = 0.01 at T0, so about 20 collisions per particle by t = 0.6).
/// The slope of T^-1/2 over 0.15 < t < 0.6, divided by (1 - r^2) n' sigma sqrt(pi)(1 + 3 a2/16)/2
/// with the first Sonine a2 = -0.0219 of r = 0.8 (docs/model.md 4.1), averaged over 4 seeds, is
/// within the 1 % of T4.1. Measured with `examples/haff_cells.rs` (dt = 1e-4): one seed scatters
/// by sd 0.3-0.55 %, so 4 seeds have se <= 0.28 %; the auto grid (2 x 2 cells, repeat index
/// 0.008) gave 0.9994 +- 0.0014 and a single cell 0.9963-0.9988, so the 1 % bound sits more than
/// 3 se from what an unbiased scheme gives (this test, at the automatic dt: 1.0006, seed sd
/// 0.27 %). The control: the grid of the old rule (a side of a third of the mean free path,
/// 239 x 239 cells, repeat index 0.95) measured 0.9005 +- 0.001 (here 0.906) and must fail the
/// same bound.
#[test]
fn haff_law_with_automatic_cells() {
    let hard = [("collisions.model", "hard-disk"), ("collisions.tau_c", "0.01")];
    let ratio = |cells: Option<&str>, seed: u64| {
        let mut keys = hard.to_vec();
        keys.extend(cells.map(|c| ("collisions.cells", c)));
        let (t, temp, plan) = free_cooling(&keys, seed);
        let (r, a2, np) = (0.8, -0.0219, 20_000.0 - 1.0);
        let theory =
            (1.0 - r * r) * np * plan.diameter().unwrap() * PI.sqrt() * (1.0 + 3.0 * a2 / 16.0) / 2.0;
        (slope_after(&t, &temp, 0.15, |v| v.powf(-0.5)) / theory, plan)
    };
    let runs: Vec<(f64, _)> = (1..=4).map(|s| ratio(None, s)).collect();
    let plan = &runs[0].1;
    assert!(plan.repeat_index().unwrap() <= sandstir::scene::REPEAT_INDEX_MAX, "{:?}", plan.repeat_index());
    let mean = runs.iter().map(|r| r.0).sum::<f64>() / 4.0;
    assert!((mean - 1.0).abs() < 0.01, "auto cells ({:?} per side): slope/theory = {mean}", plan.cells());
    let (old, old_plan) = ratio(Some("239"), 1);
    assert!(old_plan.repeat_index().unwrap() > 0.9);
    assert!((old - 1.0).abs() > 0.01, "the control must fail: 239 cells gave {old}");
}

/// The Maxwell model's free cooling with automatic cells: E = <|v|^2> decays as
/// exp(-(1 - r^2) nu t/4) with the isotropic normal (docs/model.md T4.3 without drag; nu =
/// 1/tau_c = 100 exactly, a rate of 9 per unit time), so the slope of ln T over 0.05 < t < 0.3
/// (T falls by e^-2.3 there) is within 1 % of it, averaged over 4 seeds. The rate is set by the
/// velocity law through nothing but <|v|^2>, so the only error besides the O(nu dt) explicit-step
/// bias (nu dt = 0.02 with 1 - r^2 = 0.36: the step's expected factor 1 - 0.0018 against
/// exp(-0.0018), 2e-6 of the rate) is the statistical one: one seed scattered by sd 0.35 % here
/// (0.9990, 0.9948, 1.0015, 1.0031 of the theory), so 4 seeds have se 0.18 % and the 1 % bound is
/// more than 5 se away. The old grid (239 cells per side, repeat index 0.95) gave 0.9345 and must
/// fail the same bound: pairs that stay in their cell meet again, whatever their relative speed.
#[test]
fn maxwell_cooling_with_automatic_cells() {
    let keys = [
        ("collisions.model", "maxwell"),
        ("collisions.tau_c", "0.01"),
        ("collisions.normal", "isotropic"),
        ("run.t_end", "0.3"),
    ];
    let ratio = |cells: Option<&str>, seed: u64| {
        let mut k = keys.to_vec();
        k.extend(cells.map(|c| ("collisions.cells", c)));
        let (t, temp, plan) = free_cooling(&k, seed);
        let theory = -(1.0 - 0.8 * 0.8) * 100.0 / 4.0;
        (slope_after(&t, &temp, 0.05, f64::ln) / theory, plan)
    };
    let runs: Vec<(f64, _)> = (1..=4).map(|s| ratio(None, s)).collect();
    let mean = runs.iter().map(|r| r.0).sum::<f64>() / 4.0;
    assert!((mean - 1.0).abs() < 0.01, "auto cells ({:?} per side): rate/theory = {mean}", runs[0].1.cells());
    let (old, _) = ratio(Some("239"), 1);
    assert!((old - 1.0).abs() > 0.01, "the control must fail: 239 cells gave {old}");
}
