//! Planarity: whether a tissue is embedded in the plane (no crossing edges, overlapping or
//! folded cells), as `from_polygons` requires of its input and `Scene::solve` of an equilibrium.

use super::Tissue;
use crate::error::{invalid, CoreError, Result};
use crate::geometry::{point_in_polygon, segments_intersect, signed_area, Grid, Vec2};

/// Work units (pairs or point-in-cell tests) between two polls of the interrupt hook.
const POLL_ITEMS: usize = 1 << 18;

impl Tissue {
    /// Whether the tissue is embedded in the plane: positive areas, simple cells, no overlaps
    /// between cells, fans that wind once around interior vertices (what `from_polygons`
    /// requires of its input). The energy does not see overlaps, so a run can converge onto a
    /// folded state; this finds it (spatial hash of the edges, about 1 us per cell). A no-op
    /// on a periodic tissue, whose embedding is checked by [`Tissue::check`].
    pub fn check_planar(&self) -> Result<()> {
        if self.periodic_box.is_some() {
            return Ok(());
        }
        self.validate_geometry(&mut || false)
    }

    /// [`Tissue::check_planar`]'s checks, polling `interrupt` every [`POLL_ITEMS`] items
    /// (a large input takes seconds): [`CoreError::Interrupted`] when it returns true.
    pub(super) fn validate_geometry(&self, interrupt: &mut dyn FnMut() -> bool) -> Result<()> {
        let mut polled = 0usize;
        let mut tick = |n: usize| -> Result<()> {
            polled += n;
            if polled >= POLL_ITEMS {
                polled = 0;
                if interrupt() {
                    return Err(CoreError::Interrupted);
                }
            }
            Ok(())
        };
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
        let edge_boxes = edges.iter().map(|e| {
            let (p, q) = (pos[e[0] as usize], pos[e[1] as usize]);
            (p.inf(&q), p.sup(&q))
        });
        let grid = Grid::around(&pos, mean_len, edge_boxes.clone());
        let edge_bins = grid.bucket(edge_boxes);
        for group in edge_bins.groups() {
            tick(group.len() * group.len())?;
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
                let (p, v, nx) = (
                    vs[(i + n - 1) % n] as usize,
                    vs[i] as usize,
                    vs[(i + 1) % n] as usize,
                );
                let (u, w) = (pos[nx] - pos[v], pos[p] - pos[v]);
                let ang = (u.x * w.y - u.y * w.x).atan2(u.dot(&w));
                angle_sum[v] += if ang < 0.0 {
                    ang + std::f64::consts::TAU
                } else {
                    ang
                };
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
            pts.iter()
                .fold((pts[0], pts[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)))
        }));
        for (v, &p) in pos.iter().enumerate() {
            let candidates = cell_bins.at(&grid, p);
            tick(candidates.len() + 1)?;
            for &c in candidates {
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
}
