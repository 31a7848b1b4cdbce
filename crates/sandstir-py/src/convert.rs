//! Scenes from Python: a bundled name, a path or a dict, plus overrides; and TOML values to
//! Python objects for `Simulation.scene`.

use crate::errors::ParameterError;
use crate::errors::{IntoPyResult, SceneError, SceneNotFoundError};
use pyo3::exceptions::{PyMemoryError, PyOSError, PyOverflowError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use sandstir::scene::{self, Scene};
use std::path::PathBuf;

/// A scene resolved from Python arguments, with a short label for `repr`.
pub struct Resolved {
    /// The validated scene.
    pub scene: Scene,
    /// Bundled name, path, or `<dict>`.
    pub label: String,
}

/// Reads the `scene` argument (bundled name, path or dict), applies `overrides` (a mapping of
/// dotted keys) and then `kwargs` (double underscores standing for dots), and validates.
pub fn resolve(
    scene: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<Resolved> {
    resolve_with(scene, overrides, kwargs, |_| {})
}

/// [`resolve`], with `edit` applied to the table after the overrides and before validation.
/// The scene table of [`resolve`] (overrides applied), after checking that it validates.
pub fn resolve_table(
    scene: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<toml::Table> {
    let (mut table, _) = base_table(scene)?;
    for (key, literal) in override_list(overrides, kwargs)? {
        scene::apply_override(&mut table, &key, &literal).py_err()?;
    }
    Scene::from_table(table.clone()).py_err()?;
    Ok(table)
}

pub fn resolve_with(
    scene: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
    kwargs: Option<&Bound<'_, PyDict>>,
    edit: impl FnOnce(&mut toml::Table),
) -> PyResult<Resolved> {
    let (mut table, label) = base_table(scene)?;
    for (key, literal) in override_list(overrides, kwargs)? {
        scene::apply_override(&mut table, &key, &literal).py_err()?;
    }
    edit(&mut table);
    let scene = Scene::from_table(table).py_err()?;
    Ok(Resolved { scene, label })
}

/// The `overrides` mapping (dotted keys) and then `kwargs` (double underscores standing for
/// dots) as (key, TOML literal) pairs, in that order: the form of the CLI's `--set key=value`.
/// A converted value printed as a literal reads back as the same value.
pub fn override_list(
    overrides: Option<&Bound<'_, PyAny>>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<(String, String)>> {
    let mut out = Vec::new();
    if let Some(o) = overrides
        && !o.is_none()
    {
        let o = o.cast::<PyDict>().map_err(|_| {
            PyTypeError::new_err(
                "overrides must be a dict of dotted keys, e.g. {\"collisions.restitution\": 0.8}",
            )
        })?;
        for (k, v) in o.iter() {
            let key: String =
                k.extract().map_err(|_| SceneError::new_err("override keys must be strings"))?;
            let key = key.replace("__", ".");
            out.push((key.clone(), to_toml(&v, &key)?.to_string()));
        }
    }
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            let key = key.replace("__", ".");
            out.push((key.clone(), to_toml(&v, &key)?.to_string()));
        }
    }
    Ok(out)
}

fn base_table(scene: &Bound<'_, PyAny>) -> PyResult<(toml::Table, String)> {
    if let Ok(d) = scene.cast::<PyDict>() {
        return match to_toml(d.as_any(), "scene")? {
            toml::Value::Table(t) => Ok((t, "<dict>".into())),
            _ => Err(SceneError::new_err("scene dict did not convert to a table")),
        };
    }
    let path: PathBuf = scene.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "scene must be a bundled scene name, a path or a dict, not {}",
            scene.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
        ))
    })?;
    let label = path.display().to_string();
    // The core's lookup order, as the CLI's: a file, else a bundled name.
    let path = match scene::find(&label) {
        Some(scene::SceneSource::Bundled(name, text)) => {
            return Ok((scene::parse_toml(text).py_err()?, name.to_owned()));
        }
        Some(scene::SceneSource::File(p)) => p,
        None => path,
    };
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(SceneNotFoundError::new_err(scene::not_found(&label)));
        }
        Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
            return Err(SceneError::new_err(format!("scene file `{label}` is not UTF-8 text: {e}")));
        }
        Err(e) => {
            return Err(PyOSError::new_err(format!("cannot read scene file `{label}`: {e}")));
        }
    };
    let mut table = scene::parse_toml(&text).map_err(|e| SceneError::new_err(format!("{label}: {e}")))?;
    // A field file named relative to the scene file is found beside it.
    if let Some(base) = path.parent() {
        scene::anchor_paths(&mut table, base);
    }
    Ok((table, label))
}

/// A Python value as a TOML value; `key` names it in error messages.
pub fn to_toml(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        let i: i64 = obj
            .extract()
            .map_err(|_| SceneError::new_err(format!("{key}: integer {obj} does not fit in 64 bits")))?;
        return Ok(toml::Value::Integer(i));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| SceneError::new_err(format!("{key}: table keys must be strings, not {k}")))?;
            let sub = format!("{key}.{k}");
            t.insert(k, to_toml(&v, &sub)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            items.push(to_toml(&v?, &format!("{key}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    // A GriddedFlow stands for its [flow] table (docs/gridded.md).
    if let Ok(g) = obj.cast::<crate::gridded::PyGriddedFlow>() {
        return Ok(toml::Value::Table(g.get().table()));
    }
    // NumPy scalars and arrays: integers through __index__, floats through __float__, arrays
    // through tolist().
    if obj.hasattr("dtype")? {
        if obj.hasattr("shape")? && obj.getattr("shape")?.len()? > 0 {
            return to_toml(&obj.call_method0("tolist")?, key);
        }
        return to_toml(&obj.call_method0("item")?, key);
    }
    Err(SceneError::new_err(format!(
        "{key}: a {} is not a scene value (use bool, int, float, str, list or dict)",
        obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
    )))
}

/// A TOML value as a Python object (tables become dicts, arrays lists, datetimes strings).
pub fn to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let items = a.iter().map(|x| to_py(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => table_to_py(py, t)?.into_any(),
    })
}

/// A TOML table as a dict.
pub fn table_to_py<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, to_py(py, v)?)?;
    }
    Ok(d)
}

/// The scene with every default written out, as a TOML table.
pub fn scene_table(scene: &Scene) -> PyResult<toml::Table> {
    toml::Table::try_from(scene)
        .map_err(|e| SceneError::new_err(format!("scene could not be serialised: {e}")))
}

/// Refuses scenes whose state would not fit in the memory available now, before the engine
/// allocates anything (the core's estimate, `sandstir::sim::memory`), as a `MemoryError`.
pub fn check_memory(scene: &Scene) -> PyResult<()> {
    sandstir::sim::memory::check(scene).map_err(|e| PyMemoryError::new_err(e.to_string()))
}

/// A count argument (steps, particles, periods): a Python int >= 0 that fits in 64 bits.
/// Negative or huge values raise ParameterError (a ValueError) naming the argument, instead
/// of the OverflowError of a plain unsigned conversion; other types raise TypeError.
fn count(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<u64> {
    if !obj.is_instance_of::<PyInt>() && !obj.hasattr("__index__")? {
        return Err(PyTypeError::new_err(format!(
            "{name} must be an int, not {}",
            obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
        )));
    }
    match obj.extract::<u64>() {
        Ok(v) => Ok(v),
        Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => Err(ParameterError::new_err(format!(
            "{name} = {obj} is invalid: must be a whole number in [0, 2^64)"
        ))),
        Err(e) => Err(e),
    }
}

/// `n` of `Simulation.step` (see [`count`]).
pub fn count_n(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    count(obj, "n")
}
/// `particles` of `lyapunov` (see [`count`]).
pub fn count_particles(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    count(obj, "particles").map(|v| usize::try_from(v).unwrap_or(usize::MAX))
}
/// `periods` of `lyapunov` (see [`count`]).
pub fn count_periods(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    count(obj, "periods").map(|v| usize::try_from(v).unwrap_or(usize::MAX))
}
/// `discard` of `lyapunov` (see [`count`]).
pub fn count_discard(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    count(obj, "discard").map(|v| usize::try_from(v).unwrap_or(usize::MAX))
}

/// `seeds` of `converge`: a count of at least 1 (see [`count`]).
pub fn count_seeds(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    let v = count(obj, "seeds")?;
    if v == 0 {
        return Err(ParameterError::new_err("seeds = 0 is invalid: must be at least 1"));
    }
    Ok(v)
}

/// `seed` of `lyapunov`: None or a count (see [`count`]).
pub fn count_seed(obj: &Bound<'_, PyAny>) -> PyResult<Option<u64>> {
    if obj.is_none() { Ok(None) } else { count(obj, "seed").map(Some) }
}

/// A sequence index (`RunFile.snapshot`): any Python int; one beyond 64 bits is out of range
/// like any other (IndexError later), not an OverflowError.
pub fn index(obj: &Bound<'_, PyAny>) -> PyResult<isize> {
    match obj.extract::<isize>() {
        Ok(v) => Ok(v),
        Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => {
            Ok(if obj.lt(0)? { isize::MIN } else { isize::MAX })
        }
        Err(e) => Err(e),
    }
}

/// A mixture's species as a list of dicts (name, count, first and stop id, tau, beta, mass,
/// diameter or None, restitution row or None), in table order; empty for one kind. Shared by
/// `Simulation.species` and `RunFile.species`.
pub fn species_list<'py>(
    py: Python<'py>,
    scene: &sandstir::scene::Scene,
) -> PyResult<Bound<'py, pyo3::types::PyList>> {
    let out = pyo3::types::PyList::empty(py);
    let mut first = 0;
    for (k, s) in scene.species.iter().enumerate() {
        let view = scene.species_scene(k);
        let d = PyDict::new(py);
        d.set_item("name", &s.name)?;
        d.set_item("count", s.count)?;
        d.set_item("first", first)?;
        d.set_item("stop", first + s.count)?;
        d.set_item("tau", view.drag.tau)?;
        d.set_item("beta", view.drag.added_mass())?;
        d.set_item("mass", s.mass)?;
        d.set_item("diameter", s.diameter)?;
        d.set_item("restitution", s.restitution.clone())?;
        out.append(d)?;
        first += s.count;
    }
    Ok(out)
}
