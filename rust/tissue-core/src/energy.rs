//! The vertex-model energy, Eq (2), and its analytic vertex forces, Eq (3).
//!
//! Units: energy in K_A A0^2, lengths in sqrt(A0), areas in A0. Forces are -grad E.

use rayon::prelude::*;

use crate::error::{bad_param, Result};
use crate::geometry::Vec2;
use crate::mesh::Mesh;

/// Parameters of Eq (2): e_i = 1/2 [(a_i - 1)^2 + kappa (p_i - chi)^2].
#[derive(Debug, Clone, Copy, PartialEq)]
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
    pub fn forces(&self, mesh: &Mesh, pos: &[Vec2], geo: &mut CellGeometry, out: &mut [Vec2]) {
        geo.update(mesh, pos);
        let (kappa, chi) = (self.kappa, self.chi);
        geo.pressure
            .par_iter_mut()
            .zip(geo.tension.par_iter_mut())
            .zip(geo.area.par_iter().zip(geo.perimeter.par_iter()))
            .with_min_len(PAR_MIN_LEN)
            .for_each(|((pr, te), (&a, &p))| {
                *pr = a - 1.0; // de/da
                *te = kappa * (p - chi); // de/dp
            });
        let (pressure, tension) = (&geo.pressure, &geo.tension);
        out.par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(v, f)| {
                let r = pos[v];
                let mut g = Vec2::zeros();
                for k in mesh.corners(v) {
                    let (rp, rn) = (pos[k.prev as usize], pos[k.next as usize]);
                    let c = k.cell as usize;
                    // dA/dr_v = 1/2 perp(r_prev - r_next) for a ccw loop.
                    let da = 0.5 * Vec2::new(rn.y - rp.y, rp.x - rn.x);
                    // dP/dr_v = unit(r_v - r_prev) + unit(r_v - r_next); a zero-length edge
                    // contributes its zero subgradient instead of 0/0.
                    let dp = unit_or_zero(r - rp) + unit_or_zero(r - rn);
                    g += pressure[c] * da + tension[c] * dp;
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
    pressure: Vec<f64>,
    tension: Vec<f64>,
}

impl CellGeometry {
    pub fn update(&mut self, mesh: &Mesh, pos: &[Vec2]) {
        let n = mesh.n_cells();
        for v in [&mut self.area, &mut self.perimeter, &mut self.pressure, &mut self.tension] {
            v.resize(n, 0.0);
        }
        self.area
            .par_iter_mut()
            .zip(self.perimeter.par_iter_mut())
            .enumerate()
            .with_min_len(PAR_MIN_LEN / 4)
            .for_each(|(c, (a, p))| {
                let vs = mesh.cell(c);
                let o = pos[vs[0] as usize];
                let (mut twice, mut per) = (0.0, 0.0);
                let mut prev = Vec2::zeros();
                for i in 1..=vs.len() {
                    let cur = pos[vs[i % vs.len()] as usize] - o;
                    twice += prev.x * cur.y - prev.y * cur.x;
                    per += (cur - prev).norm();
                    prev = cur;
                }
                *a = 0.5 * twice;
                *p = per;
            });
    }
}
