//! The flat index snapshot the hot loops run on, compiled from the graph.
//!
//! Dense indices follow the slotmaps' slot order, so a tissue built from polygons keeps its
//! input order. Forces are assembled as a *gather*: each vertex sums the contributions of its
//! own corners, so no two threads write the same memory and the result is bitwise independent
//! of the thread count.

use slotmap::SecondaryMap;

use crate::graph::{CellKey, HalfEdgeKey, Tissue, VertexKey};

/// One corner of a cell at a vertex: the cell and the vertex's two neighbours along the cell's
/// counterclockwise loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Corner {
    pub cell: u32,
    pub prev: u32,
    pub next: u32,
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
    /// Corners of vertex `v`: `corners[corner_offsets[v]..corner_offsets[v+1]]`.
    pub corner_offsets: Vec<u32>,
    pub corners: Vec<Corner>,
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
}

impl Mesh {
    pub fn compile(t: &Tissue) -> Mesh {
        let mut m = Mesh::default();
        for (i, k) in t.vertices.keys().enumerate() {
            m.vertex_keys.push(k);
            m.vertex_index.insert(k, i as u32);
        }
        m.cell_offsets.push(0);
        for (i, k) in t.cells.keys().enumerate() {
            m.cell_keys.push(k);
            m.cell_index.insert(k, i as u32);
            for v in t.cell_vertices(k) {
                m.cell_vertices.push(m.vertex_index[v]);
            }
            m.cell_offsets.push(m.cell_vertices.len() as u32);
        }
        m.corner_offsets.push(0);
        m.on_boundary = vec![false; m.vertex_keys.len()];
        for (vi, &v) in m.vertex_keys.iter().enumerate() {
            for h in t.outgoing(v) {
                let he = &t.halfedges[h];
                match he.cell {
                    Some(c) => m.corners.push(Corner {
                        cell: m.cell_index[c],
                        prev: m.vertex_index[t.halfedges[he.prev].origin],
                        next: m.vertex_index[t.dest(h)],
                    }),
                    None => m.on_boundary[vi] = true,
                }
            }
            m.corner_offsets.push(m.corners.len() as u32);
        }
        let outside = m.cell_keys.len() as u32;
        let face = |c: Option<CellKey>, m: &Mesh| c.map_or(outside, |c| m.cell_index[c]);
        let mut edge_of: SecondaryMap<HalfEdgeKey, u32> = SecondaryMap::new();
        for (h, he) in t.halfedges.iter() {
            if h < he.twin {
                let e = m.edges.len() as u32;
                m.edges
                    .push([m.vertex_index[he.origin], m.vertex_index[t.dest(h)]]);
                m.edge_halfedges.push(h);
                m.edge_cells
                    .push([face(he.cell, &m), face(t.halfedges[he.twin].cell, &m)]);
                edge_of.insert(h, e);
                edge_of.insert(he.twin, e);
            }
        }
        for &c in &m.cell_keys {
            for h in t.cell_loop(c) {
                m.cell_edges.push(edge_of[h]);
            }
        }
        m.vertex_edge_offsets.push(0);
        for &v in &m.vertex_keys {
            for h in t.outgoing(v) {
                let e = edge_of[h];
                let end = u32::from(m.edge_halfedges[e as usize] != h);
                m.vertex_edges.push(e << 1 | end);
            }
            m.vertex_edge_offsets.push(m.vertex_edges.len() as u32);
        }
        m
    }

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
    #[inline]
    pub fn corners(&self, v: usize) -> &[Corner] {
        &self.corners[self.corner_offsets[v] as usize..self.corner_offsets[v + 1] as usize]
    }
}
