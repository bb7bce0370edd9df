//! Navigation of the graph (destinations, loops around cells and vertices, degrees), plain
//! accessors, the cached flat [`Mesh`] and vertex positions.

use std::sync::OnceLock;

use super::{CellKey, HalfEdge, HalfEdgeKey, Tissue, Vertex, VertexKey};
use crate::geometry::Vec2;
use crate::mesh::Mesh;

impl Tissue {
    #[inline]
    pub fn dest(&self, h: HalfEdgeKey) -> VertexKey {
        self.halfedges[self.halfedges[h].twin].origin
    }

    /// Half-edges leaving `v`, in clockwise order (twin, then next).
    pub fn outgoing(&self, v: VertexKey) -> impl Iterator<Item = HalfEdgeKey> + '_ {
        let start = self.vertices[v].halfedge;
        let mut cur = Some(start);
        let mut guard = 0usize;
        std::iter::from_fn(move || {
            let h = cur?;
            let nxt = self.halfedges[self.halfedges[h].twin].next;
            guard += 1;
            cur = if nxt == start || guard > 64 {
                None
            } else {
                Some(nxt)
            };
            Some(h)
        })
    }

    /// Half-edges of a cell's loop, counterclockwise.
    pub fn cell_loop(&self, c: CellKey) -> impl Iterator<Item = HalfEdgeKey> + '_ {
        self.face_loop(self.cells[c].halfedge)
    }

    /// The loop of half-edges that `start` belongs to (a cell or a boundary loop).
    pub fn face_loop(&self, start: HalfEdgeKey) -> impl Iterator<Item = HalfEdgeKey> + '_ {
        let mut cur = Some(start);
        let limit = self.halfedges.len() + 1;
        let mut guard = 0usize;
        std::iter::from_fn(move || {
            let h = cur?;
            let nxt = self.halfedges[h].next;
            guard += 1;
            cur = if nxt == start || guard > limit {
                None
            } else {
                Some(nxt)
            };
            Some(h)
        })
    }

    pub fn cell_vertices(&self, c: CellKey) -> impl Iterator<Item = VertexKey> + '_ {
        self.cell_loop(c).map(|h| self.halfedges[h].origin)
    }

    pub fn degree(&self, v: VertexKey) -> usize {
        self.outgoing(v).count()
    }

    pub fn is_boundary_vertex(&self, v: VertexKey) -> bool {
        self.outgoing(v).any(|h| {
            self.halfedges[h].cell.is_none()
                || self.halfedges[self.halfedges[h].twin].cell.is_none()
        })
    }

    pub fn n_vertices(&self) -> usize {
        self.vertices.len()
    }
    pub fn n_cells(&self) -> usize {
        self.cells.len()
    }
    pub fn n_edges(&self) -> usize {
        self.halfedges.len() / 2
    }

    pub fn vertex(&self, v: VertexKey) -> &Vertex {
        &self.vertices[v]
    }
    pub fn halfedge(&self, h: HalfEdgeKey) -> &HalfEdge {
        &self.halfedges[h]
    }
    pub fn vertex_keys(&self) -> impl Iterator<Item = VertexKey> + '_ {
        self.vertices.keys()
    }
    pub fn cell_keys(&self) -> impl Iterator<Item = CellKey> + '_ {
        self.cells.keys()
    }

    // ----------------------------------------------------------------------------------------
    // Positions and the flat snapshot
    // ----------------------------------------------------------------------------------------

    /// The compiled flat snapshot, built on first use after a topology change.
    pub fn mesh(&self) -> &Mesh {
        self.mesh.get_or_init(|| Mesh::compile(self))
    }

    /// Call after any change of connectivity.
    pub(crate) fn topology_changed(&mut self) {
        self.mesh = OnceLock::new();
    }

    /// Vertex positions in dense (mesh) order.
    pub fn positions(&self) -> Vec<Vec2> {
        self.mesh()
            .vertex_keys
            .iter()
            .map(|&k| self.vertices[k].pos)
            .collect()
    }

    /// Set all positions from dense (mesh) order.
    pub fn set_positions(&mut self, pos: &[Vec2]) {
        self.mesh();
        let mesh = self.mesh.get().expect("compiled just above");
        for (k, p) in mesh.vertex_keys.iter().zip(pos) {
            self.vertices[*k].pos = *p;
        }
    }

    pub fn set_position(&mut self, v: VertexKey, p: Vec2) {
        self.vertices[v].pos = p;
    }
}
