//! The overdamped flow (`Solver::Flow`, solvers/flow.rs): its trajectory converges to the
//! exact flow of Eq (3) as path_tol shrinks (against forward Euler at a tiny dt over the same
//! time), the energy never rises along it, it ends at the equilibrium the other solvers find
//! for a unique minimum, and its options are checked.

use crate::common;

use common::perturbed_patch;
use tissue_core::{relax, Constraints, CoreError, RelaxOptions, Solver, Tissue, Vec2, VertexModel};

fn model() -> VertexModel {
    VertexModel::new(0.16, 3.7).unwrap()
}

fn flow_for(path_tol: f64, duration: f64) -> RelaxOptions {
    RelaxOptions {
        solver: Solver::Flow {
            path_tol,
            max_dt: 1e4,
            duration,
        },
        tol: 1e-12,
        max_iter: 1_000_000,
    }
}

fn max_diff(a: &[Vec2], b: &[Vec2]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

/// A strongly perturbed free patch: the flow from it is far from equilibrium for a while.
fn start() -> Tissue {
    perturbed_patch(4, 4, 0.08, 7)
}

/// Forward Euler with `steps` steps of `dt`: the flow at time steps * dt to O(dt).
fn euler_for(t: &mut Tissue, dt: f64, steps: usize) {
    let opts = RelaxOptions {
        solver: Solver::Euler { dt },
        tol: 1e-300,
        max_iter: steps,
    };
    let r = relax(t, &model(), &Constraints::new(), &opts, &mut || false);
    assert!(matches!(r, Err(CoreError::Convergence { iterations, .. }) if iterations == steps));
}

#[test]
fn the_trajectory_converges_to_the_exact_flow() {
    let time = 3.0;
    // Forward Euler at dt 1e-4 and 5e-5, Richardson-extrapolated (2 fine - coarse): its O(dt)
    // error cancels, leaving O(dt^2), far below the flow's; the two Euler runs' own difference
    // (the fine run's error, ~dt) says how far below.
    let mut fine = start();
    euler_for(&mut fine, 5e-5, 60_000);
    let mut coarse = start();
    euler_for(&mut coarse, 1e-4, 30_000);
    let (fine, coarse) = (fine.positions(), coarse.positions());
    let reference: Vec<Vec2> = fine.iter().zip(&coarse).map(|(f, c)| 2.0 * f - c).collect();
    let euler_err = max_diff(&fine, &reference);
    assert!(euler_err < 1e-4, "Euler reference error {euler_err:e}");

    let (mut errors, mut cg_products) = (Vec::new(), 0);
    for path_tol in [1e-2, 1e-3, 1e-4, 1e-5] {
        let mut t = start();
        let r = relax(
            &mut t,
            &model(),
            &Constraints::new(),
            &flow_for(path_tol, time),
            &mut || false,
        )
        .unwrap();
        assert_eq!(r.time, time, "a timed flow ends exactly at its duration");
        errors.push(max_diff(&t.positions(), &reference));
        cg_products += r.cg_products;
    }
    // The short steps went to conjugate gradients (solvers/krylov.rs): the convergence below
    // holds with them.
    assert!(
        cg_products > 0,
        "no step was short enough for conjugate gradients"
    );
    // Each tenfold cut of path_tol cuts the error: TR-BDF2 with the local error per step
    // (~h^3) held to path_tol takes steps ~ path_tol^(1/3), so the global error goes as
    // ~ path_tol^(2/3) once the steps are error-limited: measured 1.0e-4, 6.7e-5, 2.2e-5,
    // 6.3e-6 from 1e-2 to 1e-5 (1.5x, 3.0x, 3.6x per decade, 16x over the three; 8.1e-5 ...
    // 6.1e-6 before the stages started from their predictions; backward Euler with step
    // doubling gave 6.9e-4 ... 5.3e-5, docs/flow.md).
    for w in errors.windows(2) {
        assert!(w[1] < w[0] / 1.3, "errors {errors:?}");
    }
    assert!(errors[3] < errors[0] / 10.0, "errors {errors:?}");
    assert!(errors[0] < 2e-4 && errors[3] < 1e-5, "errors {errors:?}");
}

#[test]
fn the_energy_never_rises_along_the_flow() {
    let m = model();
    let mut t = start();
    let mut e = m.energy(t.mesh(), &t.positions());
    for _ in 0..60 {
        relax(
            &mut t,
            &m,
            &Constraints::new(),
            &flow_for(1e-3, 0.25),
            &mut || false,
        )
        .unwrap();
        let e1 = m.energy(t.mesh(), &t.positions());
        assert!(e1 <= e + 1e-12 * e.abs(), "energy rose from {e} to {e1}");
        e = e1;
    }
}

#[test]
fn to_equilibrium_it_ends_where_newton_does_for_a_unique_minimum() {
    let m = model();
    let mut clamped = Constraints::new();
    let mut a = start();
    // Hold the leftmost vertex so the minimum is isolated up to rotation about it; then hold a
    // second along y to remove the rotation.
    let pos = a.positions();
    let keys: Vec<_> = a.mesh().vertex_keys.clone();
    let left = (0..pos.len())
        .min_by(|&i, &j| pos[i].x.total_cmp(&pos[j].x))
        .unwrap();
    let right = (0..pos.len())
        .max_by(|&i, &j| pos[i].x.total_cmp(&pos[j].x))
        .unwrap();
    clamped.fix(keys[left], true, true);
    clamped.fix(keys[right], false, true);
    let mut b = a.clone();
    let flow = RelaxOptions {
        solver: Solver::flow(1e-3),
        tol: 1e-10,
        max_iter: 100_000,
    };
    let r = relax(&mut a, &m, &clamped, &flow, &mut || false).unwrap();
    assert!(r.residual < 1e-10 && r.time > 0.0);
    let newton = RelaxOptions {
        solver: Solver::newton(),
        tol: 1e-10,
        max_iter: 1000,
    };
    relax(&mut b, &m, &clamped, &newton, &mut || false).unwrap();
    // The free patch is soft (a residual of 1e-10 leaves ~4e-6 of play in its softest mode),
    // so the two equilibria agree to that play in position and to ~1e-11 in energy.
    let d = max_diff(&a.positions(), &b.positions());
    assert!(d < 2e-5, "flow and Newton equilibria differ by {d:e}");
    let (ea, eb) = (
        m.energy(a.mesh(), &a.positions()),
        m.energy(b.mesh(), &b.positions()),
    );
    assert!((ea - eb).abs() < 1e-10 * eb.abs(), "energies {ea} and {eb}");
}

#[test]
fn options_are_checked() {
    for (p, h, t) in [
        (0.0, 1.0, 1.0),
        (f64::NAN, 1.0, 1.0),
        (1e-3, 0.0, 1.0),
        (1e-3, 1.0, 0.0),
    ] {
        let o = RelaxOptions {
            solver: Solver::Flow {
                path_tol: p,
                max_dt: h,
                duration: t,
            },
            ..RelaxOptions::default()
        };
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("the flow needs"));
    }
    assert_eq!(Solver::from_name("flow", None).unwrap().name(), "flow");
    assert!(Solver::from_name("flow", Some(0.1)).is_err());
}

/// A finite loading rate: a scene whose flow runs for a duration spends it once per solve,
/// across the relaxations between its transitions, and the strip is then not at equilibrium.
#[test]
fn a_timed_solve_spends_its_duration_once_across_its_transitions() {
    use tissue_core::builders::hexagonal_strip;
    use tissue_core::scene::{Scene, T1Options};
    let m = model();
    let mut t = hexagonal_strip(8.0, 4.0).unwrap();
    relax(
        &mut t,
        &m,
        &Constraints::new(),
        &RelaxOptions::default(),
        &mut || false,
    )
    .unwrap();
    let pos = t.positions();
    let (xmin, xmax) = pos
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.x), a.1.max(p.x)));
    let duration = 0.5;
    let opts = RelaxOptions {
        solver: Solver::Flow {
            path_tol: 1e-3,
            max_dt: 1e4,
            duration,
        },
        tol: 1e-9,
        max_iter: 100_000,
    };
    let mut scene = Scene::new(m, opts, Some(T1Options::default())).unwrap();
    let left: Vec<usize> = (0..pos.len()).filter(|&i| pos[i].x < xmin + 0.6).collect();
    let right: Vec<usize> = (0..pos.len()).filter(|&i| pos[i].x > xmax - 0.6).collect();
    scene.set_group(&t, "left", &left).unwrap();
    scene.set_group(&t, "right", &right).unwrap();
    scene.fix_group("left", true, true).unwrap();
    scene.fix_group("right", true, true).unwrap();
    let mut transitions = 0;
    for step in 1..=40 {
        // A fast pull: 5 % of the length per window, far faster than the strip relaxes.
        scene
            .move_group(&mut t, "right", Vec2::new(0.05 * (xmax - xmin), 0.0))
            .unwrap();
        let rep = scene.solve(&mut t, step, 0.0, &mut || false).unwrap();
        assert!(
            rep.time <= duration * (1.0 + 1e-12),
            "step {step}: spent {}",
            rep.time
        );
        if rep.residual >= 1e-9 {
            assert!(
                (rep.time - duration).abs() < 1e-12,
                "step {step}: stopped at {} short of its window, off equilibrium",
                rep.time
            );
        }
        transitions += rep.transitions;
    }
    assert!(transitions > 0, "the pull made no transition");
}
