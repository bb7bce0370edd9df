//! Construction of a tissue from polygons (plain or periodic) and the validation of that input.

use std::collections::HashMap;

use slotmap::SlotMap;

use super::{shift_neg, Cell, HalfEdge, HalfEdgeKey, Shift, Tissue, Vertex, VertexKey};
use crate::cell_params::CellParams;
use crate::error::{invalid, Result};
use crate::geometry::{perimeter, signed_area, Vec2};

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

/// Largest cell area (A0) or perimeter (sqrt(A0)) accepted: squares of 1e100 summed over
/// billions of cells stay finite.
pub const MAX_CELL_SIZE: f64 = 1e100;

/// Largest coordinate magnitude accepted (sqrt(A0)): differences of coordinates, and so the
/// extent of the tissue, stay finite.
pub const MAX_COORDINATE: f64 = 1e150;

/// Distance below which two vertices count as coincident in validation (lengths in sqrt(A0)).
pub const COINCIDENT_TOL: f64 = 1e-9;

impl Tissue {
    /// Build a tissue from vertex positions and counterclockwise cells (lists of vertex
    /// indices), refusing anything that is not a valid planar tissue. Vertex and cell order are
    /// kept: dense index `i` of [`Tissue::mesh`] is input row `i`.
    pub fn from_polygons(vertices: &[Vec2], cells: &[Vec<i64>]) -> Result<Tissue> {
        Self::from_polygons_interruptible(vertices, cells, &mut || false)
    }

    /// [`Tissue::from_polygons`], polling `interrupt` during the planarity checks (seconds on
    /// a large input): [`CoreError::Interrupted`](crate::CoreError::Interrupted) when it
    /// returns true.
    pub fn from_polygons_interruptible(
        vertices: &[Vec2],
        cells: &[Vec<i64>],
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<Tissue> {
        validate_polygons(vertices, cells)?;
        let cells: Vec<Vec<usize>> = cells
            .iter()
            .map(|c| c.iter().map(|&i| i as usize).collect())
            .collect();
        let t = Self::build(vertices, &cells)?;
        t.check_cell_sizes()?;
        t.validate_geometry(interrupt)?;
        Ok(t)
    }

    /// Refuse cells whose area or perimeter exceeds [`MAX_CELL_SIZE`]: the energy squares
    /// them, and beyond that a sum over cells can overflow to inf.
    fn check_cell_sizes(&self) -> Result<()> {
        let mesh = self.mesh();
        let pos = self.positions();
        for c in 0..mesh.n_cells() {
            let pts = mesh.cell_polygon(c, &pos);
            let (a, p) = (signed_area(&pts).abs(), perimeter(&pts));
            if !(a <= MAX_CELL_SIZE && p <= MAX_CELL_SIZE) {
                return invalid(format!(
                    "cell {c} is too large (area {a:.3e}, perimeter {p:.3e}; at most \
                     {MAX_CELL_SIZE:.0e}): its energy would overflow"
                ));
            }
        }
        Ok(())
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
        t.check_cell_sizes()?;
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
                params: CellParams::default(),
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
            if total > 4 {
                return invalid(format!(
                    "vertex {vi} joins {total} edges; vertex-model junctions have degree 2 or 3, \
                     or 4 for a four-fold vertex (split it into tricellular vertices)"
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
                let (u, w) = (
                    self.edge_vector(h),
                    -self.edge_vector(self.halfedges[h].prev),
                );
                let ang = (u.x * w.y - u.y * w.x).atan2(u.dot(&w));
                sum += if ang < 0.0 {
                    ang + std::f64::consts::TAU
                } else {
                    ang
                };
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
            return invalid(format!(
                "vertex {i} has a non-finite coordinate ({}, {})",
                v.x, v.y
            ));
        }
        if v.x.abs().max(v.y.abs()) > MAX_COORDINATE {
            return invalid(format!(
                "vertex {i} is at ({:e}, {:e}), beyond {MAX_COORDINATE:e}: the tissue's \
                 geometry would overflow",
                v.x, v.y
            ));
        }
    }
    let nv = vertices.len() as i64;
    for (c, cell) in cells.iter().enumerate() {
        if cell.len() < 3 {
            return invalid(format!(
                "cell {c} has {} vertices; a cell needs at least 3",
                cell.len()
            ));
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
    // Coincident vertices, by a grid hash with bins of a few tolerances, counted from the
    // bounding box's corner. Far from the origin the bins grow with the extent (2^-40 of it,
    // still thousands of ulps), so the bin numbers stay far inside i64: a saturating cast
    // would put every vertex in one bin and make the check quadratic.
    let (lo, hi) = vertices.iter().fold(
        (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let h = (COINCIDENT_TOL * 4.0).max((hi - lo).max() * (-40f64).exp2());
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, v) in vertices.iter().enumerate() {
        let key = (
            ((v.x - lo.x) / h).floor() as i64,
            ((v.y - lo.y) / h).floor() as i64,
        );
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
