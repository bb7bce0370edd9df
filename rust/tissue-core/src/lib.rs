//! `tissue-core`: a vertex-model engine for epithelial tissue mechanics.
//!
//! Pure Rust (nalgebra, slotmap, rayon): the Python package wraps it through the thin
//! `tissue-py` binding crate. Equation numbers refer to He & Xue, "Necking of epithelial
//! tissues with cellular topological transition".
//!
//! Units everywhere: areas in A0, lengths in sqrt(A0), energies in K_A A0^2, forces in
//! K_A A0^(3/2), stresses in K_A A0. Tension is positive.
//!
//! Tissues have free boundaries, or are periodic on a rectangular box (a torus; see
//! [`graph`] and docs/periodic.md), which [`periodic_uniaxial::PeriodicUniaxial`] loads in the
//! homogeneous constitutive test of Sec 4.1.
//!
//! Parameters are plain structs with the paper's defaults in their `Default` impls
//! ([`VertexModel`], [`RelaxOptions`], [`scene::T1Options`], [`periodic_uniaxial::BoxOptions`]);
//! [`solvers`] builds solvers from their names.

pub mod builders;
pub mod cell_params;
pub mod constraints;
pub mod energy;
pub mod error;
pub mod geometry;
pub mod graph;
pub mod hessian;
pub mod keys;
pub mod mesh;
pub mod periodic_uniaxial;
pub mod scene;
pub mod solvers;
pub mod state;
pub mod stress;
pub mod threads;
pub mod topology;

pub use cell_params::{CellModel, CellParams};
pub use constraints::Constraints;
pub use energy::{CellGeometry, VertexModel};
pub use error::{CoreError, Result};
pub use geometry::Vec2;
pub use graph::{CellKey, HalfEdgeKey, Shift, Tissue, VertexKey};
pub use mesh::Mesh;
pub use nalgebra::Matrix2;
pub use solvers::{relax, FireParams, RelaxOptions, RelaxReport, Solver};
