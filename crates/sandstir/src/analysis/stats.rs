//! Steady-state statistics of a run's time series (docs/model.md 6 and 7): where the steady
//! state starts, block averages with standard errors, and the summary numbers (D, E, collision
//! rate) that `sandstir plot`, the sweeps and the reproduction report. With a flow period the
//! summary's D and E are phase-uniform averages over whole periods, and their stroboscopic
//! values at phase 0 come with them (docs/model.md 7.1, [`super::phases`]).
//!
//! This is the one home of the steady-state rule: `sandstir.stats` in Python and the CLI call
//! it, so a number means the same thing wherever it is printed.
//!
//! **Block averages.** Records a few flow periods apart are correlated, so the naive standard
//! error of their mean is too small. The steady part is cut into `blocks` contiguous blocks and
//! the spread of the block means gives the error bar (with fewer than two blocks it is NaN,
//! never a made-up number).
//!
//! **The steady-state rule** (the paper's "energy fluctuations are a small percentage of E",
//! made precise): the run is steady from the first record i0 such that, over every window of
//! `window` records from i0 on, the energy's relative fluctuation (standard deviation / mean of
//! the window) is at most `rel` and the window mean lies within `rel` of the mean over
//! [i0, end], and the means of the two halves of [i0, end] agree within `rel` as well (a slow
//! drift whose every window looks steady is not a steady state). At least `2 window` records
//! must remain, so the last few records alone never make a steady state. The first such i0 is
//! found exactly, in O(n), from running sums and suffix extremes of the window means. Under periodic forcing E oscillates within each period (by about 9 % in
//! the paper's series 1), so with a `period` the rule runs on the means of E over whole periods
//! [k T, (k + 1) T) and `window` counts periods.

use crate::error::{Error, Result};
use crate::sim::Series;

/// Relative energy fluctuation below which a window counts as steady (the paper's "a small
/// percentage of E").
pub const STEADY_REL: f64 = 0.05;

/// Records (or periods) per window of the steady-state rule.
pub const STEADY_WINDOW: usize = 10;

/// Blocks of a block average by default.
pub const BLOCKS: usize = 10;

/// A mean with its standard error from `blocks` block means (`se` is NaN for one block).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Mean of the block means (the mean of the records that fill whole blocks).
    pub mean: f64,
    /// Standard deviation of the block means (n - 1 normalisation) over sqrt(blocks).
    pub se: f64,
    /// Number of blocks used.
    pub blocks: usize,
}

/// Mean of `x` and its standard error from `blocks` equal contiguous blocks. Records that do
/// not fill a whole block are dropped from the end; fewer records than blocks gives one block
/// per record.
pub fn block_average(x: &[f64], blocks: usize) -> Result<Estimate> {
    if blocks < 1 {
        return Err(Error::param("blocks", blocks, "must be at least 1"));
    }
    if x.is_empty() {
        return Err(Error::Inconsistent("block_average: the series is empty".into()));
    }
    let k = blocks.min(x.len());
    let per = x.len() / k;
    let means: Vec<f64> = x[..k * per].chunks_exact(per).map(mean).collect();
    let m = mean(&means);
    let se = if k > 1 {
        let ss: f64 = means.iter().map(|b| (b - m) * (b - m)).sum();
        (ss / (k - 1) as f64).sqrt() / (k as f64).sqrt()
    } else {
        f64::NAN
    };
    Ok(Estimate { mean: m, se, blocks: k })
}

/// The parameters of the steady-state rule (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyRule {
    /// Largest relative fluctuation of a steady window, in (0, 1).
    pub rel: f64,
    /// Records (or periods, with `period`) per window, at least 2.
    pub window: usize,
    /// Flow period: run the rule on period means of E.
    pub period: Option<f64>,
}

impl Default for SteadyRule {
    fn default() -> Self {
        SteadyRule { rel: STEADY_REL, window: STEADY_WINDOW, period: None }
    }
}

impl SteadyRule {
    fn validate(&self) -> Result<()> {
        if !(self.rel > 0.0 && self.rel < 1.0) {
            return Err(Error::param("rel", self.rel, "must be in (0, 1)"));
        }
        if self.window < 2 {
            return Err(Error::param("window", self.window, "must be at least 2"));
        }
        if let Some(p) = self.period
            && !(p.is_finite() && p > 0.0)
        {
            return Err(Error::param("period", p, "must be a finite number > 0"));
        }
        Ok(())
    }
}

/// Index of the first record of the steady state of the energy series `e` at times `t`, or
/// `None` if the series never settles (module doc). A series of zero energies (tracers at rest)
/// is steady from 0.
pub fn steady_start(t: &[f64], e: &[f64], rule: &SteadyRule) -> Result<Option<usize>> {
    if t.len() != e.len() {
        return Err(Error::Inconsistent(format!("t has {} records but energy has {}", t.len(), e.len())));
    }
    rule.validate()?;
    match rule.period {
        None => Ok(steady_start_records(e, rule.rel, rule.window)),
        Some(period) => steady_start_periods(t, e, rule.rel, rule.window, period),
    }
}

/// The rule on period means: the first record of the first steady whole period. The period
/// holding the last record may be cut short and is left out; periods without records are
/// skipped.
fn steady_start_periods(t: &[f64], e: &[f64], rel: f64, window: usize, period: f64) -> Result<Option<usize>> {
    if t.is_empty() || t.iter().any(|v| !v.is_finite()) {
        return Ok(None);
    }
    if t.windows(2).any(|w| w[1] < w[0]) {
        return Err(Error::Inconsistent("t must be non-decreasing to be cut into periods".into()));
    }
    let k: Vec<i64> = t.iter().map(|v| (v / period).floor() as i64).collect();
    let last_whole = (t[t.len() - 1] / period).floor() as i64 - 1;
    let mut first_rec = Vec::new();
    let mut means = Vec::new();
    let mut i = 0;
    while i < k.len() && k[i] <= last_whole {
        let j = i + k[i..].iter().take_while(|&&p| p == k[i]).count();
        first_rec.push(i);
        means.push(mean(&e[i..j]));
        i = j;
    }
    Ok(steady_start_records(&means, rel, window).map(|j| first_rec[j]))
}

/// The rule on the records themselves.
fn steady_start_records(e: &[f64], rel: f64, window: usize) -> Option<usize> {
    let n = e.len();
    if n < 2 * window || e.iter().any(|v| !v.is_finite()) {
        return None;
    }
    if e.iter().all(|&v| v == 0.0) {
        return Some(0);
    }
    // Rolling mean and variance of the windows starting at each record, from running sums.
    let (mut c1, mut c2) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    for i in 0..n {
        c1[i + 1] = c1[i] + e[i];
        c2[i + 1] = c2[i] + e[i] * e[i];
    }
    let starts = n - window + 1;
    let w = window as f64;
    let m: Vec<f64> = (0..starts).map(|i| (c1[i + window] - c1[i]) / w).collect();
    let quiet = |i: usize| {
        let var = ((c2[i + window] - c2[i]) / w - m[i] * m[i]).max(0.0);
        var.sqrt() <= rel * m[i].abs()
    };
    // Every window from i0 on must be quiet: i0 comes after the last noisy window.
    let first = (0..starts).rev().find(|&i| !quiet(i)).map_or(0, |i| i + 1);
    // Suffix extremes of the window means, so each candidate i0 is checked in O(1): all later
    // window means lie within rel of the tail mean iff the largest and the smallest do.
    let (mut hi, mut lo) = (vec![f64::NEG_INFINITY; starts + 1], vec![f64::INFINITY; starts + 1]);
    for i in (0..starts).rev() {
        hi[i] = hi[i + 1].max(m[i]);
        lo[i] = lo[i + 1].min(m[i]);
    }
    (first..=n - 2 * window).find(|&i0| {
        let tail = (c1[n] - c1[i0]) / (n - i0) as f64;
        let tol = rel * tail.abs();
        let mid = i0 + (n - i0) / 2;
        let first_half = (c1[mid] - c1[i0]) / (mid - i0) as f64;
        let second_half = (c1[n] - c1[mid]) / (n - mid) as f64;
        hi[i0] - tail <= tol && tail - lo[i0] <= tol && (second_half - first_half).abs() <= tol
    })
}

/// Steady-state numbers of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Whether the rule found a steady state. If not, the averages are over the second half.
    pub steady: bool,
    /// Time the steady state starts (NaN when not steady).
    pub steady_from: f64,
    /// D over the averaging window: the block average of the records, or with a flow period
    /// its phase-uniform average over the whole periods of the window (super::phases), with
    /// block errors over periods.
    pub dispersion: Estimate,
    /// E, averaged as D is.
    pub energy: Estimate,
    /// With a flow period: D's stroboscopic value at phase 0 (the switch of the sine flow).
    pub dispersion_stroboscopic: Option<Estimate>,
    /// With a flow period: E's stroboscopic value at phase 0.
    pub energy_stroboscopic: Option<Estimate>,
    /// Whole periods the phase averages use (0 without a flow period, or when the window
    /// holds no whole period and the records were averaged plainly).
    pub periods: usize,
    /// Collisions per particle per unit time over the window (each collision involves two
    /// particles, so the per-particle collision frequency is twice this).
    pub collision_rate: f64,
    /// Records in the window.
    pub records: usize,
}

/// The steady-state summary of `series` for `n` particles (see [`summarize_columns`]).
pub fn summarize(series: &Series, n: u64, blocks: usize, rule: &SteadyRule) -> Result<Summary> {
    let collisions: Vec<f64> = series.collisions.iter().map(|&c| c as f64).collect();
    summarize_columns(&series.t, &series.energy, &series.dispersion, &collisions, n, blocks, rule)
}

/// The steady-state summary of the columns of a series (time, E, D, cumulative collisions) for
/// `n` particles: D and E block-averaged over the steady part (over the second half when the
/// rule finds none), and the collision rate there.
pub fn summarize_columns(
    t: &[f64],
    energy: &[f64],
    dispersion: &[f64],
    collisions: &[f64],
    n: u64,
    blocks: usize,
    rule: &SteadyRule,
) -> Result<Summary> {
    if n < 1 {
        return Err(Error::param("n", n, "must be at least 1"));
    }
    if t.len() < 2 {
        return Err(Error::Inconsistent(format!(
            "the series has {} records: at least 2 are needed",
            t.len()
        )));
    }
    if dispersion.len() != t.len() || collisions.len() != t.len() {
        return Err(Error::Inconsistent(format!(
            "t has {} records but dispersion has {} and collisions {}",
            t.len(),
            dispersion.len(),
            collisions.len()
        )));
    }
    let (i0, steady) = window_start(t, energy, rule)?;
    let last = t.len() - 1;
    let span = t[last] - t[i0];
    let rate = if span > 0.0 { (collisions[last] - collisions[i0]) / (n as f64 * span) } else { f64::NAN };
    let phase = |x: &[f64], period: f64| {
        super::phases::phase_profile(t, x, period, t[i0], record_bins(t, period), 0.0, blocks).ok()
    };
    let profiles = rule.period.and_then(|p| phase(dispersion, p).zip(phase(energy, p)));
    let (d, e, d_strobe, e_strobe, periods) = match profiles {
        Some((d, e)) => (d.uniform, e.uniform, Some(d.strobe), Some(e.strobe), d.periods),
        None => {
            (block_average(&dispersion[i0..], blocks)?, block_average(&energy[i0..], blocks)?, None, None, 0)
        }
    };
    Ok(Summary {
        steady,
        steady_from: if steady { t[i0] } else { f64::NAN },
        dispersion: d,
        energy: e,
        dispersion_stroboscopic: d_strobe,
        energy_stroboscopic: e_strobe,
        periods,
        collision_rate: rate,
        records: t.len() - i0,
    })
}

/// The first record of the averaging window of a series of at least two records, and whether
/// it is the steady state's start: the rule's first steady record, else the middle record (the
/// second half), and never one of the last two.
pub fn window_start(t: &[f64], energy: &[f64], rule: &SteadyRule) -> Result<(usize, bool)> {
    if t.len() < 2 {
        return Err(Error::Inconsistent(format!(
            "the series has {} records: at least 2 are needed",
            t.len()
        )));
    }
    let found = steady_start(t, energy, rule)?;
    Ok((found.unwrap_or(t.len() / 2).min(t.len() - 2), found.is_some()))
}

/// The number of phase bins that records at times `t` resolve in a flow of period `period`:
/// T over the median record spacing, rounded (the record phases when records sit at fixed
/// phases); 1 when records are a period or more apart.
pub fn record_bins(t: &[f64], period: f64) -> usize {
    let mut gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).filter(|g| *g > 0.0).collect();
    if gaps.is_empty() {
        return 1;
    }
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    (period / median).round().max(1.0) as usize
}

/// The clustering verdict on a mean index of dispersion `d` with standard error `se`
/// (docs/model.md 7): "clustered" when D exceeds the null value 1 by more than 3 se,
/// "sub-Poisson" when it falls below by as much, "homogeneous" in between, "undetermined" when
/// either number is not finite.
pub fn verdict(d: f64, se: f64) -> &'static str {
    if !(d.is_finite() && se.is_finite()) {
        "undetermined"
    } else if d - 1.0 > 3.0 * se {
        "clustered"
    } else if 1.0 - d > 3.0 * se {
        "sub-Poisson"
    } else {
        "homogeneous"
    }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A relaxation E = 1 + exp(-t/5) sampled at 0.1: within 5 % of its end value once
    /// exp(-t/5) is small against the window's spread.
    fn relaxation() -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..400).map(|i| 0.1 * i as f64).collect();
        let e = t.iter().map(|t| 1.0 + (-t / 5.0).exp()).collect();
        (t, e)
    }

    #[test]
    fn block_average_of_known_blocks() {
        // Blocks of means 1, 2, 3, 4: mean 2.5, sd of the means sqrt(5/3), se sqrt(5/3)/2.
        let x = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 99.0];
        let b = block_average(&x, 4).unwrap();
        assert_eq!(b.blocks, 4);
        assert!((b.mean - 2.5).abs() < 1e-15);
        assert!((b.se - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-15);
        let one = block_average(&[3.0], 10).unwrap();
        assert_eq!((one.mean, one.blocks), (3.0, 1));
        assert!(one.se.is_nan());
        assert!(block_average(&[], 3).is_err());
        assert!(block_average(&x, 0).is_err());
    }

    #[test]
    fn steady_start_after_a_relaxation_and_never_for_a_drift() {
        let (t, e) = relaxation();
        let rule = SteadyRule::default();
        let i = steady_start(&t, &e, &rule).unwrap().expect("settles");
        // Brute force: the first i0 where every later window is quiet and close to the mean.
        let ok = |i0: usize| {
            let tail = mean(&e[i0..]);
            e.len() - i0 >= 20
                && (i0..=e.len() - 10).all(|a| {
                    let w = &e[a..a + 10];
                    let m = mean(w);
                    let sd = (w.iter().map(|v| v * v).sum::<f64>() / 10.0 - m * m).max(0.0).sqrt();
                    sd <= 0.05 * m && (m - tail).abs() <= 0.05 * tail
                })
                && {
                    let mid = i0 + (e.len() - i0) / 2;
                    (mean(&e[i0..mid]) - mean(&e[mid..])).abs() <= 0.05 * tail
                }
        };
        assert!(ok(i) && (0..i).all(|j| !ok(j)), "rule {i} against brute force");
        // Growth by e^(1/4) per time unit: the last 20 records (2 time units) alone span 65 %.
        let drift: Vec<f64> = t.iter().map(|t| (t / 4.0).exp()).collect();
        assert_eq!(steady_start(&t, &drift, &rule).unwrap(), None);
        // A linear drift of 5 % of E per 10 records at the end: each window is quiet and within
        // 5 % of the mean of the last 20 records, but their two halves differ by 9 %.
        let slow: Vec<f64> = (0..100).map(|i| 1.0 + 0.05 * i as f64).collect();
        assert_eq!(steady_start(&t[..100], &slow, &rule).unwrap(), None);
        assert_eq!(steady_start(&t, &vec![0.0; t.len()], &rule).unwrap(), Some(0));
        assert_eq!(steady_start(&t[..19], &e[..19], &rule).unwrap(), None);
        assert!(steady_start(&t, &e[..3], &rule).is_err());
        assert!(steady_start(&t, &e, &SteadyRule { rel: 1.5, ..rule }).is_err());
    }

    #[test]
    fn period_means_make_an_oscillating_series_steady() {
        // E oscillates by 20 % within each period of 1 around a constant: never steady on the
        // records, steady from the first record on period means.
        let t: Vec<f64> = (0..1000).map(|i| 0.05 * i as f64).collect();
        let e: Vec<f64> = t.iter().map(|t| 1.0 + 0.2 * (std::f64::consts::TAU * t).sin()).collect();
        let raw = SteadyRule { window: 10, ..SteadyRule::default() };
        assert_eq!(steady_start(&t, &e, &raw).unwrap(), None);
        let per = SteadyRule { period: Some(1.0), ..raw };
        assert_eq!(steady_start(&t, &e, &per).unwrap(), Some(0));
    }

    #[test]
    fn summary_rates_and_fallback() {
        let mut s = Series::default();
        for i in 0..101 {
            s.t.push(i as f64);
            s.energy.push(1.0);
            s.temperature.push(0.5);
            s.dispersion.push(2.0);
            s.collisions.push(500 * i);
            s.dissipated.push(0.0);
        }
        let sum = summarize(&s, 100, 10, &SteadyRule::default()).unwrap();
        assert!(sum.steady && sum.steady_from == 0.0);
        assert!((sum.collision_rate - 5.0).abs() < 1e-12);
        assert_eq!((sum.dispersion.mean, sum.dispersion.se, sum.records), (2.0, 0.0, 101));
        for (i, e) in s.energy.iter_mut().enumerate() {
            *e = 1.0 + i as f64;
        }
        let fallback = summarize(&s, 100, 10, &SteadyRule::default()).unwrap();
        assert!(!fallback.steady && fallback.steady_from.is_nan() && fallback.records == 51);
    }

    #[test]
    fn verdict_uses_three_standard_errors() {
        assert_eq!(verdict(1.31, 0.1), "clustered");
        assert_eq!(verdict(1.29, 0.1), "homogeneous");
        assert_eq!(verdict(0.69, 0.1), "sub-Poisson");
        assert_eq!(verdict(f64::NAN, 0.1), "undetermined");
    }
}
