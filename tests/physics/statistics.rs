//! docs/model.md 7.1 (Decision 9): statistics of a periodically forced run. The phase profile,
//! the phase-uniform average and the stroboscopic value of D from the default records (fixed
//! phases) agree with those of a run sampled ten times more finely, and the plain mean of a
//! record grid that drifts against the period does not.

use sandstir::analysis::phases::{PhaseProfile, phase_profile};
use sandstir::analysis::stats::{BLOCKS, SteadyRule, record_bins, steady_start, summarize};
use sandstir::scene::{Scene, apply_override, bundled_text, parse_toml};
use sandstir::sim::Simulation;
use std::ops::ControlFlow;

fn run(scene: &str, overrides: &[&str]) -> Simulation {
    let mut table = parse_toml(bundled_text(scene).expect("bundled")).expect("toml");
    for kv in overrides {
        let (k, v) = kv.split_once('=').expect("key=value");
        apply_override(&mut table, k, v).expect("override");
    }
    let mut sim = Simulation::new(Scene::from_table(table).expect("scene")).expect("simulation");
    sim.run(&mut |_, _| ControlFlow::Continue(())).expect("run");
    sim
}

fn profile(sim: &Simulation, period: f64) -> PhaseProfile {
    let s = sim.series();
    let rule = SteadyRule { period: Some(period), ..SteadyRule::default() };
    let i0 = steady_start(&s.t, &s.energy, Some(&s.dispersion), &rule).expect("rule").expect("steady");
    phase_profile(&s.t, &s.dispersion, period, s.t[i0], record_bins(&s.t, period), 0.0, BLOCKS)
        .expect("profile")
}

/// |a - b| in units of their combined standard error.
fn z(a: f64, sa: f64, b: f64, sb: f64) -> f64 {
    (a - b).abs() / sa.hypot(sb)
}

#[test]
fn fig1a_phase_statistics_agree_with_a_finely_sampled_run() {
    // fig. 1a at its defaults (records every tau = T/100, dt = T/7900) against records every
    // T/1000 (dt = T/8000): the same seed at another dt, so after a few Lyapunov times an
    // independent trajectory. Over the 50 steady periods of t_end = 500:
    let period = 10.0;
    let coarse = run("paper/fig1a", &[]);
    let fine = run("paper/fig1a", &["output.every=0.01"]);
    let (a, b) = (profile(&coarse, period), profile(&fine, period));
    assert_eq!((a.bins.len(), b.bins.len()), (100, 1000));
    // The phase-uniform averages and the stroboscopic values (phase 0) agree within 3
    // combined standard errors (two independent estimates: a false alarm 0.3 % of the time).
    let zu = z(a.uniform.mean, a.uniform.se, b.uniform.mean, b.uniform.se);
    assert!(zu < 3.0, "uniform: {:?} against {:?} ({zu:.2} se)", a.uniform, b.uniform);
    let zs = z(a.strobe.mean, a.strobe.se, b.strobe.mean, b.strobe.se);
    assert!(zs < 3.0, "stroboscopic: {:?} against {:?} ({zs:.2} se)", a.strobe, b.strobe);
    // The profiles agree at the 100 shared phases: the mean of z^2 over them. Each z is close
    // to a t variable of 9 degrees of freedom (10 blocks), so E z^2 = 9/7 = 1.29 and the mean
    // of 100 independent ones has sd 0.23; neighbouring bins are correlated, which widens that,
    // so the bound is 1.29 + 5 * 0.23.
    let z2: f64 = (0..100)
        .map(|j| {
            let (p, q) = (a.bins[j], b.bins[10 * j]);
            z(p.mean, p.se, q.mean, q.se).powi(2)
        })
        .sum::<f64>()
        / 100.0;
    eprintln!("uniform {zu:.2} se apart, stroboscopic {zs:.2} se, profiles: mean z^2 = {z2:.2}");
    assert!(z2 < 1.29 + 5.0 * 0.23, "profiles differ: mean z^2 = {z2:.2}");
    // The physics of 7.1: the grains are compressed right after a switch (D about 4 within
    // 0.1-0.2 time units) and the profile shows it, far above the stroboscopic value.
    let peak = (1..=3).map(|j| a.bins[j].mean).fold(f64::MIN, f64::max);
    assert!(
        peak > a.strobe.mean + 10.0 * a.bins[1].se.max(a.strobe.se),
        "peak {peak} against {:?}",
        a.strobe
    );
    // The summary's D is the phase-uniform average, and says how many periods it holds.
    let rule = SteadyRule { period: Some(period), ..SteadyRule::default() };
    let summary = summarize(coarse.series(), 500, BLOCKS, &rule).expect("summary");
    assert_eq!(summary.dispersion, a.uniform);
    assert_eq!(summary.dispersion_stroboscopic, Some(a.strobe));
    assert_eq!(summary.periods, a.periods);

    // The control: the same scene on the record grid that drifts against the period (records
    // every 1.000507, the plan before issue 17). Its plain record mean differs from the
    // phase-uniform average by more than 3 combined standard errors; this comparison is what
    // would catch a drifting grid.
    let unaligned = run("paper/fig1a", &["output.phase_align=false"]);
    let plain = summarize(unaligned.series(), 500, BLOCKS, &SteadyRule::default()).expect("summary");
    let zc = z(plain.dispersion.mean, plain.dispersion.se, b.uniform.mean, b.uniform.se);
    eprintln!("drifting records: plain mean {:?}, {zc:.2} se from the fine run", plain.dispersion);
    assert!(zc > 3.0, "drifting records: {:?} against {:?} ({zc:.2} se)", plain.dispersion, b.uniform);
}

#[test]
fn fig1a_phase_statistics_agree_between_dt_and_dt_over_2() {
    // docs/model.md 6.1 (i) for a collisionless scene: the phase-uniform D and E at the
    // default dt = T/7900 and at dt/2, compared at the same record phases (every tau), agree
    // within 2 combined standard errors (the criterion 6.1 (i) states). The two runs share the
    // seed but not the trajectory (chaotic flow), so the estimates are independent.
    let period = 10.0;
    let rule = SteadyRule { period: Some(period), ..SteadyRule::default() };
    let at = |dt: &str| {
        let sim = run("paper/fig1a", &[dt]);
        summarize(sim.series(), 500, BLOCKS, &rule).expect("summary")
    };
    let (a, b) = (at("run.dt=0.0012658227848101266"), at("run.dt=0.0006329113924050633"));
    assert_eq!((a.periods, b.periods), (50, 50));
    for (what, x, y) in [("D", a.dispersion, b.dispersion), ("E", a.energy, b.energy)] {
        let zz = z(x.mean, x.se, y.mean, y.se);
        eprintln!("{what}: {x:?} at dt, {y:?} at dt/2: {zz:.2} se");
        assert!(zz < 2.0, "{what}: {x:?} at dt against {y:?} at dt/2 ({zz:.2} se)");
    }
}
