//! The Newton solver (newton.rs, `Solver::Newton`): the same equilibria as FIRE on free,
//! clamped and periodic tissues; quadratic convergence; the same T1 transitions as FIRE in a
//! stretched strip; indefinite starts; bitwise independence of the thread count; options.

use crate::common;

use common::{perturb, perturbed_patch, Rng};
use nalgebra::{DMatrix, SymmetricEigen};
use tissue_core::builders::{hexagonal_patch, hexagonal_periodic};
use tissue_core::hessian::reduced_hessian_csr;
use tissue_core::scene::{Scene, T1Options};
use tissue_core::solvers::masked_residual;
use tissue_core::{relax, Constraints, RelaxOptions};
use tissue_core::{CoreError, Solver, Tissue, Vec2, VertexModel};

fn model() -> VertexModel {
    VertexModel::new(0.16, 3.7).unwrap()
}

fn opts(solver: Solver, tol: f64) -> RelaxOptions {
    RelaxOptions {
        solver,
        tol,
        max_iter: 1_000_000,
    }
}

fn max_diff(a: &[Vec2], b: &[Vec2]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

/// max |R a + t - b| for the rigid motion (R, t) that best maps `a` onto `b` (least squares):
/// a free tissue's equilibria form a manifold of rigid motions, and Newton and FIRE may end at
/// different points of it.
fn max_diff_modulo_rigid_motion(a: &[Vec2], b: &[Vec2], rotate: bool) -> f64 {
    let n = a.len() as f64;
    let (ca, cb) = (a.iter().sum::<Vec2>() / n, b.iter().sum::<Vec2>() / n);
    let (mut s, mut c) = (0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        let (p, q) = (p - ca, q - cb);
        s += p.x * q.y - p.y * q.x;
        c += p.dot(&q);
    }
    let th = if rotate { s.atan2(c) } else { 0.0 };
    let (sn, cs) = th.sin_cos();
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            let p = p - ca;
            (Vec2::new(cs * p.x - sn * p.y, sn * p.x + cs * p.y) + cb - q).norm()
        })
        .fold(0.0, f64::max)
}

type EventLog = Vec<(i64, [u32; 2], [i64; 4])>;

/// Relaxed free patch stretched affinely by `stretch` along x, the vertices within 0.6 of
/// either end clamped in x and y.
fn clamped_strip(cols: usize, rows: usize, stretch: f64) -> (Tissue, Constraints) {
    let mut t = hexagonal_patch(cols, rows).unwrap();
    relax(
        &mut t,
        &model(),
        &Constraints::new(),
        &opts(Solver::Fire(Default::default()), 1e-10),
        &mut || false,
    )
    .unwrap();
    let pos = t.positions();
    let (xmin, xmax) = pos
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.x), a.1.max(p.x)));
    let keys = t.mesh().vertex_keys.clone();
    let mut cons = Constraints::new();
    for (i, p) in pos.iter().enumerate() {
        if p.x < xmin + 0.6 || p.x > xmax - 0.6 {
            cons.fix(keys[i], true, true);
        }
    }
    let stretched: Vec<Vec2> = pos
        .iter()
        .map(|p| Vec2::new(xmin + stretch * (p.x - xmin), p.y))
        .collect();
    t.set_positions(&stretched);
    (t, cons)
}

/// Residuals after 0, 1, 2, ... Newton iterations, until converged to `tol` (each run is
/// deterministic, so a run capped at k iterations is the first k iterations of a longer one).
fn residual_history(t: &Tissue, cons: &Constraints, tol: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..60 {
        let mut tk = t.clone();
        let o = RelaxOptions {
            solver: Solver::newton(),
            tol,
            max_iter: k,
        };
        match relax(&mut tk, &model(), cons, &o, &mut || false) {
            Ok(r) => {
                out.push(r.residual);
                return out;
            }
            Err(CoreError::Convergence { residual, .. }) => {
                if out.is_empty() {
                    let mut f = common::forces(t, &model());
                    out.push(masked_residual(&mut f, &cons.free_mask(t.mesh())));
                }
                out.push(residual)
            }
            Err(e) => panic!("{e}"),
        }
    }
    panic!("no convergence in 60 iterations: {out:?}");
}

#[test]
fn newton_finds_the_fire_equilibrium_of_a_clamped_strip() {
    let (t0, cons) = clamped_strip(10, 5, 1.15);
    // At tol 1e-10 the two differ by ~3e-8, FIRE's own error (residual / softest stiffness);
    // at 1e-12 both are within 1e-10 of the exact equilibrium.
    let mut a = t0.clone();
    let ra = relax(
        &mut a,
        &model(),
        &cons,
        &opts(Solver::newton(), 1e-12),
        &mut || false,
    )
    .unwrap();
    let mut b = t0.clone();
    let rb = relax(
        &mut b,
        &model(),
        &cons,
        &opts(Solver::Fire(Default::default()), 1e-12),
        &mut || false,
    )
    .unwrap();
    assert!(ra.residual < 1e-12 && rb.residual < 1e-12);
    assert!(
        ra.iterations <= 12,
        "Newton took {} iterations",
        ra.iterations
    );
    let d = max_diff(&a.positions(), &b.positions());
    assert!(d < 1e-9, "Newton and FIRE equilibria differ by {d:e}");
}

#[test]
fn newton_finds_the_fire_equilibrium_of_a_free_perturbed_patch() {
    let t0 = perturbed_patch(7, 6, 0.08, 11);
    let cons = Constraints::new();
    let mut a = t0.clone();
    let ra = relax(
        &mut a,
        &model(),
        &cons,
        &opts(Solver::newton(), 1e-12),
        &mut || false,
    )
    .unwrap();
    let mut b = t0.clone();
    relax(
        &mut b,
        &model(),
        &cons,
        &opts(Solver::Fire(Default::default()), 1e-12),
        &mut || false,
    )
    .unwrap();
    assert!(
        ra.iterations <= 15,
        "Newton took {} iterations",
        ra.iterations
    );
    let d = max_diff_modulo_rigid_motion(&a.positions(), &b.positions(), true);
    assert!(d < 1e-8, "Newton and FIRE equilibria differ by {d:e}");
}

#[test]
fn newton_converges_quadratically() {
    let (t0, cons) = clamped_strip(10, 5, 1.1);
    let r = residual_history(&t0, &cons, 1e-12);
    // Once in the quadratic basin each residual is at most C r^2 of the previous one.
    // The last three steps: r_{k+1} <= C r_k^2 (C ~ 2e2 .. 1e3 here; a linear rate would give
    // r_{k+1} ~ r_k).
    assert!(r.len() >= 4 && r.len() <= 12, "residuals {r:?}");
    for w in r[r.len() - 4..].windows(2) {
        // (A residual at the round-off floor, ~1e-15, follows no rate.)
        assert!(
            w[1] < 1e-13 || w[1] < 1e4 * w[0] * w[0],
            "not quadratic: {r:?}"
        );
    }
}

#[test]
fn newton_relaxes_a_periodic_tissue_to_the_fire_equilibrium() {
    let mut t0 = hexagonal_periodic(6, 6).unwrap();
    let l = t0.periodic_box().unwrap();
    t0.set_box(Vec2::new(1.1 * l.x, l.y / 1.1), true).unwrap();
    perturb(&mut t0, 0.05, &mut Rng::new(4));
    let cons = Constraints::new();
    let mut a = t0.clone();
    let ra = relax(
        &mut a,
        &model(),
        &cons,
        &opts(Solver::newton(), 1e-12),
        &mut || false,
    )
    .unwrap();
    let mut b = t0.clone();
    relax(
        &mut b,
        &model(),
        &cons,
        &opts(Solver::Fire(Default::default()), 1e-12),
        &mut || false,
    )
    .unwrap();
    assert!(ra.residual < 1e-12 && ra.iterations <= 20, "{ra:?}");
    // A torus has translations (not rotations) as its rigid motions.
    let d = max_diff_modulo_rigid_motion(&a.positions(), &b.positions(), false);
    assert!(d < 1e-8, "Newton and FIRE equilibria differ by {d:e}");
}

/// Smallest eigenvalue of the (reduced) Hessian, dense.
fn min_eigenvalue(t: &Tissue, m: &VertexModel, cons: &Constraints) -> f64 {
    let (h, _) = reduced_hessian_csr(m, t.mesh(), &t.positions(), cons);
    let mut a = DMatrix::<f64>::zeros(h.n_rows, h.n_cols);
    for r in 0..h.n_rows {
        for k in h.indptr[r]..h.indptr[r + 1] {
            a[(r, h.indices[k] as usize)] = h.data[k];
        }
    }
    SymmetricEigen::new(a)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn newton_leaves_an_indefinite_start_for_a_minimum() {
    // A strongly sheared clamped patch: the Hessian at the start is indefinite.
    let m = model();
    let (mut t, cons) = clamped_strip(6, 4, 1.0);
    let pos: Vec<Vec2> = t
        .positions()
        .iter()
        .map(|p| Vec2::new(p.x + 0.35 * p.y, p.y))
        .collect();
    let free = cons.free_mask(t.mesh());
    let sheared: Vec<Vec2> = t
        .positions()
        .iter()
        .zip(&pos)
        .zip(&free)
        .map(|((p, q), f)| if f.x == 0.0 { *p } else { *q })
        .collect();
    t.set_positions(&sheared);
    perturb(&mut t, 0.02, &mut Rng::new(1));
    // The perturbation moved the clamped vertices too; clamps only hold where they are.
    assert!(
        min_eigenvalue(&t, &m, &cons) < 0.0,
        "start is not indefinite"
    );
    let r = relax(
        &mut t,
        &m,
        &cons,
        &opts(Solver::newton(), 1e-10),
        &mut || false,
    )
    .unwrap();
    let mut f = common::forces(&t, &m);
    let res = masked_residual(&mut f, &cons.free_mask(t.mesh()));
    assert!(
        res < 1e-10 && r.residual == res,
        "reported {r:?}, actual {res:e}"
    );
    let lam = min_eigenvalue(&t, &m, &cons);
    assert!(lam > 0.0, "converged to a saddle: min eigenvalue {lam:e}");
}

#[test]
fn newton_converges_or_errs_when_the_lattice_is_unstable() {
    // chi well above the rigidity transition: the hexagonal state is not a minimum. Newton must
    // end with a true equilibrium (residual below tol, re-checked here) or an error.
    let m = VertexModel::new(0.5, 4.4).unwrap();
    let mut t = perturbed_patch(6, 5, 0.05, 3);
    let cons = Constraints::new();
    let o = RelaxOptions {
        solver: Solver::newton(),
        tol: 1e-9,
        max_iter: 2000,
    };
    match relax(&mut t, &m, &cons, &o, &mut || false) {
        Ok(r) => {
            let mut f = common::forces(&t, &m);
            let res = masked_residual(&mut f, &cons.free_mask(t.mesh()));
            assert!(
                res < 1e-9 && r.residual == res,
                "reported {r:?}, actual {res:e}"
            );
        }
        Err(CoreError::Convergence { residual, .. }) => assert!(residual >= 1e-9),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn newton_is_bitwise_identical_for_1_and_2_threads() {
    let o = RelaxOptions {
        solver: Solver::newton(),
        tol: 1e-300,
        max_iter: 4,
    };
    let run = |n: usize| {
        let mut t = perturbed_patch(60, 60, 0.1, 3); // 7440 vertices: the parallel paths run
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| {
                let _ = relax(&mut t, &model(), &Constraints::new(), &o, &mut || false);
            });
        t.positions()
    };
    let (p1, p2) = (run(1), run(2));
    assert!(p1
        .iter()
        .zip(&p2)
        .all(|(a, b)| a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits()));
    assert!(
        p1 != perturbed_patch(60, 60, 0.1, 3).positions(),
        "the solver moved nothing"
    );
}

/// A clamped strip pulled at its right grip by the displacements `du` (one per loading step)
/// with T1s on; the log of (step, vertices, cells) of every transition and the final positions.
fn stretch_run(solver: Solver, du: &[f64]) -> (EventLog, Vec<Vec2>) {
    let (mut t, _) = clamped_strip(8, 4, 1.0);
    let pos = t.positions();
    let (xmin, xmax) = pos
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.x), a.1.max(p.x)));
    let mut scene = Scene::new(model(), opts(solver, 1e-10), Some(T1Options::default())).unwrap();
    let left: Vec<usize> = (0..pos.len()).filter(|&i| pos[i].x < xmin + 0.6).collect();
    let right: Vec<usize> = (0..pos.len()).filter(|&i| pos[i].x > xmax - 0.6).collect();
    scene.set_group(&t, "left", &left).unwrap();
    scene.set_group(&t, "right", &right).unwrap();
    scene.fix_group("left", true, true).unwrap();
    scene.fix_group("right", true, true).unwrap();
    // Move the clamped vertices a little at random: the strip's mirror symmetries would
    // otherwise leave the choice between mirror-image edges to round-off.
    let mut rng = Rng::new(7);
    let mut p = t.positions();
    for &v in left.iter().chain(&right) {
        p[v] += Vec2::new(0.03 * rng.sym(), 0.03 * rng.sym());
    }
    t.set_positions(&p);
    let mut u = 0.0;
    for (step, &d) in du.iter().enumerate() {
        u += d;
        scene
            .move_group(&mut t, "right", Vec2::new(d, 0.0))
            .unwrap();
        scene
            .solve(
                &mut t,
                step as i64 + 1,
                1.0 + u / (xmax - xmin),
                &mut || false,
            )
            .unwrap();
    }
    let log = scene
        .events
        .iter()
        .map(|e| (e.step, e.vertices, e.cells))
        .collect();
    (log, t.positions())
}

#[test]
fn newton_makes_the_same_transitions_as_fire_in_a_stretched_strip() {
    // Ten coarse steps to a stretch of ~1.29 (no transition yet), then quasi-static steps of
    // 0.15 % of the length through the first T1s. (With coarse steps FIRE's inertia makes an
    // edge overshoot below the collapse threshold a step earlier than the equilibrium path.)
    let mut du = vec![0.25; 10];
    du.extend(std::iter::repeat_n(0.0125, 80));
    let (fire_log, _) = stretch_run(Solver::Fire(Default::default()), &du);
    let (newton_log, _) = stretch_run(Solver::newton(), &du);
    eprintln!("FIRE:   {fire_log:?}\nNewton: {newton_log:?}");
    assert!(!fire_log.is_empty(), "no transition");
    let first = fire_log[0].0;
    assert!(first > 10, "first T1 at step {first}");
    // Every step up to the first T1 relaxed to the same equilibrium.
    let (before_fire, p_fire) =
        stretch_run(Solver::Fire(Default::default()), &du[..first as usize - 1]);
    let (before_newton, p_newton) = stretch_run(Solver::newton(), &du[..first as usize - 1]);
    assert!(before_fire.is_empty() && before_newton.is_empty());
    let d = max_diff(&p_fire, &p_newton);
    assert!(d < 1e-7, "equilibria before the first T1 differ by {d:e}");
    // The first T1 starts a cascade across the strip within the same solve. Its first
    // transitions are the same; further on, which of two neighbouring edges of the unstable
    // band collapses first depends on the relaxation path (FIRE's inertia vs Newton's
    // descent), so the logs are compared up to there (docs/newton.md).
    assert_eq!(fire_log.len(), newton_log.len(), "cascade lengths");
    assert!(fire_log.iter().chain(&newton_log).all(|e| e.0 == first));
    assert_eq!(fire_log[..2], newton_log[..2]);
}

#[test]
fn newton_options_are_validated_and_serialized_after_the_other_solvers() {
    let bad = |solver| opts(solver, 1e-8).validate().is_err();
    assert!(bad(Solver::Newton {
        max_step: 0.0,
        min_shift: 1e-3
    }));
    assert!(bad(Solver::Newton {
        max_step: f64::INFINITY,
        min_shift: 1e-3
    }));
    assert!(bad(Solver::Newton {
        max_step: 0.1,
        min_shift: 0.0
    }));
    assert!(bad(Solver::Newton {
        max_step: 0.1,
        min_shift: f64::NAN
    }));
    assert!(opts(Solver::newton(), 1e-8).validate().is_ok());
    // The variant tags of the older solvers are unchanged: Newton is appended.
    let tag =
        |s: &Solver| u32::from_le_bytes(bincode::serialize(s).unwrap()[..4].try_into().unwrap());
    assert_eq!(tag(&Solver::Euler { dt: 0.1 }), 0);
    assert_eq!(tag(&Solver::Fire(Default::default())), 1);
    assert_eq!(tag(&Solver::lbfgs()), 2);
    assert_eq!(tag(&Solver::newton()), 3);
    let back: Solver =
        bincode::deserialize(&bincode::serialize(&Solver::newton()).unwrap()).unwrap();
    assert_eq!(back, Solver::newton());
}

#[test]
fn cached_structure_does_not_change_results() {
    // The symbolic factorization is cached per thread between relaxations (newton.rs): a
    // relaxation that finds it warm gives the bits of one on a fresh thread.
    let (t0, cons) = clamped_strip(10, 5, 1.12);
    let o = opts(Solver::newton(), 1e-10);
    let run = || {
        let mut t = t0.clone();
        relax(&mut t, &model(), &cons, &o, &mut || false).unwrap();
        t.positions()
    };
    let cold = std::thread::scope(|s| s.spawn(run).join().unwrap());
    let (first, warm) = (run(), run());
    tissue_core::solvers::release_cached_structure();
    let bits = |p: &[Vec2]| {
        p.iter()
            .flat_map(|v| [v.x.to_bits(), v.y.to_bits()])
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&cold), bits(&first));
    assert_eq!(bits(&cold), bits(&warm));
}
