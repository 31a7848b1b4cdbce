//! Run files from Python: `Simulation.save` and `Simulation.load`, and `sandstir.open` to read
//! one (its final state, series and snapshots). All of it goes through the CLI library's HDF5
//! writer and reader, so Python reads what `sandstir run` writes and the other way round.
//!
//! Errors: a missing file is `RunFileNotFoundError` (a `FileNotFoundError`), an existing one
//! that `save` would replace `RunFileExistsError`, and anything else about a file (not HDF5,
//! not sandstir's, damaged, unwritable) `RunFileError`, with a message that names the file.

use crate::analysis::{Dispersion, Histogram};
use crate::convert;
use crate::errors::{RunFileError, RunFileExistsError, RunFileNotFoundError, to_py};
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sandstir::analysis::boxcount::BoxGrid;
use sandstir::scene::{self, Scene};
use sandstir::sim::Series;
use sandstir::sim::{Simulation, Totals};
use sandstir_io::Error as FileError;
use sandstir_io::read::{AttrValue, FinalState, RunFile, SnapMeta};
use sandstir_io::resume::{Continuation, continuation};
use sandstir_io::write::{Meta, Staged};
use std::path::{Path, PathBuf};

/// A reader or writer failure as `RunFileError`, naming the file.
fn file_err(path: &Path, f: FileError) -> PyErr {
    let msg = f.to_string();
    let shown = path.display().to_string();
    RunFileError::new_err(if msg.contains(&shown) { msg } else { format!("`{shown}`: {msg}") })
}

/// `RunFileNotFoundError` unless `path` exists.
fn must_exist(path: &Path) -> PyResult<()> {
    if path.exists() {
        Ok(())
    } else {
        Err(RunFileNotFoundError::new_err(format!("`{}`: no such run file", path.display())))
    }
}

/// Writes `sim` (with the series recorded before it was loaded, `prefix`) to `path` as one
/// run file: header, a snapshot of the current state, series, final state and P(m).
pub fn save(
    py: Python<'_>,
    sim: &Simulation,
    prefix: &Series,
    label: &str,
    path: &Path,
    force: bool,
) -> PyResult<()> {
    if path.is_dir() {
        return Err(RunFileError::new_err(format!("`{}` is a directory", path.display())));
    }
    if !force && path.exists() {
        return Err(RunFileExistsError::new_err(format!(
            "`{}` already exists; pass force=True to overwrite it",
            path.display()
        )));
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(RunFileNotFoundError::new_err(format!(
            "cannot write `{}`: no folder `{}`",
            path.display(),
            folder.display()
        )));
    }
    let write = || -> Result<(), FileError> {
        let mut staged = Staged::create(path, force)?;
        let w = staged.writer();
        w.prefix = prefix.clone();
        let command = format!("sandstir.Simulation.save (Python, sandstir {})", env!("CARGO_PKG_VERSION"));
        w.header(sim, &Meta { scene_name: label, command, overrides: &[] })?;
        w.snapshot(sim)?;
        w.checkpoint(sim, sim.step_index() >= sim.plan().steps)?;
        staged.commit()
    };
    py.detach(write).map_err(|f| file_err(path, f))
}

/// What `load` hands to `Simulation`.
pub struct Loaded {
    /// The continuation of the file's run.
    pub run: Continuation,
    /// A label for `Simulation.source`: the file's scene name, else the path.
    pub label: String,
}

/// Reads the run in `path` at its final state, with `overrides` (key, TOML literal) applied
/// to its scene. Bad overrides raise the scene's errors (SceneError, ParameterError); any
/// problem of the file itself is a `RunFileError`.
pub fn load(py: Python<'_>, path: &Path, overrides: Vec<(String, String)>) -> PyResult<Loaded> {
    must_exist(path)?;
    let keys: Vec<String> = overrides.iter().map(|(k, _)| k.clone()).collect();
    // The caller's overrides fail with the engine's error, the file with its own: `continuation`
    // carries either through as `Failed`.
    enum Failed {
        File(FileError),
        Override(sandstir::Error),
    }
    impl From<FileError> for Failed {
        fn from(e: FileError) -> Self {
            Failed::File(e)
        }
    }
    let read = || -> Result<Continuation, Failed> {
        let rf = RunFile::open(path)?;
        let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
        continuation(&rf, &keys, |table| {
            if overrides.is_empty() {
                return Ok(());
            }
            // The file's scene must be valid before the caller's overrides are blamed.
            Scene::from_table(table.clone()).map_err(FileError::from)?;
            overrides
                .iter()
                .try_for_each(|(k, v)| scene::apply_override(table, k, v))
                .and_then(|()| Scene::from_table(table.clone()).map(drop))
                .map_err(Failed::Override)
        })
    };
    let run = match py.detach(read) {
        Ok(run) => run,
        Err(Failed::Override(e)) => return Err(to_py(e)),
        Err(Failed::File(f)) => return Err(file_err(path, f)),
    };
    let label = if run.scene_name.is_empty() { path.display().to_string() } else { run.scene_name.clone() };
    Ok(Loaded { run, label })
}

/// An HDF5 run file written by `sandstir run` or `Simulation.save`, read into memory: the
/// final state, the time series and the list of snapshots (whose arrays are read on demand).
#[pyclass(module = "sandstir._core", name = "RunFile", frozen)]
#[derive(Debug)]
pub struct PyRunFile {
    path: PathBuf,
    source: String,
    scene_toml: String,
    t_end: f64,
    complete: bool,
    fin: FinalState,
    series: Series,
    snaps: Vec<SnapMeta>,
    grid: BoxGrid,
    /// The root attributes (provenance, the plan, docs/output.md), read once.
    attributes: Vec<(String, AttrValue)>,
    /// `sandstir_format`.
    format: u32,
}

/// One snapshot of a run file: positions (and velocities, if the run stored them) in
/// particle-id order, row i for particle i.
#[pyclass(module = "sandstir._core", name = "Snapshot", frozen, get_all)]
#[derive(Debug)]
pub struct Snapshot {
    /// Position of the snapshot in the file's list (0 = the first).
    index: usize,
    /// Time.
    t: f64,
    /// Step.
    step: u64,
    /// (N, 2) positions, row i for particle i.
    positions: Py<PyArray2<f64>>,
    /// (N, 2) velocities, or None if the run did not store them.
    velocities: Option<Py<PyArray2<f64>>>,
    /// The clustering measures stored with it (`analysis.snapshots`), by name.
    clustering: Py<PyDict>,
    /// Index of dispersion D of its positions on the file's box grid (as `RunFile.dispersion`).
    dispersion: f64,
}

#[pymethods]
impl Snapshot {
    fn __repr__(&self, py: Python<'_>) -> String {
        let n = self.positions.bind(py).shape()[0];
        format!(
            "Snapshot(index={}, t={}, step={}, N={n}, velocities={})",
            self.index,
            self.t,
            self.step,
            if self.velocities.is_some() { "True" } else { "False" }
        )
    }
}

/// Opens a run file (the output of `sandstir run` or `Simulation.save`) for reading.
#[pyfunction]
pub fn open(py: Python<'_>, path: PathBuf) -> PyResult<PyRunFile> {
    must_exist(&path)?;
    let read = || -> Result<PyRunFile, FileError> {
        let rf = RunFile::open(&path)?;
        let fin = rf.final_state()?;
        let kx = rf.u64_attr_opt("box_kx").unwrap_or(0) as usize;
        let ky = rf.u64_attr_opt("box_ky").unwrap_or(0) as usize;
        let grid =
            BoxGrid::new(kx, ky).map_err(|e| FileError::Input(format!("box grid {kx} x {ky}: {e}")))?;
        Ok(PyRunFile {
            source: rf.str_attr("scene_name").unwrap_or_default(),
            scene_toml: rf.str_attr("scene_toml")?,
            t_end: rf.f64_attr("t_end")?,
            complete: fin.complete,
            series: rf.series()?,
            snaps: rf.snapshots()?,
            attributes: rf.root_attributes(),
            format: rf.format(),
            fin,
            grid,
            path: path.clone(),
        })
    };
    py.detach(read).map_err(|f| file_err(&path, f))
}

impl PyRunFile {
    fn grid(&self, per_box: Option<f64>) -> PyResult<BoxGrid> {
        match per_box {
            None => Ok(self.grid),
            Some(pb) => BoxGrid::for_particles(self.fin.particles.len(), pb).map_err(to_py),
        }
    }
}

/// (N, 2) array of two columns (a copy).
fn pairs<'py>(py: Python<'py>, a: &[f64], b: &[f64]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let data: Vec<f64> = a.iter().zip(b).flat_map(|(x, y)| [*x, *y]).collect();
    let arr =
        Array2::from_shape_vec((a.len(), 2), data).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(PyArray2::from_owned_array(py, arr))
}

/// The series as a dict of 1-D arrays (copies), as `Simulation.series` gives it.
pub fn series_dict<'py>(py: Python<'py>, s: &Series) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_slice(py, &s.t))?;
    d.set_item("energy", PyArray1::from_slice(py, &s.energy))?;
    d.set_item("temperature", PyArray1::from_slice(py, &s.temperature))?;
    d.set_item("dispersion", PyArray1::from_slice(py, &s.dispersion))?;
    d.set_item("collisions", PyArray1::from_slice(py, &s.collisions))?;
    d.set_item("dissipated", PyArray1::from_slice(py, &s.dissipated))?;
    for (name, col) in s.clustering.iter().chain(&s.species) {
        d.set_item(name, PyArray1::from_slice(py, col))?;
    }
    Ok(d)
}

/// The collision counters as a dict, as `Simulation.totals` gives them.
pub fn totals_dict<'py>(py: Python<'py>, t: &Totals) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("collisions", t.collisions)?;
    d.set_item("initiations", t.initiations)?;
    d.set_item("lonely", t.lonely)?;
    d.set_item("still", t.still)?;
    d.set_item("tc_elastic", t.tc_elastic)?;
    d.set_item("dissipated", t.dissipated)?;
    Ok(d)
}

#[pymethods]
impl PyRunFile {
    /// The file's path.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }
    /// The scene's name as the run recorded it (a bundled name, a path or "<dict>").
    #[getter]
    fn source(&self) -> &str {
        &self.source
    }
    /// The run's scene, every default written out, as a dict in the TOML schema.
    #[getter]
    fn scene<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let table = scene::parse_toml(&self.scene_toml).map_err(|e| file_err(&self.path, e.into()))?;
        convert::table_to_py(py, &table)
    }
    /// A mixture's species, as `Simulation.species`; empty for a scene of one kind.
    #[getter]
    fn species<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyList>> {
        let scene = sandstir::scene::Scene::from_toml(&self.scene_toml)
            .map_err(|e| file_err(&self.path, e.into()))?;
        convert::species_list(py, &scene)
    }
    /// The run's scene as TOML text.
    fn to_toml(&self) -> &str {
        &self.scene_toml
    }
    /// Time of the final state.
    #[getter]
    fn t(&self) -> f64 {
        self.fin.t
    }
    /// Steps done at the final state.
    #[getter]
    fn steps(&self) -> u64 {
        self.fin.step
    }
    /// Time step.
    #[getter]
    fn dt(&self) -> f64 {
        self.fin.dt
    }
    /// The scene's end time run.t_end.
    #[getter]
    fn t_end(&self) -> f64 {
        self.t_end
    }
    /// Whether a `sandstir run` is writing the file now (asked at each call): the file then
    /// holds the run's last checkpoint, and `sandstir.open` again sees a later one.
    #[getter]
    fn running(&self) -> bool {
        sandstir_io::swap::being_written(&self.path)
    }
    /// The file's layout version (`sandstir_format`: 2 since dimension scales and units, 1
    /// before; both read the same here).
    #[getter]
    fn format(&self) -> u32 {
        self.format
    }
    /// The root attributes of the file as a dict: provenance, the scene's text and every
    /// resolved decision of the plan (docs/output.md, "Root attributes").
    #[getter]
    fn attributes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in &self.attributes {
            match v {
                AttrValue::Text(s) => d.set_item(k, s)?,
                AttrValue::Float(x) => d.set_item(k, x)?,
                AttrValue::Int(x) => d.set_item(k, x)?,
            }
        }
        Ok(d)
    }
    /// The whole run as an `xarray.Dataset` (needs xarray): the series on `t`, the snapshots
    /// on `t_snapshot`, `particle` and `component`, the clustering measures stored with them,
    /// P(m) on `m`, with units and long names, and the root attributes as its attributes.
    /// It reads every snapshot into memory; for a lazy view of a large file open its groups
    /// with `xarray.open_dataset(path, group="snapshots", engine="h5netcdf")`.
    fn to_xarray<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py().import("sandstir._xarray")?.call_method1("to_xarray", (slf,))
    }
    /// Whether the run reached t_end.
    #[getter]
    fn complete(&self) -> bool {
        self.complete
    }
    /// Number of particles N.
    #[getter]
    fn n(&self) -> usize {
        self.fin.particles.len()
    }
    /// Collision counters at the final state.
    #[getter]
    fn totals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        totals_dict(py, &self.fin.totals)
    }
    /// Final x coordinates in slot order (a copy).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.fin.particles.x)
    }
    /// Final y coordinates in slot order (a copy).
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.fin.particles.y)
    }
    /// Final x velocities in slot order (a copy), or None for tracers.
    #[getter]
    fn vx<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        let v = &self.fin.particles.vx;
        (!v.is_empty()).then(|| PyArray1::from_slice(py, v))
    }
    /// Final y velocities in slot order (a copy), or None for tracers.
    #[getter]
    fn vy<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        let v = &self.fin.particles.vy;
        (!v.is_empty()).then(|| PyArray1::from_slice(py, v))
    }
    /// Particle in each slot of the final state (a copy).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, &self.fin.particles.id)
    }
    /// Final (N, 2) positions in slot order (a copy).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        pairs(py, &self.fin.particles.x, &self.fin.particles.y)
    }
    /// Final (N, 2) velocities in slot order (a copy), or None for tracers.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let p = &self.fin.particles;
        if p.vx.is_empty() { Ok(None) } else { pairs(py, &p.vx, &p.vy).map(Some) }
    }
    /// The recorded time series, as a dict of 1-D arrays (copies).
    #[getter]
    fn series<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        series_dict(py, &self.series)
    }
    /// Times of the snapshots, in file order.
    #[getter]
    fn snapshot_times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let t: Vec<f64> = self.snaps.iter().map(|s| s.t).collect();
        PyArray1::from_vec(py, t)
    }
    /// Snapshot number `index` (negative counts from the end), read from the file.
    fn snapshot(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = convert::index)] index: isize,
    ) -> PyResult<Snapshot> {
        let k = self.snaps.len();
        let i = if index < 0 { k as isize + index } else { index };
        if i < 0 || i as usize >= k {
            return Err(PyIndexError::new_err(format!(
                "snapshot index {index} is out of range: `{}` holds {k} snapshots",
                self.path.display()
            )));
        }
        let meta = &self.snaps[i as usize];
        let path = &self.path;
        // Flat (N, 2) positions, N, and velocities if stored.
        type Arrays = (Vec<f64>, usize, Option<Vec<f64>>, Vec<sandstir_io::clustering::Stored>);
        let read = || -> Result<Arrays, FileError> {
            let rf = RunFile::open(path)?;
            let (pos, n) = rf.pairs(&format!("snapshots/{}/positions", meta.name))?;
            let vel = if meta.velocities {
                Some(rf.pairs(&format!("snapshots/{}/velocities", meta.name))?.0)
            } else {
                None
            };
            Ok((pos, n, vel, rf.clustering(&meta.name)?))
        };
        let (pos, n, vel, stored) = py.detach(read).map_err(|f| file_err(path, f))?;
        let clustering = PyDict::new(py);
        for m in stored {
            let d = PyDict::new(py);
            for (k, v) in m.columns {
                d.set_item(k, PyArray1::from_vec(py, v))?;
            }
            for (k, v) in m.scalars {
                d.set_item(k, v)?;
            }
            d.set_item("note", m.note)?;
            clustering.set_item(m.name, d)?;
        }
        let arr = |v: Vec<f64>| -> PyResult<Py<PyArray2<f64>>> {
            let a = Array2::from_shape_vec((n, 2), v).map_err(|_| {
                RunFileError::new_err(format!("`{}`: snapshot {} is damaged", path.display(), meta.name))
            })?;
            Ok(PyArray2::from_owned_array(py, a).unbind())
        };
        let (x, y): (Vec<f64>, Vec<f64>) = pos.chunks_exact(2).map(|c| (c[0], c[1])).unzip();
        let dispersion = self.grid.dispersion(&x, &y, self.fin.particles.length).map_or(f64::NAN, |d| d.d);
        Ok(Snapshot {
            dispersion,
            index: i as usize,
            t: meta.t,
            step: meta.step,
            positions: arr(pos)?,
            velocities: vel.map(arr).transpose()?,
            clustering: clustering.unbind(),
        })
    }
    /// Box counts of the final positions, as `Simulation.box_counts`.
    #[pyo3(signature = (per_box = None))]
    fn box_counts<'py>(&self, py: Python<'py>, per_box: Option<f64>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        let grid = self.grid(per_box)?;
        let p = &self.fin.particles;
        let counts = grid.counts(&p.x, &p.y, p.length).map_err(to_py)?;
        let arr = Array2::from_shape_vec((grid.ky(), grid.kx()), counts)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(PyArray2::from_owned_array(py, arr))
    }
    /// Index of dispersion of the final positions, as `Simulation.dispersion`.
    #[pyo3(signature = (per_box = None))]
    fn dispersion(&self, per_box: Option<f64>) -> PyResult<Dispersion> {
        let grid = self.grid(per_box)?;
        let p = &self.fin.particles;
        Ok(grid.dispersion(&p.x, &p.y, p.length).map_err(to_py)?.into())
    }
    /// Box occupation histogram P(m) of the final positions, as `Simulation.pm`.
    #[pyo3(signature = (per_box = None))]
    fn pm(&self, py: Python<'_>, per_box: Option<f64>) -> PyResult<Histogram> {
        let grid = self.grid(per_box)?;
        let p = &self.fin.particles;
        let h = grid.histogram(&p.x, &p.y, p.length).map_err(to_py)?;
        Histogram::new(py, h)
    }
    /// Box counting at every scale of the final positions (docs/model.md 7.2): D(l), its exact null and the
    /// deviation from Poisson for box sides l = L/2 down to the mean spacing, as a dict of
    /// arrays (`side`, `d`, `d_null_sd`, `excess`, ...; `pm`, P(m) per scale, if `histograms`).
    #[pyo3(signature = (per_octave = 4, histograms = false))]
    fn box_scales<'py>(
        &self,
        py: Python<'py>,
        per_octave: usize,
        histograms: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.fin.particles;
        crate::clustering::scales_dict(py, &p.x, &p.y, p.length, per_octave, histograms)
    }

    /// Pair correlation g(r) in the periodic box of the final positions (docs/model.md 7.2): `r`, `g`, its jackknife
    /// `error`, its `null_sd` and the pair counts. Default: 100 linear bins out to 10 mean
    /// spacings (at most L/2); `r_min` switches to log bins from it.
    #[pyo3(signature = (r_max = None, bins = None, r_min = None))]
    fn pair_correlation<'py>(
        &self,
        py: Python<'py>,
        r_max: Option<f64>,
        bins: Option<usize>,
        r_min: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.fin.particles;
        crate::clustering::pairs_dict(py, &p.x, &p.y, p.length, r_max, bins, r_min)
    }

    /// Correlation dimension D2 from the small-r power law g ~ r^(D2 - 2) of the final positions (docs/model.md 7.2):
    /// `d2`, `d2_error`, the fit range and chi-square, or `d2 = None` with the `refusal`.
    /// `r_range = (r_lo, r_hi)` fixes the fit range; by default it ends at the mean spacing.
    #[pyo3(signature = (r_range = None))]
    fn correlation_dimension<'py>(
        &self,
        py: Python<'py>,
        r_range: Option<(f64, f64)>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.fin.particles;
        crate::clustering::d2_dict(py, &p.x, &p.y, p.length, r_range)
    }

    /// Periodic Voronoi cell areas of the final positions (docs/model.md 7.2): `areas` (sum L^2), the normalised `sd`
    /// with its `sd_error` beside `sd_random` = 0.529 of uniform random points, and the PDF of
    /// the normalised areas on `pdf_bins` bins over [0, `pdf_max`) beside the random-point law.
    #[pyo3(signature = (pdf_bins = 50, pdf_max = 4.0))]
    fn voronoi_areas<'py>(
        &self,
        py: Python<'py>,
        pdf_bins: usize,
        pdf_max: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.fin.particles;
        crate::clustering::voronoi_dict(py, &p.x, &p.y, p.length, pdf_bins, pdf_max)
    }
    fn __repr__(&self) -> String {
        format!(
            "RunFile({:?}, source={:?}, N={}, t={}/{}, snapshots={}, complete={})",
            self.path.display().to_string(),
            self.source,
            self.fin.particles.len(),
            self.fin.t,
            self.t_end,
            self.snaps.len(),
            if self.complete { "True" } else { "False" }
        )
    }
}
