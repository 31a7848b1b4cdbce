//! The engine end to end: scenes, determinism across thread counts, bookkeeping, and the
//! closed-form driven test of docs/model.md 6.2.

#[path = "common/mod.rs"]
mod common;

use common::*;
use sandstir::Error;
use sandstir::collide::fixed_rate::{FixedRate, FixedRateParams};
use sandstir::collide::{Normal, Restitution};
use sandstir::flight::{Drag, Scheme, advance};
use sandstir::flow::{Amplitude, Sine};
use sandstir::scene::{Scene, apply_override, parse_toml};
use sandstir::sim::Simulation;
use std::ops::ControlFlow;

const PAPER_1C: &str = r#"
description = "Figure 1c: r = 0.6, tau_c << tau_f"
[particles]
count = 500
[flow]
kind = "sine"
alpha = 10.0
period = 10.0
[drag]
tau = 0.1
[collisions]
model = "paper"
tau_c = 0.01
restitution = 0.6
[run]
t_end = 1.0
"#;

fn run_in_pool(threads: usize, sc: &Scene, steps: u64) -> Simulation {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    pool.install(|| {
        let mut sim = Simulation::new(sc.clone()).expect("valid scene");
        sim.run_steps(steps, &mut |_, _| ControlFlow::Continue(())).expect("run");
        sim
    })
}

/// Same scene and seed: bit-identical state for 1, 2 and 4 threads. N = 40000 is above every
/// parallel threshold, so flight, sort, collisions and box counting all run on the pool.
#[test]
fn bit_identical_for_any_thread_count() {
    let cases = [
        (PAPER_1C, vec![("particles.count", "40000")]),
        (
            PAPER_1C,
            vec![
                ("particles.count", "40000"),
                ("collisions.model", "hard-disk"),
                ("collisions.restitution", "0.8"),
            ],
        ),
        (PAPER_1C, vec![("particles.count", "40000"), ("collisions.model", "maxwell")]),
        (PAPER_1C, vec![("particles.count", "40000"), ("flow.kind", "cellular"), ("flow.alpha", "")]),
        (
            PAPER_1C,
            vec![
                ("particles.count", "40000"),
                ("drag.tau", "0"),
                ("collisions.model", "none"),
                ("collisions.tau_c", ""),
                ("collisions.restitution", ""),
            ],
        ),
    ];
    for (text, ov) in cases {
        let mut t = parse_toml(text).expect("toml");
        for (k, v) in &ov {
            if v.is_empty() {
                // Remove a key that the overridden variant does not have.
                let (sec, key) = k.split_once('.').expect("dotted");
                t[sec].as_table_mut().expect("table").remove(key);
            } else {
                apply_override(&mut t, k, v).expect("override");
            }
        }
        if ov.iter().any(|(k, v)| *k == "collisions.model" && *v == "hard-disk") {
            t["collisions"]
                .as_table_mut()
                .expect("table")
                .insert("reference_temperature".into(), toml::Value::Float(1.0));
        }
        if ov.iter().any(|(k, _)| *k == "flow.kind") {
            t["flow"].as_table_mut().expect("table").remove("period");
        }
        let sc = Scene::from_table(t).expect("scene");
        let reference = run_in_pool(1, &sc, 30);
        for threads in [2, 4] {
            let other = run_in_pool(threads, &sc, 30);
            assert_eq!(reference.particles(), other.particles(), "{ov:?}: {threads} threads differ");
            assert_eq!(reference.totals(), other.totals());
            assert_eq!(reference.series(), other.series());
        }
        // A different seed gives a different state (the comparison above can fail).
        let mut t2 = Scene::clone(&sc);
        t2.run.seed += 1;
        assert_ne!(reference.particles(), run_in_pool(2, &t2, 30).particles());
    }
}

/// docs/model.md 6.1 bookkeeping: the kinetic energy removed by each collision step equals the
/// sum of (1 - r^2)/4 (g.n)^2 over its collisions, to round-off (relative 1e-12 of the total
/// kinetic energy, which is what the subtraction of two sums of N terms can resolve).
#[test]
fn collision_energy_bookkeeping_closes() {
    let n = 5000;
    let mut p = maxwellian(n, 1.0, 3);
    let flow = Sine::new(10.0, 10.0, 1.0, Amplitude::Paper);
    let params = FixedRateParams {
        tau_c: 0.01,
        radius: 0.02,
        restitution: Restitution { r: 0.6, tc: None },
        normal: Normal::UniformImpact,
    };
    let mut fr = FixedRate::new(params, 1.0, n);
    let dt = 5e-4;
    let mut total = 0.0;
    for s in 0..400u64 {
        let t = s as f64 * dt;
        advance(&mut p, &flow, t, dt, Drag::Stokes(0.1), Scheme::Etd2, true);
        let before = kinetic(&p);
        let m0 = momentum_exact(&p);
        let st = fr.step(&mut p, dt, t + dt, s, 8);
        let after = kinetic(&p);
        assert!((before - after - st.dissipated).abs() < 1e-12 * before, "step {s}");
        // Each collision rounds v_i - k n and v_j + k n once: about 2e-16 |v| of momentum per
        // collision, some 1e-14 over a step's hundred collisions; 1e-12 leaves room.
        let m1 = momentum_exact(&p);
        assert!((m1[0] - m0[0]).abs() < 1e-12 && (m1[1] - m0[1]).abs() < 1e-12, "{m0:?} -> {m1:?}");
        total += st.dissipated;
    }
    assert!(total > 0.0, "collisions happened and dissipated energy");
}

/// docs/model.md 6.2: in a uniform flow U0 the mean velocity relaxes as U0 + (<v>(0) - U0) e^{-t/tau}
/// exactly, collisions or not (they conserve momentum; EXP1/ETD2 are exact for uniform u).
#[test]
fn uniform_flow_momentum_law() {
    let sc = scene(
        "[flow]\nkind = \"uniform\"\nvelocity = [0.3, -0.7]\n[drag]\ntau = 0.5\n[particles]\ncount = 3000\ninit = \"maxwell\"\n\
         [collisions]\nmodel = \"paper\"\ntau_c = 0.05\nrestitution = 0.5\n[run]\nt_end = 2.0\n",
        &[],
    )
    .expect("scene");
    let mut sim = Simulation::new(sc).expect("sim");
    let n = sim.particles().len() as f64;
    let m0 = sim.particles().momentum();
    let v0 = [m0[0] / n, m0[1] / n];
    sim.run(&mut |_, _| ControlFlow::Continue(())).expect("run");
    let t = sim.time();
    let m = sim.particles().momentum();
    let decay = (-t / 0.5).exp();
    for (k, u0) in [0.3, -0.7].into_iter().enumerate() {
        let expected = u0 + (v0[k] - u0) * decay;
        // N = 3000 velocities of O(1): summing them costs about N * 1e-16 of rounding.
        assert!((m[k] / n - expected).abs() < 1e-12, "component {k}: {} vs {expected}", m[k] / n);
    }
    assert!(sim.totals().collisions > 1000);
}

#[test]
fn no_collision_scenes_never_reorder_and_tracers_store_no_velocity() {
    let sc = scene(PAPER_1C, &[("collisions.model", "none")]);
    // The paper variant's keys are not valid for model = "none": that is an error...
    let err = sc.expect_err("tau_c does not belong to model none");
    assert!(err.to_string().contains("unknown field"), "{err}");
    // ...so build the scene without them.
    let sc = scene("[drag]\ntau = 0\n[run]\nt_end = 1.0\n", &[]).expect("scene");
    let mut sim = Simulation::new(sc).expect("sim");
    sim.run(&mut |_, _| ControlFlow::Continue(())).expect("run");
    assert!(sim.particles().vx.is_empty(), "tracers carry no velocity state");
    assert!(sim.particles().id.iter().enumerate().all(|(k, &id)| k as u32 == id));
    assert!(sim.energy() > 0.0);
}

#[test]
fn bad_scenes_give_errors_that_name_field_value_and_range() {
    let cases: [(&[(&str, &str)], &str); 7] = [
        (&[("collisions.restitution", "1.3")], "collisions.restitution = 1.3 is invalid: must lie in [0, 1]"),
        (&[("collisions.restitutoin", "0.3")], "did you mean `restitution`?"),
        (&[("particles.count", "0")], "particles.count = 0 is invalid"),
        (&[("drag.tau", "-1")], "drag.tau = -1 is invalid"),
        (&[("run.dt", "0.05")], "collision probability per step dt/(2 tau_c) = 2.5000 exceeds 1 by 1.5000"),
        (&[("drag.tau", "0")], "tracers"),
        (&[("flow.alpha", "\"ten\"")], "invalid type"),
    ];
    for (ov, expected) in cases {
        let err = scene(PAPER_1C, ov).and_then(Simulation::new).expect_err("must fail");
        assert!(err.to_string().contains(expected), "{ov:?}: {err}");
    }
    let odd = scene("[flow]\nkind = \"cellular\"\ncells = 3\n", &[]).expect_err("odd n");
    assert!(odd.to_string().contains("anti-periodic"), "{odd}");
    let cold = scene(
        "[particles]\ninit = \"rest\"\n[flow]\nkind = \"still\"\n[collisions]\nmodel = \"hard-disk\"\ntau_c = 0.1\n",
        &[],
    )
    .and_then(Simulation::new)
    .expect_err("no reference temperature");
    assert!(
        matches!(cold, Error::Inconsistent(_)) && cold.to_string().contains("reference_temperature"),
        "{cold}"
    );
}

#[test]
fn auto_time_step_respects_every_limit_and_the_switch_grid() {
    let sim = Simulation::new(scene(PAPER_1C, &[]).expect("scene")).expect("sim");
    let plan = sim.plan();
    let half = 5.0;
    let k = half / plan.dt;
    assert!((k - k.round()).abs() < 1e-9, "dt = {} does not divide T/2", plan.dt);
    assert!(plan.dt <= 0.01 / 20.0 * (1.0 + 1e-12), "tau_c/20 limit");
    assert!(plan.collision_probability.expect("p") <= 0.025 + 1e-12);
    // Default radius L/sqrt(pi N) (docs/model.md Decisions 3).
    assert!((plan.radius().expect("R") - 1.0 / (std::f64::consts::PI * 500.0).sqrt()).abs() < 1e-15);
    // Paper-convention fit: lambda T = 1.96 ln(3.35 pi alpha).
    let lam = plan.timescales.lyapunov.expect("lambda");
    assert!((lam * 10.0 - 1.96 * (3.35 * std::f64::consts::PI * 10.0f64).ln()).abs() < 1e-12);
}

#[test]
fn scene_round_trips_through_toml_with_defaults_written_out() {
    let sc = scene(PAPER_1C, &[]).expect("scene");
    let text = sc.to_toml();
    for key in [
        "amplitude = \"paper\"",
        "normal = \"hard-disk\"",
        "radius = \"auto\"",
        "scheme = \"auto\"",
        "per_box = 5.0",
    ] {
        assert!(text.contains(key), "missing `{key}` in\n{text}");
    }
    assert_eq!(Scene::from_toml(&text).expect("reparse"), sc);
}

/// docs/model.md T8.1: homogeneous fixed-rate cooling at r = 0.1 with one neighbourhood covering the
/// box, no flow and no drag, to t = 200 tau_c. T decays about as exp(-0.45 t/tau_c), to ~1e-39
/// of T0, so relative speeds fall below 1e-12 of the velocity scale. The run must stay finite,
/// never divide by sum |g| = 0, and say so with a diagnostic; with `on_collapse = "stop"` it
/// must stop with the typed error instead.
#[test]
fn inelastic_collapse_is_reported_not_silent() {
    let text = "[particles]\ncount = 500\ninit = \"maxwell\"\n[flow]\nkind = \"still\"\n[drag]\ntau = inf\n\
                [collisions]\nmodel = \"paper\"\ntau_c = 1.0\nrestitution = 0.1\nradius = 1.0\n[run]\nt_end = 200.0\n";
    let mut sim = Simulation::new(scene(text, &[]).expect("scene")).expect("sim");
    // The peculiar temperature, not E: momentum is conserved, so E tends to |<v>|^2.
    let t0 = sim.particles().temperature();
    sim.run(&mut |_, _| ControlFlow::Continue(())).expect("continues by default");
    let t = sim.particles().temperature();
    assert!(t.is_finite() && t >= 0.0 && t < 1e-30 * t0, "T/T0 = {}", t / t0);
    assert!(sim.particles().vx.iter().chain(&sim.particles().vy).all(|v| v.is_finite()));
    let kinds: Vec<_> = sim.diagnostics().iter().map(|d| d.kind).collect();
    assert!(kinds.contains(&sandstir::sim::DiagnosticKind::VelocityCollapse), "{kinds:?}");
    // The collision rate stayed at 1/tau_c per particle until the collapse (participation
    // convention, no lonely particles since R covers the box).
    assert_eq!(sim.totals().lonely, 0);

    let mut sim =
        Simulation::new(scene(text, &[("collisions.on_collapse", "stop")]).expect("scene")).expect("sim");
    let err = sim.run(&mut |_, _| ControlFlow::Continue(())).expect_err("stops");
    assert!(matches!(err, Error::Collapse { .. }) && err.to_string().contains("on_collapse"), "{err}");
    assert!(sim.time() < 200.0);
}

/// Resuming from a saved state (slots, velocities, ids and step number) continues exactly as
/// the uninterrupted run, for every collision model: nothing in the collision models carries
/// hidden state from one step to the next except through the particles.
#[test]
fn resume_is_bit_identical() {
    for model in ["paper", "hard-disk", "maxwell"] {
        let mut ov = vec![("particles.count", "3000"), ("collisions.model", model)];
        if model == "hard-disk" {
            ov.push(("collisions.reference_temperature", "1.0"));
        }
        let sc = scene(PAPER_1C, &ov).expect("scene");
        let mut full = Simulation::new(sc.clone()).expect("sim");
        full.run_steps(37, &mut |_, _| ControlFlow::Continue(())).expect("run");
        let mut first = Simulation::new(sc.clone()).expect("sim");
        first.run_steps(21, &mut |_, _| ControlFlow::Continue(())).expect("run");
        let mut resumed =
            Simulation::with_state(sc, first.particles().clone(), first.step_index()).expect("resume");
        resumed.run_steps(16, &mut |_, _| ControlFlow::Continue(())).expect("run");
        assert_eq!(resumed.particles(), full.particles(), "model {model}");
        assert_eq!(resumed.time(), full.time());
    }
}

/// NTC scenes report the relative speed of their collisions too: an elastic hard-disk gas at
/// equilibrium must never raise a velocity-collapse diagnostic (a regression: the NTC step
/// once left max |g| at zero, which read as a collapse on the first collision).
#[test]
fn issue_ntc_false_collapse_diagnostic() {
    for model in ["hard-disk", "maxwell"] {
        let mut ov =
            vec![("collisions.model", model), ("collisions.on_collapse", "stop"), ("run.t_end", "0.2")];
        if model == "hard-disk" {
            ov.push(("collisions.reference_temperature", "1.0"));
        }
        let mut sim = Simulation::new(scene(PAPER_1C, &ov).expect("scene")).expect("sim");
        sim.run(&mut |_, _| ControlFlow::Continue(())).expect("no collapse in a healthy gas");
        assert!(sim.totals().collisions > 0 && sim.diagnostics().is_empty(), "{model}");
    }
}
