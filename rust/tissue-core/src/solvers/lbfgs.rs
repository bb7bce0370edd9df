//! Limited-memory BFGS (Nocedal 1980; Nocedal & Wright, Numerical Optimization, Alg. 7.4):
//! `memory` correction pairs, a backtracking Armijo line search on the energy that rejects
//! inverted cells, and no vertex moved by more than `max_step` per iteration.

use crate::energy::{CellGeometry, VertexModel};
use crate::geometry::Vec2;
use crate::mesh::Mesh;

use super::vectors::dot;

/// L-BFGS state between iterations: correction pairs (s, y, 1 / s.y), newest last, and the
/// previous point's gradient.
#[derive(Default)]
pub(super) struct Lbfgs {
    pairs: std::collections::VecDeque<(Vec<Vec2>, Vec<Vec2>, f64)>,
    last: Option<(Vec<Vec2>, Vec<Vec2>)>, // (step taken, gradient before it)
    trial: Vec<Vec2>,
    geo: CellGeometry,
}

impl Lbfgs {
    /// One iteration from `pos` with forces `f` (already masked) and energy `e0`; returns the
    /// largest vertex displacement.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step(
        &mut self,
        mesh: &Mesh,
        pos: &mut [Vec2],
        f: &[Vec2],
        mask: &[Vec2],
        e0: f64,
        model: &VertexModel,
        memory: usize,
        max_step: f64,
    ) -> f64 {
        let g: Vec<Vec2> = f.iter().map(|v| -v).collect();
        if let Some((s, g_prev)) = self.last.take() {
            let y: Vec<Vec2> = g.iter().zip(&g_prev).map(|(a, b)| a - b).collect();
            let sy = dot(&s, &y);
            if sy > 1e-300 {
                self.pairs.push_back((s, y, 1.0 / sy));
                if self.pairs.len() > memory {
                    self.pairs.pop_front();
                }
            }
        }
        // Two-loop recursion: d = -H g.
        let mut q = g.clone();
        let mut alphas = Vec::with_capacity(self.pairs.len());
        for (s, y, rho) in self.pairs.iter().rev() {
            let a = rho * dot(s, &q);
            q.iter_mut().zip(y).for_each(|(qi, yi)| *qi -= a * yi);
            alphas.push(a);
        }
        let gamma = match self.pairs.back() {
            Some((s, y, _)) => dot(s, y) / dot(y, y),
            None => 0.1, // the first step is a small steepest-descent step
        };
        q.iter_mut().for_each(|qi| *qi *= gamma);
        for ((s, y, rho), a) in self.pairs.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(y, &q);
            q.iter_mut().zip(s).for_each(|(qi, si)| *qi += (a - b) * si);
        }
        let mut d: Vec<Vec2> = q
            .iter()
            .zip(mask)
            .map(|(qi, m)| -qi.component_mul(m))
            .collect();
        let mut slope = dot(&g, &d);
        if !(slope < 0.0) {
            // Not a descent direction: forget the curvature history.
            self.pairs.clear();
            d = f.iter().map(|v| 0.1 * v).collect();
            slope = dot(&g, &d);
        }
        let dmax = d.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let mut t = if dmax > max_step {
            max_step / dmax
        } else {
            1.0
        };
        // Backtracking Armijo; the relative slack absorbs round-off near convergence.
        let slack = 1e-12 * e0.abs().max(1e-300);
        self.trial.resize(pos.len(), Vec2::zeros());
        for _ in 0..30 {
            for ((x, p), di) in self.trial.iter_mut().zip(pos.iter()).zip(&d) {
                *x = p + t * di;
            }
            self.geo.update(mesh, &self.trial);
            let e = model.energy_of(&self.geo);
            let positive = self.geo.area.iter().all(|&a| a > 0.0);
            if positive && e <= e0 + 1e-4 * t * slope + slack {
                break;
            }
            t *= 0.5;
        }
        let step: Vec<Vec2> = d.iter().map(|di| t * di).collect();
        pos.copy_from_slice(&self.trial);
        self.last = Some((step, g));
        t * dmax
    }
}
