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
    // fig. 1a at its defaults (records every tau = T/100; ETD4 at dt = T/1800, docs/model.md
    // 1.2.2) against records every T/1000 (ETD4 at dt = T/2000): the same seed at another
    // dt, so after a few Lyapunov times an independent trajectory. Over the 50 steady periods
    // of t_end = 500:
    let period = 10.0;
    let coarse = run("paper/fig1a", &[]);
    let fine = run("paper/fig1a", &["output.every=0.01", "run.dt=0.005", "drag.scheme=\"etd4\""]);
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
    // every 1.000507, the plan before issue 17, with ETD2 at its step as then). Its plain
    // record mean differs from the phase-uniform average by more than 3 combined standard
    // errors; this comparison is what would catch a drifting grid.
    let unaligned = run("paper/fig1a", &["output.phase_align=false", "drag.scheme=etd2"]);
    let plain = summarize(unaligned.series(), 500, BLOCKS, &SteadyRule::default()).expect("summary");
    let zc = z(plain.dispersion.mean, plain.dispersion.se, b.uniform.mean, b.uniform.se);
    eprintln!("drifting records: plain mean {:?}, {zc:.2} se from the fine run", plain.dispersion);
    assert!(zc > 3.0, "drifting records: {:?} against {:?} ({zc:.2} se)", plain.dispersion, b.uniform);
}

/// The bundled scene `name` as a table with `overrides` applied.
fn table(name: &str, overrides: &[(&str, &str)]) -> toml::Table {
    let mut t = parse_toml(bundled_text(name).expect("bundled")).expect("toml");
    for (k, v) in overrides {
        apply_override(&mut t, k, v).expect("override");
    }
    t
}

/// docs/model.md 6.1 (i) through `analysis::converge` (what `sandstir converge` runs): short
/// runs of fig. 1a (no collisions) and fig. 1c (the paper's collisions, tau_c = 0.01) at their
/// default dt and at dt/2, records every tau at the same phases, agree in every statistic
/// (phase-uniform and stroboscopic D, E and slip temperature) within 2 combined standard errors. t_end = 200
/// gives 20 periods; one seed each (the two runs share it but not the trajectory: the flow is
/// chaotic, so after a few Lyapunov times they are independent samples). Each comparison of a
/// converged scheme fails by chance with probability 4.6 %; the seeds are fixed, so the test is
/// deterministic. Measured: fig. 1a 1.52, 1.26, 0.30 se (D, E, slip T) and 1.08, 1.40, 0.00
/// stroboscopic (the grains have relaxed onto the fluid at the switch: a slip of 1e-27);
/// fig. 1c 0.37, 0.21, 0.19 and 0.07, 0.36, 0.34.
///
/// The control: fig. 1a with `phase_align = false` and records every 1 (the grid of the first
/// wave: dt = 5/3948, so records drift across the switches, and at dt/2 they drift the other
/// way) must fail, because the plain means then sample the compression after each switch at
/// rates set by the drift (issue 17 measured 1.35 against 1.006; here D differs by 5.3 se).
#[test]
fn fig1a_and_fig1c_converge_in_dt_and_a_drifting_record_grid_does_not() {
    use sandstir::analysis::converge::{Request, STATISTICS, converge};
    let req = Request { seeds: vec![1], particles: false, cells: false };
    let go = |name: &str, extra: &[(&str, &str)]| {
        let mut o = vec![("run.t_end", "200")];
        o.extend_from_slice(extra);
        converge(&table(name, &o), &req, &mut |_, _, _| ControlFlow::Continue(()))
            .expect("runs")
            .expect("report")
    };
    for name in ["paper/fig1a", "paper/fig1c"] {
        let r = go(name, &[]);
        assert_eq!(r.period, Some(10.0), "{name}: phase-aligned records");
        assert_eq!(r.comparisons.len(), 6, "{name}: D, E, slip T and their stroboscopic values");
        for c in &r.comparisons {
            eprintln!("{name}: {} {:.2} se", STATISTICS[c.statistic], c.z);
            assert!(
                c.pass,
                "{name}: {} differs by {:.2} se between dt and dt/2",
                STATISTICS[c.statistic], c.z
            );
        }
    }
    let drift = go("paper/fig1a", &[("output.phase_align", "false"), ("output.every", "1")]);
    assert_eq!(drift.period, None);
    let d = drift.comparisons.iter().find(|c| c.statistic == 0).expect("D compared");
    eprintln!("drifting grid: D {:.2} se", d.z);
    assert!(!d.pass && !drift.converged(), "the drifting grid must fail: D within {:.2} se", d.z);
}
