//! The core's steady-state statistics (`sandstir::analysis::stats`) for `sandstir.stats`, which
//! wraps them in its dataclasses: one rule, whichever language prints the number.

use crate::errors::IntoPyResult;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use sandstir::analysis::stats::{self, Estimate, SteadyRule};

/// (mean, se, blocks) of an [`Estimate`].
type EstimateTuple = (f64, f64, usize);

/// (steady, steady_from, D, E, collision_rate, records) of a summary.
type SummaryTuple = (bool, f64, EstimateTuple, EstimateTuple, f64, usize);

fn estimate(e: Estimate) -> EstimateTuple {
    (e.mean, e.se, e.blocks)
}

/// (mean, se, blocks) of `x` in `blocks` contiguous blocks.
#[pyfunction]
#[pyo3(name = "_block_average")]
pub fn block_average(x: PyReadonlyArray1<'_, f64>, blocks: usize) -> PyResult<EstimateTuple> {
    stats::block_average(x.as_slice()?, blocks).map(estimate).py_err()
}

/// Index of the first steady record of E, or None.
#[pyfunction]
#[pyo3(name = "_steady_start", signature = (t, energy, rel, window, period = None))]
pub fn steady_start(
    t: PyReadonlyArray1<'_, f64>,
    energy: PyReadonlyArray1<'_, f64>,
    rel: f64,
    window: usize,
    period: Option<f64>,
) -> PyResult<Option<usize>> {
    stats::steady_start(t.as_slice()?, energy.as_slice()?, &SteadyRule { rel, window, period }).py_err()
}

/// (steady, steady_from, (D mean, se, blocks), (E mean, se, blocks), collision_rate, records).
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
    Ok((s.steady, s.steady_from, estimate(s.dispersion), estimate(s.energy), s.collision_rate, s.records))
}

/// "clustered", "homogeneous", "sub-Poisson" or "undetermined".
#[pyfunction]
#[pyo3(name = "_verdict")]
pub fn verdict(d: f64, se: f64) -> &'static str {
    stats::verdict(d, se)
}
