//! Hessian benchmark (docs/newton.md): assembling the Hessian's values on a reused pattern
//! against one force pass, on hexagonal patches of ~1e3, 1e4 and 1e5 cells, and the sparse
//! Cholesky factorization (symbolic, numeric) the Newton solver runs on it.
//!
//!     cargo bench -p tissue-core --bench hessian            # full run (~2 min on 2 cores)
//!     cargo bench -p tissue-core --bench hessian -- --test  # smoke test: one pass per case
//!
//! Criterion reports throughput in vertices per second. At the end a plain table is printed
//! from separate timings (the fastest of several runs, the least disturbed estimate on a shared
//! machine): ns per vertex of a force pass and of an assembly, their ratio, and the
//! factorization times. Everything on the calling thread's rayon pool (2 threads here); the
//! factorization is sequential.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use tissue_core::builders::hexagonal_patch;
use tissue_core::hessian::{FreeDofs, HessianPattern, ReducedPattern};
use tissue_core::{CellGeometry, Tissue, Vec2, VertexModel};

/// (cols, rows): 324 (the default strip's size), 1024, 10_000 and 99_856 cells.
const SHAPES: [(usize, usize); 4] = [(18, 18), (32, 32), (100, 100), (316, 316)];
/// The numeric factorization is benchmarked up to this many cells (1e5 cells: ~4e5 DOFs,
/// seconds per factorization; timed once for the table instead).
const FACTOR_MAX_CELLS: usize = 20_000;

/// A regular patch stretched by 5 % along x. Its Hessian is indefinite (the pressure term is),
/// so the factorization is timed on H + mean(diag) I: the same pattern and ordering, hence the
/// same work, as a factorization the Newton solver does.
fn tissue(cols: usize, rows: usize) -> Tissue {
    let mut t = hexagonal_patch(cols, rows).expect("patch");
    let pos: Vec<Vec2> = t
        .positions()
        .iter()
        .map(|p| Vec2::new(1.05 * p.x, p.y))
        .collect();
    t.set_positions(&pos);
    t
}

struct Case {
    t: Tissue,
    pattern: HessianPattern,
    reduced: ReducedPattern,
    full: Vec<f64>,
    values: Vec<f64>,
}

impl Case {
    fn new(cols: usize, rows: usize, m: &VertexModel) -> Self {
        let t = tissue(cols, rows);
        let mut pattern = HessianPattern::new(t.mesh());
        let mut full = vec![0.0; pattern.nnz()];
        pattern.assemble(m, t.mesh(), &t.positions(), &mut full);
        let free = FreeDofs::from_mask(&vec![Vec2::new(1.0, 1.0); t.n_vertices()]);
        let reduced = ReducedPattern::new(&pattern, free, true);
        let mut values = Vec::new();
        reduced.gather(&full, &mut values);
        let mean = reduced
            .diagonal
            .iter()
            .map(|&k| values[k as usize])
            .sum::<f64>()
            / reduced.free.len() as f64;
        for &k in &reduced.diagonal {
            values[k as usize] += mean;
        }
        Case {
            t,
            pattern,
            reduced,
            full,
            values,
        }
    }

    fn symbolic_structure(&self) -> SymbolicSparseColMatRef<'_, u32> {
        let n = self.reduced.free.len();
        SymbolicSparseColMatRef::new_checked(
            n,
            n,
            &self.reduced.indptr,
            None,
            &self.reduced.indices,
        )
    }

    fn symbolic(&self) -> SymbolicCholesky<u32> {
        self.symbolic_with(SupernodalThreshold::FORCE_SUPERNODAL)
    }

    fn symbolic_with(&self, threshold: SupernodalThreshold) -> SymbolicCholesky<u32> {
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: threshold,
            ..Default::default()
        };
        factorize_symbolic_cholesky(
            self.symbolic_structure(),
            Side::Lower,
            SymmetricOrdering::Amd,
            params,
        )
        .unwrap()
    }
}

/// One numeric factorization of the case's matrix.
fn numeric(case: &Case, sym: &SymbolicCholesky<u32>, l: &mut [f64], mem: &mut MemBuffer) {
    let a = SparseColMatRef::new(case.symbolic_structure(), &case.values);
    sym.factorize_numeric_llt::<f64>(
        l,
        a,
        Side::Lower,
        LltRegularization::default(),
        Par::Seq,
        MemStack::new(mem),
        Default::default(),
    )
    .expect("positive definite");
}

/// One solve with the factor `l` of `sym` (a right-hand side of ones).
fn solve(sym: &SymbolicCholesky<u32>, l: &[f64], rhs: &mut [f64], mem: &mut MemBuffer) {
    rhs.iter_mut().for_each(|x| *x = 1.0);
    let n = rhs.len();
    LltRef::<u32, f64>::new(sym, l).solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(rhs, n, 1),
        Par::Seq,
        MemStack::new(mem),
    );
}

/// Numeric factorization and one solve of the case's matrix with `sym` (ms each).
fn factor_and_solve(case: &Case, sym: &SymbolicCholesky<u32>, reps: usize) -> (f64, f64) {
    let mut l = vec![0.0; sym.len_val()];
    let req = sym
        .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
        .or(sym.solve_in_place_scratch::<f64>(1, Par::Seq));
    let mut mem = MemBuffer::new(req);
    let t_num = best_of(reps, || numeric(case, sym, &mut l, &mut mem));
    let mut rhs = vec![0.0; case.reduced.free.len()];
    let t_solve = best_of(5 * reps, || solve(sym, &l, &mut rhs, &mut mem));
    (1e3 * t_num, 1e3 * t_solve)
}

/// Fastest of `reps` runs of `f`, in seconds.
fn best_of(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let smoke = std::env::args().any(|a| a == "--test");
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let mut rows = Vec::new();
    let mut factors = Vec::new();
    for (cols, nrows) in SHAPES {
        let mut case = Case::new(cols, nrows, &m);
        let cells = case.t.n_cells();
        let nv = case.t.n_vertices();
        let pos = case.t.positions();
        let mut group = c.benchmark_group(format!("hessian_{cells}cells"));
        group.throughput(Throughput::Elements(nv as u64));
        group
            .sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(3));
        let mut geo = CellGeometry::default();
        let mut f = vec![Vec2::zeros(); nv];
        group.bench_function(BenchmarkId::new("force_pass", nv), |b| {
            b.iter(|| m.forces(case.t.mesh(), black_box(&pos), &mut geo, &mut f))
        });
        let mut data = vec![0.0; case.pattern.nnz()];
        group.bench_function(BenchmarkId::new("assemble", nv), |b| {
            b.iter(|| {
                case.pattern
                    .assemble(&m, case.t.mesh(), black_box(&pos), &mut data)
            })
        });
        let sym = case.symbolic();
        let mut l = vec![0.0; sym.len_val()];
        let mut mem =
            MemBuffer::new(sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        if cells <= FACTOR_MAX_CELLS {
            group.bench_function(BenchmarkId::new("cholesky_numeric", nv), |b| {
                b.iter(|| numeric(&case, &sym, &mut l, &mut mem))
            });
        }
        group.finish();
        if smoke {
            continue;
        }
        let reps = if cells > FACTOR_MAX_CELLS { 2 } else { 10 };
        let t_force = best_of(50, || m.forces(case.t.mesh(), &pos, &mut geo, &mut f));
        let t_asm = best_of(50, || {
            case.pattern
                .assemble(&m, case.t.mesh(), &pos, &mut case.full)
        });
        let t_pat = best_of(3, || {
            black_box(HessianPattern::new(case.t.mesh()));
        });
        let t_sym = best_of(reps.min(3), || {
            black_box(case.symbolic());
        });
        let t_num = best_of(reps, || numeric(&case, &sym, &mut l, &mut mem));
        // Solves against factorizations: the flow solves several times per factorization
        // (chord iterations, the error filter), so the solve's cost decides as much as the
        // factorization's between supernodal and simplicial.
        factors.push((
            cells,
            factor_and_solve(&case, &sym, reps),
            factor_and_solve(
                &case,
                &case.symbolic_with(SupernodalThreshold::FORCE_SIMPLICIAL),
                reps,
            ),
        ));
        rows.push((
            cells,
            nv,
            case.reduced.free.len(),
            sym.len_val(),
            t_force,
            t_asm,
            t_pat,
            t_sym,
            t_num,
        ));
    }
    c.final_summary();
    if rows.is_empty() {
        return;
    }
    println!("\n| cells | vertices | DOFs | nnz(L) | force pass ns/vertex | assembly ns/vertex | assembly / force pass | pattern ms | symbolic ms | numeric ms |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (cells, nv, n, lnnz, tf, ta, tp, ts, tn) in rows {
        let per = |t: f64| 1e9 * t / nv as f64;
        println!(
            "| {cells} | {nv} | {n} | {lnnz} | {:.1} | {:.1} | {:.1} | {:.2} | {:.1} | {:.1} |",
            per(tf),
            per(ta),
            ta / tf,
            1e3 * tp,
            1e3 * ts,
            1e3 * tn
        );
    }
    println!("\n| cells | supernodal: numeric ms | solve ms | simplicial: numeric ms | solve ms |");
    println!("|---|---|---|---|---|");
    for (cells, (sn, ss), (pn, ps)) in factors {
        println!("| {cells} | {sn:.3} | {ss:.3} | {pn:.3} | {ps:.3} |");
    }
}
