//! Box-counting results as Python classes, and `sandstir.lyapunov`.

use crate::convert;
use crate::errors::{IntoPyResult, ParameterError};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sandstir::analysis::boxcount;
use sandstir::analysis::lyapunov::{LyapunovConfig, inertial_spectrum, tracer_exponent};
use sandstir::flow::{Cellular, Flow, Sine, Still, Uniform};
use sandstir::scene::{FlowSpec, Plan, Scene};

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

/// Largest number of steps of one `lyapunov` measurement (about an hour for 50 particles).
const MAX_LYAPUNOV_STEPS: f64 = 1e9;

/// Largest number of flow periods `lyapunov` measures or discards.
const MAX_LYAPUNOV_PERIODS: usize = 1_000_000;

/// Largest number of initial conditions `lyapunov` accepts.
const MAX_LYAPUNOV_PARTICLES: usize = 1 << 24;

/// Any of the core's flows, for the Lyapunov driver (which is generic over the flow).
enum AnyFlow {
    Sine(Sine),
    Cellular(Cellular),
    Still(Still),
    Uniform(Uniform),
}

fn flow_of(scene: &Scene) -> AnyFlow {
    let l = scene.domain.length;
    match &scene.flow {
        FlowSpec::Sine { alpha, period, amplitude } => {
            AnyFlow::Sine(Sine::new(*alpha, *period, l, *amplitude))
        }
        FlowSpec::Cellular { speed, cells, oscillation, omega } => AnyFlow::Cellular(Cellular {
            speed: *speed,
            cells: *cells,
            oscillation: *oscillation,
            omega: *omega,
            length: l,
        }),
        FlowSpec::Still {} => AnyFlow::Still(Still),
        FlowSpec::Uniform { velocity } => AnyFlow::Uniform(Uniform { velocity: *velocity }),
    }
}

/// (exponent, stderr): the largest exponent, for tracers or for inertial particles.
fn measure<F: Flow>(flow: &F, scene: &Scene, cfg: &LyapunovConfig) -> sandstir::Result<(f64, f64)> {
    let tau = scene.drag.tau;
    if tau == 0.0 {
        let e = tracer_exponent(flow, scene.domain.length, cfg)?;
        Ok((e.exponent, e.stderr))
    } else {
        let s = inertial_spectrum(flow, scene.domain.length, tau, cfg)?;
        Ok((s.exponents[0], s.stderr[0]))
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
    let mut scene = convert::resolve_with(scene, overrides, kwargs, |t| {
        t.remove("collisions");
    })?
    .scene;
    let period = match &scene.flow {
        FlowSpec::Sine { period, .. } => *period,
        FlowSpec::Cellular { omega, .. } if *omega > 0.0 => 2.0 * std::f64::consts::PI / omega,
        _ => {
            return Err(ParameterError::new_err(
                "flow = steady: lyapunov() counts time in flow periods, so it needs the sine flow or \
                 a cellular flow with omega > 0",
            ));
        }
    };
    // The core keeps one result per particle: bound the count so that a typo cannot ask for
    // an allocation that aborts the interpreter.
    if particles > MAX_LYAPUNOV_PARTICLES {
        return Err(ParameterError::new_err(format!(
            "particles = {particles} is invalid: at most {MAX_LYAPUNOV_PARTICLES} initial conditions"
        )));
    }
    if periods == 0 {
        return Err(ParameterError::new_err("periods = 0 is invalid: must be at least 1"));
    }
    // The driver runs with the GIL released and cannot be interrupted: a huge count would
    // hang the interpreter, so bound the work (10^6 periods is far beyond what converges).
    for (name, v) in [("periods", periods), ("discard", discard)] {
        if v > MAX_LYAPUNOV_PERIODS {
            return Err(ParameterError::new_err(format!(
                "{name} = {v} is invalid: at most {MAX_LYAPUNOV_PERIODS} flow periods"
            )));
        }
    }
    let tracer = scene.drag.tau == 0.0;
    let sine = matches!(scene.flow, FlowSpec::Sine { .. });
    let dt = match dt {
        Some(d) if d.is_finite() && d > 0.0 => d,
        Some(d) => {
            return Err(ParameterError::new_err(format!("dt = {d} is invalid: must be a finite number > 0")));
        }
        // Tracers in the sine flow: half-period steps are exact (docs/model.md 1.3).
        None if tracer && sine => 0.5 * period,
        None => {
            scene.run.t_end = period * periods as f64;
            Plan::new(&scene, 0.0).py_err()?.dt
        }
    };
    let per_period = ((period / dt).round() as usize).max(1);
    // As for the periods: bound the work, which cannot be interrupted. A step longer than the
    // sine flow's half period is split at every switch it contains (docs/model.md 1.3), so a huge
    // dt costs as much as a tiny one: count the pieces, not the steps.
    let steps = (periods + discard) as f64 * (period / dt).round().max(1.0);
    let pieces = if sine { steps * ((dt / (0.5 * period)).floor() + 1.0) } else { steps };
    if steps > MAX_LYAPUNOV_STEPS {
        return Err(ParameterError::new_err(format!(
            "dt = {dt} is invalid: {periods} + {discard} periods of T = {period} would take {steps:e} \
             steps, more than {MAX_LYAPUNOV_STEPS:e}"
        )));
    }
    if pieces > MAX_LYAPUNOV_STEPS {
        return Err(ParameterError::new_err(format!(
            "dt = {dt} is invalid: each step is split at the flow's switches every T/2 = {}, so \
             {periods} + {discard} periods would take {pieces:e} sub-steps, more than \
             {MAX_LYAPUNOV_STEPS:e}; use dt <= T/2 (T/2 is exact for tracers in the sine flow)",
            0.5 * period
        )));
    }
    // Renormalise once a period for tracers; inertial particles have a strongly contracting
    // direction (rate 1/tau), so every min(T, tau) there.
    let spr = if tracer {
        per_period
    } else {
        (((scene.drag.tau.min(period)) / dt).round() as usize).clamp(1, per_period)
    };
    let total = periods.saturating_mul(per_period);
    let cfg = LyapunovConfig {
        particles,
        renormalisations: total.div_ceil(spr),
        discard: discard.saturating_mul(per_period).div_ceil(spr),
        steps_per_renormalisation: spr,
        dt,
        scheme: scene.drag.scheme,
        seed: seed.unwrap_or(scene.run.seed),
    };
    let flow = flow_of(&scene);
    let r = py.detach(|| match &flow {
        AnyFlow::Sine(f) => measure(f, &scene, &cfg),
        AnyFlow::Cellular(f) => measure(f, &scene, &cfg),
        AnyFlow::Still(f) => measure(f, &scene, &cfg),
        AnyFlow::Uniform(f) => measure(f, &scene, &cfg),
    });
    r.py_err()
}
