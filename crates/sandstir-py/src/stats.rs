//! The core's steady-state statistics (`sandstir::analysis::stats`) for `sandstir.stats`, which
//! wraps them in its dataclasses: one rule, whichever language prints the number.

use crate::errors::IntoPyResult;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use sandstir::analysis::stats::{self, Estimate, SteadyRule};

/// (mean, se, blocks) of an [`Estimate`].
type EstimateTuple = (f64, f64, usize);

/// (steady, steady_from, D, E, collision_rate, records, D stroboscopic, E stroboscopic,
/// periods) of a summary.
type SummaryTuple = (
    bool,
    f64,
    EstimateTuple,
    EstimateTuple,
    f64,
    usize,
    Option<EstimateTuple>,
    Option<EstimateTuple>,
    usize,
);

/// (phase, mean, se, periods, from, uniform, strobe) of a phase profile.
type ProfileTuple = (Vec<f64>, Vec<f64>, Vec<f64>, usize, f64, EstimateTuple, EstimateTuple);

fn estimate(e: Estimate) -> EstimateTuple {
    (e.mean, e.se, e.blocks)
}

/// (mean, se, blocks) of `x` in `blocks` contiguous blocks.
#[pyfunction]
#[pyo3(name = "_block_average")]
pub fn block_average(x: PyReadonlyArray1<'_, f64>, blocks: usize) -> PyResult<EstimateTuple> {
    stats::block_average(x.as_slice()?, blocks).map(estimate).py_err()
}

/// Index of the first steady record (E's rule, and D's drift test when `dispersion` is given),
/// or None.
#[pyfunction]
#[pyo3(name = "_steady_start", signature = (t, energy, dispersion, rel, window, period = None))]
pub fn steady_start(
    t: PyReadonlyArray1<'_, f64>,
    energy: PyReadonlyArray1<'_, f64>,
    dispersion: Option<PyReadonlyArray1<'_, f64>>,
    rel: f64,
    window: usize,
    period: Option<f64>,
) -> PyResult<Option<usize>> {
    let d = dispersion.as_ref().map(|d| d.as_slice()).transpose()?;
    stats::steady_start(t.as_slice()?, energy.as_slice()?, d, &SteadyRule { rel, window, period }).py_err()
}

/// (first record of the averaging window, whether it starts the steady state).
#[pyfunction]
#[pyo3(name = "_window_start", signature = (t, energy, dispersion, rel, window, period = None))]
pub fn window_start(
    t: PyReadonlyArray1<'_, f64>,
    energy: PyReadonlyArray1<'_, f64>,
    dispersion: Option<PyReadonlyArray1<'_, f64>>,
    rel: f64,
    window: usize,
    period: Option<f64>,
) -> PyResult<(usize, bool)> {
    let d = dispersion.as_ref().map(|d| d.as_slice()).transpose()?;
    stats::window_start(t.as_slice()?, energy.as_slice()?, d, &SteadyRule { rel, window, period }).py_err()
}

/// The summary as a [`SummaryTuple`].
#[pyfunction]
#[pyo3(name = "_summarize", signature = (t, energy, dispersion, collisions, n, blocks, rel, window, period = None))]
pub fn summarize(
    t: PyReadonlyArray1<'_, f64>,
    energy: PyReadonlyArray1<'_, f64>,
    dispersion: PyReadonlyArray1<'_, f64>,
    collisions: PyReadonlyArray1<'_, f64>,
    n: u64,
    blocks: usize,
    rel: f64,
    window: usize,
    period: Option<f64>,
) -> PyResult<SummaryTuple> {
    let s = stats::summarize_columns(
        t.as_slice()?,
        energy.as_slice()?,
        dispersion.as_slice()?,
        collisions.as_slice()?,
        n,
        blocks,
        &SteadyRule { rel, window, period },
    )
    .py_err()?;
    Ok((
        s.steady,
        s.steady_from,
        estimate(s.dispersion),
        estimate(s.energy),
        s.collision_rate,
        s.records,
        s.dispersion_stroboscopic.map(estimate),
        s.energy_stroboscopic.map(estimate),
        s.periods,
    ))
}

/// The phase profile of `x` (`sandstir::analysis::phases`) as a [`ProfileTuple`]; `bins` None
/// takes the record phases ([`stats::record_bins`]).
#[pyfunction]
#[pyo3(name = "_phase_profile", signature = (t, x, period, start, bins, strobe_phase, blocks))]
pub fn phase_profile(
    t: PyReadonlyArray1<'_, f64>,
    x: PyReadonlyArray1<'_, f64>,
    period: f64,
    start: f64,
    bins: Option<usize>,
    strobe_phase: f64,
    blocks: usize,
) -> PyResult<ProfileTuple> {
    let t = t.as_slice()?;
    let bins = bins.unwrap_or_else(|| stats::record_bins(t, period));
    let p = sandstir::analysis::phases::phase_profile(
        t,
        x.as_slice()?,
        period,
        start,
        bins,
        strobe_phase,
        blocks,
    )
    .py_err()?;
    Ok((
        p.phase,
        p.bins.iter().map(|b| b.mean).collect(),
        p.bins.iter().map(|b| b.se).collect(),
        p.periods,
        p.from,
        estimate(p.uniform),
        estimate(p.strobe),
    ))
}

/// "clustered", "homogeneous", "sub-Poisson" or "undetermined".
#[pyfunction]
#[pyo3(name = "_verdict")]
pub fn verdict(d: f64, se: f64) -> &'static str {
    stats::verdict(d, se)
}

/// (low, high, low_mean, high_mean, separation, p_value) of the best split of the seeds.
type SplitTuple = (Vec<usize>, Vec<usize>, f64, f64, f64, f64);

/// (n, mean, se, error_from, block_se, seed_sd, seed_se, bimodal, split) of a seed average.
type SeedsTuple = (usize, f64, f64, &'static str, f64, f64, f64, bool, Option<SplitTuple>);

/// Per-seed means and block errors combined (`sandstir::analysis::seeds`) as a [`SeedsTuple`].
#[pyfunction]
#[pyo3(name = "_combine_seeds")]
pub fn combine_seeds(
    py: Python<'_>,
    means: PyReadonlyArray1<'_, f64>,
    ses: PyReadonlyArray1<'_, f64>,
) -> PyResult<SeedsTuple> {
    let (means, ses) = (means.as_slice()?.to_vec(), ses.as_slice()?.to_vec());
    // The first call for a number of seeds draws its Monte Carlo null law: release the GIL.
    let a = py.detach(|| sandstir::analysis::seeds::combine_seeds(&means, &ses)).py_err()?;
    let split = a.split.map(|s| (s.low, s.high, s.low_mean, s.high_mean, s.separation, s.p_value));
    Ok((a.n, a.mean, a.se, a.error_from.as_str(), a.block_se, a.seed_sd, a.seed_se, a.bimodal, split))
}
