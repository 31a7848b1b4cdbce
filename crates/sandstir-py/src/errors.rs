//! The core's errors as Python exceptions.
//!
//! The classes are defined in Python (`sandstir/exceptions.py`), because several of them have
//! two bases (e.g. `ParameterError(SandstirError, ValueError)`), which `create_exception!`
//! cannot express. Each `sandstir::Error` variant maps to exactly one class; the message is
//! the core's, unchanged. Failures of the CLI library's run-file reader and writer are
//! `RunFileError` (module `file`).

use pyo3::PyErr;

pyo3::import_exception!(sandstir.exceptions, SandstirError);
pyo3::import_exception!(sandstir.exceptions, SceneError);
pyo3::import_exception!(sandstir.exceptions, SceneNotFoundError);
pyo3::import_exception!(sandstir.exceptions, ParameterError);
pyo3::import_exception!(sandstir.exceptions, InconsistentError);
pyo3::import_exception!(sandstir.exceptions, TimeStepError);
pyo3::import_exception!(sandstir.exceptions, StateError);
pyo3::import_exception!(sandstir.exceptions, CollapseError);
pyo3::import_exception!(sandstir.exceptions, FieldError);
pyo3::import_exception!(sandstir.exceptions, SandstirWarning);
pyo3::import_exception!(sandstir.exceptions, RunFileError);
pyo3::import_exception!(sandstir.exceptions, RunFileNotFoundError);
pyo3::import_exception!(sandstir.exceptions, RunFileExistsError);

/// The Python exception for a core error.
pub fn to_py(e: sandstir::Error) -> PyErr {
    use sandstir::Error as E;
    let msg = e.to_string();
    match e {
        E::Parameter { .. } => ParameterError::new_err(msg),
        E::Inconsistent(_) => InconsistentError::new_err(msg),
        E::Scene(_) => SceneError::new_err(msg),
        E::TimeStep { .. } => TimeStepError::new_err(msg),
        E::State(_) => StateError::new_err(msg),
        E::Collapse { .. } => CollapseError::new_err(msg),
        E::Field(_) => FieldError::new_err(msg),
    }
}

/// `Result<T, sandstir::Error>` to `PyResult<T>`.
pub trait IntoPyResult<T> {
    /// Maps the error with [`to_py`].
    fn py_err(self) -> pyo3::PyResult<T>;
}

impl<T> IntoPyResult<T> for sandstir::Result<T> {
    fn py_err(self) -> pyo3::PyResult<T> {
        self.map_err(to_py)
    }
}
