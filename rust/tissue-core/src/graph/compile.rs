//! The flat [`Mesh`] compiled from the graph: the snapshot the hot loops run on, made here so
//! that the mesh module needs only the graph's keys ([`crate::keys`]), not the graph.

use std::sync::Arc;

use slotmap::SecondaryMap;

use crate::cell_params::CellParams;

use crate::mesh::{Mesh, Periodic};

use super::{CellKey, HalfEdgeKey, Shift, Tissue};

impl Mesh {
    /// The flat snapshot of `t`: dense indices in slotmap order, cells' vertex and edge lists,
    /// each vertex's edges, and a periodic tissue's box and image shifts.
    pub fn compile(t: &Tissue) -> Mesh {
        static COMPILED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        let mut m = Mesh {
            id: COMPILED.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            ..Mesh::default()
        };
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
        m.on_boundary = m
            .vertex_keys
            .iter()
            .map(|&v| t.outgoing(v).any(|h| t.halfedges[h].cell.is_none()))
            .collect();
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
        if let Some(l) = t.periodic_box() {
            let edge_shift: Vec<Shift> = m.edge_halfedges.iter().map(|&h| t.shift(h)).collect();
            let mut sign = Vec::with_capacity(m.cell_edges.len());
            for &c in &m.cell_keys {
                for h in t.cell_loop(c) {
                    let e = edge_of[h] as usize;
                    sign.push(if m.edge_halfedges[e] == h { 1.0 } else { -1.0 });
                }
            }
            let mut p = Periodic {
                box_len: l,
                edge_offset: Vec::new(),
                edge_shift,
                cell_edge_sign: sign,
            };
            p.set_box(l);
            m.periodic = Some(p);
        }
        m.cell_params = cell_param_table(t);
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
}

/// The per-cell parameters in dense cell order, `None` if no cell has any of its own.
pub(super) fn cell_param_table(t: &Tissue) -> Option<Arc<Vec<CellParams>>> {
    if t.cells.values().all(|c| c.params.is_unset()) {
        return None;
    }
    Some(Arc::new(t.cells.values().map(|c| c.params).collect()))
}
