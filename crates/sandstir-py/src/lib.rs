//! Python bindings of sandstir: the extension module `sandstir._core`.
//!
//! Thin wrappers only: arguments are converted and checked here, the physics runs in the core
//! crate with the GIL released, and results come back as NumPy arrays (views of the engine's
//! memory where the layout allows it, see `views`). Errors map to the exception classes of
//! `sandstir.exceptions` (`errors`). The Python-facing documentation lives in
//! `python/sandstir/_core.pyi`, which a test checks against this module. Run files (save, load,
//! `sandstir.open`) go through the sandstir-io crate (`file`); the `sandstir` console script
//! through the CLI crate's library, behind the `console` feature (`cli`).

#![warn(missing_docs)]

mod analysis;
#[cfg(feature = "console")]
mod cli;
mod clustering;
mod convert;
mod errors;
mod file;
mod gridded;
mod resolved;
mod run;
mod simulation;
mod stats;
mod views;

use pyo3::prelude::*;

/// Names of the bundled scenes (e.g. "paper/fig1b"), usable wherever a scene is expected.
#[pyfunction]
fn scenes() -> Vec<&'static str> {
    sandstir::scene::BUNDLED.iter().map(|(n, _)| *n).collect()
}

/// The TOML text of a bundled scene.
#[pyfunction]
fn scene_text(name: &str) -> PyResult<&'static str> {
    use errors::IntoPyResult;
    sandstir::scene::bundled_text(name).py_err()
}

/// Units and long name of a run file's dataset called `name` (the writer's table,
/// `sandstir_io::dims::units_of`), for `RunFile.to_xarray`.
#[pyfunction]
#[pyo3(name = "_units")]
fn units(name: &str) -> (&'static str, &'static str) {
    sandstir_io::dims::units_of(name)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    sandstir_io::field::install();
    m.add_class::<simulation::PySimulation>()?;
    m.add_class::<gridded::PyGriddedFlow>()?;
    m.add_class::<analysis::Dispersion>()?;
    m.add_class::<analysis::Histogram>()?;
    m.add_class::<views::StateKeeper>()?;
    m.add_class::<file::PyRunFile>()?;
    m.add_class::<file::Snapshot>()?;
    m.add_class::<resolved::ResolvedScene>()?;
    m.add_function(wrap_pyfunction!(resolved::resolve, m)?)?;
    m.add_function(wrap_pyfunction!(file::open, m)?)?;
    m.add_function(wrap_pyfunction!(units, m)?)?;
    #[cfg(feature = "console")]
    m.add_function(wrap_pyfunction!(cli::cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(scenes, m)?)?;
    m.add_function(wrap_pyfunction!(scene_text, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::lyapunov, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::converge, m)?)?;
    m.add_function(wrap_pyfunction!(stats::block_average, m)?)?;
    m.add_function(wrap_pyfunction!(stats::steady_start, m)?)?;
    m.add_function(wrap_pyfunction!(stats::summarize, m)?)?;
    m.add_function(wrap_pyfunction!(stats::phase_profile, m)?)?;
    m.add_function(wrap_pyfunction!(stats::window_start, m)?)?;
    m.add_function(wrap_pyfunction!(stats::verdict, m)?)?;
    m.add_function(wrap_pyfunction!(stats::combine_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(clustering::box_scales, m)?)?;
    m.add_function(wrap_pyfunction!(clustering::pair_correlation, m)?)?;
    m.add_function(wrap_pyfunction!(clustering::correlation_dimension, m)?)?;
    m.add_function(wrap_pyfunction!(clustering::voronoi_areas, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
