//! FIRE, Bitzek et al., PRL 97, 170201 (2006), with their recommended constants
//! ([`FireParams::default`]): inertial descent with unit masses whose velocity is mixed
//! towards the force, accelerated while the power F.v stays positive and stopped when it
//! turns negative.

use rayon::prelude::*;

use crate::energy::PAR_MIN_LEN;
use crate::geometry::Vec2;

use super::options::FireParams;
use super::vectors::max_or_nan;

/// FIRE's state between iterations.
pub(super) struct Fire {
    p: FireParams,
    dt: f64,
    alpha: f64,
    /// Iterations since the power was last negative.
    since_neg: usize,
    vel: Vec<Vec2>,
}

impl Fire {
    pub(super) fn new(p: FireParams, n_vertices: usize) -> Self {
        Self {
            p,
            dt: p.dt_start,
            alpha: p.alpha_start,
            since_neg: 0,
            vel: vec![Vec2::zeros(); n_vertices],
        }
    }

    /// One iteration with masked forces `f`; returns the largest vertex displacement.
    pub(super) fn step(&mut self, pos: &mut [Vec2], f: &[Vec2], mask: &[Vec2]) -> f64 {
        let p = self.p;
        // Power P = F.v decides whether to accelerate or to stop and restart.
        let [power, vv, ff] = fire_sums(&self.vel, f);
        if power > 0.0 {
            let (alpha, scale) = (self.alpha, self.alpha * (vv / ff).sqrt());
            let mix = |v: &mut Vec2, g: &Vec2| *v = (1.0 - alpha) * *v + scale * g;
            if self.vel.len() < PAR_MIN_LEN {
                self.vel.iter_mut().zip(f).for_each(|(v, g)| mix(v, g));
            } else {
                self.vel
                    .par_iter_mut()
                    .zip(f)
                    .with_min_len(PAR_MIN_LEN)
                    .for_each(|(v, g)| mix(v, g));
            }
            self.since_neg += 1;
            if self.since_neg > p.n_min {
                self.dt = (self.dt * p.f_inc).min(p.dt_max);
                self.alpha *= p.f_alpha;
            }
        } else {
            self.since_neg = 0;
            self.dt *= p.f_dec;
            self.alpha = p.alpha_start;
            self.vel.iter_mut().for_each(|v| *v = Vec2::zeros());
        }
        // Semi-implicit Euler (unit mass); fixed components have F = 0 and v = 0.
        let dt = self.dt;
        let step2 = max_over4(pos, &mut self.vel, f, mask, |x, v, g, m| {
            *v += dt * g;
            *v = v.component_mul(m);
            *x += dt * *v;
            v.norm_squared()
        });
        dt * step2.sqrt()
    }
}

/// `vectors::max_over` for the FIRE update, which touches positions and velocities together.
fn max_over4(
    xs: &mut [Vec2],
    vs: &mut [Vec2],
    gs: &[Vec2],
    ms: &[Vec2],
    op: impl Fn(&mut Vec2, &mut Vec2, &Vec2, &Vec2) -> f64 + Sync,
) -> f64 {
    if xs.len() < PAR_MIN_LEN {
        xs.iter_mut()
            .zip(vs.iter_mut())
            .zip(gs.iter().zip(ms))
            .map(|((x, v), (g, m))| op(x, v, g, m))
            .fold(0.0, max_or_nan)
    } else {
        xs.par_iter_mut()
            .zip(vs.par_iter_mut())
            .zip(gs.par_iter().zip(ms))
            .with_min_len(PAR_MIN_LEN)
            .map(|((x, v), (g, m))| op(x, v, g, m))
            .reduce(|| 0.0, max_or_nan)
    }
}

/// FIRE's [F.v, v.v, F.F], summed in fixed chunks of PAR_MIN_LEN vertices (each left to right
/// from 0, the partial sums then in chunk order): the same bits for any thread count, and for
/// meshes of one chunk exactly the plain serial sums.
fn fire_sums(vel: &[Vec2], f: &[Vec2]) -> [f64; 3] {
    let chunk = |(v, g): (&[Vec2], &[Vec2])| {
        let mut s = [0.0; 3];
        for (v, g) in v.iter().zip(g) {
            s[0] += v.dot(g);
            s[1] += v.norm_squared();
            s[2] += g.norm_squared();
        }
        s
    };
    let add = |a: [f64; 3], b: [f64; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
    if vel.len() <= PAR_MIN_LEN {
        return chunk((vel, f));
    }
    let partial: Vec<[f64; 3]> = vel
        .par_chunks(PAR_MIN_LEN)
        .zip(f.par_chunks(PAR_MIN_LEN))
        .map(chunk)
        .collect();
    partial.into_iter().fold([0.0; 3], add)
}
