//! The flat index snapshot the hot loops run on, compiled from the graph.
//!
//! Dense indices follow the slotmaps' slot order, so a tissue built from polygons keeps its
//! input order. Forces are assembled as a *gather*: each vertex sums the contributions of its
//! own edges, so no two threads write the same memory and the result is bitwise independent
//! of the thread count.
//!
//! A periodic tissue's mesh also carries [`Periodic`]: the box, each edge's image shift and
//! the orientation in which each cell uses its edges, so edge vectors and unwrapped cell
//! polygons can be formed without the graph.

use slotmap::SecondaryMap;

use std::sync::Arc;

use crate::cell_params::CellParams;
use crate::geometry::{centroid, Vec2};
use crate::keys::{shift_offset, CellKey, HalfEdgeKey, Shift, VertexKey};

/// The periodic part of a mesh (docs/periodic.md).
#[derive(Debug, Clone, Default)]
pub struct Periodic {
    /// The box (Lx, Ly).
    pub box_len: Vec2,
    /// Image shift of each edge as oriented in `Mesh::edges`.
    pub edge_shift: Vec<Shift>,
    /// S L of each edge, so the edge vector is `pos[dest] - pos[origin] + offset`.
    pub edge_offset: Vec<Vec2>,
    /// Per entry of `Mesh::cell_edges`: +1 if the cell runs along the edge as oriented in
    /// `Mesh::edges`, -1 if against it.
    pub cell_edge_sign: Vec<f64>,
}

#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub vertex_keys: Vec<VertexKey>,
    pub cell_keys: Vec<CellKey>,
    pub vertex_index: SecondaryMap<VertexKey, u32>,
    pub cell_index: SecondaryMap<CellKey, u32>,
    /// Cells as CSR: vertices of cell `c` are `cell_vertices[cell_offsets[c]..cell_offsets[c+1]]`.
    pub cell_offsets: Vec<u32>,
    pub cell_vertices: Vec<u32>,
    /// Each undirected edge once, as (origin, dest) of its lower-keyed half-edge.
    pub edges: Vec<[u32; 2]>,
    pub edge_halfedges: Vec<HalfEdgeKey>,
    /// (left, right) cell of each edge as oriented in `edges`; `n_cells()` stands for the
    /// outside, so per-cell arrays with one extra zero slot need no branch.
    pub edge_cells: Vec<[u32; 2]>,
    /// Edges of each cell (CSR, same offsets as `cell_vertices`): the edge leaving each vertex.
    pub cell_edges: Vec<u32>,
    /// Edges at each vertex (CSR): `edge << 1 | end`, end 0 = origin, 1 = dest.
    pub vertex_edge_offsets: Vec<u32>,
    pub vertex_edges: Vec<u32>,
    pub on_boundary: Vec<bool>,
    /// Box and image shifts of a periodic tissue; `None` otherwise.
    pub periodic: Option<Periodic>,
    /// Each cell's own parameters (dense cell order), `None` when no cell has any: then every
    /// evaluation takes the scalar model's code path (crate::cell_params).
    pub cell_params: Option<Arc<Vec<CellParams>>>,
    /// What the last full planarity check of this topology proved (graph::planar), so that a
    /// state close to it needs no full check.
    pub(crate) planar: crate::graph::PlanarMemo,
    /// Unique to each compilation (a clone keeps it: the same topology): what a cache of
    /// topology-only results is keyed on.
    pub(crate) id: u64,
}

impl Mesh {
    #[inline]
    pub fn n_vertices(&self) -> usize {
        self.vertex_keys.len()
    }
    #[inline]
    pub fn n_cells(&self) -> usize {
        self.cell_keys.len()
    }
    #[inline]
    pub fn cell(&self, c: usize) -> &[u32] {
        &self.cell_vertices[self.cell_offsets[c] as usize..self.cell_offsets[c + 1] as usize]
    }
    #[inline]
    pub fn cell_edge_list(&self, c: usize) -> &[u32] {
        &self.cell_edges[self.cell_offsets[c] as usize..self.cell_offsets[c + 1] as usize]
    }
    #[inline]
    pub fn vertex_edge_list(&self, v: usize) -> &[u32] {
        &self.vertex_edges
            [self.vertex_edge_offsets[v] as usize..self.vertex_edge_offsets[v + 1] as usize]
    }
    /// Vector of edge `e` as oriented in `edges` (with the image offset if periodic).
    #[inline]
    pub fn edge_vector(&self, e: usize, pos: &[Vec2]) -> Vec2 {
        let [a, b] = self.edges[e];
        let d = pos[b as usize] - pos[a as usize];
        match &self.periodic {
            Some(p) => d + p.edge_offset[e],
            None => d,
        }
    }

    /// Corner positions of cell `c`, counterclockwise. Periodic: the unwrapped polygon, from
    /// the stored position of its first vertex on by the cell's edge vectors.
    pub fn cell_polygon(&self, c: usize, pos: &[Vec2]) -> Vec<Vec2> {
        let vs = self.cell(c);
        let Some(p) = &self.periodic else {
            return vs.iter().map(|&v| pos[v as usize]).collect();
        };
        let (lo, hi) = (
            self.cell_offsets[c] as usize,
            self.cell_offsets[c + 1] as usize,
        );
        let mut out = Vec::with_capacity(hi - lo);
        let mut q = pos[vs[0] as usize];
        for k in lo..hi {
            out.push(q);
            q += p.cell_edge_sign[k] * self.edge_vector(self.cell_edges[k] as usize, pos);
        }
        out
    }

    /// Area centroid of every cell (dense order), of the unwrapped polygon on a periodic
    /// tissue (so it may lie outside the box); see [`centroid`].
    pub fn cell_centroids(&self, pos: &[Vec2]) -> Vec<Vec2> {
        (0..self.n_cells())
            .map(|c| centroid(&self.cell_polygon(c, pos)))
            .collect()
    }

    /// The per-cell parameter table, if any cell has its own parameters.
    #[inline]
    pub fn cell_param_table(&self) -> Option<&[CellParams]> {
        self.cell_params.as_deref().map(Vec::as_slice)
    }

    /// The periodic box, if any.
    #[inline]
    pub fn periodic_box(&self) -> Option<Vec2> {
        self.periodic.as_ref().map(|p| p.box_len)
    }

    /// Change the box of a periodic mesh (no-op otherwise).
    pub fn set_box(&mut self, l: Vec2) {
        if let Some(p) = &mut self.periodic {
            p.set_box(l);
        }
    }
}

impl Periodic {
    pub(crate) fn set_box(&mut self, l: Vec2) {
        self.box_len = l;
        self.edge_offset = self
            .edge_shift
            .iter()
            .map(|&s| shift_offset(s, l))
            .collect();
    }
}
