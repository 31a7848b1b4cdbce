//! Numbers averaged over independent seeds, with an error bar that holds and a flag for seeds
//! that fall into two states (docs/model.md 7.1, "Error bars").
//!
//! Each seed brings an estimate (a mean with its block standard error, [`super::stats`]). The
//! seed average is the plain mean of the seed means. Its error bar is the larger of two:
//! - the **block error** propagated from the seeds, sqrt(sum se_i^2) / n: right when every seed
//!   samples the same stationary state and its block error is honest;
//! - the **seed-to-seed error** sd / sqrt(n), from the scatter of the seed means (n - 1
//!   normalisation): right whatever the block errors are, as long as the seeds are independent,
//!   but itself uncertain for few seeds.
//!
//! When the seed-to-seed error wins by far, the seeds disagree more than their own errors
//! allow, which is what several attractors look like (fig. 3c); the rule below checks for the
//! clearest case, two groups.
//!
//! **Bimodality.** With at least 4 seeds, the sorted seed means are split in two, an earlier
//! group of k and a later one of n - k, each of at least 2 seeds. A split's separation is the
//! gap between the group means over the within-group spread, (m_high - m_low) / s, where s is
//! the larger of the pooled within-group standard deviation (n - 2 degrees of freedom) and the
//! root mean square of the seeds' block errors (no group is taken to be tighter than its
//! members' own errors allow). With equal group spreads this is Ashman's D. The best split
//! is the one of largest separation. Its significance cannot come from a fixed threshold: for
//! Gaussian seeds the best split's separation grows as n falls (its 99 % point is 17 for
//! 4 seeds, 4.8 for 16 and 3.6 for 64, because a group of two can be tight by chance), and
//! even a large Gaussian sample splits at about 2.6 (Ashman's conventional D > 2 flags every
//! large unimodal set). So the p-value of the observed separation is computed against the law
//! of the best split's separation for n independent Gaussian seeds, from a Monte Carlo of
//! [`NULL_SETS`] sets (fixed seed, computed once per n; the block-error floor is left out of
//! the null, which can only raise the p-value). The set is flagged bimodal when p <
//! [`BIMODAL_P`]. For Gaussian seeds the flag is raised in 1 % of sets by construction;
//! measured over 2000 sets each (binomial sd 0.22 %), with block errors a tenth of the
//! spread: 0.55 % of the sets of 4 seeds, 1.3 % of 8, 1.2 % of 16, 1.25 % of 32; with block
//! errors equal to the spread (8 seeds), none.

use crate::error::{Error, Result};
use crate::rng::{Purpose, stream};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Significance level of the bimodality flag.
pub const BIMODAL_P: f64 = 0.01;

/// Gaussian sets in the Monte Carlo law of the best split's separation.
pub const NULL_SETS: usize = 20_000;

/// Which error bar a seed average reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorSource {
    /// The block errors propagated from the seeds, sqrt(sum se_i^2) / n.
    Blocks,
    /// The scatter of the seed means, sd / sqrt(n).
    Seeds,
}

impl ErrorSource {
    /// "blocks" or "seeds".
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorSource::Blocks => "blocks",
            ErrorSource::Seeds => "seeds",
        }
    }
}

/// The best split of the seed means into a lower and an upper group (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Split {
    /// Indices (into the input) of the seeds of the lower group, by increasing mean.
    pub low: Vec<usize>,
    /// Indices of the seeds of the upper group, by increasing mean.
    pub high: Vec<usize>,
    /// Mean of the lower group's seed means.
    pub low_mean: f64,
    /// Mean of the upper group's seed means.
    pub high_mean: f64,
    /// (high_mean - low_mean) / s, s the larger of the pooled within-group sd and the rms
    /// block error.
    pub separation: f64,
    /// Probability that n Gaussian seeds split at least this well ([`NULL_SETS`] Monte Carlo
    /// sets: (count + 1) / (sets + 1)).
    pub p_value: f64,
}

/// A number averaged over seeds (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct SeedAverage {
    /// Number of seeds.
    pub n: usize,
    /// Mean of the seed means.
    pub mean: f64,
    /// The error bar: the larger of `block_se` and `seed_se` (the one that is known, if only
    /// one is; NaN if neither).
    pub se: f64,
    /// Which of the two `se` is.
    pub error_from: ErrorSource,
    /// sqrt(sum se_i^2) / n; NaN if a seed's block error is unknown.
    pub block_se: f64,
    /// Standard deviation of the seed means (n - 1 normalisation); NaN for one seed.
    pub seed_sd: f64,
    /// seed_sd / sqrt(n).
    pub seed_se: f64,
    /// The best two-group split, with at least 4 seeds.
    pub split: Option<Split>,
    /// Whether the split is significant at [`BIMODAL_P`].
    pub bimodal: bool,
}

/// Combines per-seed estimates, `means[i]` with block standard error `ses[i]` (NaN for a seed
/// whose error is unknown), into a [`SeedAverage`] (module doc).
pub fn combine_seeds(means: &[f64], ses: &[f64]) -> Result<SeedAverage> {
    if means.is_empty() {
        return Err(Error::param("means", "[]", "must hold at least one seed"));
    }
    if ses.len() != means.len() {
        return Err(Error::Inconsistent(format!(
            "means has {} seeds but ses has {}",
            means.len(),
            ses.len()
        )));
    }
    if let Some((i, m)) = means.iter().enumerate().find(|(_, m)| !m.is_finite()) {
        return Err(Error::param(&format!("means[{i}]"), m, "must be a finite number"));
    }
    if let Some((i, s)) = ses.iter().enumerate().find(|(_, s)| !(s.is_nan() || (s.is_finite() && **s >= 0.0)))
    {
        return Err(Error::param(&format!("ses[{i}]"), s, "must be a finite number >= 0 (or NaN: unknown)"));
    }
    let n = means.len();
    let nf = n as f64;
    let mean = means.iter().sum::<f64>() / nf;
    let block_se = ses.iter().map(|s| s * s).sum::<f64>().sqrt() / nf;
    let (seed_sd, seed_se) = if n > 1 {
        let sd = (means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (nf - 1.0)).sqrt();
        (sd, sd / nf.sqrt())
    } else {
        (f64::NAN, f64::NAN)
    };
    let (se, error_from) = if seed_se > block_se || (block_se.is_nan() && !seed_se.is_nan()) {
        (seed_se, ErrorSource::Seeds)
    } else {
        (block_se, ErrorSource::Blocks)
    };
    let split = best_split(means, ses);
    let bimodal = split.as_ref().is_some_and(|s| s.p_value < BIMODAL_P);
    Ok(SeedAverage { n, mean, se, error_from, block_se, seed_sd, seed_se, split, bimodal })
}

/// The split of largest separation of the sorted `x` (`floor`: the smallest spread a group is
/// taken to have), as (k, low mean, high mean, separation): the lower group is x[..k]. None
/// for fewer than 4 values.
fn split_of_sorted(x: &[f64], floor: f64) -> Option<(usize, f64, f64, f64)> {
    let n = x.len();
    if n < 4 {
        return None;
    }
    // Values relative to the median, so the sums of squares cancel little.
    let c = x[n / 2];
    let (mut s1, mut q1) = (0.0, 0.0);
    let (total, total_q): (f64, f64) =
        (x.iter().map(|v| v - c).sum(), x.iter().map(|v| (v - c) * (v - c)).sum());
    let mut best: Option<(usize, f64, f64, f64)> = None;
    for k in 1..n - 1 {
        let v = x[k - 1] - c;
        s1 += v;
        q1 += v * v;
        if k < 2 {
            continue;
        }
        let (n1, n2) = (k as f64, (n - k) as f64);
        let (m1, m2) = (s1 / n1, (total - s1) / n2);
        let ss = ((q1 - n1 * m1 * m1) + (total_q - q1 - n2 * m2 * m2)).max(0.0);
        let s = (ss / (n - 2) as f64).sqrt().max(floor);
        let gap = m2 - m1;
        let sep = if s > 0.0 {
            gap / s
        } else if gap > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        if best.is_none_or(|b| sep > b.3) {
            best = Some((k, m1 + c, m2 + c, sep));
        }
    }
    best
}

/// The best split of the seed means and its p-value (module doc).
fn best_split(means: &[f64], ses: &[f64]) -> Option<Split> {
    let mut order: Vec<usize> = (0..means.len()).collect();
    order.sort_by(|&a, &b| means[a].total_cmp(&means[b]));
    let sorted: Vec<f64> = order.iter().map(|&i| means[i]).collect();
    let known: Vec<f64> = ses.iter().copied().filter(|s| s.is_finite()).collect();
    let floor = if known.is_empty() {
        0.0
    } else {
        (known.iter().map(|s| s * s).sum::<f64>() / known.len() as f64).sqrt()
    };
    let (k, low_mean, high_mean, separation) = split_of_sorted(&sorted, floor)?;
    let null = null_law(means.len());
    // Null values at or above the observed separation.
    let above = null.len() - null.partition_point(|&v| v < separation);
    Some(Split {
        low: order[..k].to_vec(),
        high: order[k..].to_vec(),
        low_mean,
        high_mean,
        separation,
        p_value: (above + 1) as f64 / (null.len() + 1) as f64,
    })
}

/// The sorted separations of the best split of [`NULL_SETS`] sets of `n` independent standard
/// Gaussian values (no floor), computed once per n.
fn null_law(n: usize) -> Arc<Vec<f64>> {
    static CACHE: OnceLock<Mutex<HashMap<usize, Arc<Vec<f64>>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(v) = cache.lock().ok().and_then(|c| c.get(&n).cloned()) {
        return v;
    }
    let mut r = stream(0x5eed_5eed, Purpose::Analysis, n as u64, 0);
    let mut x = vec![0.0; n];
    let mut law: Vec<f64> = (0..NULL_SETS)
        .map(|_| {
            x.iter_mut().for_each(|v| *v = r.normal());
            x.sort_by(f64::total_cmp);
            split_of_sorted(&x, 0.0).map_or(0.0, |s| s.3)
        })
        .collect();
    law.sort_by(f64::total_cmp);
    let law = Arc::new(law);
    if let Ok(mut c) = cache.lock() {
        c.insert(n, law.clone());
    }
    law
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gauss(seed: u64, n: usize) -> Vec<f64> {
        let mut r = stream(seed, Purpose::Analysis, 1_000_003, 7);
        (0..n).map(|_| r.normal()).collect()
    }

    #[test]
    fn errors_are_the_larger_of_blocks_and_seeds() {
        // Means 1, 2, 3 (sd 1, seed se 1/sqrt(3) = 0.577) with block errors 0.1 each (0.0577):
        // the seeds win. With block errors 2 each (1.155) the blocks win.
        let a = combine_seeds(&[1.0, 2.0, 3.0], &[0.1; 3]).unwrap();
        assert!((a.mean - 2.0).abs() < 1e-15 && (a.seed_sd - 1.0).abs() < 1e-15);
        assert!((a.se - 1.0 / 3f64.sqrt()).abs() < 1e-15 && a.error_from == ErrorSource::Seeds);
        assert!((a.block_se - 0.1 * 3f64.sqrt() / 3.0).abs() < 1e-15);
        let b = combine_seeds(&[1.0, 2.0, 3.0], &[2.0; 3]).unwrap();
        assert!((b.se - 2.0 / 3f64.sqrt()).abs() < 1e-15 && b.error_from == ErrorSource::Blocks);
        assert!(a.split.is_none() && !a.bimodal, "three seeds are not split");
        // One seed: no seed-to-seed error, the block error stands.
        let one = combine_seeds(&[4.0], &[0.3]).unwrap();
        assert!(one.seed_sd.is_nan() && one.se == 0.3 && one.error_from == ErrorSource::Blocks);
        // An unknown block error: the seeds' error stands, the block error is NaN.
        let nan = combine_seeds(&[1.0, 3.0], &[0.1, f64::NAN]).unwrap();
        assert!(nan.block_se.is_nan() && nan.se == 1.0 && nan.error_from == ErrorSource::Seeds);
    }

    #[test]
    fn bad_input_is_refused_with_the_field_named() {
        let msg = |r: Result<SeedAverage>| r.expect_err("refused").to_string();
        assert!(msg(combine_seeds(&[], &[])).contains("means"));
        assert!(msg(combine_seeds(&[1.0, 2.0], &[0.1])).contains("ses has 1"));
        assert!(msg(combine_seeds(&[1.0, f64::NAN], &[0.1, 0.1])).contains("means[1]"));
        assert!(msg(combine_seeds(&[1.0, 2.0], &[0.1, -0.1])).contains("ses[1]"));
        assert!(msg(combine_seeds(&[1.0, 2.0], &[f64::INFINITY, 0.1])).contains("ses[0]"));
    }

    #[test]
    fn two_separated_groups_are_flagged_and_found() {
        // 16 seeds like fig. 3c's: 10 near 2.08 (spread 0.05), 6 near 3.9 (spread 0.15), block
        // errors 0.05 and 0.25. Separation about 1.8 / 0.17 = 10, far above the 99 % point of
        // 4.8 for 16 Gaussian seeds.
        let z = gauss(1, 16);
        let means: Vec<f64> = (0..16)
            .map(|i| if i % 3 == 0 && i < 18 { 3.9 + 0.15 * z[i] } else { 2.08 + 0.05 * z[i] })
            .collect();
        let ses: Vec<f64> = means.iter().map(|m| if *m > 3.0 { 0.25 } else { 0.05 }).collect();
        let a = combine_seeds(&means, &ses).unwrap();
        let s = a.split.as_ref().expect("split");
        assert!(a.bimodal, "{s:?}");
        assert_eq!(s.high.len(), 6);
        assert!(s.high.iter().all(|&i| i % 3 == 0), "{:?}", s.high);
        assert!(s.separation > 6.0 && s.p_value < 1e-3, "{s:?}");
        assert_eq!(a.error_from, ErrorSource::Seeds);
        // fig. 3c's four seeds of the first reproduction: 2.09, 4.02, 2.07, 3.75 (block se
        // 0.05, 0.31, 0.04, 0.23). The split is right, but four seeds cannot make it
        // significant: the separation 1.8 / 0.195 (rms block error) = 9.2 lies below the 99 %
        // point of 17 for four Gaussian seeds (p = 0.034).
        let four = combine_seeds(&[2.09, 4.02, 2.07, 3.75], &[0.05, 0.31, 0.04, 0.23]).unwrap();
        let s = four.split.as_ref().expect("split");
        assert_eq!((s.low.clone(), s.high.clone()), (vec![2, 0], vec![3, 1]));
        assert!(!four.bimodal && s.p_value > 0.01 && s.p_value < 0.1, "{s:?}");
    }

    #[test]
    fn gaussian_seeds_are_flagged_at_the_nominal_rate() {
        // 2000 sets of n Gaussian seeds with small block errors (a tenth of the spread, so the
        // floor plays no part): the flag is raised with probability 1 % (the Monte Carlo law
        // is the statistic's own), so the count is binomial around 20, sd 4.4; the bounds are 4
        // sd either side (measured 11, 26, 24, 25: module doc).
        for n in [4usize, 8, 16, 32] {
            let flagged = (0..2000u64)
                .filter(|&k| {
                    let means = gauss(10_000 * n as u64 + k, n);
                    combine_seeds(&means, &vec![0.1; n]).unwrap().bimodal
                })
                .count();
            assert!((3..=38).contains(&flagged), "n = {n}: {flagged} of 2000 flagged");
        }
        // Block errors as large as the spread: the floor makes the flag rarer still.
        let flagged =
            (0..2000u64).filter(|&k| combine_seeds(&gauss(k, 8), &[1.0; 8]).unwrap().bimodal).count();
        assert!(flagged <= 38, "{flagged} of 2000 flagged with block errors = spread");
    }
}
