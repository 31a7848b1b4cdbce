//! The pair correlation g(r) of positions in the periodic box, and the correlation dimension D2
//! from its small-r power law (docs/model.md 7.2).
//!
//! Pairs are found with a cell list in O(N): cells of side at least r_max / `REACH`, each cell
//! paired with itself and with the upper half of the (2 REACH + 1)^2 stencil around it, so
//! each unordered pair is visited once, at its minimum-image separation (r_max <= L/2 makes
//! that image unique). For N independent uniform points on the torus each of the N(N - 1)/2
//! pairs has its minimum-image separation in [r1, r2) with probability
//! pi (r2^2 - r1^2) / L^2 exactly, for r2 <= L/2, so
//!
//! g(bin) = pairs(bin) / (N (N - 1)/2 * pi (r2^2 - r1^2) / L^2)
//!
//! has expectation exactly 1 at every r for uniform positions, with no edge correction. The
//! error of every bin is a jackknife over the 4 x 4 blocks of the box (each pair belongs to the
//! block of its first member's cell), which includes the fluctuations clustering adds.
//!
//! Pair counts are integers, so the result does not depend on the number of threads.

use super::grid::PointGrid;
use super::{BLOCKS_PER_SIDE, jackknife_sd};
use crate::analysis::special;
use crate::error::{Error, Result};

/// The cells have side at least r_max / REACH and the stencil reaches REACH cells each way:
/// 3 leaves 49/2 (r_max/3)^2 = 2.7 r_max^2 of candidate area per particle against the
/// pi r_max^2 / 2 = 1.6 r_max^2 that holds pairs (REACH = 2: 3.1 r_max^2). Measured at N = 1e6,
/// 10 spacings, one core: 0.77 s against 0.9 s with 2; 4 was no faster.
const REACH: usize = 3;
/// Default r_max of g(r), in mean spacings L / sqrt(N).
pub const DEFAULT_SPACINGS: f64 = 10.0;
/// Default number of bins of g(r).
pub const DEFAULT_BINS: usize = 100;
/// Largest number of bins (the per-block histograms are 16 x bins integers).
pub const MAX_BINS: usize = 1 << 16;
/// Below this many particles the pair search runs on the calling thread.
#[cfg(feature = "parallel")]
const PAR_MIN: usize = 1 << 14;

/// How the bins of g(r) are spaced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Binning {
    /// Equal widths r_max / bins from 0.
    Linear,
    /// Equal ratios from `r_min` to r_max (for power laws); pairs closer than r_min are counted
    /// in [`PairCorrelation::below`].
    Log {
        /// Lower edge of the first bin, in (0, r_max).
        r_min: f64,
    },
}

/// What to measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairRequest {
    /// Largest separation, in (0, L/2].
    pub r_max: f64,
    /// Number of bins, 1 to [`MAX_BINS`].
    pub bins: usize,
    /// Spacing of the bins.
    pub binning: Binning,
}

impl PairRequest {
    /// The default request for `n` particles in a box of side `length`: [`DEFAULT_BINS`]
    /// linear bins out to [`DEFAULT_SPACINGS`] mean spacings (at most L/2).
    pub fn default_for(n: usize, length: f64) -> Self {
        Self::spaced(n, length, DEFAULT_SPACINGS, DEFAULT_BINS)
    }

    /// `bins` linear bins out to `spacings` mean spacings L / sqrt(N), at most L/2.
    pub fn spaced(n: usize, length: f64, spacings: f64, bins: usize) -> Self {
        let spacing = length / (n.max(1) as f64).sqrt();
        PairRequest { r_max: (spacings * spacing).min(length / 2.0), bins, binning: Binning::Linear }
    }
}

/// g(r) of one set of positions.
#[derive(Clone, Debug, PartialEq)]
pub struct PairCorrelation {
    /// Bin edges, `bins + 1` of them.
    pub edges: Vec<f64>,
    /// Unordered pairs whose minimum-image separation lies in each bin.
    pub pairs: Vec<u64>,
    /// Expected pairs per bin for N independent uniform positions (the null), exact.
    pub expected: Vec<f64>,
    /// g = pairs / expected.
    pub g: Vec<f64>,
    /// Jackknife standard error of g over the blocks that hold particles. It includes the
    /// spread of the blocks' densities, which shifts all bins together: for uniform positions
    /// that adds about 1/N to the variance 1/expected of each bin, so it is conservative there
    /// (the slope of a D2 fit does not see this common shift).
    pub error: Vec<f64>,
    /// Standard deviation of g under the null, sqrt(P p (1 - p)) / expected with P = N(N-1)/2
    /// pairs and p = expected / P: the pair indicators of N uniform points on the torus are
    /// pairwise uncorrelated (given one point, the others' separations from it are uniform),
    /// so the count is a sum of P uncorrelated Bernoulli(p) terms.
    pub null_sd: Vec<f64>,
    /// Pairs closer than the first edge (nonzero only for [`Binning::Log`]).
    pub below: u64,
    /// Number of particles N.
    pub particles: usize,
    /// Box side L.
    pub length: f64,
    /// Blocks holding particles (the jackknife's units).
    pub blocks: usize,
    /// Per block (row-major over the 4 x 4 blocks): its particles and its pairs per bin; the
    /// jackknife and the D2 fit's error use them.
    block_particles: Vec<u64>,
    block_pairs: Vec<u64>,
}

impl PairCorrelation {
    /// Measures g(r) of the positions (in [0, L)^2).
    pub fn measure(x: &[f64], y: &[f64], length: f64, request: &PairRequest) -> Result<Self> {
        crate::analysis::boxcount::check_positions(x, y, length)?;
        let n = x.len();
        if n < 2 {
            return Err(Error::State(format!("g(r) needs at least 2 particles, got {n}")));
        }
        let r_max = request.r_max;
        if !(r_max > 0.0 && r_max <= length / 2.0) {
            return Err(Error::param(
                "analysis.pair_r_max",
                r_max,
                format!("must lie in (0, L/2] = (0, {}] (minimum image)", length / 2.0),
            ));
        }
        if !(1..=MAX_BINS).contains(&request.bins) {
            return Err(Error::param(
                "analysis.pair_bins",
                request.bins,
                format!("must lie in 1..={MAX_BINS}"),
            ));
        }
        let bins = request.bins;
        let edges: Vec<f64> = match request.binning {
            Binning::Linear => (0..=bins).map(|k| r_max * k as f64 / bins as f64).collect(),
            Binning::Log { r_min } => {
                if !(r_min > 0.0 && r_min < r_max) {
                    return Err(Error::param(
                        "analysis.pair_r_min",
                        r_min,
                        format!("must lie in (0, r_max) = (0, {r_max})"),
                    ));
                }
                let ratio = (r_max / r_min).ln() / bins as f64;
                (0..=bins).map(|k| if k == bins { r_max } else { r_min * (ratio * k as f64).exp() }).collect()
            }
        };
        let grid_n = cells_per_side(n, length, r_max);
        let grid = PointGrid::new(x, y, length, grid_n);
        let block_pairs = count_pairs(&grid, length, &edges, request.binning);
        let width = match request.binning {
            Binning::Linear => bins,
            Binning::Log { .. } => bins + 1,
        };
        let nblocks = BLOCKS_PER_SIDE * BLOCKS_PER_SIDE;
        let mut pairs = vec![0u64; bins];
        let mut below_total = 0u64;
        let mut compact = vec![0u64; nblocks * bins];
        for b in 0..nblocks {
            for k in 0..bins {
                let c = block_pairs[b * width + k];
                pairs[k] += c;
                compact[b * bins + k] = c;
            }
            if width > bins {
                below_total += block_pairs[b * width + bins];
            }
        }
        let block_particles = block_counts(&grid, length);
        let nf = n as f64;
        let all_pairs = nf * (nf - 1.0) / 2.0;
        let l2 = length * length;
        let expected: Vec<f64> = edges
            .windows(2)
            .map(|e| all_pairs * std::f64::consts::PI * (e[1] * e[1] - e[0] * e[0]) / l2)
            .collect();
        let g: Vec<f64> = pairs.iter().zip(&expected).map(|(&p, &e)| p as f64 / e).collect();
        let null_sd = expected.iter().map(|&e| (e * (1.0 - e / all_pairs)).sqrt() / e).collect();
        let mut out = PairCorrelation {
            edges,
            pairs,
            expected,
            g,
            error: Vec::new(),
            null_sd,
            below: below_total,
            particles: n,
            length,
            blocks: block_particles.iter().filter(|&&c| c > 0).count(),
            block_particles,
            block_pairs: compact,
        };
        out.error = (0..bins).map(|k| jackknife_sd(&out.leave_one_out(|g| g[k]))).collect();
        Ok(out)
    }

    /// Bin centres: the midpoint for linear bins, the geometric mean for log bins.
    pub fn centres(&self) -> Vec<f64> {
        let log = self.edges[0] > 0.0;
        self.edges.windows(2).map(|e| if log { (e[0] * e[1]).sqrt() } else { 0.5 * (e[0] + e[1]) }).collect()
    }

    /// `stat` of g with each occupied block left out in turn: g_{-b} = (pairs - pairs_b) /
    /// ((N - n_b)/N * expected).
    fn leave_one_out(&self, stat: impl Fn(&[f64]) -> f64) -> Vec<f64> {
        let bins = self.pairs.len();
        let nf = self.particles as f64;
        let mut g = vec![0.0; bins];
        let mut out = Vec::new();
        for (b, &nb) in self.block_particles.iter().enumerate() {
            if nb == 0 {
                continue;
            }
            let keep = (nf - nb as f64) / nf;
            for k in 0..bins {
                let p = self.pairs[k] - self.block_pairs[b * bins + k];
                g[k] = p as f64 / (keep * self.expected[k]);
            }
            out.push(stat(&g));
        }
        out
    }
}

/// Cells per side: as many as the stencil's reach allows (side >= r_max / REACH), but not many
/// more than there are particles (empty cells cost time and find nothing), and at most 65536.
/// Below 2 REACH + 1 the stencil would meet a cell twice: 1 means a search over all pairs.
fn cells_per_side(n: usize, length: f64, r_max: f64) -> usize {
    let by_reach = ((length * REACH as f64 / r_max).floor() as usize).clamp(1, 65_536);
    let by_count = ((n as f64).sqrt().ceil() as usize).max(2 * REACH + 1);
    let c = by_reach.min(by_count);
    if c < 2 * REACH + 1 { 1 } else { c }
}

/// Particles per jackknife block, with each cell given to the block of its centre.
fn block_counts(grid: &PointGrid, length: f64) -> Vec<u64> {
    let n = grid.n;
    let mut out = vec![0u64; BLOCKS_PER_SIDE * BLOCKS_PER_SIDE];
    if n == 1 {
        let per = BLOCKS_PER_SIDE as f64 / length;
        for (&xi, &yi) in grid.x.iter().zip(&grid.y) {
            out[super::block_of(xi, yi, per)] += 1;
        }
        return out;
    }
    for cy in 0..n {
        for cx in 0..n {
            out[cell_block(cx, cy, n)] += grid.range(cx, cy).len() as u64;
        }
    }
    out
}

/// The block of cell (cx, cy) of an n x n grid.
#[inline]
fn cell_block(cx: usize, cy: usize, n: usize) -> usize {
    (cy * BLOCKS_PER_SIDE / n) * BLOCKS_PER_SIDE + cx * BLOCKS_PER_SIDE / n
}

/// Most linear bins counted through fine slots in d2 (bin indices, and the one for "past
/// r_max", then fit a byte).
const FINE_MAX_BINS: usize = 255;
/// Copies of the bin counters a run of pairs is spread over, in turn: about half the
/// candidates lie past r_max, and had they one counter, every increment would wait for the
/// last one to reach memory.
const COPIES: usize = 4;

/// What the pair search does with the separations from one particle to a run of others.
trait Visit: Sync {
    /// Counters per block.
    fn width(&self) -> usize;
    /// Counts the pairs from (xi, yi) to the points (xs, ys), into `h` (`width` counters) or
    /// into the scratch counters that [`Visit::flush`] adds to `h`.
    fn visit(&self, xi: f64, yi: f64, xs: &[f64], ys: &[f64], h: &mut [u64], buf: &mut Scratch);
    /// Moves what the scratch counters hold into `h`; called after every home cell.
    fn flush(&self, _h: &mut [u64], _buf: &mut Scratch) {}
}

/// Per-thread buffers, as long as the fullest cell, and the scratch counters.
struct Scratch {
    d2: Vec<f64>,
    /// [`FineSlots`]' queue of bins.
    bin: Vec<u8>,
    /// [`FineSlots`]' counters: `COPIES` copies of one per bin (byte-indexed).
    local: Box<[[u32; 256]; COPIES]>,
    /// Bins queued in `bin` for [`FineSlots`] to count.
    queued: usize,
}

impl Scratch {
    /// Buffers for runs of up to `len` points; the bin queue holds at least [`QUEUE`].
    fn new(len: usize) -> Self {
        Scratch {
            d2: vec![0.0; len],
            bin: vec![0; len.max(QUEUE) + SLACK],
            local: Box::new([[0; 256]; COPIES]),
            queued: 0,
        }
    }
}

/// Bins queued before they are counted (8 KiB).
const QUEUE: usize = 8192;

/// Linear bins through slots of equal width w = (r_max / bins)^2 in d2: the squared edges
/// (k r_max / bins)^2 = k^2 w fall on slot boundaries, so slot t = floor(d2 / w) lies wholly in
/// bin floor(sqrt(t)), and no comparison with an edge is needed per pair. The slot (an integer
/// below 2^16) is exact in f32 and so is the floor of its correctly rounded square root (the
/// root of k^2 - 1 lies 1/(2k) below k, far more than an f32 ulp), so the bin is one f32
/// square root, done eight pairs at a time. Every candidate is counted, those at or past r_max
/// in an extra bin, so the loops have no branch: the bins of a whole run are computed first
/// (vectorised) as bytes, then counted.
struct FineSlots {
    inv_step: f64,
    slots: usize,
    bins: usize,
    /// The CPU has AVX-512F and VL: [`bins_avx512`] computes the bins, the run's tail
    /// included, with masked vector loads instead of a scalar remainder loop.
    avx512: bool,
}

impl FineSlots {
    fn new(bins: usize, r2max: f64) -> Self {
        debug_assert!(bins <= FINE_MAX_BINS);
        let slots = bins * bins;
        #[cfg(target_arch = "x86_64")]
        let avx512 =
            std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl");
        #[cfg(not(target_arch = "x86_64"))]
        let avx512 = false;
        FineSlots { inv_step: slots as f64 / r2max, slots, bins, avx512 }
    }
}

impl Visit for FineSlots {
    fn width(&self) -> usize {
        self.bins + 1
    }
    #[inline(always)]
    fn visit(&self, xi: f64, yi: f64, xs: &[f64], ys: &[f64], h: &mut [u64], buf: &mut Scratch) {
        // Bins are queued and counted in batches: counting right after computing would load
        // each bin from a vector store still in flight, which stalls.
        if buf.queued + xs.len() + SLACK > buf.bin.len() {
            self.flush(h, buf);
        }
        let cap = self.slots as f64;
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            let out = &mut buf.bin[buf.queued..buf.queued + xs.len() + SLACK];
            // SAFETY: the CPU has AVX-512F and VL (checked when `avx512` was set), and `out`
            // has room for the run plus the SLACK bytes a full store may write past it.
            unsafe { bins_avx512(xi, yi, xs, ys, self.inv_step, cap, out) };
            buf.queued += xs.len();
            return;
        }
        let bin = &mut buf.bin[buf.queued..buf.queued + xs.len()];
        for ((&xj, &yj), b) in xs.iter().zip(ys).zip(bin.iter_mut()) {
            let (dx, dy) = (xj - xi, yj - yi);
            let t = ((dx * dx + dy * dy) * self.inv_step).min(cap);
            // SAFETY: t lies in [0, cap] with cap = bins^2 < 2^16 (positions are checked to be
            // finite), so it fits an i32 and the truncation is a floor; the slot is exact in
            // f32, its square root lies in [0, bins] (exactly bins past r_max) and its floor
            // fits a byte. The checked `as` casts would saturate lane by lane and keep the loop
            // from vectorising (and AVX2 converts to i32 only).
            let slot = unsafe { t.to_int_unchecked::<i32>() };
            *b = unsafe { (slot as f32).sqrt().to_int_unchecked::<i32>() } as u8;
        }
        buf.queued += xs.len();
    }
    fn flush(&self, h: &mut [u64], buf: &mut Scratch) {
        // Four counter copies in turn, unrolled. The bin (a byte) indexes a 256-counter copy,
        // so no index needs a bounds check. A batch is at most the scratch length (< 2^32), so
        // the u32 counters cannot overflow.
        let [c0, c1, c2, c3] = &mut *buf.local;
        let mut quads = buf.bin[..buf.queued].chunks_exact(COPIES);
        for q in &mut quads {
            c0[q[0] as usize] += 1;
            c1[q[1] as usize] += 1;
            c2[q[2] as usize] += 1;
            c3[q[3] as usize] += 1;
        }
        for &b in quads.remainder() {
            c0[b as usize] += 1;
        }
        buf.queued = 0;
        for copy in buf.local.iter_mut() {
            for (t, l) in h.iter_mut().zip(&mut copy[..=self.bins]) {
                *t += u64::from(*l);
                *l = 0;
            }
        }
    }
}

/// Bytes past a run's bins that a full store of [`bins_avx512`] may write (and the next run
/// overwrites or nothing reads).
const SLACK: usize = 8;

/// The bins of [`FineSlots::visit`] for the candidates (xs, ys) seen from (xi, yi), eight at a
/// time, the last group with masked loads: the same IEEE operations as the portable loop, so
/// the same bins.
///
/// # Safety
/// The CPU must have AVX-512F and AVX-512VL, `xs` and `ys` must have equal lengths, and `out`
/// must hold at least `xs.len() + SLACK` bytes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn bins_avx512(xi: f64, yi: f64, xs: &[f64], ys: &[f64], inv_step: f64, cap: f64, out: &mut [u8]) {
    use std::arch::x86_64::*;
    debug_assert!(ys.len() == xs.len() && out.len() >= xs.len() + SLACK);
    let n = xs.len();
    let (vx, vy) = (_mm512_set1_pd(xi), _mm512_set1_pd(yi));
    let (vinv, vcap) = (_mm512_set1_pd(inv_step), _mm512_set1_pd(cap));
    let mut j = 0usize;
    while j < n {
        let rest = n - j;
        let lanes: __mmask8 = if rest >= 8 { 0xff } else { (1u8 << rest) - 1 };
        // SAFETY: lanes past the end of xs and ys are masked off (neither read nor able to
        // fault); the store writes out[j..j + 8], within `out` as j < n. Masked-off lanes give
        // bins that the next run overwrites or that lie past the queue.
        unsafe {
            let dx = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, xs.as_ptr().add(j)), vx);
            let dy = _mm512_sub_pd(_mm512_maskz_loadu_pd(lanes, ys.as_ptr().add(j)), vy);
            let d2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            // The operands are never NaN, so vminpd is f64::min here.
            let t = _mm512_min_pd(_mm512_mul_pd(d2, vinv), vcap);
            let slot = _mm512_cvttpd_epi32(t);
            let bin = _mm256_cvttps_epi32(_mm256_sqrt_ps(_mm256_cvtepi32_ps(slot)));
            _mm_storel_epi64(out.as_mut_ptr().add(j).cast(), _mm256_cvtepi32_epi8(bin));
        }
        j += 8;
    }
}

/// Any binning: the separations below r_max are packed first (branch-free), then binned.
struct Binned<F> {
    r2max: f64,
    width: usize,
    bin: F,
}

impl<F: Fn(f64) -> usize + Sync> Visit for Binned<F> {
    fn width(&self) -> usize {
        self.width
    }
    #[inline(always)]
    fn visit(&self, xi: f64, yi: f64, xs: &[f64], ys: &[f64], h: &mut [u64], buf: &mut Scratch) {
        let d2s = &mut buf.d2[..xs.len()];
        let mut kept = 0;
        for (&xj, &yj) in xs.iter().zip(ys) {
            let (dx, dy) = (xj - xi, yj - yi);
            let d2 = dx * dx + dy * dy;
            d2s[kept] = d2;
            kept += usize::from(d2 < self.r2max);
        }
        for &d2 in &d2s[..kept] {
            h[(self.bin)(d2)] += 1;
        }
    }
}

/// Pair counts per bin and block (16 x bins, row-major by block), for the bins `edges`.
fn count_pairs(grid: &PointGrid, length: f64, edges: &[f64], binning: Binning) -> Vec<u64> {
    let bins = edges.len() - 1;
    let r_max = edges[bins];
    let r2max = r_max * r_max;
    let nblocks = BLOCKS_PER_SIDE * BLOCKS_PER_SIDE;
    match binning {
        Binning::Linear if bins <= FINE_MAX_BINS => {
            let fine = count(grid, length, &FineSlots::new(bins, r2max));
            // Drop the counter of the candidates past r_max.
            let mut out = Vec::with_capacity(nblocks * bins);
            for b in 0..nblocks {
                out.extend_from_slice(&fine[b * (bins + 1)..b * (bins + 1) + bins]);
            }
            out
        }
        Binning::Linear => {
            let inv = bins as f64 / r_max;
            let bin = move |d2: f64| ((d2.sqrt() * inv) as usize).min(bins - 1);
            count(grid, length, &Binned { r2max, width: bins, bin })
        }
        Binning::Log { r_min } => {
            let (r2min, ln_min) = (r_min * r_min, r_min.ln());
            let inv = bins as f64 / (r_max / r_min).ln();
            // The extra last counter holds the pairs closer than r_min.
            let bin = move |d2: f64| {
                if d2 < r2min { bins } else { (((0.5 * d2.ln() - ln_min) * inv) as usize).min(bins - 1) }
            };
            count(grid, length, &Binned { r2max, width: bins + 1, bin })
        }
    }
}

/// Per-block counters (16 x `v.width()`) of every pair, visited once.
fn count<V: Visit>(grid: &PointGrid, length: f64, v: &V) -> Vec<u64> {
    let nblocks = BLOCKS_PER_SIDE * BLOCKS_PER_SIDE;
    let width = v.width();
    let n = grid.n;
    // One cell: the runs are all the later particles; else at most the fullest cell.
    let scratch_len = if n == 1 {
        grid.x.len()
    } else {
        // A run spans at most 2 REACH + 1 cells of one row.
        let w = 2 * REACH + 1;
        (0..n)
            .flat_map(|cy| (0..n).map(move |cx| (cy, cx)))
            .map(|(cy, cx)| {
                let end = (cx + w).min(n);
                (grid.start[cy * n + end] - grid.start[cy * n + cx]) as usize
            })
            .max()
            .unwrap_or(0)
    };
    let fresh = || (vec![0u64; nblocks * width], Scratch::new(scratch_len));
    #[cfg(feature = "parallel")]
    if n > 1 && grid.x.len() >= PAR_MIN {
        use rayon::prelude::*;
        return (0..n)
            .into_par_iter()
            .fold(fresh, |(mut h, mut buf), cy| {
                row_dispatch(grid, length, cy, v, &mut h, &mut buf);
                (h, buf)
            })
            .map(|(h, _)| h)
            .reduce(
                || vec![0u64; nblocks * width],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(s, t)| *s += t);
                    a
                },
            );
    }
    let (mut h, mut buf) = fresh();
    if n == 1 {
        all_pairs(grid, length, v, &mut h, &mut buf);
        return h;
    }
    (0..n).for_each(|cy| row_dispatch(grid, length, cy, v, &mut h, &mut buf));
    h
}

/// One row of home cells in the widest vector build the CPU has. The counts are integers
/// from the same IEEE operations in every build (Rust never fuses a multiply and an add on
/// its own), so every build gives the same result.
#[inline(always)]
fn row_dispatch<V: Visit>(grid: &PointGrid, length: f64, cy: usize, v: &V, h: &mut [u64], buf: &mut Scratch) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq") {
            // SAFETY: the CPU has the features (checked just above).
            return unsafe { row_avx512(grid, length, cy, v, h, buf) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { row_avx2(grid, length, cy, v, h, buf) };
        }
    }
    row(grid, length, cy, v, h, buf)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2")]
unsafe fn row_avx512<V: Visit>(
    grid: &PointGrid,
    length: f64,
    cy: usize,
    v: &V,
    h: &mut [u64],
    buf: &mut Scratch,
) {
    row(grid, length, cy, v, h, buf)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn row_avx2<V: Visit>(
    grid: &PointGrid,
    length: f64,
    cy: usize,
    v: &V,
    h: &mut [u64],
    buf: &mut Scratch,
) {
    row(grid, length, cy, v, h, buf)
}

/// The pairs of every home cell of row cy: within the cell, then with the upper half of its
/// stencil.
#[inline(always)]
fn row<V: Visit>(grid: &PointGrid, length: f64, cy: usize, v: &V, hist: &mut [u64], buf: &mut Scratch) {
    let n = grid.n;
    let width = v.width();
    let (x, y) = (&grid.x, &grid.y);
    for cx in 0..n {
        let home = grid.range(cx, cy);
        if home.is_empty() {
            continue;
        }
        let b = cell_block(cx, cy, n);
        let h = &mut hist[b * width..(b + 1) * width];
        for i in home.clone() {
            v.visit(x[i], y[i], &x[i + 1..home.end], &y[i + 1..home.end], h, buf);
        }
        row_stencil(grid, length, cx, cy, v, h, buf);
        v.flush(h, buf);
    }
}

/// The pairs of home cell (cx, cy) with the upper half of its stencil.
#[inline(always)]
fn row_stencil<V: Visit>(
    grid: &PointGrid,
    length: f64,
    cx: usize,
    cy: usize,
    v: &V,
    h: &mut [u64],
    buf: &mut Scratch,
) {
    let n = grid.n as isize;
    let (x, y) = (&grid.x, &grid.y);
    let r = REACH as isize;
    let home = grid.range(cx, cy);
    let (cx, cy) = (cx as isize, cy as isize);
    // Row by row: the stencil's cells of one row are adjacent in the row-major order, so each
    // row is one run of points (two where it wraps around the box in x), not 2 REACH + 1.
    for oy in 0..=r {
        let (mut ny, mut sy) = (cy + oy, 0.0);
        if ny >= n {
            ny -= n;
            sy = length;
        }
        let lo = if oy == 0 { cx + 1 } else { cx - r };
        let hi = cx + r;
        // Cell columns [a, b] of row ny with their x shift.
        let mut parts = [(0isize, -1isize, 0.0f64); 2];
        if lo < 0 {
            parts[0] = (lo + n, n - 1, -length);
            parts[1] = (0, hi, 0.0);
        } else if hi >= n {
            parts[0] = (lo, n - 1, 0.0);
            parts[1] = (0, hi - n, length);
        } else {
            parts[0] = (lo, hi, 0.0);
        }
        for (a, b, sx) in parts {
            if b < a {
                continue;
            }
            let row = ny as usize * grid.n;
            let run = grid.start[row + a as usize] as usize..grid.start[row + b as usize + 1] as usize;
            if run.is_empty() {
                continue;
            }
            let (xs, ys) = (&x[run.clone()], &y[run]);
            for i in home.clone() {
                v.visit(x[i] - sx, y[i] - sy, xs, ys, h, buf);
            }
        }
    }
}

/// Every pair, at its minimum image (the grid has one cell: few particles or r_max near L/2).
/// The wrapped separations of particle i are formed first, then visited as one run.
fn all_pairs<V: Visit>(grid: &PointGrid, length: f64, v: &V, hist: &mut [u64], buf: &mut Scratch) {
    let (x, y) = (&grid.x, &grid.y);
    let width = v.width();
    let per = BLOCKS_PER_SIDE as f64 / length;
    let wrap = |d: f64| super::grid::min_image(d, length);
    let (mut dx, mut dy) = (vec![0.0; x.len()], vec![0.0; x.len()]);
    for i in 0..x.len() {
        let b = super::block_of(x[i], y[i], per);
        let h = &mut hist[b * width..(b + 1) * width];
        let m = x.len() - i - 1;
        for (k, j) in (i + 1..x.len()).enumerate() {
            dx[k] = wrap(x[j] - x[i]);
            dy[k] = wrap(y[j] - y[i]);
        }
        v.visit(0.0, 0.0, &dx[..m], &dy[..m], h, buf);
        v.flush(h, buf);
    }
}

/// Fewest bins a D2 fit uses.
pub const FIT_MIN_BINS: usize = 5;
/// Smallest r_hi / r_lo of a D2 fit: a power law seen over less than a factor 4 in r is not
/// told apart from a curve.
pub const FIT_MIN_SPAN: f64 = 4.0;
/// Fewest pairs in every bin of a D2 fit (the log of a count below ~20 is biased by more than
/// its own error allows to ignore: E\[ln X\] - ln E\[X\] ~ -1/(2 E\[X\])).
pub const FIT_MIN_PAIRS: u64 = 20;
/// A fit whose chi-square p-value is below this is refused: no power law holds there.
pub const FIT_P_MIN: f64 = 1e-3;
/// Log bins per factor two of the automatic D2 measurement.
pub const D2_BINS_PER_OCTAVE: usize = 3;
/// The automatic D2 measurement looks down to r_hi / 2^D2_OCTAVES.
pub const D2_OCTAVES: usize = 10;

/// A power law g(r) = c r^(D2 - 2) fitted over a range of r.
#[derive(Clone, Debug, PartialEq)]
pub struct PowerLawFit {
    /// The correlation dimension D2 = 2 + slope of ln g against ln r.
    pub d2: f64,
    /// Its jackknife standard error over the blocks (the fit repeated with each block left out).
    pub error: f64,
    /// Lower edge of the first bin fitted.
    pub r_lo: f64,
    /// Upper edge of the last bin fitted.
    pub r_hi: f64,
    /// Bins fitted.
    pub bins: usize,
    /// Weighted sum of squared residuals, and its degrees of freedom (bins - 2).
    pub chi2: f64,
    /// Degrees of freedom of `chi2`.
    pub dof: usize,
    /// Pr(chi2_dof > chi2): at least [`FIT_P_MIN`] for an accepted fit.
    pub p_value: f64,
}

/// The correlation dimension from log-binned g(r): a fit, or the reason none is given.
#[derive(Clone, Debug, PartialEq)]
pub struct CorrelationDimension {
    /// The accepted fit.
    pub fit: Option<PowerLawFit>,
    /// Why there is no fit (too few pairs, too short a range, or chi-square says the data are
    /// not a power law).
    pub refusal: Option<String>,
    /// The log-binned g(r) it was fitted to.
    pub correlation: PairCorrelation,
}

impl CorrelationDimension {
    /// Measures g(r) in log bins and fits D2.
    ///
    /// `range = Some((r_lo, r_hi))` fits exactly the log bins (3 per factor two) between them.
    /// `None` takes r_hi as the mean spacing L / sqrt(N) (at most L/2) and extends the fit
    /// down from it, through every bin holding at least [`FIT_MIN_PAIRS`] pairs, to at most
    /// r_hi / 2^10.
    pub fn measure(x: &[f64], y: &[f64], length: f64, range: Option<(f64, f64)>) -> Result<Self> {
        let n = x.len().max(1) as f64;
        let (r_lo, r_hi, auto) = match range {
            Some((lo, hi)) => {
                if !(hi > 0.0 && hi <= length / 2.0) {
                    return Err(Error::param(
                        "analysis.d2_r_max",
                        hi,
                        format!("must lie in (0, L/2] = (0, {}]", length / 2.0),
                    ));
                }
                if !(lo > 0.0 && lo < hi) {
                    return Err(Error::param(
                        "analysis.d2_r_min",
                        lo,
                        format!("must lie in (0, r_max) = (0, {hi})"),
                    ));
                }
                (lo, hi, false)
            }
            None => {
                let hi = (length / n.sqrt()).min(length / 2.0);
                (hi / 2f64.powi(D2_OCTAVES as i32), hi, true)
            }
        };
        let bins = (((r_hi / r_lo).log2() * D2_BINS_PER_OCTAVE as f64).round() as usize).max(1);
        let request = PairRequest { r_max: r_hi, bins, binning: Binning::Log { r_min: r_lo } };
        let correlation = PairCorrelation::measure(x, y, length, &request)?;
        let mut first = 0;
        if auto {
            // The longest run of bins ending at r_hi that all hold enough pairs.
            first = bins;
            while first > 0 && correlation.pairs[first - 1] >= FIT_MIN_PAIRS {
                first -= 1;
            }
        }
        let (fit, refusal) = match fit_power_law(&correlation, first) {
            Ok(f) => (Some(f), None),
            Err(why) => (None, Some(why)),
        };
        Ok(CorrelationDimension { fit, refusal, correlation })
    }
}

/// Weighted least squares of ln g on ln r over bins `first..`, or the reason it is refused.
fn fit_power_law(c: &PairCorrelation, first: usize) -> std::result::Result<PowerLawFit, String> {
    let bins = c.pairs.len();
    let used = bins - first;
    let r_lo = c.edges[first.min(bins)];
    let r_hi = c.edges[bins];
    if used < FIT_MIN_BINS {
        return Err(format!(
            "only {used} log bins between r = {r_lo:.4e} and {r_hi:.4e} hold at least {FIT_MIN_PAIRS} pairs; \
             a fit needs {FIT_MIN_BINS} (more particles, or a larger r range)"
        ));
    }
    if r_hi / r_lo < FIT_MIN_SPAN {
        return Err(format!(
            "the range r = {r_lo:.4e} .. {r_hi:.4e} spans a factor {:.2}, less than {FIT_MIN_SPAN}",
            r_hi / r_lo
        ));
    }
    if let Some(k) = (first..bins).find(|&k| c.pairs[k] < FIT_MIN_PAIRS) {
        return Err(format!(
            "the bin at r = {:.4e} holds {} pairs, fewer than the {FIT_MIN_PAIRS} a logarithm needs",
            c.edges[k], c.pairs[k]
        ));
    }
    let centres = c.centres();
    let xs: Vec<f64> = centres[first..].iter().map(|r| r.ln()).collect();
    // The error of ln g: the jackknife's, never below the counting error 1/sqrt(pairs).
    let sig: Vec<f64> = (first..bins)
        .map(|k| {
            let jk = c.error[k] / c.g[k];
            let poisson = 1.0 / (c.pairs[k] as f64).sqrt();
            if jk.is_finite() { jk.max(poisson) } else { poisson }
        })
        .collect();
    let w: Vec<f64> = sig.iter().map(|s| 1.0 / (s * s)).collect();
    let slope_of = |g: &[f64]| -> (f64, f64) {
        let ys = g[first..].iter().map(|v| v.ln());
        let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for ((&x, y), &wi) in xs.iter().zip(ys).zip(&w) {
            sw += wi;
            sx += wi * x;
            sy += wi * y;
            sxx += wi * x * x;
            sxy += wi * x * y;
        }
        let slope = (sw * sxy - sx * sy) / (sw * sxx - sx * sx);
        (slope, (sy - slope * sx) / sw)
    };
    let (slope, intercept) = slope_of(&c.g);
    let chi2: f64 = xs
        .iter()
        .zip(&c.g[first..])
        .zip(&w)
        .map(|((&x, &g), &wi)| {
            let r = g.ln() - (intercept + slope * x);
            wi * r * r
        })
        .sum();
    let dof = used - 2;
    let p_value = special::chi2_sf(chi2, dof as f64);
    if p_value < FIT_P_MIN {
        return Err(format!(
            "ln g is not linear in ln r over r = {r_lo:.4e} .. {r_hi:.4e}: chi2 = {chi2:.1} for {dof} \
             degrees of freedom (p = {p_value:.1e} < {FIT_P_MIN}); no power law holds there"
        ));
    }
    let error = jackknife_sd(
        &c.leave_one_out(|g| if g[first..].iter().all(|v| *v > 0.0) { slope_of(g).0 } else { f64::NAN }),
    );
    Ok(PowerLawFit { d2: 2.0 + slope, error, r_lo, r_hi, bins: used, chi2, dof, p_value })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_f32_root_of_every_slot_is_its_bin() {
        // The fine-slot bin is floor(sqrt(t)) of the slot t computed in f32: exact for every
        // slot a byte bin can have (t < 255^2 + 1), checked against the integer root.
        for t in 0..=(FINE_MAX_BINS * FINE_MAX_BINS) as i32 {
            let k = (t as f32).sqrt() as i32;
            assert!(k * k <= t && (k + 1) * (k + 1) > t, "slot {t}: {k}");
        }
    }

    #[test]
    fn every_build_bins_a_run_the_same() {
        // The AVX-512 kernel (masked tails) against the portable loop, on runs of every length
        // from 0 to 40 (every tail) with candidates inside, at and past r_max.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        let r_max: f64 = 0.1;
        let (xi, yi) = (0.5, 0.5);
        for bins in [1, 7, 100, FINE_MAX_BINS] {
            let fast = FineSlots::new(bins, r_max * r_max);
            if !fast.avx512 {
                // Nothing to compare on this CPU: the portable loop is the only build.
                continue;
            }
            let mut portable = FineSlots::new(bins, r_max * r_max);
            portable.avx512 = false;
            for len in 0..=40 {
                let mut xs: Vec<f64> =
                    (0..len).map(|_| xi + (rng.random::<f64>() - 0.5) * 3.0 * r_max).collect();
                let ys: Vec<f64> = (0..len).map(|_| yi + (rng.random::<f64>() - 0.5) * 3.0 * r_max).collect();
                if len > 0 {
                    xs[0] = xi + r_max; // exactly at r_max (dy below may add to it)
                }
                let run = |v: &FineSlots| {
                    let mut h = vec![0u64; bins + 1];
                    let mut buf = Scratch::new(64);
                    v.visit(xi, yi, &xs, &ys, &mut h, &mut buf);
                    let queued = buf.bin[..buf.queued].to_vec();
                    v.flush(&mut h, &mut buf);
                    (queued, h)
                };
                assert_eq!(run(&fast), run(&portable), "bins {bins}, run of {len}");
            }
        }
    }
}
