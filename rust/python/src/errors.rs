//! Core errors to Python exceptions, variant by variant. The classes live in
//! `peginsert/errors.py` (one root, `PeginsertError`, and field-carrying subclasses); this
//! module resolves them once, when `_core` is imported, and only instantiates them after that.
//! An output too large to allocate is Python's own `MemoryError`.

use peginsert_core::Error;
use pyo3::exceptions::PyMemoryError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

/// The exception classes of `peginsert.errors` the bindings raise.
struct Classes {
    /// `ParameterError(field, value, allowed)`.
    parameter: Py<PyType>,
    /// `ShapeError(field, found, expected)`.
    shape: Py<PyType>,
    /// `SingularPoseError(field, value, allowed)`.
    singular: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

/// The classes, imported from `peginsert.errors` on first use.
fn classes(py: Python<'_>) -> PyResult<&Classes> {
    CLASSES.get_or_try_init(py, || {
        let module = py.import("peginsert.errors")?;
        let class = |name: &str| -> PyResult<Py<PyType>> {
            Ok(module.getattr(name)?.cast_into::<PyType>()?.unbind())
        };
        Ok(Classes {
            parameter: class("ParameterError")?,
            shape: class("ShapeError")?,
            singular: class("SingularPoseError")?,
        })
    })
}

/// Resolves the classes; called by the module's initialisation, so that a missing
/// `peginsert.errors` fails the import of `_core` rather than a later raise.
pub fn init(py: Python<'_>) -> PyResult<()> {
    classes(py).map(|_| ())
}

/// An instance of one of the classes, as a `PyErr` (or the error its construction raised).
fn instantiate<'py, A>(py: Python<'py>, pick: fn(&Classes) -> &Py<PyType>, args: A) -> PyErr
where
    A: pyo3::call::PyCallArgs<'py>,
{
    match classes(py).and_then(|c| pick(c).bind(py).call1(args)) {
        Ok(instance) => PyErr::from_value(instance),
        Err(err) => err,
    }
}

/// `peginsert.ParameterError(field, value, allowed)`.
pub fn parameter_error<'py, F, V, A>(py: Python<'py>, field: F, value: V, allowed: A) -> PyErr
where
    F: IntoPyObject<'py>,
    V: IntoPyObject<'py>,
    A: IntoPyObject<'py>,
{
    instantiate(py, |c| &c.parameter, (field, value, allowed))
}

/// `peginsert.ShapeError(field, found, expected)`.
pub fn shape_error<'py, F, V, A>(py: Python<'py>, field: F, found: V, expected: A) -> PyErr
where
    F: IntoPyObject<'py>,
    V: IntoPyObject<'py>,
    A: IntoPyObject<'py>,
{
    instantiate(py, |c| &c.shape, (field, found, expected))
}

/// The Python exception for a core error. Exhaustive: a new variant of
/// [`peginsert_core::Error`] does not compile until it is given its class here.
pub fn to_py(py: Python<'_>, err: Error) -> PyErr {
    match err {
        Error::Parameter {
            field,
            value,
            allowed,
        } => instantiate(py, |c| &c.parameter, (field, value, allowed)),
        Error::Shape {
            field,
            found,
            expected,
        } => instantiate(py, |c| &c.shape, (field, found, expected)),
        Error::Singular {
            field,
            value,
            min_abs_sin,
        } => instantiate(
            py,
            |c| &c.singular,
            (field, value, format!("|sin(theta2)| >= {min_abs_sin}")),
        ),
        Error::Memory { what, message } => PyMemoryError::new_err(format!("{what}: {message}")),
    }
}

/// Converts a core `Result` into a `PyResult`.
pub trait IntoPyResult<T> {
    /// Maps the error with [`to_py`].
    fn into_py_result(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, Error> {
    fn into_py_result(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
