//! The engine's other hot operations, on hexagonal and disordered tissues of 1e2 .. 1e6 cells:
//! one relaxation iteration (Euler, FIRE; 1 and 2 threads), the short-edge check, a T1
//! transition with its mesh rebuild, and the mesh rebuild (snapshot compile) alone.
//!
//!     cargo bench -p tissue-core --bench operations              # full run (~10 min on 2 cores)
//!     cargo bench -p tissue-core --bench operations -- --test    # smoke test: each case once
//!     cargo bench -p tissue-core --bench operations -- hex_10000 # one tissue only
//!
//! "Disordered" tissues are the hexagonal patch with T1s applied to a random 5 % of its bulk
//! edges (no two sharing a cell): pentagons, heptagons and octagons mixed in, edge lengths
//! from 0.15 up, as in a relaxed Voronoi tissue (which is built in Python, with scipy; the
//! Python benchmarks cover it). A table of ns per vertex (median and fastest sample) is printed
//! at the end.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput};
use tissue_core::builders::{hexagonal_patch, unit_hexagon_edge};
use tissue_core::scene::Scene;
use tissue_core::solvers::{relax_positions, FireParams, RelaxOptions, Solver};
use tissue_core::Constraints;
use tissue_core::{Mesh, Tissue, Vec2, VertexModel};

const SIDES: [usize; 5] = [10, 32, 100, 316, 1000];
/// Iterations per timed relaxation call (its set-up is amortised over them).
const RELAX_ITERS: usize = 10;

/// A perturbed hexagonal patch, or (disordered) the same with random bulk T1s.
fn tissue(side: usize, disordered: bool) -> Tissue {
    let mut t = hexagonal_patch(side, side).expect("patch");
    let mut rng = common::Rng::new(side as u64);
    if disordered {
        let never = |_| false;
        let mut used = std::collections::HashSet::new();
        // Half-edge keys survive bulk T1s, so the edge list is taken once (asking the mesh
        // after every transition would recompile it each time).
        let edges = t.mesh().edge_halfedges.clone();
        for _ in 0..edges.len() / 20 {
            let h = edges[(rng.next_u64() % edges.len() as u64) as usize];
            let faces = t.faces_around_edge(h);
            if faces.iter().any(|f| f.is_none() || used.contains(f))
                || t.classify_edge(h, &never).is_err()
            {
                continue;
            }
            t.transition(h, 0.15, &never).expect("bulk T1");
            used.extend(faces);
        }
    }
    common::perturb(&mut t, 0.03 * unit_hexagon_edge(), &mut rng);
    t.check().expect("a valid benchmark tissue");
    t
}

struct Row {
    name: String,
    vertices: usize,
    per_op: Vec<f64>, // ns per operation, one per criterion sample
}

fn measure(
    c: &mut Criterion,
    rows: &mut Vec<Row>,
    group: &str,
    op: &str,
    threads: usize,
    vertices: usize,
    ops_per_call: usize,
    mut call: impl FnMut() + Send,
) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let mut calls: Vec<(u64, Duration)> = Vec::new();
    let mut g = c.benchmark_group(group);
    let big = vertices > 500_000;
    g.throughput(Throughput::Elements((vertices * ops_per_call) as u64))
        .sample_size(10)
        .warm_up_time(Duration::from_millis(if big { 200 } else { 500 }))
        .measurement_time(Duration::from_secs(if big { 4 } else { 2 }));
    g.bench_function(BenchmarkId::new(op, format!("{threads}t")), |b| {
        b.iter_custom(|iters| {
            let dt = pool.install(|| {
                let t0 = Instant::now();
                for _ in 0..iters {
                    call();
                }
                t0.elapsed()
            });
            calls.push((iters, dt));
            dt
        })
    });
    g.finish();
    let skip = calls.len().saturating_sub(10);
    let per_op = calls[skip..]
        .iter()
        .map(|(n, d)| d.as_nanos() as f64 / (*n as f64 * ops_per_call as f64))
        .collect();
    rows.push(Row {
        name: format!("{group} {op} {threads}t"),
        vertices,
        per_op,
    });
}

fn bench_tissue(c: &mut Criterion, rows: &mut Vec<Row>, side: usize, disordered: bool) {
    let group = format!(
        "{}_{}",
        if disordered { "disordered" } else { "hex" },
        side * side
    );
    let mut t = tissue(side, disordered);
    let nv = t.n_vertices();
    let model = VertexModel::new(0.16, 3.7).expect("model");
    let free = Constraints::new();
    let start = t.positions();
    for (name, solver) in [
        ("euler_iteration", Solver::Euler { dt: 0.01 }),
        ("fire_iteration", Solver::Fire(FireParams::default())),
    ] {
        // tol below any reachable residual: exactly RELAX_ITERS iterations, then Convergence.
        let opts = RelaxOptions {
            solver,
            tol: 1e-300,
            max_iter: RELAX_ITERS,
        };
        for threads in [1, 2] {
            let mesh = t.mesh();
            let mut pos = start.clone();
            measure(c, rows, &group, name, threads, nv, RELAX_ITERS, || {
                pos.copy_from_slice(&start);
                let r = relax_positions(
                    mesh,
                    &mut pos,
                    &model,
                    &free,
                    &opts,
                    None,
                    None,
                    None,
                    &mut || false,
                );
                black_box(r.is_err());
            });
        }
    }
    measure(c, rows, &group, "edge_check", 1, nv, 1, || {
        black_box(Scene::short_edges(black_box(&t), 0.1).len());
    });
    measure(c, rows, &group, "mesh_rebuild", 1, nv, 1, || {
        black_box(Mesh::compile(black_box(&t)).n_cells());
    });
    // A T1 on a bulk edge in the middle and one on the edge it made, which restores the
    // topology; each followed by the mesh rebuild the next force pass needs.
    let never = |_| false;
    let centre: Vec2 = start.iter().sum::<Vec2>() / nv as f64;
    let mid = (0..t.mesh().edges.len())
        .filter(|&e| {
            t.classify_edge(t.edge_halfedge(e).expect("edge"), &never)
                .is_ok_and(|k| k.name() == "bulk")
        })
        .min_by(|&a, &b| {
            let d = |e: usize| {
                let [p, q] = t.mesh().edges[e];
                (0.5 * (start[p as usize] + start[q as usize]) - centre).norm()
            };
            d(a).total_cmp(&d(b))
        })
        .expect("a bulk edge");
    let h = t.edge_halfedge(mid).expect("edge");
    measure(c, rows, &group, "t1_with_rebuild", 1, nv, 2, || {
        for _ in 0..2 {
            t.transition(h, 0.15, &never).expect("T1");
            black_box(t.mesh().n_cells());
        }
    });
}

fn print_table(rows: &[Row]) {
    println!("\noperation, ns per vertex per operation: median and fastest of criterion's samples");
    println!(
        "{:<44} {:>9} {:>11} {:>11} {:>11}",
        "case", "vertices", "ns/vertex", "best ns/v", "us/op"
    );
    for r in rows {
        let mut p = r.per_op.clone();
        p.sort_by(f64::total_cmp);
        if p.is_empty() {
            continue;
        }
        let med = p[p.len() / 2];
        let nv = r.vertices as f64;
        println!(
            "{:<44} {:>9} {:>11.2} {:>11.2} {:>11.2}",
            r.name,
            r.vertices,
            med / nv,
            p[0] / nv,
            med * 1e-3
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let has = |flag: &str| args.iter().any(|a| a == flag);
    let measuring = has("--bench") && !has("--test") && !has("--list");
    // The filter (first free argument) selects tissues before they are built.
    let filter = args.iter().skip(1).find(|a| !a.starts_with('-')).cloned();
    let mut c = Criterion::default().configure_from_args();
    let mut rows = Vec::new();
    for side in SIDES {
        for disordered in [false, true] {
            let group = format!(
                "{}_{}",
                if disordered { "disordered" } else { "hex" },
                side * side
            );
            if filter.as_ref().is_some_and(|f| !group.contains(f.as_str())) {
                continue;
            }
            bench_tissue(&mut c, &mut rows, side, disordered);
        }
    }
    c.final_summary();
    if measuring {
        print_table(&rows);
    }
}
