//! Read-only NumPy views of the engine's state that never dangle.
//!
//! A view points straight into a column of the engine (`Particles::x`, ...), without copying.
//! The engine may move data between its buffers during a step (the cell sort swaps each column
//! with a work buffer) and `set_state` frees the old columns, so a view must not keep pointing
//! at a buffer the engine goes on using. Every view therefore has a [`StateKeeper`] as its
//! NumPy base (slices of a view inherit the same base, since NumPy collapses base chains to
//! the first object that is not an array). Before the simulation changes its state, it checks
//! through a weak reference whether the keeper of the current state is still alive; if it is,
//! the engine continues on a clone and the keeper takes ownership of the old engine, whose
//! buffers the views point into. Views are thus frozen snapshots of the state they were read
//! from; a simulation pays for a clone only when views of its current state are still held
//! at the moment it is advanced.

use numpy::ndarray::ArrayView1;
use numpy::{Element, PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyWeakrefReference;
use sandstir::sim::Simulation;
use std::sync::Mutex;

/// What a keeper holds: a reference to the live Python simulation (whose current engine the
/// views point into), or the retired engine itself.
#[derive(Debug)]
enum Held {
    Live(#[allow(dead_code, reason = "held only to keep the simulation alive")] Py<PyAny>),
    Retired(#[allow(dead_code, reason = "held only to keep the buffers alive")] Box<Simulation>),
}

/// The NumPy base object of state views (internal).
#[pyclass(module = "sandstir._core", name = "_StateKeeper", weakref, frozen)]
#[derive(Debug)]
pub struct StateKeeper {
    held: Mutex<Held>,
}

/// The views bookkeeping of one simulation.
#[derive(Debug, Default)]
pub struct Views {
    keeper: Option<Py<PyWeakrefReference>>,
}

impl Views {
    /// The keeper of the current state, created on first use; it holds `owner` (the Python
    /// simulation) alive.
    pub fn keeper<'py>(&mut self, owner: &Bound<'py, PyAny>) -> PyResult<Bound<'py, StateKeeper>> {
        let py = owner.py();
        if let Some(w) = &self.keeper
            && let Some(k) = w.bind(py).upgrade()
            && let Ok(k) = k.cast_into::<StateKeeper>()
        {
            return Ok(k);
        }
        let k = Bound::new(py, StateKeeper { held: Mutex::new(Held::Live(owner.clone().unbind())) })?;
        self.keeper = Some(PyWeakrefReference::new(k.as_any())?.unbind());
        Ok(k)
    }

    /// Called before every change of `engine`: if views of the current state are alive, their
    /// keeper takes the current engine and `engine` becomes a clone of it.
    pub fn before_mutation(&mut self, py: Python<'_>, engine: &mut Box<Simulation>) {
        let Some(w) = self.keeper.take() else { return };
        let Some(k) = w.bind(py).upgrade() else {
            return;
        };
        let Ok(k) = k.cast_into::<StateKeeper>() else {
            return;
        };
        let copy = {
            let e: &Simulation = engine;
            py.detach(|| Box::new(e.clone()))
        };
        let old = std::mem::replace(engine, copy);
        let previous = match k.get().held.lock() {
            Ok(mut h) => std::mem::replace(&mut *h, Held::Retired(old)),
            Err(poisoned) => std::mem::replace(&mut *poisoned.into_inner(), Held::Retired(old)),
        };
        // Drops the keeper's reference to the simulation (the caller holds its own).
        drop(previous);
    }
}

/// A read-only 1-D view of `data`, with `keeper` as its base.
///
/// # Safety
/// `data` must be a buffer of the engine that `keeper` guards (see the module docs): it is not
/// freed, reallocated or written while `keeper` is alive.
pub unsafe fn view<'py, T: Element>(
    data: &[T],
    keeper: Bound<'py, StateKeeper>,
) -> PyResult<Bound<'py, PyArray1<T>>> {
    let a = ArrayView1::from(data);
    // SAFETY: the caller guarantees that the memory of `data` outlives `keeper` unchanged.
    let arr = unsafe { PyArray1::borrow_from_array(&a, keeper.into_any()) };
    readonly(arr)
}

/// Clears the WRITEABLE flag of a freshly made array.
pub fn readonly<'py, T: Element, D: numpy::ndarray::Dimension>(
    arr: Bound<'py, numpy::PyArray<T, D>>,
) -> PyResult<Bound<'py, numpy::PyArray<T, D>>> {
    // A fresh array has no other borrow, so this cannot fail; if it did, the error says so
    // rather than handing out a writeable view.
    let rw = arr.try_readwrite().map_err(|e| {
        pyo3::exceptions::PyRuntimeError::new_err(format!("cannot make a view read-only: {e}"))
    })?;
    drop(rw.make_nonwriteable());
    Ok(arr)
}
