//! Invariants of a valid tissue ([`Tissue::check`], [`Tissue::check_topology`]) and the
//! connected pieces and boundary loops they are stated in.

use std::collections::HashMap;

use super::{shift_add, shift_neg, Tissue, VertexKey};
use crate::error::{CoreError, Result};
use crate::geometry::{signed_area, Vec2};

impl Tissue {
    /// Check every invariant of a valid tissue: [`Tissue::check_topology`] and positive cell
    /// areas (of the unwrapped polygons on a periodic tissue, whose areas must also sum to the
    /// box area). The first violation is returned as a [`CoreError::Topology`] that names it.
    pub fn check(&self) -> Result<()> {
        self.check_topology()?;
        let mesh = self.mesh();
        let pos = self.positions();
        let mut total = 0.0;
        for c in 0..mesh.n_cells() {
            let pts = mesh.cell_polygon(c, &pos);
            let a = signed_area(&pts);
            if !(a > 0.0) {
                return Err(CoreError::Topology(format!(
                    "cell {c} has non-positive area {a:.3e}"
                )));
            }
            total += a;
        }
        if let Some(l) = self.periodic_box {
            // The cells tile the torus exactly once (wrong image shifts change this sum).
            let box_area = l.x * l.y;
            if (total - box_area).abs() > 1e-9 * box_area {
                return Err(CoreError::Topology(format!(
                    "the cells' areas sum to {total:.12} but the periodic box has area \
                     {box_area:.12}: the image shifts are inconsistent"
                )));
            }
            return Ok(());
        }
        // With valid geometry, outer loops run clockwise: exactly one per piece.
        let topo = self.topology_summary();
        if topo.outer_loops != topo.pieces {
            return Err(CoreError::Topology(format!(
                "{} pieces but {} clockwise (outer) boundary loops",
                topo.pieces, topo.outer_loops
            )));
        }
        Ok(())
    }

    /// The combinatorial invariants: consistent adjacency, closed cell loops of >= 3 distinct
    /// vertices, vertex degree 2 or 3 (4 for a four-fold vertex, docs/topology.md) with a single fan, no pinch points, and the Euler
    /// characteristic V - E + F = pieces - holes. Image shifts: twins opposite, zero on a
    /// non-periodic tissue, summing to zero around every cell; a periodic tissue has no outside
    /// and V - E + F = 0 (a torus). Cheap enough to run after every topology change in tests
    /// and debug runs.
    pub fn check_topology(&self) -> Result<()> {
        let bad = |m: String| Err(CoreError::Topology(m));
        for (h, he) in self.halfedges.iter() {
            let Some(tw) = self.halfedges.get(he.twin) else {
                return bad(format!("half-edge {h:?} has a dangling twin"));
            };
            if tw.twin != h {
                return bad(format!("half-edge {h:?}: twin of twin is not itself"));
            }
            if tw.origin == he.origin {
                return bad(format!(
                    "half-edge {h:?} and its twin start at the same vertex"
                ));
            }
            if he.cell.is_none() && tw.cell.is_none() {
                return bad(format!("edge {h:?} has the outside on both sides"));
            }
            if tw.shift != shift_neg(he.shift) {
                return bad(format!(
                    "half-edge {h:?} has image shift {:?} but its twin {:?}",
                    he.shift, tw.shift
                ));
            }
            if self.periodic_box.is_none() && he.shift != [0, 0] {
                return bad(format!(
                    "half-edge {h:?} of a non-periodic tissue has shift {:?}",
                    he.shift
                ));
            }
            if self.periodic_box.is_some() && he.cell.is_none() {
                return bad(format!(
                    "half-edge {h:?} borders the outside, but a periodic tissue has no boundary"
                ));
            }
            let (Some(nx), Some(_)) = (self.halfedges.get(he.next), self.halfedges.get(he.prev))
            else {
                return bad(format!("half-edge {h:?} has a dangling next/prev"));
            };
            if self.halfedges[he.next].prev != h {
                return bad(format!("half-edge {h:?}: next.prev is not itself"));
            }
            if nx.origin != tw.origin {
                return bad(format!(
                    "half-edge {h:?}: next does not start where it ends"
                ));
            }
            if nx.cell != he.cell {
                return bad(format!("half-edge {h:?}: next belongs to another face"));
            }
            if !self.vertices.contains_key(he.origin) {
                return bad(format!("half-edge {h:?} starts at a removed vertex"));
            }
            if let Some(c) = he.cell {
                if !self.cells.contains_key(c) {
                    return bad(format!("half-edge {h:?} belongs to a removed cell"));
                }
            }
        }
        // The pointers the mesh compilation follows, before it follows them.
        for (v, vx) in self.vertices.iter() {
            if self.halfedges.get(vx.halfedge).map(|he| he.origin) != Some(v) {
                return bad(format!("vertex {v:?}: its half-edge does not leave it"));
            }
        }
        for (c, cell) in self.cells.iter() {
            if self.halfedges.get(cell.halfedge).map(|he| he.cell) != Some(Some(c)) {
                return bad(format!("cell {c:?}: its half-edge belongs to another face"));
            }
        }
        let mesh = self.mesh();
        for (ci, &c) in mesh.cell_keys.iter().enumerate() {
            let h0 = self.cells[c].halfedge;
            if self.halfedges[h0].cell != Some(c) {
                return bad(format!("cell {ci}: its half-edge belongs to another face"));
            }
            let vs: Vec<VertexKey> = self.cell_vertices(c).collect();
            if vs.len() < 3 {
                return bad(format!("cell {ci} has {} sides (< 3)", vs.len()));
            }
            let mut sorted = vs.clone();
            sorted.sort_unstable();
            sorted.dedup();
            if sorted.len() != vs.len() {
                return bad(format!("cell {ci} visits a vertex twice"));
            }
            let net = self
                .cell_loop(c)
                .fold([0, 0], |acc, h| shift_add(acc, self.halfedges[h].shift));
            if net != [0, 0] {
                return bad(format!(
                    "cell {ci}: its image shifts sum to {net:?}, so it does not close (it winds \
                     around the periodic box)"
                ));
            }
        }
        let mut outgoing_total: HashMap<VertexKey, usize> = HashMap::new();
        for he in self.halfedges.values() {
            *outgoing_total.entry(he.origin).or_default() += 1;
        }
        for (vi, &v) in mesh.vertex_keys.iter().enumerate() {
            let h = self.vertices[v].halfedge;
            if self.halfedges.get(h).map(|he| he.origin) != Some(v) {
                return bad(format!("vertex {vi}: its half-edge does not leave it"));
            }
            let deg = self.degree(v);
            if deg != outgoing_total.get(&v).copied().unwrap_or(0) {
                return bad(format!("vertex {vi}: its edges do not form a single fan"));
            }
            if deg < 2 {
                return bad(format!("vertex {vi} has degree {deg} (< 2)"));
            }
            if deg > 4 {
                return bad(format!("vertex {vi} has degree {deg} (> 4)"));
            }
            let outside = self
                .outgoing(v)
                .filter(|&h| self.halfedges[h].cell.is_none())
                .count();
            if outside > 1 {
                return bad(format!("vertex {vi} is a pinch point of the boundary"));
            }
        }
        let chi = self.n_vertices() as i64 - self.n_edges() as i64 + self.n_cells() as i64;
        if self.periodic_box.is_some() {
            // A torus: V - E + F = 0.
            if chi != 0 {
                return bad(format!(
                    "Euler characteristic V - E + F = {chi}, but a periodic tissue is a torus (0)"
                ));
            }
            return Ok(());
        }
        // Euler characteristic: V - E + F = pieces - holes, every piece having one outer loop.
        let topo = self.topology_summary();
        let loops = topo.outer_loops + topo.holes;
        if chi != 2 * topo.pieces as i64 - loops as i64 {
            return bad(format!(
                "Euler characteristic V - E + F = {chi} but pieces - holes = {} - {}",
                topo.pieces,
                loops as i64 - topo.pieces as i64
            ));
        }
        Ok(())
    }

    /// Connected-component label of every vertex (dense order), smallest vertex index first.
    pub fn components(&self) -> Vec<usize> {
        let mesh = self.mesh();
        let nv = mesh.n_vertices();
        let mut parent: Vec<usize> = (0..nv).collect();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        for e in &mesh.edges {
            let (a, b) = (
                find(&mut parent, e[0] as usize),
                find(&mut parent, e[1] as usize),
            );
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
        (0..nv).map(|i| find(&mut parent, i)).collect()
    }

    /// Connected pieces, and boundary loops split into outer ones (clockwise) and holes.
    pub fn topology_summary(&self) -> TopologySummary {
        let comp = self.components();
        let pieces = comp.iter().enumerate().filter(|&(i, &c)| i == c).count();
        let mut seen = std::collections::HashSet::new();
        let (mut outer, mut holes) = (0, 0);
        for (h, he) in self.halfedges.iter() {
            if he.cell.is_some() || seen.contains(&h) {
                continue;
            }
            let pts: Vec<Vec2> = self
                .face_loop(h)
                .map(|k| {
                    seen.insert(k);
                    self.vertices[self.halfedges[k].origin].pos
                })
                .collect();
            if signed_area(&pts) < 0.0 {
                outer += 1;
            } else {
                holes += 1;
            }
        }
        TopologySummary {
            pieces,
            outer_loops: outer,
            holes,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopologySummary {
    pub pieces: usize,
    pub outer_loops: usize,
    pub holes: usize,
}
