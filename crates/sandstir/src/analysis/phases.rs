//! Statistics over the phase of a periodic flow (docs/model.md 7.1, Decision 9): the phase
//! profile of a recorded statistic, its phase-uniform average and its stroboscopic value.
//!
//! In the steady state of a time-periodic flow a statistic x(t) such as D or E is periodic in
//! the phase s = (t mod T)/T, up to fluctuations. Three numbers describe it, and each is named
//! as what it is wherever it is printed:
//! - the **phase profile** x(s): the mean of x over the steady periods in each of `bins` equal
//!   phase bins, centred on the phases 0, 1/bins, ... (with records at fixed phases, the bins
//!   are the record phases and every bin holds one record per period);
//! - the **phase-uniform average**: the mean over the steady periods of each period's mean over
//!   the bins, so every phase weighs the same whatever the record grid (the ergodic average);
//! - the **stroboscopic value** at a phase s0: the mean of the bin holding s0 (default s0 = 0,
//!   the switch of the sine flow, which is what the paper's snapshots show).
//!
//! Only whole periods count: from the first period that starts at or after `from` to the last
//! one that ends by the last record. Error bars are block averages over whole periods
//! ([`super::stats::block_average`] of the per-period values), because successive periods are
//! correlated; with fewer than two periods they are NaN.

use super::stats::{Estimate, block_average};
use crate::error::{Error, Result};

/// Relative slack for "this record is at the start of a period".
const SLACK: f64 = 1e-9;

/// The phase statistics of one recorded quantity.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseProfile {
    /// The flow period T.
    pub period: f64,
    /// Bin centres as phases in [0, 1): j / bins.
    pub phase: Vec<f64>,
    /// Per bin: the mean over the periods and its block standard error (NaN for a bin that no
    /// period fills).
    pub bins: Vec<Estimate>,
    /// Whole periods used.
    pub periods: usize,
    /// Time the first period used starts.
    pub from: f64,
    /// Mean over the periods of each period's mean over its bins.
    pub uniform: Estimate,
    /// The phase the stroboscopic value is taken at, as asked.
    pub strobe_phase: f64,
    /// The bin holding `strobe_phase`.
    pub strobe: Estimate,
}

/// The bin of phase `s` for `bins` bins centred on j / bins (s may lie half a bin outside
/// [0, 1): the bins wrap around).
fn bin_of(s: f64, bins: usize) -> usize {
    ((s * bins as f64).round() as i64).rem_euclid(bins as i64) as usize
}

/// The phase profile of `x` recorded at times `t` in a flow of period `period`, over the whole
/// periods from `from` on (module doc). `bins` phase bins, `blocks` blocks of periods for the
/// error bars, the stroboscopic value at `strobe_phase` (in [0, 1)).
pub fn phase_profile(
    t: &[f64],
    x: &[f64],
    period: f64,
    from: f64,
    bins: usize,
    strobe_phase: f64,
    blocks: usize,
) -> Result<PhaseProfile> {
    if t.len() != x.len() {
        return Err(Error::Inconsistent(format!(
            "t has {} records but the statistic has {}",
            t.len(),
            x.len()
        )));
    }
    if !(period.is_finite() && period > 0.0) {
        return Err(Error::param("period", period, "must be a finite number > 0"));
    }
    if bins < 1 {
        return Err(Error::param("bins", bins, "must be at least 1"));
    }
    if !(0.0..1.0).contains(&strobe_phase) {
        return Err(Error::param("strobe_phase", strobe_phase, "must be in [0, 1)"));
    }
    if t.iter().any(|v| !v.is_finite()) || t.windows(2).any(|w| w[1] < w[0]) {
        return Err(Error::Inconsistent("t must be finite and non-decreasing to be cut into periods".into()));
    }
    // Bins are centred on the phases j / bins, so bin 0 of period k covers the half bin before
    // k T as well: a record belongs to period floor(t/T + half a bin), which keeps every bin
    // inside one period and is robust to round-off at k T. The period holding the last record
    // may be cut short and is left out, as in the steady-state rule.
    let shift = 0.5 / bins as f64;
    let period_of = |ti: f64| (ti / period + shift).floor() as i64;
    let first = (from / period - SLACK).ceil().max(0.0) as i64;
    let last_record = t.last().copied().unwrap_or(0.0);
    let periods = (period_of(last_record) - first).max(0) as usize;
    if periods == 0 {
        return Err(Error::Inconsistent(format!(
            "no whole period of T = {period} between t = {from} and the last record at t = {last_record}"
        )));
    }
    // Sums per (period, bin).
    let mut sum = vec![0.0; periods * bins];
    let mut count = vec![0u32; periods * bins];
    for (&ti, &xi) in t.iter().zip(x) {
        let k_abs = period_of(ti);
        let k = k_abs - first;
        if k < 0 || k >= periods as i64 || !xi.is_finite() {
            continue;
        }
        let s = ti / period - k_abs as f64;
        let j = bin_of(s, bins);
        let cell = k as usize * bins + j;
        sum[cell] += xi;
        count[cell] += 1;
    }
    let value = |k: usize, j: usize| {
        let c = count[k * bins + j];
        (c > 0).then(|| sum[k * bins + j] / c as f64)
    };
    let mut per_bin = Vec::with_capacity(bins);
    for j in 0..bins {
        let v: Vec<f64> = (0..periods).filter_map(|k| value(k, j)).collect();
        per_bin.push(if v.is_empty() {
            Estimate { mean: f64::NAN, se: f64::NAN, blocks: 0 }
        } else {
            block_average(&v, blocks)?
        });
    }
    let period_means: Vec<f64> = (0..periods)
        .filter_map(|k| {
            let v: Vec<f64> = (0..bins).filter_map(|j| value(k, j)).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        })
        .collect();
    if period_means.is_empty() {
        return Err(Error::Inconsistent("no record falls in the whole periods".into()));
    }
    let uniform = block_average(&period_means, blocks)?;
    let strobe = per_bin[bin_of(strobe_phase, bins)];
    Ok(PhaseProfile {
        period,
        phase: (0..bins).map(|j| j as f64 / bins as f64).collect(),
        bins: per_bin,
        periods,
        from: first as f64 * period,
        uniform,
        strobe_phase,
        strobe,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn profile(s: f64) -> f64 {
        1.0 + 3.0 * (-(s / 0.02)).exp() + 0.2 * (2.0 * PI * s).sin()
    }

    #[test]
    fn an_exactly_periodic_series_is_recovered_at_every_phase() {
        // x(t) = f(phase), records at 10 fixed phases over 20 periods after a transient. Every
        // bin is f at its phase to round-off; the uniform average is the mean of the ten; the
        // stroboscopic value at 0 is f(0) = 4.
        let (period, m) = (2.5, 10);
        let t: Vec<f64> = (0..=300).map(|i| i as f64 * period / m as f64).collect();
        let x: Vec<f64> =
            t.iter().map(|&ti| if ti < 5.0 { 100.0 } else { profile((ti / period).fract()) }).collect();
        let p = phase_profile(&t, &x, period, 5.0, m, 0.0, 10).expect("profile");
        assert_eq!(p.periods, 28, "periods 2 ..= 29: the record at t = 75 closes period 29");
        assert_eq!(p.from, 5.0);
        for (j, b) in p.bins.iter().enumerate() {
            let want = profile(j as f64 / m as f64);
            assert!((b.mean - want).abs() < 1e-12, "bin {j}: {} against {want}", b.mean);
            assert!(b.se < 1e-12, "an exact profile has no spread: {}", b.se);
        }
        let mean: f64 = (0..m).map(|j| profile(j as f64 / m as f64)).sum::<f64>() / m as f64;
        assert!((p.uniform.mean - mean).abs() < 1e-12);
        assert!((p.strobe.mean - 4.0).abs() < 1e-12);
    }

    #[test]
    fn drifting_records_still_give_the_phase_uniform_average() {
        // Records every 1.000507 (fig. 1a's old grid, T = 10) on x = 1 + 0.2 sin(2 pi s). Each
        // bin mean averages x over phases within half a bin (0.05) of the bin centre, so it
        // lies within max|dx/ds| * 0.05 = 0.2 * 2 pi * 0.05 of x at the centre; the centres'
        // values average to exactly 1 (ten equally spaced phases of a sine), so the uniform
        // average lies within the same bound of 1.
        let period = 10.0;
        let bound = 0.2 * 2.0 * PI * 0.05;
        let t: Vec<f64> = (0..5000).map(|i| i as f64 * 1.000507).collect();
        let x: Vec<f64> = t.iter().map(|&ti| 1.0 + 0.2 * (2.0 * PI * ti / period).sin()).collect();
        let p = phase_profile(&t, &x, period, 0.0, 10, 0.0, 10).expect("profile");
        assert!((p.uniform.mean - 1.0).abs() <= bound, "{}", p.uniform.mean);
        for (j, b) in p.bins.iter().enumerate() {
            let want = 1.0 + 0.2 * (2.0 * PI * j as f64 / 10.0).sin();
            assert!((b.mean - want).abs() <= bound, "bin {j}: {} against {want}", b.mean);
        }
    }

    #[test]
    fn noise_gives_error_bars_of_the_right_size() {
        // x = 1 + independent uniform noise of sd 0.1 at 10 phases over 400 periods: every
        // bin's se is about 0.1 / sqrt(400) = 0.005, the uniform average's 0.1 / sqrt(4000).
        // The block se of 10 blocks scatters by about 1/sqrt(2 * 9) = 24 %; the bounds are
        // a factor 2 either way (more than 4 of those sds).
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut u = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let t: Vec<f64> = (0..=4000).map(|i| i as f64 * 0.1).collect();
        let x: Vec<f64> = t.iter().map(|_| 1.0 + (u() - 0.5) * 0.1 * 12f64.sqrt()).collect();
        let p = phase_profile(&t, &x, 1.0, 0.0, 10, 0.0, 10).expect("profile");
        assert_eq!(p.periods, 400);
        for b in &p.bins {
            assert!(b.se > 0.0025 && b.se < 0.01, "bin se {}", b.se);
            assert!((b.mean - 1.0).abs() < 5.0 * 0.005, "bin mean {}", b.mean);
        }
        let want = 0.1 / 4000f64.sqrt();
        assert!(p.uniform.se > want / 2.0 && p.uniform.se < 2.0 * want, "uniform se {}", p.uniform.se);
    }

    #[test]
    fn bad_input_is_refused_with_the_field_named() {
        let t = [0.0, 1.0, 2.0];
        let x = [1.0, 1.0, 1.0];
        let msg = |r: Result<PhaseProfile>| r.expect_err("refused").to_string();
        assert!(msg(phase_profile(&t, &x, 0.0, 0.0, 10, 0.0, 10)).contains("period"));
        assert!(msg(phase_profile(&t, &x, 1.0, 0.0, 0, 0.0, 10)).contains("bins"));
        assert!(msg(phase_profile(&t, &x, 1.0, 0.0, 10, 1.0, 10)).contains("strobe_phase"));
        assert!(msg(phase_profile(&t, &x[..2], 1.0, 0.0, 10, 0.0, 10)).contains("records"));
        assert!(msg(phase_profile(&t, &x, 5.0, 0.0, 10, 0.0, 10)).contains("no whole period"));
    }
}
