//! Conjugate gradients for the flow's implicit stages while the time step is short: then the
//! shift 1/(d h) dominates the Hessian, H + I/(d h) is close to a multiple of the identity,
//! and a few matrix products solve it for a fraction of a factorization's cost (and the cost
//! of a product grows as N, a factorization's faster). The flow is local then too: a short
//! step moves only what the forces act on (docs/performance.md, "Short steps by conjugate
//! gradients").
//!
//! The matrix is the one the factorization would take: the upper triangle by rows (the lower
//! by columns) of the shifted Hessian over the free DOFs. It is used only where Gershgorin's
//! circles of the Jacobi-scaled matrix lie inside (1 - `RHO_MAX`, 1 + `RHO_MAX`): then it is
//! positive definite (as Cholesky would have found), its condition number at most
//! (1 + RHO_MAX) / (1 - RHO_MAX), and CG converges at a known rate, so a solve never fails
//! where a factorization would have succeeded. Sequential: the bits do not depend on the
//! thread count.

/// Largest Gershgorin radius of the Jacobi-scaled matrix for CG: condition number <= 3.
pub(super) const RHO_MAX: f64 = 0.5;
/// Relative residual |b - A x| / |b| a solve ends at: the direct solve's accuracy for the
/// Newton iteration on Phi, whose own tolerance is far coarser.
const RTOL: f64 = 1e-10;
/// Products per solve: the rate bound (sqrt 3 - 1) / (sqrt 3 + 1) = 0.27 per product gives
/// RTOL in 18; a solve that has not converged by then fails, and the flow retries its step
/// smaller (as after a failed factorization).
const MAX_PRODUCTS: usize = 60;

/// y = A x for A symmetric, stored as its upper triangle by rows.
fn product(indptr: &[u32], indices: &[u32], values: &[f64], x: &[f64], y: &mut [f64]) {
    y.iter_mut().for_each(|v| *v = 0.0);
    for r in 0..x.len() {
        let (lo, hi) = (indptr[r] as usize, indptr[r + 1] as usize);
        let mut acc = 0.0;
        for k in lo..hi {
            let (c, v) = (indices[k] as usize, values[k]);
            acc += v * x[c];
            if c != r {
                y[c] += v * x[r];
            }
        }
        y[r] += acc;
    }
}

/// CG's matrix and work vectors, kept between solves.
#[derive(Default)]
pub(super) struct Cg {
    /// 1 / diagonal (the Jacobi preconditioner).
    inv_diag: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    /// Products spent, for the solver's report.
    pub(super) products: usize,
}

impl Cg {
    /// Whether CG takes the matrix (upper triangle by rows, `diagonal` the position of each
    /// row's diagonal entry): the Jacobi-scaled Gershgorin radius max_r sum_{c != r}
    /// |a_rc| / a_rr is at most [`RHO_MAX`]. Keeps the preconditioner if so.
    pub(super) fn accepts(
        &mut self,
        indptr: &[u32],
        indices: &[u32],
        diagonal: &[u32],
        values: &[f64],
    ) -> bool {
        let n = diagonal.len();
        let radius = &mut self.q;
        radius.clear();
        radius.resize(n, 0.0);
        for r in 0..n {
            for k in indptr[r] as usize..indptr[r + 1] as usize {
                let c = indices[k] as usize;
                if c != r {
                    radius[r] += values[k].abs();
                    radius[c] += values[k].abs();
                }
            }
        }
        let mut ok = true;
        self.inv_diag.clear();
        for (r, &k) in diagonal.iter().enumerate() {
            let d = values[k as usize];
            ok &= d > 0.0 && radius[r] <= RHO_MAX * d;
            self.inv_diag.push(1.0 / d);
        }
        ok
    }

    /// x = A^-1 b by Jacobi-preconditioned CG from x = 0, to relative residual [`RTOL`]; false
    /// if it did not get there in [`MAX_PRODUCTS`] products.
    pub(super) fn solve(
        &mut self,
        indptr: &[u32],
        indices: &[u32],
        values: &[f64],
        b: &[f64],
        x: &mut [f64],
    ) -> bool {
        let n = b.len();
        x.iter_mut().for_each(|v| *v = 0.0);
        let b_max = b.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        if b_max == 0.0 {
            return true;
        }
        if !b_max.is_finite() {
            return false;
        }
        // Solved for b in units of a power of two near |b|_max (an exact rescaling: the same
        // bits in the normal range), so that no product of the iteration under- or overflows
        // for a tiny or a huge right-hand side. The exponent stays in the normal range (a
        // subnormal |b|_max would ask for 2^1030, which overflows).
        let exponent = (b_max.log2().floor() as i32).clamp(f64::MIN_EXP - 2, f64::MAX_EXP - 1);
        let unit = 2f64.powi(-exponent);
        let norm2 = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>();
        self.r.clear();
        self.r.extend(b.iter().map(|v| v * unit));
        let target = (RTOL * norm2(&self.r).sqrt()).powi(2);
        self.z.clear();
        self.z
            .extend(self.r.iter().zip(&self.inv_diag).map(|(r, d)| r * d));
        self.p.clone_from(&self.z);
        self.q.resize(n, 0.0);
        let mut rz: f64 = self.r.iter().zip(&self.z).map(|(r, z)| r * z).sum();
        for _ in 0..MAX_PRODUCTS {
            product(indptr, indices, values, &self.p, &mut self.q);
            self.products += 1;
            let pq: f64 = self.p.iter().zip(&self.q).map(|(p, q)| p * q).sum();
            if !(pq > 0.0) {
                return false;
            }
            let alpha = rz / pq;
            for (((x, r), p), q) in x.iter_mut().zip(&mut self.r).zip(&self.p).zip(&self.q) {
                *x += alpha * p;
                *r -= alpha * q;
            }
            if norm2(&self.r) <= target {
                x.iter_mut().for_each(|v| *v /= unit);
                return true;
            }
            for ((z, r), d) in self.z.iter_mut().zip(&self.r).zip(&self.inv_diag) {
                *z = r * d;
            }
            let rz_new: f64 = self.r.iter().zip(&self.z).map(|(r, z)| r * z).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for (p, z) in self.p.iter_mut().zip(&self.z) {
                *p = z + beta * *p;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3x3 SPD matrix, upper triangle by rows.
    fn small() -> (Vec<u32>, Vec<u32>, Vec<u32>, Vec<f64>) {
        // [[4, 1, 0], [1, 8, 2], [0, 2, 6]]: radii 1/4, 3/8, 2/6 of the diagonal.
        (
            vec![0, 2, 4, 5],
            vec![0, 1, 1, 2, 2],
            vec![0, 2, 4],
            vec![4.0, 1.0, 8.0, 2.0, 6.0],
        )
    }

    #[test]
    fn cg_solves_a_diagonally_dominant_system() {
        let (ptr, idx, diag, val) = small();
        let mut cg = Cg::default();
        assert!(cg.accepts(&ptr, &idx, &diag, &val));
        let b = [1.0, -2.0, 3.0];
        let mut x = [0.0; 3];
        assert!(cg.solve(&ptr, &idx, &val, &b, &mut x));
        let mut ax = [0.0; 3];
        product(&ptr, &idx, &val, &x, &mut ax);
        for (a, b) in ax.iter().zip(&b) {
            assert!((a - b).abs() < 1e-9, "{ax:?} against {b:?}");
        }
    }

    #[test]
    fn cg_solves_tiny_and_huge_right_hand_sides_to_the_same_relative_residual() {
        let (ptr, idx, diag, val) = small();
        let mut cg = Cg::default();
        assert!(cg.accepts(&ptr, &idx, &diag, &val));
        let (mut x1, mut x) = ([0.0; 3], [0.0; 3]);
        assert!(cg.solve(&ptr, &idx, &val, &[1.0, -2.0, 3.0], &mut x1));
        // 1e-310 is subnormal: its unit 2^1030 would overflow unless the exponent is clamped.
        for scale in [1e-310, 1e-200, 1e-160, 1e160, 1e200, 1e307] {
            let b = [scale, -2.0 * scale, 3.0 * scale];
            assert!(cg.solve(&ptr, &idx, &val, &b, &mut x));
            for (a, b) in x.iter().zip(&x1) {
                assert!((a / scale - b).abs() < 1e-9, "{x:?} at scale {scale:e}");
            }
        }
    }

    #[test]
    fn a_matrix_outside_the_circles_is_refused() {
        // [[1, 1], [1, 1]]: singular, radius 1 = the diagonal.
        let mut cg = Cg::default();
        assert!(!cg.accepts(&[0, 2, 3], &[0, 1, 1], &[0, 2], &[1.0, 1.0, 1.0]));
    }
}
