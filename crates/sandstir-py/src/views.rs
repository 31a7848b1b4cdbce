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

/// A read-only (N, 2) view of two columns `a` and `b` of N values each, with `keeper` as its
/// base: row i is (a[i], b[i]), without a copy.
///
/// The engine keeps one buffer per coordinate, so the view's second stride is the distance
/// from `a` to `b` in bytes (any sign): element (i, 1) lies at `a + 8 i + (b - a)` = `b + 8 i`.
/// NumPy only ever addresses elements through the strides, so the memory between the two
/// buffers is never read; functions that bound an array's extent from its strides (such as
/// `np.shares_memory`) see the whole span, which can only make them copy more than needed.
///
/// # Safety
/// As for [`view`], for both columns.
pub unsafe fn pair_view<'py>(
    a: &[f64],
    b: &[f64],
    keeper: Bound<'py, StateKeeper>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    use numpy::npyffi::{self, NPY_ARRAY_ALIGNED, PY_ARRAY_API, npy_intp};
    use numpy::{PyArrayDescrMethods, dtype};
    let py = keeper.py();
    let n = a.len();
    if b.len() != n {
        return Err(pyo3::exceptions::PyRuntimeError::new_err("columns of different lengths"));
    }
    if n == 0 {
        return readonly(numpy::PyArray2::<f64>::zeros(py, (0, 2), false));
    }
    let elem = std::mem::size_of::<f64>() as npy_intp;
    let gap = (b.as_ptr() as isize).wrapping_sub(a.as_ptr() as isize) as npy_intp;
    let mut dims: [npy_intp; 2] = [n as npy_intp, 2];
    let mut strides: [npy_intp; 2] = [elem, gap];
    // SAFETY: a valid dtype, shape and strides; `data` points at `a`, and every element the
    // strides reach is a[i] or b[i] (see above), alive while `keeper` is (caller's contract).
    // The flags leave WRITEABLE off. SetBaseObject steals the reference to the keeper.
    unsafe {
        let ptr = PY_ARRAY_API.PyArray_NewFromDescr(
            py,
            npyffi::get_type_object(py, npyffi::NpyTypes::PyArray_Type),
            dtype::<f64>(py).into_dtype_ptr(),
            2,
            dims.as_mut_ptr(),
            strides.as_mut_ptr(),
            a.as_ptr() as *mut std::ffi::c_void,
            NPY_ARRAY_ALIGNED,
            std::ptr::null_mut(),
        );
        if ptr.is_null() {
            return Err(PyErr::fetch(py));
        }
        let arr = Bound::from_owned_ptr(py, ptr);
        if PY_ARRAY_API.PyArray_SetBaseObject(py, ptr.cast::<npyffi::PyArrayObject>(), keeper.into_ptr()) != 0
        {
            return Err(PyErr::fetch(py));
        }
        Ok(arr.cast_into_unchecked())
    }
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
