//! Clustering measured at every scale (docs/model.md 7.2): box counting D(l) and P(m) for every
//! box side from L/2 down to the mean spacing ([`scales`]), the pair correlation g(r) and the
//! correlation dimension D2 ([`pairs`]), and the areas of the periodic Voronoi cells
//! ([`voronoi`]).
//!
//! All of them work on plain coordinate slices in the periodic square [0, L)^2, like
//! [`crate::analysis::boxcount`], so they apply to any snapshot, a run file's or one from
//! elsewhere. Each result carries its null reference (independent uniform positions) and an
//! error bar. The error bars come from the same delete-a-block jackknife over a 4 x 4 grid of
//! blocks of the box ([`BLOCKS_PER_SIDE`]): it sees the correlations that clustering brings,
//! which a Poisson error would not.

mod grid;
pub mod pairs;
pub mod scales;
pub mod voronoi;

pub use pairs::{Binning, CorrelationDimension, PairCorrelation, PairRequest, PowerLawFit};
pub use scales::{Scale, ScaleRequest, Scales};
pub use voronoi::VoronoiAreas;

use crate::particles::Particles;
use crate::scene::{AnalysisSpec, RecordMeasure};

/// The g(r) request of a scene's `[analysis]` for `n` particles in a box of side `length`:
/// `pair_bins` linear bins out to `pair_spacings` mean spacings, at most L/2.
pub fn pair_request(spec: &AnalysisSpec, n: usize, length: f64) -> PairRequest {
    PairRequest::spaced(n, length, spec.pair_spacings, spec.pair_bins)
}

/// Positions in particle-id order: the clustering numbers of a state must not depend on the
/// slot order the collision cells leave (the Voronoi areas are summed in input order), so a
/// run and its resumed continuation record the same bits.
pub fn positions_by_id(p: &Particles) -> (Vec<f64>, Vec<f64>) {
    let n = p.len();
    let (mut x, mut y) = (vec![0.0; n], vec![0.0; n]);
    for (slot, &id) in p.id.iter().enumerate() {
        x[id as usize] = p.x[slot];
        y[id as usize] = p.y[slot];
    }
    (x, y)
}

/// One record of the series' clustering columns (`analysis.record`): NaN where a measure has
/// no value (D2 refused, or too few particles).
pub fn record_values(p: &Particles, asked: &[RecordMeasure]) -> Vec<(&'static str, f64)> {
    let (x, y) = positions_by_id(p);
    measure_values(&x, &y, p.length, asked)
}

/// [`record_values`] of bare positions in a box of side `length` (one species of a mixture).
pub fn measure_values(
    x: &[f64],
    y: &[f64],
    length: f64,
    asked: &[RecordMeasure],
) -> Vec<(&'static str, f64)> {
    let p = Particles { length, ..Default::default() };
    asked
        .iter()
        .map(|&m| {
            let v = match m {
                RecordMeasure::VoronoiSd => {
                    VoronoiAreas::measure(x, y, p.length).map(|v| v.normalised_sd()).unwrap_or(f64::NAN)
                }
                RecordMeasure::D2 => CorrelationDimension::measure(x, y, p.length, None)
                    .ok()
                    .and_then(|c| c.fit)
                    .map_or(f64::NAN, |f| f.d2),
            };
            (m.column(), v)
        })
        .collect()
}

/// The box is cut into `BLOCKS_PER_SIDE`^2 blocks for the jackknife error bars: 16 blocks give
/// 15 degrees of freedom, and a block side of L/4 stays well above the pair distances and cell
/// sizes measured at the N sandstir runs.
pub const BLOCKS_PER_SIDE: usize = 4;

/// Jackknife over blocks: the estimates with one block left out, `theta[b]`, give the variance
/// (K - 1)/K sum_b (theta_b - mean)^2 of the full estimate (Efron's delete-one jackknife with
/// the blocks as the units). Only the blocks that held particles are passed in. Fewer than two
/// gives NaN: there is no spread to measure.
pub(crate) fn jackknife_sd(theta: &[f64]) -> f64 {
    let k = theta.len();
    if k < 2 {
        return f64::NAN;
    }
    let mean = theta.iter().sum::<f64>() / k as f64;
    let ss: f64 = theta.iter().map(|t| (t - mean) * (t - mean)).sum();
    ((k as f64 - 1.0) / k as f64 * ss).sqrt()
}

/// The jackknife block of a position: row-major over the [`BLOCKS_PER_SIDE`]^2 blocks.
#[inline]
pub(crate) fn block_of(x: f64, y: f64, blocks_per_length: f64) -> usize {
    let k = BLOCKS_PER_SIDE;
    let bx = ((x * blocks_per_length) as usize).min(k - 1);
    let by = ((y * blocks_per_length) as usize).min(k - 1);
    by * k + bx
}
