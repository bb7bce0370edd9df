//! Force-pass benchmark: `VertexModel::forces` on hexagonal patches of ~1e3 .. 1e6 cells,
//! with 1 and 2 rayon threads, for a tissue of the scalar model (`threads/N`) and for one whose
//! cells have their own k and chi (`per_cell_threads/N`, crate::cell_params).
//!
//!     cargo bench -p tissue-core --bench forces            # full run (~1-2 min on 2 cores)
//!     cargo bench -p tissue-core --bench forces -- --test  # smoke test: one pass per case
//!     cargo bench -p tissue-core --bench forces -- 1000000cells  # only the 1e6-cell cases
//!
//! Throughput is reported in elements = vertices, so criterion's `thrpt` line is vertices per
//! second. At the end a plain table of ns per vertex per force pass is printed, computed from
//! the very samples criterion measured (elapsed / iterations of each sample): the median, and
//! the fastest sample, which is the least disturbed estimate on a machine shared with other
//! jobs (with 2 cores, any other busy process makes the 2-thread case fall back to ~1 thread).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput};
use tissue_core::builders::{hexagonal_patch, unit_hexagon_edge};
use tissue_core::{CellGeometry, Tissue, Vec2, VertexModel};

/// (cols, rows) of the patches: 1024, 10_000, 99_856 and 1_000_000 cells.
const SHAPES: [(usize, usize); 4] = [(32, 32), (100, 100), (316, 316), (1000, 1000)];
const THREADS: [usize; 2] = [1, 2];

/// Sampling settings per size: (sample_size, warm_up, measurement_time).
fn sampling(cells: usize) -> (usize, Duration, Duration) {
    match cells {
        c if c <= 20_000 => (50, Duration::from_millis(1000), Duration::from_secs(3)),
        c if c <= 200_000 => (20, Duration::from_millis(1000), Duration::from_secs(4)),
        // 10 linear samples of an ~80-100 ms pass need 55 passes: ~4.5-5.5 s on one thread.
        _ => (10, Duration::from_millis(1000), Duration::from_secs(6)),
    }
}

/// Tiny deterministic xorshift64 so every run perturbs the lattice identically.
struct XorShift(u64);

impl XorShift {
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    /// Uniform in [-1, 1).
    fn sym(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    }
}

struct Row {
    per_cell: bool,
    cells: usize,
    vertices: usize,
    threads: usize,
    /// (iterations, elapsed) of every call criterion made to the routine, warm-up included.
    calls: Vec<(u64, Duration)>,
    sample_size: usize,
}

impl Row {
    /// Nanoseconds per force pass of each of criterion's measurement samples (the last
    /// `sample_size` calls; warm-up calls come first), sorted.
    fn per_pass(&self) -> Vec<f64> {
        let skip = self.calls.len().saturating_sub(self.sample_size);
        let mut per: Vec<f64> = self.calls[skip..]
            .iter()
            .filter(|(n, _)| *n > 0)
            .map(|(n, d)| d.as_nanos() as f64 / *n as f64)
            .collect();
        per.sort_by(f64::total_cmp);
        per
    }

    /// Median over the samples of ns per pass.
    fn median(&self) -> Option<f64> {
        let per = self.per_pass();
        let m = per.len() / 2;
        match per.len() {
            0 => None,
            n if n % 2 == 1 => Some(per[m]),
            _ => Some(0.5 * (per[m - 1] + per[m])),
        }
    }

    /// Fastest sample's ns per pass: on a shared machine the least disturbed estimate.
    fn best(&self) -> Option<f64> {
        self.per_pass().first().copied()
    }
}

/// One benchmark tissue: the patch, its perturbed positions and the reused scratch.
struct Case {
    tissue: Tissue,
    pos: Vec<Vec2>,
    geo: CellGeometry,
    out: Vec<Vec2>,
}

impl Case {
    fn new(model: &VertexModel, cols: usize, rows: usize, per_cell: bool) -> Case {
        let mut tissue = hexagonal_patch(cols, rows).expect("hexagonal patch");
        if per_cell {
            let n = tissue.n_cells();
            let k: Vec<Option<f64>> = (0..n).map(|c| Some(1.0 + 0.1 * (c % 7) as f64)).collect();
            let chi: Vec<Option<f64>> = (0..n).map(|c| Some(3.6 + 0.02 * (c % 5) as f64)).collect();
            tissue.set_cell_param(0, Some(&k)).expect("k");
            tissue.set_cell_param(3, Some(&chi)).expect("chi");
        }
        let mesh = tissue.mesh();
        assert_eq!(mesh.n_cells(), cols * rows);
        assert_eq!(mesh.n_vertices(), patch_vertices(cols, rows));

        // Perturb by up to 5% of the hexagon edge (~0.62) in each coordinate.
        let mut rng = XorShift(0x9E37_79B9_7F4A_7C15 ^ (cols * rows) as u64);
        let amp = 0.05 * unit_hexagon_edge();
        let pos: Vec<Vec2> = tissue
            .positions()
            .into_iter()
            .map(|p| p + amp * Vec2::new(rng.sym(), rng.sym()))
            .collect();

        // One untimed pass as a sanity check (and to size the scratch): finite forces that
        // sum to ~0, by translation invariance of the energy.
        let mut geo = CellGeometry::default();
        let mut out = vec![Vec2::zeros(); pos.len()];
        model.forces(mesh, &pos, &mut geo, &mut out);
        let net: Vec2 = out.iter().sum();
        assert!(out.iter().all(|f| f.x.is_finite() && f.y.is_finite()));
        assert!(
            net.norm() < 1e-8 * pos.len() as f64,
            "net force {net} is not ~0"
        );
        Case {
            tissue,
            pos,
            geo,
            out,
        }
    }
}

/// Vertex count of a `cols` x `rows` hexagonal patch, so that throughput can be declared
/// before the tissue is built (it is built lazily: filtered-out or `--list`ed cases cost
/// nothing). Checked against the mesh in [`Case::new`].
fn patch_vertices(cols: usize, rows: usize) -> usize {
    2 * (cols * rows + cols + rows)
}

fn bench_forces(c: &mut Criterion, rows: &mut Vec<Row>) {
    // Typical solid-like parameters; the timing does not depend on them.
    let model = VertexModel::new(0.5, 3.7).expect("valid parameters");
    for (cols, rows_) in SHAPES {
        let cells = cols * rows_;
        let nv = patch_vertices(cols, rows_);
        let mut cases: [Option<Case>; 2] = [None, None];

        let (sample_size, warm_up, measurement) = sampling(cells);
        let mut group = c.benchmark_group(format!("forces_{cells}cells"));
        group
            .throughput(Throughput::Elements(nv as u64))
            .sample_size(sample_size)
            .warm_up_time(warm_up)
            .measurement_time(measurement);

        for (per_cell, threads) in [false, true]
            .into_iter()
            .flat_map(|p| THREADS.map(|t| (p, t)))
        {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("rayon pool");
            let mut calls = Vec::new();
            let id = if per_cell {
                "per_cell_threads"
            } else {
                "threads"
            };
            group.bench_function(BenchmarkId::new(id, threads), |b| {
                let Case {
                    tissue,
                    pos,
                    geo,
                    out,
                } = cases[usize::from(per_cell)]
                    .get_or_insert_with(|| Case::new(&model, cols, rows_, per_cell));
                let mesh = tissue.mesh();
                b.iter_custom(|iters| {
                    let elapsed = pool.install(|| {
                        let t0 = Instant::now();
                        for _ in 0..iters {
                            model.forces(black_box(mesh), black_box(&*pos), geo, out);
                            black_box(&mut *out);
                        }
                        t0.elapsed()
                    });
                    calls.push((iters, elapsed));
                    elapsed
                });
            });
            if !calls.is_empty() {
                rows.push(Row {
                    per_cell,
                    cells,
                    vertices: nv,
                    threads,
                    calls,
                    sample_size,
                });
            }
        }
        group.finish();
    }
}

fn print_table(rows: &[Row]) {
    if rows.is_empty() {
        return;
    }
    println!();
    println!("force pass, ns per vertex: median and fastest of criterion's samples");
    println!(
        "{:>8}  {:>9}  {:>9}  {:>7}  {:>10}  {:>10}  {:>10}  {:>8}",
        "per-cell", "cells", "vertices", "threads", "ns/vertex", "best ns/v", "ms/pass", "speed-up"
    );
    for r in rows {
        let (Some(med), Some(best)) = (r.median(), r.best()) else {
            continue;
        };
        let one = rows
            .iter()
            .find(|o| o.cells == r.cells && o.threads == 1 && o.per_cell == r.per_cell)
            .and_then(Row::median);
        let speed = match one {
            Some(t1) if r.threads != 1 => format!("{:.2}x", t1 / med),
            _ => "-".to_string(),
        };
        let nv = r.vertices as f64;
        println!(
            "{:>8}  {:>9}  {:>9}  {:>7}  {:>10.2}  {:>10.2}  {:>10.4}  {:>8}",
            if r.per_cell { "yes" } else { "no" },
            r.cells,
            r.vertices,
            r.threads,
            med / nv,
            best / nv,
            med * 1e-6,
            speed
        );
    }
    println!("(speed-up: median 1-thread time / median time; ms/pass is the median)");
}

fn main() {
    // Criterion only measures under `cargo bench` (which passes `--bench`) without `--test`,
    // `--list` or `--profile-time`; `cargo test --benches` and `-- --test` run each case once,
    // so the numbers would be meaningless and no table is printed.
    let args: Vec<String> = std::env::args().collect();
    let has = |flag: &str| {
        args.iter()
            .any(|a| a == flag || a.starts_with(&format!("{flag}=")))
    };
    let measuring = has("--bench") && !has("--test") && !has("--list") && !has("--profile-time");
    let mut c = Criterion::default().configure_from_args();
    let mut rows = Vec::new();
    bench_forces(&mut c, &mut rows);
    c.final_summary();
    if measuring {
        print_table(&rows);
    }
}
