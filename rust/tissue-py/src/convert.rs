//! Conversions between core values and NumPy arrays or Python dicts. No physics here.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString, PyTuple};
use pyo3::IntoPyObjectExt;

use tissue_core::scene::Event;
use tissue_core::{CoreError, Matrix2, Vec2};

/// (N, 2) float array to points.
pub fn to_vec2(name: &str, a: &PyReadonlyArray2<'_, f64>) -> Result<Vec<Vec2>, CoreError> {
    let a = a.as_array();
    if a.ncols() != 2 {
        return Err(CoreError::InvalidParameter(format!(
            "{name} must have shape (N, 2), got {:?}",
            a.shape()
        )));
    }
    Ok(a.rows()
        .into_iter()
        .map(|r| Vec2::new(r[0], r[1]))
        .collect())
}

/// Points to an (N, 2) float array.
pub fn from_vec2<'py>(py: Python<'py>, v: &[Vec2]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((v.len(), 2), |(i, j)| v[i][j]).into_pyarray(py)
}

/// A 2x2 matrix to a (2, 2) float array.
pub fn matrix2<'py>(py: Python<'py>, m: &Matrix2<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((2, 2), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// 2x2 matrices to an (N, 2, 2) float array.
pub fn matrices<'py>(py: Python<'py>, ms: &[Matrix2<f64>]) -> Bound<'py, PyArray3<f64>> {
    Array3::from_shape_fn((ms.len(), 2, 2), |(c, i, j)| ms[c][(i, j)]).into_pyarray(py)
}

/// An event log as a dict of equal-length columns, in this order: step, load, kind (a list of
/// names), vertex_a, vertex_b, cell_1..cell_4 (-1 for the outside), x, y, length.
pub fn events_dict<'py>(py: Python<'py>, ev: &[Event]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let floats = |f: fn(&Event) -> f64| ev.iter().map(f).collect::<Vec<_>>().into_pyarray(py);
    let ints = |f: &dyn Fn(&Event) -> i64| ev.iter().map(f).collect::<Vec<_>>().into_pyarray(py);
    d.set_item("step", ints(&|e| e.step))?;
    d.set_item("load", floats(|e| e.load))?;
    d.set_item("kind", ev.iter().map(|e| e.kind.name()).collect::<Vec<_>>())?;
    for (i, name) in ["vertex_a", "vertex_b"].into_iter().enumerate() {
        d.set_item(name, ints(&|e| i64::from(e.vertices[i])))?;
    }
    for (i, name) in ["cell_1", "cell_2", "cell_3", "cell_4"]
        .into_iter()
        .enumerate()
    {
        d.set_item(name, ints(&|e| e.cells[i]))?;
    }
    d.set_item("x", floats(|e| e.position.x))?;
    d.set_item("y", floats(|e| e.position.y))?;
    d.set_item("length", floats(|e| e.length))?;
    Ok(d)
}

/// `Name(field=value, ...)`: the field names paired with the constructor arguments `args` (a
/// tuple), each shown by Python's own `repr`.
pub fn repr<'py>(
    py: Python<'py>,
    name: &str,
    fields: &[&str],
    args: impl IntoPyObject<'py>,
) -> PyResult<String> {
    let args = args.into_bound_py_any(py)?;
    let parts = fields
        .iter()
        .zip(args.downcast::<PyTuple>()?.iter())
        .map(|(k, v)| Ok(format!("{k}={}", v.repr()?)))
        .collect::<PyResult<Vec<_>>>()?;
    Ok(format!("{name}({})", parts.join(", ")))
}

/// A count argument (an iteration limit, a number of transitions) to `usize`: a Python
/// integer >= 0; a bool, a float or an integer beyond 64 bits is refused with the parameter's
/// name rather than taken as 1, truncated or left to a bare OverflowError.
pub fn count_arg(name: &str, v: &Bound<'_, PyAny>) -> Result<usize, CoreError> {
    let shown = v
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    let bad = || {
        CoreError::InvalidParameter(format!(
            "{name} must be a non-negative integer, got {shown}"
        ))
    };
    if v.is_instance_of::<PyBool>() {
        return Err(bad());
    }
    let n: i64 = v.extract().map_err(|_| bad())?;
    count(name, n)
}

/// A real-number argument (a parameter of the model, a tolerance, a length) to `f64`: a
/// Python or numpy int or float; a bool, a string or anything else is refused with the
/// parameter's name rather than taken as 0 or 1 or left to a bare TypeError.
pub fn real_arg(name: &str, v: &Bound<'_, PyAny>) -> Result<f64, CoreError> {
    let shown = v
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    let bad = || CoreError::InvalidParameter(format!("{name} must be a number, got {shown}"));
    // numpy's bool_ is no PyBool but is not a number either.
    let numpy_bool = v
        .get_type()
        .name()
        .is_ok_and(|n| n == "bool" || n == "bool_");
    if v.is_instance_of::<PyBool>() || numpy_bool || v.is_instance_of::<PyString>() {
        return Err(bad());
    }
    v.extract::<f64>().map_err(|_| bad())
}

/// An optional [`real_arg`].
pub fn real_opt(name: &str, v: Option<&Bound<'_, PyAny>>) -> Result<Option<f64>, CoreError> {
    v.map(|v| real_arg(name, v)).transpose()
}

/// A Python integer count to `usize`, refusing negatives with the parameter's name.
pub fn count(name: &str, n: i64) -> Result<usize, CoreError> {
    usize::try_from(n).map_err(|_| {
        CoreError::InvalidParameter(format!("{name} must be a non-negative integer, got {n}"))
    })
}
