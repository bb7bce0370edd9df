//! Overdamped forward Euler on Eq (3), gamma = 1: r <- r + dt F (the paper's scheme).

use crate::geometry::Vec2;

use super::vectors::max_over;

pub(super) struct Euler {
    pub dt: f64,
}

impl Euler {
    /// One step with masked forces `f`; returns the largest vertex displacement.
    pub(super) fn step(&mut self, pos: &mut [Vec2], f: &[Vec2]) -> f64 {
        let dt = self.dt;
        let step2 = max_over(pos, f, |x, g| {
            *x += dt * g;
            g.norm_squared()
        });
        dt * step2.sqrt()
    }
}
