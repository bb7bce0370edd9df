//! The vertex-model energy, Eq (2), and its analytic vertex forces, Eq (3), with each cell's
//! own parameters where it has them (crate::cell_params: the scalar code path when no cell has).
//!
//! Units: energy in K_A A0^2, lengths in sqrt(A0), areas in A0. Forces are -grad E.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::cell_params::CellParams;
use crate::error::{bad_param, Result};
use crate::geometry::{perp, Vec2};
use crate::mesh::{Mesh, Periodic};

/// Parameters of Eq (2): e_i = 1/2 [(a_i - 1)^2 + kappa (p_i - chi)^2].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VertexModel {
    /// Rigidity ratio kappa = K_P / (K_A A0).
    pub kappa: f64,
    /// Shape index chi = P0 / sqrt(A0).
    pub chi: f64,
}

/// Meshes with at least this many edges (~3e4 cells) do not store edge lengths between the
/// passes of the force kernel (see `CellGeometry::update_with`).
const STORED_LENGTHS_MAX_EDGES: usize = 100_000;

/// Below this many items a rayon split costs more than it saves.
pub(crate) const PAR_MIN_LEN: usize = 4096;

impl VertexModel {
    pub fn new(kappa: f64, chi: f64) -> Result<Self> {
        if !kappa.is_finite() || kappa < 0.0 {
            return bad_param(format!("kappa must be finite and >= 0, got {kappa}"));
        }
        if !chi.is_finite() || chi < 0.0 {
            return bad_param(format!("chi must be finite and >= 0, got {chi}"));
        }
        Ok(Self { kappa, chi })
    }

    /// Cell energy, Eq (2).
    #[inline]
    pub fn cell_energy(&self, area: f64, perimeter: f64) -> f64 {
        0.5 * ((area - 1.0).powi(2) + self.kappa * (perimeter - self.chi).powi(2))
    }

    /// Total energy, summed in cell order so it is the same for any thread count.
    pub fn energy(&self, mesh: &Mesh, pos: &[Vec2]) -> f64 {
        let mut geo = CellGeometry::default();
        geo.update(mesh, pos);
        self.energy_of(&geo)
    }

    /// Total energy of cells whose areas and perimeters `geo` holds, summed in cell order,
    /// with the cells' own parameters of the mesh `geo` was last updated on.
    pub fn energy_of(&self, geo: &CellGeometry) -> f64 {
        let cells = geo.area.iter().zip(&geo.perimeter);
        match geo.params.as_deref() {
            None => cells.map(|(&a, &p)| self.cell_energy(a, p)).sum(),
            Some(params) => cells
                .zip(params)
                .map(|((&a, &p), q)| self.resolve(q).energy(a, p))
                .sum(),
        }
    }

    /// Each cell's energy (dense order), with its own parameters where it has them.
    pub fn cell_energies(&self, mesh: &Mesh, pos: &[Vec2]) -> Vec<f64> {
        let mut geo = CellGeometry::default();
        geo.update(mesh, pos);
        let params = mesh.cell_param_table();
        (0..mesh.n_cells())
            .map(|c| {
                self.cell_model(params, c)
                    .energy(geo.area[c], geo.perimeter[c])
            })
            .collect()
    }

    /// Forces F = -grad E into `out` (dense vertex order), Eq (3). `geo` is refreshed on the
    /// way and left holding every cell's area and perimeter.
    ///
    /// Edge form of the gradient: an edge a->b (unit u, vector d) between cells L (left) and R
    /// contributes -1/2 (P_L - P_R) perp(d) -/+ Lambda u at a / b, with P = a - 1 the cells'
    /// pressure and Lambda = T_L + T_R, T = kappa (p - chi), the edge's line tension.
    ///
    /// Four passes: edge lengths; cells (area, perimeter, P, T); edges again, storing each
    /// edge's two terms; then each vertex sums its own edges' terms in a fixed order, so the
    /// result is bitwise the same for any thread count.
    pub fn forces(&self, mesh: &Mesh, pos: &[Vec2], geo: &mut CellGeometry, out: &mut [Vec2]) {
        geo.update_with(mesh, pos, Some(self));
        let n = mesh.n_cells();
        geo.pressure[n] = 0.0; // the outside
        geo.tension[n] = 0.0;
        let (pressure, tension, len) = (&geo.pressure, &geo.tension, &geo.edge_len); // empty: not stored
        geo.edge_terms.resize(mesh.edges.len(), [Vec2::zeros(); 2]);
        // Each edge's terms once, rather than at each of its two ends in the gather: the
        // gather then streams two vectors per edge instead of chasing cells' P and T.
        let edge_terms = geo
            .edge_terms
            .par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN);
        // Two plain loop bodies: one closure shared by both was not inlined and cost ~25 %.
        match &mesh.periodic {
            None if len.is_empty() => edge_terms.for_each(|(e, t)| {
                let [a, b] = mesh.edges[e];
                let d = pos[b as usize] - pos[a as usize];
                *t = edge_terms_of(mesh, pressure, tension, d.norm(), e, d);
            }),
            None => edge_terms.for_each(|(e, t)| {
                let [a, b] = mesh.edges[e];
                let d = pos[b as usize] - pos[a as usize];
                *t = edge_terms_of(mesh, pressure, tension, len[e], e, d);
            }),
            Some(_) => edge_terms.for_each(|(e, t)| {
                *t = edge_terms_of(mesh, pressure, tension, len[e], e, geo.edge_vec[e]);
            }),
        }
        let edge_terms = &geo.edge_terms;
        out.par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(v, f)| {
                let mut g = Vec2::zeros();
                for &ee in mesh.vertex_edge_list(v) {
                    let [w, t] = edge_terms[(ee >> 1) as usize];
                    g += w;
                    g += flip_unless(ee & 1 == 1, t);
                }
                *f = -g;
            });
    }
}

/// Edge `e`'s pressure term -1/2 (P_L - P_R) len perp(u) and line tension Lambda u, from
/// its vector `d` and length.
#[inline(always)]
fn edge_terms_of(
    mesh: &Mesh,
    pressure: &[f64],
    tension: &[f64],
    len: f64,
    e: usize,
    d: Vec2,
) -> [Vec2; 2] {
    let [l, r] = mesh.edge_cells[e];
    let (l, r) = (l as usize, r as usize);
    let u = unit_or_zero(d, len);
    let dp = pressure[l] - pressure[r];
    let lambda = tension[l] + tension[r];
    [-0.5 * dp * len * perp(u), lambda * u]
}

/// `t` if `keep`, else `-t`, by flipping the sign bits: a branch on the edge end would be
/// mispredicted about half the time in the gather.
#[inline]
fn flip_unless(keep: bool, t: Vec2) -> Vec2 {
    let flip = u64::from(!keep) << 63;
    Vec2::new(
        f64::from_bits(t.x.to_bits() ^ flip),
        f64::from_bits(t.y.to_bits() ^ flip),
    )
}

/// d / |d|, or zero for a zero-length edge, without a branch: 0 / MIN_POSITIVE is 0, and
/// the maximum leaves every length that is not subnormal as it is.
#[inline]
fn unit_or_zero(d: Vec2, len: f64) -> Vec2 {
    d / len.max(f64::MIN_POSITIVE)
}

/// Per-cell areas and perimeters plus the scratch the force pass needs; reused across
/// iterations so the hot loop does not allocate.
#[derive(Debug, Clone, Default)]
pub struct CellGeometry {
    pub area: Vec<f64>,
    pub perimeter: Vec<f64>,
    pub edge_len: Vec<f64>,
    /// Edge vectors d_e (periodic meshes only; empty otherwise).
    pub edge_vec: Vec<Vec2>,
    /// The per-cell parameters of the mesh last measured (`None`: the scalar model).
    params: Option<Arc<Vec<CellParams>>>,
    /// P = k (a - a0) and T = kappa (p - chi) per cell, plus a zero slot for the outside (force
    /// pass only).
    pressure: Vec<f64>,
    tension: Vec<f64>,
    /// Per edge: its pressure term -1/2 (P_L - P_R) len perp(u) and its tension Lambda u
    /// (force pass only).
    edge_terms: Vec<[Vec2; 2]>,
}

impl CellGeometry {
    /// Edge lengths, then cell areas (shoelace) and perimeters (sums of edge lengths). A
    /// periodic mesh takes the edge vectors with their image offsets and each cell's area from
    /// its unwrapped polygon; otherwise the areas come from the positions.
    pub fn update(&mut self, mesh: &Mesh, pos: &[Vec2]) {
        self.update_with(mesh, pos, None);
    }

    /// Each cell's line tension T = kappa (p - chi) (dense order), as the last
    /// [`VertexModel::forces`] left it (the outside's zero slot last).
    pub fn tension(&self) -> &[f64] {
        &self.tension
    }

    /// [`CellGeometry::update`], and with a model also each cell's pressure and tension, in
    /// the same pass over cells.
    fn update_with(&mut self, mesh: &Mesh, pos: &[Vec2], model: Option<&VertexModel>) {
        if mesh.cell_params.is_some() || self.params.is_some() {
            self.params.clone_from(&mesh.cell_params);
        }
        // Cells with their own parameters: areas and perimeters in the same pass as ever, then
        // pressures and tensions in a pass of their own, so the scalar pass (the hot loop of a
        // uniform tissue) is the very same code.
        let per_cell = model.filter(|_| mesh.cell_params.is_some());
        let model = model.filter(|_| mesh.cell_params.is_none());
        self.measure(mesh, pos, model);
        if let (Some(m), Some(params)) = (per_cell, mesh.cell_param_table()) {
            self.per_cell_pressure_tension(m, params);
        }
    }

    /// Each cell's P = k (a - a0) and T = kappa (p - chi) with its own parameters.
    fn per_cell_pressure_tension(&mut self, m: &VertexModel, params: &[CellParams]) {
        let n = params.len();
        self.pressure[..n]
            .par_iter_mut()
            .zip(self.tension[..n].par_iter_mut())
            .enumerate()
            .with_min_len(PAR_MIN_LEN / 4)
            .for_each(|(c, (pr, te))| {
                let cm = m.resolve(&params[c]);
                *pr = cm.pressure(self.area[c]);
                *te = cm.tension(self.perimeter[c]);
            });
    }

    /// Areas and perimeters, and with a model the scalar pressures and tensions.
    fn measure(&mut self, mesh: &Mesh, pos: &[Vec2], model: Option<&VertexModel>) {
        let n = mesh.n_cells();
        self.area.resize(n, 0.0);
        self.perimeter.resize(n, 0.0);
        self.pressure.resize(n + 1, 0.0);
        self.tension.resize(n + 1, 0.0);
        if let Some(per) = &mesh.periodic {
            self.edge_len.resize(mesh.edges.len(), 0.0);
            return self.update_periodic(mesh, per, pos, model);
        }
        // Small meshes (in cache) store each edge's length once and sum them per cell. Large
        // ones are bound by memory traffic, not arithmetic: each cell then measures its own
        // sides while it walks its corners (every edge twice, but no array written and read
        // back; 1.83x instead of 1.74x on 2 threads at 1e5 cells, docs/performance.md).
        // |v_{k+1} - v_k| is bitwise the length of the edge leaving v_k whichever way the edge
        // is oriented, and the sums run in the same order, so both give the same bits.
        let stored = mesh.edges.len() < STORED_LENGTHS_MAX_EDGES;
        if stored {
            self.edge_len.resize(mesh.edges.len(), 0.0);
            self.edge_len
                .par_iter_mut()
                .zip(mesh.edges.par_iter())
                .with_min_len(PAR_MIN_LEN)
                .for_each(|(l, e)| *l = (pos[e[1] as usize] - pos[e[0] as usize]).norm());
        } else {
            self.edge_len.clear();
        }
        let len = &self.edge_len;
        let cells = CellPass::new(
            &mut self.area,
            &mut self.perimeter,
            &mut self.pressure,
            &mut self.tension,
        );
        // Shoelace about the first corner; two loop bodies rather than a branch inside one.
        let area_of = |vs: &[u32]| {
            let o = pos[vs[0] as usize];
            let mut twice = 0.0;
            let mut prev = Vec2::zeros();
            for &v in &vs[1..] {
                let cur = pos[v as usize] - o;
                twice += prev.x * cur.y - prev.y * cur.x;
                prev = cur;
            }
            0.5 * twice
        };
        if stored {
            cells.run(model, |c| {
                let p = mesh
                    .cell_edge_list(c)
                    .iter()
                    .map(|&e| len[e as usize])
                    .sum();
                (area_of(mesh.cell(c)), p)
            });
        } else {
            // Area and sides in one walk over the corners: a second walk costs ~3 ns/vertex.
            cells.run(model, |c| {
                let vs = mesh.cell(c);
                let o = pos[vs[0] as usize];
                let (mut twice, mut p) = (0.0, 0.0);
                let (mut prev, mut last) = (Vec2::zeros(), o);
                for &v in &vs[1..] {
                    let (q, cur) = (pos[v as usize], pos[v as usize] - o);
                    twice += prev.x * cur.y - prev.y * cur.x;
                    p += (q - last).norm();
                    (prev, last) = (cur, q);
                }
                p += (o - last).norm();
                (0.5 * twice, p)
            });
        }
    }

    fn update_periodic(
        &mut self,
        mesh: &Mesh,
        per: &Periodic,
        pos: &[Vec2],
        model: Option<&VertexModel>,
    ) {
        self.edge_vec.resize(mesh.edges.len(), Vec2::zeros());
        self.edge_len
            .par_iter_mut()
            .zip(self.edge_vec.par_iter_mut())
            .zip(mesh.edges.par_iter().zip(per.edge_offset.par_iter()))
            .with_min_len(PAR_MIN_LEN)
            .for_each(|((l, dv), (e, off))| {
                let d = pos[e[1] as usize] - pos[e[0] as usize] + off;
                *dv = d;
                *l = d.norm();
            });
        let (len, vecs) = (&self.edge_len, &self.edge_vec);
        let cells = CellPass::new(
            &mut self.area,
            &mut self.perimeter,
            &mut self.pressure,
            &mut self.tension,
        );
        cells.run(model, |c| {
            // Unwrapped polygon q_0 = 0, q_{k+1} = q_k + d_k: twice the area is
            // sum_k q_k x q_{k+1} = sum_k q_k x d_k.
            let (lo, hi) = (
                mesh.cell_offsets[c] as usize,
                mesh.cell_offsets[c + 1] as usize,
            );
            let (mut q, mut twice, mut per_len) = (Vec2::zeros(), 0.0, 0.0);
            for k in lo..hi {
                let e = mesh.cell_edges[k] as usize;
                let d = per.cell_edge_sign[k] * vecs[e];
                twice += q.x * d.y - q.y * d.x;
                q += d;
                per_len += len[e];
            }
            (0.5 * twice, per_len)
        });
    }
}

/// Mutable views of the per-cell arrays for one parallel pass over cells.
struct CellPass<'a> {
    area: &'a mut [f64],
    perimeter: &'a mut [f64],
    pressure: &'a mut [f64],
    tension: &'a mut [f64],
}

impl<'a> CellPass<'a> {
    /// Views of the first `area.len()` cells (the pressure and tension have one more slot).
    fn new(
        area: &'a mut [f64],
        perimeter: &'a mut [f64],
        pressure: &'a mut [f64],
        tension: &'a mut [f64],
    ) -> Self {
        let n = area.len();
        CellPass {
            area,
            perimeter,
            pressure: &mut pressure[..n],
            tension: &mut tension[..n],
        }
    }

    /// One parallel pass over cells: `cell(c)` gives cell c's (area, perimeter); with a model,
    /// its pressure and tension are set from them on the spot.
    fn run<F>(self, model: Option<&VertexModel>, cell: F)
    where
        F: Fn(usize) -> (f64, f64) + Sync,
    {
        self.area
            .par_iter_mut()
            .zip(self.perimeter.par_iter_mut())
            .zip(
                self.pressure
                    .par_iter_mut()
                    .zip(self.tension.par_iter_mut()),
            )
            .enumerate()
            .with_min_len(PAR_MIN_LEN / 4)
            .for_each(|(c, ((a, p), (pr, te)))| {
                (*a, *p) = cell(c);
                if let Some(m) = model {
                    *pr = *a - 1.0; // de/da
                    *te = m.kappa * (*p - m.chi); // de/dp
                }
            });
    }
}
