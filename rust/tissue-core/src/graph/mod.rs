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

mod compile;
mod construct;
mod invariants;
mod navigate;
mod params;
mod periodic;
mod planar;

use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

use slotmap::SlotMap;

use crate::cell_params::CellParams;
use crate::geometry::Vec2;
use crate::mesh::Mesh;

pub(crate) use crate::keys::{shift_add, shift_neg};
pub use crate::keys::{shift_offset, CellKey, HalfEdgeKey, Shift, VertexKey};
pub use construct::{COINCIDENT_TOL, MAX_CELL_SIZE, MAX_COORDINATE};
pub use invariants::TopologySummary;
pub(crate) use planar::PlanarMemo;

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

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cell {
    /// Any half-edge of the cell's loop.
    pub halfedge: HalfEdgeKey,
    /// The cell's own mechanics (unset: the model's); kept through every transition.
    pub params: CellParams,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct Vacated {
    pub(crate) vertices: Vec<VertexKey>,
    pub(crate) halfedges: Vec<HalfEdgeKey>,
}

/// The slot index of a key (its version aside).
fn slot<K: slotmap::Key>(k: K) -> u32 {
    k.data().as_ffi() as u32
}

/// Make `map` reuse its vacant slots in the order of `stack` (most recent last), as the live
/// map that vacated them would: fill every vacant slot, then free them again in that order.
/// Left as it is if `stack` does not name exactly the vacant slots.
fn reuse_in_order<K: slotmap::Key, V: Clone>(map: &mut SlotMap<K, V>, stack: &mut [K], filler: V) {
    let fillers: Vec<K> = (0..stack.len())
        .map(|_| map.insert(filler.clone()))
        .collect();
    let by_slot: std::collections::HashMap<u32, K> =
        fillers.iter().map(|&k| (slot(k), k)).collect();
    if stack.iter().all(|&k| by_slot.contains_key(&slot(k))) {
        for k in stack.iter_mut() {
            let f = by_slot[&slot(*k)];
            map.remove(f);
            *k = f;
        }
    } else {
        for f in fillers {
            map.remove(f);
        }
    }
}

/// Remove `k` from `map`, pushing its slot on `stack` (the slots vacated, most recent last).
fn vacate<K: slotmap::Key, V>(map: &mut SlotMap<K, V>, stack: &mut Vec<K>, k: K) {
    if map.remove(k).is_some() {
        stack.push(k);
    }
}

/// Insert `v` into `map`; the slot it takes leaves `stack`.
fn occupy<K: slotmap::Key, V>(map: &mut SlotMap<K, V>, stack: &mut Vec<K>, v: V) -> K {
    let k = map.insert(v);
    if let Some(i) = stack.iter().rposition(|&x| slot(x) == slot(k)) {
        stack.remove(i);
    }
    k
}

impl Tissue {
    pub(crate) fn remove_vertex(&mut self, v: VertexKey) {
        vacate(&mut self.vertices, &mut self.vacated.vertices, v);
    }

    pub(crate) fn remove_halfedge(&mut self, h: HalfEdgeKey) {
        vacate(&mut self.halfedges, &mut self.vacated.halfedges, h);
    }

    pub(crate) fn insert_vertex(&mut self, v: Vertex) -> VertexKey {
        occupy(&mut self.vertices, &mut self.vacated.vertices, v)
    }

    pub(crate) fn insert_halfedge(&mut self, h: HalfEdge) -> HalfEdgeKey {
        occupy(&mut self.halfedges, &mut self.vacated.halfedges, h)
    }

    /// After loading: the vacant slots reused in the live order ([`Tissue::vacated`]).
    pub(crate) fn restore_reuse_order(&mut self) {
        let mut v = std::mem::take(&mut self.vacated.vertices);
        let mut h = std::mem::take(&mut self.vacated.halfedges);
        let vertex = Vertex {
            pos: Vec2::zeros(),
            halfedge: HalfEdgeKey::default(),
        };
        let halfedge = HalfEdge {
            origin: VertexKey::default(),
            twin: HalfEdgeKey::default(),
            next: HalfEdgeKey::default(),
            prev: HalfEdgeKey::default(),
            cell: None,
            shift: [0, 0],
        };
        reuse_in_order(&mut self.vertices, &mut v, vertex);
        reuse_in_order(&mut self.halfedges, &mut h, halfedge);
        self.vacated = Vacated {
            vertices: v,
            halfedges: h,
        };
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Tissue {
    pub(crate) vertices: SlotMap<VertexKey, Vertex>,
    pub(crate) halfedges: SlotMap<HalfEdgeKey, HalfEdge>,
    pub(crate) cells: SlotMap<CellKey, Cell>,
    /// The periodic box (Lx, Ly); `None` for an ordinary tissue with free boundaries.
    pub(crate) periodic_box: Option<Vec2>,
    /// The slots vacated by removals, most recent last: the order in which the slotmaps will
    /// reuse them. Saved, so that a restored tissue reuses them in the same order as the live
    /// one (the slotmaps' own serialization keeps which slots are free, not that order).
    #[serde(default)]
    pub(crate) vacated: Vacated,
    /// Flat snapshot for the hot loops; cleared by every topology change. Not saved: it is
    /// compiled again from the slotmaps, deterministically.
    #[serde(skip)]
    mesh: OnceLock<Mesh>,
}
