//! Quasi-static relaxation to mechanical equilibrium: one loop ([`relax_positions`]) that owns
//! the convergence norm, the state checks, the collapse watch and the interrupt, and one file
//! per solver, each with its own state between iterations:
//!
//! - `euler`: forward Euler on Eq (3), the paper's scheme;
//! - `fire`: FIRE, Bitzek et al. (2006);
//! - `lbfgs`: limited-memory BFGS with an Armijo line search;
//! - `newton`: modified Newton on the analytic Hessian (docs/newton.md);
//! - `flow`: the overdamped flow itself, implicit and error-controlled: the reference path
//!   (docs/flow.md); `krylov` solves its short steps by conjugate gradients, and `kept` is
//!   the factorization one relaxation hands the next.
//!
//! Their parameters live in `options` ([`Solver`], [`RelaxOptions`]).

mod euler;
mod fire;
mod flow;
mod kept;
mod krylov;
mod lbfgs;
mod newton;
mod options;
mod run;
mod vectors;

pub use kept::{KeptFactor, MAX_REUSE};
pub use newton::release_cached_structure;
pub use options::{FireParams, RelaxOptions, Solver, EULER_DT, FLOW_PATH_TOL, SOLVER_NAMES};
pub use run::{relax, relax_positions, EdgeWatch, RelaxReport};
pub use vectors::masked_residual;
