//! The `sandstir` console script of the Python package: the CLI library's command, run with
//! the GIL released.

use pyo3::prelude::*;
use std::ffi::OsString;

/// Runs the `sandstir` command line `argv` (program name first, as sys.argv) and returns its
/// exit code. Output goes straight to the process's stdout and stderr. `sandstir run` takes
/// over Ctrl-C for the rest of the process: meant for the console script, not for a session.
#[pyfunction]
#[pyo3(name = "_cli_main")]
pub fn cli_main(py: Python<'_>, argv: Vec<OsString>) -> i32 {
    py.detach(|| sandstir_cli::main(argv))
}
