//! Free-flight validation, docs/model.md 1.5 (T1.1–T1.6) and the tracer limit of 1.5's last
//! paragraph: exactness where the schemes are exact, convergence orders where they are not,
//! stability at h/tau = 100, and the tau -> 0 limit.
//!
//! Positions are wrapped into [0, L) after every step, so trajectories are compared through the
//! minimum image of their difference.

#[path = "common/mod.rs"]
mod common;

use common::{fitted_order, scene};
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::{Cellular, Field, Flow, Sine, Still, Uniform};
use sandstir::particles::{Particles, min_image};
use sandstir::rng::{self, Purpose};
use sandstir::scene::bundled_text;
use sandstir::sim::Simulation;
use std::ops::ControlFlow;

const SINE: Sine = Sine { speed: 2.0, period: 1.0, length: 1.0 };
const CELLULAR: Cellular = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };

/// `n` particles with uniform positions in the unit box and standard Gaussian velocities (or
/// none, for tracers), from the analysis stream `seed`.
fn particles(n: usize, seed: u64, velocities: bool) -> Particles {
    let mut s = rng::stream(seed, Purpose::Analysis, 0, 0);
    let mut p = Particles { length: 1.0, id: (0..n as u32).collect(), ..Default::default() };
    for _ in 0..n {
        p.x.push(s.uniform());
        p.y.push(s.uniform());
        if velocities {
            p.vx.push(s.normal());
            p.vy.push(s.normal());
        }
    }
    p
}

/// `n` steps of `h` from t = 0.
fn run<F: Flow>(
    mut p: Particles,
    flow: &F,
    h: f64,
    n: usize,
    drag: Drag,
    scheme: Scheme,
    split: bool,
) -> Particles {
    for k in 0..n {
        advance(&mut p, flow, k as f64 * h, h, drag, scheme, split);
    }
    p
}

/// max over particles of |dx| + |dy| (minimum image), docs/model.md 1.5.
fn max_error(a: &Particles, b: &Particles) -> f64 {
    let l = a.length;
    (0..a.len())
        .map(|i| min_image(a.x[i] - b.x[i], l, 1.0 / l).abs() + min_image(a.y[i] - b.y[i], l, 1.0 / l).abs())
        .fold(0.0, f64::max)
}

/// Numbers in short scientific notation, for the measured values the tests print.
fn sci(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>().join(", ")
}

#[test]
fn t1_1_uniform_flow_is_solved_exactly() {
    // For spatially uniform u the frozen-flow step is the exact solution (docs/model.md 1.1):
    //   v(t) = u + (v0 - u) e^{-t/tau},  x(t) = x0 + u t + (v0 - u) tau (1 - e^{-t/tau}),
    // and ETD2's correction vanishes (u1 = u0). What remains is rounding: each step rounds
    // |x| < 3 a few times (about 4e-16 each), independent from step to step, so 1000 steps
    // accumulate about sqrt(1000) * 4e-16 = 1.3e-14; 1e-13 is 7 times that.
    let (u, tau, t_end): ([f64; 2], f64, f64) = ([0.3, -0.7], 0.05, 1.0);
    let flow = Uniform { velocity: u };
    let p0 = particles(16, 11, true);
    let e = (-t_end / tau).exp();
    let f = -tau * (-t_end / tau).exp_m1();
    // ETD4's stage weights sum to those of EXP1 (docs/model.md 1.2.1): its update adds the
    // same u in three pieces, a few more roundings of the same size per step.
    for scheme in [Scheme::Exp1, Scheme::Etd2, Scheme::Etd4] {
        for n in [1, 3, 10, 1000] {
            let p = run(p0.clone(), &flow, t_end / n as f64, n, Drag::Stokes(tau), scheme, true);
            let mut worst: f64 = 0.0;
            for i in 0..p.len() {
                let ex = p0.x[i] + u[0] * t_end + (p0.vx[i] - u[0]) * f;
                let ey = p0.y[i] + u[1] * t_end + (p0.vy[i] - u[1]) * f;
                let evx = u[0] + (p0.vx[i] - u[0]) * e;
                let evy = u[1] + (p0.vy[i] - u[1]) * e;
                worst = worst
                    .max(min_image(p.x[i] - ex, 1.0, 1.0).abs())
                    .max(min_image(p.y[i] - ey, 1.0, 1.0).abs())
                    .max((p.vx[i] - evx).abs())
                    .max((p.vy[i] - evy).abs());
            }
            eprintln!("T1.1 {scheme:?}, {n} steps: worst deviation {worst:.2e}");
            assert!(worst < 1e-13, "{scheme:?}, {n} steps: worst deviation {worst:e}");
        }
    }
}

#[test]
fn t1_2_still_fluid_energy_decays_as_exp_minus_two_t_over_tau() {
    // With u = 0 EXP1 (and ETD2, whose correction vanishes) multiplies v by e = exp(-h/tau)
    // each step, so E(t)/E(0) = e^{2n}, here e^{-10}. Rounding: e = 1 + expm1(-z) carries
    // expm1's error, at most 1.1e-16 (1 - e), and that of the sum, at most 5.6e-17 when
    // e >= 1/2 (exact otherwise, by Sterbenz): a relative error below (1.1e-16 (1 - e) +
    // 5.6e-17)/e that repeats every step, so e^{2n} is off by 2n times it: 3.2e-14 at n = 1
    // (e = 0.0067), 2.8e-15 at n = 3, 3.3e-15 at n = 10, 1.3e-14 at n = 100. The products v e
    // (1.1e-16 each, at random) and libm's exp (1 ulp) add less. 1e-13 leaves a factor 3.
    let (tau, t_end): (f64, f64) = (0.05, 0.25);
    let p0 = particles(16, 12, true);
    let e0 = p0.mean_square_speed();
    let exact = (-2.0 * t_end / tau).exp();
    for scheme in [Scheme::Exp1, Scheme::Etd2] {
        for n in [1, 3, 10, 100] {
            let p = run(p0.clone(), &Still, t_end / n as f64, n, Drag::Stokes(tau), scheme, true);
            let rel = (p.mean_square_speed() / e0 / exact - 1.0).abs();
            eprintln!("T1.2 {scheme:?}, {n} steps: relative deviation {rel:.2e}");
            assert!(rel < 1e-13, "{scheme:?}, {n} steps: relative deviation {rel:e}");
        }
    }
}

/// Errors at t = 2 for the step ladder `hs` against the code's own RK4 at h = 1/16384, which
/// is stable there (h/tau <= 6e-4) and accurate to about 1e-12 (docs/model.md 1.5).
fn errors<F: Flow>(flow: &F, tau: f64, scheme: Scheme, hs: &[f64], seed: u64) -> Vec<f64> {
    let p0 = particles(16, seed, true);
    let h_ref = 1.0 / 16384.0;
    let reference = run(p0.clone(), flow, h_ref, 32768, Drag::Stokes(tau), Scheme::Rk4, true);
    hs.iter()
        .map(|&h| {
            let n = (2.0 / h).round() as usize;
            max_error(&run(p0.clone(), flow, h, n, Drag::Stokes(tau), scheme, true), &reference)
        })
        .collect()
}

#[test]
fn t1_3_convergence_orders_in_the_sine_and_cellular_flows() {
    // Orders fitted over h = 1/128, 1/256, 1/512 (docs/model.md 1.5 table: ETD2 2.00, EXP1 1.0 for
    // tau = 1 and 0.1). The bands [1.9, 2.1] and [0.85, 1.15] allow for the next term of the
    // error expansion, which two chaotic periods (an amplification of about 100) make visible.
    let hs = [1.0 / 128.0, 1.0 / 256.0, 1.0 / 512.0];
    for tau in [1.0, 0.1] {
        let e2 = errors(&SINE, tau, Scheme::Etd2, &hs, 13);
        let p2 = fitted_order(&hs, &e2);
        eprintln!("sine tau = {tau}: ETD2 errors {} order {p2:.3}", sci(&e2));
        assert!((1.9..=2.1).contains(&p2), "sine, tau = {tau}: ETD2 order {p2} (errors {e2:?})");
    }
    let e1 = errors(&SINE, 1.0, Scheme::Exp1, &hs, 13);
    let p1 = fitted_order(&hs, &e1);
    eprintln!("sine tau = 1: EXP1 errors {} order {p1:.3}", sci(&e1));
    assert!((0.85..=1.15).contains(&p1), "sine, tau = 1: EXP1 order {p1} (errors {e1:?})");
    // EXP1 at tau = 0.1 is nearly forward Euler for tracers: on the ladder above its largest
    // errors are 0.18-0.5, beyond the flow's length scale L/(2 pi) = 0.16, where the error no
    // longer grows linearly and the fitted order depends on the particles drawn (0.73 for this
    // sample, 1.10 and 1.13 for two others). Eight times finer steps put every particle's
    // error below 0.11 and the order is that of the expansion (0.94 here, 1.02-1.04 for the
    // other samples); the band is the same.
    let fine = [1.0 / 1024.0, 1.0 / 2048.0, 1.0 / 4096.0];
    let e1 = errors(&SINE, 0.1, Scheme::Exp1, &fine, 13);
    let p1 = fitted_order(&fine, &e1);
    eprintln!("sine tau = 0.1: EXP1 errors {} order {p1:.3} (h = 1/1024..1/4096)", sci(&e1));
    assert!((0.85..=1.15).contains(&p1), "sine, tau = 0.1: EXP1 order {p1} (errors {e1:?})");
    let e2 = errors(&CELLULAR, 1.0, Scheme::Etd2, &hs, 14);
    let p2 = fitted_order(&hs, &e2);
    eprintln!("cellular tau = 1: ETD2 errors {} order {p2:.3}", sci(&e2));
    assert!((1.9..=2.1).contains(&p2), "cellular: ETD2 order {p2} (errors {e2:?})");
}

#[test]
fn t1_4_steps_straddling_switches_must_be_split() {
    // Steps h_j = (T/2)/(m_j + 0.3), m_j = 70, 140, 280 (h ~ 1/140.6, 1/280.6, 1/560.6): the
    // switches at t = 0.5, 1.0, 1.5 fall 0.3, 0.6 and 0.9 of the way through a step at every
    // level, so the error pattern is the same at each level. Runs go to t_end = (4 m_j + 1) h_j,
    // just below 2, and are compared with RK4 split at the switches with 32768 steps.
    let tau = 0.1;
    let p0 = particles(16, 15, true);
    let mut hs = Vec::new();
    let (mut split, mut straddle) = (Vec::new(), Vec::new());
    for m in [70usize, 140, 280] {
        let h = 0.5 / (m as f64 + 0.3);
        let n = 4 * m + 1;
        let t_end = n as f64 * h;
        let reference = run(p0.clone(), &SINE, t_end / 32768.0, 32768, Drag::Stokes(tau), Scheme::Rk4, true);
        hs.push(h);
        split.push(max_error(
            &run(p0.clone(), &SINE, h, n, Drag::Stokes(tau), Scheme::Etd2, true),
            &reference,
        ));
        straddle.push(max_error(
            &run(p0.clone(), &SINE, h, n, Drag::Stokes(tau), Scheme::Etd2, false),
            &reference,
        ));
    }
    let (ps, pn) = (fitted_order(&hs, &split), fitted_order(&hs, &straddle));
    eprintln!(
        "off-grid switches: split {} order {ps:.3}; unsplit {} order {pn:.3}",
        sci(&split),
        sci(&straddle)
    );
    // Split: every sub-step lies inside one phase, so ETD2 keeps order 2 (same band as T1.3).
    assert!((1.9..=2.1).contains(&ps), "split at switches: order {ps} (errors {split:?})");
    // Unsplit: each straddling step runs a fraction of h in the wrong phase, an O(h) velocity
    // error per switch, so the global order drops to 1 (docs/model.md 1.3); band +-0.2.
    assert!((0.8..=1.2).contains(&pn), "straddling steps: order {pn} (errors {straddle:?})");
}

/// Largest |v| over all particles and steps of a run, and whether every particle stayed below
/// max|u| + |v0| (plus 1e-12 of rounding).
fn speed_bound<F: Flow>(flow: &F, tau: f64, h: f64, n: usize, scheme: Scheme) -> (f64, bool) {
    speed_within(flow, tau, h, n, scheme, &|v0, umax| umax + v0)
}

/// Largest |v| over a run, and whether every particle stayed below `bound(|v0|, max|u|)`
/// (plus 1e-12 of rounding).
fn speed_within<F: Flow>(
    flow: &F,
    tau: f64,
    h: f64,
    n: usize,
    scheme: Scheme,
    bound: &dyn Fn(f64, f64) -> f64,
) -> (f64, bool) {
    let mut p = particles(16, 16, true);
    let bound: Vec<f64> =
        (0..p.len()).map(|i| bound(p.vx[i].hypot(p.vy[i]), flow.max_speed()) + 1e-12).collect();
    let (mut top, mut ok): (f64, bool) = (0.0, true);
    for k in 0..n {
        advance(&mut p, flow, k as f64 * h, h, Drag::Stokes(tau), scheme, true);
        for i in 0..p.len() {
            let s = p.vx[i].hypot(p.vy[i]);
            top = top.max(s);
            ok &= s <= bound[i];
        }
    }
    (top, ok)
}

#[test]
fn t1_5_exponential_schemes_are_stable_at_h_over_tau_100() {
    // EXP1's new velocity u0 (1 - e) + v e is a convex combination of u0 and v, and ETD2's,
    // u0 (1 - e - c_v) + u1 c_v + v e, is one too (1 - e - c_v = phi1 - e >= 0), so |v| can
    // never exceed max(max|u|, |v0|) <= max|u| + |v0|, at any h/tau.
    let (h, tau) = (1.0 / 16.0, 1.0 / 1600.0); // h/tau = 100, 32 steps to t = 2
    for scheme in [Scheme::Exp1, Scheme::Etd2] {
        let (top, ok) = speed_bound(&SINE, tau, h, 32, scheme);
        eprintln!("{scheme:?} at h/tau = 100: max |v| = {top:.4}");
        assert!(ok, "{scheme:?} at h/tau = 100: max |v| = {top}");
    }
    // The check can fail: explicit Euler is unstable beyond h/tau = 2 (docs/model.md 1.4; the
    // amplification of v - u per step is 1 - h/tau = -1.5), 40 steps to t = 1.
    let (top, ok) = speed_bound(&SINE, 0.01, 0.025, 40, Scheme::Euler);
    eprintln!("Euler at h/tau = 2.5: max |v| = {top:.3e}");
    assert!(!ok && top > 1e4, "explicit Euler at h/tau = 2.5 stayed bounded: max |v| = {top}");
}

#[test]
fn t1_6_tracers_reproduce_the_sine_map_for_every_scheme() {
    // In each half period tracers feel a steady shear whose velocity is constant along their
    // path (u_x depends on y alone, and y does not move), so Euler, Heun (ETD2's tracer limit)
    // and RK4 all integrate it exactly: per period x' = x + A sin(2 pi y), y' = y - A sin(2 pi x'),
    // A = U T / (2 L) = 1 (docs/model.md 1.3). Differences are rounding (the steps add h U sin in
    // pieces, the engine's sine differs from libm's by < 7e-16), amplified by the map's
    // Jacobians (|J| ~ 2 pi A per half period): about 1e-15 * 40 < 1e-13 after two periods.
    let a = SINE.shear();
    let p0 = particles(16, 17, false);
    let tau_pi = std::f64::consts::TAU;
    let mut exact = p0.clone();
    for _ in 0..2 {
        for i in 0..exact.len() {
            let x = exact.x[i] + a * (tau_pi * exact.y[i]).sin();
            let y = exact.y[i] - a * (tau_pi * x).sin();
            exact.x[i] = x.rem_euclid(1.0);
            exact.y[i] = y.rem_euclid(1.0);
        }
    }
    for scheme in [Scheme::Euler, Scheme::Exp1, Scheme::Etd2, Scheme::Rk4, Scheme::Etd4] {
        for k in [2usize, 4, 8] {
            let p = run(p0.clone(), &SINE, 1.0 / k as f64, 2 * k, Drag::Tracer, scheme, true);
            let err = max_error(&p, &exact);
            eprintln!("T1.6 {scheme:?}, h = T/{k}: deviation from the map {err:.2e}");
            assert!(err < 1e-12, "{scheme:?}, h = T/{k}: deviation from the map {err:e}");
        }
    }
}

#[test]
fn tracer_limit_is_approached_linearly_in_tau() {
    // docs/model.md 1.5, last paragraph: starting at the fluid velocity, an inertial particle lags
    // the tracer by x_tau - x_0 = -tau int Du/Dt dt + O(tau^2), so the median distance at
    // t = 0.5 in the cellular flow falls tenfold per decade of tau (measured 9.9-10.0). The
    // O(tau^2) term changes the ratio by about tau |grad u| = 6 % at tau = 1e-2, hence [9, 11].
    // ETD2 at h = 1e-4 for both paths: its error, O(h^2) = 1e-8, is far below the smallest
    // signal (about 2.5e-5 at tau = 1e-5), and its tau -> 0 limit is Heun's tracer map.
    let (h, n) = (1e-4, 5000);
    let mut tracers = particles(64, 18, false);
    let start = tracers.clone();
    tracers = run(tracers, &CELLULAR, h, n, Drag::Tracer, Scheme::Etd2, true);
    let mut medians = Vec::new();
    for tau in [1e-2, 1e-3, 1e-4, 1e-5] {
        let mut p = start.clone();
        let f0 = CELLULAR.field(0.0, 0.5 * h);
        for i in 0..p.len() {
            let u = f0.velocity(p.x[i], p.y[i]);
            p.vx.push(u[0]);
            p.vy.push(u[1]);
        }
        let p = run(p, &CELLULAR, h, n, Drag::Stokes(tau), Scheme::Etd2, true);
        let mut d: Vec<f64> = (0..p.len())
            .map(|i| {
                min_image(p.x[i] - tracers.x[i], 1.0, 1.0).hypot(min_image(p.y[i] - tracers.y[i], 1.0, 1.0))
            })
            .collect();
        d.sort_by(f64::total_cmp);
        medians.push(0.5 * (d[31] + d[32]));
    }
    eprintln!("median |x_tau - x_tracer| for tau = 1e-2..1e-5: {}", sci(&medians));
    for w in medians.windows(2) {
        let ratio = w[0] / w[1];
        assert!((9.0..=11.0).contains(&ratio), "ratio per decade {ratio} (medians {medians:?})");
    }
}

// ETD4, the fourth-order exponential scheme (docs/model.md 1.2.1, T1.9-T1.13).

/// RK4 at `steps_ref` steps over [0, t_end], and its distance from RK4 at half as many steps:
/// RK4's error at the finer level is 1/15 of that distance (order 4), which bounds how far the
/// reference is from the true solution.
fn rk4_reference<F: Flow>(
    flow: &F,
    p0: &Particles,
    tau: f64,
    t_end: f64,
    steps_ref: usize,
) -> (Particles, f64) {
    let fine =
        run(p0.clone(), flow, t_end / steps_ref as f64, steps_ref, Drag::Stokes(tau), Scheme::Rk4, true);
    let coarse = run(
        p0.clone(),
        flow,
        t_end / (steps_ref / 2) as f64,
        steps_ref / 2,
        Drag::Stokes(tau),
        Scheme::Rk4,
        true,
    );
    let bound = max_error(&fine, &coarse) / 15.0;
    (fine, bound)
}

/// ETD4's errors at `t_end` on the ladder of step counts `steps`, against RK4 with 2^17 steps.
fn etd4_errors<F: Flow>(flow: &F, tau: f64, t_end: f64, steps: &[f64], seed: u64) -> (Vec<f64>, f64) {
    let p0 = particles(16, seed, true);
    let (reference, bound) = rk4_reference(flow, &p0, tau, t_end, 1 << 17);
    let errors = steps
        .iter()
        .map(|&n| {
            let h = t_end / n;
            max_error(
                &run(p0.clone(), flow, h, n.round() as usize, Drag::Stokes(tau), Scheme::Etd4, true),
                &reference,
            )
        })
        .collect();
    (errors, bound)
}

/// Checks a fitted order against [3.8, 4.2] (the band for a fourth-order scheme: the
/// next term of the error expansion moves a slope fitted over a factor 4 in h by about 0.1 at
/// these errors) and that the reference is at least 100 times closer to the truth than the
/// smallest error, so that it cannot bend the slope by more than 0.01.
fn assert_fourth_order(what: &str, hs: &[f64], errors: &[f64], bound: f64) {
    let p = fitted_order(hs, errors);
    eprintln!("{what}: ETD4 errors {} order {p:.3} (reference within {bound:.1e})", sci(errors));
    let smallest = errors.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(bound < 0.01 * smallest, "{what}: reference error {bound:e} vs smallest ETD4 error {smallest:e}");
    assert!((3.8..=4.2).contains(&p), "{what}: ETD4 order {p} (errors {errors:?})");
}

#[test]
fn t1_9_etd4_is_fourth_order_in_the_cellular_flow_for_every_tau() {
    // Hochbruck–Ostermann's scheme keeps order 4 through the stiff range, so one ladder,
    // h = 2/128, 2/256, 2/512 to t = 2 (h/tau from 1.6 to 0.4 at tau = 0.01, 2e-4 to 1e-3
    // at tau = 10), shows it for every tau. The particles start with Gaussian velocities, far
    // from the fluid's: at tau = 0.01 the initial layer of width tau makes steps of h >= 4 tau
    // converge with lower slopes (2.9-3.5 between h = 1/16 and 1/64; docs/model.md 1.2.1),
    // which is why the ladder starts at h = 1/64.
    let steps = [128.0, 256.0, 512.0];
    let hs: Vec<f64> = steps.iter().map(|n| 2.0 / n).collect();
    for tau in [0.01, 0.1, 1.0, 10.0] {
        let (e, bound) = etd4_errors(&CELLULAR, tau, 2.0, &steps, 21);
        assert_fourth_order(&format!("cellular, tau = {tau}"), &hs, &e, bound);
    }
}

#[test]
fn t1_10_etd4_is_fourth_order_in_the_sine_flow_within_a_phase_and_across_switches() {
    // Within the first half period (t_end = T/2 = 0.5, no switch inside), then over two
    // periods (three switches inside, every step ending on them: h divides T/2), and with
    // steps h = (T/2)/(m + 0.3) that are cut at every switch (as in T1.4): splitting a step at
    // a switch composes two exact-phase sub-steps, so the order stays 4.
    for tau in [0.01, 0.1, 1.0, 10.0] {
        let steps = [32.0, 64.0, 128.0];
        let hs: Vec<f64> = steps.iter().map(|n| 0.5 / n).collect();
        let (e, bound) = etd4_errors(&SINE, tau, 0.5, &steps, 22);
        assert_fourth_order(&format!("sine, one phase, tau = {tau}"), &hs, &e, bound);
        let steps = [256.0, 512.0, 1024.0];
        let hs: Vec<f64> = steps.iter().map(|n| 2.0 / n).collect();
        let (e, bound) = etd4_errors(&SINE, tau, 2.0, &steps, 23);
        assert_fourth_order(&format!("sine, two periods, tau = {tau}"), &hs, &e, bound);
    }
    let tau = 0.1;
    let p0 = particles(16, 24, true);
    let (mut hs, mut errors, mut worst_bound) = (Vec::new(), Vec::new(), 0.0f64);
    for m in [70usize, 140, 280] {
        let h = 0.5 / (m as f64 + 0.3);
        let n = 4 * m + 1;
        let t_end = n as f64 * h;
        let (reference, bound) = rk4_reference(&SINE, &p0, tau, t_end, 1 << 17);
        hs.push(h);
        errors.push(max_error(
            &run(p0.clone(), &SINE, h, n, Drag::Stokes(tau), Scheme::Etd4, true),
            &reference,
        ));
        worst_bound = worst_bound.max(bound);
    }
    assert_fourth_order("sine, steps cut at the switches, tau = 0.1", &hs, &errors, worst_bound);
}

#[test]
fn t1_11_etd4_is_stable_for_every_h_over_tau() {
    // ETD4's new velocity is e v + w1 u1 + w4 u4 + w5 u5 with w1 + w4 + w5 = 1 - e; w4, w5 >= 0
    // and w1 >= -0.064 (1 - e) for every z (docs/model.md 1.2.1), so
    // |v'| <= e |v| + 1.128 (1 - e) max|u| and by induction |v| <= max(|v0|, 1.128 max|u|),
    // at every h/tau: ETD4 is unconditionally stable and L-stable (e -> 0 with w1, w5 -> 0).
    // Checked from h/tau = 1 to 1e6 in the sine flow (32 steps of 1/16 to t = 2) and in the
    // cellular flow; explicit Euler fails the same check at h/tau = 2.5 (T1.5).
    let h = 1.0 / 16.0;
    for ratio in [1.0, 10.0, 100.0, 1e3, 1e6] {
        let tau = h / ratio;
        for (name, top, bound) in [
            ("sine", speed_bound_with(&SINE, tau, h, 32, Scheme::Etd4, 1.128), SINE.max_speed()),
            ("cellular", speed_bound_with(&CELLULAR, tau, h, 32, Scheme::Etd4, 1.128), CELLULAR.max_speed()),
        ] {
            let (top, ok) = top;
            eprintln!("ETD4 {name} at h/tau = {ratio:e}: max |v| = {top:.4} (max|u| = {bound})");
            assert!(ok, "ETD4 {name} at h/tau = {ratio:e}: max |v| = {top}");
        }
    }
}

/// [`speed_within`] with the bound max(|v0|, k max|u|).
fn speed_bound_with<F: Flow>(flow: &F, tau: f64, h: f64, n: usize, scheme: Scheme, k: f64) -> (f64, bool) {
    speed_within(flow, tau, h, n, scheme, &|v0, umax| v0.max(k * umax))
}

#[test]
fn t1_12_etd4_tracer_and_ballistic_limits() {
    // Tracer limit: at tau = 1e-12 (h/tau = 1e10), particles started at the fluid velocity
    // follow ETD4's own tracer path (its z -> inf limit, docs/model.md 1.2.1) up to O(tau/h)
    // corrections of the weights and the O(tau) lag of 1.5's last paragraph: both are below
    // 1e-10 here, against a tracer-path error (h = 2/64) of 1e-5, so 1e-9 separates a right
    // limit from a wrong one (RK4's tracer path differs from it by about 1e-6).
    let h = 2.0 / 64.0;
    let start = particles(16, 25, false);
    let tracers = run(start.clone(), &CELLULAR, h, 64, Drag::Tracer, Scheme::Etd4, true);
    let mut p = start.clone();
    let f0 = CELLULAR.field(0.0, 0.5 * h);
    for i in 0..p.len() {
        let u = f0.velocity(p.x[i], p.y[i]);
        p.vx.push(u[0]);
        p.vy.push(u[1]);
    }
    let inertial = run(p, &CELLULAR, h, 64, Drag::Stokes(1e-12), Scheme::Etd4, true);
    let d = max_error(&inertial, &tracers);
    let rk4 = max_error(&run(start.clone(), &CELLULAR, h, 64, Drag::Tracer, Scheme::Rk4, true), &tracers);
    eprintln!("ETD4 at tau = 1e-12 vs its tracer path: {d:.2e} (RK4's tracer path: {rk4:.2e})");
    assert!(d < 1e-9, "tracer limit: {d:e}");
    assert!(rk4 > 1e-9, "the check cannot tell limits apart: RK4's tracer path is {rk4:e} away");
    // The tracer path is itself fourth order (h = 2/64 .. 2/256 against RK4 at 2^16 steps,
    // whose error is about 1e-15).
    let steps = [64.0, 128.0, 256.0];
    let hs: Vec<f64> = steps.iter().map(|n| 2.0 / n).collect();
    let fine = run(start.clone(), &CELLULAR, 2.0 / 65536.0, 65536, Drag::Tracer, Scheme::Rk4, true);
    let half = run(start.clone(), &CELLULAR, 2.0 / 32768.0, 32768, Drag::Tracer, Scheme::Rk4, true);
    let errors: Vec<f64> = steps
        .iter()
        .map(|&n| {
            max_error(
                &run(start.clone(), &CELLULAR, 2.0 / n, n as usize, Drag::Tracer, Scheme::Etd4, true),
                &fine,
            )
        })
        .collect();
    assert_fourth_order("cellular tracers", &hs, &errors, max_error(&fine, &half) / 15.0);
    // Ballistic limit: at tau = 1e12 the drag's acceleration is at most (max|u| + max|v|)/tau,
    // so over t = 2 it moves each coordinate by at most t^2/2 of that from the drag-free
    // path: |dx| + |dy| <= t^2 (max|u| + max|v0|)/tau (1.6e-11 here). That is what the
    // difference must be: larger means the scheme flies wrongly as tau -> inf.
    let p0 = particles(16, 26, true);
    let vmax = (0..p0.len()).map(|i| p0.vx[i].abs().max(p0.vy[i].abs())).fold(0.0, f64::max);
    let bound = 4.0 * (CELLULAR.max_speed() + vmax) / 1e12 + 1e-13;
    let free = run(p0.clone(), &CELLULAR, h, 64, Drag::Free, Scheme::Etd4, true);
    let slow = run(p0.clone(), &CELLULAR, h, 64, Drag::Stokes(1e12), Scheme::Etd4, true);
    let d = max_error(&slow, &free);
    eprintln!("ETD4 at tau = 1e12 vs ballistic flight: {d:.2e} (bound {bound:.2e})");
    assert!(d <= bound, "ballistic limit: {d:e} > {bound:e}");
}

/// The plan of a bundled scene (or scene text) with overrides.
fn planned(name: &str, overrides: &[(&str, &str)]) -> Simulation {
    let text = bundled_text(name).unwrap_or(name);
    Simulation::new(scene(text, overrides).expect("scene")).expect("plan")
}

/// Runs `sim` (as the engine does, with its records) to t = `t_end` and returns the largest
/// position error against `reference`.
fn engine_error(mut sim: Simulation, t_end: f64, reference: &Particles) -> f64 {
    let steps = (t_end / sim.plan().dt).round() as u64;
    assert!(
        (steps as f64 * sim.plan().dt - t_end).abs() < 1e-9,
        "dt {} does not divide {t_end}",
        sim.plan().dt
    );
    sim.run_steps(steps, &mut |_, _| ControlFlow::Continue(())).expect("runs");
    max_error(sim.particles(), reference)
}

/// The same particles flown by RK4 at 2^15 steps over [0, t_end]: stable where used here
/// (h/tau <= 1e-3) and accurate to about 1e-12 (RK4's error at that step, cf. T1.3).
fn fine_reference<F: Flow>(flow: &F, start: &Particles, tau: f64, t_end: f64) -> Particles {
    let n = 1 << 15;
    run(start.clone(), flow, t_end / n as f64, n, Drag::Stokes(tau), Scheme::Rk4, true)
}

#[test]
fn t1_13_the_automatic_scheme_is_the_cheapest_for_the_error_of_the_old_default() {
    // docs/model.md 1.2.2. Cost is counted in flow evaluations per particle per unit of time
    // (2/dt for ETD2, 5/dt for ETD4), never in seconds.
    let cost = |sim: &Simulation| match sim.plan().scheme {
        Scheme::Etd2 => 2.0 / sim.plan().dt,
        Scheme::Etd4 => 5.0 / sim.plan().dt,
        other => panic!("auto chose {other:?}"),
    };
    // The flow sets the step: fig. 3a (sine flow, tau = 10, no collisions) and a collisionless
    // cellular scene (tau = 0.1). ETD4 at its auto dt must be cheaper than ETD2 at the old rule
    // and make no larger error, here with the engine's own steps and records over t = 1.
    let cellular = "[particles]\ncount = 200\n[flow]\nkind = \"cellular\"\nspeed = 1.0\ncells = 2\n\
                    oscillation = 0.1\nomega = 2.0\n[drag]\ntau = 0.1\n[run]\nt_end = 10.0\n";
    let sine = Sine::new(0.5, 1.0, 1.0, sandstir::flow::Amplitude::Paper);
    // Each over one flow period, a whole number of both steps (fig. 3a: T/90 and T/400).
    for (label, text, tau, period) in
        [("fig. 3a", "paper/fig3a", 10.0, 1.0), ("cellular", cellular, 0.1, std::f64::consts::PI)]
    {
        let auto = planned(text, &[]);
        let old = planned(text, &[("drag.scheme", "\"etd2\"")]);
        assert_eq!(auto.plan().scheme, Scheme::Etd4, "{label}: {}", auto.plan().scheme_reason);
        assert!(cost(&auto) < cost(&old), "{label}: cost {} vs {}", cost(&auto), cost(&old));
        let start = auto.particles().clone();
        assert_eq!(start.x, old.particles().x, "{label}: same seed, same start");
        let reference = if label == "cellular" {
            fine_reference(&CELLULAR_SCENE, &start, tau, period)
        } else {
            fine_reference(&sine, &start, tau, period)
        };
        let (e4, e2) = (engine_error(auto, period, &reference), engine_error(old, period, &reference));
        eprintln!("T1.13 {label}: ETD4 at its auto dt, error {e4:.2e}; ETD2 at the old auto dt, {e2:.2e}");
        assert!(e4 <= e2, "{label}: ETD4 error {e4:e} above ETD2's {e2:e}");
    }
    // Collisions set the step (fig. 1c, a mixture): both schemes get the same dt, ETD2 wins and
    // the plan is the one of drag.scheme = "etd2" (the scene runs exactly as before).
    for name in ["paper/fig1c", "mixture/bidisperse", "maxey-riley/settling"] {
        let auto = planned(name, &[]);
        let old = planned(name, &[("drag.scheme", "\"etd2\"")]);
        let four = planned(name, &[("drag.scheme", "\"etd4\"")]);
        assert_eq!(auto.plan().scheme, Scheme::Etd2, "{name}: {}", auto.plan().scheme_reason);
        assert_eq!((auto.plan().dt, auto.plan().steps), (old.plan().dt, old.plan().steps), "{name}");
        assert_eq!(four.plan().dt, old.plan().dt, "{name}: the collision limit binds for ETD4 too");
    }
    // ETD4's step held by collisions to less than 2.5 times ETD2's (fig. 3b): ETD2.
    let auto = planned("paper/fig3b", &[]);
    let four = planned("paper/fig3b", &[("drag.scheme", "\"etd4\"")]);
    assert_eq!(auto.plan().scheme, Scheme::Etd2, "{}", auto.plan().scheme_reason);
    assert!(5.0 / four.plan().dt >= 2.0 / auto.plan().dt, "ETD4 would be cheaper: {}", four.plan().dt);
    // A given dt: ETD2.
    let given = planned("paper/fig3a", &[("run.dt", "0.001")]);
    assert_eq!(given.plan().scheme, Scheme::Etd2, "{}", given.plan().scheme_reason);
}

/// The flow of the cellular scene in T1.13.
const CELLULAR_SCENE: Cellular = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };

#[test]
fn etd4_scenes_give_the_same_bits_on_one_and_two_threads() {
    // Above 32768 particles the flight runs in rayon chunks; every particle's update depends
    // on that particle alone, so the thread count cannot change a bit (the same holds for the
    // vector builds, checked in flight::kernels). Inertial grains (fig. 3a) and tracers in the
    // cellular flow (ETD4's five-stage tracer path), 20 steps each.
    let cellular_tracers = "[particles]\ncount = 40000\n[flow]\nkind = \"cellular\"\nspeed = 1.0\ncells = 2\n\
                            oscillation = 0.1\nomega = 2.0\n[drag]\ntau = 0.0\n[run]\nt_end = 10.0\n";
    // t_end = 10, so that t_end/100 does not hold ETD4's step (which would make "auto" ETD2).
    for text in [bundled_text("paper/fig3a").expect("bundled"), cellular_tracers] {
        let sc = scene(text, &[("particles.count", "40000"), ("run.t_end", "10.0")]).expect("scene");
        assert_eq!(Simulation::new(sc.clone()).expect("plan").plan().scheme, Scheme::Etd4);
        let (a, b) = (common::steps_on_threads(&sc, 1, 20), common::steps_on_threads(&sc, 2, 20));
        let (p, q) = (a.particles(), b.particles());
        for (u, v) in [(&p.x, &q.x), (&p.y, &q.y), (&p.vx, &q.vx), (&p.vy, &q.vy)] {
            assert!(u.iter().zip(v).all(|(s, t)| s.to_bits() == t.to_bits()), "thread count changed bits");
        }
    }
}
