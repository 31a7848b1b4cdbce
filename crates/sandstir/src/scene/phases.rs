//! Records and snapshots at fixed phases of a periodic flow (docs/model.md Decision 9 and 7.1).
//!
//! In a time-periodic flow every statistic is periodic in the steady state, so a record grid
//! that drifts against the period samples the phase profile at a rate set by the drift, not by
//! the physics. Here the period is a whole number P of steps, and each output interval is a
//! whole number of steps that divides P (m records per period, at the phases 0, 1/m, ...) or
//! is a multiple of it (one record every n periods, always at phase 0). Phase 0 is t = 0 mod T:
//! a switch of the sine flow, the zero of the cellular flow's oscillation.
//!
//! **Automatic dt.** The accuracy limits give a shortest period in steps, P_min = ceil(T/dt_raw),
//! and dt = T/P for the P chosen here. P starts as the first multiple of 2 at or above P_min for
//! the sine flow (T/2 is a whole number of steps, so no step straddles a switch), P_min
//! otherwise. A given interval of m per period makes P the first multiple of m (and of what came
//! before) at or above P_min if that lengthens P by at most 10 %; records are placed before
//! snapshots. An automatic interval (never longer than its target: at least as many outputs)
//! then takes the round count m at or above its target's (1, 2 or 5 times a power of ten) if
//! that costs at most 2 %. An interval that would cost more takes a divisor of P: a given one
//! the nearest (with a warning), an automatic one the smallest at or above its target count, so
//! outputs never make the steps much shorter than their limits ask. An interval of a period or
//! more is a whole number of periods (an automatic one rounded down), which fits any P.
//!
//! **A dt the user gave.** If T/dt is a whole number P (within 1e-9), the intervals are fitted
//! to P: a given m that does not divide P is replaced by the divisor of P nearest to it, with
//! a warning. If it is not, records cannot sit at fixed phases: a warning says so, and the
//! intervals are rounded to the step as for a steady flow.
//!
//! A given interval that had to change says so in a warning naming the key, what was asked and
//! what was chosen. `output.phase_align = false` turns all of this off (the intervals are
//! rounded to the nearest step, the dt grid is T/2 or t_end as before issue 17).

use super::{FlowSpec, Scene};
use std::f64::consts::PI;

/// The most steps per period that outputs are aligned to (about 1e12): a period longer than
/// that in steps is far longer than any run, and its step counts would no longer be exact in
/// floating point.
pub const MAX_STEPS_PER_PERIOD: u64 = 1 << 40;

/// Relative slack for "this interval is a whole number of periods" and similar tests.
const SLACK: f64 = 1e-9;

/// Automatic records: at least this many per period.
pub const AUTO_RECORDS_PER_PERIOD: f64 = 10.0;

/// Automatic records: at most this many in a run (t_end / interval).
pub const AUTO_MAX_RECORDS: f64 = 2e5;

/// An automatic interval may make the period this much longer in steps (2 %: enough for the
/// paper's fig. 3, P_min = 396, to record every T/10 with P = 400).
const AUTO_GROWTH: f64 = 1.02;

/// A given interval may make the period this much longer in steps (10 %); beyond that it is
/// moved to the nearest divisor of the period, with a warning that names the dt that fits it.
const GIVEN_GROWTH: f64 = 1.1;

/// The period of a scene's flow when its statistics are periodic in time: the sine flow's T,
/// and 2 pi/omega for the cellular flow when it oscillates (b != 0, omega > 0). `None` for a
/// steady flow.
pub fn forcing_period(scene: &Scene) -> Option<f64> {
    match &scene.flow {
        FlowSpec::Sine { period, .. } => Some(*period),
        FlowSpec::Cellular { omega, oscillation, .. } if *omega > 0.0 && *oscillation != 0.0 => {
            Some(2.0 * PI / omega)
        }
        FlowSpec::Gridded { period, .. } => *period,
        _ => None,
    }
}

/// How an output interval sits on the period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fit {
    /// m intervals per period (the interval is P/m steps).
    PerPeriod(u64),
    /// One interval every n periods (n P steps).
    Periods(u64),
}

impl Fit {
    /// The nearest fit of an interval `every` to the period (what a user's value asks for).
    pub fn nearest(every: f64, period: f64) -> Fit {
        if every >= period * (1.0 - SLACK) {
            Fit::Periods((every / period).round().max(1.0) as u64)
        } else {
            Fit::PerPeriod((period / every).round().max(1.0) as u64)
        }
    }
    /// The longest fit at or below an interval `every` (an automatic target: never fewer
    /// outputs than it asks for).
    pub fn at_most(every: f64, period: f64) -> Fit {
        if every >= period * (1.0 - SLACK) {
            Fit::Periods((every / period * (1.0 + SLACK)).floor().max(1.0) as u64)
        } else {
            Fit::PerPeriod((period / every * (1.0 - SLACK)).ceil().max(1.0) as u64)
        }
    }
    /// The interval in steps for `p` steps per period (m must divide p).
    pub fn steps(self, p: u64) -> u64 {
        match self {
            Fit::PerPeriod(m) => p / m,
            Fit::Periods(n) => n.saturating_mul(p),
        }
    }
}

/// One output interval as the scene asks for it.
#[derive(Clone, Copy, Debug)]
struct Request {
    /// The scene key, for warnings.
    key: &'static str,
    /// The interval (the scene's, or the automatic target).
    every: f64,
    /// Whether the scene gave it.
    given: bool,
}

/// The period in steps and the two cadences.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PhaseGrid {
    /// Steps per flow period P.
    pub steps_per_period: u64,
    /// Steps between records.
    pub record_every: u64,
    /// Steps between snapshots.
    pub snapshot_every: u64,
}

/// The automatic record interval of a periodic flow: t_end/500 as for any scene, but at least
/// [`AUTO_RECORDS_PER_PERIOD`] records per period and one per Stokes time tau of inertial
/// grains (after a switch of the sine flow they are compressed and relax within a few tau: fig.
/// 1a's D rises from 1 to about 4 within 0.2 of a switch, docs/model.md 7.1, which ten records
/// per period T = 10 would miss entirely), and at most [`AUTO_MAX_RECORDS`] records.
fn auto_record_target(t_end: f64, period: f64, tau: f64) -> f64 {
    let response = if tau > 0.0 && tau.is_finite() { tau } else { f64::INFINITY };
    (t_end / 500.0).min(period / AUTO_RECORDS_PER_PERIOD).min(response).max(t_end / AUTO_MAX_RECORDS)
}

fn requests(scene: &Scene, period: f64) -> [Request; 2] {
    let t_end = scene.run.t_end;
    let rec = scene.output.every.value();
    let snap = scene.output.snapshot_every.value();
    [
        Request {
            key: "output.every",
            every: rec.unwrap_or_else(|| auto_record_target(t_end, period, scene.smallest_tau())),
            given: rec.is_some(),
        },
        Request { key: "output.snapshot_every", every: snap.unwrap_or(t_end / 10.0), given: snap.is_some() },
    ]
}

/// The automatic dt on the phase grid: P steps per period, P >= `p_min`, with both cadences.
/// `multiple` is the factor the steps per period must have: 2 for the sine flow (T/2 in whole
/// steps), the number of frames of a gridded flow whose frames are evenly spaced (every frame
/// time on the step grid), 1 otherwise. Warnings go to `warnings`.
///
/// Given intervals are placed first (records before snapshots): each is taken as asked if
/// the period grows by at most `GIVEN_GROWTH` for it; an automatic one then takes a round
/// count per period if that costs at most `AUTO_GROWTH`. A given interval that would cost
/// more gets the divisor of the final P nearest to it, with a warning; an automatic one the
/// smallest divisor at or above its count (never fewer records than its target).
pub fn auto_grid(
    scene: &Scene,
    period: f64,
    p_min: u64,
    multiple: u64,
    warnings: &mut Vec<String>,
) -> PhaseGrid {
    let reqs = requests(scene, period);
    let mut q: u64 = multiple.max(1);
    // p_min <= MAX_STEPS_PER_PERIOD (the caller's check), so this cannot overflow.
    let base = round_up(p_min, q).unwrap_or(p_min);
    let mut p = base;
    let mut fits = [None, None];
    let mut costly = [None, None];
    for given in [true, false] {
        for (i, r) in reqs.iter().enumerate().filter(|(_, r)| r.given == given) {
            let fit = if given { Fit::nearest(r.every, period) } else { Fit::at_most(r.every, period) };
            let (m, growth) = match fit {
                f @ Fit::Periods(_) => {
                    fits[i] = Some(f);
                    continue;
                }
                Fit::PerPeriod(m) if given => (m, GIVEN_GROWTH),
                Fit::PerPeriod(m) => (round_above(m), AUTO_GROWTH),
            };
            // None: the steps per period this would need do not fit in a u64.
            let grown = lcm(q, m).and_then(|l| Some((l, round_up(p_min, l)?)));
            match grown {
                Some((l, g)) if g as f64 <= growth * base as f64 => {
                    q = l;
                    p = g;
                    fits[i] = Some(Fit::PerPeriod(m));
                }
                _ => costly[i] = Some((m, grown.map(|(_, g)| g))),
            }
        }
    }
    let mut why = [None, None];
    for (i, r) in reqs.iter().enumerate() {
        if let Some((m, grown)) = costly[i] {
            // m: the given count, or the automatic target's round count.
            let d = if r.given {
                why[i] = Some(match grown {
                    Some(g) => format!(
                        "{m} per period would take the period in {g} steps, {:.2} times the {base} \
                         the accuracy limit needs; run.dt = T/{g} gives it exactly",
                        g as f64 / base as f64
                    ),
                    None => format!("{m} per period would take more steps per period than can be counted"),
                });
                nearest_divisor(p, m)
            } else {
                smallest_divisor_at_least(p, m)
            };
            fits[i] = Some(Fit::PerPeriod(d));
        }
    }
    finish(&reqs, &fits, &why, p, period, warnings)
}

/// A dt the user gave: the grid when T/dt is a whole number of steps, else `None` (warned).
pub fn given_grid(scene: &Scene, period: f64, dt: f64, warnings: &mut Vec<String>) -> Option<PhaseGrid> {
    let ratio = period / dt;
    let p = ratio.round();
    if p > MAX_STEPS_PER_PERIOD as f64 {
        warnings.push(format!(
            "the flow period T = {period} is {ratio:.3e} steps of run.dt = {dt}: outputs are not aligned \
             with its phases (at most {MAX_STEPS_PER_PERIOD} steps per period are)"
        ));
        return None;
    }
    if p < 1.0 || (ratio - p).abs() > SLACK * ratio {
        warnings.push(format!(
            "run.dt = {dt} does not divide the flow period T = {period} (T/dt = {ratio:.6}): records \
             cannot sit at fixed phases, and their means mix phases at a rate set by the drift \
             (docs/model.md 7.1); give dt = T/P for a whole number P"
        ));
        return None;
    }
    let p = p as u64;
    let reqs = requests(scene, period);
    let mut fits = [None, None];
    for (i, r) in reqs.iter().enumerate() {
        let f = match r.given {
            true => match Fit::nearest(r.every, period) {
                Fit::PerPeriod(m) => Fit::PerPeriod(nearest_divisor(p, m)),
                f => f,
            },
            false => match Fit::at_most(r.every, period) {
                Fit::PerPeriod(m) => Fit::PerPeriod(smallest_divisor_at_least(p, m)),
                f => f,
            },
        };
        fits[i] = Some(f);
    }
    Some(finish(&reqs, &fits, &[None, None], p, period, warnings))
}

/// The cadences from the fits, with a warning for every given interval that changed.
fn finish(
    reqs: &[Request; 2],
    fits: &[Option<Fit>; 2],
    why: &[Option<String>; 2],
    p: u64,
    period: f64,
    warnings: &mut Vec<String>,
) -> PhaseGrid {
    let steps = |i: usize| fits[i].map_or(1, |f| f.steps(p)).max(1);
    for (i, r) in reqs.iter().enumerate() {
        let chosen = steps(i) as f64 * period / p as f64;
        if r.given && (chosen - r.every).abs() > 1e-6 * r.every {
            let because = why[i].as_ref().map(|w| format!(" ({w})")).unwrap_or_default();
            warnings.push(format!(
                "{} = {} does not fit the flow period T = {period}: every {} ({}) instead, so that \
                 the outputs sit at fixed phases{because}; output.phase_align = false keeps {} \
                 rounded to the step (docs/model.md Decision 9)",
                r.key,
                r.every,
                crate::scene::describe::num(chosen),
                describe_fit(fits[i].unwrap_or(Fit::Periods(1))),
                r.every
            ));
        }
    }
    PhaseGrid { steps_per_period: p, record_every: steps(0), snapshot_every: steps(1) }
}

fn describe_fit(f: Fit) -> String {
    match f {
        Fit::PerPeriod(1) | Fit::Periods(1) => "once per period".into(),
        Fit::PerPeriod(m) => format!("{m} per period"),
        Fit::Periods(n) => format!("once every {n} periods"),
    }
}

/// The first multiple of `q` at or above `n` (n, q >= 1); `None` if it overflows.
fn round_up(n: u64, q: u64) -> Option<u64> {
    n.max(1).div_ceil(q.max(1)).checked_mul(q.max(1))
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// The least common multiple of a, b >= 1; `None` if it overflows.
fn lcm(a: u64, b: u64) -> Option<u64> {
    (a / gcd(a, b).max(1)).checked_mul(b)
}

/// The smallest of 1, 2, 5, 10, 20, 50, ... at or above `n`.
fn round_above(n: u64) -> u64 {
    let mut decade = 1u64;
    loop {
        for k in [1u64, 2, 5] {
            match k.checked_mul(decade) {
                Some(v) if v >= n => return v,
                Some(_) => {}
                None => return n,
            }
        }
        match decade.checked_mul(10) {
            Some(d) => decade = d,
            None => return n,
        }
    }
}

/// The divisors of `p` in increasing order (trial division up to sqrt(p)).
fn divisors(p: u64) -> Vec<u64> {
    let mut small = Vec::new();
    let mut large = Vec::new();
    let mut d = 1u64;
    while d.saturating_mul(d) <= p {
        if p.is_multiple_of(d) {
            small.push(d);
            if d != p / d {
                large.push(p / d);
            }
        }
        d += 1;
    }
    small.extend(large.into_iter().rev());
    small
}

/// The smallest divisor of `p` at or above `m` (`p` itself if none is smaller).
fn smallest_divisor_at_least(p: u64, m: u64) -> u64 {
    divisors(p).into_iter().find(|&d| d >= m).unwrap_or(p)
}

/// The divisor of `p` nearest to `m` on a log scale (the smaller one on a tie).
fn nearest_divisor(p: u64, m: u64) -> u64 {
    if p.is_multiple_of(m) {
        return m;
    }
    let dist = |d: u64| (d as f64 / m as f64).ln().abs();
    divisors(p).into_iter().min_by(|&a, &b| dist(a).total_cmp(&dist(b))).unwrap_or(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_numbers_and_divisors() {
        assert_eq!(round_above(1), 1);
        assert_eq!(round_above(3), 5);
        assert_eq!(round_above(10), 10);
        assert_eq!(round_above(11), 20);
        assert_eq!(round_above(250), 500);
        assert_eq!(round_above(u64::MAX - 1), u64::MAX - 1);
        assert_eq!(divisors(12), vec![1, 2, 3, 4, 6, 12]);
        assert_eq!(divisors(49), vec![1, 7, 49]);
        assert_eq!(smallest_divisor_at_least(7896, 10), 12);
        assert_eq!(smallest_divisor_at_least(7896, 8), 8);
        assert_eq!(smallest_divisor_at_least(94, 50), 94);
        // 7896 = 2^3 3 7 47: 12 is nearer 10 than 8 on a log scale (ln 1.2 < ln 1.25).
        assert_eq!(nearest_divisor(7896, 10), 12);
        assert_eq!(nearest_divisor(7900, 10), 10);
        assert_eq!(round_up(7896, 10), Some(7900));
        assert_eq!(round_up(7896, 2), Some(7896));
        assert_eq!(round_up(u64::MAX - 1, 1 << 40), None);
        assert_eq!(lcm(20, 50), Some(100));
        assert_eq!(lcm(u64::MAX, u64::MAX - 1), None);
    }

    #[test]
    fn fits_of_intervals() {
        assert_eq!(Fit::nearest(1.0, 10.0), Fit::PerPeriod(10));
        assert_eq!(Fit::nearest(50.0, 10.0), Fit::Periods(5));
        assert_eq!(Fit::nearest(0.3, 1.0), Fit::PerPeriod(3));
        assert_eq!(Fit::nearest(1.0 - 1e-12, 1.0), Fit::Periods(1));
        assert_eq!(Fit::at_most(0.3, 1.0), Fit::PerPeriod(4));
        assert_eq!(Fit::at_most(0.1, 1.0), Fit::PerPeriod(10));
        assert_eq!(Fit::at_most(19.0, 10.0), Fit::Periods(1));
        assert_eq!(Fit::PerPeriod(10).steps(7900), 790);
        assert_eq!(Fit::Periods(5).steps(7900), 39500);
    }

    // The plans a user gets. Every tolerance below is exact integer arithmetic unless it says
    // otherwise: the grid is made of whole step counts.
    use crate::scene::{Auto, Scene, bundled};
    use crate::sim::plan_of;

    const PERIODIC: [&str; 8] = [
        "paper/fig1a",
        "paper/fig1b",
        "paper/fig1c",
        "paper/fig1d",
        "paper/fig3a",
        "paper/fig3b",
        "paper/fig3c",
        "paper/fig3d",
    ];

    fn unaligned(scene: &Scene) -> Scene {
        let mut s = scene.clone();
        s.output.phase_align = false;
        s
    }

    #[test]
    fn default_outputs_sit_at_fixed_phases_of_every_bundled_scene() {
        for name in PERIODIC {
            let scene = bundled(name).expect("bundled");
            let period = forcing_period(&scene).expect("a sine flow is periodic");
            let plan = plan_of(&scene).expect("plan");
            let p = plan.steps_per_period.expect("aligned");
            // dt = T/P to round-off (one division).
            assert!((p as f64 * plan.dt - period).abs() <= 4.0 * f64::EPSILON * period, "{name}: P dt = T");
            // T/2 whole: no step straddles a switch.
            assert!(p.is_multiple_of(2), "{name}: P even");
            let r = plan.record_every;
            assert!(
                p.is_multiple_of(r) || r.is_multiple_of(p),
                "{name}: records every {r} steps against P = {p}"
            );
            let sn = plan.snapshot_every;
            assert!(
                p.is_multiple_of(sn) || sn.is_multiple_of(p),
                "{name}: snapshots every {sn} steps against P = {p}"
            );
            // At least 10 records per period when the run is shorter than 2e4 periods.
            assert!(scene.run.t_end / period <= 2e4, "{name}");
            assert!(plan.record_phases().expect("phases") >= 10, "{name}: {} phases", p / r);
            // Round record intervals in the bundled scenes: T/10, or tau when that is shorter
            // (fig. 1a-c: tau = 0.1, T = 10).
            let tau = scene.smallest_tau();
            let want = if tau < period / 10.0 { (period / tau).round() as u64 } else { 10 };
            assert_eq!(p / r, want, "{name}");
            // The automatic intervals cost at most 2 % more steps than the unaligned grid
            // T/2 = k dt of the same limits (AUTO_GROWTH).
            let old = plan_of(&unaligned(&scene)).expect("plan");
            let p_old = (period / old.dt).round() as u64;
            assert!(p >= p_old && p as f64 <= AUTO_GROWTH * p_old as f64, "{name}: P {p} against {p_old}");
            assert!(plan.warnings.iter().all(|w| !w.contains("fixed phases")), "{name}: {:?}", plan.warnings);
            eprintln!(
                "{name}: T {period}, P {p} (unaligned {p_old}), records {} per period, snapshots every {sn} steps",
                p / r
            );
        }
    }

    /// The scene with ETD2 named, for the tests whose numbers follow ETD2's strain limit.
    fn etd2(mut scene: Scene) -> Scene {
        scene.drag.scheme = crate::scene::SchemeChoice::Etd2;
        scene
    }

    #[test]
    fn fig1a_records_a_hundred_phases_per_period_one_per_stokes_time() {
        // T = 10, tau = 0.1; ETD2's strain limit gives P_min = 7896 (dt 5/3948 as before issue
        // 17); a record every tau = T/100 needs P = 7900, 0.05 % more steps. (The default
        // "auto" scheme is ETD4 here, whose longer step is tested in tests/physics/flight.rs.)
        let plan = plan_of(&etd2(bundled("paper/fig1a").expect("bundled"))).expect("plan");
        assert_eq!(plan.steps_per_period, Some(7900));
        assert_eq!(plan.record_every, 79);
        assert_eq!(plan.record_phases(), Some(100));
        // Snapshots every t_end/10 = 50 = five periods.
        assert_eq!(plan.snapshot_every, 5 * 7900);
    }

    #[test]
    fn phase_align_false_keeps_the_unaligned_plan() {
        let mut scene = etd2(bundled("paper/fig1a").expect("bundled"));
        scene.output.phase_align = false;
        let plan = plan_of(&scene).expect("plan");
        assert_eq!(plan.steps_per_period, None);
        assert_eq!(plan.dt, 5.0 / 3948.0, "the old grid T/2 = 3948 dt");
        assert_eq!(plan.record_every, 790, "t_end/500 = 1 rounded to the step");
        assert_eq!(plan.record_phases(), None);
    }

    #[test]
    fn a_given_interval_that_does_not_fit_the_period_is_moved_with_a_warning() {
        // 0.3 asks for 33.3 records per period: 33 (10/33 = 0.30303) costs P = 7920 (0.3 % more).
        let mut scene = etd2(bundled("paper/fig1a").expect("bundled"));
        scene.output.every = Auto::Value(0.3);
        let plan = plan_of(&scene).expect("plan");
        assert_eq!(plan.steps_per_period, Some(7920));
        assert_eq!(plan.record_every, 240);
        let w = plan.warnings.iter().find(|w| w.contains("output.every = 0.3")).expect("a warning");
        assert!(w.contains("33 per period") && w.contains("phase_align"), "{w}");
        // A fitting interval gives no warning.
        scene.output.every = Auto::Value(0.5);
        let plan = plan_of(&scene).expect("plan");
        assert_eq!(plan.record_phases(), Some(20));
        assert!(plan.warnings.iter().all(|w| !w.contains("output.every")), "{:?}", plan.warnings);
    }

    #[test]
    fn a_costly_given_interval_takes_the_nearest_divisor_and_names_the_dt_that_fits() {
        // fig1b: T = 10, dt limit 5e-4, P = 20000 = 2^5 5^4. Records every 0.001 (10000 per
        // period) fit; snapshots every 0.003 (3333 per period) would need P = lcm = 33330000.
        let mut scene = bundled("paper/fig1b").expect("bundled");
        scene.output.every = Auto::Value(0.001);
        scene.output.snapshot_every = Auto::Value(0.003);
        let plan = plan_of(&scene).expect("plan");
        assert_eq!(plan.steps_per_period, Some(20000));
        assert_eq!(plan.record_every, 2);
        // The divisors of 20000 around 3333 are 2500 and 4000; 4000 is nearer on a log scale.
        assert_eq!(plan.snapshot_every, 5);
        let w =
            plan.warnings.iter().find(|w| w.contains("output.snapshot_every = 0.003")).expect("a warning");
        assert!(w.contains("run.dt = T/"), "{w}");
    }

    #[test]
    fn a_given_dt_on_the_period_grid_aligns_and_one_off_it_warns() {
        let mut scene = bundled("paper/fig1a").expect("bundled");
        scene.run.dt = Auto::Value(10.0 / 8000.0);
        let plan = plan_of(&scene).expect("plan");
        assert_eq!(plan.steps_per_period, Some(8000));
        assert_eq!(plan.record_every, 80, "one record per tau = 0.1, 100 per period");
        scene.run.dt = Auto::Value(0.0013);
        let plan = plan_of(&scene).expect("plan");
        assert_eq!(plan.steps_per_period, None);
        assert!(
            plan.warnings.iter().any(|w| w.contains("does not divide the flow period")),
            "{:?}",
            plan.warnings
        );
    }

    #[test]
    fn the_oscillating_cellular_flow_is_periodic_and_the_steady_one_is_not() {
        let text = |b: f64, omega: f64| {
            format!(
                "[particles]\ncount = 100\n[flow]\nkind = \"cellular\"\noscillation = {b}\nomega = {omega}\n\
                 [drag]\ntau = 0.1\n[run]\nt_end = 100.0\n"
            )
        };
        let scene = Scene::from_toml(&text(0.1, 2.0)).expect("scene");
        let period = forcing_period(&scene).expect("periodic");
        assert!((period - PI).abs() < 1e-15);
        let plan = plan_of(&scene).expect("plan");
        let p = plan.steps_per_period.expect("aligned");
        assert!((p as f64 * plan.dt - period).abs() <= 4.0 * f64::EPSILON * period);
        assert!(plan.record_phases().expect("phases") >= 10);
        for steady in [text(0.0, 2.0), text(0.1, 0.0)] {
            let scene = Scene::from_toml(&steady).expect("scene");
            assert_eq!(forcing_period(&scene), None);
            assert_eq!(plan_of(&scene).expect("plan").steps_per_period, None);
        }
    }

    #[test]
    fn a_default_run_records_at_the_same_phases_every_period() {
        // fig. 1a at its defaults but shorter and smaller (the plan's cadences come from T/10
        // records and t_end/10 snapshots, both whole divisors or multiples of P).
        let mut scene = bundled("paper/fig1a").expect("bundled");
        scene.particles.count = 200;
        scene.run.t_end = 100.0;
        let mut sim = crate::sim::Simulation::new(scene).expect("simulation");
        sim.run(&mut |_, _| std::ops::ControlFlow::Continue(())).expect("run");
        let plan = sim.plan();
        let m = plan.record_phases().expect("phases") as f64;
        assert_eq!(m, 100.0, "one record per tau = T/100");
        let t = &sim.series().t;
        assert_eq!(t.len(), 1 + 100 * m as usize / 10, "t = 0 and every T/m up to t_end");
        for &ti in t {
            // t = step dt with step a multiple of P/m: the phase count t m / T is whole to
            // round-off (a relative 1e-12 of t covers the products of ~1e5 steps).
            let k = ti * m / 10.0;
            assert!((k - k.round()).abs() <= 1e-9 * k.max(1.0), "t = {ti} is not on the phase grid");
        }
    }

    #[test]
    fn a_period_too_long_to_count_in_steps_is_not_aligned_and_says_so() {
        // Found by the Python fuzz tests: flow.period = 6e16 made the step counts overflow.
        for dt in [None, Some(1e-3)] {
            let mut scene = bundled("paper/fig1a").expect("bundled");
            if let crate::scene::FlowSpec::Sine { period, .. } = &mut scene.flow {
                *period = 5.959405947095534e16;
            }
            scene.run.t_end = 1.0;
            if let Some(dt) = dt {
                scene.run.dt = Auto::Value(dt);
            }
            let plan = plan_of(&scene).expect("plan");
            assert_eq!(plan.steps_per_period, None);
            assert!(plan.warnings.iter().any(|w| w.contains("not aligned")), "{:?}", plan.warnings);
        }
        // Two given counts per period that fit one at a time but whose lcm overflows a u64: T =
        // 1e9 is about 7.9e11 steps; records at m1 (odd, about half of that) make P = 2 m1;
        // snapshots at m2 = m1 + 2 (coprime to 2 m1) would need 2 m1 m2 ~ 3e23 steps. The
        // second is moved to a divisor of P, not wrapped around.
        let mut scene = bundled("paper/fig1a").expect("bundled");
        let big = 1e9;
        if let crate::scene::FlowSpec::Sine { period, .. } = &mut scene.flow {
            *period = big;
        }
        scene.output.phase_align = false;
        let p_old = (big / plan_of(&scene).expect("plan").dt).round() as u64;
        let m1 = p_old / 2 + if (p_old / 2).is_multiple_of(2) { 1 } else { 2 };
        let m2 = m1 + 2;
        scene.output.phase_align = true;
        scene.output.every = Auto::Value(big / m1 as f64);
        scene.output.snapshot_every = Auto::Value(big / m2 as f64);
        let plan = plan_of(&scene).expect("plan");
        assert_eq!(plan.steps_per_period, Some(2 * m1));
        assert_eq!(plan.record_every, 2);
        // The nearest divisor of 2 m1 to m2 is m1 (T/m1 is within 5e-12 of the asked T/m2, too
        // close to warn about).
        assert_eq!(plan.snapshot_every, 2);
    }
}
