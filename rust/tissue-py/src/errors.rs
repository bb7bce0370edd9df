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

std::thread_local! {
    /// Where the last panic on this thread happened (the panic hook's record, for the message).
    static PANIC_AT: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// A panic hook that prints nothing: every panic is caught ([`guard`]) and becomes one
/// exception whose message says what and where, so none leaves text on stderr. Set once, at
/// import.
pub fn quiet_panics() {
    std::panic::set_hook(Box::new(|info| {
        let at = info
            .location()
            .map(|l| format!("{}:{}", l.file(), l.line()));
        PANIC_AT.with(|p| *p.borrow_mut() = at);
    }));
}

/// Run `f`, turning a core error into its exception and a panic into `tissue.errors.InternalError`
/// so that no Rust panic ever crosses into Python. A panic of rayon's pool (its threads could
/// not be started: a memory or process limit) is a `ThreadPoolError` instead.
pub fn guard<T>(f: impl FnOnce() -> Result<T, CoreError>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(to_pyerr),
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            let at = PANIC_AT.with(|p| p.borrow_mut().take());
            let (class, text) =
                if msg.contains("thread pool") || msg.contains("ThreadPoolBuildError") {
                    (
                        "ThreadPoolError",
                        format!("the engine's thread pool could not be started: {msg}"),
                    )
                } else {
                    let at = at.map(|a| format!(" at {a}")).unwrap_or_default();
                    (
                        "InternalError",
                        format!("internal error in tissue-core{at}: {msg}"),
                    )
                };
            Python::with_gil(|py| {
                let err = py
                    .import("tissue.errors")
                    .and_then(|m| m.getattr(class))
                    .and_then(|c| c.call1((text.clone(),)));
                match err {
                    Ok(exc) => Err(PyErr::from_value(exc)),
                    Err(_) => Err(PyRuntimeError::new_err(text)),
                }
            })
        }
    }
}

/// A long core call: run `f` without the GIL (other Python threads go on) under [`guard`],
/// handing it a poll that runs Python's signal handlers. A pending exception (Ctrl-C's
/// KeyboardInterrupt, or whatever a handler of the user's raised: a time budget's TimeoutError)
/// stops the core (`CoreError::Interrupted`), and that same exception comes out, unchanged.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&mut dyn FnMut() -> bool) -> Result<T, CoreError> + Send,
) -> PyResult<T> {
    let mut pending: Option<PyErr> = None;
    let out = py.allow_threads(|| {
        guard(|| {
            let mut poll = || {
                Python::with_gil(|py| match py.check_signals() {
                    Ok(()) => false,
                    Err(e) => {
                        pending.get_or_insert(e);
                        true
                    }
                })
            };
            f(&mut poll)
        })
    });
    match pending {
        Some(e) => Err(e),
        None => out,
    }
}
