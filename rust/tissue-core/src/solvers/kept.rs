//! A factorization of H + shift I kept from one relaxation for the next (issue #22).
//!
//! A quasi-static loading step resembles the one before it: its first flow step, once the
//! carried start has grown to `max_dt`, has the same shift 1/(d h) as the last step's, and the
//! Hessian has moved by one loading increment. The last factorization then serves as the chord
//! of the next step's first stage, as stiff integrators (CVODE, diffsol) keep a Jacobian while
//! the Newton iterations still contract fast; the flow refactorizes as soon as one does not
//! (`CHORD_CONTRACTION`). An elastic step then costs solves instead of a factorization:
//! ~25 % less at 308 cells, ~45 % at 4,816 (docs/performance.md, "Session 15").
//!
//! A factor is handed on at most [`MAX_REUSE`] times without a factorization at the current
//! state: a factorization is also the flow's test that the step does not outrun a saddle
//! (H + I/(d h) positive definite), which a chord on an old factor does not make, so the
//! approach to the necking bifurcation is checked at least every few loading steps.
//!
//! What the factor was made from is kept with it (the positions the Hessian was assembled
//! at, the shift, and a fingerprint of everything else the matrix depends on), so that a scene
//! restored from a checkpoint, whose factor values are not saved, makes the same factor again
//! bit for bit: a resumed run takes the unbroken run's path.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::energy::VertexModel;
use crate::geometry::Vec2;
use crate::hessian::FreeDofs;
use crate::mesh::Mesh;
use crate::state::fnv1a;

/// Loading steps a factor may serve after the one that made it (CVODE refreshes its Jacobian
/// every 20 steps; a tensile test's bifurcation is approached over hundreds of loading steps).
pub const MAX_REUSE: u32 = 8;

#[derive(Clone, Serialize, Deserialize)]
pub struct KeptFactor {
    /// Where the Hessian was assembled (dense vertex order), and the shift added to it.
    pub(crate) positions: Vec<Vec2>,
    pub(super) shift: f64,
    /// The topology, the free DOFs and the model the matrix was made with ([`fingerprint`]).
    pub(super) fingerprint: u64,
    /// Relaxations it has served since the one that made it, which are not factorized anew.
    pub(super) age: u32,
    /// The numeric factor (faer's supernodal layout for the pattern's symbolic analysis);
    /// not saved: made again from the above when missing.
    #[serde(skip)]
    pub(super) values: Option<Arc<Vec<f64>>>,
}

impl KeptFactor {
    /// Whether it holds its factor's values (false after a restore, until made again).
    pub fn has_values(&self) -> bool {
        self.values.is_some()
    }

    /// Relaxations it has served since it was made.
    pub fn age(&self) -> u32 {
        self.age
    }

    /// Why a restored factor cannot be the one saved, if it cannot: positions for another
    /// number of vertices, or a non-finite position or shift (a damaged state).
    pub fn check(&self, n_vertices: usize) -> std::result::Result<(), String> {
        if self.positions.len() != n_vertices {
            return Err(format!(
                "the flow's kept factorization was made for {} vertices, the tissue has {}",
                self.positions.len(),
                n_vertices
            ));
        }
        let finite = self
            .positions
            .iter()
            .all(|p| p.x.is_finite() && p.y.is_finite());
        if !(finite && self.shift.is_finite() && self.shift > 0.0) {
            return Err("the flow's kept factorization has a non-finite position or shift".into());
        }
        Ok(())
    }
}

/// Not the values (nnz(L) numbers): their length.
impl std::fmt::Debug for KeptFactor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KeptFactor")
            .field("vertices", &self.positions.len())
            .field("shift", &self.shift)
            .field("fingerprint", &self.fingerprint)
            .field("age", &self.age)
            .field("values", &self.values.as_ref().map(|v| v.len()))
            .finish()
    }
}

/// FNV-1a (64 bit) of everything the shifted Hessian depends on besides the positions and
/// the shift: the cells' corner lists, the free DOFs, the model, the cells' own parameters
/// and a periodic box with its edges' image shifts. A kept factor is used only where this
/// matches.
pub(super) fn fingerprint(mesh: &Mesh, free: &FreeDofs, model: &VertexModel) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |w: u64| h = fnv1a(h, &w.to_le_bytes());
    let params = mesh.cell_param_table();
    eat(mesh.cell_offsets.len() as u64);
    mesh.cell_offsets.iter().for_each(|&o| eat(u64::from(o)));
    mesh.cell_vertices.iter().for_each(|&v| eat(u64::from(v)));
    eat(free.dofs.len() as u64);
    free.dofs.iter().for_each(|&d| eat(u64::from(d)));
    eat(model.kappa.to_bits());
    eat(model.chi.to_bits());
    if let Some(per) = &mesh.periodic {
        eat(per.box_len.x.to_bits());
        eat(per.box_len.y.to_bits());
        for o in &per.edge_offset {
            eat(o.x.to_bits());
            eat(o.y.to_bits());
        }
    }
    if let Some(params) = params {
        for p in params {
            for x in p.as_array() {
                eat(x.map_or(u64::MAX, f64::to_bits));
            }
        }
    }
    h
}
