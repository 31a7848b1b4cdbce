//! `GriddedFlow`: a gridded velocity field handed to sandstir as NumPy arrays (docs/gridded.md).
//!
//! The arrays are checked once (shapes, NaN, uniform coordinates, frame order: `FieldError`
//! naming what and where) and kept as the core's `FieldData`, registered by checksum so that a
//! scene whose `[flow]` is `{kind = "gridded", checksum = ...}` finds it. Passing the object
//! as `flow=` to `Simulation` or `resolve` writes that table (with the object's `period`, if
//! any), so `Simulation("paper/fig1c", flow=field)` stirs the scene's grains with it.

use crate::errors::IntoPyResult;
use numpy::{PyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use sandstir::flow::gridded::{Components, FieldData, register};
use std::path::PathBuf;
use std::sync::Arc;

/// A velocity field on a regular grid of the periodic box, steady or in frames.
///
/// ``GriddedFlow(*, x, y, psi=None, u=None, v=None, times=None, period=None)``: give a
/// streamfunction ``psi`` (recommended for incompressible 2D flows: the interpolated flow is
/// then exactly divergence-free) or both velocity components ``u`` and ``v``, each of shape
/// (frames, ny, nx) or (ny, nx) for a steady field, on the uniform coordinates ``x`` (nx) and
/// ``y`` (ny), which list each node once (a periodic grid without its repeated end point), and
/// for several frames their strictly increasing ``times``. ``period`` makes the frame sequence
/// repeat (the scene key ``flow.period``). Bad arrays raise :class:`sandstir.FieldError`.
#[pyclass(name = "GriddedFlow", module = "sandstir._core", frozen)]
#[derive(Debug)]
pub struct PyGriddedFlow {
    pub(crate) data: Arc<FieldData>,
    checksum: String,
    period: Option<f64>,
}

fn array(name: &str, a: &Bound<'_, PyAny>) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let np = a.py().import("numpy")?;
    let f = np
        .call_method1("ascontiguousarray", (a, "float64"))
        .map_err(|e| PyTypeError::new_err(format!("{name}: cannot be read as an array of numbers: {e}")))?;
    let ro: PyReadonlyArrayDyn<'_, f64> = f.extract()?;
    let shape = ro.shape().to_vec();
    let values = ro.as_slice().map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?.to_vec();
    Ok((shape, values))
}

#[pymethods]
impl PyGriddedFlow {
    #[new]
    #[pyo3(signature = (*, x, y, psi = None, u = None, v = None, times = None, period = None))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of the Python constructor
    fn new(
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        psi: Option<&Bound<'_, PyAny>>,
        u: Option<&Bound<'_, PyAny>>,
        v: Option<&Bound<'_, PyAny>>,
        times: Option<&Bound<'_, PyAny>>,
        period: Option<f64>,
    ) -> PyResult<Self> {
        let (xs, x) = array("x", x)?;
        let (ys, y) = array("y", y)?;
        if xs.len() != 1 || ys.len() != 1 {
            return Err(PyValueError::new_err(format!(
                "x and y must be 1-D, not of shapes {xs:?} and {ys:?}"
            )));
        }
        let (shape, values) = match (psi, u, v) {
            (Some(p), None, None) => {
                let (s, p) = array("psi", p)?;
                (s, Components::Psi(p))
            }
            (None, Some(u), Some(v)) => {
                let (su, u) = array("u", u)?;
                let (sv, v) = array("v", v)?;
                if su != sv {
                    return Err(PyValueError::new_err(format!(
                        "u has shape {su:?} but v has {sv:?}; they must match"
                    )));
                }
                (su, Components::Velocity { u, v })
            }
            _ => {
                return Err(PyTypeError::new_err(
                    "give either psi (a streamfunction) or both u and v (velocity components)",
                ));
            }
        };
        let (frames, ny, nx) = match shape.as_slice() {
            [f, ny, nx] => (*f, *ny, *nx),
            [ny, nx] => (1, *ny, *nx),
            s => {
                return Err(PyValueError::new_err(format!(
                    "the field has shape {s:?}; it must be (frames, ny, nx) or (ny, nx)"
                )));
            }
        };
        if (nx, ny) != (x.len(), y.len()) {
            return Err(PyValueError::new_err(format!(
                "the field is {ny} x {nx} (ny, nx) but x has {} and y {} values",
                x.len(),
                y.len()
            )));
        }
        let times = match times {
            Some(t) => array("times", t)?.1,
            None if frames == 1 => vec![0.0],
            None => return Err(PyValueError::new_err(format!("{frames} frames need their times"))),
        };
        if times.len() != frames {
            return Err(PyValueError::new_err(format!("{frames} frames but {} times", times.len())));
        }
        let data = Arc::new(FieldData::from_axes("arrays", &x, &y, times, values).py_err()?);
        data.check_period("period", period).py_err()?;
        let checksum = register(&data);
        Ok(PyGriddedFlow { data, checksum, period })
    }

    /// A field file (HDF5 or NetCDF-4 in the layout of docs/gridded.md) read into memory.
    #[staticmethod]
    #[pyo3(signature = (path, *, period = None))]
    fn read(py: Python<'_>, path: PathBuf, period: Option<f64>) -> PyResult<Self> {
        let data = py.detach(|| sandstir_io::field::read(&path)).py_err()?;
        data.check_period("period", period).py_err()?;
        let data = Arc::new(data);
        let checksum = register(&data);
        Ok(PyGriddedFlow { data, checksum, period })
    }

    /// The field of an ``xarray.Dataset`` laid out like a field file: ``psi`` or ``u`` and
    /// ``v`` with dimensions ``x``, ``y`` (and ``time``) in any order, numeric coordinates.
    #[staticmethod]
    #[pyo3(signature = (ds, *, period = None))]
    fn from_xarray<'py>(ds: &Bound<'py, PyAny>, period: Option<f64>) -> PyResult<Bound<'py, PyAny>> {
        let py = ds.py();
        let kw = py.import("sandstir._gridded")?.call_method1("gridded_arrays", (ds,))?;
        let kw = kw.cast_into::<pyo3::types::PyDict>()?;
        kw.set_item("period", period)?;
        py.get_type::<PyGriddedFlow>().call((), Some(&kw))
    }

    /// Writes the field as a file that scenes can name in ``flow.file`` (atomically: a
    /// temporary file renamed into place). ``units`` = (length, time) names the coordinates'
    /// units attributes.
    #[pyo3(signature = (path, *, units = None))]
    fn save(&self, py: Python<'_>, path: PathBuf, units: Option<(String, String)>) -> PyResult<()> {
        let (length, time) = units.unwrap_or_default();
        py.detach(|| sandstir_io::field::write(&path, &self.data, (&length, &time)))
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
    }

    /// The 16 hex digits that identify the field's values (``flow.checksum``).
    #[getter]
    fn checksum(&self) -> &str {
        &self.checksum
    }
    /// (frames, ny, nx).
    #[getter]
    fn shape(&self) -> (usize, usize, usize) {
        (self.data.frames(), self.data.ny, self.data.nx)
    }
    /// "psi" or "velocity".
    #[getter]
    fn input(&self) -> &'static str {
        self.data.values.name()
    }
    /// The frame times.
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.data.times)
    }
    /// The period of the frames, or None.
    #[getter]
    fn period(&self) -> Option<f64> {
        self.period
    }
    /// The scene's ``[flow]`` table for this field.
    #[getter]
    fn scene<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        crate::convert::table_to_py(py, &self.table())
    }
    fn __repr__(&self) -> String {
        let (f, ny, nx) = self.shape();
        format!(
            "GriddedFlow({} on {nx} x {ny} nodes, {f} frame{}{}, checksum {})",
            self.input(),
            if f == 1 { "" } else { "s" },
            self.period.map(|p| format!(", period {p}")).unwrap_or_default(),
            self.checksum
        )
    }
}

impl PyGriddedFlow {
    /// `{kind = "gridded", checksum = ..., period = ...}`.
    pub(crate) fn table(&self) -> toml::Table {
        let mut t = toml::Table::new();
        t.insert("kind".into(), toml::Value::String("gridded".into()));
        t.insert("checksum".into(), toml::Value::String(self.checksum.clone()));
        if let Some(p) = self.period {
            t.insert("period".into(), toml::Value::Float(p));
        }
        t
    }
}
