//! The analytic Hessian (hessian.rs) against central differences of the analytic forces on
//! hexagonal, perturbed, disordered and periodic tissues; its symmetry, translation null
//! modes, the reduced (constrained) matrix, and bitwise independence of the thread count.
//!
//! FD agreement is measured as max |H - H_fd| / max |H| over all 2V x 2V entries (entries
//! outside the sparsity pattern included, where H is zero).

use crate::common;

use common::{forces, perturb, perturbed_patch, Rng};
use tissue_core::builders::{hexagonal_patch, hexagonal_periodic, unit_hexagon_edge};
use tissue_core::hessian::{hessian_csr, reduced_hessian_csr, Csr, HessianPattern};
use tissue_core::Constraints;
use tissue_core::{Tissue, Vec2, VertexModel};

const MODELS: [(f64, f64); 3] = [(0.16, 3.7), (0.05, 3.5), (1.0, 4.2)];

/// H_fd[:, (v, axis)] = -(F(x + h e) - F(x - h e)) / 2h, as a dense row-major matrix.
fn fd_hessian(t: &Tissue, m: &VertexModel) -> Vec<Vec<f64>> {
    let n = 2 * t.n_vertices();
    let mut h_fd = vec![vec![0.0; n]; n];
    let mut tp = t.clone();
    let pos = t.positions();
    let h = 1e-6;
    for v in 0..t.n_vertices() {
        for ax in 0..2 {
            let mut p = pos.clone();
            p[v][ax] += h;
            tp.set_positions(&p);
            let fp = forces(&tp, m);
            p[v][ax] -= 2.0 * h;
            tp.set_positions(&p);
            let fm = forces(&tp, m);
            for w in 0..t.n_vertices() {
                for bx in 0..2 {
                    h_fd[2 * w + bx][2 * v + ax] = -(fp[w][bx] - fm[w][bx]) / (2.0 * h);
                }
            }
        }
    }
    h_fd
}

fn dense(h: &Csr) -> Vec<Vec<f64>> {
    let mut out = vec![vec![0.0; h.n_cols]; h.n_rows];
    for r in 0..h.n_rows {
        for k in h.indptr[r]..h.indptr[r + 1] {
            out[r][h.indices[k] as usize] = h.data[k];
        }
    }
    out
}

/// max |H - H_fd| / max |H|.
fn fd_error(t: &Tissue, m: &VertexModel) -> f64 {
    let h = dense(&hessian_csr(m, t.mesh(), &t.positions()));
    let h_fd = fd_hessian(t, m);
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for (a, b) in h.iter().flatten().zip(h_fd.iter().flatten()) {
        err = err.max((a - b).abs());
        scale = scale.max(a.abs());
    }
    err / scale
}

/// A hexagonal patch with random bulk T1s (every 20th edge tried), then perturbed: a
/// disordered tissue with pentagons and heptagons, as benches/operations.rs makes them.
fn disordered_patch(side: usize, seed: u64) -> Tissue {
    let mut t = hexagonal_patch(side, side).unwrap();
    let mut rng = Rng::new(seed);
    let never = |_| false;
    let mut used = std::collections::HashSet::new();
    let edges = t.mesh().edge_halfedges.clone();
    for _ in 0..edges.len() / 5 {
        let h = edges[(rng.next_u64() % edges.len() as u64) as usize];
        let faces = t.faces_around_edge(h);
        if faces.iter().any(|f| f.is_none() || used.contains(f))
            || t.classify_edge(h, &never).is_err()
        {
            continue;
        }
        t.transition(h, 0.15, &never).unwrap();
        used.extend(faces);
    }
    perturb(&mut t, 0.05 * unit_hexagon_edge(), &mut rng);
    t.check().unwrap();
    t
}

fn periodic_patch(cols: usize, rows: usize, seed: u64) -> Tissue {
    let mut t = hexagonal_periodic(cols, rows).unwrap();
    let mut rng = Rng::new(seed);
    let l = t.periodic_box().unwrap();
    t.set_box(Vec2::new(1.15 * l.x, 0.9 * l.y), true).unwrap();
    perturb(&mut t, 0.08, &mut rng);
    t
}

fn assert_fd(name: &str, t: &Tissue) {
    for (kappa, chi) in MODELS {
        let m = VertexModel::new(kappa, chi).unwrap();
        let e = fd_error(t, &m);
        eprintln!("{name}, kappa {kappa} chi {chi}: FD rel err {e:.2e}");
        assert!(e < 1e-6, "{name}, kappa {kappa} chi {chi}: rel err {e:e}");
    }
}

#[test]
fn hessian_matches_finite_differences_on_a_hexagonal_patch() {
    let mut t = hexagonal_patch(4, 3).unwrap();
    assert_fd("hexagonal", &t);
    // Stretched affinely, so pressures and tensions are all nonzero.
    let pos: Vec<Vec2> = t
        .positions()
        .iter()
        .map(|p| Vec2::new(1.2 * p.x, 0.9 * p.y))
        .collect();
    t.set_positions(&pos);
    assert_fd("stretched hexagonal", &t);
}

#[test]
fn hessian_matches_finite_differences_on_perturbed_patches() {
    for seed in 0..3 {
        assert_fd(
            &format!("perturbed seed {seed}"),
            &perturbed_patch(5, 4, 0.15, seed),
        );
    }
}

#[test]
fn hessian_matches_finite_differences_on_a_disordered_tissue() {
    let t = disordered_patch(7, 3);
    let sides: Vec<usize> = (0..t.n_cells()).map(|c| t.mesh().cell(c).len()).collect();
    assert!(sides.iter().any(|&n| n != 6), "no defects were made");
    assert_fd("disordered", &t);
}

#[test]
fn hessian_matches_finite_differences_on_a_periodic_tissue() {
    for (cols, rows) in [(4, 4), (3, 2)] {
        assert_fd(
            &format!("periodic {cols}x{rows}"),
            &periodic_patch(cols, rows, 5),
        );
    }
}

#[test]
fn hessian_is_symmetric_sorted_and_has_translation_null_modes() {
    let m = VertexModel::new(0.16, 3.7).unwrap();
    for t in [
        perturbed_patch(6, 5, 0.15, 9),
        disordered_patch(6, 4),
        periodic_patch(4, 4, 2),
    ] {
        let h = hessian_csr(&m, t.mesh(), &t.positions());
        assert_eq!(h.n_rows, 2 * t.n_vertices());
        let scale = h.data.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for r in 0..h.n_rows {
            let cols = &h.indices[h.indptr[r]..h.indptr[r + 1]];
            assert!(
                cols.windows(2).all(|w| w[0] < w[1]),
                "row {r}: columns not sorted and unique"
            );
            for (k, &c) in cols.iter().enumerate() {
                // Bitwise: block (j, i) is summed from the same products in the same cell order.
                let v = h.data[h.indptr[r] + k];
                assert_eq!(
                    v.to_bits(),
                    h.get(c as usize, r).to_bits(),
                    "H[{r}][{c}] != H[{c}][{r}]"
                );
            }
        }
        for axis in 0..2 {
            let shift: Vec<f64> = (0..h.n_cols)
                .map(|d| if d % 2 == axis { 1.0 } else { 0.0 })
                .collect();
            let hs = h.mul_vec(&shift);
            let worst = hs.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(
                worst < 1e-12 * scale,
                "H * uniform shift along {axis}: {worst:e}"
            );
        }
    }
}

#[test]
fn reduced_hessian_drops_the_fixed_rows_and_columns() {
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let t = perturbed_patch(5, 3, 0.1, 1);
    let keys = t.mesh().vertex_keys.clone();
    let mut cons = Constraints::new();
    cons.fix(keys[0], true, true);
    cons.fix(keys[3], true, false);
    cons.fix(keys[7], false, true);
    let full = hessian_csr(&m, t.mesh(), &t.positions());
    let (red, free) = reduced_hessian_csr(&m, t.mesh(), &t.positions(), &cons);
    assert_eq!(red.n_rows, full.n_rows - 4);
    assert_eq!(free.len(), red.n_rows);
    for d in [0, 1, 6, 15] {
        assert_eq!(free.reduced[d], u32::MAX, "DOF {d} is fixed");
    }
    for r in 0..red.n_rows {
        for c in 0..red.n_cols {
            let (fr, fc) = (free.dofs[r] as usize, free.dofs[c] as usize);
            assert_eq!(red.get(r, c).to_bits(), full.get(fr, fc).to_bits());
        }
    }
}

#[test]
fn pattern_is_reused_with_refreshed_values() {
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let t = perturbed_patch(5, 4, 0.1, 2);
    let mut pattern = HessianPattern::new(t.mesh());
    assert!(pattern.matches(t.mesh()));
    let mut data = vec![0.0; pattern.nnz()];
    let mut t2 = t.clone();
    perturb(&mut t2, 0.05, &mut Rng::new(8));
    pattern.assemble(&m, t2.mesh(), &t2.positions(), &mut data);
    let direct = hessian_csr(&m, t2.mesh(), &t2.positions());
    assert_eq!(pattern.indptr(), direct.indptr);
    assert_eq!(pattern.indices(), direct.indices);
    assert!(data
        .iter()
        .zip(&direct.data)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(!pattern.matches(disordered_patch(5, 1).mesh()));
}

#[test]
fn hessian_is_bitwise_identical_for_1_and_2_threads() {
    let m = VertexModel::new(0.16, 3.7).unwrap();
    for t in [perturbed_patch(60, 60, 0.1, 5), periodic_patch(60, 60, 3)] {
        assert!(t.n_vertices() > 4096, "large enough to run in parallel");
        let run = |n: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| hessian_csr(&m, t.mesh(), &t.positions()))
        };
        let (h1, h2) = (run(1), run(2));
        assert_eq!(h1.indices, h2.indices);
        assert!(h1
            .data
            .iter()
            .zip(&h2.data)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
