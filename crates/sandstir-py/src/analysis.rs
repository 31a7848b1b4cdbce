//! Box-counting results as Python classes, and `sandstir.lyapunov`.

use crate::convert;
use crate::errors::IntoPyResult;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sandstir::analysis::boxcount;
use sandstir::analysis::lyapunov::scene::{Request, scene_exponent};

/// The index of dispersion D of one snapshot and its null reference (docs/model.md 7).
#[pyclass(module = "sandstir._core", name = "Dispersion", frozen, get_all)]
#[derive(Clone, Debug)]
pub struct Dispersion {
    /// D: 1 on average for uniform positions, above 1 for clustering.
    d: f64,
    /// Null mean of D (exactly 1).
    mean_null: f64,
    /// Null standard deviation of D, sqrt(2 (1 - 1/N) / (M - 1)).
    sd_null: f64,
    /// Upper-tail p-value of (M - 1) D under chi2 with M - 1 degrees of freedom.
    p_value: f64,
    /// ln of the p-value (finite where p_value underflows to 0).
    ln_p_value: f64,
    /// Number of boxes M.
    boxes: usize,
    /// Mean particles per box N/M.
    mean_per_box: f64,
}

impl From<boxcount::Dispersion> for Dispersion {
    fn from(d: boxcount::Dispersion) -> Self {
        Dispersion {
            d: d.d,
            mean_null: d.mean_null,
            sd_null: d.sd_null,
            p_value: d.p_value,
            ln_p_value: d.ln_p_value,
            boxes: d.boxes,
            mean_per_box: d.mean_per_box,
        }
    }
}

#[pymethods]
impl Dispersion {
    /// How many null standard deviations D lies above 1.
    #[getter]
    fn z(&self) -> f64 {
        (self.d - self.mean_null) / self.sd_null
    }
    fn __repr__(&self) -> String {
        format!(
            "Dispersion(d={:.6}, sd_null={:.6}, p_value={:.4e}, boxes={}, mean_per_box={:.4})",
            self.d, self.sd_null, self.p_value, self.boxes, self.mean_per_box
        )
    }
}

/// The occupation histogram P(m), m = 0..max count, beside its null references.
#[pyclass(module = "sandstir._core", name = "Histogram", frozen, get_all)]
#[derive(Debug)]
pub struct Histogram {
    /// Occupation numbers m = 0, 1, ..., max count (int64).
    m: Py<PyArray1<i64>>,
    /// Number of boxes holding exactly m particles (uint64).
    boxes_with: Py<PyArray1<u64>>,
    /// Empirical P(m), the fraction of boxes holding m particles.
    fraction: Py<PyArray1<f64>>,
    /// Poisson(N/M) pmf at m.
    poisson: Py<PyArray1<f64>>,
    /// Binomial(N, 1/M) pmf at m (the exact null marginal of one box).
    binomial: Py<PyArray1<f64>>,
    /// KL(P || Poisson), biased upwards at small M (see the core docs).
    kl_poisson: f64,
    /// Number of boxes M.
    boxes: usize,
    /// Number of particles N.
    particles: u64,
    /// Mean particles per box N/M.
    mean_per_box: f64,
}

impl Histogram {
    /// Moves the core's vectors into NumPy arrays (no copy).
    pub fn new(py: Python<'_>, h: boxcount::Histogram) -> PyResult<Self> {
        let len = h.fraction.len() as i64;
        Ok(Histogram {
            m: PyArray1::from_vec(py, (0..len).collect()).unbind(),
            boxes_with: PyArray1::from_vec(py, h.boxes_with).unbind(),
            fraction: PyArray1::from_vec(py, h.fraction).unbind(),
            poisson: PyArray1::from_vec(py, h.poisson).unbind(),
            binomial: PyArray1::from_vec(py, h.binomial).unbind(),
            kl_poisson: h.kl_poisson,
            boxes: h.boxes,
            particles: h.particles,
            mean_per_box: h.mean_per_box,
        })
    }
}

#[pymethods]
impl Histogram {
    fn __repr__(&self) -> String {
        format!(
            "Histogram(boxes={}, particles={}, mean_per_box={:.4}, kl_poisson={:.4})",
            self.boxes, self.particles, self.mean_per_box, self.kl_poisson
        )
    }
}

/// Largest Lyapunov exponent of the scene's free flight, with its standard error over
/// particles: (exponent, stderr) in inverse time units (multiply by the period for lambda T).
///
/// Tracers (drag.tau = 0) give the exponent of the tracer map, inertial particles the largest
/// of their 4-D spectrum; collisions are ignored. `periods` flow periods are measured after
/// `discard` periods, for `particles` initial conditions drawn from `seed` (default: the
/// scene's run.seed). `dt` defaults to T/2 for tracers in the sine flow (exact there) and to
/// the scene's automatic time step otherwise. Overrides as for Simulation.
#[pyfunction]
#[pyo3(signature = (scene, overrides = None, *, particles = 50, periods = 50, discard = 10, seed = None, dt = None, **kwargs))]
#[allow(clippy::too_many_arguments, reason = "Python keyword arguments")]
pub fn lyapunov(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = convert::count_particles)] particles: usize,
    #[pyo3(from_py_with = convert::count_periods)] periods: usize,
    #[pyo3(from_py_with = convert::count_discard)] discard: usize,
    #[pyo3(from_py_with = convert::count_seed)] seed: Option<u64>,
    dt: Option<f64>,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<(f64, f64)> {
    // Exponents of the free flight: collisions play no part (they would only shorten dt, and
    // would make a tracer scene inconsistent), so the section is dropped before validation.
    let scene = convert::resolve_with(scene, overrides, kwargs, |t| {
        t.remove("collisions");
    })?
    .scene;
    let req = Request { particles, periods, discard, seed, dt };
    let e = py.detach(|| scene_exponent(&scene, &req)).py_err()?;
    Ok((e.exponent, e.stderr))
}

/// Runs the scene at its resolution and at dt/2 (with `particles`, also at 2N; with `cells`,
/// at half and twice the NTC cells), for seeds 1..=`seeds` each, and compares every
/// steady-state statistic in combined standard errors (docs/model.md 6.1 (i)). Returns a dict:
/// `converged`, `false_alarm` (the chance that a converged scene fails at least one comparison
/// by chance), `period`, `seeds`, `statistics` (names), `variants` (one dict per resolution:
/// `name`, `dt`, `particles`, `cells`, `steady`, `periods`, `values` {statistic: (mean, se) or None},
/// `seed_means` {statistic: list}) and `comparisons` (dicts: `variant`, `statistic`, `z`,
/// `agrees`). The GIL is released while it runs; Ctrl-C raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (scene, overrides = None, *, seeds = 2, particles = false, cells = false, **kwargs))]
pub fn converge<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    overrides: Option<&Bound<'py, PyAny>>,
    #[pyo3(from_py_with = convert::count_seeds)] seeds: u64,
    particles: bool,
    cells: bool,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    use sandstir::analysis::converge::{Request as Converge, STATISTICS, converge as measure};
    use std::ops::ControlFlow;
    let table = convert::resolve_table(scene, overrides, kwargs)?;
    let req = Converge { seeds: (1..=seeds).collect(), particles, cells };
    let mut interrupt: Option<PyErr> = None;
    let mut last = std::time::Instant::now();
    let report = py
        .detach(|| {
            measure(&table, &req, &mut |_, _, _| {
                if last.elapsed() < std::time::Duration::from_millis(200) {
                    return ControlFlow::Continue(());
                }
                last = std::time::Instant::now();
                match Python::attach(|py| py.check_signals()) {
                    Ok(()) => ControlFlow::Continue(()),
                    Err(e) => {
                        interrupt = Some(e);
                        ControlFlow::Break(())
                    }
                }
            })
        })
        .py_err()?;
    let Some(r) = report else {
        return Err(
            interrupt.unwrap_or_else(|| pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"))
        );
    };
    let out = PyDict::new(py);
    out.set_item("converged", r.converged())?;
    out.set_item("false_alarm", r.false_alarm())?;
    out.set_item("period", r.period)?;
    out.set_item("seeds", r.seeds.clone())?;
    out.set_item("statistics", STATISTICS.to_vec())?;
    let mut variants = Vec::new();
    for v in &r.variants {
        let d = PyDict::new(py);
        d.set_item("name", &v.name)?;
        d.set_item("dt", v.dt)?;
        d.set_item("particles", v.particles)?;
        d.set_item("cells", v.cells)?;
        d.set_item("steady", v.steady)?;
        d.set_item("periods", v.periods)?;
        let values = PyDict::new(py);
        let means = PyDict::new(py);
        for (k, name) in STATISTICS.iter().enumerate() {
            values.set_item(name, v.values[k].map(|e| (e.mean, e.se)))?;
            means.set_item(name, v.seed_means[k].clone())?;
        }
        d.set_item("values", values)?;
        d.set_item("seed_means", means)?;
        variants.push(d);
    }
    out.set_item("variants", variants)?;
    let mut comparisons = Vec::new();
    for c in &r.comparisons {
        let d = PyDict::new(py);
        d.set_item("variant", &r.variants[c.variant].name)?;
        d.set_item("statistic", STATISTICS[c.statistic])?;
        d.set_item("z", c.z)?;
        d.set_item("agrees", c.pass)?;
        comparisons.push(d);
    }
    out.set_item("comparisons", comparisons)?;
    Ok(out)
}
