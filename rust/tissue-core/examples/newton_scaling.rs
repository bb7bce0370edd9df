//! Iterations and wall time per quasi-static loading step, FIRE against Newton, on clamped
//! hexagonal strips of 30 x 10 (308 cells), 60 x 20 (1176) and 120 x 40 (4816) (docs/newton.md).
//!
//!     cargo run --release -p tissue-core --example newton_scaling            # all sizes
//!     cargo run --release -p tissue-core --example newton_scaling -- 30 60   # some sizes
//!
//! The protocol of the tensile test (python/tissue/tensile.py) in Rust: the strip is relaxed
//! free, the vertices within 0.75 cell lengths of either end are clamped in x and y, and the
//! right grip moves by 0.1 % of the relaxed length per step; each step starts from the secant
//! prediction (2 x_n - x_{n-1}, grips included) and is solved by `Scene::solve` with T1s on,
//! kappa 0.16, chi 3.7, tol 1e-7 (the tensile defaults). Environment: STEPS (default 50),
//! TOL (default 1e-7), PREDICTOR (secant, the default, or none: the grip alone moves), START
//! (stretch to start from, default 1.0: steps of 1 % are taken to reach it first, with Newton,
//! and both solvers then start from that state), REPEAT (default 1: runs per solver; each
//! step's time is the fastest of its repeats, the least disturbed on a shared machine).

use std::time::Instant;

use tissue_core::builders::hexagonal_strip;
use tissue_core::scene::{Scene, T1Options};
use tissue_core::{relax, Constraints, RelaxOptions};
use tissue_core::{Solver, Tissue, Vec2, VertexModel};

struct Strip {
    tissue: Tissue,
    left: Vec<usize>,
    right: Vec<usize>,
    l0: f64,
}

fn strip(length: f64, width: f64, model: &VertexModel) -> Strip {
    let mut t = hexagonal_strip(length, width).unwrap();
    let o = RelaxOptions {
        solver: Solver::newton(),
        tol: 1e-10,
        max_iter: 10_000,
    };
    relax(&mut t, model, &Constraints::new(), &o, &mut || false).unwrap();
    let pos = t.positions();
    let (xmin, xmax) = pos
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.x), a.1.max(p.x)));
    let mut geo = tissue_core::CellGeometry::default();
    geo.update(t.mesh(), &pos);
    let mean_area = geo.area.iter().sum::<f64>() / geo.area.len() as f64;
    let cell_length = (2.0 * 3f64.sqrt() / 3.0 * mean_area).sqrt();
    let left = (0..pos.len())
        .filter(|&i| pos[i].x < xmin + 0.75 * cell_length)
        .collect();
    let right = (0..pos.len())
        .filter(|&i| pos[i].x > xmax - 0.75 * cell_length)
        .collect();
    Strip {
        tissue: t,
        left,
        right,
        l0: xmax - xmin,
    }
}

struct Run {
    iterations: Vec<usize>,
    /// Final residual of each step's solve.
    residuals: Vec<f64>,
    seconds: Vec<f64>,
    transitions: usize,
    tissue: Tissue,
}

/// `steps` loading steps of `du` each, from `tissue` (at stretch `s0`); `prev` is the
/// equilibrium of the step before, for the secant predictor.
fn run(
    s: &Strip,
    tissue: &Tissue,
    prev: Option<Vec<Vec2>>,
    solver: Solver,
    model: &VertexModel,
    s0: f64,
    steps: usize,
    du: f64,
    tol: f64,
    secant: bool,
) -> (Run, Option<Vec<Vec2>>) {
    let mut t = tissue.clone();
    let opts = RelaxOptions {
        solver,
        tol,
        max_iter: 10_000_000,
    };
    let mut scene = Scene::new(*model, opts, Some(T1Options::default())).unwrap();
    scene.set_group(&t, "left", &s.left).unwrap();
    scene.set_group(&t, "right", &s.right).unwrap();
    scene.fix_group("left", true, true).unwrap();
    scene.fix_group("right", true, true).unwrap();
    let mut prev = prev;
    let mut out = Run {
        iterations: Vec::new(),
        residuals: Vec::new(),
        seconds: Vec::new(),
        transitions: 0,
        tissue: t.clone(),
    };
    for k in 1..=steps {
        let now = t.positions();
        match &prev {
            Some(p) if p.len() == now.len() => {
                let guess: Vec<Vec2> = now.iter().zip(p).map(|(x, y)| 2.0 * x - y).collect();
                t.set_positions(&guess);
            }
            _ => scene
                .move_group(&mut t, "right", Vec2::new(du, 0.0))
                .unwrap(),
        }
        let clock = Instant::now();
        let rep = scene
            .solve(&mut t, k as i64, s0 + k as f64 * du / s.l0, &mut || false)
            .unwrap();
        out.seconds.push(clock.elapsed().as_secs_f64());
        out.iterations.push(rep.iterations);
        out.residuals.push(rep.residual);
        out.transitions += rep.transitions;
        prev = if rep.transitions == 0 && secant {
            Some(now)
        } else {
            None
        };
    }
    out.tissue = t;
    (out, prev)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn main() {
    let model = VertexModel::new(0.16, 3.7).unwrap();
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let steps = env("STEPS", 50.0) as usize;
    let start = env("START", 1.0);
    let tol = env("TOL", 1e-7);
    let secant = std::env::var("PREDICTOR").map_or(true, |p| p != "none");
    let repeat = env("REPEAT", 1.0).max(1.0) as usize;
    println!(
        "{steps} steps of 0.1 % from stretch {start}, tol {tol:e}, predictor {}",
        if secant { "secant" } else { "none" }
    );
    let sizes: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![30.0, 60.0, 120.0]
    } else {
        sizes
    };
    println!("| strip | cells | DOFs | solver | iterations/step (mean, max) | ms/step (mean) | final residual (geometric mean, max) | T1s | speed-up |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for len in sizes {
        let s = strip(len, len / 3.0, &model);
        let du = 1e-3 * s.l0;
        // Reach the start stretch with Newton in steps of 1 %.
        let (mut t0, mut prev) = (s.tissue.clone(), None);
        if start > 1.0 {
            let n = ((start - 1.0) / 0.01).round() as usize;
            let (r, p) = run(
                &s,
                &t0,
                None,
                Solver::newton(),
                &model,
                1.0,
                n,
                0.01 * s.l0,
                tol,
                secant,
            );
            (t0, prev) = (r.tissue, p);
        }
        let dofs = 2 * (t0.n_vertices() - s.left.len() - s.right.len());
        let mut fire_ms = 0.0;
        for (name, solver) in [
            ("FIRE", Solver::Fire(Default::default())),
            ("Newton", Solver::newton()),
        ] {
            let once = || {
                run(
                    &s,
                    &t0,
                    prev.clone(),
                    solver,
                    &model,
                    start,
                    steps,
                    du,
                    tol,
                    secant,
                )
                .0
            };
            let mut r = once();
            for _ in 1..repeat {
                let again = once();
                assert_eq!(again.iterations, r.iterations, "runs are deterministic");
                for (a, b) in r.seconds.iter_mut().zip(&again.seconds) {
                    *a = a.min(*b);
                }
            }
            let its: Vec<f64> = r.iterations.iter().map(|&i| i as f64).collect();
            let ms = 1e3 * mean(&r.seconds);
            if name == "FIRE" {
                fire_ms = ms;
            }
            let log_res: Vec<f64> = r.residuals.iter().map(|x| x.max(1e-300).log10()).collect();
            println!(
                "| {len} x {} | {} | {dofs} | {name} | {:.1}, {} | {ms:.2} | {:.1e}, {:.1e} | {} | {} |",
                len / 3.0,
                t0.n_cells(),
                mean(&its),
                r.iterations.iter().max().unwrap(),
                10f64.powf(mean(&log_res)),
                r.residuals.iter().copied().fold(0.0, f64::max),
                r.transitions,
                if name == "FIRE" {
                    "1".to_string()
                } else {
                    format!("{:.1}x", fire_ms / ms)
                },
            );
        }
    }
}
