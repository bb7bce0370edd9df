//! Periodic tissues (docs/periodic.md): builders, forces and the box derivative against finite
//! differences, Eq (5) = Eq (6) on unwrapped cells, the torus invariants after random T1
//! sequences, image rebasing, and the uniaxial box against Eqs (17)-(18).

use crate::common;

use common::{fd_error, forces, perturb, Rng};
use tissue_core::builders::{hexagonal_periodic, hexagonal_periodic_rotated, unit_hexagon_edge};
use tissue_core::periodic_uniaxial::{BoxOptions, PeriodicUniaxial};
use tissue_core::scene::{Scene, T1Options};
use tissue_core::RelaxOptions;
use tissue_core::{CellGeometry, Tissue, Vec2, VertexModel};

const CHI_STAR: f64 = 3.722_419_436_408_179; // 2 sqrt(6 tan(pi/6))

/// A periodic lattice (plain or rotated), box stretched by (sx, sy) affinely, every vertex
/// moved by up to `amp`.
fn perturbed_periodic(cols: usize, rows: usize, rotated: bool, amp: f64, seed: u64) -> Tissue {
    let mut t = if rotated {
        hexagonal_periodic_rotated(cols, rows).unwrap()
    } else {
        hexagonal_periodic(cols, rows).unwrap()
    };
    let mut rng = Rng::new(seed);
    let l = t.periodic_box().unwrap();
    let (sx, sy) = (1.0 + 0.3 * rng.sym(), 1.0 + 0.3 * rng.sym());
    t.set_box(Vec2::new(l.x * sx, l.y * sy), true).unwrap();
    perturb(&mut t, amp, &mut rng);
    t
}

#[test]
fn periodic_lattices_tile_the_box_with_unit_hexagons() {
    let d = unit_hexagon_edge();
    for (cols, rows) in [(2, 2), (3, 4), (4, 6), (5, 2)] {
        for rotated in [false, true] {
            let t = if rotated {
                hexagonal_periodic_rotated(2 * rows, cols).unwrap()
            } else {
                hexagonal_periodic(cols, rows).unwrap()
            };
            t.check().unwrap();
            let n = if rotated {
                2 * rows * cols
            } else {
                cols * rows
            };
            assert_eq!(t.n_cells(), n);
            assert_eq!(t.n_vertices(), 2 * n);
            assert_eq!(t.n_edges(), 3 * n);
            let l = t.periodic_box().unwrap();
            assert!((l.x * l.y - n as f64).abs() < 1e-12);
            let mut g = CellGeometry::default();
            g.update(t.mesh(), &t.positions());
            for c in 0..t.n_cells() {
                assert!(
                    (g.area[c] - 1.0).abs() < 1e-12,
                    "cell {c}: area {}",
                    g.area[c]
                );
                assert!((g.perimeter[c] - 6.0 * d).abs() < 1e-12);
            }
            // The edges perpendicular to the load axis x (plain) or parallel to it (rotated)
            // never cross the box boundary.
            let mesh = t.mesh();
            let per = mesh.periodic.as_ref().unwrap();
            let pos = t.positions();
            for e in 0..mesh.edges.len() {
                let v = mesh.edge_vector(e, &pos);
                assert!((v.norm() - d).abs() < 1e-12);
                let axial = if rotated {
                    v.y.abs() < 1e-9
                } else {
                    v.x.abs() < 1e-9
                };
                if axial {
                    assert_eq!(per.edge_shift[e], [0, 0]);
                }
            }
        }
    }
    let l = hexagonal_periodic(4, 6).unwrap().periodic_box().unwrap();
    assert!((l.x - 4.0 * 3f64.sqrt() * d).abs() < 1e-12 && (l.y - 6.0 * 1.5 * d).abs() < 1e-12);
    let l = hexagonal_periodic_rotated(6, 4)
        .unwrap()
        .periodic_box()
        .unwrap();
    assert!((l.x - 6.0 * 1.5 * d).abs() < 1e-12 && (l.y - 4.0 * 3f64.sqrt() * d).abs() < 1e-12);
    assert!(hexagonal_periodic(4, 3).is_err());
    assert!(hexagonal_periodic(1, 4).is_err());
    assert!(hexagonal_periodic_rotated(3, 4).is_err());
}

/// dE/dL_ax at fixed scaled coordinates (central differences) against (sum a sigma)_ax,ax / L.
fn box_derivative_error(t: &Tissue, m: &VertexModel) -> f64 {
    let l = t.periodic_box().unwrap();
    let virial = m.stress_sum(t.mesh(), &t.positions());
    let mut worst: f64 = 0.0;
    for ax in 0..2 {
        let h = 1e-6 * l[ax];
        let energy_at = |dl: f64| {
            let mut u = t.clone();
            let mut lb = l;
            lb[ax] += dl;
            u.set_box(lb, true).unwrap();
            m.energy(u.mesh(), &u.positions())
        };
        let fd = (energy_at(h) - energy_at(-h)) / (2.0 * h);
        let an = virial[(ax, ax)] / l[ax];
        worst = worst.max((fd - an).abs() / an.abs().max(1e-3));
    }
    worst
}

#[test]
fn forces_and_box_derivative_match_finite_differences_on_random_periodic_patches() {
    let mut rng = Rng::new(17);
    for seed in 0..12 {
        let rotated = seed % 3 == 2;
        let cols = 2 + (rng.next_u64() % 4) as usize;
        let rows = 2 * (1 + (rng.next_u64() % 3) as usize);
        let t = if rotated {
            perturbed_periodic(rows, cols, true, 0.12, seed)
        } else {
            perturbed_periodic(cols, rows, false, 0.12, seed)
        };
        t.check().unwrap();
        for (kappa, chi) in [(0.16, 3.7), (0.05, 3.5), (1.0, 4.0)] {
            let m = VertexModel::new(kappa, chi).unwrap();
            let e = fd_error(&t, &m);
            assert!(
                e <= 1e-7,
                "{cols}x{rows} seed {seed} kappa {kappa} chi {chi}: rel err {e:e}"
            );
            let e = box_derivative_error(&t, &m);
            assert!(
                e <= 1e-7,
                "{cols}x{rows} seed {seed}: box derivative rel err {e:e}"
            );
        }
    }
}

#[test]
fn forces_sum_to_zero_and_eq6_equals_eq5_on_unwrapped_cells() {
    let t = perturbed_periodic(4, 4, false, 0.15, 3);
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let f = forces(&t, &m);
    let total: Vec2 = f.iter().sum();
    assert!(total.norm() < 1e-12, "net force {total}");
    let pos = t.positions();
    let mesh = t.mesh();
    for c in 0..mesh.n_cells() {
        let pts = mesh.cell_polygon(c, &pos);
        let (s6, s5) = (m.cell_stress_eq6(&pts), m.cell_stress_eq5(&pts));
        assert!((s6 - s5).abs().max() < 1e-12, "cell {c}: {s6} vs {s5}");
    }
}

#[test]
fn random_t1_sequences_keep_the_torus_valid() {
    for seed in 0..16u64 {
        let mut rng = Rng::new(100 + seed);
        let mut t = if seed % 2 == 1 {
            perturbed_periodic(4, 3 + (seed % 3) as usize, true, 0.05, seed)
        } else {
            perturbed_periodic(3 + (seed % 3) as usize, 4, false, 0.05, seed)
        };
        let m = VertexModel::new(0.16, 3.7).unwrap();
        let l = t.periodic_box().unwrap();
        let mut done = 0;
        for _ in 0..80 {
            let e = (rng.next_u64() % t.n_edges() as u64) as usize;
            let h = t.edge_halfedge(e).unwrap();
            if t.classify_edge(h, &|_| false).is_err() {
                continue;
            }
            let (v, c, e_count) = (t.n_vertices(), t.n_cells(), t.n_edges());
            let len = 0.1 + 0.05 * rng.sym();
            let tr = t.transition(h, len, &|_| false).unwrap();
            assert_eq!(tr.kind, tissue_core::topology::TransitionKind::Bulk);
            assert_eq!((t.n_vertices(), t.n_cells(), t.n_edges()), (v, c, e_count));
            // Torus Euler characteristic, twins' shifts opposite, every cell closes.
            t.check_topology().unwrap();
            // The new edge has the requested length, measured with its image shift.
            assert!((t.edge_vector(h).norm() - len).abs() < 1e-12);
            // A T1 on an arbitrary (long) edge may fold a cell, but the signed areas of a
            // tiling of the torus always sum to the box area when the shifts are consistent.
            let mut g = CellGeometry::default();
            g.update(t.mesh(), &t.positions());
            let total: f64 = g.area.iter().sum();
            assert!(
                (total - l.x * l.y).abs() < 1e-9 * l.x * l.y,
                "seed {seed}: area {total}"
            );
            if g.area.iter().all(|&a| a > 0.0) {
                t.check().unwrap();
            }
            done += 1;
            if done % 10 == 0 {
                let before = m.energy(t.mesh(), &t.positions());
                t.rebase_images();
                t.check_topology().unwrap();
                let after = m.energy(t.mesh(), &t.positions());
                assert!((before - after).abs() <= 1e-10 * before.abs().max(1.0));
            }
        }
        assert!(done > 20, "seed {seed}: only {done} transitions");
    }
}

#[test]
fn t1s_on_short_edges_keep_the_geometry_valid() {
    // T1s on the perpendicular edges of the regular lattice: the ones the load triggers.
    for (cols, rows) in [(2, 2), (4, 4), (3, 6)] {
        let mut t = hexagonal_periodic(cols, rows).unwrap();
        let pos = t.positions();
        let verticals: Vec<_> = (0..t.n_edges())
            .filter(|&e| t.mesh().edge_vector(e, &pos).x.abs() < 1e-9)
            .map(|e| t.edge_halfedge(e).unwrap())
            .collect();
        assert_eq!(verticals.len(), cols * rows);
        for &h in verticals.iter().step_by(2) {
            if t.classify_edge(h, &|_| false).is_ok() {
                t.transition(h, 0.15, &|_| false).unwrap();
                t.check().unwrap();
            }
        }
    }
}

#[test]
fn rebase_images_zeroes_the_shifts_of_short_edges() {
    let mut t = perturbed_periodic(4, 4, false, 0.1, 9);
    // Move every vertex to a random image, shifting its edges to compensate.
    let l = t.periodic_box().unwrap();
    let pos = t.positions();
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let e0 = m.energy(t.mesh(), &pos);
    let vecs0: Vec<Vec2> = (0..t.n_edges())
        .map(|e| t.mesh().edge_vector(e, &pos))
        .collect();
    t.rebase_images();
    let pos = t.positions();
    let mesh = t.mesh();
    let per = mesh.periodic.as_ref().unwrap();
    for e in 0..mesh.edges.len() {
        let v = mesh.edge_vector(e, &pos);
        assert!((v - vecs0[e]).norm() < 1e-12, "edge {e} changed");
        if v.norm() < 0.5 * unit_hexagon_edge() {
            assert_eq!(per.edge_shift[e], [0, 0]);
        }
    }
    assert!(pos[0].x >= 0.0 && pos[0].x < l.x && pos[0].y >= 0.0 && pos[0].y < l.y);
    assert!((m.energy(mesh, &pos) - e0).abs() < 1e-12);
    t.check().unwrap();
}

// --------------------------------------------------------------------------------------------
// The uniaxial box against the constitutive model (Eqs 8, 17, 18)
// --------------------------------------------------------------------------------------------

/// Eq (8) by Newton from k = 1.
fn k_eq8(kappa: f64, chi: f64) -> f64 {
    let mut k = 1.0;
    for _ in 0..100 {
        let g = 2.0 * k * (k * k - 1.0) + CHI_STAR * kappa * (k * CHI_STAR - chi);
        k -= g / (6.0 * k * k - 2.0 + CHI_STAR * CHI_STAR * kappa);
    }
    k
}

/// Eq (17).
fn s17(lam: f64, kappa: f64, chi: f64) -> f64 {
    let (k, cs) = (k_eq8(kappa, chi), CHI_STAR);
    2.0 * kappa
        * cs
        * (cs - 2.0 * k * chi * lam + k * k * cs * lam * lam)
        * (kappa * cs * (-chi + k * cs * lam) + 2.0 * k * lam * (-1.0 + k * k * lam * lam))
        / (k * (kappa * cs * cs + 4.0 * k * k * lam * lam).powi(2))
}

/// Eq (18) by bisection on (1, 3).
fn lambda_t(kappa: f64, chi: f64, d_t: f64) -> f64 {
    let (k, cs) = (k_eq8(kappa, chi), CHI_STAR);
    let f = |l: f64| {
        cs * (6.0 * k * l - 2.0 * k.powi(3) * l.powi(3)
            + kappa * cs * (3.0 * chi - 2.0 * k * cs * l))
            - 6.0 * (kappa * cs * cs + 4.0 * k * k * l * l) * d_t
    };
    let (mut a, mut b) = (1.0, 3.0);
    for _ in 0..200 {
        let c = 0.5 * (a + b);
        if f(a) * f(c) <= 0.0 {
            b = c;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

fn uniaxial(kappa: f64, chi: f64, t1: bool) -> (Tissue, PeriodicUniaxial) {
    let mut t = hexagonal_periodic(4, 4).unwrap();
    let model = VertexModel::new(kappa, chi).unwrap();
    let relax = RelaxOptions {
        tol: 1e-11,
        ..Default::default()
    };
    let scene = Scene::new(model, relax, t1.then(T1Options::default)).unwrap();
    let u = PeriodicUniaxial::new(
        &mut t,
        scene,
        BoxOptions {
            stress_tol: 1e-12,
            ..Default::default()
        },
    )
    .unwrap();
    (t, u)
}

#[test]
fn reference_box_is_the_eq8_state() {
    for chi in [3.5, 3.7] {
        let (t, u) = uniaxial(0.16, chi, true);
        let k = k_eq8(0.16, chi);
        let d_i = k * CHI_STAR / 6.0;
        assert!(
            (u.box0.x - 4.0 * 3f64.sqrt() * d_i).abs() < 1e-9,
            "{} vs {}",
            u.box0.x,
            4.0 * 3f64.sqrt() * d_i
        );
        assert!((u.box0.y - 4.0 * 1.5 * d_i).abs() < 1e-9);
        let mut g = CellGeometry::default();
        g.update(t.mesh(), &t.positions());
        assert!(g.area.iter().all(|&a| (a - k * k).abs() < 1e-9));
    }
}

#[test]
fn elastic_branch_is_eq17_and_the_t1_happens_at_eq18() {
    let d_t = 0.1;
    for chi in [3.5, 3.7] {
        let kappa = 0.16;
        let (mut t, mut u) = uniaxial(kappa, chi, true);
        let lt = lambda_t(kappa, chi, d_t);
        let w0 = u.box0.y;
        let step = 1e-3;
        let mut first_t1 = None;
        let mut worst: f64 = 0.0;
        let s_scale = s17(lt, kappa, chi);
        // The paper's grid lambda = 1 + i step, visited coarsely far below the threshold.
        let mut i: i64 = 0;
        while 1.0 + i as f64 * step < lt + 0.01 {
            let lam = 1.0 + i as f64 * step;
            let st = u.stretch_to(&mut t, lam, i, &mut || false).unwrap();
            if st.transitions > 0 {
                first_t1 = Some(lam);
                break;
            }
            let s = st.stress_sum[(0, 0)] / st.box_len.x / w0;
            worst = worst.max((s - s17(lam, kappa, chi)).abs() / s_scale);
            i += if 1.0 + (i + 50) as f64 * step < lt - 0.02 {
                50
            } else {
                1
            };
        }
        assert!(
            worst < 1e-6,
            "chi {chi}: elastic branch off Eq 17 by {worst:e} (relative to s_T)"
        );
        let lam1 = first_t1.expect("a T1 by lambda_T + 0.01");
        // The first grid point at or past lambda_T (the edge is exactly d_T there).
        assert!(
            lam1 > lt - 1e-9 && lam1 < lt + step,
            "chi {chi}: first T1 at {lam1}, Eq 18 gives {lt}"
        );
    }
}

#[test]
fn t1_sequence_flips_every_perpendicular_edge_once() {
    // Both protocols: the scene's cascade at a fixed box, and one T1 per box equilibrium.
    for one in [false, true] {
        let mut t = hexagonal_periodic(4, 4).unwrap();
        let model = VertexModel::new(0.16, 3.7).unwrap();
        let relax = RelaxOptions {
            tol: 1e-10,
            ..Default::default()
        };
        let scene = Scene::new(model, relax, Some(T1Options::default())).unwrap();
        let opts = BoxOptions {
            one_t1_per_box: one,
            ..Default::default()
        };
        let mut u = PeriodicUniaxial::new(&mut t, scene, opts).unwrap();
        let lt = lambda_t(0.16, 3.7, 0.1);
        let mut total = 0;
        for (i, lam) in [1.2, 1.5, 1.53, 1.532, 1.54].into_iter().enumerate() {
            let st = u.stretch_to(&mut t, lam, i as i64, &mut || false).unwrap();
            // All 16 flip in the first equilibrium past lambda_T, none before or after.
            let first_past = lam > lt && total == 0;
            assert_eq!(
                st.transitions > 0,
                first_past,
                "stretch {lam}: {} T1s",
                st.transitions
            );
            total += st.transitions;
            t.check().unwrap();
        }
        assert_eq!(total, 16);
        assert_eq!(u.scene.events.len(), 16);
        // Every edge is now parallel to x: the lattice turned by 90 degrees.
        let pos = t.positions();
        let mesh = t.mesh();
        let parallel = (0..mesh.edges.len())
            .filter(|&e| {
                let d = mesh.edge_vector(e, &pos);
                d.y.abs() < 0.27 * d.x.abs()
            })
            .count();
        assert_eq!(parallel, 16);
    }
}

#[test]
fn stretch_to_refuses_another_tissue() {
    let (mut t, mut u) = uniaxial(0.16, 3.7, false);
    let mut other = hexagonal_periodic(3, 4).unwrap();
    let e = u
        .stretch_to(&mut other, 1.01, 0, &mut || false)
        .unwrap_err();
    assert!(
        e.to_string().contains("built on another tissue (16 cells"),
        "{e}"
    );
    let mut plain = tissue_core::builders::hexagonal_patch(4, 4).unwrap();
    let e = u
        .stretch_to(&mut plain, 1.01, 0, &mut || false)
        .unwrap_err();
    assert!(e.to_string().contains("not periodic"), "{e}");
    // A copy of the tissue under test is the same tissue.
    let mut copy = t.clone();
    u.stretch_to(&mut copy, 1.01, 0, &mut || false).unwrap();
    u.stretch_to(&mut t, 1.02, 1, &mut || false).unwrap();
}
