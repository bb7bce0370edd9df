//! Rust-only scale run: build a `side` x `side` hexagonal patch, relax it briefly, compute
//! the cell stresses, and print the peak resident memory (VmHWM) after each phase.
//!
//!     cargo run --release -p tissue-core --example scale -- 1000 [relax iterations, 200]

use std::time::Instant;

use tissue_core::builders::hexagonal_patch;
use tissue_core::{relax, Constraints, RelaxOptions, VertexModel};

/// (current, peak) resident set in MiB, from /proc/self/status (Linux).
fn rss_mib() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
            .map_or(f64::NAN, |kib| kib / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let side: usize = args.next().map_or(1000, |s| s.parse().expect("side"));
    let iters: usize = args.next().map_or(200, |s| s.parse().expect("iterations"));
    let (base, _) = rss_mib();
    let report = |phase: &str, t0: Instant, cells: usize| {
        let (cur, peak) = rss_mib();
        println!(
            "{phase:8} {:7.2} s   rss {:7.1} MiB   peak {:7.1} MiB   peak {:5.0} B/cell",
            t0.elapsed().as_secs_f64(),
            cur - base,
            peak - base,
            (peak - base) * 1048576.0 / cells as f64
        );
    };
    let t0 = Instant::now();
    let mut t = hexagonal_patch(side, side).expect("patch");
    let cells = t.n_cells();
    report("build", t0, cells);
    let t0 = Instant::now();
    t.mesh();
    report("mesh", t0, cells);
    let model = VertexModel::new(0.16, 3.7).expect("model");
    let opts = RelaxOptions {
        max_iter: iters,
        tol: 1e-6,
        ..Default::default()
    };
    let t0 = Instant::now();
    // Stops at max_iter with a convergence error; only the memory and time matter here.
    let _ = relax(&mut t, &model, &Constraints::new(), &opts, &mut || false);
    report("relax", t0, cells);
    let t0 = Instant::now();
    let s = model.cell_stresses(t.mesh(), &t.positions());
    assert_eq!(s.len(), cells);
    report("stress", t0, cells);
}
