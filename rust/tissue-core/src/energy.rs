//! The vertex-model energy, Eq (2), and its analytic vertex forces, Eq (3).
//!
//! Units: energy in K_A A0^2, lengths in sqrt(A0), areas in A0. Forces are -grad E.

use serde::{Deserialize, Serialize};
use rayon::prelude::*;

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
        geo.area
            .iter()
            .zip(&geo.perimeter)
            .map(|(&a, &p)| self.cell_energy(a, p))
            .sum()
    }

    /// Forces F = -grad E into `out` (dense vertex order), Eq (3). `geo` is refreshed on the
    /// way and left holding every cell's area and perimeter.
    ///
    /// Edge form of the gradient: an edge a->b (unit u, vector d) between cells L (left) and R
    /// contributes -1/2 (P_L - P_R) perp(d) -/+ Lambda u at a / b, with P = a - 1 the cells'
    /// pressure and Lambda = T_L + T_R, T = kappa (p - chi), the edge's line tension. Each edge
    /// length is computed once; each vertex then gathers its own edges.
    pub fn forces(&self, mesh: &Mesh, pos: &[Vec2], geo: &mut CellGeometry, out: &mut [Vec2]) {
        geo.update(mesh, pos);
        let (kappa, chi) = (self.kappa, self.chi);
        let n = mesh.n_cells();
        geo.pressure.resize(n + 1, 0.0);
        geo.tension.resize(n + 1, 0.0);
        geo.pressure[..n]
            .par_iter_mut()
            .zip(geo.tension[..n].par_iter_mut())
            .zip(geo.area.par_iter().zip(geo.perimeter.par_iter()))
            .with_min_len(PAR_MIN_LEN)
            .for_each(|((pr, te), (&a, &p))| {
                *pr = a - 1.0; // de/da
                *te = kappa * (p - chi); // de/dp
            });
        geo.pressure[n] = 0.0; // the outside
        geo.tension[n] = 0.0;
        let (pressure, tension) = (&geo.pressure, &geo.tension);
        let (len, unit) = (&geo.edge_len, &geo.edge_unit);
        out.par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(v, f)| {
                let mut g = Vec2::zeros();
                for &ee in mesh.vertex_edge_list(v) {
                    let e = (ee >> 1) as usize;
                    let [l, r] = mesh.edge_cells[e];
                    let (l, r) = (l as usize, r as usize);
                    let u = unit[e];
                    let dp = pressure[l] - pressure[r];
                    let lambda = tension[l] + tension[r];
                    g += -0.5 * dp * len[e] * perp(u);
                    g += if ee & 1 == 0 { -lambda * u } else { lambda * u };
                }
                *f = -g;
            });
    }
}

#[inline]
fn unit_or_zero(d: Vec2) -> Vec2 {
    let n = d.norm();
    if n > 0.0 {
        d / n
    } else {
        Vec2::zeros()
    }
}

/// Per-cell areas and perimeters plus the scratch the force pass needs; reused across
/// iterations so the hot loop does not allocate.
#[derive(Debug, Clone, Default)]
pub struct CellGeometry {
    pub area: Vec<f64>,
    pub perimeter: Vec<f64>,
    pub edge_len: Vec<f64>,
    pub edge_unit: Vec<Vec2>,
    /// Edge vectors d_e (periodic meshes only; empty otherwise).
    pub edge_vec: Vec<Vec2>,
    pressure: Vec<f64>,
    tension: Vec<f64>,
}

impl CellGeometry {
    /// Edge lengths and unit vectors, then cell areas (shoelace) and perimeters (sums of edge
    /// lengths). A periodic mesh takes the edge vectors with their image offsets and each
    /// cell's area from its unwrapped polygon; otherwise the areas come from the positions.
    pub fn update(&mut self, mesh: &Mesh, pos: &[Vec2]) {
        if let Some(per) = &mesh.periodic {
            return self.update_periodic(mesh, per, pos);
        }
        let n = mesh.n_cells();
        self.area.resize(n, 0.0);
        self.perimeter.resize(n, 0.0);
        self.edge_len.resize(mesh.edges.len(), 0.0);
        self.edge_unit.resize(mesh.edges.len(), Vec2::zeros());
        self.edge_len
            .par_iter_mut()
            .zip(self.edge_unit.par_iter_mut())
            .zip(mesh.edges.par_iter())
            .with_min_len(PAR_MIN_LEN)
            .for_each(|((l, u), e)| {
                let d = pos[e[1] as usize] - pos[e[0] as usize];
                *l = d.norm();
                *u = unit_or_zero(d);
            });
        let len = &self.edge_len;
        self.area
            .par_iter_mut()
            .zip(self.perimeter.par_iter_mut())
            .enumerate()
            .with_min_len(PAR_MIN_LEN / 4)
            .for_each(|(c, (a, p))| {
                let vs = mesh.cell(c);
                let o = pos[vs[0] as usize];
                let mut twice = 0.0;
                let mut prev = Vec2::zeros();
                for &v in &vs[1..] {
                    let cur = pos[v as usize] - o;
                    twice += prev.x * cur.y - prev.y * cur.x;
                    prev = cur;
                }
                *a = 0.5 * twice;
                *p = mesh.cell_edge_list(c).iter().map(|&e| len[e as usize]).sum();
            });
    }

    fn update_periodic(&mut self, mesh: &Mesh, per: &Periodic, pos: &[Vec2]) {
        let n = mesh.n_cells();
        let ne = mesh.edges.len();
        self.area.resize(n, 0.0);
        self.perimeter.resize(n, 0.0);
        self.edge_len.resize(ne, 0.0);
        self.edge_unit.resize(ne, Vec2::zeros());
        self.edge_vec.resize(ne, Vec2::zeros());
        self.edge_len
            .par_iter_mut()
            .zip(self.edge_unit.par_iter_mut())
            .zip(self.edge_vec.par_iter_mut())
            .zip(mesh.edges.par_iter().zip(per.edge_offset.par_iter()))
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(((l, u), dv), (e, off))| {
                let d = pos[e[1] as usize] - pos[e[0] as usize] + off;
                *dv = d;
                *l = d.norm();
                *u = unit_or_zero(d);
            });
        let (len, vecs) = (&self.edge_len, &self.edge_vec);
        self.area
            .par_iter_mut()
            .zip(self.perimeter.par_iter_mut())
            .enumerate()
            .with_min_len(PAR_MIN_LEN / 4)
            .for_each(|(c, (a, p))| {
                // Unwrapped polygon q_0 = 0, q_{k+1} = q_k + d_k: twice the area is
                // sum_k q_k x q_{k+1} = sum_k q_k x d_k.
                let (lo, hi) = (mesh.cell_offsets[c] as usize, mesh.cell_offsets[c + 1] as usize);
                let (mut q, mut twice, mut per_len) = (Vec2::zeros(), 0.0, 0.0);
                for k in lo..hi {
                    let e = mesh.cell_edges[k] as usize;
                    let d = per.cell_edge_sign[k] * vecs[e];
                    twice += q.x * d.y - q.y * d.x;
                    q += d;
                    per_len += len[e];
                }
                *a = 0.5 * twice;
                *p = per_len;
            });
    }
}
