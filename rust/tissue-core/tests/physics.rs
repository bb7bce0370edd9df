//! Physics checks of the core: forces against finite differences, Eq (5) = Eq (6), the
//! virial identity, the stress-free state of Eq (8), determinism across thread counts.

use crate::common;

use common::{fd_error, forces, perturbed_patch, Rng};
use tissue_core::stress::external_virial;
use tissue_core::{builders, CellGeometry, Vec2, VertexModel};
use tissue_core::{relax, Constraints, RelaxOptions};

#[test]
fn forces_match_finite_differences_on_random_meshes() {
    let mut rng = Rng::new(7);
    for seed in 0..12 {
        let cols = 2 + (rng.next_u64() % 6) as usize;
        let rows = 1 + (rng.next_u64() % 6) as usize;
        let t = perturbed_patch(cols, rows, 0.15, seed);
        t.check().unwrap();
        for (kappa, chi) in [(0.16, 3.7), (0.05, 3.5), (1.0, 4.0)] {
            let m = VertexModel::new(kappa, chi).unwrap();
            let e = fd_error(&t, &m);
            assert!(
                e <= 1e-7,
                "{cols}x{rows} seed {seed} kappa {kappa} chi {chi}: rel err {e:e}"
            );
        }
    }
}

#[test]
fn eq6_equals_eq5_for_every_cell() {
    let t = perturbed_patch(6, 5, 0.2, 3);
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let pos = t.positions();
    let mesh = t.mesh();
    for c in 0..mesh.n_cells() {
        let pts: Vec<Vec2> = mesh.cell(c).iter().map(|&v| pos[v as usize]).collect();
        let (s6, s5) = (m.cell_stress_eq6(&pts), m.cell_stress_eq5(&pts));
        assert!((s6 - s5).abs().max() < 1e-12, "cell {c}: {s6} vs {s5}");
        assert!((s6 - s6.transpose()).abs().max() < 1e-15);
    }
}

/// Eq (8): 2 k (k^2 - 1) + chi* kappa (k chi* - chi) = 0, solved by Newton from k = 1.
fn k_eq8(kappa: f64, chi: f64) -> f64 {
    let cs = 2.0 * (6.0 * (std::f64::consts::PI / 6.0).tan()).sqrt();
    let mut k = 1.0;
    for _ in 0..100 {
        let g = 2.0 * k * (k * k - 1.0) + cs * kappa * (k * cs - chi);
        let dg = 6.0 * k * k - 2.0 + cs * cs * kappa;
        k -= g / dg;
    }
    k
}

#[test]
fn free_patch_relaxes_to_the_eq8_state() {
    let cs = 2.0 * (6.0 * (std::f64::consts::PI / 6.0).tan()).sqrt();
    for chi in [3.5, 3.7] {
        let m = VertexModel::new(0.16, chi).unwrap();
        let mut t = perturbed_patch(7, 6, 0.05, 11);
        let opts = RelaxOptions {
            tol: 1e-11,
            ..Default::default()
        };
        relax(&mut t, &m, &Constraints::new(), &opts, &mut || false).unwrap();
        let k = k_eq8(0.16, chi);
        let mut geo = CellGeometry::default();
        geo.update(t.mesh(), &t.positions());
        for c in 0..t.n_cells() {
            assert!(
                (geo.area[c] - k * k).abs() < 1e-8,
                "chi {chi} cell {c}: a = {}",
                geo.area[c]
            );
            assert!(
                (geo.perimeter[c] - k * cs).abs() < 1e-8,
                "chi {chi} cell {c}: p"
            );
        }
    }
}

#[test]
fn tissue_stress_equals_boundary_virial_at_equilibrium() {
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let mut t = builders::hexagonal_patch(8, 5).unwrap();
    relax(
        &mut t,
        &m,
        &Constraints::new(),
        &RelaxOptions::default(),
        &mut || false,
    )
    .unwrap();
    // Stretch by 10 % in x and clamp both ends.
    let pos = t.positions();
    let (xmin, xmax) = pos
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.x), a.1.max(p.x)));
    let mut cons = Constraints::new();
    let keys = t.mesh().vertex_keys.clone();
    let mut loaded = vec![];
    let stretched: Vec<Vec2> = pos
        .iter()
        .map(|p| Vec2::new(xmin + 1.1 * (p.x - xmin), p.y))
        .collect();
    t.set_positions(&stretched);
    for (i, p) in pos.iter().enumerate() {
        if p.x < xmin + 0.6 || p.x > xmax - 0.6 {
            cons.fix(keys[i], true, true);
            loaded.push(i);
        }
    }
    let opts = RelaxOptions {
        tol: 1e-12,
        ..Default::default()
    };
    relax(&mut t, &m, &cons, &opts, &mut || false).unwrap();
    let pos = t.positions();
    let f = forces(&t, &m);
    let (sigma, area) = m.tissue_stress(t.mesh(), &pos);
    // Exact identity for any configuration: sum_i a_i sigma_i = -sum_v r_v (x) F_v.
    let all: Vec<usize> = (0..pos.len()).collect();
    let total = external_virial(&pos, &f, &all);
    assert!((sigma * area - total).abs().max() < 1e-12 * total.abs().max());
    // At equilibrium only the clamps carry load; free vertices leave at most sum |r| max|F|.
    let virial = external_virial(&pos, &f, &loaded);
    let free_res = (0..pos.len())
        .filter(|i| !loaded.contains(i))
        .map(|i| pos[i].norm() * f[i].norm())
        .sum::<f64>();
    let diff = (sigma * area - virial).abs().max();
    assert!(diff <= free_res + 1e-14, "{diff:e} > {free_res:e}");
    assert!(
        diff < 1e-8 * virial.abs().max(),
        "{} vs {virial}",
        sigma * area
    );
    assert!(sigma[(0, 0)] > 0.0, "stretched tissue is in tension");
}

#[test]
fn forces_are_bitwise_identical_for_1_and_2_threads() {
    let t = perturbed_patch(70, 60, 0.1, 5);
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| (forces(&t, &m), m.energy(t.mesh(), &t.positions())))
    };
    let (f1, e1) = run(1);
    let (f2, e2) = run(2);
    assert_eq!(e1.to_bits(), e2.to_bits());
    assert!(f1
        .iter()
        .zip(&f2)
        .all(|(a, b)| a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits()));
}

/// Large meshes (>= 1e5 edges) measure cell sides inside the cell pass instead of storing edge
/// lengths (energy.rs); both must give the bits of the plain definitions, on any thread count.
#[test]
fn large_mesh_kernel_gives_the_same_bits_as_the_small_one() {
    let t = perturbed_patch(200, 200, 0.1, 11);
    let mesh = t.mesh();
    assert!(mesh.edges.len() >= 100_000);
    let pos = t.positions();
    let mut geo = CellGeometry::default();
    geo.update(mesh, &pos);
    for c in 0..mesh.n_cells() {
        let p: f64 = mesh
            .cell_edge_list(c)
            .iter()
            .map(|&e| mesh.edge_vector(e as usize, &pos).norm())
            .sum();
        assert_eq!(p.to_bits(), geo.perimeter[c].to_bits(), "cell {c}");
    }
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| forces(&t, &m))
    };
    let (f1, f2) = (run(1), run(2));
    assert!(f1
        .iter()
        .zip(&f2)
        .all(|(a, b)| a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits()));
}

/// The solver's vector updates run in parallel on large meshes (relax.rs); the relaxed state
/// must not depend on the thread count.
#[test]
fn relaxation_is_bitwise_identical_for_1_and_2_threads() {
    let m = VertexModel::new(0.16, 3.7).unwrap();
    for solver in [
        tissue_core::Solver::Fire(Default::default()),
        tissue_core::Solver::Euler { dt: 0.05 },
    ] {
        let opts = RelaxOptions {
            solver,
            tol: 1e-300,
            max_iter: 300,
        };
        let run = |n: usize| {
            let mut t = perturbed_patch(60, 60, 0.1, 3); // 7440 vertices: two chunks
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| {
                    let _ = relax(&mut t, &m, &Constraints::new(), &opts, &mut || false);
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
}

#[test]
fn centroids_are_the_area_centroids() {
    // A unit square anywhere, a regular hexagon (its centroid is the mean of its corners) and
    // every cell of a perturbed patch against the triangle-fan formula about the first corner.
    let sq =
        [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].map(|(x, y)| Vec2::new(x + 3.0, y - 2.0));
    assert_eq!(tissue_core::geometry::centroid(&sq), Vec2::new(3.5, -1.5));
    let hex = builders::hexagonal_patch(1, 1).unwrap();
    let c = hex.mesh().cell_centroids(&hex.positions())[0];
    let mean = hex.positions().iter().sum::<Vec2>() / 6.0;
    assert!((c - mean).norm() < 1e-14, "{c} vs {mean}");
    let t = perturbed_patch(6, 5, 0.2, 4);
    let (mesh, pos) = (t.mesh(), t.positions());
    for (ci, c) in mesh.cell_centroids(&pos).into_iter().enumerate() {
        let pts = mesh.cell_polygon(ci, &pos);
        let (mut sum, mut area) = (Vec2::zeros(), 0.0);
        for k in 1..pts.len() - 1 {
            let (a, b) = (pts[k] - pts[0], pts[k + 1] - pts[0]);
            let w = 0.5 * (a.x * b.y - a.y * b.x);
            sum += w * (pts[0] + pts[k] + pts[k + 1]) / 3.0;
            area += w;
        }
        assert!(
            (c - sum / area).norm() < 1e-12,
            "cell {ci}: {c} vs {}",
            sum / area
        );
    }
}

#[test]
fn eq5_for_every_cell_matches_the_single_cell_form() {
    let t = perturbed_patch(6, 5, 0.2, 5);
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let (mesh, pos) = (t.mesh(), t.positions());
    let all = m.cell_stresses_eq5(mesh, &pos);
    for (c, s) in all.iter().enumerate() {
        assert_eq!(*s, m.cell_stress_eq5(&mesh.cell_polygon(c, &pos)));
    }
}
