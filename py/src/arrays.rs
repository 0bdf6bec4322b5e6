//! NumPy ⇄ Rust conversion: every array coming in is copied into an owned,
//! row-major `Vec<f64>` (so the GIL can be released while Rust reads it and no
//! Python thread can mutate it underneath), and every result goes out as a
//! fresh, C-ordered `float64` NumPy array.

use faer::MatRef;
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Any array-like of numbers (NumPy array, list, tuple), coerced to `float64`.
pub(crate) type ArrayIn<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// A 1-D `float64` NumPy array handed back to Python.
pub(crate) type Out1<'py> = Bound<'py, PyArray1<f64>>;
/// A 2-D `float64` NumPy array handed back to Python.
pub(crate) type Out2<'py> = Bound<'py, PyArray2<f64>>;
/// A 3-D `float64` NumPy array handed back to Python.
pub(crate) type Out3<'py> = Bound<'py, numpy::PyArray3<f64>>;

/// An owned row-major matrix copied from NumPy.
#[derive(Debug, Clone)]
pub(crate) struct Matrix {
    pub(crate) data: Vec<f64>,
    pub(crate) rows: usize,
    pub(crate) cols: usize,
}

impl Matrix {
    pub(crate) fn view(&self) -> MatRef<'_, f64> {
        MatRef::from_row_major_slice(&self.data, self.rows, self.cols)
    }
}

/// A shape as Python prints it: `(10,)`, `(3, 4)`.
pub(crate) fn shape(dims: &[usize]) -> String {
    match dims {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            dims.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Copies a 2-D array; `name` and `shape` (e.g. `"(n, d)"`) go into the error message.
pub(crate) fn matrix(name: &str, shape: &str, a: &ArrayIn<'_>) -> PyResult<Matrix> {
    let view = a.as_array();
    if view.ndim() != 2 {
        return Err(PyValueError::new_err(format!(
            "{name} must be a 2-D array of shape {shape}, got shape {}",
            self::shape(view.shape())
        )));
    }
    let (rows, cols) = (view.shape()[0], view.shape()[1]);
    Ok(Matrix {
        data: view.iter().copied().collect(),
        rows,
        cols,
    })
}

/// Copies a 1-D array.
pub(crate) fn vector(name: &str, a: &ArrayIn<'_>) -> PyResult<Vec<f64>> {
    let view = a.as_array();
    if view.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "{name} must be a 1-D array, got shape {}",
            shape(view.shape())
        )));
    }
    Ok(view.iter().copied().collect())
}

/// A faer matrix as a new `(rows, cols)` NumPy array.
pub(crate) fn from_mat<'py>(py: Python<'py>, m: MatRef<'_, f64>) -> Out2<'py> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A row-major buffer as a new `(rows, cols)` NumPy array.
pub(crate) fn from_rows<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Out2<'py>> {
    let arr = Array2::from_shape_vec((rows, cols), data)
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))?;
    Ok(arr.into_pyarray(py))
}

/// A vector as a new 1-D NumPy array.
pub(crate) fn from_vec<'py>(py: Python<'py>, v: Vec<f64>) -> Out1<'py> {
    v.into_pyarray(py)
}
