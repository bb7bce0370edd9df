//! The tissue graph: vertices, half-edges and cells in slotmaps with stable keys.
//!
//! Each cell is a counterclockwise loop of half-edges. The outside of the tissue is explicit:
//! every edge has two half-edges, and a half-edge with `cell == None` belongs to the outside, so
//! free boundaries, holes and several disconnected pieces are all ordinary states of the graph.
//! Boundary half-edges run clockwise around each piece and counterclockwise around each hole.
//!
//! The graph is the source of truth. Hot loops run on a flat [`Mesh`] compiled from it, which
//! is rebuilt only when the topology changes (see [`Tissue::mesh`]).
//!
//! **Periodic tissues** (docs/periodic.md) tile a rectangular box L = (Lx, Ly) with periodic
//! boundaries: the surface is a torus, there is no outside, and V - E + F = 0. Each half-edge
//! carries an integer image shift S in Z^2 (the image of its destination minus that of its
//! origin; the twin has -S), so its vector is d = r_dest - r_origin + S L (componentwise).
//! Vertex positions are stored unwrapped in any image; [`Tissue::rebase_images`] re-chooses the
//! images so that the shortest edges have S = 0. Non-periodic tissues have no box and S = 0
//! everywhere, and every computation on them keeps the plain arithmetic r_dest - r_origin.
//!
//! This file holds the types and keys; the rest is split by concept: `construct` (from
//! polygons, and the validation of that input), `navigate` (loops, degrees, accessors, the
//! mesh cache, positions), `invariants`, `planar` (planarity) and `periodic` (images).

mod construct;
mod invariants;
mod navigate;
mod periodic;
mod planar;

use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

use slotmap::{new_key_type, SlotMap};

use crate::geometry::Vec2;
use crate::mesh::Mesh;

pub use construct::{COINCIDENT_TOL, MAX_CELL_SIZE, MAX_COORDINATE};
pub use invariants::TopologySummary;

new_key_type! {
    pub struct VertexKey;
    pub struct HalfEdgeKey;
    pub struct CellKey;
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Vertex {
    pub pos: Vec2,
    /// Any half-edge leaving this vertex.
    pub halfedge: HalfEdgeKey,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HalfEdge {
    pub origin: VertexKey,
    pub twin: HalfEdgeKey,
    pub next: HalfEdgeKey,
    pub prev: HalfEdgeKey,
    /// The cell on this half-edge's left; `None` is the outside of the tissue.
    pub cell: Option<CellKey>,
    /// Image shift of a periodic tissue (dest image - origin image); always [0, 0] otherwise.
    pub shift: Shift,
}

/// Integer image shift of a half-edge in units of the periodic box.
pub type Shift = [i32; 2];

#[inline]
pub(crate) fn shift_add(a: Shift, b: Shift) -> Shift {
    [a[0] + b[0], a[1] + b[1]]
}

#[inline]
pub(crate) fn shift_neg(a: Shift) -> Shift {
    [-a[0], -a[1]]
}

/// S L (componentwise).
#[inline]
pub fn shift_offset(s: Shift, l: Vec2) -> Vec2 {
    Vec2::new(f64::from(s[0]) * l.x, f64::from(s[1]) * l.y)
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cell {
    /// Any half-edge of the cell's loop.
    pub halfedge: HalfEdgeKey,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Tissue {
    pub(crate) vertices: SlotMap<VertexKey, Vertex>,
    pub(crate) halfedges: SlotMap<HalfEdgeKey, HalfEdge>,
    pub(crate) cells: SlotMap<CellKey, Cell>,
    /// The periodic box (Lx, Ly); `None` for an ordinary tissue with free boundaries.
    pub(crate) periodic_box: Option<Vec2>,
    /// Flat snapshot for the hot loops; cleared by every topology change. Not saved: it is
    /// compiled again from the slotmaps, deterministically.
    #[serde(skip)]
    mesh: OnceLock<Mesh>,
}
