//! Mapping of core errors to the package's exception tree, defined in Python
//! (`flapmav_env/errors.py`) so that each class can subclass both the package
//! base `FlapMAVError` and the builtin (`ValueError`/`TypeError`) callers expect.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Mutex, MutexGuard, TryLockError};

use flapmav_core::CoreError;
use pyo3::exceptions::{
    PyKeyboardInterrupt, PyMemoryError, PyRuntimeError, PyTypeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyType;

/// The Python exception classes of `flapmav_env.errors`.
#[derive(Clone, Copy)]
pub enum Kind {
    /// A vehicle parameter out of range (`ValueError`).
    InvalidParameter,
    /// A control input or state out of range (`ValueError`).
    InvalidInput,
    /// An invalid option (`ValueError`).
    InvalidConfig,
    /// An array of the wrong shape (`ValueError`).
    Shape,
    /// An argument of the wrong type or dtype (`TypeError`).
    DType,
    /// An internal failure (`RuntimeError`): a bug, never user input.
    Internal,
    /// A native object used by a second thread while a call runs (`RuntimeError`).
    Busy,
}

impl Kind {
    fn class_name(self) -> &'static str {
        match self {
            Kind::InvalidParameter => "InvalidParameterError",
            Kind::InvalidInput => "InvalidInputError",
            Kind::InvalidConfig => "InvalidConfigError",
            Kind::Shape => "ShapeError",
            Kind::DType => "DTypeError",
            Kind::Internal => "SimulationError",
            Kind::Busy => "ConcurrentUseError",
        }
    }
}

/// Build the exception of `kind` with `message`. Falls back to the matching
/// builtin if the Python module cannot be imported (never expected).
pub fn error(kind: Kind, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| {
        let class = py
            .import("flapmav_env.errors")
            .and_then(|m| m.getattr(kind.class_name()))
            .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
        match class {
            Ok(cls) => PyErr::from_type(cls, message),
            Err(_) => match kind {
                Kind::DType => PyTypeError::new_err(message),
                Kind::Internal | Kind::Busy => PyRuntimeError::new_err(message),
                _ => PyValueError::new_err(message),
            },
        }
    })
}

/// The contents of a native object's lock (`what` names the object), or
/// `ConcurrentUseError` if another thread's call holds it: a call may run with
/// the GIL released, and one object serves one call at a time.
pub fn lock<'a, T>(m: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    match m.try_lock() {
        Ok(guard) => Ok(guard),
        Err(TryLockError::WouldBlock) => Err(error(
            Kind::Busy,
            format!(
                "this {what} is in use by another thread's call: one {what} serves one call \
                 at a time (use one per thread)"
            ),
        )),
        // Only a panic outside `guarded` poisons it, which is a bug already reported;
        // the state is as that call left it.
        Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
    }
}

/// The Python type name of `obj`, for messages ("?" if it has none).
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Whether `obj` is a boolean (Python's or NumPy's), which a number argument refuses:
/// it would convert to 0 or 1, almost certainly a mistake.
pub fn is_bool(obj: &Bound<'_, PyAny>) -> bool {
    obj.is_instance_of::<pyo3::types::PyBool>()
        || (type_name(obj) == "bool" && obj.get_type().module().is_ok_and(|m| m == "numpy"))
}

/// Convert a core error into the matching Python exception.
pub fn core_err(e: CoreError) -> PyErr {
    let kind = match &e {
        CoreError::InvalidParameter { .. } => Kind::InvalidParameter,
        CoreError::InvalidInput { .. } => Kind::InvalidInput,
        CoreError::InvalidConfig { .. } => Kind::InvalidConfig,
        CoreError::OutOfMemory { .. } => return PyMemoryError::new_err(e.to_string()),
        // (Only `interrupt::interruptible` cancels, and it raises the signal's
        // exception instead.)
        CoreError::Cancelled => return PyKeyboardInterrupt::new_err(e.to_string()),
    };
    error(kind, e.to_string())
}

/// A core input error of a function of one set of inputs (no batch): named
/// `rename(field)`, without the core's "of vehicle 0".
pub fn single_input_err(e: CoreError, rename: impl Fn(&str) -> String) -> PyErr {
    match e {
        CoreError::InvalidInput {
            field,
            value,
            allowed,
            ..
        } => error(
            Kind::InvalidInput,
            format!(
                "invalid input `{}` = {}: allowed {allowed}",
                rename(&field),
                flapmav_core::error::show(value)
            ),
        ),
        e => core_err(e),
    }
}

/// Run pure-Rust work, turning a panic (a bug) into `SimulationError` so that no
/// `PanicException` can reach Python.
pub fn guarded<T>(f: impl FnOnce() -> T) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        error(
            Kind::Internal,
            format!("internal error in the simulator (please report): {what}"),
        )
    })
}
