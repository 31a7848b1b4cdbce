//! sandstir's run files: the HDF5 output file (layout in `docs/output.md`) and its XDMF
//! sidecar, read back, continued (`--resume`, `Simulation.load`) and written safely. The CLI and
//! the Python package both use this crate; it knows nothing of either.
//!
//! One file per run. `sandstir run` checkpoints it after every snapshot (series, final state,
//! P(m)) through two alternating copies that are renamed into place ([`swap`]), so a run that
//! is killed at any moment leaves a readable file holding everything up to its last checkpoint,
//! which `--resume` continues.

#![warn(missing_docs)]

pub mod clustering;
pub mod dims;
pub mod error;
pub mod field;
pub mod read;
pub mod resume;
pub mod swap;
pub mod write;
pub mod xdmf;

pub use error::{Error, Result};

use hdf5::Location;
use hdf5::types::VarLenUnicode;

/// Version of the file layout, stored as the root attribute `sandstir_format`.
pub const FORMAT: u32 = 2;

/// Names of the series datasets, in the order `info` lists them.
pub const SERIES: [&str; 6] = ["t", "energy", "temperature", "dispersion", "collisions", "dissipated"];

/// Name of snapshot group number `i`.
pub fn snapshot_name(i: usize) -> String {
    format!("{i:04}")
}

/// Writes (or overwrites) a scalar attribute.
pub fn set_attr<T: hdf5::H5Type>(loc: &Location, name: &str, value: &T) -> hdf5::Result<()> {
    if loc.attr_names()?.iter().any(|n| n == name) {
        loc.delete_attr(name)?;
    }
    loc.new_attr::<T>().create(name)?.write_scalar(value)
}

/// Writes (or overwrites) a string attribute.
pub fn set_str(loc: &Location, name: &str, value: &str) -> hdf5::Result<()> {
    // Interior NUL bytes cannot be stored in an HDF5 string; they never occur in our text.
    let clean: String = value.chars().filter(|c| *c != '\0').collect();
    let v: VarLenUnicode = clean.parse().map_err(|e| hdf5::Error::from(format!("{e}")))?;
    set_attr(loc, name, &v)
}

/// Writes (or overwrites) a 1-D numeric attribute.
pub fn set_vec(loc: &Location, name: &str, value: &[f64]) -> hdf5::Result<()> {
    if loc.attr_names()?.iter().any(|n| n == name) {
        loc.delete_attr(name)?;
    }
    loc.new_attr::<f64>().shape(value.len()).create(name)?.write_raw(value)
}
