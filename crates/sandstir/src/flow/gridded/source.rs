//! Where a scene's gridded field comes from, and the prepared grids shared by every part of a
//! run (the plan, the engine, each species of a mixture, the Lyapunov driver).
//!
//! A scene names its field by `flow.file`, read by the file reader a front end installs
//! ([`set_file_reader`]; sandstir-io's reads HDF5 and NetCDF-4), or, with an empty file, by
//! `flow.checksum`, the digest of a field handed over in memory ([`register`]; the Python
//! `GriddedFlow`). Prepared grids are kept by what they were made from (the file's path, size
//! and modification time, or the checksum, and the interpolation keys), the last
//! [`KEEP`] of them alive, so that checking a scene and then running it reads and prefilters the
//! field once.

use super::{FieldData, Grid, Interpolation, TimeInterpolation};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, Weak};
use std::time::SystemTime;

/// Reads a field file.
pub type FileReader = fn(&Path) -> Result<FieldData>;

static READER: OnceLock<FileReader> = OnceLock::new();

/// Installs the reader of field files (once per process; later calls keep the first).
pub fn set_file_reader(reader: FileReader) {
    let _ = READER.set(reader);
}

/// Fields handed over in memory, by checksum; the caller keeps them alive.
static MEMORY: Mutex<Vec<(String, Weak<FieldData>)>> = Mutex::new(Vec::new());

/// Makes `data` findable by its checksum (which it returns) for as long as the caller holds it.
pub fn register(data: &Arc<FieldData>) -> String {
    let sum = data.checksum();
    let mut m = MEMORY.lock().unwrap_or_else(|e| e.into_inner());
    m.retain(|(_, w)| w.strong_count() > 0);
    if !m.iter().any(|(s, w)| *s == sum && w.strong_count() > 0) {
        m.push((sum.clone(), Arc::downgrade(data)));
    }
    sum
}

/// How many prepared grids stay alive after their last user drops them.
pub const KEEP: usize = 2;

#[derive(Clone, Debug, PartialEq)]
enum Origin {
    File { path: PathBuf, len: u64, modified: Option<SystemTime> },
    Memory(String),
}

#[derive(Clone, Debug, PartialEq)]
struct Key {
    origin: Origin,
    length: u64,
    interpolation: Interpolation,
    time: TimeInterpolation,
    period: Option<u64>,
}

static GRIDS: Mutex<Vec<(Key, Arc<Grid>)>> = Mutex::new(Vec::new());

/// The scene keys of a gridded flow.
#[derive(Clone, Copy, Debug)]
pub struct Request<'a> {
    /// `flow.file` (empty: from memory by checksum).
    pub file: &'a str,
    /// `flow.checksum`, which the data must match when given.
    pub checksum: Option<&'a str>,
    /// `box.length`.
    pub length: f64,
    /// `flow.interpolation`.
    pub interpolation: Interpolation,
    /// `flow.time_interpolation`.
    pub time: TimeInterpolation,
    /// `flow.period`.
    pub period: Option<f64>,
}

/// The prepared grid for a scene's keys: from the cache, or read (or found in memory),
/// checked against the checksum and prepared.
pub fn grid(req: &Request<'_>) -> Result<Arc<Grid>> {
    let origin = if req.file.is_empty() {
        match req.checksum {
            Some(sum) => Origin::Memory(sum.to_owned()),
            None => {
                return Err(Error::param(
                    "flow.file",
                    "\"\"",
                    "a gridded flow needs a field file (HDF5 or NetCDF-4), or from Python a \
                     sandstir.GriddedFlow handed to the simulation",
                ));
            }
        }
    } else {
        let path = PathBuf::from(req.file);
        let meta = std::fs::metadata(&path).map_err(|e| {
            Error::Field(format!("file `{}` cannot be read (flow.file): {e}", path.display()))
        })?;
        Origin::File { path, len: meta.len(), modified: meta.modified().ok() }
    };
    let key = Key {
        origin: origin.clone(),
        length: req.length.to_bits(),
        interpolation: req.interpolation,
        time: req.time,
        period: req.period.map(f64::to_bits),
    };
    let cached = {
        let g = GRIDS.lock().unwrap_or_else(|e| e.into_inner());
        g.iter().find(|(k, _)| *k == key).map(|(_, g)| g.clone())
    };
    let grid = match cached {
        Some(g) => g,
        None => {
            let data = match &origin {
                Origin::File { path, .. } => {
                    let Some(read) = READER.get() else {
                        return Err(Error::Field(format!(
                            "file `{}`: this build of sandstir has no field-file reader (the \
                             command-line tool and the Python package install sandstir-io's)",
                            path.display()
                        )));
                    };
                    Arc::new(read(path)?)
                }
                Origin::Memory(sum) => {
                    let m = MEMORY.lock().unwrap_or_else(|e| e.into_inner());
                    match m.iter().find(|(s, _)| s == sum).and_then(|(_, w)| w.upgrade()) {
                        Some(d) => d,
                        None => {
                            return Err(Error::Field(format!(
                                "with checksum {sum} (flow.checksum, flow.file empty) is not in \
                                 memory: hand the GriddedFlow to the simulation, or give \
                                 flow.file"
                            )));
                        }
                    }
                }
            };
            let g = Arc::new(Grid::new(&data, req.length, req.interpolation, req.time, req.period)?);
            let mut all = GRIDS.lock().unwrap_or_else(|e| e.into_inner());
            all.retain(|(k, _)| *k != key);
            all.push((key, g.clone()));
            if all.len() > KEEP {
                all.remove(0);
            }
            g
        }
    };
    if let Some(sum) = req.checksum
        && sum != grid.checksum()
    {
        return Err(Error::Field(format!(
            "{}: its checksum is {}, but flow.checksum = {sum}: the field changed since the \
             scene (or the run being continued) recorded it",
            grid.source(),
            grid.checksum()
        )));
    }
    Ok(grid)
}
