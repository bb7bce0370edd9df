//! Core errors to Python exceptions. The classes live in `tissue/errors.py` (so that invalid
//! input can be both a `TissueError` and a `ValueError`); this file only maps kinds onto them.

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use tissue_core::CoreError;

pub fn to_pyerr(e: CoreError) -> PyErr {
    Python::with_gil(|py| build(py, &e).unwrap_or_else(|err| err))
}

fn build(py: Python<'_>, e: &CoreError) -> PyResult<PyErr> {
    if matches!(e, CoreError::Interrupted) {
        return Ok(PyKeyboardInterrupt::new_err("interrupted"));
    }
    let errors = py.import("tissue.errors")?;
    let name = match e {
        CoreError::InvalidTissue(_) => "InvalidTissueError",
        CoreError::InvalidParameter(_) => "InvalidParameterError",
        CoreError::Topology(_) => "TopologyError",
        CoreError::Convergence { .. } => "ConvergenceError",
        CoreError::NonFinite { .. } => "NonFiniteError",
        CoreError::InvertedCell { .. } => "InvertedCellError",
        CoreError::Folded(_) => "NumericalError",
        CoreError::Interrupted => unreachable!("handled above"),
    };
    let exc = errors.getattr(name)?.call1((e.to_string(),))?;
    match *e {
        CoreError::Convergence {
            residual,
            iterations,
            ..
        } => {
            exc.setattr("residual", residual)?;
            exc.setattr("iterations", iterations)?;
        }
        CoreError::NonFinite {
            vertex, iterations, ..
        } => {
            exc.setattr("vertex", vertex)?;
            exc.setattr("iterations", iterations)?;
        }
        CoreError::InvertedCell {
            cell,
            area,
            iterations,
            ..
        } => {
            exc.setattr("cell", cell)?;
            exc.setattr("area", area)?;
            exc.setattr("iterations", iterations)?;
        }
        _ => {}
    }
    Ok(PyErr::from_value(exc))
}

/// Run `f`, turning a core error into its exception and a panic into `tissue.errors.InternalError`
/// so that no Rust panic ever crosses into Python.
pub fn guard<T>(f: impl FnOnce() -> Result<T, CoreError>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(to_pyerr),
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Python::with_gil(|py| {
                let err = py
                    .import("tissue.errors")
                    .and_then(|m| m.getattr("InternalError"))
                    .and_then(|c| c.call1((format!("internal error in tissue-core: {msg}"),)));
                match err {
                    Ok(exc) => Err(PyErr::from_value(exc)),
                    Err(_) => Err(PyRuntimeError::new_err(msg)),
                }
            })
        }
    }
}

/// A long core call: run `f` without the GIL (other Python threads go on) under [`guard`],
/// handing it a poll that reports a pending Ctrl-C, which the core turns into
/// `CoreError::Interrupted` and so into KeyboardInterrupt.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&mut dyn FnMut() -> bool) -> Result<T, CoreError> + Send,
) -> PyResult<T> {
    py.allow_threads(|| {
        guard(|| {
            let mut poll = || Python::with_gil(|py| py.check_signals().is_err());
            f(&mut poll)
        })
    })
}
