//! The tissue graph: vertices, half-edges and cells in slotmaps with stable keys.
//!
//! Each cell is a counterclockwise loop of half-edges. The outside of the tissue is explicit:
//! every edge has two half-edges, and a half-edge with `cell == None` belongs to the outside, so
//! free boundaries, holes and several disconnected pieces are all ordinary states of the graph.
//! Boundary half-edges run clockwise around each piece and counterclockwise around each hole.
//!
//! The graph is the source of truth. Hot loops run on a flat [`Mesh`] compiled from it, which
//! is rebuilt only when the topology changes (see [`Tissue::mesh`]).

use std::collections::HashMap;
use std::sync::OnceLock;

use slotmap::{new_key_type, SlotMap};

use crate::error::{invalid, CoreError, Result};
use crate::geometry::{point_in_polygon, segments_intersect, signed_area, Vec2};
use crate::mesh::Mesh;

new_key_type! {
    pub struct VertexKey;
    pub struct HalfEdgeKey;
    pub struct CellKey;
}

#[derive(Debug, Clone)]
pub struct Vertex {
    pub pos: Vec2,
    /// Any half-edge leaving this vertex.
    pub halfedge: HalfEdgeKey,
}

#[derive(Debug, Clone)]
pub struct HalfEdge {
    pub origin: VertexKey,
    pub twin: HalfEdgeKey,
    pub next: HalfEdgeKey,
    pub prev: HalfEdgeKey,
    /// The cell on this half-edge's left; `None` is the outside of the tissue.
    pub cell: Option<CellKey>,
}

#[derive(Debug, Clone)]
pub struct Cell {
    /// Any half-edge of the cell's loop.
    pub halfedge: HalfEdgeKey,
}

#[derive(Debug, Clone, Default)]
pub struct Tissue {
    pub(crate) vertices: SlotMap<VertexKey, Vertex>,
    pub(crate) halfedges: SlotMap<HalfEdgeKey, HalfEdge>,
    pub(crate) cells: SlotMap<CellKey, Cell>,
    /// Flat snapshot for the hot loops; cleared by every topology change.
    mesh: OnceLock<Mesh>,
}

/// Distance below which two vertices count as coincident in validation (lengths in sqrt(A0)).
pub const COINCIDENT_TOL: f64 = 1e-9;

impl Tissue {
    // ----------------------------------------------------------------------------------------
    // Construction
    // ----------------------------------------------------------------------------------------

    /// Build a tissue from vertex positions and counterclockwise cells (lists of vertex
    /// indices), refusing anything that is not a valid planar tissue. Vertex and cell order are
    /// kept: dense index `i` of [`Tissue::mesh`] is input row `i`.
    pub fn from_polygons(vertices: &[Vec2], cells: &[Vec<i64>]) -> Result<Tissue> {
        validate_polygons(vertices, cells)?;
        let cells: Vec<Vec<usize>> = cells
            .iter()
            .map(|c| c.iter().map(|&i| i as usize).collect())
            .collect();
        let t = Self::build(vertices, &cells)?;
        t.validate_geometry()?;
        Ok(t)
    }

    /// Build the half-edge structure from already index-checked polygons. Refuses edges used
    /// twice in one direction, pinch vertices and unused vertices (topological checks only).
    pub(crate) fn build(vertices: &[Vec2], cells: &[Vec<usize>]) -> Result<Tissue> {
        let mut t = Tissue::default();
        let vkeys: Vec<VertexKey> = vertices
            .iter()
            .map(|&pos| {
                t.vertices.insert(Vertex {
                    pos,
                    halfedge: HalfEdgeKey::default(),
                })
            })
            .collect();
        let mut directed: HashMap<(usize, usize), HalfEdgeKey> = HashMap::new();
        for (ci, cell) in cells.iter().enumerate() {
            let ckey = t.cells.insert(Cell {
                halfedge: HalfEdgeKey::default(),
            });
            let n = cell.len();
            let mut loop_keys = Vec::with_capacity(n);
            for j in 0..n {
                let (a, b) = (cell[j], cell[(j + 1) % n]);
                if directed.contains_key(&(a, b)) {
                    return invalid(format!(
                        "edge {a}->{b} is used twice in the same direction (second time by cell \
                         {ci}): two cells overlap or one of them is clockwise"
                    ));
                }
                let h = t.halfedges.insert(HalfEdge {
                    origin: vkeys[a],
                    twin: HalfEdgeKey::default(),
                    next: HalfEdgeKey::default(),
                    prev: HalfEdgeKey::default(),
                    cell: Some(ckey),
                });
                directed.insert((a, b), h);
                t.vertices[vkeys[a]].halfedge = h;
                loop_keys.push(h);
            }
            for j in 0..n {
                let h = loop_keys[j];
                t.halfedges[h].next = loop_keys[(j + 1) % n];
                t.halfedges[h].prev = loop_keys[(j + n - 1) % n];
            }
            t.cells[ckey].halfedge = loop_keys[0];
        }
        // Twins; a missing twin is a boundary half-edge on the outside.
        let mut pairs: Vec<((usize, usize), HalfEdgeKey)> =
            directed.iter().map(|(&k, &h)| (k, h)).collect();
        pairs.sort_unstable_by_key(|&(k, _)| k); // deterministic key allocation
        let mut boundary_from: HashMap<usize, HalfEdgeKey> = HashMap::new();
        let mut outs: Vec<(HalfEdgeKey, usize)> = Vec::new(); // (outside half-edge, its dest)
        for &((a, b), h) in &pairs {
            if let Some(&tw) = directed.get(&(b, a)) {
                t.halfedges[h].twin = tw;
                continue;
            }
            let out = t.halfedges.insert(HalfEdge {
                origin: vkeys[b],
                twin: h,
                next: HalfEdgeKey::default(),
                prev: HalfEdgeKey::default(),
                cell: None,
            });
            t.halfedges[h].twin = out;
            outs.push((out, a));
            if boundary_from.insert(b, out).is_some() {
                return invalid(format!(
                    "vertex {b} is a pinch point: the tissue touches itself there (two \
                     boundary arcs meet at one vertex)"
                ));
            }
        }
        // Link boundary loops: the outside half-edge b->a continues with the one leaving a.
        for &(out, a) in &outs {
            let Some(&next) = boundary_from.get(&a) else {
                return invalid(format!("the boundary does not close at vertex {a}"));
            };
            t.halfedges[out].next = next;
            t.halfedges[next].prev = out;
        }
        if let Some(i) = (0..vkeys.len()).find(|&i| t.vertices[vkeys[i]].halfedge == HalfEdgeKey::default()) {
            return invalid(format!("vertex {i} belongs to no cell"));
        }
        // Every vertex's half-edges must form one fan (a manifold neighbourhood).
        let mut total: HashMap<VertexKey, usize> = HashMap::new();
        for he in t.halfedges.values() {
            *total.entry(he.origin).or_default() += 1;
        }
        for (vi, &vk) in vkeys.iter().enumerate() {
            if total[&vk] > 3 {
                return invalid(format!(
                    "vertex {vi} joins {} edges; vertex-model junctions have degree 2 or 3 \
                     (split it into tricellular vertices)",
                    total[&vk]
                ));
            }
            if t.outgoing(vk).count() != total[&vk] {
                return invalid(format!(
                    "vertex {vi} joins cells that do not form one fan around it (the tissue \
                     touches itself at this vertex)"
                ));
            }
        }
        Ok(t)
    }

    /// Geometric validation after the topology is built: positive areas, simple cells, no
    /// overlaps between cells, fans that wind once around interior vertices.
    fn validate_geometry(&self) -> Result<()> {
        let mesh = self.mesh();
        let pos = self.positions();
        let n_cells = mesh.n_cells();
        let mut polys: Vec<Vec<Vec2>> = Vec::with_capacity(n_cells);
        for c in 0..n_cells {
            let pts: Vec<Vec2> = mesh.cell(c).iter().map(|&v| pos[v as usize]).collect();
            polys.push(pts);
        }
        // Spatial hash of edges and of cell bounding boxes.
        let edges = &mesh.edges;
        let mean_len = edges
            .iter()
            .map(|e| (pos[e[1] as usize] - pos[e[0] as usize]).norm())
            .sum::<f64>()
            / edges.len().max(1) as f64;
        let h = (2.0 * mean_len).max(1e-6);
        let bin = |p: Vec2| ((p.x / h).floor() as i64, (p.y / h).floor() as i64);
        let mut edge_bins: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (ei, e) in edges.iter().enumerate() {
            let (p, q) = (pos[e[0] as usize], pos[e[1] as usize]);
            let (lo, hi) = (bin(p.inf(&q)), bin(p.sup(&q)));
            for bx in lo.0..=hi.0 {
                for by in lo.1..=hi.1 {
                    edge_bins.entry((bx, by)).or_default().push(ei as u32);
                }
            }
        }
        let mut bins: Vec<_> = edge_bins.into_iter().collect();
        bins.sort_unstable_by_key(|(k, _)| *k);
        for (_, list) in &bins {
            for i in 0..list.len() {
                for j in (i + 1)..list.len() {
                    let (e, f) = (edges[list[i] as usize], edges[list[j] as usize]);
                    if e[0] == f[0] || e[0] == f[1] || e[1] == f[0] || e[1] == f[1] {
                        continue;
                    }
                    let (p1, p2) = (pos[e[0] as usize], pos[e[1] as usize]);
                    let (q1, q2) = (pos[f[0] as usize], pos[f[1] as usize]);
                    if segments_intersect(p1, p2, q1, q2) {
                        return invalid(format!(
                            "edges {}-{} and {}-{} intersect: a cell is self-intersecting or two \
                             cells overlap",
                            e[0], e[1], f[0], f[1]
                        ));
                    }
                }
            }
        }
        for (c, pts) in polys.iter().enumerate() {
            let a = signed_area(pts);
            if a <= 0.0 {
                return invalid(format!(
                    "cell {c} is clockwise or degenerate (signed area {a:.3e}); cells must be \
                     counterclockwise"
                ));
            }
        }
        // Interior vertices: the cell angles around them must sum to 2 pi (a fan that winds
        // once). Edges meeting at a shared vertex are not tested for crossing above, so this
        // also catches cells folded over each other at a vertex.
        for v in 0..mesh.n_vertices() {
            let corners = mesh.corners(v);
            let mut sum = 0.0;
            for k in corners {
                let (p, c, n) = (pos[k.prev as usize], pos[v], pos[k.next as usize]);
                let (u, w) = (n - c, p - c);
                let ang = (u.x * w.y - u.y * w.x).atan2(u.dot(&w));
                sum += if ang < 0.0 { ang + std::f64::consts::TAU } else { ang };
            }
            let limit = std::f64::consts::TAU;
            let interior = !mesh.on_boundary[v];
            if (interior && (sum - limit).abs() > 1e-6) || (!interior && sum > limit + 1e-6) {
                return invalid(format!(
                    "cells around vertex {v} overlap: their angles there sum to {:.4} rad \
                     (expected {} 2 pi)",
                    sum,
                    if interior { "exactly" } else { "at most" }
                ));
            }
        }
        // A vertex strictly inside a cell it does not belong to: nested or overlapping cells
        // whose edges do not cross.
        let mut cell_bins: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (c, pts) in polys.iter().enumerate() {
            let (mut lo, mut hi) = (pts[0], pts[0]);
            for p in pts {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
            let (lo, hi) = (bin(lo), bin(hi));
            for bx in lo.0..=hi.0 {
                for by in lo.1..=hi.1 {
                    cell_bins.entry((bx, by)).or_default().push(c as u32);
                }
            }
        }
        for (v, &p) in pos.iter().enumerate() {
            if let Some(list) = cell_bins.get(&bin(p)) {
                for &c in list {
                    let cell = mesh.cell(c as usize);
                    if cell.contains(&(v as u32)) {
                        continue;
                    }
                    if point_in_polygon(p, &polys[c as usize]) {
                        return invalid(format!(
                            "vertex {v} lies inside or on cell {c} without belonging to it: \
                             cells overlap"
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    // ----------------------------------------------------------------------------------------
    // Navigation
    // ----------------------------------------------------------------------------------------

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
        self.outgoing(v)
            .any(|h| self.halfedges[h].cell.is_none() || self.halfedges[self.halfedges[h].twin].cell.is_none())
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

    // ----------------------------------------------------------------------------------------
    // Invariants
    // ----------------------------------------------------------------------------------------

    /// Check every invariant of a valid tissue: [`Tissue::check_topology`] and positive cell
    /// areas. The first violation is returned as a [`CoreError::Topology`] that names it.
    pub fn check(&self) -> Result<()> {
        self.check_topology()?;
        let mesh = self.mesh();
        let pos = self.positions();
        for c in 0..mesh.n_cells() {
            let pts: Vec<Vec2> = mesh.cell(c).iter().map(|&v| pos[v as usize]).collect();
            let a = signed_area(&pts);
            if !(a > 0.0) {
                return Err(CoreError::Topology(format!("cell {c} has non-positive area {a:.3e}")));
            }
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
    /// vertices, vertex degree 2 or 3 with a single fan, no pinch points, and the Euler
    /// characteristic V - E + F = pieces - holes. Cheap enough to run after every topology
    /// change in tests and debug runs.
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
                return bad(format!("half-edge {h:?} and its twin start at the same vertex"));
            }
            if he.cell.is_none() && tw.cell.is_none() {
                return bad(format!("edge {h:?} has the outside on both sides"));
            }
            let (Some(nx), Some(_)) = (self.halfedges.get(he.next), self.halfedges.get(he.prev))
            else {
                return bad(format!("half-edge {h:?} has a dangling next/prev"));
            };
            if self.halfedges[he.next].prev != h {
                return bad(format!("half-edge {h:?}: next.prev is not itself"));
            }
            if nx.origin != tw.origin {
                return bad(format!("half-edge {h:?}: next does not start where it ends"));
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
            if deg > 3 {
                return bad(format!("vertex {vi} has degree {deg} (> 3)"));
            }
            let outside = self
                .outgoing(v)
                .filter(|&h| self.halfedges[h].cell.is_none())
                .count();
            if outside > 1 {
                return bad(format!("vertex {vi} is a pinch point of the boundary"));
            }
        }
        // Euler characteristic: V - E + F = pieces - holes, every piece having one outer loop.
        let topo = self.topology_summary();
        let loops = topo.outer_loops + topo.holes;
        let chi = self.n_vertices() as i64 - self.n_edges() as i64 + self.n_cells() as i64;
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
            let (a, b) = (find(&mut parent, e[0] as usize), find(&mut parent, e[1] as usize));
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

/// Index-level checks that need no graph: finite coordinates, >= 3 distinct in-range indices
/// per cell, no coincident vertices.
fn validate_polygons(vertices: &[Vec2], cells: &[Vec<i64>]) -> Result<()> {
    if vertices.is_empty() {
        return invalid("the tissue has no vertices");
    }
    if cells.is_empty() {
        return invalid("the tissue has no cells");
    }
    for (i, v) in vertices.iter().enumerate() {
        if !(v.x.is_finite() && v.y.is_finite()) {
            return invalid(format!("vertex {i} has a non-finite coordinate ({}, {})", v.x, v.y));
        }
    }
    let nv = vertices.len() as i64;
    for (c, cell) in cells.iter().enumerate() {
        if cell.len() < 3 {
            return invalid(format!("cell {c} has {} vertices; a cell needs at least 3", cell.len()));
        }
        for &i in cell {
            if i < 0 {
                return invalid(format!("cell {c} has a negative vertex index {i}"));
            }
            if i >= nv {
                return invalid(format!(
                    "cell {c} has vertex index {i} out of range (there are {nv} vertices)"
                ));
            }
        }
        let mut s = cell.clone();
        s.sort_unstable();
        if let Some(w) = s.windows(2).find(|w| w[0] == w[1]) {
            return invalid(format!("cell {c} lists vertex {} more than once", w[0]));
        }
    }
    // Coincident vertices, by a grid hash with the tolerance as bin size.
    let h = COINCIDENT_TOL * 4.0;
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, v) in vertices.iter().enumerate() {
        let key = ((v.x / h).floor() as i64, (v.y / h).floor() as i64);
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(list) = grid.get(&(key.0 + dx, key.1 + dy)) {
                    for &j in list {
                        if (vertices[j] - v).norm() < COINCIDENT_TOL {
                            return invalid(format!(
                                "vertices {j} and {i} coincide (at ({}, {}))",
                                v.x, v.y
                            ));
                        }
                    }
                }
            }
        }
        grid.entry(key).or_default().push(i);
    }
    Ok(())
}
