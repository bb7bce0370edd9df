//! A fixed number of force passes on a perturbed hexagonal patch, for counting instructions
//! (a measure of the kernel's work that other jobs on the machine cannot disturb):
//!
//!     RAYON_NUM_THREADS=1 valgrind --tool=callgrind --collect-atstart=no \
//!         --toggle-collect='*VertexModel*forces*' \
//!         target/release/examples/force_passes 100 100 20
//!
//! Arguments: cols, rows, passes, and `per-cell` to give every cell its own k and chi.

use std::hint::black_box;

use tissue_core::builders::hexagonal_patch;
use tissue_core::{CellGeometry, Vec2, VertexModel};

fn main() {
    let mut args = std::env::args().skip(1);
    let mut next = |d: usize| args.next().map_or(d, |s| s.parse().expect("a number"));
    let (cols, rows, passes) = (next(100), next(100), next(20));
    let mut t = hexagonal_patch(cols, rows).expect("hexagonal patch");
    if std::env::args().nth(4).as_deref() == Some("per-cell") {
        let n = t.n_cells();
        let k: Vec<Option<f64>> = (0..n).map(|c| Some(1.0 + 0.1 * (c % 7) as f64)).collect();
        let chi: Vec<Option<f64>> = (0..n).map(|c| Some(3.6 + 0.02 * (c % 5) as f64)).collect();
        t.set_cell_param(0, Some(&k)).expect("k");
        t.set_cell_param(3, Some(&chi)).expect("chi");
    }
    let mut pos = t.positions();
    for (i, p) in pos.iter_mut().enumerate() {
        let s = (i as f64 * 0.618_033_988_7).fract() - 0.5;
        *p += Vec2::new(0.03 * s, -0.02 * s);
    }
    let model = VertexModel::new(0.5, 3.7).expect("valid parameters");
    let (mut geo, mut out) = (CellGeometry::default(), vec![Vec2::zeros(); pos.len()]);
    for _ in 0..passes {
        model.forces(black_box(t.mesh()), black_box(&pos), &mut geo, &mut out);
        black_box(&mut out);
    }
    println!(
        "{} vertices, {passes} passes, sum fx {:e}",
        pos.len(),
        out.iter().map(|f| f.x).sum::<f64>()
    );
}
