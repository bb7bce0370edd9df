//! Per-cell Cauchy stress, Eqs (5)-(7), and the tissue-level stress.
//!
//! Sign convention: tension positive. sigma_i = (1/a_i) sum_beta r_beta (x) f_beta,i with
//! f_beta,i = de_i/dr_beta (Eq 5); for Eq (2) this is Eq (6):
//! sigma_i = (a_i - 1) I + kappa p_i (p_i - chi) / a_i M_i, M_i from Eq (7). A cell with its own
//! parameters (crate::cell_params) has sigma_i = k_i (a_i - a0_i) I + kappa_i p_i (p_i - chi_i) /
//! a_i M_i, the same derivation with its own e_i.
//!
//! On a periodic tissue every cell is taken as its unwrapped polygon
//! ([`Mesh::cell_polygon`]). Then sum_i a_i sigma_i is also the box virial: at fixed scaled
//! coordinates r / L, dE/dL_x = (sum_i a_i sigma_i)_xx / L_x and likewise for y, so the force
//! conjugate to L_y is -(sum_i a_i sigma_i)_yy / L_y and a box free in y has
//! sum_i a_i sigma_i,yy = 0 (docs/periodic.md).

use nalgebra::Matrix2;
use rayon::prelude::*;

use crate::cell_params::CellModel;
use crate::energy::{VertexModel, PAR_MIN_LEN};
use crate::geometry::Vec2;
use crate::mesh::Mesh;

/// Shape tensor M_i of Eq (7) and the cell's area and perimeter.
pub fn shape_tensor(pts: &[Vec2]) -> (Matrix2<f64>, f64, f64) {
    let n = pts.len();
    let mut sum = Matrix2::zeros(); // sum over edges of l p (x) p = sum d d^T / l
    let (mut per, mut twice) = (0.0, 0.0);
    let o = pts[0];
    for i in 0..n {
        let (a, b) = (pts[i] - o, pts[(i + 1) % n] - o);
        let d = b - a;
        let l = d.norm();
        per += l;
        twice += a.x * b.y - a.y * b.x;
        // d d^T / l -> 0 as l -> 0: a zero-length edge adds nothing (not 0 / 0).
        if l > 0.0 {
            sum += d * d.transpose() / l;
        }
    }
    (sum / per, 0.5 * twice, per)
}

impl VertexModel {
    /// Eq (6) for one cell of the scalar model.
    pub fn cell_stress_eq6(&self, pts: &[Vec2]) -> Matrix2<f64> {
        self.uniform().stress_eq6(pts)
    }

    /// Eq (5) for one cell of the scalar model.
    pub fn cell_stress_eq5(&self, pts: &[Vec2]) -> Matrix2<f64> {
        self.uniform().stress_eq5(pts)
    }
}

impl CellModel {
    /// Eq (6) for one cell with these parameters.
    pub fn stress_eq6(&self, pts: &[Vec2]) -> Matrix2<f64> {
        let (m, a, p) = shape_tensor(pts);
        Matrix2::identity() * self.pressure(a) + m * (self.kappa * p * (p - self.chi) / a)
    }

    /// Eq (5) for one cell: (1/a) sum r (x) de/dr, positions taken about the first vertex.
    pub fn stress_eq5(&self, pts: &[Vec2]) -> Matrix2<f64> {
        let n = pts.len();
        let (_, a, p) = shape_tensor(pts);
        let (pa, te) = (self.pressure(a), self.tension(p));
        let o = pts[0];
        let mut s = Matrix2::zeros();
        for i in 0..n {
            let (rp, r, rn) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
            let da = 0.5 * Vec2::new(rn.y - rp.y, rp.x - rn.x);
            // Unit vectors, zero for a zero-length edge (as in the forces).
            let unit = |d: Vec2| d / d.norm().max(f64::MIN_POSITIVE);
            let dp = unit(r - rp) + unit(r - rn);
            let f = pa * da + te * dp;
            s += (r - o) * f.transpose();
        }
        s / a
    }
}

impl VertexModel {
    /// Eq (6) for every cell, dense cell order (each with its own parameters where it has them).
    pub fn cell_stresses(&self, mesh: &Mesh, pos: &[Vec2]) -> Vec<Matrix2<f64>> {
        let params = mesh.cell_param_table();
        (0..mesh.n_cells())
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN / 4)
            .map(|c| {
                self.cell_model(params, c)
                    .stress_eq6(&mesh.cell_polygon(c, pos))
            })
            .collect()
    }

    /// Eq (5) for every cell, dense cell order (equal to [`VertexModel::cell_stresses`] up to
    /// round-off: a check of Eq (6)).
    pub fn cell_stresses_eq5(&self, mesh: &Mesh, pos: &[Vec2]) -> Vec<Matrix2<f64>> {
        let params = mesh.cell_param_table();
        (0..mesh.n_cells())
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN / 4)
            .map(|c| {
                self.cell_model(params, c)
                    .stress_eq5(&mesh.cell_polygon(c, pos))
            })
            .collect()
    }

    /// Area-weighted tissue stress sum_i a_i sigma_i / sum_i a_i, and the total area.
    pub fn tissue_stress(&self, mesh: &Mesh, pos: &[Vec2]) -> (Matrix2<f64>, f64) {
        let (sum, area) = self.stress_and_area(mesh, pos);
        (sum / area, area)
    }

    fn stress_and_area(&self, mesh: &Mesh, pos: &[Vec2]) -> (Matrix2<f64>, f64) {
        let mut sum = Matrix2::zeros();
        let mut area = 0.0;
        let params = mesh.cell_param_table();
        for c in 0..mesh.n_cells() {
            let pts = mesh.cell_polygon(c, pos);
            let (_, a, _) = shape_tensor(&pts);
            sum += self.cell_model(params, c).stress_eq6(&pts) * a;
            area += a;
        }
        (sum, area)
    }

    /// sum_i a_i sigma_i (Eq 6 per cell), in K_A A0^2: on a periodic tissue the box virial,
    /// with dE/dL_x = result_xx / L_x and dE/dL_y = result_yy / L_y at fixed r / L.
    pub fn stress_sum(&self, mesh: &Mesh, pos: &[Vec2]) -> Matrix2<f64> {
        self.stress_and_area(mesh, pos).0
    }
}

/// Virial of the forces the surroundings apply: sum_beta r_beta (x) F_ext,beta with
/// F_ext = -F (internal) on the given vertices. At equilibrium, with the constrained vertices
/// as the only ones carrying external load, this equals sum_i a_i sigma_i.
pub fn external_virial(pos: &[Vec2], forces: &[Vec2], loaded: &[usize]) -> Matrix2<f64> {
    let mut w = Matrix2::zeros();
    for &v in loaded {
        w += pos[v] * (-forces[v]).transpose();
    }
    w
}
