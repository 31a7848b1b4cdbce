//! `sandstir.Simulation`: construction, state, stepping and analysis of one run.
//!
//! Every method is written in three phases: extract and check the Python arguments, run the
//! core with the GIL released, convert the results.

use crate::convert;
use crate::errors::{IntoPyResult, ParameterError, SandstirWarning, StateError};
use crate::file;
use crate::run::{self, Until};
use crate::views::{self, Views};
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sandstir::analysis::boxcount::BoxGrid;
use sandstir::sim::Series;
use sandstir::sim::{DiagnosticKind, Simulation};
use std::ffi::CString;
use std::path::PathBuf;

/// A running simulation of one scene: Simulation(scene, overrides=None, **kwargs).
///
/// `scene` is the name of a bundled scene (sandstir.scenes()), a path to a TOML scene file,
/// or a dict with the same schema. `overrides` maps dotted keys to values
/// ({"collisions.restitution": 0.8}); keyword arguments do the same with `__` for the dot
/// (collisions__restitution=0.8). Bad keys, types or values raise SceneError or
/// ParameterError (both ValueError); accuracy warnings of the plan are SandstirWarning.
///
/// State arrays are in slot order: scenes with collisions reorder the particles by cell every
/// few steps, and ids[k] is the particle in slot k. x, y, vx, vy, ids and the (N, 2)
/// positions and velocities are read-only views of the engine's memory (no copy). Arrays read before step/run/set_state keep their values (the engine then goes
/// on with a copy of itself): read them again for the new state. A simulation must not be
/// used from two threads at once (the second call raises RuntimeError).
#[pyclass(module = "sandstir._core", name = "Simulation")]
#[derive(Debug)]
pub struct PySimulation {
    pub(crate) engine: Box<Simulation>,
    pub(crate) label: String,
    pub(crate) views: Views,
    /// The series recorded before the state was loaded from a file (empty otherwise); the
    /// engine records from there on.
    prefix: Series,
}

impl PySimulation {
    /// The series since t = 0: the loaded file's, then the engine's.
    fn full_series(&self) -> Series {
        let mut s = self.prefix.clone();
        s.extend_from(self.engine.series());
        s
    }

    /// Issues the plan's accuracy warnings as SandstirWarning.
    fn warn_plan(py: Python<'_>, engine: &Simulation, label: &str) -> PyResult<()> {
        let category = py.get_type::<SandstirWarning>();
        for w in &engine.plan().warnings {
            let msg = CString::new(format!("{label}: {w}")).unwrap_or_default();
            PyErr::warn(py, category.as_any(), &msg, 2)?;
        }
        Ok(())
    }

    /// Must be called before anything changes the engine's state (see `views`).
    pub(crate) fn before_mutation(&mut self, py: Python<'_>) {
        self.views.before_mutation(py, &mut self.engine);
    }

    /// Steps needed to reach time `t` on the step grid (the plan's rule for t_end).
    fn steps_to(&self, t: f64) -> PyResult<u64> {
        if !(t.is_finite() && t >= 0.0) {
            return Err(ParameterError::new_err(format!(
                "t_end = {t} is invalid: must be a finite number >= 0"
            )));
        }
        let dt = self.engine.plan().dt;
        let steps = sandstir::scene::steps_to(t, dt);
        if steps >= u64::MAX as f64 {
            return Err(ParameterError::new_err(format!(
                "t_end = {t} is invalid: needs more than 2^64 steps of dt = {dt}"
            )));
        }
        Ok(steps.max(0.0) as u64)
    }

    fn grid(&self, per_box: Option<f64>) -> PyResult<BoxGrid> {
        match per_box {
            None => Ok(*self.engine.box_grid()),
            Some(pb) => BoxGrid::for_particles(self.engine.particles().len(), pb).py_err(),
        }
    }
}

/// Largest magnitude of a state entry that `set_state` accepts: squares and sums of squares
/// of N <= 2^32 such values stay far below f64::MAX (1.8e308).
const MAX_STATE_VALUE: f64 = 1e100;

/// (N, 2) float64 array from a Python argument, checked: an ndarray, float64, shape (n, 2),
/// finite entries.
fn state_array(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let untyped = obj.cast::<PyUntypedArray>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name} must be a numpy.ndarray of float64 with shape ({n}, 2), not {}",
            obj.get_type().name().map(|s| s.to_string()).unwrap_or_default()
        ))
    })?;
    let dtype = untyped.dtype();
    if !dtype.is_equiv_to(&numpy::dtype::<f64>(obj.py())) {
        return Err(PyTypeError::new_err(format!(
            "{name} must have dtype float64, not {} (convert explicitly with .astype(np.float64))",
            dtype.str().map(|s| s.to_string()).unwrap_or_default()
        )));
    }
    if untyped.shape() != [n, 2] {
        return Err(StateError::new_err(format!(
            "{name} must have shape ({n}, 2), not {:?}",
            untyped.shape()
        )));
    }
    let arr = obj.cast::<PyArray2<f64>>().map_err(|e| PyTypeError::new_err(e.to_string()))?;
    let ro = arr.try_readonly().map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let a = ro.as_array();
    let (c0, c1): (Vec<f64>, Vec<f64>) = a.rows().into_iter().map(|r| (r[0], r[1])).unzip();
    for (j, v) in [&c0, &c1].into_iter().enumerate() {
        if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(StateError::new_err(format!("{name}[{i}, {j}] = {x} is not finite")));
        }
        // E = <|v|^2> and the flight's v dt must stay finite: squares above ~1e308 overflow.
        if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| x.abs() > MAX_STATE_VALUE) {
            return Err(StateError::new_err(format!(
                "{name}[{i}, {j}] = {x:e} is too large: entries must lie within +-{MAX_STATE_VALUE:e}"
            )));
        }
    }
    Ok((c0, c1))
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (scene, overrides = None, **kwargs))]
    fn new(
        py: Python<'_>,
        scene: &Bound<'_, PyAny>,
        overrides: Option<&Bound<'_, PyAny>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let resolved = convert::resolve(scene, overrides, kwargs)?;
        convert::check_memory(&resolved.scene)?;
        let engine = py.detach(|| Simulation::new(resolved.scene)).py_err()?;
        Self::warn_plan(py, &engine, &resolved.label)?;
        Ok(PySimulation {
            engine: Box::new(engine),
            label: resolved.label,
            views: Views::default(),
            prefix: Series::default(),
        })
    }

    /// Continues the run stored in an HDF5 run file (written by `sandstir run` or `save`) from
    /// its final state, bit for bit as if it had never stopped: same time step, counters and
    /// record grid, and the file's series up to that state.
    ///
    /// `overrides` and keyword arguments change the scene as for Simulation() (typically
    /// run.t_end). A missing file raises RunFileNotFoundError (a FileNotFoundError); a file
    /// that is not a readable sandstir run file raises RunFileError; bad overrides raise
    /// SceneError or ParameterError.
    #[staticmethod]
    #[pyo3(signature = (path, overrides = None, **kwargs))]
    fn load(
        py: Python<'_>,
        path: PathBuf,
        overrides: Option<&Bound<'_, PyAny>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let list = convert::override_list(overrides, kwargs)?;
        let loaded = file::load(py, &path, list)?;
        Self::warn_plan(py, &loaded.run.sim, &loaded.label)?;
        Ok(PySimulation {
            engine: Box::new(loaded.run.sim),
            label: loaded.label,
            views: Views::default(),
            prefix: loaded.run.prefix,
        })
    }

    /// Writes the simulation to an HDF5 run file, through the same writer as `sandstir run`:
    /// scene, plan, series, a snapshot of the current state, final state and P(m).
    ///
    /// `Simulation.load(path)` and `sandstir run --resume path` continue it bit for bit. An
    /// existing file is not replaced unless `force` (RunFileExistsError, a FileExistsError);
    /// the file is written under a temporary name and renamed into place, so `path` never
    /// holds a half-written file. The GIL is released while writing.
    #[pyo3(signature = (path, *, force = false))]
    fn save(&self, py: Python<'_>, path: PathBuf, force: bool) -> PyResult<()> {
        let prefix = self.prefix.clone();
        file::save(py, &self.engine, &prefix, &self.label, &path, force)
    }

    /// Where the scene came from: a bundled name, a path, or "<dict>".
    #[getter]
    fn source(&self) -> &str {
        &self.label
    }

    /// The resolved scene, every default written out, as a dict in the TOML schema.
    #[getter]
    fn scene<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::table_to_py(py, &convert::scene_table(self.engine.scene())?)
    }

    /// A mixture's species (docs/model.md 3.8): per species a dict of name, count, the ids
    /// ``first`` to ``stop - 1`` (particles are numbered species by species), tau, beta, mass,
    /// diameter and restitution row; empty for a scene of one kind.
    #[getter]
    fn species<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        convert::species_list(py, self.engine.scene())
    }

    /// The resolved scene as TOML text.
    fn to_toml(&self) -> String {
        self.engine.scene().to_toml()
    }

    /// Simulated time.
    #[getter]
    fn t(&self) -> f64 {
        self.engine.time()
    }
    /// Time step.
    #[getter]
    fn dt(&self) -> f64 {
        self.engine.plan().dt
    }
    /// The scene's end time, run.t_end.
    #[getter]
    fn t_end(&self) -> f64 {
        self.engine.scene().run.t_end
    }
    /// Steps done so far.
    #[getter]
    fn steps(&self) -> u64 {
        self.engine.step_index()
    }
    /// Number of particles.
    #[getter]
    fn n(&self) -> usize {
        self.engine.particles().len()
    }
    /// E = <|v|^2> (for tracers, of the fluid velocity at the particles).
    #[getter]
    fn energy(&self, py: Python<'_>) -> f64 {
        let e = &self.engine;
        py.detach(|| e.energy())
    }
    /// Granular temperature <|v - <v>|^2>/2 (0 for tracers).
    #[getter]
    fn temperature(&self) -> f64 {
        self.engine.particles().temperature()
    }
    /// Total momentum sum m v (unit mass for a scene of one kind, the species' masses in a
    /// mixture), or None for tracers.
    #[getter]
    fn momentum(&self) -> Option<(f64, f64)> {
        self.engine.momentum().map(|[a, b]| (a, b))
    }
    /// Collisions performed so far.
    #[getter]
    fn collisions(&self) -> u64 {
        self.engine.totals().collisions
    }
    /// Every collision counter (collisions, initiations, lonely, still, tc_elastic, dissipated).
    #[getter]
    fn totals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        file::totals_dict(py, self.engine.totals())
    }

    /// x coordinates in slot order: a read-only view of the engine's memory.
    #[getter]
    fn x<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let keeper = slf.try_borrow_mut()?.views.keeper(slf.as_any())?;
        let me = slf.try_borrow()?;
        // SAFETY: the column lives in the engine that `keeper` guards (module `views`).
        unsafe { views::view(&me.engine.particles().x, keeper) }
    }
    /// y coordinates in slot order: a read-only view of the engine's memory.
    #[getter]
    fn y<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let keeper = slf.try_borrow_mut()?.views.keeper(slf.as_any())?;
        let me = slf.try_borrow()?;
        // SAFETY: as in `x`.
        unsafe { views::view(&me.engine.particles().y, keeper) }
    }
    /// x velocities in slot order (read-only view), or None for tracers.
    #[getter]
    fn vx<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        if slf.try_borrow()?.engine.particles().vx.is_empty() {
            return Ok(None);
        }
        let keeper = slf.try_borrow_mut()?.views.keeper(slf.as_any())?;
        let me = slf.try_borrow()?;
        // SAFETY: as in `x`.
        unsafe { views::view(&me.engine.particles().vx, keeper).map(Some) }
    }
    /// y velocities in slot order (read-only view), or None for tracers.
    #[getter]
    fn vy<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        if slf.try_borrow()?.engine.particles().vy.is_empty() {
            return Ok(None);
        }
        let keeper = slf.try_borrow_mut()?.views.keeper(slf.as_any())?;
        let me = slf.try_borrow()?;
        // SAFETY: as in `x`.
        unsafe { views::view(&me.engine.particles().vy, keeper).map(Some) }
    }
    /// Identity of the particle in each slot (uint32, read-only view).
    #[getter]
    fn ids<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        let keeper = slf.try_borrow_mut()?.views.keeper(slf.as_any())?;
        let me = slf.try_borrow()?;
        // SAFETY: as in `x`.
        unsafe { views::view(&me.engine.particles().id, keeper) }
    }
    /// (N, 2) positions in slot order: a read-only view of the engine's x and y columns.
    #[getter]
    fn positions<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let keeper = slf.try_borrow_mut()?.views.keeper(slf.as_any())?;
        let me = slf.try_borrow()?;
        let p = me.engine.particles();
        // SAFETY: both columns live in the engine that `keeper` guards (module `views`).
        unsafe { views::pair_view(&p.x, &p.y, keeper) }
    }
    /// (N, 2) velocities in slot order (a read-only view of vx and vy), or None for tracers.
    #[getter]
    fn velocities<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        if slf.try_borrow()?.engine.particles().vx.is_empty() {
            return Ok(None);
        }
        let keeper = slf.try_borrow_mut()?.views.keeper(slf.as_any())?;
        let me = slf.try_borrow()?;
        let p = me.engine.particles();
        // SAFETY: as in `positions`.
        unsafe { views::pair_view(&p.vx, &p.vy, keeper).map(Some) }
    }

    /// Replaces the state at the current time.
    ///
    /// `positions` is a float64 (N, 2) array inside [0, L)^2, `velocities` likewise (None for
    /// tracers). Particle ids restart at 0..N-1 in the given order; the time, counters and
    /// series are kept. A wrong type or dtype raises TypeError; a wrong shape, a NaN or
    /// infinity, or a position outside the box raise StateError, leaving the state as it was.
    #[pyo3(signature = (positions, velocities = None))]
    fn set_state(
        &mut self,
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        velocities: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let n = self.engine.particles().len();
        let tracer = self.engine.particles().vx.is_empty();
        let (x, y) = state_array(positions, "positions", n)?;
        let (vx, vy) = match (velocities, tracer) {
            (Some(v), false) if !v.is_none() => state_array(v, "velocities", n)?,
            (None, true) => (Vec::new(), Vec::new()),
            (Some(v), true) if v.is_none() => (Vec::new(), Vec::new()),
            (_, true) => {
                return Err(StateError::new_err(
                    "tracers (drag.tau = 0) move with the fluid and carry no velocities; pass velocities=None",
                ));
            }
            (_, false) => {
                return Err(StateError::new_err(format!(
                    "particles with inertia need velocities of shape ({n}, 2)"
                )));
            }
        };
        self.before_mutation(py);
        let e = &mut self.engine;
        py.detach(|| e.set_state(x, y, vx, vy)).py_err()
    }

    /// Advances `n` steps (the GIL is released; Ctrl-C stops at a step boundary).
    #[pyo3(signature = (n = 1))]
    fn step(slf: &Bound<'_, Self>, #[pyo3(from_py_with = convert::count_n)] n: u64) -> PyResult<()> {
        let target = slf.try_borrow()?.engine.step_index().saturating_add(n);
        run::advance(slf, Until { target, final_record: false }, None, None, false)
    }

    /// Runs until time `t_end` (default: the scene's run.t_end), with the GIL released.
    ///
    /// The time series is recorded on the scene's grid and at the end. `progress` shows a tqdm
    /// bar if tqdm is installed (a line on stderr otherwise). `callback(sim)` is called every
    /// `every` time units (default: at each record); returning False stops the run. Ctrl-C
    /// raises KeyboardInterrupt at the next step boundary, leaving a state that can be
    /// inspected or run further.
    #[pyo3(signature = (t_end = None, *, progress = false, callback = None, every = None))]
    fn run(
        slf: &Bound<'_, Self>,
        t_end: Option<f64>,
        progress: bool,
        callback: Option<Bound<'_, PyAny>>,
        every: Option<f64>,
    ) -> PyResult<()> {
        let (target, every_steps) = {
            let me = slf.try_borrow()?;
            let target = match t_end {
                None => me.engine.plan().steps,
                Some(t) => me.steps_to(t)?,
            };
            let every_steps = match every {
                None => None,
                Some(e) if e.is_finite() && e > 0.0 => {
                    Some(sandstir::scene::steps_per(e, me.engine.plan().dt).max(1))
                }
                Some(e) => {
                    return Err(ParameterError::new_err(format!(
                        "every = {e} is invalid: must be a finite number > 0"
                    )));
                }
            };
            (target, every_steps)
        };
        if let Some(cb) = &callback
            && !cb.is_callable()
        {
            return Err(PyTypeError::new_err("callback must be callable as callback(sim)"));
        }
        run::advance(slf, Until { target, final_record: true }, callback, every_steps, progress)
    }

    /// Box counts on the grid for `per_box` particles per box (default: analysis.per_box), as
    /// a (ky, kx) uint32 array: entry [iy, ix] counts box [ix L/kx, (ix+1) L/kx) x [iy L/ky, ...).
    #[pyo3(signature = (per_box = None))]
    fn box_counts<'py>(&self, py: Python<'py>, per_box: Option<f64>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        let grid = self.grid(per_box)?;
        let p = self.engine.particles();
        let counts = py.detach(|| grid.counts(&p.x, &p.y, p.length)).py_err()?;
        let arr = Array2::from_shape_vec((grid.ky(), grid.kx()), counts)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(PyArray2::from_owned_array(py, arr))
    }

    /// The index of dispersion of the current positions with its null reference.
    #[pyo3(signature = (per_box = None))]
    fn dispersion(&self, py: Python<'_>, per_box: Option<f64>) -> PyResult<crate::analysis::Dispersion> {
        let grid = self.grid(per_box)?;
        let p = self.engine.particles();
        let d = py.detach(|| grid.dispersion(&p.x, &p.y, p.length)).py_err()?;
        Ok(d.into())
    }

    /// The occupation histogram P(m) beside its Poisson and binomial references.
    #[pyo3(signature = (per_box = None))]
    fn pm(&self, py: Python<'_>, per_box: Option<f64>) -> PyResult<crate::analysis::Histogram> {
        let grid = self.grid(per_box)?;
        let p = self.engine.particles();
        let h = py.detach(|| grid.histogram(&p.x, &p.y, p.length)).py_err()?;
        crate::analysis::Histogram::new(py, h)
    }

    /// Box counting at every scale (docs/model.md 7.2): D(l), its exact null and the
    /// deviation from Poisson for box sides l = L/2 down to the mean spacing, as a dict of
    /// arrays (`side`, `d`, `d_null_sd`, `excess`, ...; `pm`, P(m) per scale, if `histograms`).
    #[pyo3(signature = (per_octave = 4, histograms = false))]
    fn box_scales<'py>(
        &self,
        py: Python<'py>,
        per_octave: usize,
        histograms: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.engine.particles();
        crate::clustering::scales_dict(py, &p.x, &p.y, p.length, per_octave, histograms)
    }

    /// Pair correlation g(r) in the periodic box (docs/model.md 7.2): `r`, `g`, its jackknife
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
        let p = self.engine.particles();
        crate::clustering::pairs_dict(py, &p.x, &p.y, p.length, r_max, bins, r_min)
    }

    /// Correlation dimension D2 from the small-r power law g ~ r^(D2 - 2) (docs/model.md 7.2):
    /// `d2`, `d2_error`, the fit range and chi-square, or `d2 = None` with the `refusal`.
    /// `r_range = (r_lo, r_hi)` fixes the fit range; by default it ends at the mean spacing.
    #[pyo3(signature = (r_range = None))]
    fn correlation_dimension<'py>(
        &self,
        py: Python<'py>,
        r_range: Option<(f64, f64)>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.engine.particles();
        crate::clustering::d2_dict(py, &p.x, &p.y, p.length, r_range)
    }

    /// Periodic Voronoi cell areas (docs/model.md 7.2): `areas` (sum L^2), the normalised `sd`
    /// with its `sd_error` beside `sd_random` = 0.529 of uniform random points, and the PDF of
    /// the normalised areas on `pdf_bins` bins over [0, `pdf_max`) beside the random-point law.
    #[pyo3(signature = (pdf_bins = 50, pdf_max = 4.0))]
    fn voronoi_areas<'py>(
        &self,
        py: Python<'py>,
        pdf_bins: usize,
        pdf_max: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.engine.particles();
        crate::clustering::voronoi_dict(py, &p.x, &p.y, p.length, pdf_bins, pdf_max)
    }

    /// The time series recorded so far (since t = 0, for a loaded run), as a dict of 1-D
    /// arrays (copies).
    #[getter]
    fn series<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        file::series_dict(py, &self.full_series())
    }

    /// Collapse and crowding diagnostics raised so far, as dicts (t, step, kind, detail).
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for diag in self.engine.diagnostics() {
            let d = PyDict::new(py);
            d.set_item("t", diag.t)?;
            d.set_item("step", diag.step)?;
            let kind = match diag.kind {
                DiagnosticKind::Crowding => "crowding",
                DiagnosticKind::VelocityCollapse => "velocity-collapse",
            };
            d.set_item("kind", kind)?;
            d.set_item("detail", &diag.detail)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// Accuracy warnings of the plan (also issued as SandstirWarning on construction).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.engine.plan().warnings.clone()
    }

    /// The derived run parameters: dt and why, steps, record cadence, collision constants.
    #[getter]
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::resolved::plan_dict(py, self.engine.plan())
    }

    /// The physical time scales (tau, tau_c, period, lyapunov, tau_f, stokes, ...).
    #[getter]
    fn timescales<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::resolved::timescales_dict(py, self.engine.plan())
    }

    /// An independent deep copy (same state, counters and series; continues identically).
    fn copy(&self, py: Python<'_>) -> Self {
        let e: &Simulation = &self.engine;
        let engine = py.detach(|| Box::new(e.clone()));
        PySimulation {
            engine,
            label: self.label.clone(),
            views: Views::default(),
            prefix: self.prefix.clone(),
        }
    }
    fn __copy__(&self, py: Python<'_>) -> Self {
        self.copy(py)
    }
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> Self {
        self.copy(py)
    }

    fn __repr__(&self) -> String {
        let e = &self.engine;
        format!(
            "Simulation({:?}, t={}/{}, {})",
            self.label,
            sig(e.time(), 6),
            e.scene().run.t_end,
            sandstir::scene::describe::brief(e.scene(), e.plan())
        )
    }
}

/// `x` rounded to `digits` significant digits, printed as briefly as possible.
fn sig(x: f64, digits: usize) -> String {
    let rounded: f64 = format!("{x:.*e}", digits.saturating_sub(1)).parse().unwrap_or(x);
    rounded.to_string()
}

#[cfg(test)]
mod tests {
    use super::sig;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(0.5012658227848101, 6), "0.501266");
        assert_eq!(sig(0.0, 6), "0");
        assert_eq!(sig(500.0, 4), "500");
        assert_eq!(sig(2.5252525e-3, 4), "0.002525");
        assert_eq!(sig(f64::INFINITY, 4), "inf");
    }
}
