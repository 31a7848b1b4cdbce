//! Hard cases (issue 6): scenes at the edges of the model where a simulator typically breaks:
//! inelastic collapse into dense clusters, stiff drag, huge flow amplitudes, degenerate sizes,
//! very long runs. For each, the run either completes with every invariant holding or stops with
//! a typed error that says what to change. The table in docs/robustness.md lists them.
//!
//! Invariants checked along the way (`check_state`): positions finite and inside [0, L),
//! velocities finite, collision counters consistent. Where the physics gives an exact law, the
//! test checks it: momentum changes only through drag, and the energy bookkeeping (flight
//! change minus collisional dissipation) closes to round-off.

#[path = "common/mod.rs"]
mod common;

use common::*;
use sandstir::Error;
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::{Amplitude, Sine};
use sandstir::sim::{DiagnosticKind, Simulation};

use std::ops::ControlFlow;

fn sim_of(text: &str, overrides: &[(&str, &str)]) -> Simulation {
    Simulation::new(scene(text, overrides).expect("valid scene")).expect("plans")
}

/// Positions finite and in [0, L), velocities finite, counters consistent.
fn check_state(sim: &Simulation, what: &str) {
    let p = sim.particles();
    let l = p.length;
    for (i, (&x, &y)) in p.x.iter().zip(&p.y).enumerate() {
        assert!(x.is_finite() && (0.0..l).contains(&x), "{what}: x[{i}] = {x} outside [0, {l})");
        assert!(y.is_finite() && (0.0..l).contains(&y), "{what}: y[{i}] = {y} outside [0, {l})");
    }
    for (i, v) in p.vx.iter().chain(&p.vy).enumerate() {
        assert!(v.is_finite(), "{what}: velocity component {i} = {v}");
    }
    let t = sim.totals();
    assert!(t.dissipated.is_finite() && t.dissipated >= 0.0, "{what}: dissipated = {}", t.dissipated);
    assert!(t.collisions + t.lonely + t.still <= t.initiations.max(t.collisions), "{what}: {t:?}");
}

/// Runs `steps` steps, checking the state every `every` steps.
fn run_checked(sim: &mut Simulation, steps: u64, every: u64, what: &str) {
    let mut k = 0;
    while k < steps {
        let m = every.min(steps - k);
        sim.run_steps(m, &mut |_, _| ControlFlow::Continue(())).unwrap_or_else(|e| panic!("{what}: {e}"));
        check_state(sim, what);
        k += m;
    }
}

/// The figure-3c flow and drag (heavy grains, St = tau/tau_f >> 1) with the paper's
/// collisions at r = 0.1, much more often than in the paper (tau_c = 0.02 against 0.1).
const COLLAPSE: &str = r#"
[particles]
count = 10000
[flow]
kind = "sine"
alpha = 0.5
period = 1.0
[drag]
tau = 10.0
[collisions]
model = "paper"
tau_c = 0.02
restitution = 0.1
[run]
t_end = 100.0
"#;

/// Candidate partners examined per initiation over `steps` steps, and the largest stencil met.
fn work_per_initiation(sim: &mut Simulation, steps: u64) -> (f64, u64) {
    let (mut cand, mut init, mut crowd) = (0u64, 0u64, 0u64);
    for _ in 0..steps {
        let st = sim.step().expect("step");
        cand += st.candidates;
        init += st.initiations;
        crowd = crowd.max(st.max_crowd);
    }
    (cand as f64 / init.max(1) as f64, crowd)
}

/// Kinetic energy sum |v|^2/2 by compensated summation (order independent to ~1e-16).
fn kinetic_exact(p: &sandstir::particles::Particles) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for (a, b) in p.vx.iter().zip(&p.vy) {
        let v = 0.5 * (a * a + b * b);
        let t = s + v;
        c += if s.abs() >= v.abs() { (s - t) + v } else { (v - t) + s };
        s = t;
    }
    s + c
}

/// One engine step against its two halves done by hand: the free flight alone (on a copy, by
/// the public `advance`) must change the kinetic energy by exactly what the engine's step did
/// less the collisions' reported dissipation. Tolerance: both sides sum N terms of size
/// K/N; after compensated summation the residual is the rounding of the collision updates,
/// about 1e-16 K per collision, so 1e-12 K holds with a wide margin for ~1e3 collisions.
fn check_bookkeeping<F: sandstir::flow::Flow>(sim: &mut Simulation, flow: &F, drag: Drag, what: &str) {
    let dt = sim.plan().dt;
    let t0 = sim.time();
    let mut flown = sim.particles().clone();
    advance(&mut flown, flow, t0, dt, drag, Scheme::Etd2, true);
    let k_flight = kinetic_exact(&flown);
    let st = sim.step().expect("step");
    let k_after = kinetic_exact(sim.particles());
    let miss = (k_flight - st.dissipated - k_after).abs();
    assert!(miss <= 1e-12 * k_flight.max(1e-300), "{what}: bookkeeping misses by {miss:e} of {k_flight:e}");
}

/// Inelastic collapse, r = 0.1, N = 1e4, with and without the TC guard: clusters form (D far
/// above the null), every state stays valid, the energy bookkeeping closes in the clustered
/// state, and the collision work per initiation stays within a small factor of the homogeneous
/// state's (no neighbour search that grows with the cluster's density).
#[test]
fn collapse_r01_n1e4_clusters_with_and_without_tc() {
    let flow = Sine::new(0.5, 1.0, 1.0, Amplitude::Paper);
    for tc in [None, Some("1e-3")] {
        let mut ov = vec![];
        if let Some(tc) = tc {
            ov.push(("collisions.tc", tc));
        }
        let what = format!("collapse N = 1e4, tc = {tc:?}");
        let mut sim = sim_of(COLLAPSE, &ov);
        let (w0, _) = work_per_initiation(&mut sim, 50);
        run_checked(&mut sim, 8000, 500, &what);
        let d = sim.dispersion().expect("D");
        // Null: E[D] = 1, sd = sqrt(2/(M - 1)) = 0.032 for M = 2000 boxes; 2 is 30 sd above.
        assert!(d.d > 2.0, "{what}: D = {} (no clusters formed)", d.d);
        for _ in 0..5 {
            check_bookkeeping(&mut sim, &flow, Drag::Stokes(10.0), &what);
        }
        let (w1, crowd) = work_per_initiation(&mut sim, 100);
        check_state(&sim, &what);
        // No quadratic search in the clusters: with the second index level (sub-cells of side
        // > R in crowded cells) the work per initiation was 1.3-1.7x the homogeneous state's
        // here; without it, 10-50x (300-1600 candidates). 4x separates the two behaviours with
        // a wide margin either side.
        assert!(w1 <= 4.0 * w0, "{what}: {w1} candidates per initiation (homogeneous {w0}), crowd {crowd}");
        if tc.is_some() {
            assert!(sim.totals().tc_elastic > 0, "{what}: the TC guard never acted");
        }
        eprintln!(
            "{what}: D = {:.1}, candidates per initiation {w0:.1} (homogeneous) -> {w1:.1} (clustered), largest stencil {crowd}",
            d.d
        );
    }
}

/// The same at N = 1e5 (a shorter run: clusters are forming, not yet formed).
#[test]
fn collapse_r01_n1e5_stays_valid() {
    let mut sim = sim_of(COLLAPSE, &[("particles.count", "100000")]);
    run_checked(&mut sim, 2000, 500, "collapse N = 1e5");
    let d = sim.dispersion().expect("D");
    // M = 20000 boxes: null sd = 0.01; 1.1 is 10 sd above.
    assert!(d.d > 1.1, "D = {}", d.d);
    let (w, crowd) = work_per_initiation(&mut sim, 20);
    eprintln!("collapse N = 1e5: D = {:.2}, candidates per initiation {w:.1}, largest stencil {crowd}", d.d);
}

/// All particles start at one point. With the fluid's velocity there, every velocity is the
/// same: nothing can collide (the weights |g| are all 0), and the run says so (velocity
/// collapse) instead of dividing by zero. With Maxwellian velocities, they collide and spread;
/// the crowding diagnostic fires; with on_collapse = "stop" the run ends with the typed error.
#[test]
fn all_particles_at_one_point() {
    let n = 10_000;
    let text = COLLAPSE.replace("count = 10000", "count = 10000\ninit = \"maxwell\"");
    for model in ["paper", "hard-disk", "maxwell"] {
        for same_velocity in [true, false] {
            let what = format!("{model}, one point, same velocity = {same_velocity}");
            let ov = [("collisions.model", model)];
            let mut sim = sim_of(&text, &ov);
            let v = if same_velocity {
                (vec![0.3; n], vec![-0.2; n])
            } else {
                (sim.particles().vx.clone(), sim.particles().vy.clone())
            };
            sim.set_state(vec![0.5; n], vec![0.5; n], v.0, v.1).expect("state");
            run_checked(&mut sim, 200, 50, &what);
            let kinds: Vec<_> = sim.diagnostics().iter().map(|d| d.kind).collect();
            if same_velocity {
                // Same point, same velocity, same fluid velocity: they stay identical, and no
                // collision changes anything (Maxwell molecules do collide, with g = 0).
                let p = sim.particles();
                assert!(p.vx.iter().all(|&v| v == p.vx[0]) && p.vy.iter().all(|&v| v == p.vy[0]), "{what}");
                if model != "maxwell" {
                    assert_eq!(sim.totals().collisions, 0, "{what}");
                }
                if model == "paper" {
                    assert!(kinds.contains(&DiagnosticKind::VelocityCollapse), "{what}: {kinds:?}");
                }
            } else {
                assert!(sim.totals().collisions > 0, "{what}");
                if model == "paper" {
                    assert!(kinds.contains(&DiagnosticKind::Crowding), "{what}: {kinds:?}");
                }
            }
        }
    }
    let mut sim = sim_of(&text, &[("collisions.on_collapse", "stop")]);
    let (vx, vy) = (sim.particles().vx.clone(), sim.particles().vy.clone());
    sim.set_state(vec![0.5; n], vec![0.5; n], vx, vy).expect("state");
    let err = sim.run(&mut |_, _| ControlFlow::Continue(())).expect_err("stops on crowding");
    assert!(matches!(err, Error::Collapse { .. }), "{err}");
    assert!(err.to_string().contains("on_collapse"), "{err}");
    check_state(&sim, "stopped on collapse");
}

/// Stiff drag, h/tau = 1e3 and 1e6, with the exponential schemes: stable, velocities stay
/// within the fluid's speed range (ETD2's update is a convex combination of v_n and fluid
/// velocities plus an O(h) correction bounded by the fluid's speed), positions in the box. The
/// explicit schemes are refused with an error naming run.dt, since they are unstable there.
#[test]
fn stiff_drag_is_stable_or_refused() {
    let base = "[particles]\ncount = 2000\n[flow]\nkind = \"sine\"\nalpha = 10.0\nperiod = 10.0\n[drag]\ntau = 1e-3\n[run]\nt_end = 20.0\ndt = 1.0\n";
    // U = 2 pi alpha L / T = 2 pi for the paper's amplitude.
    let u_max = 2.0 * std::f64::consts::PI;
    for (tau, h_over_tau) in [("1e-3", 1e3), ("1e-6", 1e6)] {
        for scheme in ["etd2", "exp1"] {
            let what = format!("h/tau = {h_over_tau:e}, {scheme}");
            let mut sim = sim_of(base, &[("drag.tau", tau), ("drag.scheme", scheme)]);
            assert_eq!(sim.plan().dt, 1.0, "{what}");
            run_checked(&mut sim, 20, 1, &what);
            let p = sim.particles();
            let vmax = p.vx.iter().zip(&p.vy).map(|(a, b)| a.hypot(*b)).fold(0.0, f64::max);
            // |u| <= U everywhere; ETD2 adds (1 - phi) (u_{n+1} - u_n) terms, each below U.
            assert!(vmax <= 1.5 * u_max, "{what}: |v| = {vmax}");
        }
        for scheme in ["rk4", "euler"] {
            let err =
                Simulation::new(scene(base, &[("drag.tau", tau), ("drag.scheme", scheme)]).expect("scene"))
                    .expect_err("explicit scheme refused at h/tau >> 1");
            assert!(err.to_string().contains("run.dt"), "{scheme}: {err}");
        }
    }
}

/// Tracers (tau = 0) hold no velocity; no drag (tau = inf) conserves momentum exactly in any
/// flow without collisions and to rounding with them.
#[test]
fn tracers_and_no_drag() {
    let base = "[particles]\ncount = 3000\ninit = \"maxwell\"\n[flow]\nkind = \"sine\"\nalpha = 10.0\nperiod = 10.0\n[drag]\ntau = 0\n[run]\nt_end = 5.0\n";
    let mut sim = sim_of(base, &[("particles.init", "fluid")]);
    run_checked(&mut sim, 500, 100, "tracers");
    assert!(sim.particles().vx.is_empty() && sim.particles().vy.is_empty());
    let mut sim = sim_of(base, &[("drag.tau", "inf")]);
    let v0 = (sim.particles().vx.clone(), sim.particles().vy.clone());
    run_checked(&mut sim, 500, 100, "no drag, no collisions");
    // Ballistic: velocities untouched, bit for bit (slots are not reordered without collisions).
    assert_eq!(sim.particles().vx, v0.0);
    assert_eq!(sim.particles().vy, v0.1);
    let mut sim = sim_of(
        base,
        &[
            ("drag.tau", "inf"),
            ("collisions.model", "paper"),
            ("collisions.tau_c", "0.05"),
            ("collisions.restitution", "0.3"),
        ],
    );
    let m0 = momentum_exact(sim.particles());
    run_checked(&mut sim, 1000, 100, "no drag, collisions");
    let m1 = momentum_exact(sim.particles());
    // ~3e4 collisions, each rounding the momentum by ~2e-16 |v|: < 1e-11 in all.
    assert!((m1[0] - m0[0]).abs() < 1e-11 && (m1[1] - m0[1]).abs() < 1e-11, "{m0:?} -> {m1:?}");
    assert!(sim.totals().collisions > 10_000);
}

/// A flow amplitude at which a particle crosses the box a hundred times in one step: positions
/// stay in [0, L) and finite. For tracers the sine flow is a steady shear over each half
/// period, so one step of h equals two of h/2 (up to the rounding of coordinates of size 100 L,
/// ~1e-13 after wrapping).
#[test]
fn huge_flow_amplitude() {
    // U = 2 pi alpha L / T = 2 pi 1000; dt = 100 / U: a hundred box lengths per step.
    let u = 2.0 * std::f64::consts::PI * 1000.0;
    let dt = format!("{}", 100.0 / u);
    let half = format!("{}", 50.0 / u);
    let base = "[particles]\ncount = 1000\n[flow]\nkind = \"sine\"\nalpha = 1000.0\nperiod = 1.0\n[drag]\ntau = 0\n[run]\nt_end = 0.1\n";
    let mut a = sim_of(base, &[("run.dt", &dt)]);
    let mut b = sim_of(base, &[("run.dt", &half)]);
    a.step().expect("step");
    b.step().expect("step");
    b.step().expect("step");
    check_state(&a, "huge amplitude, one step");
    let err = a.particles().x.iter().zip(&b.particles().x).map(|(p, q)| {
        let d = (p - q).abs();
        d.min(1.0 - d)
    });
    let worst = err.fold(0.0, f64::max);
    assert!(worst < 1e-10, "one step vs two half steps: {worst:e}");
    for tau in ["1.0", "inf"] {
        let mut sim = sim_of(base, &[("run.dt", &dt), ("drag.tau", tau)]);
        run_checked(&mut sim, 50, 1, &format!("huge amplitude, tau = {tau}"));
    }
}

/// r = 0 (perfectly sticky: the normal relative velocity is removed) and r = 1 (elastic:
/// nothing is dissipated, kinetic energy conserved without drag).
#[test]
fn restitution_zero_and_one() {
    let base = "[particles]\ncount = 2000\ninit = \"maxwell\"\n[flow]\nkind = \"still\"\n[drag]\ntau = inf\n\
                [collisions]\nmodel = \"paper\"\ntau_c = 0.1\nrestitution = 1.0\n[run]\nt_end = 5.0\n";
    for model in ["paper", "hard-disk", "maxwell"] {
        let mut sim = sim_of(base, &[("collisions.model", model)]);
        let k0 = kinetic_exact(sim.particles());
        run_checked(&mut sim, 500, 100, &format!("{model}, r = 1"));
        assert_eq!(sim.totals().dissipated, 0.0, "{model}");
        let k1 = kinetic_exact(sim.particles());
        // ~1e4 collisions, each rounding |v|^2 by ~4e-16 of itself: 1e-11 relative is safe.
        assert!((k1 - k0).abs() < 1e-11 * k0, "{model}: K {k0} -> {k1}");
        let mut sim = sim_of(base, &[("collisions.model", model), ("collisions.restitution", "0")]);
        let k0 = kinetic_exact(sim.particles());
        run_checked(&mut sim, 500, 100, &format!("{model}, r = 0"));
        let k1 = kinetic_exact(sim.particles());
        let diss = sim.totals().dissipated;
        assert!(diss > 0.0 && (k0 - k1 - diss).abs() < 1e-11 * k0, "{model}: {k0} - {k1} vs {diss}");
    }
}

/// One and two particles, with every collision model: the run completes (one particle has no
/// partner; two collide when neighbours).
#[test]
fn one_and_two_particles() {
    let base = "[particles]\ncount = 1\ninit = \"maxwell\"\n[flow]\nkind = \"sine\"\nalpha = 10.0\nperiod = 10.0\n[drag]\ntau = 1.0\n\
                [collisions]\nmodel = \"paper\"\ntau_c = 0.1\nrestitution = 0.5\n[run]\nt_end = 10.0\n\
                [analysis]\nper_box = 1\n";
    // per_box must not exceed N (the default 5 is refused for N < 5, naming analysis.per_box).
    let err = scene(base, &[("analysis.per_box", "5")]).expect_err("per_box > N");
    assert!(err.to_string().contains("analysis.per_box"), "{err}");
    for count in ["1", "2"] {
        for model in ["paper", "hard-disk", "maxwell"] {
            let what = format!("N = {count}, {model}");
            let mut ov = vec![("particles.count", count), ("collisions.model", model)];
            if model == "hard-disk" {
                // One particle with its mean removed has T = 0: the hard-disk rate needs a
                // reference temperature (without it the error says exactly that).
                ov.push(("collisions.reference_temperature", "1"));
            }
            let mut sim = sim_of(base, &ov);
            let steps = sim.plan().steps;
            run_checked(&mut sim, steps, steps / 10, &what);
            if count == "1" {
                assert_eq!(sim.totals().collisions, 0, "{what}");
            }
            // One particle makes one box: D = 0/0 is undefined and recorded as NaN (documented
            // in docs/robustness.md); from two particles on it is a number.
            if count == "2" {
                assert!(sim.series().dispersion.iter().all(|d| d.is_finite()), "{what}");
            } else {
                assert!(sim.series().dispersion.iter().all(|d| d.is_nan()), "{what}");
            }
            assert!(sim.series().energy.iter().all(|e| e.is_finite()), "{what}");
        }
    }
}

/// A collision time shorter than the time step: refused for the paper's scheme (the collision
/// probability per step dt/(2 tau_c) would exceed 1) and for the rate-based models (nu dt too
/// large), with errors that name run.dt and say what to use.
#[test]
fn collision_time_shorter_than_dt_is_refused() {
    let base = "[particles]\ncount = 100\ninit = \"maxwell\"\n[flow]\nkind = \"still\"\n[drag]\ntau = 1.0\n\
                [collisions]\nmodel = \"paper\"\ntau_c = 0.01\n[run]\nt_end = 1.0\ndt = 0.1\n";
    for model in ["paper", "hard-disk", "maxwell"] {
        let err = Simulation::new(scene(base, &[("collisions.model", model)]).expect("scene"))
            .expect_err("dt > tau_c refused");
        assert!(matches!(err, Error::TimeStep { .. }), "{model}: {err}");
        assert!(err.to_string().contains("run.dt = 0.1"), "{model}: {err}");
    }
}

/// A dt that does not divide the flow's half period: the flight is split at the switch, so
/// tracers (exact piecewise shear) land where a dt that divides it takes them.
#[test]
fn dt_not_dividing_the_half_period() {
    let base = "[particles]\ncount = 1000\n[flow]\nkind = \"sine\"\nalpha = 0.5\nperiod = 1.0\n[drag]\ntau = 0\n[run]\nt_end = 3.0\n";
    let mut a = sim_of(base, &[("run.dt", "0.3")]);
    let mut b = sim_of(base, &[("run.dt", "0.1")]);
    a.run_steps(10, &mut |_, _| ControlFlow::Continue(())).expect("run");
    b.run_steps(30, &mut |_, _| ControlFlow::Continue(())).expect("run");
    assert_eq!(a.time(), 3.0);
    // Each half period is the shear x += (T/2) U sin(2 pi y) with U = pi (alpha = 0.5): its
    // Jacobian has norm <= 1 + (T/2) U 2 pi = 1 + pi^2 < 11, so a rounding of ~1.1e-16 made in
    // any of the 30 steps grows by at most 11^6 = 1.8e6 by t = 3: worst case 30 * 1.1e-16 *
    // 1.8e6 = 6e-9. A flight that ignored the switch would be off by O(0.1).
    let worst = a
        .particles()
        .x
        .iter()
        .zip(&b.particles().x)
        .chain(a.particles().y.iter().zip(&b.particles().y))
        .map(|(p, q)| {
            let d = (p - q).abs();
            d.min(1.0 - d)
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-8, "dt = 0.3 vs 0.1: {worst:e}");
    // Inertial particles and collisions: valid with the off-grid dt too.
    let mut sim = sim_of(
        base,
        &[
            ("run.dt", "0.003"),
            ("drag.tau", "0.5"),
            ("collisions.model", "paper"),
            ("collisions.tau_c", "0.1"),
            ("collisions.restitution", "0.5"),
        ],
    );
    run_checked(&mut sim, 1000, 100, "off-grid dt with collisions");
}

/// 1e7 steps of two particles that collide elastically in a still fluid without drag: time is
/// step * dt exactly, and energy and momentum do not drift (each collision rounds them by
/// ~2e-16 relative; 2.5e5 collisions accumulate at most 1e-10 even if every rounding had the
/// same sign).
#[test]
fn ten_million_steps_without_drift() {
    let text = "[particles]\ncount = 2\ninit = \"maxwell\"\n[flow]\nkind = \"still\"\n[drag]\ntau = inf\n\
                [collisions]\nmodel = \"paper\"\ntau_c = 1.0\nradius = 1.0\nrestitution = 1.0\n[run]\nt_end = 5e5\ndt = 0.05\n\
                [output]\nevery = 5e4\n[analysis]\nper_box = 1\n";
    let mut sim = sim_of(text, &[]);
    assert_eq!(sim.plan().steps, 10_000_000);
    let k0 = kinetic_exact(sim.particles());
    let m0 = momentum_exact(sim.particles());
    sim.run(&mut |_, _| ControlFlow::Continue(())).expect("run");
    assert_eq!(sim.step_index(), 10_000_000);
    assert_eq!(sim.time(), 10_000_000.0 * 0.05);
    let k1 = kinetic_exact(sim.particles());
    let m1 = momentum_exact(sim.particles());
    assert!(sim.totals().collisions > 200_000, "{:?}", sim.totals());
    assert!((k1 - k0).abs() < 1e-10 * k0, "K {k0} -> {k1}");
    let scale = k0.sqrt();
    assert!(
        (m1[0] - m0[0]).abs() < 1e-10 * scale && (m1[1] - m0[1]).abs() < 1e-10 * scale,
        "{m0:?} -> {m1:?}"
    );
    check_state(&sim, "1e7 steps");
}

/// Extreme but valid parameter sets, drawn at random: every scene that validates builds (or is
/// refused with a typed error before running) and keeps the invariants over a few steps; a
/// scene that fails to build must fail with a message, never a panic.
mod extreme_scenes {
    use super::*;
    use proptest::prelude::*;

    /// Values spanning many decades, with the special ones (0 and inf where they mean
    /// something) mixed in.
    fn decades(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
        (lo.log10()..hi.log10()).prop_map(|e| 10f64.powf(e))
    }

    fn tau() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("0".to_string()),
            Just("inf".to_string()),
            decades(1e-9, 1e6).prop_map(|v| format!("{v:e}"))
        ]
    }

    fn flow() -> impl Strategy<Value = String> {
        prop_oneof![
            (decades(1e-6, 1e3), decades(1e-3, 1e3), prop_oneof![Just("paper"), Just("displacement")])
                .prop_map(|(a, t, amp)| format!(
                    "kind = \"sine\"\nalpha = {a:e}\nperiod = {t:e}\namplitude = \"{amp}\"\n"
                )),
            (
                decades(1e-6, 1e3),
                prop_oneof![Just(2usize), Just(4), Just(8)],
                decades(1e-6, 0.5),
                decades(1e-3, 1e3)
            )
                .prop_map(|(u, c, b, w)| format!(
                    "kind = \"cellular\"\nspeed = {u:e}\ncells = {c}\noscillation = {b:e}\nomega = {w:e}\n"
                )),
            Just("kind = \"still\"\n".to_string()),
            (-1e3..1e3f64, -1e3..1e3f64)
                .prop_map(|(a, b)| format!("kind = \"uniform\"\nvelocity = [{a:e}, {b:e}]\n")),
        ]
    }

    fn collisions() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("model = \"none\"\n".to_string()),
            (
                prop_oneof![Just("paper"), Just("hard-disk"), Just("maxwell")],
                decades(1e-4, 1e4),
                0.0..=1.0f64,
                prop_oneof![Just(""), Just("tc = 1e-3\n"), Just("on_collapse = \"stop\"\n")],
                prop_oneof![Just("hard-disk"), Just("isotropic")],
            )
                .prop_map(|(m, tc, r, extra, normal)| format!(
                    "model = \"{m}\"\ntau_c = {tc:e}\nrestitution = {r}\nnormal = \"{normal}\"\n{extra}"
                )),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        #[test]
        fn valid_extreme_scenes_keep_the_invariants(
            count in 5usize..400,
            length in decades(1e-3, 1e3),
            init in prop_oneof![Just("fluid"), Just("rest"), Just("maxwell")],
            temperature in decades(1e-6, 1e6),
            flow in flow(),
            tau in tau(),
            scheme in prop_oneof![Just("etd2"), Just("exp1"), Just("rk4"), Just("euler")],
            coll in collisions(),
            dt in prop_oneof![Just("\"auto\"".to_string()), decades(1e-6, 10.0).prop_map(|v| format!("{v:e}"))],
            seed in 0u64..1000,
        ) {
            let text = format!(
                "[box]\nlength = {length:e}\n[particles]\ncount = {count}\ninit = \"{init}\"\ntemperature = {temperature:e}\n\
                 [flow]\n{flow}[drag]\ntau = {tau}\nscheme = \"{scheme}\"\n[collisions]\n{coll}\
                 [run]\nt_end = 1e3\ndt = {dt}\nseed = {seed}\n"
            );
            let scene = match scene(&text, &[]) {
                Ok(s) => s,
                // Invalid combinations (collisions for tracers, say) are refused with a message.
                Err(e) => { prop_assert!(!e.to_string().is_empty()); return Ok(()); }
            };
            let mut sim = match Simulation::new(scene) {
                Ok(s) => s,
                Err(e) => {
                    // Refused before running: a time step past a scheme's limit, and so on.
                    prop_assert!(matches!(e, Error::TimeStep { .. } | Error::Inconsistent(_) | Error::Parameter { .. }), "{e}\n{text}");
                    return Ok(());
                }
            };
            for _ in 0..5 {
                match sim.step() {
                    Ok(_) => {}
                    Err(e) => { prop_assert!(matches!(e, Error::Collapse { .. }), "{e}\n{text}"); break; }
                }
            }
            let p = sim.particles();
            let l = p.length;
            for (&x, &y) in p.x.iter().zip(&p.y) {
                prop_assert!(x.is_finite() && y.is_finite() && (0.0..l).contains(&x) && (0.0..l).contains(&y), "({x}, {y}) outside [0, {l})\n{text}");
            }
            for v in p.vx.iter().chain(&p.vy) {
                prop_assert!(v.is_finite(), "velocity {v}\n{text}");
            }
            prop_assert!(sim.energy().is_finite(), "E = {}\n{text}", sim.energy());
        }
    }
}
