//! Strict extraction of NumPy arguments: float64 arrays of an exact shape,
//! with errors that name the argument, the expected and the received shape/dtype.

use numpy::ndarray::Array2;
use numpy::{
    PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{Kind, error};

fn describe(obj: &Bound<'_, PyAny>) -> String {
    match obj.cast::<PyUntypedArray>() {
        Ok(a) => format!("array of dtype {} and shape {:?}", a.dtype(), a.shape()),
        Err(_) => format!("object of type {}", crate::errors::type_name(obj)),
    }
}

/// The float64 array `obj` as a flat row-major vector, checked against `shape`.
fn checked_f64(obj: &Bound<'_, PyAny>, field: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tail = if shape.len() == 1 { "," } else { "" };
    let want = format!("a float64 numpy array of shape ({}{tail})", dims.join(", "));
    let arr: PyReadonlyArrayDyn<'_, f64> = match obj.cast::<PyArrayDyn<f64>>() {
        Ok(a) => a.readonly(),
        Err(_) => {
            return Err(error(
                Kind::DType,
                format!("`{field}` must be {want}; got {}", describe(obj)),
            ));
        }
    };
    let view = arr.as_array();
    if view.shape() != shape {
        return Err(error(
            Kind::Shape,
            format!("`{field}` must be {want}; got shape {:?}", view.shape()),
        ));
    }
    // A C-contiguous array is copied as one slice; otherwise `iter` walks in
    // logical (row-major) order whatever the strides (slow per element for
    // dynamic dimensions: ~1 ms for a 16 384 × 6 array, a few % of a step).
    Ok(match view.as_slice() {
        Some(flat) => flat.to_vec(),
        None => view.iter().copied().collect(),
    })
}

/// Extract a float64 array of shape `(rows, K)` as row-major rows.
pub fn rows<const K: usize>(
    obj: &Bound<'_, PyAny>,
    field: &str,
    rows: usize,
) -> PyResult<Vec<[f64; K]>> {
    let flat = checked_f64(obj, field, &[rows, K])?;
    Ok(flat
        .chunks_exact(K)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect())
}

/// Extract a float64 vector of length `n`.
pub fn vector(obj: &Bound<'_, PyAny>, field: &str, n: usize) -> PyResult<Vec<f64>> {
    checked_f64(obj, field, &[n])
}

/// Stack fixed-size rows into an (N, K) array (one copy).
pub fn matrix<T: Copy + Default, const K: usize>(rows: impl Iterator<Item = [T; K]>) -> Array2<T> {
    let flat: Vec<T> = rows.flatten().collect();
    let n = flat.len() / K;
    Array2::from_shape_vec((n, K), flat).unwrap_or_else(|_| Array2::from_elem((0, K), T::default()))
}
