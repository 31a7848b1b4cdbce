//! Box counting (docs/model.md 7, Decision 8): the periodic box is cut into a kx x ky grid of M
//! equal boxes, the particles in each box are counted, and the counts are summarised by the
//! index of dispersion D and by the occupation histogram P(m).
//!
//! Under the null hypothesis of N independent uniform positions the counts are multinomial
//! with equal cell probabilities 1/M, so each count is Binomial(N, 1/M) and close to
//! Poisson(N/M); D then has mean exactly 1 and variance exactly 2(1 - 1/N)/(M - 1), and
//! (M - 1) D is Pearson's X^2 statistic, whose chi-square law with M - 1 degrees of freedom
//! gives the p-value.
//!
//! Everything here works on plain coordinate slices, so it can be applied to any snapshot
//! without the rest of the engine. With the `parallel` feature large snapshots are counted in
//! a fixed number of particle groups; the counts are integers, so the result is the same for
//! any number of threads.

use crate::analysis::special;
use crate::error::{Error, Result};

/// Default mean number of particles per box, N/M (Decision 8).
pub const DEFAULT_PER_BOX: f64 = 5.0;
/// Largest grid accepted, 2^24 boxes (64 MiB of counts): beyond it a mistyped `per_box` would
/// ask for an allocation that aborts the process instead of returning an error.
pub const MAX_BOXES: usize = 1 << 24;

/// Largest count P(m) is tabulated up to, 2^24 (four vectors of that length take 512 MiB).
pub const MAX_BINS: usize = 1 << 24;

/// Scene keys named in error messages.
const KEY_PER_BOX: &str = "analysis.per_box";
const KEY_KX: &str = "analysis.kx";
const KEY_KY: &str = "analysis.ky";
const KEY_BOXES: &str = "analysis.boxes";

/// Below this many particles the counting loop runs on the calling thread: a serial pass then
/// takes well under a millisecond, and the parallel path's group histograms (M counts each)
/// would cost more to allocate and merge than the threads save.
#[cfg(feature = "parallel")]
const PAR_MIN: usize = 1 << 17;
/// Number of particle groups counted in parallel, each into its own histogram. Fixed, so the
/// work split never depends on the thread count; small, so that the group histograms (M
/// counts each) stay a modest multiple of the grid even when M ~ N/5.
#[cfg(feature = "parallel")]
const PAR_GROUPS: usize = 8;

/// A kx x ky grid of equal boxes over the periodic square [0, L)^2.
///
/// Box (ix, iy) covers [ix L/kx, (ix + 1) L/kx) x [iy L/ky, (iy + 1) L/ky) and has the flat
/// index `iy * kx + ix` in [`BoxGrid::counts`]. Both sides are at least 1 and kx ky is at most
/// [`MAX_BOXES`]; the constructors enforce this, which is why the fields are private.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoxGrid {
    kx: usize,
    ky: usize,
}

/// The factor pair (kx, ky) of `m` with kx ky = m, kx >= ky and the smallest kx - ky, i.e. the
/// largest divisor ky of m not above sqrt(m). `m = 0` gives (0, 0). A prime m gives (m, 1):
/// a grid of strips, the price of keeping M = round(N / per_box) exactly (Decision 8).
pub fn near_square_factors(m: usize) -> (usize, usize) {
    if m == 0 {
        return (0, 0);
    }
    // Integer square root, corrected after the floating-point estimate.
    let mut r = (m as f64).sqrt() as usize;
    while r > 1 && r.saturating_mul(r) > m {
        r -= 1;
    }
    while (r + 1).saturating_mul(r + 1) <= m {
        r += 1;
    }
    let ky = (1..=r).rev().find(|&d| m.is_multiple_of(d)).unwrap_or(1);
    (m / ky, ky)
}

impl BoxGrid {
    /// An explicit kx x ky grid; both sides must be at least 1 and kx ky at most
    /// [`MAX_BOXES`].
    pub fn new(kx: usize, ky: usize) -> Result<Self> {
        if kx == 0 {
            return Err(Error::param(KEY_KX, kx, "must be at least 1"));
        }
        if ky == 0 {
            return Err(Error::param(KEY_KY, ky, "must be at least 1"));
        }
        match kx.checked_mul(ky) {
            Some(m) if m <= MAX_BOXES => Ok(BoxGrid { kx, ky }),
            _ => Err(Error::param(
                KEY_BOXES,
                format!("{kx} x {ky}"),
                format!("the grid may hold at most {MAX_BOXES} boxes"),
            )),
        }
    }

    /// The grid of Decision 8 for `n` particles: M = max(1, round(n / per_box)) boxes (halves
    /// round away from zero), factored by [`near_square_factors`] into kx x ky with kx >= ky.
    /// N = 200, per_box = 5 gives 8 x 5; N = 500 gives 10 x 10; N = 1e5 gives 160 x 125.
    ///
    /// `per_box` must be finite and lie in (0, n], so `n = 0` is rejected: there is nothing to
    /// count.
    pub fn for_particles(n: usize, per_box: f64) -> Result<Self> {
        if !(per_box > 0.0 && per_box <= n as f64) {
            return Err(Error::param(
                KEY_PER_BOX,
                per_box,
                format!("must lie in (0, N] for N = {n} particles"),
            ));
        }
        let m = (n as f64 / per_box).round().max(1.0);
        if m > MAX_BOXES as f64 {
            return Err(Error::param(
                KEY_PER_BOX,
                per_box,
                format!("gives {m} boxes for N = {n} particles, more than the limit of {MAX_BOXES}"),
            ));
        }
        let (kx, ky) = near_square_factors(m as usize);
        Ok(BoxGrid { kx, ky })
    }

    /// Number of boxes along x.
    pub fn kx(&self) -> usize {
        self.kx
    }

    /// Number of boxes along y.
    pub fn ky(&self) -> usize {
        self.ky
    }

    /// Number of boxes M = kx ky.
    pub fn boxes(&self) -> usize {
        self.kx * self.ky
    }

    /// Particles in each box, indexed `iy * kx + ix`, for positions `x[i], y[i]` in the box
    /// [0, length)^2.
    ///
    /// Particle i lands in box ix = floor(x_i kx / L), iy = floor(y_i ky / L); an index that
    /// rounding pushes to kx (a coordinate an ulp below L) is clamped to kx - 1. Errors if the
    /// slices differ in length, if `length` is not positive and finite, if any coordinate is
    /// NaN or outside [0, L) (the engine keeps positions wrapped, so such a value means the
    /// caller passed something else), or if there are more than `u32::MAX` particles.
    pub fn counts(&self, x: &[f64], y: &[f64], length: f64) -> Result<Vec<u32>> {
        check_positions(x, y, length)?;
        let scale = (self.kx as f64 / length, self.ky as f64 / length);
        #[cfg(feature = "parallel")]
        if x.len() >= PAR_MIN {
            return Ok(self.counts_parallel(x, y, scale));
        }
        let mut hist = vec![0u32; self.boxes()];
        self.count_into(&mut hist, x, y, scale);
        Ok(hist)
    }

    /// [`Dispersion`] of the counts of these positions.
    pub fn dispersion(&self, x: &[f64], y: &[f64], length: f64) -> Result<Dispersion> {
        Dispersion::from_counts(&self.counts(x, y, length)?)
    }

    /// [`Histogram`] P(m) of the counts of these positions.
    pub fn histogram(&self, x: &[f64], y: &[f64], length: f64) -> Result<Histogram> {
        Histogram::from_counts(&self.counts(x, y, length)?)
    }

    /// Adds the box counts of one run of particles to `hist` (the serial kernel, also run by
    /// every parallel group).
    fn count_into(&self, hist: &mut [u32], x: &[f64], y: &[f64], (sx, sy): (f64, f64)) {
        let (kx, ky) = (self.kx, self.ky);
        for (&xi, &yi) in x.iter().zip(y) {
            // Coordinates are checked to lie in [0, L), so the truncation is a floor.
            let ix = ((xi * sx) as usize).min(kx - 1);
            let iy = ((yi * sy) as usize).min(ky - 1);
            hist[iy * kx + ix] += 1;
        }
    }

    /// Counts `PAR_GROUPS` contiguous particle groups in parallel, then adds the group
    /// histograms box range by box range, also in parallel.
    #[cfg(feature = "parallel")]
    fn counts_parallel(&self, x: &[f64], y: &[f64], scale: (f64, f64)) -> Vec<u32> {
        use rayon::prelude::*;
        let m = self.boxes();
        let group = x.len().div_ceil(PAR_GROUPS);
        let partial: Vec<Vec<u32>> = x
            .par_chunks(group)
            .zip(y.par_chunks(group))
            .map(|(gx, gy)| {
                let mut hist = vec![0u32; m];
                self.count_into(&mut hist, gx, gy, scale);
                hist
            })
            .collect();
        const MERGE: usize = 1 << 14;
        let mut total = vec![0u32; m];
        total.par_chunks_mut(MERGE).enumerate().for_each(|(c, out)| {
            let range = c * MERGE..c * MERGE + out.len();
            for hist in &partial {
                for (t, &h) in out.iter_mut().zip(&hist[range.clone()]) {
                    *t += h;
                }
            }
        });
        total
    }
}

/// The checks of [`BoxGrid::counts`].
pub(crate) fn check_positions(x: &[f64], y: &[f64], length: f64) -> Result<()> {
    if !(length > 0.0 && length.is_finite()) {
        return Err(Error::State(format!("box side L = {length} must be positive and finite")));
    }
    if x.len() != y.len() {
        return Err(Error::State(format!(
            "box counting needs one y per x (got {} x and {} y coordinates)",
            x.len(),
            y.len()
        )));
    }
    if x.len() > u32::MAX as usize {
        return Err(Error::State(format!(
            "box counting holds at most {} particles in u32 counts (got {})",
            u32::MAX,
            x.len()
        )));
    }
    for (name, col) in [("x", x), ("y", y)] {
        if let Some((i, v)) = col.iter().enumerate().find(|(_, v)| !(**v >= 0.0 && **v < length)) {
            return Err(Error::State(format!("{name}[{i}] = {v} is outside the box [0, {length})")));
        }
    }
    Ok(())
}

/// Totals shared by the two summaries: (M, N, sum of m^2), the sums exact in integers.
/// At most [`MAX_BOXES`] = 2^24 boxes of at most 2^32 each keeps N < 2^56 and
/// M sum m^2 < 2^112, so no sum below can overflow.
fn totals(counts: &[u32]) -> Result<(usize, u64, u128)> {
    if counts.len() > MAX_BOXES {
        return Err(Error::param(
            KEY_BOXES,
            counts.len(),
            format!("box counts are summarised for at most {MAX_BOXES} boxes"),
        ));
    }
    let n: u64 = counts.iter().map(|&c| c as u64).sum();
    let sum_sq: u128 = counts.iter().map(|&c| (c as u128) * (c as u128)).sum();
    Ok((counts.len(), n, sum_sq))
}

/// The index of dispersion of one set of box counts and its null reference (docs/model.md 7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dispersion {
    /// D = sum_k (m_k - mbar)^2 / ((M - 1) mbar), mbar = N/M: 1 on average for uniform
    /// positions, above 1 for clustering, below 1 for positions more regular than random.
    pub d: f64,
    /// Null mean of D, exactly 1.
    pub mean_null: f64,
    /// Null standard deviation of D, sqrt(2 (1 - 1/N) / (M - 1)) exactly (multinomial counts).
    pub sd_null: f64,
    /// Upper-tail p-value Pr(chi2_{M-1} > (M - 1) D); 0 once it is below the smallest normal
    /// double (about 2e-308). The lower tail (D well below 1) is not what it tests.
    pub p_value: f64,
    /// Natural logarithm of the p-value, finite where `p_value` underflows to 0, so strongly
    /// clustered snapshots can still be ranked.
    pub ln_p_value: f64,
    /// Number of boxes M.
    pub boxes: usize,
    /// Mean count per box, mbar = N/M.
    pub mean_per_box: f64,
}

impl Dispersion {
    /// Index of dispersion of `counts` (one entry per box, at most [`MAX_BOXES`]).
    ///
    /// D is undefined with fewer than 2 boxes (it divides by M - 1) or with no particles
    /// (mbar = 0): both are errors rather than NaN. The numerator is summed exactly as
    /// M sum m^2 - N^2 in integers, so D >= 0 holds exactly and D = 0 exactly when all
    /// counts are equal. With N = 1, D = 1 always and `sd_null` is 0.
    pub fn from_counts(counts: &[u32]) -> Result<Self> {
        let (m, n, sum_sq) = totals(counts)?;
        if m < 2 {
            return Err(Error::param(
                KEY_BOXES,
                m,
                "the index of dispersion needs at least 2 boxes (it divides by M - 1)",
            ));
        }
        if n == 0 {
            return Err(Error::State(
                "the index of dispersion needs at least one particle (it divides by N/M)".to_owned(),
            ));
        }
        let (mf, nf) = (m as f64, n as f64);
        // sum_k (m_k - N/M)^2 = (M sum m_k^2 - N^2) / M, and (M - 1) mbar = (M - 1) N / M, so
        // Pearson's X^2 = (M - 1) D = (M sum m_k^2 - N^2) / N. Cauchy-Schwarz: numerator >= 0.
        let numerator = (m as u128) * sum_sq - (n as u128) * (n as u128);
        let x2 = numerator as f64 / nf;
        let dof = mf - 1.0;
        Ok(Dispersion {
            d: x2 / dof,
            mean_null: 1.0,
            sd_null: (2.0 * (1.0 - 1.0 / nf) / dof).sqrt(),
            p_value: special::chi2_sf(x2, dof),
            ln_p_value: special::ln_chi2_sf(x2, dof),
            boxes: m,
            mean_per_box: nf / mf,
        })
    }
}

/// The occupation histogram P(m) of one set of box counts, beside its two null references
/// (docs/model.md 7). Entry m of every vector refers to boxes holding m particles, m = 0..=max m_k.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// Number of boxes holding exactly m particles. Integer, so histograms of snapshots with
    /// the same grid and N can be summed exactly before normalising.
    pub boxes_with: Vec<u64>,
    /// Empirical P(m): the fraction of the M boxes holding m particles.
    pub fraction: Vec<f64>,
    /// Poisson(mbar) pmf at m, the large-system null.
    pub poisson: Vec<f64>,
    /// Binomial(N, 1/M) pmf at m, the exact null marginal of one box.
    pub binomial: Vec<f64>,
    /// KL(P_emp || Poisson) = sum_m P(m) ln(P(m) / Poisson(m)) over the occupied m (computed
    /// with the log pmf, so it stays finite however far into the Poisson tail a box lies).
    ///
    /// Strongly biased upwards at small M: the plug-in estimate from M boxes has a null mean
    /// of roughly (number of occupied m - 1) / (2M), about 0.06 for N = 500 in 10 x 10 boxes
    /// (docs/model.md 7), so it is not small even for uniform positions. Prefer [`Dispersion`] for
    /// a test, or report KL minus its null mean.
    pub kl_poisson: f64,
    /// Number of boxes M.
    pub boxes: usize,
    /// Number of particles N.
    pub particles: u64,
    /// Mean count per box, mbar = N/M.
    pub mean_per_box: f64,
}

impl Histogram {
    /// Histogram of `counts` (one entry per box, at most [`MAX_BOXES`]). Needs at least one
    /// box; N = 0 is allowed (every box empty: P(0) = 1, both references are a point mass at
    /// 0, KL = 0). A box holding more than [`MAX_BINS`] particles is an error, since the
    /// vectors run up to the largest count.
    pub fn from_counts(counts: &[u32]) -> Result<Self> {
        let (m, n, _) = totals(counts)?;
        if m == 0 {
            return Err(Error::param(KEY_BOXES, 0, "a histogram needs at least 1 box"));
        }
        let max = counts.iter().copied().max().unwrap_or(0) as usize;
        if max > MAX_BINS {
            return Err(Error::State(format!(
                "a box holds {max} particles: P(m) would need more than {MAX_BINS} bins"
            )));
        }
        let mut boxes_with = vec![0u64; max + 1];
        for &c in counts {
            boxes_with[c as usize] += 1;
        }
        let (mf, mbar) = (m as f64, n as f64 / m as f64);
        let p_box = 1.0 / mf;
        let fraction: Vec<f64> = boxes_with.iter().map(|&b| b as f64 / mf).collect();
        let poisson = (0..=max as u64).map(|k| special::poisson_pmf(k, mbar)).collect();
        let binomial = (0..=max as u64).map(|k| special::binomial_pmf(k, n, p_box)).collect();
        let kl_poisson = fraction
            .iter()
            .enumerate()
            .filter(|&(_, &f)| f > 0.0)
            .map(|(k, &f)| f * (f.ln() - special::ln_poisson_pmf(k as u64, mbar)))
            .sum();
        Ok(Histogram {
            boxes_with,
            fraction,
            poisson,
            binomial,
            kl_poisson,
            boxes: m,
            particles: n,
            mean_per_box: mbar,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn decision_8_grids() {
        let grid = |n, per_box| {
            let g = BoxGrid::for_particles(n, per_box).unwrap();
            (g.kx(), g.ky())
        };
        assert_eq!(grid(200, 5.0), (8, 5));
        assert_eq!(grid(500, 5.0), (10, 10));
        assert_eq!(grid(100_000, 5.0), (160, 125));
        assert_eq!(grid(35, 5.0), (7, 1)); // prime M: strips
        assert_eq!(grid(11, 2.0), (3, 2)); // 5.5 rounds to 6
        assert_eq!(grid(3, 3.0), (1, 1));
        assert_eq!(grid(5, 4.0), (1, 1)); // round(1.25) = 1
        assert_eq!(near_square_factors(1), (1, 1));
        assert_eq!(near_square_factors(36), (6, 6));
        assert_eq!(near_square_factors(0), (0, 0));
    }

    #[test]
    fn invalid_grids_are_errors() {
        for per_box in [0.0, -1.0, f64::NAN, f64::INFINITY, 501.0] {
            let err = BoxGrid::for_particles(500, per_box).unwrap_err().to_string();
            assert!(err.contains("analysis.per_box") && err.contains("(0, N]"), "{err}");
        }
        assert!(BoxGrid::for_particles(0, 5.0).is_err());
        assert!(BoxGrid::for_particles(usize::MAX >> 8, 1.0).is_err()); // too many boxes
        assert!(BoxGrid::new(0, 3).is_err());
        assert!(BoxGrid::new(3, 0).is_err());
        assert!(BoxGrid::new(usize::MAX, 2).is_err());
        assert!(BoxGrid::new(MAX_BOXES, 2).is_err());
        assert_eq!(BoxGrid::new(7, 3).unwrap().boxes(), 21);
    }

    #[test]
    fn counts_place_particles_in_the_right_boxes() {
        let grid = BoxGrid::new(4, 2).unwrap();
        let l = 2.0f64;
        // Box (ix, iy) has width 0.5 and height 1; flat index iy * 4 + ix.
        let x = [0.0, 0.49, 0.5, 1.99, l.next_down(), 1.2];
        let y = [0.0, 0.99, 1.0, 1.5, l.next_down(), 0.3];
        let c = grid.counts(&x, &y, l).unwrap();
        let mut want = vec![0u32; 8];
        for (ix, iy) in [(0, 0), (0, 0), (1, 1), (3, 1), (3, 1), (2, 0)] {
            want[iy * 4 + ix] += 1;
        }
        assert_eq!(c, want);
        assert_eq!(grid.counts(&[], &[], l).unwrap(), vec![0; 8]);
    }

    #[test]
    fn bad_positions_are_errors() {
        let grid = BoxGrid::new(2, 2).unwrap();
        assert!(grid.counts(&[0.1, 0.2], &[0.1], 1.0).is_err());
        assert!(grid.counts(&[0.1], &[0.1], 0.0).is_err());
        assert!(grid.counts(&[0.1], &[0.1], f64::NAN).is_err());
        let err = grid.counts(&[0.1, 1.0], &[0.1, 0.2], 1.0).unwrap_err().to_string();
        assert!(err.contains("x[1] = 1"), "{err}");
        assert!(grid.counts(&[0.1], &[-1e-300], 1.0).is_err());
        assert!(grid.counts(&[f64::NAN], &[0.5], 1.0).is_err());
    }

    #[test]
    fn dispersion_of_known_counts() {
        // Two boxes holding 0 and 10: mbar = 5, D = (25 + 25) / (1 * 5) = 10, X^2 = 10, 1 dof.
        let d = Dispersion::from_counts(&[0, 10]).unwrap();
        assert_eq!(d.d, 10.0);
        assert_eq!(d.boxes, 2);
        assert_eq!(d.mean_per_box, 5.0);
        assert_eq!(d.mean_null, 1.0);
        assert!((d.sd_null - (2.0 * 0.9f64).sqrt()).abs() < 1e-15);
        assert!((d.p_value - special::chi2_sf(10.0, 1.0)).abs() < 1e-18);
        assert!((d.p_value - 0.001_565_402_258_002_549_5).abs() < 1e-15);
        // Equal counts: D = 0 exactly, p = 1.
        let even = Dispersion::from_counts(&[5; 100]).unwrap();
        assert_eq!((even.d, even.p_value), (0.0, 1.0));
        // N = 1: D = 1 whatever the box.
        assert_eq!(Dispersion::from_counts(&[0, 0, 1, 0]).unwrap().d, 1.0);
        // Everything in one box, the largest D possible (D = N), far past the double range of
        // p: ln p stays finite.
        let mut c = vec![0u32; 100];
        c[0] = 500;
        let d = Dispersion::from_counts(&c).unwrap();
        assert_eq!(d.d, 500.0);
        assert_eq!(d.p_value, 0.0);
        assert!(d.ln_p_value.is_finite() && d.ln_p_value < -4000.0, "{}", d.ln_p_value);
    }

    #[test]
    fn undefined_dispersion_is_an_error() {
        assert!(Dispersion::from_counts(&[7]).is_err());
        assert!(Dispersion::from_counts(&[]).is_err());
        assert!(Dispersion::from_counts(&[0, 0, 0]).is_err());
    }

    #[test]
    fn histogram_of_known_counts() {
        let h = Histogram::from_counts(&[0, 1, 1, 3]).unwrap();
        assert_eq!(h.boxes_with, vec![1, 2, 0, 1]);
        assert_eq!(h.fraction, vec![0.25, 0.5, 0.0, 0.25]);
        assert_eq!((h.boxes, h.particles, h.mean_per_box), (4, 5, 1.25));
        for m in 0..4u64 {
            let pois = 1.25f64.powi(m as i32) * (-1.25f64).exp() / [1.0, 1.0, 2.0, 6.0][m as usize];
            assert!((h.poisson[m as usize] - pois).abs() < 1e-15);
            let binom = special::binomial_pmf(m, 5, 0.25);
            assert!((h.binomial[m as usize] - binom).abs() < 1e-15);
        }
        let kl: f64 =
            [(0.25, 0), (0.5, 1), (0.25, 3)].iter().map(|&(f, m)| f * (f / h.poisson[m]).ln()).sum();
        assert!((h.kl_poisson - kl).abs() < 1e-15);
        // No particles: a point mass at 0 on all three sides.
        let empty = Histogram::from_counts(&[0, 0, 0]).unwrap();
        assert_eq!((empty.fraction.clone(), empty.poisson.clone()), (vec![1.0], vec![1.0]));
        assert_eq!((empty.binomial.clone(), empty.kl_poisson), (vec![1.0], 0.0));
        assert!(Histogram::from_counts(&[]).is_err());
        assert!(Histogram::from_counts(&[u32::MAX, 0]).is_err());
        assert!(Dispersion::from_counts(&[u32::MAX, u32::MAX]).unwrap().d == 0.0);
        // Everything in one box, far in the Poisson tail: KL finite.
        let mut c = vec![0u32; 100];
        c[3] = 500;
        assert!(Histogram::from_counts(&c).unwrap().kl_poisson.is_finite());
    }

    #[cfg(feature = "parallel")]
    #[test]
    fn parallel_counts_equal_serial_for_any_thread_count() {
        let n = PAR_MIN * 2 + 12_345;
        let mut s = crate::rng::stream(7, crate::rng::Purpose::Analysis, 0, 0);
        let x: Vec<f64> = (0..n).map(|_| s.uniform() * 3.0).collect();
        let y: Vec<f64> = (0..n).map(|_| s.uniform() * 3.0).collect();
        for grid in [BoxGrid::new(10, 10).unwrap(), BoxGrid::for_particles(n, 5.0).unwrap()] {
            let mut serial = vec![0u32; grid.boxes()];
            grid.count_into(&mut serial, &x, &y, (grid.kx as f64 / 3.0, grid.ky as f64 / 3.0));
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let par = pool.install(|| grid.counts(&x, &y, 3.0)).unwrap();
                assert_eq!(par, serial, "{threads} threads, grid {grid:?}");
            }
        }
    }

    /// Coordinates in [0, l): a fraction of the side, pulled below l if the product rounds up.
    fn in_box(u: f64, l: f64) -> f64 {
        (u * l).min(l.next_down())
    }

    proptest! {
        #[test]
        fn counts_sum_to_n(
            kx in 1usize..40,
            ky in 1usize..40,
            l in 1e-3f64..1e3,
            pts in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 0..600),
        ) {
            let grid = BoxGrid::new(kx, ky).unwrap();
            let x: Vec<f64> = pts.iter().map(|p| in_box(p.0, l)).collect();
            let y: Vec<f64> = pts.iter().map(|p| in_box(p.1, l)).collect();
            let c = grid.counts(&x, &y, l).unwrap();
            prop_assert_eq!(c.len(), kx * ky);
            prop_assert_eq!(c.iter().map(|&v| v as usize).sum::<usize>(), pts.len());
        }

        #[test]
        fn grid_factors_multiply_to_m(n in 1usize..2_000_000, per_box in 0.5f64..50.0) {
            let per_box = per_box.min(n as f64);
            let grid = BoxGrid::for_particles(n, per_box).unwrap();
            let m = ((n as f64 / per_box).round() as usize).max(1);
            prop_assert_eq!(grid.kx() * grid.ky(), m);
            prop_assert!(grid.kx() >= grid.ky());
            // No divisor of m lies strictly between ky and sqrt(m): the pair is the squarest.
            for d in grid.ky() + 1..=grid.kx() {
                if d * d > m {
                    break;
                }
                prop_assert!(!m.is_multiple_of(d), "m = {} has divisor {} > ky = {}", m, d, grid.ky());
            }
        }

        #[test]
        fn dispersion_is_nonnegative_and_matches_the_definition(
            counts in prop::collection::vec(0u32..60, 2..300),
        ) {
            let n: u32 = counts.iter().sum();
            prop_assume!(n > 0);
            let d = Dispersion::from_counts(&counts).unwrap();
            prop_assert!(d.d >= 0.0);
            prop_assert!((0.0..=1.0).contains(&d.p_value));
            let m = counts.len() as f64;
            let mbar = n as f64 / m;
            let direct: f64 = counts.iter().map(|&c| (c as f64 - mbar).powi(2)).sum::<f64>()
                / ((m - 1.0) * mbar);
            prop_assert!((d.d - direct).abs() <= 1e-12 * direct.max(1.0));
            let all_equal = counts.iter().all(|&c| c == counts[0]);
            prop_assert_eq!(d.d == 0.0, all_equal);
        }
    }
}
