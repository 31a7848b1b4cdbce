//! Advancing a simulation from Python: chunks of steps with the GIL released, and between
//! chunks (with the GIL held) Ctrl-C checks, the progress bar and the user's callback.
//!
//! Chunks are sized from the measured step time to last about 20 ms, so that KeyboardInterrupt
//! is seen quickly and other Python threads run in the meantime. A chunk always ends at a step
//! boundary, so an interrupted run leaves a consistent state that can be inspected or resumed.
//!
//! The time series is recorded on the scene's grid (every `plan.record_every` steps) whatever
//! the chunking, and `run` also records its final step, as the core's `Simulation::run` does.

use crate::errors::to_py;
use crate::simulation::PySimulation;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use sandstir::sim::Simulation;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// Wall time a chunk aims at.
const CHUNK_TIME: Duration = Duration::from_millis(20);
/// Largest chunk, in steps.
const MAX_CHUNK: u64 = 1 << 24;

/// Where a call to `advance` stops.
#[derive(Clone, Copy, Debug)]
pub struct Until {
    /// Step index to reach.
    pub target: u64,
    /// Whether the step that reaches `target` is recorded even off the record grid.
    pub final_record: bool,
}

/// `k` steps of `sim`, recording on the grid (and at the target if asked).
fn drive(sim: &mut Simulation, k: u64, until: Until) -> sandstir::Result<()> {
    let every = sim.plan().record_every.max(1);
    for _ in 0..k {
        let next = sim.step_index() + 1;
        if next.is_multiple_of(every) || (until.final_record && next == until.target) {
            // One step through the core's driver, which records after it (its last step).
            sim.run_steps(1, &mut |_, _| ControlFlow::Continue(()))?;
        } else {
            sim.step()?;
        }
    }
    Ok(())
}

/// Advances `slf` to `until.target`, calling `callback(sim)` every `every` steps (default:
/// at each record) and showing progress if asked.
pub fn advance(
    slf: &Bound<'_, PySimulation>,
    until: Until,
    callback: Option<Bound<'_, PyAny>>,
    every: Option<u64>,
    progress: bool,
) -> PyResult<()> {
    let py = slf.py();
    let (start, record_every, label) = {
        let me = slf.try_borrow()?;
        (me.engine.step_index(), me.engine.plan().record_every.max(1), me.label.clone())
    };
    if start >= until.target {
        return Ok(());
    }
    let every = callback.as_ref().map(|_| every.unwrap_or(record_every).max(1));
    let mut bar = Progress::new(py, progress, start, until.target - start, &label)?;
    let mut chunk: u64 = 1;
    let mut step = start;
    let mut done;
    let result = loop {
        if step >= until.target {
            break Ok(());
        }
        let mut end = until.target.min(step.saturating_add(chunk));
        if let Some(e) = every {
            end = end.min((step / e).saturating_add(1).saturating_mul(e));
        }
        let clock = Instant::now();
        let outcome = {
            let mut me = slf.try_borrow_mut()?;
            me.before_mutation(py);
            let engine: &mut Simulation = &mut me.engine;
            let r = py.detach(|| drive(engine, end - step, until));
            let now = me.engine.step_index();
            done = now - step;
            step = now;
            r
        };
        if let Err(e) = outcome {
            break Err(to_py(e));
        }
        chunk = next_chunk(done, clock.elapsed());
        if let Err(e) = bar.update(step) {
            break Err(e);
        }
        if let Err(e) = py.check_signals() {
            break Err(e);
        }
        if let (Some(cb), Some(e)) = (&callback, every)
            && (step.is_multiple_of(e) || step == until.target)
        {
            match cb.call1((slf,)) {
                Err(err) => break Err(err),
                Ok(v) if v.is(PyBool::new(py, false).as_any()) => break Ok(()),
                Ok(_) => {}
            }
        }
    };
    // A failing progress bar must not hide the run's own error.
    let closed = bar.close();
    result.and(closed)
}

/// The next chunk length: about CHUNK_TIME of work at the rate just measured (`done` steps
/// in `elapsed`), growing at most fourfold per chunk.
fn next_chunk(done: u64, elapsed: Duration) -> u64 {
    let per_step = elapsed.as_secs_f64() / done.max(1) as f64;
    let ideal = if per_step > 0.0 { CHUNK_TIME.as_secs_f64() / per_step } else { f64::INFINITY };
    (ideal.min(done.saturating_mul(4) as f64).max(1.0) as u64).min(MAX_CHUNK)
}

/// A tqdm bar (tqdm.auto, so notebooks get a widget) if tqdm is importable, otherwise a line
/// on sys.stderr rewritten at most twice a second.
struct Progress<'py> {
    py: Python<'py>,
    bar: Option<Bound<'py, PyAny>>,
    text: bool,
    origin: u64,
    shown: u64,
    total: u64,
    last: Instant,
    label: String,
}

impl<'py> Progress<'py> {
    fn new(py: Python<'py>, on: bool, origin: u64, total: u64, label: &str) -> PyResult<Self> {
        let mut p = Progress {
            py,
            bar: None,
            text: false,
            origin,
            shown: 0,
            total,
            last: Instant::now(),
            label: label.to_owned(),
        };
        if !on {
            return Ok(p);
        }
        match py.import("tqdm.auto") {
            Ok(m) => {
                let kw = PyDict::new(py);
                kw.set_item("total", total)?;
                kw.set_item("unit", "step")?;
                kw.set_item("desc", label)?;
                p.bar = Some(m.getattr("tqdm")?.call((), Some(&kw))?);
            }
            Err(_) => p.text = true,
        }
        Ok(p)
    }

    /// Shows progress up to the absolute step index `step`.
    fn update(&mut self, step: u64) -> PyResult<()> {
        let done = step.saturating_sub(self.origin).min(self.total);
        let delta = done.saturating_sub(self.shown);
        self.shown = done;
        if let Some(bar) = &self.bar {
            if delta > 0 {
                bar.call_method1("update", (delta,))?;
            }
        } else if self.text && self.last.elapsed() > Duration::from_millis(500) {
            self.last = Instant::now();
            self.write("")?;
        }
        Ok(())
    }

    fn write(&self, end: &str) -> PyResult<()> {
        let err = self.py.import("sys")?.getattr("stderr")?;
        let pct = 100.0 * self.shown as f64 / self.total.max(1) as f64;
        let line = format!("\r{}: {}/{} steps ({pct:.0} %){end}", self.label, self.shown, self.total);
        err.call_method1("write", (line,))?;
        err.call_method0("flush")?;
        Ok(())
    }

    fn close(&mut self) -> PyResult<()> {
        if let Some(bar) = self.bar.take() {
            bar.call_method0("close")?;
        } else if self.text {
            self.write("\n")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> sandstir::scene::Scene {
        sandstir::scene::Scene::from_toml(
            "[particles]\ncount = 100\n[flow]\nkind = \"sine\"\nalpha = 1.0\nperiod = 1.0\n\
             [collisions]\nmodel = \"paper\"\ntau_c = 0.05\nrestitution = 0.8\n[run]\nt_end = 0.5\n",
        )
        .expect("valid scene")
    }

    #[test]
    fn chunked_driving_records_like_one_core_run() {
        let mut whole = Simulation::new(scene()).expect("plans");
        let steps = whole.plan().steps;
        whole.run(&mut |_, _| ControlFlow::Continue(())).expect("runs");

        let mut pieces = Simulation::new(scene()).expect("plans");
        let until = Until { target: steps, final_record: true };
        for k in [1, 3, 7, 64, 1, 2] {
            let left = steps - pieces.step_index();
            drive(&mut pieces, k.min(left), until).expect("runs");
        }
        let left = steps - pieces.step_index();
        drive(&mut pieces, left, until).expect("runs");

        assert_eq!(pieces.step_index(), whole.step_index());
        assert_eq!(pieces.series(), whole.series());
        assert_eq!(pieces.particles(), whole.particles());
        assert_eq!(pieces.totals(), whole.totals());
    }

    #[test]
    fn chunks_aim_at_the_chunk_time_and_grow_gradually() {
        assert_eq!(next_chunk(10, Duration::from_millis(200)), 1);
        assert_eq!(next_chunk(10, Duration::from_millis(10)), 20);
        assert_eq!(next_chunk(10, Duration::from_nanos(1)), 40);
        assert_eq!(next_chunk(MAX_CHUNK, Duration::ZERO), MAX_CHUNK);
    }
}
