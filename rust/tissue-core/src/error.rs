//! One error type for the whole core. Every message names the vertex, cell, edge or parameter
//! at fault and the value it had, so a user can find the culprit in their own input.

use thiserror::Error;

/// Everything that can go wrong in the core. The binding maps each kind onto a Python
/// exception class (`tissue.errors`).
#[derive(Debug, Clone, Error, PartialEq)]
pub enum CoreError {
    /// Malformed input: the tissue (or array) given cannot be a valid tissue.
    #[error("{0}")]
    InvalidTissue(String),
    /// A physical or solver parameter out of its domain.
    #[error("{0}")]
    InvalidParameter(String),
    /// A topology invariant is broken, or a topological operation is impossible here.
    #[error("{0}")]
    Topology(String),
    /// The solver stopped before reaching the convergence norm.
    #[error(
        "relaxation did not converge: max |F| over free vertices = {residual:.3e} > tol = {tol:.1e} \
         after {iterations} iterations{hint}"
    )]
    Convergence {
        residual: f64,
        tol: f64,
        iterations: usize,
        hint: String,
    },
    /// A non-finite number appeared (position, force or energy).
    #[error("non-finite value at vertex {vertex} after {iterations} iterations{hint}")]
    NonFinite {
        vertex: usize,
        iterations: usize,
        hint: String,
    },
    /// A cell's signed area became zero or negative (it turned inside out).
    #[error("cell {cell} inverted (area {area:.3e}) after {iterations} iterations{hint}")]
    InvertedCell {
        cell: usize,
        area: f64,
        iterations: usize,
        hint: String,
    },
    /// An equilibrium that is not a planar tissue any more (crossing edges, overlapping
    /// cells): the energy does not see overlaps, so a solver can converge onto such a state.
    #[error("the tissue folded over itself: {0}; a smaller loading step or a more regular tissue may avoid it")]
    Folded(String),
    /// The run was interrupted from outside (e.g. Ctrl-C in Python).
    #[error("interrupted")]
    Interrupted,
}

pub type Result<T> = std::result::Result<T, CoreError>;

pub(crate) fn invalid<T>(msg: impl Into<String>) -> Result<T> {
    Err(CoreError::InvalidTissue(msg.into()))
}

pub(crate) fn bad_param<T>(msg: impl Into<String>) -> Result<T> {
    Err(CoreError::InvalidParameter(msg.into()))
}
