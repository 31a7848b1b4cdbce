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
//! made precise, plus a drift test on D): the run is steady from the first record i0 that
//! passes both of these tests.
//!
//! *E's rule.* Over every window of `window` records from i0 on, the energy's relative
//! fluctuation (standard deviation / mean of the window) is at most `rel` and the window mean
//! lies within `rel` of the mean over [i0, end], and the means of the two halves of [i0, end]
//! agree within `rel` as well (a slow drift whose every window looks steady is not a steady
//! state).
//!
//! *D's drift test.* E can settle long before the grains' arrangement does (fig. 3a: E stays
//! within 8 % from t = 80 on while D climbs from 1.4 to 2.7 until t = 350). A single D record fluctuates by about
//! 14 % at N = 500 (docs/model.md 7: sd 0.142 of the null D), so a relative-fluctuation test
//! like E's would either never pass or pass a drift. Instead [i0, end] is cut into 2b blocks,
//! b = [`DRIFT_BLOCKS`] per half (fewer if a half is shorter, at least 3), and three
//! comparisons of the block means must all pass, each aimed at one way a series can fail to be
//! stationary:
//! - *halves* (a ramp): the means of the two halves agree within [`drift_threshold`] combined
//!   standard errors, each half's error coming from the scatter of its b block means about a
//!   straight line fitted through them (residual sum of squares over (b - 2) b). The line
//!   keeps a drift from inflating its own error bar: with the plain scatter a noiseless ramp
//!   scores only 5 (b = 5), too close to any threshold to be caught reliably when every i0 is
//!   tried.
//! - *onset* (a relaxation that lingers at the start of [i0, end]): the first block agrees with
//!   the mean of the other 2b - 1 within [`onset_threshold`] standard errors, estimated from
//!   the scatter of those 2b - 1 about a line. Such a relaxation is diluted in the first half's
//!   mean and inflates that half's scatter, so the halves alone pass it too early (at i0 = 0
//!   for D = 4 - 3 exp(-t/40) over 400 records); the idea is Geweke's diagnostic, the start of
//!   a chain against a reference it does not contaminate.
//! - *change point* (a switch between two levels, wherever it falls): no split of the 2b block
//!   means into an earlier and a later group separates them by more than
//!   [`change_threshold`] standard errors of the pooled within-group scatter.
//!
//! For a stationary series whose block means are independent and Gaussian, the halves and
//! onset statistics are exactly Student's t (each difference of means is independent of the
//! residuals about the lines), with 2 (b - 2) and 2b - 3 degrees of freedom, and the largest
//! split statistic has a fixed law, tabulated by Monte Carlo. Each threshold is its law's
//! 99.5 % point (two-sided for the t), so the test fails at a given i0 with probability at most
//! [`DRIFT_FALSE_ALARM`] = 1.5 % (measured: 1.55 % over 4000 white-noise series of 200 records,
//! in the unit test; the three parts overlap little). A false alarm only delays the steady
//! start, to the next i0 that passes (by 2.5 records on average in those series). Records
//! correlated over more than a block make the block errors too small and false alarms more
//! frequent (measured: 1.6 % and 2.15 % for AR(1) noise of lag-one correlation 0.5 and 0.8).
//! A series whose D is nowhere finite (no box counts) is not watched.
//!
//! *Length.* At least `2 window` records must remain, and i0 lies in the first half of the
//! series (i0 <= n/2), so the steady part is at least as long as the transient. A short tail
//! cannot tell a plateau from the end of a slow climb: on a noisy ramp of D (1 to 4 over the
//! run, 14 % noise per record) the drift test above alone passes at about 70 % of the run,
//! because the last 30 % hold too little of the ramp to show it against the noise (measured
//! with the halves part alone on 20 seeds: starts at 66-82 % of the run). Requiring
//! half the run is the usual remedy of truncation rules (White's MSER rejects a truncation
//! point in the second half); such a run is reported as not steady and averaged over its
//! second half, the window it would have had anyway.
//!
//! The first i0 passing both is found in O(n): E's rule from running sums and suffix extremes
//! of the window means, D's test from running sums of D (taken relative to its first value, so
//! a constant D has no round-off) at O(blocks) per candidate. Under periodic forcing E
//! oscillates within each period (by about 9 % in the paper's series 1), so with a `period` both
//! tests run on the means of E and of D over whole periods [k T, (k + 1) T) and `window` counts
//! periods.

use crate::error::{Error, Result};
use crate::sim::Series;

/// Relative energy fluctuation below which a window counts as steady (the paper's "a small
/// percentage of E").
pub const STEADY_REL: f64 = 0.05;

/// Records (or periods) per window of the steady-state rule.
pub const STEADY_WINDOW: usize = 10;

/// Blocks of a block average by default.
pub const BLOCKS: usize = 10;

/// Blocks per half of [i0, end] in D's drift test (module doc): 2 x 5 = [`BLOCKS`] blocks over
/// the steady part.
pub const DRIFT_BLOCKS: usize = 5;

/// Probability that D's drift test fails at one i0 for a stationary series with independent
/// Gaussian block means, at most (module doc): each of its three parts fails with probability
/// 0.5 %.
pub const DRIFT_FALSE_ALARM: f64 = 0.015;

/// The threshold of the halves part of D's drift test, in combined standard errors, for `b`
/// blocks per half (3 to [`DRIFT_BLOCKS`]): the two-sided 0.5 % quantile of Student's t with
/// 2 (b - 2) degrees of freedom, t_0.9975 = 14.089, 5.598 and 4.317 for 2, 4 and 6.
pub fn drift_threshold(b: usize) -> f64 {
    match b {
        0..=3 => 14.089_047,
        4 => 5.597_568,
        _ => 4.316_827,
    }
}

/// The threshold of the onset part of D's drift test (the first of the 2b blocks against the
/// others), in standard errors: the two-sided 0.5 % quantile of Student's t with 2b - 3
/// degrees of freedom, t_0.9975 = 7.453, 4.773 and 4.029 for 3, 5 and 7.
pub fn onset_threshold(b: usize) -> f64 {
    match b {
        0..=3 => 7.453_319,
        4 => 4.773_341,
        _ => 4.029_337,
    }
}

/// The threshold of the change-point part of D's drift test (the best split of the 2b block
/// means into an earlier and a later group), in standard errors, for `b` blocks per half (3 to
/// [`DRIFT_BLOCKS`]): the 99.5 % quantile of the largest of the 2b - 1 split statistics for
/// independent Gaussian block means, 8.61, 6.35 and 5.51 for 6, 8 and 10 blocks (Monte Carlo,
/// 4 x 10^6 sets each, quantile uncertain by 0.01). Each split statistic alone is Student's t
/// with 2b - 2 degrees of freedom; the maximum over splits needs the larger threshold.
pub fn change_threshold(b: usize) -> f64 {
    match b {
        0..=3 => 8.61,
        4 => 6.35,
        _ => 5.51,
    }
}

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

/// Index of the first record of the steady state of the energy series `e` and the dispersion
/// series `d` at times `t`, or `None` if the series never settles (module doc). Without `d`
/// only E's rule applies. A series of zero energies (tracers at rest) passes E's rule from 0.
pub fn steady_start(t: &[f64], e: &[f64], d: Option<&[f64]>, rule: &SteadyRule) -> Result<Option<usize>> {
    if t.len() != e.len() {
        return Err(Error::Inconsistent(format!("t has {} records but energy has {}", t.len(), e.len())));
    }
    if let Some(d) = d
        && d.len() != t.len()
    {
        return Err(Error::Inconsistent(format!("t has {} records but dispersion has {}", t.len(), d.len())));
    }
    rule.validate()?;
    // D is watched unless it was never measured.
    let d = d.filter(|d| d.iter().any(|v| v.is_finite()));
    match rule.period {
        None => Ok(steady_start_records(e, d, rule.rel, rule.window)),
        Some(period) => steady_start_periods(t, e, d, rule.rel, rule.window, period),
    }
}

/// The rule on period means: the first record of the first steady whole period. The period
/// holding the last record may be cut short and is left out; periods without records are
/// skipped.
fn steady_start_periods(
    t: &[f64],
    e: &[f64],
    d: Option<&[f64]>,
    rel: f64,
    window: usize,
    period: f64,
) -> Result<Option<usize>> {
    if t.is_empty() || t.iter().any(|v| !v.is_finite()) {
        return Ok(None);
    }
    if t.windows(2).any(|w| w[1] < w[0]) {
        return Err(Error::Inconsistent("t must be non-decreasing to be cut into periods".into()));
    }
    let k: Vec<i64> = t.iter().map(|v| (v / period).floor() as i64).collect();
    let last_whole = (t[t.len() - 1] / period).floor() as i64 - 1;
    let mut first_rec = Vec::new();
    let mut e_means = Vec::new();
    let mut d_means = Vec::new();
    let mut i = 0;
    while i < k.len() && k[i] <= last_whole {
        let j = i + k[i..].iter().take_while(|&&p| p == k[i]).count();
        first_rec.push(i);
        e_means.push(mean(&e[i..j]));
        if let Some(d) = d {
            d_means.push(mean(&d[i..j]));
        }
        i = j;
    }
    let d_means = d.map(|_| d_means.as_slice());
    Ok(steady_start_records(&e_means, d_means, rel, window).map(|j| first_rec[j]))
}

/// The rule on the records themselves.
fn steady_start_records(e: &[f64], d: Option<&[f64]>, rel: f64, window: usize) -> Option<usize> {
    let n = e.len();
    if n < 2 * window || e.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let drift = match d {
        Some(d) => Some(DriftTest::new(d)?),
        None => None,
    };
    let d_ok = |i0: usize| drift.as_ref().is_none_or(|t| t.passes(i0));
    // The last candidate: 2 windows remain and the steady part is at least half the series.
    let last = (n - 2 * window).min(n / 2);
    if e.iter().all(|&v| v == 0.0) {
        return (0..=last).find(|&i0| d_ok(i0));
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
    (first..=last).find(|&i0| {
        let tail = (c1[n] - c1[i0]) / (n - i0) as f64;
        let tol = rel * tail.abs();
        let mid = i0 + (n - i0) / 2;
        let first_half = (c1[mid] - c1[i0]) / (mid - i0) as f64;
        let second_half = (c1[n] - c1[mid]) / (n - mid) as f64;
        hi[i0] - tail <= tol && tail - lo[i0] <= tol && (second_half - first_half).abs() <= tol && d_ok(i0)
    })
}

/// D's drift test (module doc) for every i0 of one series, each in O([`DRIFT_BLOCKS`]).
struct DriftTest {
    /// Running sums of d - d[0].
    c: Vec<f64>,
}

/// Mean of `y` and the residual sum of squares of `y` about its least-squares line against
/// the index (`y.len()` >= 3).
fn line_rss(y: &[f64]) -> (f64, f64) {
    let m = mean(y);
    let x = |j: usize| j as f64 - 0.5 * (y.len() - 1) as f64;
    let sxx: f64 = (0..y.len()).map(|j| x(j) * x(j)).sum();
    let slope = y.iter().enumerate().map(|(j, v)| x(j) * (v - m)).sum::<f64>() / sxx;
    (m, y.iter().enumerate().map(|(j, v)| (v - m - slope * x(j)).powi(2)).sum())
}

/// Whether no split of the block means `y` into an earlier group y[..k] and a later one
/// y[k..] separates them by more than `threshold` standard errors: |mean_a - mean_b| <=
/// threshold s_p sqrt(1/k + 1/(m - k)) for every k, s_p^2 being the pooled within-group
/// variance (m - 2 degrees of freedom). Written without a division, so identical blocks pass.
fn no_change_point(y: &[f64], threshold: f64) -> bool {
    let m = y.len();
    let (mut s, mut q) = (0.0, 0.0);
    let (total, total_q): (f64, f64) = (y.iter().sum(), y.iter().map(|v| v * v).sum());
    (1..m).all(|k| {
        s += y[k - 1];
        q += y[k - 1] * y[k - 1];
        let (na, nb) = (k as f64, (m - k) as f64);
        let (ma, mb) = (s / na, (total - s) / nb);
        let ss = ((q - na * ma * ma) + (total_q - q - nb * mb * mb)).max(0.0);
        (ma - mb).powi(2) <= threshold * threshold * ss / (m - 2) as f64 * (1.0 / na + 1.0 / nb)
    })
}

impl DriftTest {
    /// `None` when a record of `d` is not finite (such a series never passes).
    fn new(d: &[f64]) -> Option<DriftTest> {
        if d.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let d0 = d.first().copied().unwrap_or(0.0);
        let mut c = vec![0.0; d.len() + 1];
        for (i, v) in d.iter().enumerate() {
            c[i + 1] = c[i] + (v - d0);
        }
        Some(DriftTest { c })
    }

    /// The means of `blocks` equal blocks of the records [a, b), written to `out` (the records
    /// past the last whole block left out, as in [`block_average`]).
    fn blocks(&self, a: usize, b: usize, out: &mut [f64]) {
        let per = (b - a) / out.len();
        for (j, m) in out.iter_mut().enumerate() {
            let s = a + j * per;
            *m = (self.c[s + per] - self.c[s]) / per as f64;
        }
    }

    /// Whether [i0, end] passes both parts of the test (module doc); a half of fewer than three
    /// records cannot be tested and fails.
    fn passes(&self, i0: usize) -> bool {
        let n = self.c.len() - 1;
        let mid = i0 + (n - i0) / 2;
        let b = DRIFT_BLOCKS.min(mid - i0);
        if b < 3 {
            return false;
        }
        let mut means = [0.0; 2 * DRIFT_BLOCKS];
        let means = &mut means[..2 * b];
        self.blocks(i0, mid, &mut means[..b]);
        self.blocks(mid, n, &mut means[b..]);
        // Halves: se1^2 + se2^2, each half's se^2 being its RSS over (b - 2) b.
        let (m1, rss1) = line_rss(&means[..b]);
        let (m2, rss2) = line_rss(&means[b..]);
        let halves = (m2 - m1).abs() <= drift_threshold(b) * ((rss1 + rss2) / ((b - 2) * b) as f64).sqrt();
        // Onset: the first block against the other 2b - 1, whose scatter about a line gives
        // s^2 = RSS/(2b - 3), and Var(first - mean of the rest) = s^2 (1 + 1/(2b - 1)).
        let k = (2 * b - 1) as f64;
        let (rest, rss) = line_rss(&means[1..]);
        let onset =
            (means[0] - rest).abs() <= onset_threshold(b) * (rss / (k - 2.0) * (1.0 + 1.0 / k)).sqrt();
        halves && onset && no_change_point(means, change_threshold(b))
    }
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
    let (i0, steady) = window_start(t, energy, Some(dispersion), rule)?;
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
/// it is the steady state's start: the rule's first steady record (E's rule and, with
/// `dispersion`, D's drift test), else the middle record (the second half), and never one of
/// the last two.
pub fn window_start(
    t: &[f64],
    energy: &[f64],
    dispersion: Option<&[f64]>,
    rule: &SteadyRule,
) -> Result<(usize, bool)> {
    if t.len() < 2 {
        return Err(Error::Inconsistent(format!(
            "the series has {} records: at least 2 are needed",
            t.len()
        )));
    }
    let found = steady_start(t, energy, dispersion, rule)?;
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
        let i = steady_start(&t, &e, None, &rule).unwrap().expect("settles");
        // Brute force: the first i0 where every later window is quiet and close to the mean.
        let ok = |i0: usize| {
            let tail = mean(&e[i0..]);
            e.len() - i0 >= 20
                && i0 <= e.len() / 2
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
        assert_eq!(steady_start(&t, &drift, None, &rule).unwrap(), None);
        // A linear drift of 5 % of E per 10 records at the end: each window is quiet and within
        // 5 % of the mean of the last 20 records, but their two halves differ by 9 %.
        let slow: Vec<f64> = (0..100).map(|i| 1.0 + 0.05 * i as f64).collect();
        assert_eq!(steady_start(&t[..100], &slow, None, &rule).unwrap(), None);
        assert_eq!(steady_start(&t, &vec![0.0; t.len()], None, &rule).unwrap(), Some(0));
        assert_eq!(steady_start(&t[..19], &e[..19], None, &rule).unwrap(), None);
        assert!(steady_start(&t, &e[..3], None, &rule).is_err());
        assert!(steady_start(&t, &e, None, &SteadyRule { rel: 1.5, ..rule }).is_err());
    }

    #[test]
    fn period_means_make_an_oscillating_series_steady() {
        // E oscillates by 20 % within each period of 1 around a constant: never steady on the
        // records, steady from the first record on period means.
        let t: Vec<f64> = (0..1000).map(|i| 0.05 * i as f64).collect();
        let e: Vec<f64> = t.iter().map(|t| 1.0 + 0.2 * (std::f64::consts::TAU * t).sin()).collect();
        let raw = SteadyRule { window: 10, ..SteadyRule::default() };
        assert_eq!(steady_start(&t, &e, None, &raw).unwrap(), None);
        let per = SteadyRule { period: Some(1.0), ..raw };
        assert_eq!(steady_start(&t, &e, None, &per).unwrap(), Some(0));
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

    /// `n` standard normal deviates of the analysis stream `seed` (AR(1) with lag-one
    /// correlation `phi`, unit variance; `phi` = 0 is white noise).
    fn noise(seed: u64, n: usize, phi: f64) -> Vec<f64> {
        let mut s = crate::rng::stream(seed, crate::rng::Purpose::Analysis, 17, 0);
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                x = phi * x + (1.0 - phi * phi).sqrt() * s.normal();
                x
            })
            .collect()
    }

    #[test]
    fn a_drift_of_d_at_constant_e_is_not_steady() {
        let n = 400;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let e = vec![1.0; n];
        let rule = SteadyRule::default();
        assert_eq!(steady_start(&t, &e, None, &rule).unwrap(), Some(0), "E alone is steady at once");
        // A noiseless ramp: the block means lie on a line, the residuals are round-off, and
        // every i0 fails.
        let ramp: Vec<f64> = t.iter().map(|t| 1.0 + 3.0 * t / n as f64).collect();
        assert_eq!(steady_start(&t, &e, Some(&ramp), &rule).unwrap(), None);
        // The ramp with 14 % noise per record (the null sd at N = 500), 50 seeds. At the last
        // candidate, i0 = n/2, each half holds 100 records and the half means differ by
        // 0.0075 x 100 = 0.75; the noise of a block of 20 records is about 0.42/sqrt(20) =
        // 0.094, so the combined se is 0.094 sqrt(2/5) = 0.059 and the drift 12.7 se. Passing
        // the 4.32 threshold would need the residual scatter (6 degrees of freedom) to come out
        // 2.9 times too large: chi2_6/6 > 8.6, probability below 1e-8 per i0.
        for seed in 0..50 {
            let x = noise(seed, n, 0.0);
            let d: Vec<f64> = ramp.iter().zip(&x).map(|(m, z)| m * (1.0 + 0.14 * z)).collect();
            assert_eq!(steady_start(&t, &e, Some(&d), &rule).unwrap(), None, "seed {seed}");
        }
        // A switch between two levels, 2 then 4 (fig. 3c's two states), at t = 250: every
        // candidate i0 <= 200 keeps at least 50 records of the first level, and the split at
        // the switch separates groups 2 apart whose block noise is 0.3/sqrt(20) = 0.07, about 30
        // standard errors against the threshold 5.5.
        let switch: Vec<f64> = t
            .iter()
            .zip(noise(99, n, 0.0))
            .map(|(t, z)| (if *t < 250.0 { 2.0 } else { 4.0 }) + 0.3 * z)
            .collect();
        assert_eq!(steady_start(&t, &e, Some(&switch), &rule).unwrap(), None);
    }

    #[test]
    fn a_relaxation_of_d_is_steady_only_once_it_has_faded() {
        // D = 4 - 3 exp(-t/40) with 14 % noise, 400 records, 20 seeds. The deficit left at the
        // start, 3 exp(-i0/40), is 2.7 at i0 = 4, and its mean over the first block of 40
        // records 2.7 (1 - 1/e) = 1.7: more than 10 se of the onset part (block noise under
        // 0.1). Over 2000 seeds of this
        // series the earliest start was 23 (1 % quantile 32, median 58, latest 136). The
        // bounds: later than 10 records, and found by n/2 (once the relaxation has faded the
        // series is stationary, and failing at every one of the ~100 later i0 at 1.5 % each
        // does not happen).
        let n = 400;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let e = vec![1.0; n];
        for seed in 0..20 {
            let d: Vec<f64> = t
                .iter()
                .zip(noise(100 + seed, n, 0.0))
                .map(|(t, z)| (4.0 - 3.0 * (-t / 40.0).exp()) * (1.0 + 0.14 * z))
                .collect();
            let i = steady_start(&t, &e, Some(&d), &SteadyRule::default()).unwrap().expect("settles");
            assert!((11..=200).contains(&i), "seed {seed}: start {i}");
        }
    }

    #[test]
    fn a_stationary_noisy_d_is_steady_but_for_the_false_alarm_rate() {
        // D = 4 + 0.56 z, 200 records at constant E: the start is record 0 unless D's test
        // fails there, which for white noise happens with probability at most 1.5 % (three
        // parts at 0.5 % each, module doc), and 1 - 0.995^3 = 1.49 % if the parts were
        // independent. 4000 series: the count of failures is binomial, sd sqrt(4000 x 0.015 x
        // 0.985) = 7.7 around 60; the bounds are 4 sd (31) either side (measured 62).
        let n = 200;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let e = vec![1.0; n];
        let count = |phi: f64| {
            let (mut late, mut never) = (0, 0);
            for seed in 0..4000 {
                let d: Vec<f64> = noise(seed, n, phi).iter().map(|z| 4.0 + 0.56 * z).collect();
                match steady_start(&t, &e, Some(&d), &SteadyRule::default()).unwrap() {
                    Some(0) => {}
                    Some(_) => late += 1,
                    None => never += 1,
                }
            }
            (late, never)
        };
        let (late, never) = count(0.0);
        assert!((29..=91).contains(&late), "false alarms {late} of 4000 (measured 62)");
        // Never steady would take a failure at every one of the 101 candidates.
        assert_eq!(never, 0);
        // Correlated records (AR(1), lag-one correlation 0.8, about 9 records per correlation
        // time, blocks of 20): more false alarms, still rare (measured 86 of 4000). The bound
        // is 3 % (120): 4 binomial sd (9.2) above the measured rate.
        let (late, never) = count(0.8);
        assert!(late <= 122 && never == 0, "correlated: {late} late, {never} never");
        // A constant D (no spread at all) passes: the running sums are taken relative to the
        // first record, so its block means are exactly equal.
        let flat = vec![0.1 + 0.2; n];
        assert_eq!(steady_start(&t, &e, Some(&flat), &SteadyRule::default()).unwrap(), Some(0));
        // A D never measured (all NaN) is not watched; a D measured in part is never steady.
        assert_eq!(steady_start(&t, &e, Some(&vec![f64::NAN; n]), &SteadyRule::default()).unwrap(), Some(0));
        let mut holes = flat.clone();
        holes[7] = f64::NAN;
        assert_eq!(steady_start(&t, &e, Some(&holes), &SteadyRule::default()).unwrap(), None);
        assert!(steady_start(&t, &e, Some(&flat[..3]), &SteadyRule::default()).is_err());
    }

    #[test]
    fn d_drift_runs_on_period_means_with_a_period() {
        // D oscillates by 50 % within each period of 1 (the sine flow's spikes after a switch)
        // around a constant, records every 0.05: period means are constant and the start is 0.
        // Add a climb of D by 2 over the first 150 of the 399 whole periods: steady from the
        // climb's end (the start may be at most 199 periods, n/2).
        let t: Vec<f64> = (0..8000).map(|i| 0.05 * i as f64).collect();
        let e = vec![1.0; t.len()];
        let osc: Vec<f64> = t.iter().map(|t| 2.0 + (std::f64::consts::TAU * t).sin()).collect();
        let per = SteadyRule { period: Some(1.0), ..SteadyRule::default() };
        assert_eq!(steady_start(&t, &e, Some(&osc), &per).unwrap(), Some(0));
        let climb: Vec<f64> = t.iter().zip(&osc).map(|(t, o)| o + 2.0 * (t / 150.0).min(1.0)).collect();
        // Without noise any deficit fails, so the start is not before the climb's end at t =
        // 150 (record 3000); the flat part's period means differ by round-off only, which the
        // test sees as noise, so it may pass a few periods later.
        let i = steady_start(&t, &e, Some(&climb), &per).unwrap().expect("settles");
        assert!((3000..=3200).contains(&i), "start {i}: the climb ends at record 3000");
    }
}
