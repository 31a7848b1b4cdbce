//! Maxey–Riley particles, docs/model.md 1.7: the added-mass term beta Du/Dt and gravity
//! (1 - beta) g as a shifted target velocity, the kick at the sine flow's switches, the slow
//! manifold, and what bubbles and heavy grains do in the cellular flow.

#[path = "common/mod.rs"]
mod common;

use common::fitted_order;
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::{Amplitude, Cellular, Field, Flow, MaxeyRiley, Sine, Still, Uniform};
use sandstir::particles::{Particles, min_image};
use sandstir::rng::{self, Purpose};
use sandstir::scene::Scene;
use sandstir::sim::Simulation;
use std::ops::ControlFlow;

/// `n` particles with uniform positions in the unit box and standard Gaussian velocities.
fn particles(n: usize, seed: u64) -> Particles {
    let mut s = rng::stream(seed, Purpose::Analysis, 0, 0);
    let mut p = Particles { length: 1.0, id: (0..n as u32).collect(), ..Default::default() };
    for _ in 0..n {
        p.x.push(s.uniform());
        p.y.push(s.uniform());
        p.vx.push(s.normal());
        p.vy.push(s.normal());
    }
    p
}

/// `n` steps of `h` from t = 0.
fn run<F: Flow>(mut p: Particles, flow: &F, h: f64, n: usize, drag: Drag, scheme: Scheme) -> Particles {
    for k in 0..n {
        advance(&mut p, flow, k as f64 * h, h, drag, scheme, true);
    }
    p
}

fn max_error(a: &Particles, b: &Particles) -> f64 {
    (0..a.len())
        .map(|i| min_image(a.x[i] - b.x[i], 1.0, 1.0).abs() + min_image(a.y[i] - b.y[i], 1.0, 1.0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn terminal_velocity_in_still_fluid_is_reached_exactly() {
    // In still fluid the target is the constant w = tau (1 - beta) g, so the frozen-target step
    // is the exact solution (as for a uniform flow, docs/model.md 1.1):
    //   v(t) = w + (v0 - w) e^{-t/tau},  x(t) = x0 + w t + (v0 - w) tau (1 - e^{-t/tau}),
    // and v -> (1 - beta) g tau. The budget is that of T1.1 (a few roundings of |x| < 3 per
    // step, sqrt(1000) * 4e-16 = 1.3e-14 after 1000 steps): 1e-13.
    let (tau, t_end, g): (f64, f64, [f64; 2]) = (0.05, 1.0, [0.3, -1.0]);
    let p0 = particles(16, 21);
    let e = (-t_end / tau).exp();
    let f = -tau * (-t_end / tau).exp_m1();
    for beta in [0.0, 0.5, 1.0, 3.0] {
        let flow = MaxeyRiley::new(Still, tau, beta, g);
        let w = [tau * (1.0 - beta) * g[0], tau * (1.0 - beta) * g[1]];
        for scheme in [Scheme::Exp1, Scheme::Etd2] {
            for n in [1, 10, 1000] {
                let p = run(p0.clone(), &flow, t_end / n as f64, n, Drag::Stokes(tau), scheme);
                let mut worst: f64 = 0.0;
                for i in 0..p.len() {
                    let ex = p0.x[i] + w[0] * t_end + (p0.vx[i] - w[0]) * f;
                    let ey = p0.y[i] + w[1] * t_end + (p0.vy[i] - w[1]) * f;
                    worst = worst
                        .max(min_image(p.x[i] - ex, 1.0, 1.0).abs())
                        .max(min_image(p.y[i] - ey, 1.0, 1.0).abs())
                        .max((p.vx[i] - (w[0] + (p0.vx[i] - w[0]) * e)).abs())
                        .max((p.vy[i] - (w[1] + (p0.vy[i] - w[1]) * e)).abs());
                }
                assert!(worst < 1e-13, "beta {beta}, {scheme:?}, {n} steps: deviation {worst:e}");
            }
        }
        // After 40 relaxation times the initial velocity is gone (e^-40 = 4e-18 of it):
        // every particle moves at the terminal velocity to rounding.
        let p = run(p0.clone(), &flow, 0.01, 200, Drag::Stokes(tau), Scheme::Etd2);
        for i in 0..p.len() {
            assert!((p.vx[i] - w[0]).abs() < 1e-15 && (p.vy[i] - w[1]).abs() < 1e-15, "beta {beta}");
        }
    }
}

#[test]
fn drag_free_particles_fall_freely() {
    // tau = inf: x(t) = x0 + v0 t + g t^2 / 2, v(t) = v0 + g t exactly (the free-fall kernel
    // integrates a constant acceleration without truncation); rounding as above, 1e-13.
    let g = [0.2, -1.5];
    let flow = MaxeyRiley::new(Sine::new(1.0, 1.0, 1.0, Amplitude::Paper), f64::INFINITY, 0.0, g);
    let p0 = particles(16, 22);
    let n = 1000;
    let t = 1.0;
    let p = run(p0.clone(), &flow, t / n as f64, n, Drag::Free, Scheme::Etd2);
    for i in 0..p.len() {
        let ex = p0.x[i] + p0.vx[i] * t + 0.5 * g[0] * t * t;
        let ey = p0.y[i] + p0.vy[i] * t + 0.5 * g[1] * t * t;
        assert!(min_image(p.x[i] - ex, 1.0, 1.0).abs() < 1e-13);
        assert!(min_image(p.y[i] - ey, 1.0, 1.0).abs() < 1e-13);
        assert!((p.vx[i] - (p0.vx[i] + g[0] * t)).abs() < 1e-13);
        assert!((p.vy[i] - (p0.vy[i] + g[1] * t)).abs() < 1e-13);
    }
}

/// max |v - u(x)| over particles, with u in the phase that holds just after t (a state at a
/// switch holds the velocity after the kick).
fn worst_slip<F: Flow>(p: &Particles, flow: &F, t: f64) -> f64 {
    let f = flow.field(t, t + 1e-9);
    (0..p.len())
        .map(|i| {
            let u = f.fluid_velocity(p.x[i], p.y[i]);
            (p.vx[i] - u[0]).abs().max((p.vy[i] - u[1]).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn neutrally_buoyant_particles_stay_on_the_fluid_across_switches() {
    // beta = 1 and v = u at t = 0: dv/dt = (u - v)/tau + Du/Dt keeps v = u for all time. In the
    // sine flow this is exact for the schemes too: inside a half period Du/Dt = 0 and a parcel
    // keeps its velocity (u_x(y) moves x only), so the frozen-target step keeps v = u0 and the
    // corrector sees u1 = u0; at a switch the kick v += (u_after - u_before) puts v on the new
    // phase's u exactly. So after 40 switches |v - u| is only the rounding of the kick's
    // subtraction and sum, a few ulps of U = 12.6: 1e-13. Without the kick (beta = 0, heavy
    // grains) |v - u| is of order U right after each switch, which the second run checks.
    let sine = Sine::new(2.0, 1.0, 1.0, Amplitude::Paper);
    let u0 = |p: &mut Particles| {
        let f = sine.field(0.0, 0.0);
        for i in 0..p.len() {
            let u = f.velocity(p.x[i], p.y[i]);
            (p.vx[i], p.vy[i]) = (u[0], u[1]);
        }
    };
    // Steps that end on the switches (T/2 = 40 h) and steps that straddle them.
    for h in [1.0 / 80.0, 1.0 / 77.3] {
        let steps = (20.0 / h) as usize;
        let mut p = particles(200, 23);
        u0(&mut p);
        let flow = MaxeyRiley::new(sine, 0.05, 1.0, [0.0; 2]);
        let mut worst: f64 = 0.0;
        for k in 0..steps {
            advance(&mut p, &flow, k as f64 * h, h, Drag::Stokes(0.05), Scheme::Etd2, true);
            worst = worst.max(worst_slip(&p, &flow, (k + 1) as f64 * h));
        }
        assert!(worst < 1e-13, "h = {h}: |v - u| reached {worst:e}");
        let mut heavy = particles(200, 23);
        u0(&mut heavy);
        let bare = MaxeyRiley::new(sine, 0.05, 0.0, [0.0; 2]);
        let mut lag: f64 = 0.0;
        for k in 0..steps {
            advance(&mut heavy, &bare, k as f64 * h, h, Drag::Stokes(0.05), Scheme::Etd2, true);
            lag = lag.max(worst_slip(&heavy, &bare, (k + 1) as f64 * h));
        }
        assert!(lag > 1.0, "heavy grains lag the fluid after a switch: {lag}");
    }
    // A uniform flow: Du/Dt = 0 and v = u is a fixed point of every exponential step.
    let uni = MaxeyRiley::new(Uniform { velocity: [0.4, -0.9] }, 0.1, 1.0, [0.0; 2]);
    let mut p = particles(50, 24);
    p.vx.iter_mut().for_each(|v| *v = 0.4);
    p.vy.iter_mut().for_each(|v| *v = -0.9);
    let p = run(p, &uni, 0.03, 300, Drag::Stokes(0.1), Scheme::Etd2);
    assert!(p.vx.iter().all(|&v| v == 0.4) && p.vy.iter().all(|&v| v == -0.9));
}

#[test]
fn the_kick_at_a_switch_is_beta_times_the_jump() {
    // One step across the switch at T/2 is the flight up to the switch, then
    // v += beta (u_after(x) - u_before(x)), then the flight after it: composed by hand here from
    // single-phase pieces and the sine flow's two fields, bit for bit.
    let sine = Sine::new(1.5, 1.0, 1.0, Amplitude::Paper);
    let (beta, tau, g) = (0.7, 0.2, [0.0, -0.5]);
    let flow = MaxeyRiley::new(sine, tau, beta, g);
    let (t0, h) = (0.47, 0.05); // the switch at 0.5 lies inside
    let mut whole = particles(100, 25);
    let mut parts = whole.clone();
    advance(&mut whole, &flow, t0, h, Drag::Stokes(tau), Scheme::Etd2, true);
    advance(&mut parts, &flow, t0, 0.5 - t0, Drag::Stokes(tau), Scheme::Etd2, false);
    let (before, after) = (sine.field(0.5, 0.25), sine.field(0.5, 0.75));
    for i in 0..parts.len() {
        let (ub, ua) = (before.velocity(parts.x[i], parts.y[i]), after.velocity(parts.x[i], parts.y[i]));
        parts.vx[i] += beta * (ua[0] - ub[0]);
        parts.vy[i] += beta * (ua[1] - ub[1]);
    }
    advance(&mut parts, &flow, 0.5, t0 + h - 0.5, Drag::Stokes(tau), Scheme::Etd2, false);
    for (a, b) in [(&whole.x, &parts.x), (&whole.y, &parts.y), (&whole.vx, &parts.vx), (&whole.vy, &parts.vy)]
    {
        assert!(a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    // A step that ends on the switch kicks at its end, once: the next step, which starts
    // there, does not kick again (steps of T/2 / 10 from 0 to T/2 + 3 h, against pieces).
    let h = 0.05;
    let mut stepped = particles(100, 26);
    let mut by_hand = stepped.clone();
    for k in 0..13 {
        advance(&mut stepped, &flow, k as f64 * h, h, Drag::Stokes(tau), Scheme::Etd2, true);
    }
    for k in 0..10 {
        advance(&mut by_hand, &flow, k as f64 * h, h, Drag::Stokes(tau), Scheme::Etd2, false);
    }
    for i in 0..by_hand.len() {
        let (ub, ua) =
            (before.velocity(by_hand.x[i], by_hand.y[i]), after.velocity(by_hand.x[i], by_hand.y[i]));
        by_hand.vx[i] += beta * (ua[0] - ub[0]);
        by_hand.vy[i] += beta * (ua[1] - ub[1]);
    }
    for k in 10..13 {
        advance(&mut by_hand, &flow, k as f64 * h, h, Drag::Stokes(tau), Scheme::Etd2, false);
    }
    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
    assert!(same(&stepped.vx, &by_hand.vx) && same(&stepped.vy, &by_hand.vy) && same(&stepped.x, &by_hand.x));
}

/// The sine flow's switch at s smoothed over a time `width`: u = (1 - r) u_a + r u_b with r
/// rising as a cubic smoothstep over [s - width/2, s + width/2]. Its Du/Dt is the sum of
/// r'(t) (u_b - u_a) and (u . grad) u, written out here independently of the engine.
#[derive(Clone, Copy)]
struct Ramp {
    speed: f64,
    switch: f64,
    width: f64,
}
#[derive(Clone, Copy)]
struct RampField {
    speed: f64,
    r: f64,
    dr: f64,
}
impl Field for RampField {
    fn velocity(&self, x: f64, y: f64) -> [f64; 2] {
        let tau = std::f64::consts::TAU;
        [(1.0 - self.r) * self.speed * (tau * y).sin(), -self.r * self.speed * (tau * x).sin()]
    }
    fn gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let tau = std::f64::consts::TAU;
        let k = tau * self.speed;
        [[0.0, (1.0 - self.r) * k * (tau * y).cos()], [-self.r * k * (tau * x).cos(), 0.0]]
    }
    fn acceleration(&self, x: f64, y: f64) -> [f64; 2] {
        let tau = std::f64::consts::TAU;
        let (sx, sy) = ((tau * x).sin(), (tau * y).sin());
        let u = self.velocity(x, y);
        let g = self.gradient(x, y);
        let dudt = [-self.dr * self.speed * sy, -self.dr * self.speed * sx];
        [dudt[0] + g[0][1] * u[1], dudt[1] + g[1][0] * u[0]]
    }
    /// With K = 2 pi, A = (-r' U sin Ky - r (1 - r) U^2 K cos Ky sin Kx,
    /// -r' U sin Kx - r (1 - r) U^2 K cos Kx sin Ky), differentiated.
    fn acceleration_gradient(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let k = std::f64::consts::TAU;
        let (sx, cx, sy, cy) = ((k * x).sin(), (k * x).cos(), (k * y).sin(), (k * y).cos());
        let (u, r, dr) = (self.speed, self.r, self.dr);
        let m = r * (1.0 - r) * u * u * k * k;
        [[-m * cy * cx, -dr * u * k * cy + m * sy * sx], [-dr * u * k * cx + m * sx * sy, -m * cx * cy]]
    }
}
impl Flow for Ramp {
    type Field = RampField;
    fn field(&self, t: f64, _: f64) -> RampField {
        let s = ((t - self.switch) / self.width + 0.5).clamp(0.0, 1.0);
        let inside = s > 0.0 && s < 1.0;
        RampField {
            speed: self.speed,
            r: s * s * (3.0 - 2.0 * s),
            dr: if inside { 6.0 * s * (1.0 - s) / self.width } else { 0.0 },
        }
    }
    fn next_switch(&self, _: f64) -> f64 {
        f64::INFINITY
    }
    fn max_speed(&self) -> f64 {
        self.speed
    }
}

#[test]
fn the_smoothed_switch_has_the_material_derivative_it_claims() {
    // The reference flow below is checked like the engine's: Du/Dt against central
    // differences of u in time and space, and its gradient against differences of Du/Dt, at
    // e = 1e-6 inside the ramp (width 0.1). Truncation e^2/6 times a third derivative below
    // U K^3 / w^2 ~ 1e6 gives 2e-7; rounding 1e-16 |f| / e ~ 1e-9. 1e-5 is far below the
    // terms' size (about 100).
    let ramp = Ramp { speed: 2.0, switch: 0.5, width: 0.1 };
    let e = 1e-6;
    let mut r = rng::stream(5, Purpose::Analysis, 0, 0);
    for _ in 0..100 {
        let (t, x, y) = (0.47 + 0.06 * r.uniform(), r.uniform(), r.uniform());
        let f = ramp.field(t, t);
        let (u, a, g) = (f.velocity(x, y), f.acceleration(x, y), f.acceleration_gradient(x, y));
        let (up, um) = (ramp.field(t + e, t).velocity(x, y), ramp.field(t - e, t).velocity(x, y));
        let d = |h: [f64; 2], l: [f64; 2], i: usize| (h[i] - l[i]) / (2.0 * e);
        let (ux, uy) =
            ((f.velocity(x + e, y), f.velocity(x - e, y)), (f.velocity(x, y + e), f.velocity(x, y - e)));
        let (ax, ay) = (
            (f.acceleration(x + e, y), f.acceleration(x - e, y)),
            (f.acceleration(x, y + e), f.acceleration(x, y - e)),
        );
        for i in 0..2 {
            let fd = d(up, um, i) + u[0] * d(ux.0, ux.1, i) + u[1] * d(uy.0, uy.1, i);
            assert!((a[i] - fd).abs() < 1e-5, "Du/Dt: {} vs {fd}", a[i]);
            assert!((g[i][0] - d(ax.0, ax.1, i)).abs() < 1e-5 && (g[i][1] - d(ay.0, ay.1, i)).abs() < 1e-5);
        }
    }
}

#[test]
fn the_kick_is_the_limit_of_a_smoothed_switch() {
    // The derivation of docs/model.md 1.7: integrating beta Du/Dt across a switch of vanishing
    // width gives beta (u_b - u_a). A switch smoothed over a width w, integrated with fine RK4
    // steps (w/200, whose own error is far below what is measured), approaches the kicked
    // sharp switch as w -> 0 at first order in w: during the ramp the particles move by O(w)
    // and the velocity they carry changes by the kick itself, so the kick is sampled O(w) away
    // from x(s). Over t in [0.4, 0.6] with the switch at 0.5, the difference at w = 4e-3 and
    // 2e-3 must halve: a ratio in [1.7, 2.3] (the next order is w^2 / w = 2e-3 of it). A kick
    // of the wrong size would leave a difference that does not shrink (ratio 1); the sharp
    // switch without its kick shows it, off by the whole kick, beta |u_b - u_a| up to 30.
    let (speed, tau, g, beta) = (5.0, 0.3, [0.0, -1.0], 3.0);
    let sharp = MaxeyRiley::new(Sine { speed, period: 1.0, length: 1.0 }, tau, beta, g);
    let p0 = {
        let mut p = particles(50, 27);
        p.vx.iter_mut().for_each(|v| *v *= 0.1);
        p.vy.iter_mut().for_each(|v| *v *= 0.1);
        p
    };
    let run_from = |flow: &dyn Fn(&mut Particles, f64, f64), h: f64, n: usize| {
        let mut p = p0.clone();
        for k in 0..n {
            flow(&mut p, 0.4 + k as f64 * h, h);
        }
        p
    };
    let kicked = run_from(
        &|p, t, h| advance(p, &sharp, t, h, Drag::Stokes(tau), Scheme::Rk4, true),
        0.2 / 4000.0,
        4000,
    );
    let mut diffs = Vec::new();
    for w in [4e-3, 2e-3] {
        let ramp = MaxeyRiley::new(Ramp { speed, switch: 0.5, width: w }, tau, beta, g);
        let h = w / 200.0;
        let n = (0.2 / h).round() as usize;
        let smooth = run_from(&|p, t, h| advance(p, &ramp, t, h, Drag::Stokes(tau), Scheme::Rk4, true), h, n);
        let dv = (0..smooth.len())
            .map(|i| (smooth.vx[i] - kicked.vx[i]).abs().max((smooth.vy[i] - kicked.vy[i]).abs()))
            .fold(0.0, f64::max);
        diffs.push(dv);
    }
    let ratio = diffs[0] / diffs[1];
    eprintln!("smoothed switch vs kick: |dv| {diffs:?}, ratio {ratio:.3}");
    assert!((1.7..=2.3).contains(&ratio), "not first order in the width: {diffs:?}");
    // The sharp switch without the kick (not split: no switch is handed out, and the steps end
    // on it, so nothing straddles).
    let unkicked = run_from(
        &|p, t, h| advance(p, &sharp, t, h, Drag::Stokes(tau), Scheme::Rk4, false),
        0.2 / 4000.0,
        4000,
    );
    let miss = (0..unkicked.len())
        .map(|i| (unkicked.vx[i] - kicked.vx[i]).abs().max((unkicked.vy[i] - kicked.vy[i]).abs()))
        .fold(0.0, f64::max);
    eprintln!("without the kick: |dv| {miss:.3e}");
    assert!(miss > 10.0 * diffs[0], "the kick should matter: {miss} against {diffs:?}");
}

/// Errors at t = 2 for the step ladder `hs` against the code's RK4 at h = 1/16384 (stable:
/// h/tau <= 6e-4), with the same target (its Du/Dt is checked against differences of u in
/// the flow module's tests).
fn errors<F: Flow>(flow: &F, tau: f64, hs: &[f64], seed: u64) -> Vec<f64> {
    errors_of(flow, tau, hs, seed, Scheme::Etd2)
}

/// [`errors`] for any scheme.
fn errors_of<F: Flow>(flow: &F, tau: f64, hs: &[f64], seed: u64, scheme: Scheme) -> Vec<f64> {
    let p0 = particles(16, seed);
    let reference = run(p0.clone(), flow, 1.0 / 16384.0, 32768, Drag::Stokes(tau), Scheme::Rk4);
    hs.iter()
        .map(|&h| {
            max_error(
                &run(p0.clone(), flow, h, (2.0 / h).round() as usize, Drag::Stokes(tau), scheme),
                &reference,
            )
        })
        .collect()
}

#[test]
fn etd2_stays_second_order_with_added_mass_and_gravity() {
    // The target w = u + tau beta Du/Dt + tau (1 - beta) g is as smooth as u, so ETDRK2 keeps
    // its order (docs/model.md 1.2, 1.7). Fitted over h = 1/128 .. 1/512 like T1.3, with the same
    // band [1.9, 2.1] for the next term of the expansion; in the oscillating cellular flow and
    // within and across the sine flow's switches (kicked).
    let hs = [1.0 / 128.0, 1.0 / 256.0, 1.0 / 512.0];
    let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
    for (beta, tau) in [(0.5, 1.0), (3.0, 0.1), (1.0, 0.3)] {
        let flow = MaxeyRiley::new(cell, tau, beta, [0.0, -1.0]);
        let e = errors(&flow, tau, &hs, 28);
        let p = fitted_order(&hs, &e);
        eprintln!("cellular beta = {beta}, tau = {tau}: ETD2 errors {e:?}, order {p:.3}");
        assert!((1.9..=2.1).contains(&p), "cellular beta {beta} tau {tau}: order {p} ({e:?})");
    }
    let sine = Sine::new(0.3, 1.0, 1.0, Amplitude::Paper);
    let flow = MaxeyRiley::new(sine, 0.3, 3.0, [0.5, -1.0]);
    let e = errors(&flow, 0.3, &hs, 29);
    let p = fitted_order(&hs, &e);
    eprintln!("sine beta = 3, tau = 0.3: ETD2 errors {e:?}, order {p:.3}");
    assert!((1.9..=2.1).contains(&p), "sine: order {p} ({e:?})");
}

#[test]
fn etd4_stays_fourth_order_with_added_mass_and_gravity() {
    // ETD4 relaxes to the same target w (docs/model.md 1.2.1, 1.7), as smooth as u, so its order
    // stays 4: fitted over h = 2/64 .. 2/256 (errors 1e-6 .. 1e-9, far above the reference's
    // 1e-12) with the band [3.8, 4.2] of T1.9; the sine flow's kicks at the switches are exact
    // impulses at step ends, so they cost no order either.
    let hs = [2.0 / 64.0, 2.0 / 128.0, 2.0 / 256.0];
    let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
    for (beta, tau) in [(0.5, 1.0), (3.0, 0.1), (1.0, 0.3)] {
        let flow = MaxeyRiley::new(cell, tau, beta, [0.0, -1.0]);
        let e = errors_of(&flow, tau, &hs, 28, Scheme::Etd4);
        let p = fitted_order(&hs, &e);
        eprintln!("cellular beta = {beta}, tau = {tau}: ETD4 errors {e:?}, order {p:.3}");
        assert!((3.8..=4.2).contains(&p), "cellular beta {beta} tau {tau}: order {p} ({e:?})");
    }
    let sine = Sine::new(0.3, 1.0, 1.0, Amplitude::Paper);
    let flow = MaxeyRiley::new(sine, 0.3, 3.0, [0.5, -1.0]);
    let e = errors_of(&flow, 0.3, &hs, 29, Scheme::Etd4);
    let p = fitted_order(&hs, &e);
    eprintln!("sine beta = 3, tau = 0.3: ETD4 errors {e:?}, order {p:.3}");
    assert!((3.8..=4.2).contains(&p), "sine: order {p} ({e:?})");
    // Stable with the target too: |v| <= max(|v0|, 1.128 max|w|) (T1.11's bound, with
    // max|w| <= 1.025 as in the next test), at h/tau = 1e3 and 1e6.
    let tau = 1e-3;
    let flow = MaxeyRiley::new(cell, tau, 3.0, [0.0, -1.0]);
    let p0 = particles(200, 31);
    let v0 = (0..p0.len()).map(|i| p0.vx[i].hypot(p0.vy[i])).fold(0.0, f64::max);
    for h in [1.0, 1e3] {
        let p = run(p0.clone(), &flow, h, 50, Drag::Stokes(tau), Scheme::Etd4);
        let vmax = (0..p.len()).map(|i| p.vx[i].hypot(p.vy[i])).fold(0.0, f64::max);
        assert!(vmax.is_finite() && vmax <= v0.max(1.128 * 1.025), "h/tau = {}: |v| = {vmax}", h / tau);
    }
}

#[test]
fn the_exponential_schemes_stay_stable_for_any_step_with_the_target() {
    // The target w does not depend on v, so the linear part is -v/tau as before and EXP1 and
    // ETD2 are L-stable (docs/model.md 1.4, T1.5): at h/tau = 1e3 and 1e6, bubbles with gravity
    // in the cellular flow keep |v| below max|w| + |v0|, with max|w| <= U + tau beta U^2 k
    // (1 + b omega / U) + tau |1 - beta| |g| = 1 + 1e-3 * 3 * 2 pi * 1.2 + 2e-3 = 1.025 for
    // tau = 1e-3 (h = 1 and 1e3 are far beyond any accuracy, which is not the point here).
    let cell = Cellular { speed: 1.0, cells: 2, oscillation: 0.1, omega: 2.0, length: 1.0 };
    let tau = 1e-3;
    let flow = MaxeyRiley::new(cell, tau, 3.0, [0.0, -1.0]);
    let p0 = particles(200, 31);
    let v0 = (0..p0.len()).map(|i| p0.vx[i].hypot(p0.vy[i])).fold(0.0, f64::max);
    for h in [1.0, 1e3] {
        for scheme in [Scheme::Exp1, Scheme::Etd2] {
            let p = run(p0.clone(), &flow, h, 50, Drag::Stokes(tau), scheme);
            let vmax = (0..p.len()).map(|i| p.vx[i].hypot(p.vy[i])).fold(0.0, f64::max);
            assert!(vmax.is_finite() && vmax <= 1.025 + v0, "h/tau = {}, {scheme:?}: |v| = {vmax}", h / tau);
        }
    }
}

fn scene(text: &str) -> Scene {
    Scene::from_toml(text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

#[test]
fn the_slow_manifold_start_is_first_order_in_tau() {
    // init = "slow-manifold": v = u + tau ((beta - 1) Du/Dt + (1 - beta) g) at t = 0, written
    // out here from the cellular flow's formulas: a = k (x + b), b' = 0 at t = 0, so
    // Du/Dt = (U^2 k sin a cos a, U^2 k sin(k y) cos(k y)).
    let sc = scene(
        "[particles]\ncount = 300\ninit = \"slow-manifold\"\n[flow]\nkind = \"cellular\"\nspeed = 1.0\n\
         cells = 2\noscillation = 0.1\nomega = 2.0\n[drag]\ntau = 0.05\nbeta = 3.0\n\
         [forces]\ngravity = [0.0, -2.0]\n[run]\nt_end = 1.0\n",
    );
    let sim = Simulation::new(sc).expect("valid");
    let p = sim.particles();
    let (k, tau, beta, g) = (2.0 * std::f64::consts::PI, 0.05, 3.0, [0.0, -2.0]);
    let mut worst: f64 = 0.0;
    for i in 0..p.len() {
        let (a, b) = (k * (p.x[i] + 0.1), k * p.y[i]);
        let u = [a.sin() * b.cos(), -a.cos() * b.sin()];
        let acc = [k * a.sin() * a.cos(), k * b.sin() * b.cos()];
        for c in 0..2 {
            let v = [p.vx[i], p.vy[i]][c];
            worst = worst.max((v - (u[c] + tau * ((beta - 1.0) * acc[c] + (1.0 - beta) * g[c]))).abs());
        }
    }
    // Two evaluations of sines of order-1 arguments (sandstir's own, 1e-15) and a few sums.
    assert!(worst < 1e-13, "slow-manifold start off by {worst:e}");
}

/// Mean |vorticity| of the steady cellular flow at the particles, and its standard error:
/// omega = d u_y/dx - d u_x/dy = -2 U k sin(k x) sin(k y).
fn vorticity(p: &Particles) -> (f64, f64) {
    let k = 2.0 * std::f64::consts::PI;
    let w: Vec<f64> =
        (0..p.len()).map(|i| (2.0 * k * (k * p.x[i]).sin() * (k * p.y[i]).sin()).abs()).collect();
    let n = w.len() as f64;
    let m = w.iter().sum::<f64>() / n;
    let var = w.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

#[test]
fn bubbles_find_the_vortices_and_heavy_grains_the_separatrices() {
    // In the steady cellular flow (omega = 0) bubbles (beta = 3) are pushed up the pressure
    // gradient into the vortex centres, |omega| = 2 U k, and heavy grains (beta = 0) are flung
    // out to the separatrices, omega = 0. Uniform points have <|omega|> = 2 U k (2/pi)^2 =
    // 16/pi = 5.09 (U = 1, k = 2 pi). Without collisions the particles move independently from independent uniform
    // starts, so the sample standard error is the error bar; each mean must sit more than
    // 5 standard errors from the uniform value (a chance of 3e-7 if it did not move). Runs at
    // the scene defaults (automatic dt, ETD2, init "fluid").
    let uniform = 8.0 * 2.0 * std::f64::consts::PI / std::f64::consts::PI.powi(2);
    let mut got = Vec::new();
    for beta in [3.0, 0.0] {
        let mut sim = Simulation::new(scene(&format!(
            "[particles]\ncount = 4000\n[flow]\nkind = \"cellular\"\nspeed = 1.0\ncells = 2\n\
             oscillation = 0.0\nomega = 0.0\n[drag]\ntau = 0.05\nbeta = {beta}\n[run]\nt_end = 10.0\n"
        )))
        .expect("valid");
        sim.run(&mut |_, _| ControlFlow::Continue(())).expect("runs");
        let (m, se) = vorticity(sim.particles());
        eprintln!("beta = {beta}: <|omega|> = {m:.3} +- {se:.3} (uniform {uniform:.3})");
        got.push((m, se));
    }
    let (bubbles, heavy) = (got[0], got[1]);
    assert!(bubbles.0 > uniform + 5.0 * bubbles.1, "bubbles {bubbles:?}");
    assert!(heavy.0 < uniform - 5.0 * heavy.1, "heavy grains {heavy:?}");
}

#[test]
fn heavy_grains_without_gravity_take_the_paths_they_always_took() {
    // beta = 0 and gravity (0, 0) written out, or density_ratio = inf, are the paper's model:
    // the engine flies them with the bare flow, so the run is bit for bit the one without the
    // keys, and a written scene without them has no trace of the new keys.
    let base = "[particles]\ncount = 400\n[flow]\nkind = \"sine\"\n[drag]\ntau = 0.1\n\
                [collisions]\nmodel = \"paper\"\ntau_c = 0.05\nrestitution = 0.8\n[run]\nt_end = 2.0\n";
    let run_it = |text: &str| {
        let mut sim = Simulation::new(scene(text)).expect("valid");
        sim.run(&mut |_, _| ControlFlow::Continue(())).expect("runs");
        sim.particles().clone()
    };
    let reference = run_it(base);
    for extra in ["beta = 0.0\n", "density_ratio = inf\n"] {
        let text = base.replace("tau = 0.1\n", &format!("tau = 0.1\n{extra}"));
        let text = format!("{text}[forces]\ngravity = [0.0, 0.0]\n");
        let p = run_it(&text);
        assert!(p.vx.iter().zip(&reference.vx).all(|(a, b)| a.to_bits() == b.to_bits()), "{extra}");
        assert!(p.x.iter().zip(&reference.x).all(|(a, b)| a.to_bits() == b.to_bits()), "{extra}");
    }
    let written = scene(base).to_toml();
    assert!(
        !written.contains("beta") && !written.contains("forces") && !written.contains("density"),
        "{written}"
    );
}

#[test]
fn a_run_continued_from_a_switch_is_bit_identical() {
    // The kick of a switch that ends a step belongs to that step, so a run stopped there and
    // continued from its state (what resume does) neither repeats nor loses it: the bundled
    // settling scene (sine flow, added mass, gravity, collisions), stopped at t = T/2 and at a
    // step between switches, continued to t = 1.5 T, against the run without a stop.
    let mut sc = sandstir::scene::bundled("maxey-riley/settling").expect("bundled");
    sc.particles.count = 500;
    sc.run.t_end = 1.5;
    let steps = |sim: &mut Simulation, n: u64| {
        sim.run_steps(n, &mut |_, _| ControlFlow::Continue(())).expect("runs");
    };
    let mut whole = Simulation::new(sc.clone()).expect("valid");
    let total = whole.plan().steps;
    steps(&mut whole, total);
    let per_half = (0.5 / whole.plan().dt).round() as u64;
    for stop in [per_half, per_half + 7] {
        let mut first = Simulation::new(sc.clone()).expect("valid");
        steps(&mut first, stop);
        let mut rest = Simulation::with_state(sc.clone(), first.particles().clone(), stop).expect("valid");
        steps(&mut rest, total - stop);
        let (a, b) = (whole.particles(), rest.particles());
        for (u, v) in [(&a.x, &b.x), (&a.y, &b.y), (&a.vx, &b.vx), (&a.vy, &b.vy)] {
            assert!(u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits()), "stopped at step {stop}");
        }
    }
}

#[test]
fn bad_forces_are_refused_with_the_field_named() {
    let cases = [
        ("[drag]\nbeta = 3.5\n", "drag.beta"),
        ("[drag]\nbeta = -0.1\n", "drag.beta"),
        ("[drag]\nbeta = 1.0\ndensity_ratio = 2.0\n", "not both"),
        ("[drag]\ndensity_ratio = -1.0\n", "drag.density_ratio"),
        ("[drag]\ntau = inf\nbeta = 1.0\n", "drag.beta"),
        ("[forces]\ngravity = [0.0, nan]\n", "forces.gravity[1]"),
        ("[particles]\ninit = \"slow-manifold\"\n[drag]\ntau = inf\n", "particles.init"),
        ("[forces]\ngravty = [0.0, 1.0]\n", "gravty"),
        ("[drag]\ntau = inf\n[forces]\ngravity = [0.0, -1e300]\n", "forces.gravity"),
    ];
    for (text, needle) in cases {
        let e = Scene::from_toml(text).expect_err(text).to_string();
        assert!(e.contains(needle), "{text}: {e}");
    }
    // A force or flow off by orders of magnitude asks for an automatic dt so small that the run
    // could never end: refused with what set dt, not started.
    for text in [
        "[flow]\nkind = \"cellular\"\n[forces]\ngravity = [1e140, 0.0]\n",
        "[flow]\nkind = \"cellular\"\n[drag]\ntau = 1e300\nbeta = 3.0\n",
        "[flow]\nkind = \"sine\"\nalpha = 1e300\n",
    ] {
        let e = sandstir::sim::plan_of(&scene(text)).expect_err(text).to_string();
        assert!(e.contains("run.t_end") && e.contains("2^53"), "{text}: {e}");
    }
    // beta from the density ratio: 3 / (1 + 2 r).
    let s = scene("[drag]\ndensity_ratio = 1.0\n");
    assert_eq!(s.drag.added_mass(), 1.0);
    assert_eq!(scene("[drag]\ndensity_ratio = 0.0\n").drag.added_mass(), 3.0);
}
