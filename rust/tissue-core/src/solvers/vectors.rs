//! Vector kernels the solvers share: masked residual, maxima and dot products over vertices.

use rayon::prelude::*;

use crate::energy::PAR_MIN_LEN;
use crate::geometry::Vec2;

/// Zero the constrained components of `f`; return max |F| over free DOFs (NaN if any is NaN).
pub fn masked_residual(f: &mut [Vec2], mask: &[Vec2]) -> f64 {
    let mask_one = |g: &mut Vec2, m: &Vec2| {
        *g = g.component_mul(m);
        g.norm_squared()
    };
    let max2 = if f.len() < PAR_MIN_LEN {
        f.iter_mut()
            .zip(mask)
            .map(|(g, m)| mask_one(g, m))
            .fold(0.0, max_or_nan)
    } else {
        f.par_iter_mut()
            .zip(mask)
            .with_min_len(PAR_MIN_LEN)
            .map(|(g, m)| mask_one(g, m))
            .reduce(|| 0.0, max_or_nan)
    };
    max2.sqrt()
}

// The vector updates of an iteration run in parallel on large meshes (serially below
// PAR_MIN_LEN vertices, where a rayon split costs more than it saves). Maxima are exact in any
// order; sums go through fixed chunks (`fire::fire_sums`), so every result is bitwise independent of the thread count.

/// max(a, b), or NaN if either is NaN (the order of a reduction cannot hide a NaN).
pub(super) fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Apply `op` to every (x, g) pair and return the largest value it gives (0 if none).
pub(super) fn max_over(
    xs: &mut [Vec2],
    gs: &[Vec2],
    op: impl Fn(&mut Vec2, &Vec2) -> f64 + Sync,
) -> f64 {
    if xs.len() < PAR_MIN_LEN {
        xs.iter_mut()
            .zip(gs)
            .map(|(x, g)| op(x, g))
            .fold(0.0, max_or_nan)
    } else {
        xs.par_iter_mut()
            .zip(gs)
            .with_min_len(PAR_MIN_LEN)
            .map(|(x, g)| op(x, g))
            .reduce(|| 0.0, max_or_nan)
    }
}

/// Sum of x . y over vertices, left to right.
pub(super) fn dot(a: &[Vec2], b: &[Vec2]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

/// The largest vertex distance between two position sets.
pub(super) fn max_diff(a: &[Vec2], b: &[Vec2]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}
