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

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::OnceLock;

use slotmap::{new_key_type, SlotMap};

use crate::error::{bad_param, invalid, CoreError, Result};
use crate::geometry::{point_in_polygon, segments_intersect, signed_area, Grid, Vec2};
use crate::mesh::Mesh;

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

/// A directed edge (origin, dest, image shift) and the number of its half-edge in cell order.
type DirectedEdge = ((u32, u32, Shift), u32);

/// The cell that corner (= inner half-edge) number `corner` belongs to, counting corners
/// cell by cell.
fn cell_of_corner<C: AsRef<[usize]>>(cells: &[C], corner: usize) -> usize {
    let mut end = 0;
    cells
        .iter()
        .position(|c| {
            end += c.as_ref().len();
            corner < end
        })
        .unwrap_or(cells.len())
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

    /// Build a periodic tissue on the box `box_len` = (Lx, Ly): corner `j` of cell `c` is vertex
    /// `cells[c][j]` in image `images[c][j]`, i.e. at `vertices[v] + images[c][j] * L`, and the
    /// unwrapped corners are counterclockwise. The cells must tile the torus exactly once: every
    /// edge is shared by two cells (with opposite shifts), the areas are positive and sum to
    /// Lx Ly, and the corners around each vertex sum to 2 pi. (Edge-crossing tests are for
    /// planar input only and are not run.)
    pub fn from_periodic_polygons(
        vertices: &[Vec2],
        cells: &[Vec<i64>],
        images: &[Vec<Shift>],
        box_len: Vec2,
    ) -> Result<Tissue> {
        if !(box_len.x.is_finite() && box_len.y.is_finite() && box_len.x > 0.0 && box_len.y > 0.0) {
            return invalid(format!(
                "the periodic box must be finite and positive, got ({}, {})",
                box_len.x, box_len.y
            ));
        }
        validate_polygons(vertices, cells)?;
        if images.len() != cells.len() {
            return invalid(format!(
                "{} cells but {} image lists",
                cells.len(),
                images.len()
            ));
        }
        for (c, (cell, img)) in cells.iter().zip(images).enumerate() {
            if cell.len() != img.len() {
                return invalid(format!(
                    "cell {c} has {} vertices but {} image shifts",
                    cell.len(),
                    img.len()
                ));
            }
        }
        let cells: Vec<Vec<usize>> = cells
            .iter()
            .map(|c| c.iter().map(|&i| i as usize).collect())
            .collect();
        let t = Self::build_impl(vertices, &cells, Some((images, box_len)))?;
        t.validate_periodic_geometry()?;
        Ok(t)
    }

    /// Build the half-edge structure from already index-checked polygons. Refuses edges used
    /// twice in one direction, pinch vertices and unused vertices (topological checks only).
    pub(crate) fn build<C: AsRef<[usize]>>(vertices: &[Vec2], cells: &[C]) -> Result<Tissue> {
        Self::build_impl(vertices, cells, None)
    }

    /// [`Tissue::build`], or with `periodic = (corner images, box)` the periodic version: a
    /// directed edge is then identified by its end vertices *and* its shift, and every
    /// half-edge must have a twin (a torus has no boundary).
    ///
    /// Twins are found by sorting one flat array of directed edges (a, b, shift, half-edge)
    /// and binary search rather than with hash maps: at 1e6 cells the maps alone were about
    /// 400 B per cell on top of the graph. Key allocation order is the same as it always was:
    /// vertices, then cells with their half-edges in input order, then the outside half-edges
    /// in (a, b, shift) order of their inner twins.
    pub(crate) fn build_impl<C: AsRef<[usize]>>(
        vertices: &[Vec2],
        cells: &[C],
        periodic: Option<(&[Vec<Shift>], Vec2)>,
    ) -> Result<Tissue> {
        let n_inner: usize = cells.iter().map(|c| c.as_ref().len()).sum();
        if vertices.len() >= u32::MAX as usize || n_inner >= u32::MAX as usize {
            return invalid(format!(
                "{} vertices and {n_inner} cell corners: at most {} of each are supported",
                vertices.len(),
                u32::MAX - 1
            ));
        }
        // Image shift of the half-edge leaving corner j of cell ci (n corners).
        let corner_shift = |ci: usize, j: usize, n: usize| -> Shift {
            match periodic {
                Some((img, _)) => {
                    let (ia, ib) = (img[ci][j], img[ci][(j + 1) % n]);
                    [ib[0] - ia[0], ib[1] - ia[1]]
                }
                None => [0, 0],
            }
        };
        // Directed edges in half-edge order (cell by cell), then sorted by (a, b, shift).
        let mut directed: Vec<DirectedEdge> = Vec::with_capacity(n_inner);
        for (ci, cell) in cells.iter().enumerate() {
            let cell = cell.as_ref();
            let n = cell.len();
            for j in 0..n {
                let shift = corner_shift(ci, j, n);
                let (a, b) = (cell[j] as u32, cell[(j + 1) % n] as u32);
                directed.push(((a, b, shift), directed.len() as u32));
            }
        }
        directed.sort_unstable();
        // The first repeat in half-edge order is the one the cell-by-cell scan would meet.
        let repeat = directed
            .windows(2)
            .filter(|w| w[0].0 == w[1].0)
            .map(|w| w[1])
            .min_by_key(|&(_, h)| h);
        if let Some(((a, b, _), h)) = repeat {
            let ci = cell_of_corner(cells, h as usize);
            return invalid(format!(
                "edge {a}->{b} is used twice in the same direction (second time by cell \
                 {ci}): two cells overlap or one of them is clockwise"
            ));
        }
        // Twins; a missing twin is a boundary half-edge on the outside. Half-edge numbers:
        // inner ones 0..n_inner in cell order, outside ones after them in sorted order.
        const NONE: u32 = u32::MAX;
        let mut twin = vec![NONE; n_inner];
        let mut boundary_from = vec![NONE; vertices.len()]; // outside half-edge leaving a vertex
        let mut outs: Vec<[u32; 3]> = Vec::new(); // (inner twin, origin b, dest a) of each outside one
        for &((a, b, s), h) in &directed {
            let key = (b, a, shift_neg(s));
            if let Ok(i) = directed.binary_search_by(|(k, _)| k.cmp(&key)) {
                twin[h as usize] = directed[i].1;
                continue;
            }
            if periodic.is_some() {
                return invalid(format!(
                    "edge {a}->{b} (image shift {s:?}) has no twin: a periodic tissue must cover \
                     the torus, every edge shared by two cells with opposite shifts"
                ));
            }
            let out = (n_inner + outs.len()) as u32;
            twin[h as usize] = out;
            outs.push([h, b, a]);
            if std::mem::replace(&mut boundary_from[b as usize], out) != NONE {
                return invalid(format!(
                    "vertex {b} is a pinch point: the tissue touches itself there (two \
                     boundary arcs meet at one vertex)"
                ));
            }
        }
        drop(directed);
        // Link boundary loops: the outside half-edge b->a continues with the one leaving a.
        let mut out_next = Vec::with_capacity(outs.len());
        for &[_, _, a] in &outs {
            match boundary_from[a as usize] {
                NONE => return invalid(format!("the boundary does not close at vertex {a}")),
                next => out_next.push(next),
            }
        }
        drop(boundary_from);

        let mut t = Tissue {
            vertices: SlotMap::with_capacity_and_key(vertices.len()),
            halfedges: SlotMap::with_capacity_and_key(n_inner + outs.len()),
            cells: SlotMap::with_capacity_and_key(cells.len()),
            periodic_box: periodic.map(|p| p.1),
            ..Default::default()
        };
        let vkeys: Vec<VertexKey> = vertices
            .iter()
            .map(|&pos| {
                t.vertices.insert(Vertex {
                    pos,
                    halfedge: HalfEdgeKey::default(),
                })
            })
            .collect();
        // Insert every half-edge first (links unset), then link them through `hkeys`.
        let mut hkeys: Vec<HalfEdgeKey> = Vec::with_capacity(n_inner + outs.len());
        let mut degree = vec![0u32; vertices.len()]; // half-edges leaving each vertex
        for (ci, cell) in cells.iter().enumerate() {
            let cell = cell.as_ref();
            let ckey = t.cells.insert(Cell {
                halfedge: HalfEdgeKey::default(),
            });
            let n = cell.len();
            for j in 0..n {
                let shift = corner_shift(ci, j, n);
                let h = t.halfedges.insert(HalfEdge {
                    origin: vkeys[cell[j]],
                    twin: HalfEdgeKey::default(),
                    next: HalfEdgeKey::default(),
                    prev: HalfEdgeKey::default(),
                    cell: Some(ckey),
                    shift,
                });
                t.vertices[vkeys[cell[j]]].halfedge = h;
                degree[cell[j]] += 1;
                hkeys.push(h);
            }
            t.cells[ckey].halfedge = hkeys[hkeys.len() - n];
        }
        for &[inner, b, _] in &outs {
            let h = t.halfedges.insert(HalfEdge {
                origin: vkeys[b as usize],
                twin: hkeys[inner as usize],
                next: HalfEdgeKey::default(),
                prev: HalfEdgeKey::default(),
                cell: None,
                shift: [0, 0],
            });
            degree[b as usize] += 1;
            hkeys.push(h);
        }
        let mut lo = 0;
        for cell in cells {
            let n = cell.as_ref().len();
            for j in 0..n {
                let h = hkeys[lo + j];
                let he = &mut t.halfedges[h];
                he.next = hkeys[lo + (j + 1) % n];
                he.prev = hkeys[lo + (j + n - 1) % n];
                he.twin = hkeys[twin[lo + j] as usize];
            }
            lo += n;
        }
        for (k, &next) in out_next.iter().enumerate() {
            let (out, next) = (hkeys[n_inner + k], hkeys[next as usize]);
            t.halfedges[out].next = next;
            t.halfedges[next].prev = out;
        }
        drop((hkeys, twin, out_next));
        if let Some(i) =
            (0..vkeys.len()).find(|&i| t.vertices[vkeys[i]].halfedge == HalfEdgeKey::default())
        {
            return invalid(format!("vertex {i} belongs to no cell"));
        }
        // Every vertex's half-edges must form one fan (a manifold neighbourhood).
        for (vi, (&vk, &total)) in vkeys.iter().zip(&degree).enumerate() {
            if total > 3 {
                return invalid(format!(
                    "vertex {vi} joins {total} edges; vertex-model junctions have degree 2 or 3 \
                     (split it into tricellular vertices)"
                ));
            }
            if t.outgoing(vk).count() != total as usize {
                return invalid(format!(
                    "vertex {vi} joins cells that do not form one fan around it (the tissue \
                     touches itself at this vertex)"
                ));
            }
        }
        Ok(t)
    }

    /// Whether the tissue is embedded in the plane: positive areas, simple cells, no overlaps
    /// between cells, fans that wind once around interior vertices (what `from_polygons`
    /// requires of its input). The energy does not see overlaps, so a run can converge onto a
    /// folded state; this finds it (spatial hash of the edges, about 1 us per cell). A no-op
    /// on a periodic tissue, whose embedding is checked by [`Tissue::check`].
    pub fn check_planar(&self) -> Result<()> {
        if self.periodic_box.is_some() {
            return Ok(());
        }
        self.validate_geometry()
    }

    fn validate_geometry(&self) -> Result<()> {
        let mesh = self.mesh();
        let pos = self.positions();
        let n_cells = mesh.n_cells();
        let corners = |c: usize| mesh.cell(c).iter().map(|&v| pos[v as usize]);
        // Spatial hash of edges and of cell bounding boxes, as sorted flat (bin, id) lists:
        // no per-bin allocation, and a deterministic order.
        let edges = &mesh.edges;
        let mean_len = edges
            .iter()
            .map(|e| (pos[e[1] as usize] - pos[e[0] as usize]).norm())
            .sum::<f64>()
            / edges.len().max(1) as f64;
        let grid = Grid::around(&pos, mean_len);
        let edge_bins = grid.bucket(edges.iter().map(|e| {
            let (p, q) = (pos[e[0] as usize], pos[e[1] as usize]);
            (p.inf(&q), p.sup(&q))
        }));
        for b in 0..grid.len() {
            let group = edge_bins.items(b);
            for (i, &ei) in group.iter().enumerate() {
                for &fi in &group[i + 1..] {
                    let (e, f) = (edges[ei as usize], edges[fi as usize]);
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
        let polys: Vec<Vec<Vec2>> = (0..n_cells).map(|c| corners(c).collect()).collect();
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
        let mut angle_sum = vec![0.0; mesh.n_vertices()];
        for c in 0..n_cells {
            let vs = mesh.cell(c);
            let n = vs.len();
            for i in 0..n {
                let (p, v, nx) = (vs[(i + n - 1) % n] as usize, vs[i] as usize, vs[(i + 1) % n] as usize);
                let (u, w) = (pos[nx] - pos[v], pos[p] - pos[v]);
                let ang = (u.x * w.y - u.y * w.x).atan2(u.dot(&w));
                angle_sum[v] += if ang < 0.0 { ang + std::f64::consts::TAU } else { ang };
            }
        }
        for (v, &sum) in angle_sum.iter().enumerate() {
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
        let cell_bins = grid.bucket(polys.iter().map(|pts| {
            pts.iter().fold((pts[0], pts[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)))
        }));
        for (v, &p) in pos.iter().enumerate() {
            for &c in cell_bins.items(grid.bin(p)) {
                if mesh.cell(c as usize).contains(&(v as u32)) {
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
                return Err(CoreError::Topology(format!("cell {c} has non-positive area {a:.3e}")));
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
    /// vertices, vertex degree 2 or 3 with a single fan, no pinch points, and the Euler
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
                return bad(format!("half-edge {h:?} and its twin start at the same vertex"));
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
                return bad(format!("half-edge {h:?} of a non-periodic tissue has shift {:?}", he.shift));
            }
            if self.periodic_box.is_some() && he.cell.is_none() {
                return bad(format!("half-edge {h:?} borders the outside, but a periodic tissue has no boundary"));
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
            let net = self.cell_loop(c).fold([0, 0], |acc, h| shift_add(acc, self.halfedges[h].shift));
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

// --------------------------------------------------------------------------------------------
// Periodic tissues
// --------------------------------------------------------------------------------------------

impl Tissue {
    /// The periodic box (Lx, Ly), or `None` for a tissue with free boundaries.
    #[inline]
    pub fn periodic_box(&self) -> Option<Vec2> {
        self.periodic_box
    }

    /// Image shift S of a half-edge (dest image - origin image); [0, 0] if not periodic.
    #[inline]
    pub fn shift(&self, h: HalfEdgeKey) -> Shift {
        self.halfedges[h].shift
    }

    /// The vector of half-edge `h`: r_dest - r_origin (+ S L on a periodic tissue).
    pub fn edge_vector(&self, h: HalfEdgeKey) -> Vec2 {
        let he = &self.halfedges[h];
        let d = self.vertices[self.dest(h)].pos - self.vertices[he.origin].pos;
        match self.periodic_box {
            Some(l) => d + shift_offset(he.shift, l),
            None => d,
        }
    }

    /// Change the periodic box to `box_len`. With `affine`, every vertex moves with the box
    /// (fixed scaled coordinates r / L), so every edge vector is stretched componentwise by
    /// L_new / L_old; otherwise positions stay and only the wrapped edges change.
    pub fn set_box(&mut self, box_len: Vec2, affine: bool) -> Result<()> {
        let Some(old) = self.periodic_box else {
            return bad_param("set_box: the tissue is not periodic");
        };
        if !(box_len.x.is_finite() && box_len.y.is_finite() && box_len.x > 0.0 && box_len.y > 0.0) {
            return bad_param(format!(
                "the periodic box must be finite and positive, got ({}, {})",
                box_len.x, box_len.y
            ));
        }
        if affine {
            let (fx, fy) = (box_len.x / old.x, box_len.y / old.y);
            for v in self.vertices.values_mut() {
                v.pos = Vec2::new(v.pos.x * fx, v.pos.y * fy);
            }
        }
        self.periodic_box = Some(box_len);
        if let Some(m) = self.mesh.get_mut() {
            m.set_box(box_len);
        }
        Ok(())
    }

    /// Re-choose the image of every vertex (r -> r + n L, shifts adjusted so no edge vector
    /// changes) so that the edges of a minimum spanning tree by length, and hence all short
    /// edges, have shift zero; the first vertex is wrapped into the box. Code that measures an
    /// edge as r_dest - r_origin is then right for every edge shorter than the shortest
    /// non-contractible cycle's longest edge. No-op for a non-periodic tissue.
    pub fn rebase_images(&mut self) {
        let Some(l) = self.periodic_box else { return };
        let mesh = self.mesh();
        let pos = self.positions();
        let nv = mesh.n_vertices();
        let mut order: Vec<(f64, usize)> = (0..mesh.edges.len())
            .map(|e| (mesh.edge_vector(e, &pos).norm(), e))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut parent: Vec<usize> = (0..nv).collect();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        // Tree adjacency: (neighbour, shift from this vertex to it).
        let mut adj: Vec<Vec<(usize, Shift)>> = vec![Vec::new(); nv];
        for &(_, e) in &order {
            let [a, b] = mesh.edges[e];
            let (a, b) = (a as usize, b as usize);
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra == rb {
                continue;
            }
            parent[ra.max(rb)] = ra.min(rb);
            let s = self.halfedges[mesh.edge_halfedges[e]].shift;
            adj[a].push((b, s));
            adj[b].push((a, shift_neg(s)));
        }
        // Integer images along the tree: n_b = n_a + S(a->b).
        let mut img: Vec<Option<Shift>> = vec![None; nv];
        let p0 = pos[0];
        let root = [-(p0.x / l.x).floor() as i32, -(p0.y / l.y).floor() as i32];
        for start in 0..nv {
            if img[start].is_some() {
                continue;
            }
            img[start] = Some(if start == 0 { root } else { [0, 0] });
            let mut stack = vec![start];
            while let Some(a) = stack.pop() {
                let na = img[a].expect("visited");
                for &(b, s) in &adj[a] {
                    if img[b].is_none() {
                        img[b] = Some(shift_add(na, s));
                        stack.push(b);
                    }
                }
            }
        }
        let keys = mesh.vertex_keys.clone();
        let index = mesh.vertex_index.clone();
        for (i, k) in keys.iter().enumerate() {
            let n = img[i].expect("every vertex visited");
            if n != [0, 0] {
                self.vertices[*k].pos += shift_offset(n, l);
            }
        }
        // S'(a->b) = S + n_a - n_b, exact in integers.
        let shifts: Vec<(HalfEdgeKey, Shift)> = self
            .halfedges
            .iter()
            .map(|(h, he)| {
                let na = img[index[he.origin] as usize].expect("visited");
                let nb = img[index[self.dest(h)] as usize].expect("visited");
                (h, [he.shift[0] + na[0] - nb[0], he.shift[1] + na[1] - nb[1]])
            })
            .collect();
        for (h, s) in shifts {
            self.halfedges[h].shift = s;
        }
        self.topology_changed();
    }

    /// Geometric validation of periodic input: positive unwrapped areas summing to the box
    /// area, and corners that sum to 2 pi around every vertex (no folds).
    fn validate_periodic_geometry(&self) -> Result<()> {
        let l = self.periodic_box.expect("periodic");
        let mesh = self.mesh();
        let pos = self.positions();
        let mut total = 0.0;
        for c in 0..mesh.n_cells() {
            let a = signed_area(&mesh.cell_polygon(c, &pos));
            if a <= 0.0 {
                return invalid(format!(
                    "cell {c} is clockwise or degenerate (signed area {a:.3e}); cells must be \
                     counterclockwise"
                ));
            }
            total += a;
        }
        if (total - l.x * l.y).abs() > 1e-9 * l.x * l.y {
            return invalid(format!(
                "the cells cover an area of {total:.9} but the box has area {:.9}: they do not \
                 tile the torus exactly once (wrong images, overlaps or gaps)",
                l.x * l.y
            ));
        }
        for (vi, &v) in mesh.vertex_keys.iter().enumerate() {
            let mut sum = 0.0;
            for h in self.outgoing(v) {
                let (u, w) = (self.edge_vector(h), -self.edge_vector(self.halfedges[h].prev));
                let ang = (u.x * w.y - u.y * w.x).atan2(u.dot(&w));
                sum += if ang < 0.0 { ang + std::f64::consts::TAU } else { ang };
            }
            if (sum - std::f64::consts::TAU).abs() > 1e-6 {
                return invalid(format!(
                    "cells around vertex {vi} overlap: their angles there sum to {sum:.4} rad \
                     (expected exactly 2 pi)"
                ));
            }
        }
        Ok(())
    }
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
