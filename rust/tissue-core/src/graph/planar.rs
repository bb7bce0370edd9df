//! Planarity: whether a tissue is embedded in the plane (no crossing edges, overlapping or
//! folded cells), as `from_polygons` requires of its input and `Scene::solve` of an equilibrium.
//!
//! A full check costs ~5 us per cell, as much as a fifth of a quasi-static loading step, and
//! most steps barely move the tissue. So a full check that passes leaves a certificate in the
//! mesh (the positions it checked and every vertex-edge pair closer than a reach rho), and a
//! later state of the same topology that it covers is planar without a full check. The
//! argument (docs/robustness.md, "Planarity"): move every vertex along the straight line from
//! the checked state to the new one. An embedding can stop being planar only through a contact,
//! a vertex touching an edge it is not an end of (a crossing, a fold at a vertex, a cell of
//! zero area and a vertex entering another cell all start with one). The distance from a vertex
//! v to a point of an edge changes along the line by at most the relative displacement of v and
//! the edge's ends, max(|D_v - D_a|, |D_v - D_b|), and for a pair farther than rho by at most
//! the diameter of the displacements' bounding box. A state is covered when every near pair's
//! relative displacement is below half its distance and that diameter below half of rho: no
//! contact on the way, so the same answer as the full check, whose result it never changes.

use std::sync::{Arc, Mutex};

use super::Tissue;
use crate::error::{invalid, CoreError, Result};
use crate::geometry::{
    point_in_polygon, segment_distance, segments_intersect, signed_area, Grid, Vec2,
};
use crate::mesh::Mesh;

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
        let mesh = self.mesh();
        let pos = self.positions();
        if mesh.planar.covers(mesh, &pos) {
            return Ok(());
        }
        let certificate = self.checked_geometry(&mut || false, true)?;
        mesh.planar.keep(certificate);
        Ok(())
    }

    /// [`Tissue::check_planar`]'s checks, polling `interrupt` every [`POLL_ITEMS`] items
    /// (a large input takes seconds): [`CoreError::Interrupted`] when it returns true.
    pub(super) fn validate_geometry(&self, interrupt: &mut dyn FnMut() -> bool) -> Result<()> {
        self.checked_geometry(interrupt, false).map(|_| ())
    }

    /// The checks of [`Tissue::validate_geometry`], and with `certify` the certificate of the
    /// state they passed.
    fn checked_geometry(
        &self,
        interrupt: &mut dyn FnMut() -> bool,
        certify: bool,
    ) -> Result<Option<PlanarCertificate>> {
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
        Ok(certify.then(|| PlanarCertificate::of(mesh, &pos, &grid, &edge_bins)))
    }
}

/// A state that passed the full planarity check: its positions, the reach rho and every
/// (vertex, edge not ending at it, distance) closer than rho (module doc).
#[derive(Debug)]
pub(crate) struct PlanarCertificate {
    reference: Vec<Vec2>,
    reach: f64,
    near: Vec<(u32, u32, f64)>,
}

impl PlanarCertificate {
    /// The certificate of `pos` (which passed the full check), from the check's grid of
    /// edges: rho is the grid's bin side, and the edges within rho of a vertex lie in the bins
    /// that the square of half-side rho about it touches.
    fn of(mesh: &Mesh, pos: &[Vec2], grid: &Grid, edge_bins: &crate::geometry::Buckets) -> Self {
        let reach = grid.side();
        let mut near = Vec::new();
        // The last vertex each edge was measured from: an edge in several bins counts once.
        let mut seen = vec![u32::MAX; mesh.edges.len()];
        let r = Vec2::repeat(reach);
        for (v, &p) in pos.iter().enumerate() {
            for &e in edge_bins.in_box(grid, p - r, p + r) {
                let [a, b] = mesh.edges[e as usize];
                if seen[e as usize] == v as u32 || a == v as u32 || b == v as u32 {
                    continue;
                }
                seen[e as usize] = v as u32;
                let d = segment_distance(p, pos[a as usize], pos[b as usize]);
                if d < reach {
                    near.push((v as u32, e, d));
                }
            }
        }
        Self {
            reference: pos.to_vec(),
            reach,
            near,
        }
    }

    /// Whether `pos` (same topology) is reached from the certified state without a contact.
    fn covers(&self, mesh: &Mesh, pos: &[Vec2]) -> bool {
        if pos.len() != self.reference.len() || pos.is_empty() {
            return false;
        }
        // Round-off: a difference of coordinates, a stored distance and a residual are each
        // off by at most a few ulps of the largest coordinate, `slack` generously (a state
        // translated by 2^57 rounds every vertex onto one point, and its displacements all
        // look equal). NaN fails every comparison: a non-finite state gets the full check.
        let scale = pos
            .iter()
            .chain(&self.reference)
            .map(|p| p.x.abs().max(p.y.abs()))
            .fold(0.0, f64::max);
        let slack = 16.0 * f64::EPSILON * scale;
        let moved = |i: u32| pos[i as usize] - self.reference[i as usize];
        scale.is_finite()
            && self.far_pairs_kept_apart(pos, slack)
            && self.near.iter().all(|&(v, e, d)| {
                let [a, b] = mesh.edges[e as usize];
                let dv = moved(v);
                (dv - moved(a)).norm().max((dv - moved(b)).norm()) + 2.0 * slack < 0.5 * d
            })
    }

    /// Whether every pair farther than rho stays farther than rho / 2. The displacements are
    /// split as D = M (x - c) + D_mean + r (least squares, c the centroid): a pair at distance
    /// d >= rho is at least (1 - |M|) d - diam(r) apart along the way, with |M| the spectral
    /// norm and diam(r) the diagonal of the residuals' bounding box, so |M| rho + diam(r) <
    /// rho / 2 is enough. A loading step's stretch is nearly all M, so a certificate outlives
    /// many steps of a long strip (any M gives a valid bound; M = 0 is the plain box test).
    fn far_pairs_kept_apart(&self, pos: &[Vec2], slack: f64) -> bool {
        let n = pos.len() as f64;
        let c = self.reference.iter().sum::<Vec2>() / n;
        let mean = pos
            .iter()
            .zip(&self.reference)
            .map(|(p, r)| p - r)
            .sum::<Vec2>()
            / n;
        let (mut sxx, mut sdx) = (
            nalgebra::Matrix2::<f64>::zeros(),
            nalgebra::Matrix2::<f64>::zeros(),
        );
        for (p, r) in pos.iter().zip(&self.reference) {
            let (x, d) = (r - c, p - r - mean);
            sxx += x * x.transpose();
            sdx += d * x.transpose();
        }
        let m = sxx
            .try_inverse()
            .map_or_else(nalgebra::Matrix2::zeros, |inv| sdx * inv);
        let (lo, hi) = pos.iter().zip(&self.reference).fold(
            (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY)),
            |(lo, hi), (p, r)| {
                let res = p - r - mean - m * (r - c);
                (lo.inf(&res), hi.sup(&res))
            },
        );
        // |M|_2 from the eigenvalues of M^T M (2 x 2).
        let mtm = m.transpose() * m;
        let (tr, det) = (mtm.trace(), mtm.determinant());
        let norm = (0.5 * (tr + (tr * tr - 4.0 * det).max(0.0).sqrt()))
            .max(0.0)
            .sqrt();
        norm * self.reach + (hi - lo).norm() + 4.0 * slack < 0.5 * self.reach
    }
}

/// The mesh's last planarity certificate (none after a topology change, which compiles a new
/// mesh). Shared by every reader of the mesh; a lock that a panic poisoned counts as empty.
#[derive(Default)]
pub(crate) struct PlanarMemo(Mutex<Option<Arc<PlanarCertificate>>>);

impl PlanarMemo {
    fn current(&self) -> Option<Arc<PlanarCertificate>> {
        self.0.lock().ok().and_then(|c| c.clone())
    }

    fn covers(&self, mesh: &Mesh, pos: &[Vec2]) -> bool {
        self.current().is_some_and(|c| c.covers(mesh, pos))
    }

    fn keep(&self, certificate: Option<PlanarCertificate>) {
        if let Ok(mut slot) = self.0.lock() {
            *slot = certificate.map(Arc::new);
        }
    }
}

impl Clone for PlanarMemo {
    fn clone(&self) -> Self {
        Self(Mutex::new(self.current()))
    }
}

impl std::fmt::Debug for PlanarMemo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.current().map(|c| c.near.len());
        f.debug_tuple("PlanarMemo").field(&n).finish()
    }
}

#[cfg(test)]
mod tests {
    use crate::builders::hexagonal_patch;
    use crate::geometry::Vec2;

    /// xorshift64*: a reproducible uniform in [-1, 1).
    fn uniform(state: &mut u64) -> f64 {
        *state ^= *state >> 12;
        *state ^= *state << 25;
        *state ^= *state >> 27;
        let bits = state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        bits as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Move `t` (certified) to `pos`; assert that the certified check gives the full check's
    /// verdict and never covers a folded state. Returns (covered, planar).
    fn verdicts(t: &mut crate::graph::Tissue, pos: &[Vec2], what: &str) -> (bool, bool) {
        t.set_positions(pos);
        let mesh = t.mesh();
        let covered = mesh.planar.covers(mesh, pos);
        let fast = t.check_planar().is_ok();
        let full = t.checked_geometry(&mut || false, false).is_ok();
        assert_eq!(fast, full, "{what}, covered {covered}");
        assert!(!covered || full, "{what}: a folded state was covered");
        (covered, full)
    }

    /// The certificate never changes an answer: moves of a checked tissue from round-off size
    /// to folding (all vertices jittered, stretched, or one vertex thrown across its
    /// neighbours) get the full check's verdict, and the small ones skip the full check.
    #[test]
    fn the_certificate_agrees_with_the_full_check() {
        let base = hexagonal_patch(6, 5).unwrap();
        let mut rng = 0x9e37_79b9_7f4a_7c15u64;
        let (mut covered, mut folded, mut covered_small) = (0, 0, 0);
        for trial in 0..700 {
            let mut t = base.clone();
            t.check_planar().unwrap();
            let size = [1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.3, 0.8][trial % 7];
            let stretch = 1.0 + 0.02 * uniform(&mut rng);
            let mut pos: Vec<Vec2> = t
                .positions()
                .iter()
                .map(|p| {
                    Vec2::new(p.x * stretch, p.y)
                        + size * Vec2::new(uniform(&mut rng), uniform(&mut rng))
                })
                .collect();
            if trial % 3 == 0 {
                let v = (uniform(&mut rng).abs() * pos.len() as f64) as usize % pos.len();
                pos[v] += 3.0 * size * Vec2::new(uniform(&mut rng), uniform(&mut rng));
            }
            let (is_covered, full) = verdicts(&mut t, &pos, &format!("trial {trial}: size {size}"));
            covered += usize::from(is_covered);
            covered_small += usize::from(is_covered && size <= 1e-3);
            folded += usize::from(!full);
        }
        // Both branches are exercised: most small moves are covered, many large ones fold.
        assert!(
            covered_small >= 150,
            "only {covered_small} small moves covered"
        );
        assert!(
            covered >= 150 && folded >= 50,
            "covered {covered}, folded {folded}"
        );
    }

    /// Where the bounding box of the moves is small but one vertex is pushed across an edge
    /// close to it (an end of a short new edge, kicked), only the near pairs stand between the
    /// certificate and a folded state: it still agrees with the full check.
    #[test]
    fn near_pairs_guard_a_short_edge() {
        let mut base = hexagonal_patch(6, 5).unwrap();
        let h = base
            .halfedges
            .keys()
            .find(|&h| {
                base.classify_edge(h, &|_| false) == Ok(crate::topology::TransitionKind::Bulk)
            })
            .unwrap();
        let v = base.halfedges[h].origin;
        base.transition(h, 0.05, &|_| false).unwrap();
        let i = base.mesh().vertex_index[v] as usize;
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let (mut covered, mut folded) = (0, 0);
        for trial in 0..600 {
            let mut t = base.clone();
            t.check_planar().unwrap();
            let size = [0.005, 0.02, 0.05, 0.1, 0.2][trial % 5];
            let mut pos = t.positions();
            pos[i] += size * Vec2::new(uniform(&mut rng), uniform(&mut rng));
            let (is_covered, full) = verdicts(&mut t, &pos, &format!("trial {trial}: size {size}"));
            covered += usize::from(is_covered);
            folded += usize::from(!full);
        }
        assert!(
            covered >= 100 && folded >= 30,
            "covered {covered}, folded {folded}"
        );
    }

    /// Two pieces far apart (a gap wider than the reach, so no near pair joins them), one
    /// moved rigidly onto the other: no near pair moves, only the bounding box of the moves
    /// tells the overlap from a small move.
    #[test]
    fn far_pieces_moved_onto_each_other_are_checked() {
        let patch = hexagonal_patch(3, 3).unwrap();
        let mesh = patch.mesh();
        let pos = patch.positions();
        let width = pos.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max)
            - pos.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
        let n = pos.len() as i64;
        let shift = Vec2::new(width + 4.0, 0.0);
        let vertices: Vec<Vec2> = pos
            .iter()
            .copied()
            .chain(pos.iter().map(|p| p + shift))
            .collect();
        let cells: Vec<Vec<i64>> = (0..mesh.n_cells())
            .map(|c| {
                mesh.cell(c)
                    .iter()
                    .map(|&v| i64::from(v))
                    .collect::<Vec<_>>()
            })
            .flat_map(|c: Vec<i64>| [c.clone(), c.iter().map(|v| v + n).collect()])
            .collect();
        let base = crate::graph::Tissue::from_polygons(&vertices, &cells).unwrap();
        let second: Vec<bool> = {
            let p = base.positions();
            p.iter().map(|q| q.x > width + 1.0).collect()
        };
        for (step, planar) in [(0.05, true), (width + 4.0, false), (width + 3.0, false)] {
            let mut t = base.clone();
            t.check_planar().unwrap();
            let pos: Vec<Vec2> = t
                .positions()
                .iter()
                .zip(&second)
                .map(|(p, &s)| if s { p - Vec2::new(step, 0.0) } else { *p })
                .collect();
            t.set_positions(&pos);
            assert_eq!(t.check_planar().is_ok(), planar, "moved by {step}");
        }
    }

    /// A uniform stretch is covered by the affine part of the far-pair bound, where the plain
    /// bounding box of the moves would not be (it spans 10 % of a ~7-wide patch).
    #[test]
    fn a_stretch_is_covered() {
        let mut t = hexagonal_patch(6, 5).unwrap();
        t.check_planar().unwrap();
        let pos: Vec<Vec2> = t
            .positions()
            .iter()
            .map(|p| Vec2::new(1.1 * p.x, p.y))
            .collect();
        let reach = t.mesh().planar.current().unwrap().reach;
        let spread = pos.iter().zip(t.positions()).map(|(p, q)| p.x - q.x);
        let (lo, hi) = spread.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), d| {
            (l.min(d), h.max(d))
        });
        assert!(
            hi - lo > 0.5 * reach,
            "the test needs a box wider than the plain bound"
        );
        t.set_positions(&pos);
        assert!(t.mesh().planar.covers(t.mesh(), &pos));
        assert!(t.check_planar().is_ok());
    }

    /// Far from the origin the displacements are rounded (review of session 12): a patch
    /// translated by 2^k collapses onto one point for k >= 57, and its differences to the
    /// checked state all look alike. The round-off slack sends those to the full check; huge
    /// and non-finite coordinates alike.
    #[test]
    fn rounded_displacements_are_not_trusted() {
        let base = hexagonal_patch(6, 5).unwrap();
        let shifts = (30..80).map(|k| Vec2::repeat(f64::from(k).exp2()));
        let odd = [1e300, f64::NAN, f64::INFINITY].map(|x| Vec2::new(x, 0.0));
        for shift in shifts.chain(odd) {
            let mut t = base.clone();
            t.check_planar().unwrap();
            let pos: Vec<Vec2> = t.positions().iter().map(|p| p + shift).collect();
            verdicts(&mut t, &pos, &format!("translated by {shift:?}"));
        }
    }

    /// A topology change compiles a new mesh without the old certificate.
    #[test]
    fn a_new_topology_starts_without_a_certificate() {
        let mut t = hexagonal_patch(4, 4).unwrap();
        t.check_planar().unwrap();
        assert!(t.mesh().planar.covers(t.mesh(), &t.positions()));
        let h = t
            .halfedges
            .keys()
            .find(|&h| t.classify_edge(h, &|_| false) == Ok(crate::topology::TransitionKind::Bulk))
            .unwrap();
        t.transition(h, 0.1, &|_| false).unwrap();
        assert!(!t.mesh().planar.covers(t.mesh(), &t.positions()));
    }
}
