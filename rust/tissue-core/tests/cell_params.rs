//! Per-cell mechanics (crate::cell_params, issue #23): the energy against an independent sum,
//! forces and the Hessian against central differences on disordered and periodic tissues with
//! random per-cell parameters; the model's values per cell give the scalar model bit for bit
//! (energy, forces, Hessian, stresses, a relaxation); Eq (5) = Eq (6) per cell; values survive
//! T1s and a saved state; bad values are refused naming the cell.

use crate::common::{fd_error, forces, perturb, perturbed_patch, Rng};
use proptest::prelude::*;
use tissue_core::builders::{hexagonal_periodic, hexagonal_strip, unit_hexagon_edge};
use tissue_core::hessian::hessian_csr;
use tissue_core::{
    relax, Constraints, FireParams, RelaxOptions, Solver, Tissue, Vec2, VertexModel,
};

/// A perturbed patch with a few bulk T1s: pentagons and heptagons.
fn disordered(seed: u64) -> Tissue {
    let mut t = perturbed_patch(5, 4, 0.0, seed);
    let mut rng = Rng::new(seed);
    let never = |_| false;
    let edges = t.mesh().edge_halfedges.clone();
    let mut used = std::collections::HashSet::new();
    for _ in 0..edges.len() / 6 {
        let h = edges[(rng.next_u64() % edges.len() as u64) as usize];
        let faces = t.faces_around_edge(h);
        if faces.iter().any(|f| f.is_none() || used.contains(f))
            || t.classify_edge(h, &never).is_err()
        {
            continue;
        }
        t.transition(h, 0.3, &never).unwrap();
        used.extend(faces);
    }
    perturb(&mut t, 0.06 * unit_hexagon_edge(), &mut rng);
    t.check().unwrap();
    t
}

/// Random per-cell values of all four parameters, in ranges a tissue may hold.
fn randomize(t: &mut Tissue, rng: &mut Rng) {
    let n = t.n_cells();
    let mut draw = |lo: f64, hi: f64| -> Vec<Option<f64>> {
        (0..n)
            .map(|_| Some(lo + (hi - lo) * 0.5 * (rng.sym() + 1.0)))
            .collect()
    };
    let (k, a0, kappa, chi) = (
        draw(0.3, 3.0),
        draw(0.6, 1.5),
        draw(0.0, 1.0),
        draw(3.0, 4.5),
    );
    for (j, v) in [k, a0, kappa, chi].iter().enumerate() {
        t.set_cell_param(j, Some(v)).unwrap();
    }
}

/// sum_i k_i/2 (a_i - a0_i)^2 + kappa_i/2 (p_i - chi_i)^2 from each cell's own polygon.
fn independent_energy(t: &Tissue, m: &VertexModel) -> f64 {
    let mesh = t.mesh();
    let pos = t.positions();
    let params = t.cell_params();
    (0..mesh.n_cells())
        .map(|c| {
            let pts = mesh.cell_polygon(c, &pos);
            let n = pts.len();
            let (mut a, mut p) = (0.0, 0.0);
            for i in 0..n {
                let (u, w) = (pts[i], pts[(i + 1) % n]);
                a += 0.5 * (u.x * w.y - w.x * u.y);
                p += (w - u).norm();
            }
            let q = params[c];
            let k = q.area_stiffness.unwrap_or(1.0);
            let a0 = q.area0.unwrap_or(1.0);
            let kappa = q.kappa.unwrap_or(m.kappa);
            let chi = q.chi.unwrap_or(m.chi);
            0.5 * k * (a - a0) * (a - a0) + 0.5 * kappa * (p - chi) * (p - chi)
        })
        .sum()
}

/// max |H - H_fd| / max |H| with H_fd from central differences of the forces.
fn hessian_fd_error(t: &Tissue, m: &VertexModel) -> f64 {
    let h = hessian_csr(m, t.mesh(), &t.positions());
    let pos = t.positions();
    let mut tp = t.clone();
    let step = 1e-6;
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for v in 0..t.n_vertices() {
        for ax in 0..2 {
            let mut p = pos.clone();
            p[v][ax] += step;
            tp.set_positions(&p);
            let fp = forces(&tp, m);
            p[v][ax] -= 2.0 * step;
            tp.set_positions(&p);
            let fm = forces(&tp, m);
            for w in 0..t.n_vertices() {
                for bx in 0..2 {
                    let fd = -(fp[w][bx] - fm[w][bx]) / (2.0 * step);
                    let an = h.get(2 * w + bx, 2 * v + ax);
                    err = err.max((fd - an).abs());
                    scale = scale.max(an.abs());
                }
            }
        }
    }
    err / scale
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// Random parameters on a random disordered tissue: the energy is the independent sum,
    /// the forces and the Hessian match central differences.
    #[test]
    fn per_cell_energy_forces_and_hessian_are_right(seed in 0u64..10_000) {
        let mut t = disordered(seed);
        let mut rng = Rng::new(seed ^ 0xabcdef);
        randomize(&mut t, &mut rng);
        let m = VertexModel::new(0.2, 3.7).unwrap();
        let e = m.energy(t.mesh(), &t.positions());
        let e_ind = independent_energy(&t, &m);
        prop_assert!((e - e_ind).abs() <= 1e-12 * e_ind.abs().max(1.0), "{e} vs {e_ind}");
        let ef = fd_error(&t, &m);
        prop_assert!(ef < 1e-6, "force FD error {ef}");
        let eh = hessian_fd_error(&t, &m);
        prop_assert!(eh < 1e-5, "Hessian FD error {eh}");
    }
}

#[test]
fn per_cell_parameters_on_a_periodic_tissue() {
    let mut t = hexagonal_periodic(4, 4).unwrap();
    let mut rng = Rng::new(7);
    let l = t.periodic_box().unwrap();
    t.set_box(Vec2::new(1.1 * l.x, 0.95 * l.y), true).unwrap();
    perturb(&mut t, 0.08, &mut rng);
    randomize(&mut t, &mut rng);
    let m = VertexModel::new(0.1, 3.8).unwrap();
    let (e, e_ind) = (
        m.energy(t.mesh(), &t.positions()),
        independent_energy(&t, &m),
    );
    assert!((e - e_ind).abs() <= 1e-12 * e_ind.abs(), "{e} vs {e_ind}");
    assert!(fd_error(&t, &m) < 1e-6);
    assert!(hessian_fd_error(&t, &m) < 1e-5);
}

/// Only some parameters, and only some cells: the rest from the model (which may change).
#[test]
fn unset_parameters_come_from_the_model() {
    let mut t = disordered(3);
    let n = t.n_cells();
    let chi: Vec<Option<f64>> = (0..n)
        .map(|c| (c % 3 == 0).then_some(3.2 + 0.01 * c as f64))
        .collect();
    t.set_cell_param(3, Some(&chi)).unwrap();
    for m in [
        VertexModel::new(0.2, 3.7).unwrap(),
        VertexModel::new(0.05, 4.0).unwrap(),
    ] {
        let e = m.energy(t.mesh(), &t.positions());
        assert!((e - independent_energy(&t, &m)).abs() < 1e-12 * e.abs());
        assert!(fd_error(&t, &m) < 1e-6);
    }
}

/// The model's own values set on every cell take the per-cell code path and give every
/// result of the scalar path to the last bit.
#[test]
fn the_models_values_per_cell_are_the_scalar_model_bit_for_bit() {
    let m = VertexModel::new(0.16, 3.7).unwrap();
    let plain = disordered(11);
    let mut per = plain.clone();
    let n = per.n_cells();
    for (j, v) in [1.0, 1.0, m.kappa, m.chi].into_iter().enumerate() {
        per.set_cell_param(j, Some(&vec![Some(v); n])).unwrap();
    }
    assert!(per.mesh().cell_params.is_some() && plain.mesh().cell_params.is_none());
    let pos = plain.positions();
    let bits = |v: &[Vec2]| {
        v.iter()
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
            .collect::<Vec<_>>()
    };
    assert_eq!(
        m.energy(plain.mesh(), &pos).to_bits(),
        m.energy(per.mesh(), &pos).to_bits()
    );
    assert_eq!(bits(&forces(&plain, &m)), bits(&forces(&per, &m)));
    let (h0, h1) = (
        hessian_csr(&m, plain.mesh(), &pos),
        hessian_csr(&m, per.mesh(), &pos),
    );
    assert!(h0
        .data
        .iter()
        .zip(&h1.data)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!(
        m.cell_stresses(plain.mesh(), &pos),
        m.cell_stresses(per.mesh(), &pos)
    );
    assert_eq!(
        m.cell_stresses_eq5(plain.mesh(), &pos),
        m.cell_stresses_eq5(per.mesh(), &pos)
    );
    // A whole relaxation of a gripped strip, Newton and FIRE.
    for solver in ["fire", "newton"] {
        let mut runs = [
            hexagonal_strip(8.0, 4.0).unwrap(),
            hexagonal_strip(8.0, 4.0).unwrap(),
        ];
        let nc = runs[1].n_cells();
        for (j, v) in [1.0, 1.0, m.kappa, m.chi].into_iter().enumerate() {
            runs[1].set_cell_param(j, Some(&vec![Some(v); nc])).unwrap();
        }
        let opts = RelaxOptions {
            solver: if solver == "fire" {
                Solver::Fire(FireParams::default())
            } else {
                Solver::newton()
            },
            max_iter: 100_000,
            ..RelaxOptions::default()
        };
        let out: Vec<Vec<u64>> = runs
            .iter_mut()
            .map(|t| {
                // Grips: the end columns held, stretched 10 %.
                let mut p = t.positions();
                let (lo, hi) = p
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q.x), b.max(q.x)));
                let mut cons = Constraints::default();
                let keys = t.mesh().vertex_keys.clone();
                for (q, &k) in p.iter_mut().zip(&keys) {
                    if q.x < lo + 0.3 || q.x > hi - 0.3 {
                        cons.fix(k, true, true);
                    }
                    q.x *= 1.1;
                }
                t.set_positions(&p);
                relax(t, &m, &cons, &opts, &mut || false).unwrap();
                bits(&t.positions())
            })
            .collect();
        assert_eq!(out[0], out[1], "{solver}");
    }
}

#[test]
fn eq5_equals_eq6_with_per_cell_parameters() {
    let mut t = disordered(5);
    randomize(&mut t, &mut Rng::new(99));
    let m = VertexModel::new(0.2, 3.7).unwrap();
    let pos = t.positions();
    for (s6, s5) in m
        .cell_stresses(t.mesh(), &pos)
        .iter()
        .zip(m.cell_stresses_eq5(t.mesh(), &pos))
    {
        assert!((s6 - s5).abs().max() < 1e-12, "{s6} vs {s5}");
    }
}

#[test]
fn cells_keep_their_values_through_t1s_and_a_saved_state() {
    let mut t = disordered(21);
    randomize(&mut t, &mut Rng::new(5));
    let keys: Vec<_> = t.mesh().cell_keys.clone();
    let before: Vec<_> = t.cell_params();
    let never = |_| false;
    let mut done = 0;
    for h in t.mesh().edge_halfedges.clone() {
        if t.faces_around_edge(h).iter().all(Option::is_some)
            && t.classify_edge(h, &never).is_ok()
            && t.transition(h, 0.3, &never).is_ok()
        {
            done += 1;
        }
        if done == 3 {
            break;
        }
    }
    assert_eq!(done, 3);
    let mesh = t.mesh();
    let table = mesh.cell_params.as_deref().unwrap();
    for (k, p) in keys.iter().zip(&before) {
        assert_eq!(table[mesh.cell_index[*k] as usize], *p);
    }
    let back = Tissue::from_state(&t.to_state()).unwrap();
    assert_eq!(back.cell_params(), t.cell_params());
    let m = VertexModel::new(0.2, 3.7).unwrap();
    assert_eq!(
        m.energy(back.mesh(), &back.positions()).to_bits(),
        m.energy(t.mesh(), &t.positions()).to_bits()
    );
}

#[test]
fn bad_values_are_refused_naming_the_cell() {
    let mut t = disordered(1);
    let n = t.n_cells();
    let mut v = vec![Some(1.0); n];
    v[4] = Some(-0.5);
    let err = t.set_cell_param(2, Some(&v)).unwrap_err().to_string();
    assert!(err.contains("cell 4") && err.contains("kappa"), "{err}");
    v[4] = Some(f64::NAN);
    assert!(t.set_cell_param(0, Some(&v)).is_err());
    v[4] = Some(0.0);
    let err = t.set_cell_param(1, Some(&v)).unwrap_err().to_string();
    assert!(err.contains("cell 4") && err.contains("area0"), "{err}");
    assert!(t.set_cell_param(3, Some(&v[1..])).is_err());
    assert!(
        t.cell_params().iter().all(|p| p.is_unset()),
        "nothing changed"
    );
}
