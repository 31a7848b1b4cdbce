//! Box counting at every scale (docs/model.md 7.2): the index of dispersion D(l) and the
//! occupation histogram P(m) on k x k grids of boxes of side l = L/k, from k = 2 (l = L/2) up
//! to the largest k with k^2 <= N (l at least the mean spacing L/sqrt(N), about one particle
//! per box), with the box sides spaced evenly in log l.
//!
//! The box is square, so every grid is exactly square. Each scale carries the exact null of
//! its D (mean 1, sd sqrt(2(1 - 1/N)/(M - 1)), [`Dispersion`]) and the deviation from Poisson
//! used to find a cluster size, (sigma - sqrt(lambda)) / lambda with lambda = N/M the mean count
//! and sigma^2 = D lambda the variance of the counts (Aliseda et al. 2002; Monchaux et al.
//! 2010): D(l) grows with l and saturates above the cluster size, while this excess peaks at it.

use crate::analysis::boxcount::{BoxGrid, Dispersion, Histogram};
use crate::error::{Error, Result};

/// Default number of scales per factor two in l.
pub const DEFAULT_PER_OCTAVE: usize = 4;

/// Which scales to count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleRequest {
    /// Scales per factor two in box side, 1 to 64 (default [`DEFAULT_PER_OCTAVE`]). Grids whose
    /// k rounds to a k already taken are dropped, so the coarsest octaves hold fewer.
    pub per_octave: usize,
    /// Also tabulate P(m) at every scale (its null pmfs are the costly part at coarse grids,
    /// where a box holds N/4 particles).
    pub histograms: bool,
}

impl Default for ScaleRequest {
    fn default() -> Self {
        ScaleRequest { per_octave: DEFAULT_PER_OCTAVE, histograms: false }
    }
}

/// The box counts at one scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Scale {
    /// Boxes per side k; the grid is k x k.
    pub boxes_per_side: usize,
    /// Box side l = L/k.
    pub side: f64,
    /// D, its exact null mean and sd, its p-value and the mean count lambda = N/k^2.
    pub dispersion: Dispersion,
    /// (sigma - sqrt(lambda)) / lambda = (sqrt(D) - 1) / sqrt(lambda): 0 for Poisson counts.
    pub excess: f64,
    /// Null sd of the excess, sd_null(D) / (2 sqrt(lambda)) (first order in D - 1).
    pub excess_sd_null: f64,
    /// P(m), when asked for.
    pub histogram: Option<Histogram>,
}

/// Box counting at every scale, coarsest first.
#[derive(Clone, Debug, PartialEq)]
pub struct Scales {
    /// One entry per grid, from l = L/2 down to the mean spacing.
    pub scales: Vec<Scale>,
    /// Number of particles N.
    pub particles: usize,
    /// Box side L.
    pub length: f64,
}

/// The k of every scale: k_j = round(2 * 2^(j / per_octave)) for j = 0, 1, ... while
/// k_j^2 <= n, duplicates dropped, then floor(sqrt(n)) (the mean spacing) if not already last.
/// Empty when n < 4 (not even a 2 x 2 grid fits).
pub fn boxes_per_side(n: usize, per_octave: usize) -> Vec<usize> {
    let mut ks: Vec<usize> = Vec::new();
    let kmax = (n as f64).sqrt().floor() as usize;
    let per_octave = per_octave.max(1);
    for j in 0.. {
        let k = (2.0 * 2f64.powf(j as f64 / per_octave as f64)).round() as usize;
        if k > kmax || k.saturating_mul(k) > n {
            break;
        }
        if ks.last() != Some(&k) {
            ks.push(k);
        }
    }
    // The mean spacing itself closes the list.
    if kmax >= 2 && ks.last() != Some(&kmax) {
        ks.push(kmax);
    }
    ks
}

impl Scales {
    /// Counts the positions (in [0, L)^2) at every scale of `request`.
    pub fn measure(x: &[f64], y: &[f64], length: f64, request: &ScaleRequest) -> Result<Self> {
        if !(1..=64).contains(&request.per_octave) {
            return Err(Error::param("analysis.scales_per_octave", request.per_octave, "must lie in 1..=64"));
        }
        let n = x.len();
        let ks = boxes_per_side(n, request.per_octave);
        if ks.is_empty() {
            return Err(Error::State(format!(
                "box counting at every scale needs at least 4 particles (a 2 x 2 grid), got {n}"
            )));
        }
        crate::analysis::boxcount::check_positions(x, y, length)?;
        let (bx, by) = banded(x, y, length, ks[ks.len() - 1]);
        let one = |k: usize| -> Result<Scale> {
            BoxGrid::new(k, k)?;
            let counts = count_dispatch(k, &bx, &by, length);
            let dispersion = Dispersion::from_counts(&counts)?;
            let lambda = dispersion.mean_per_box;
            let histogram = if request.histograms { Some(Histogram::from_counts(&counts)?) } else { None };
            Ok(Scale {
                boxes_per_side: k,
                side: length / k as f64,
                excess: (dispersion.d.sqrt() - 1.0) / lambda.sqrt(),
                excess_sd_null: dispersion.sd_null / (2.0 * lambda.sqrt()),
                dispersion,
                histogram,
            })
        };
        // Each grid is counted on one thread, the grids in parallel: integer counts, so the
        // same result for any thread count.
        #[cfg(feature = "parallel")]
        let scales: Result<Vec<Scale>> = {
            use rayon::prelude::*;
            ks.into_par_iter().map(one).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let scales: Result<Vec<Scale>> = ks.into_iter().map(one).collect();
        Ok(Scales { scales: scales?, particles: n, length })
    }
}

/// Rows of boxes of the finest grid per band of [`banded`]: its boxes of one band (8 k
/// counters, 32 KiB at k = 1000) stay in the first-level cache while the band is counted.
const ROWS_PER_BAND: usize = 8;

/// The positions reordered into horizontal bands of the box (a counting sort by band, stable).
/// Counted in this order, every grid's increments stay within the few rows of boxes a band
/// spans: in input order the fine grids (4 MiB of counters at k = 1000) miss the caches on
/// almost every particle. The counts, integers, are those of the input order.
fn banded(x: &[f64], y: &[f64], length: f64, k_finest: usize) -> (Vec<f64>, Vec<f64>) {
    let bands = (k_finest / ROWS_PER_BAND).clamp(1, u16::MAX as usize);
    let scale = bands as f64 / length;
    let band: Vec<u16> = y.iter().map(|&yi| ((yi * scale) as usize).min(bands - 1) as u16).collect();
    let mut start = vec![0usize; bands + 1];
    for &b in &band {
        start[b as usize + 1] += 1;
    }
    for b in 0..bands {
        start[b + 1] += start[b];
    }
    let (mut bx, mut by) = (vec![0.0; x.len()], vec![0.0; x.len()]);
    for ((&b, &xi), &yi) in band.iter().zip(x).zip(y) {
        let slot = &mut start[b as usize];
        bx[*slot] = xi;
        by[*slot] = yi;
        *slot += 1;
    }
    (bx, by)
}

/// Particles per batch whose box indices are computed (vectorised) before they are counted.
const BATCH: usize = 1024;
/// Grids of at most this many boxes spread their counts over [`COPIES`] copies of the
/// counters in turn: with few boxes, consecutive particles often share one, and each
/// increment would wait for the last.
const SMALL_GRID: usize = 4096;
const COPIES: usize = 4;

/// [`count_grid`] in the widest vector build the CPU has (the same integer counts in every
/// build: the same IEEE products, truncated).
fn count_dispatch(k: usize, x: &[f64], y: &[f64], length: f64) -> Vec<u32> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq") {
            // SAFETY: the CPU has the features (checked just above).
            return unsafe { count_avx512(k, x, y, length) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { count_avx2(k, x, y, length) };
        }
    }
    count_grid(k, x, y, length)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2")]
unsafe fn count_avx512(k: usize, x: &[f64], y: &[f64], length: f64) -> Vec<u32> {
    count_grid(k, x, y, length)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn count_avx2(k: usize, x: &[f64], y: &[f64], length: f64) -> Vec<u32> {
    count_grid(k, x, y, length)
}

/// The particles in each box of a k x k grid, indexed `iy * k + ix`: the boxes of
/// [`BoxGrid::counts`] (ix = floor(x k / L), clamped to k - 1), for positions checked to lie
/// in [0, L), k at most 2^15.
#[inline(always)]
fn count_grid(k: usize, x: &[f64], y: &[f64], length: f64) -> Vec<u32> {
    debug_assert!(k <= 1 << 15);
    let m = k * k;
    let s = k as f64 / length;
    let last = k as i32 - 1;
    let copies = if m <= SMALL_GRID { COPIES } else { 1 };
    let mut hist = vec![0u32; m * copies];
    let mut idx = [0u32; BATCH];
    for (bx, by) in x.chunks(BATCH).zip(y.chunks(BATCH)) {
        let idx = &mut idx[..bx.len()];
        for ((&xi, &yi), out) in bx.iter().zip(by).zip(idx.iter_mut()) {
            // SAFETY: a checked coordinate in [0, L) gives x k / L in [0, k] (k at most 2^15),
            // which an i32 holds, and the truncation is a floor. The saturating `as` cast
            // would not vectorise.
            let ix = unsafe { (xi * s).to_int_unchecked::<i32>() }.min(last);
            let iy = unsafe { (yi * s).to_int_unchecked::<i32>() }.min(last);
            *out = (iy * (last + 1) + ix) as u32;
        }
        if copies == 1 {
            for &i in idx.iter() {
                hist[i as usize] += 1;
            }
        } else {
            let (c0, rest) = hist.split_at_mut(m);
            let (c1, rest) = rest.split_at_mut(m);
            let (c2, c3) = rest.split_at_mut(m);
            let mut quads = idx.chunks_exact(COPIES);
            for q in &mut quads {
                c0[q[0] as usize] += 1;
                c1[q[1] as usize] += 1;
                c2[q[2] as usize] += 1;
                c3[q[3] as usize] += 1;
            }
            for &i in quads.remainder() {
                c0[i as usize] += 1;
            }
        }
    }
    if copies > 1 {
        let (first, rest) = hist.split_at_mut(m);
        for copy in rest.chunks_exact(m) {
            for (t, &c) in first.iter_mut().zip(copy) {
                *t += c;
            }
        }
        hist.truncate(m);
    }
    hist
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_run_from_half_the_box_to_the_mean_spacing() {
        assert!(boxes_per_side(3, 4).is_empty());
        assert_eq!(boxes_per_side(4, 4), vec![2]);
        let ks = boxes_per_side(1_000_000, 4);
        assert_eq!(ks.first(), Some(&2));
        assert!(ks.last().unwrap() * ks.last().unwrap() <= 1_000_000);
        assert!(ks.windows(2).all(|w| w[0] < w[1]));
        // 2 .. 861 is j = 0 ..= 35 (round(2 * 2^(36/4)) = 1024 > 1000), less the two repeats of
        // 2 and 3 at the coarse end: 34 grids, then k = 1000, the mean spacing.
        assert_eq!(ks.len(), 35, "{ks:?}");
        assert_eq!(ks.last(), Some(&1000));
        assert_eq!(boxes_per_side(100, 1), vec![2, 4, 8, 10]);
    }

    #[test]
    fn every_scale_counts_the_boxes_of_box_grid() {
        // The banded, batched kernel must give exactly BoxGrid's counts: random points in a box
        // of side 2 pi (products that round), plus points on box edges, at 0 and an ulp below L
        // (the clamp). N = 5000 has grids from 2 x 2 (the counter copies) to 70 x 70 (above
        // SMALL_GRID boxes, one copy).
        use rand::{RngExt, SeedableRng};
        let length = std::f64::consts::TAU;
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let mut x: Vec<f64> = (0..4990).map(|_| rng.random::<f64>() * length).collect();
        let mut y: Vec<f64> = (0..4990).map(|_| rng.random::<f64>() * length).collect();
        let below = f64::from_bits(length.to_bits() - 1);
        for (i, v) in
            [0.0, below, length / 3.0, length / 7.0 * 5.0, length / 70.0, 0.5 * length, below, 0.0, 1.0, 2.0]
                .into_iter()
                .enumerate()
        {
            x.push(v);
            y.push([below, 0.0, v, length / 69.0 * 4.0, v][i % 5]);
        }
        let scales =
            Scales::measure(&x, &y, length, &ScaleRequest { per_octave: 8, histograms: true }).unwrap();
        assert!(scales.scales.len() > 20);
        for s in &scales.scales {
            let k = s.boxes_per_side;
            let reference = BoxGrid::new(k, k).unwrap().counts(&x, &y, length).unwrap();
            assert_eq!(count_grid(k, &x, &y, length), reference, "k = {k}");
            assert_eq!(s.dispersion, Dispersion::from_counts(&reference).unwrap(), "k = {k}");
            assert_eq!(s.histogram.as_ref(), Some(&Histogram::from_counts(&reference).unwrap()), "k = {k}");
        }
    }

    #[test]
    fn bad_requests_are_errors() {
        let x = [0.1, 0.2, 0.3, 0.4];
        let err = Scales::measure(&x, &x, 1.0, &ScaleRequest { per_octave: 0, histograms: false })
            .unwrap_err()
            .to_string();
        assert!(err.contains("analysis.scales_per_octave"), "{err}");
        assert!(Scales::measure(&x[..3], &x[..3], 1.0, &ScaleRequest::default()).is_err());
        assert!(Scales::measure(&[1.5, 0.1, 0.1, 0.1], &x, 1.0, &ScaleRequest::default()).is_err());
    }
}
