//! `tissue._core`: the PyO3 binding of `tissue-core`. Conversion only: no physics here.
//! Python-facing argument checking (shapes, dtypes) is done in `python/tissue/`; the core
//! validates everything else and its errors become `tissue.errors` exceptions.
//!
//! One style throughout: engine objects (`Scene`, `PeriodicUniaxial`) hold the one `Tissue` they
//! act on (given when they are built: never another), and parameters travel as small immutable objects
//! (`VertexModel`, `RelaxOptions`, `T1Options`, `BoxOptions`) whose defaults are the core's.

mod convert;
mod errors;
mod params;
mod periodic_uniaxial;
mod scene;
mod tissue;

use pyo3::prelude::*;

/// Build rayon's global thread pool with `n` threads unless it exists; returns its size.
/// Threads that cannot be started are a `ThreadPoolError`.
#[pyfunction]
fn set_num_threads(py: Python<'_>, n: usize) -> PyResult<usize> {
    errors::guard(|| Ok(tissue_core::threads::set_num_threads(n)))?.map_err(|msg| {
        match py
            .import("tissue.errors")
            .and_then(|m| m.getattr("ThreadPoolError"))
            .and_then(|c| c.call1((msg.clone(),)))
        {
            Ok(exc) => PyErr::from_value(exc),
            Err(e) => e,
        }
    })
}

/// (cols, rows) of the hexagonal strip of `length` x `width` (tissue_core::builders).
#[pyfunction]
fn strip_shape(length: f64, width: f64) -> PyResult<(usize, usize)> {
    errors::guard(|| tissue_core::builders::strip_shape(length, width))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::quiet_panics();
    m.add_class::<tissue::PyTissue>()?;
    m.add_class::<params::PyVertexModel>()?;
    m.add_class::<params::PyRelaxOptions>()?;
    m.add_class::<params::PyT1Options>()?;
    m.add_class::<params::PyBoxOptions>()?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<scene::PySolveProgress>()?;
    m.add_class::<periodic_uniaxial::PyPeriodicUniaxial>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The solver names the core takes, so Python writes the list nowhere else.
    m.add("SOLVER_NAMES", tissue_core::solvers::SOLVER_NAMES.to_vec())?;
    // The builders' memory estimate and size cap, for the check against available memory.
    m.add("BYTES_PER_CELL", tissue_core::builders::BYTES_PER_CELL)?;
    m.add("MAX_CELLS", tissue_core::builders::MAX_CELLS)?;
    m.add("MAX_COORDINATE", tissue_core::graph::MAX_COORDINATE)?;
    m.add_function(wrap_pyfunction!(strip_shape, m)?)?;
    Ok(())
}
