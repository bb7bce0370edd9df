//! Shared helpers for the core's integration tests.
#![allow(dead_code)]

use tissue_core::{builders, CellGeometry, Tissue, Vec2, VertexModel};

/// Deterministic xorshift generator, so tests need no RNG crate and replay exactly.
pub struct Rng(u64);
impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    /// Uniform in [-1, 1).
    pub fn sym(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Move every vertex of `t` by up to `amp` in each direction.
pub fn perturb(t: &mut Tissue, amp: f64, rng: &mut Rng) {
    let pos: Vec<Vec2> = t
        .positions()
        .iter()
        .map(|p| p + Vec2::new(amp * rng.sym(), amp * rng.sym()))
        .collect();
    t.set_positions(&pos);
}

/// A hexagonal patch with every vertex moved by up to `amp` in each direction.
pub fn perturbed_patch(cols: usize, rows: usize, amp: f64, seed: u64) -> Tissue {
    let mut t = builders::hexagonal_patch(cols, rows).unwrap();
    perturb(&mut t, amp, &mut Rng::new(seed));
    t
}

/// Polygons of a tissue in dense order (for from_polygons round trips).
pub fn polygons(t: &Tissue) -> (Vec<Vec2>, Vec<Vec<i64>>) {
    let m = t.mesh();
    let cells = (0..m.n_cells())
        .map(|c| m.cell(c).iter().map(|&v| v as i64).collect())
        .collect();
    (t.positions(), cells)
}

/// Vertex forces of `t` under `m`, dense order.
pub fn forces(t: &Tissue, m: &VertexModel) -> Vec<Vec2> {
    let mut f = vec![Vec2::zeros(); t.n_vertices()];
    m.forces(
        t.mesh(),
        &t.positions(),
        &mut CellGeometry::default(),
        &mut f,
    );
    f
}

/// Max |F - F_fd| / max |F| with central differences of step h.
pub fn fd_error(t: &Tissue, m: &VertexModel) -> f64 {
    let f = forces(t, m);
    let mut pos = t.positions();
    let h = 1e-6;
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for v in 0..pos.len() {
        for ax in 0..2 {
            let x0 = pos[v][ax];
            pos[v][ax] = x0 + h;
            let ep = m.energy(t.mesh(), &pos);
            pos[v][ax] = x0 - h;
            let em = m.energy(t.mesh(), &pos);
            pos[v][ax] = x0;
            let fd = -(ep - em) / (2.0 * h);
            err = err.max((fd - f[v][ax]).abs());
            scale = scale.max(f[v][ax].abs());
        }
    }
    err / scale
}
