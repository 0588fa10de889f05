//! Argument extraction with errors that name the argument: vectors of 3, 1-D arrays, `(N, k)`
//! float64 arrays, and 3x3 matrices out.

use numpy::{
    Element, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{parameter_error, shape_error};

/// The elements of a C-contiguous 1-D array (a `ShapeError` naming `field` otherwise).
pub fn slice1<'a, T: Element>(
    py: Python<'_>,
    array: &'a PyReadonlyArray1<'_, T>,
    field: &str,
) -> PyResult<&'a [T]> {
    array
        .as_slice()
        .map_err(|_| shape_error(py, field, "non-contiguous", "a C-contiguous 1-D array"))
}

/// A length-3 vector of finite floats from any sequence or array.
pub fn vec3(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<[f64; 3]> {
    let py = obj.py();
    let values: Vec<f64> = obj
        .extract()
        .map_err(|_| shape_error(py, field, describe(obj), "a sequence of 3 floats"))?;
    let v: [f64; 3] = values
        .as_slice()
        .try_into()
        .map_err(|_| shape_error(py, field, format!("({},)", values.len()), "(3,)"))?;
    for (j, &x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(parameter_error(py, format!("{field}[{j}]"), x, "finite"));
        }
    }
    Ok(v)
}

/// A C-contiguous float64 array of shape `(N, cols)`, as rows.
pub fn rows<const K: usize>(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Vec<[f64; K]>> {
    let py = obj.py();
    let expected = format!("float64 array of shape (N, {K})");
    let array: PyReadonlyArray2<'_, f64> = obj
        .extract()
        .map_err(|_| shape_error(py, field, describe(obj), &expected))?;
    let shape = array.shape();
    if shape[1] != K {
        return Err(shape_error(
            py,
            field,
            format!("({}, {})", shape[0], shape[1]),
            &expected,
        ));
    }
    let flat = array
        .as_slice()
        .map_err(|_| shape_error(py, field, "a non-contiguous array", "a C-contiguous array"))?;
    Ok(flat
        .chunks_exact(K)
        .map(|r| r.try_into().expect("chunks of K"))
        .collect())
}

fn describe(obj: &Bound<'_, PyAny>) -> String {
    match obj
        .getattr("shape")
        .and_then(|s| s.str().map(|s| s.to_string()))
    {
        Ok(shape) => {
            let dtype = obj
                .getattr("dtype")
                .and_then(|d| d.str().map(|s| s.to_string()))
                .unwrap_or_default();
            format!("{shape} {dtype}").trim().to_owned()
        }
        Err(_) => obj
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into()),
    }
}

/// A 3x3 matrix as a numpy array.
pub fn mat3<'py>(py: Python<'py>, m: [[f64; 3]; 3]) -> Bound<'py, PyArray2<f64>> {
    PyArray2::from_vec2(py, &m.iter().map(|r| r.to_vec()).collect::<Vec<_>>())
        .expect("rows of equal length")
}

/// A vector as a numpy array.
pub fn vector<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}
