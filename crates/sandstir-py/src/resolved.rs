//! `sandstir.resolve`: a scene with its plan, without building any particle (the Python
//! counterpart of `sandstir check`). The sweeps hash scenes through it; `Simulation.plan` and
//! `Simulation.timescales` share its dicts.

use crate::convert;
use crate::errors::IntoPyResult;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sandstir::scene::describe;
use sandstir::scene::{Plan, Scene};

fn opt_f64(py: Python<'_>, v: Option<f64>) -> PyResult<Bound<'_, PyAny>> {
    Ok(v.into_pyobject(py)?.into_any())
}

/// The derived run parameters as a dict: dt and why, steps, cadences, collision constants.
pub fn plan_dict<'py>(py: Python<'py>, p: &Plan) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("dt", p.dt)?;
    d.set_item("dt_reason", &p.dt_reason)?;
    d.set_item("scheme", p.scheme.name())?;
    d.set_item("scheme_reason", &p.scheme_reason)?;
    d.set_item("steps", p.steps)?;
    d.set_item("record_every", p.record_every as f64 * p.dt)?;
    d.set_item("snapshot_every", p.snapshot_every as f64 * p.dt)?;
    d.set_item("steps_per_period", p.steps_per_period)?;
    d.set_item("record_phases", p.record_phases())?;
    d.set_item("radius", opt_f64(py, p.radius())?)?;
    d.set_item("cells", p.cells())?;
    d.set_item("repeat_index", p.repeat_index())?;
    d.set_item("diameter", opt_f64(py, p.diameter())?)?;
    d.set_item("maxwell_k", opt_f64(py, p.maxwell_k())?)?;
    d.set_item("reference_temperature", opt_f64(py, p.reference_temperature())?)?;
    d.set_item("collision_probability", opt_f64(py, p.collision_probability)?)?;
    d.set_item("warnings", p.warnings.clone())?;
    Ok(d)
}

/// The physical time scales as a dict.
pub fn timescales_dict<'py>(py: Python<'py>, p: &Plan) -> PyResult<Bound<'py, PyDict>> {
    let s = &p.timescales;
    let d = PyDict::new(py);
    d.set_item("tau", s.tau)?;
    d.set_item("tau_c", opt_f64(py, s.tau_c)?)?;
    d.set_item("period", opt_f64(py, s.period)?)?;
    d.set_item("lyapunov", opt_f64(py, s.lyapunov)?)?;
    d.set_item("tau_f", opt_f64(py, s.tau_f())?)?;
    d.set_item("stokes", opt_f64(py, s.stokes())?)?;
    d.set_item("tau_over_tau_c", opt_f64(py, s.tau_over_tau_c())?)?;
    d.set_item("max_speed", s.max_speed)?;
    d.set_item("max_gradient", s.max_gradient)?;
    d.set_item("initial_temperature", s.initial_temperature)?;
    Ok(d)
}

/// A validated scene and the plan a Simulation of it would run with, derived without building
/// the initial state (returned by sandstir.resolve).
#[pyclass(module = "sandstir._core", name = "ResolvedScene", frozen)]
#[derive(Debug)]
pub struct ResolvedScene {
    scene: Scene,
    plan: Plan,
    label: String,
}

#[pymethods]
impl ResolvedScene {
    /// Where the scene came from: a bundled name, a path, or "<dict>".
    #[getter]
    fn source(&self) -> &str {
        &self.label
    }

    /// The resolved scene, every default written out, as a dict in the TOML schema.
    #[getter]
    fn scene<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::table_to_py(py, &convert::scene_table(&self.scene)?)
    }

    /// The resolved scene as TOML text: the same text as Simulation.to_toml().
    fn to_toml(&self) -> String {
        self.scene.to_toml()
    }

    /// The derived run parameters, as Simulation.plan.
    #[getter]
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        plan_dict(py, &self.plan)
    }

    /// The physical time scales, as Simulation.timescales.
    #[getter]
    fn timescales<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        timescales_dict(py, &self.plan)
    }

    /// Accuracy warnings of the plan (not issued as warnings here).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.plan.warnings.clone()
    }

    /// Upper estimate of the bytes the engine's state and buffers take (sim::memory).
    #[getter]
    fn memory(&self) -> u64 {
        sandstir::sim::memory::bytes_needed(&self.scene)
    }

    fn __repr__(&self) -> String {
        format!("ResolvedScene({:?}, {})", self.label, describe::brief(&self.scene, &self.plan))
    }
}

/// Resolves a scene as Simulation(scene, overrides, **kwargs) would, and derives its plan,
/// without building the particles: cheap at any N, and a scene whose state would not fit in
/// memory still resolves (see ResolvedScene.memory). Bad keys, types or values raise
/// SceneError or ParameterError, as Simulation() does.
#[pyfunction]
#[pyo3(signature = (scene, overrides = None, **kwargs))]
pub fn resolve(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<ResolvedScene> {
    let r = convert::resolve(scene, overrides, kwargs)?;
    let plan = py.detach(|| sandstir::sim::plan_of(&r.scene)).py_err()?;
    Ok(ResolvedScene { scene: r.scene, plan, label: r.label })
}
