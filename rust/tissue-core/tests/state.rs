//! Saved state (checkpoints): a stretched strip saved mid-run and restored continues bit for
//! bit as the uninterrupted run; damaged bytes are refused with an error, never a panic.

use tissue_core::builders::hexagonal_strip;
use tissue_core::scene::{Scene, T1Options};
use tissue_core::RelaxOptions;
use tissue_core::{Tissue, Vec2, VertexModel};

/// A 12 x 4 strip (first T1s at stretch 1.44, rupture at 1.55 with 1 % steps) gripped at both ends, ready to stretch.
fn gripped_strip() -> (Tissue, Scene, f64) {
    let t = hexagonal_strip(12.0, 4.0).unwrap();
    let relax = RelaxOptions {
        tol: 1e-8,
        ..Default::default()
    };
    let mut s = Scene::new(
        VertexModel::new(0.16, 3.7).unwrap(),
        relax,
        Some(T1Options::default()),
    )
    .unwrap();
    let pos = t.positions();
    let (lo, hi) = pos
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.x), hi.max(p.x))
        });
    let left: Vec<usize> = (0..pos.len()).filter(|&v| pos[v].x < lo + 0.5).collect();
    let right: Vec<usize> = (0..pos.len()).filter(|&v| pos[v].x > hi - 0.5).collect();
    s.set_group(&t, "left", &left).unwrap();
    s.set_group(&t, "right", &right).unwrap();
    s.fix_group("left", true, true).unwrap();
    s.fix_group("right", true, true).unwrap();
    (t, s, hi - lo)
}

/// Load steps `from..to` of 1 % each; stops at the first error (rupture can end a strip).
fn stretch(t: &mut Tissue, s: &mut Scene, l0: f64, from: i64, to: i64) {
    for step in from..to {
        s.move_group(t, "right", Vec2::new(0.01 * l0, 0.0)).unwrap();
        if let Err(e) = s.solve(t, step, 1.0 + 0.01 * step as f64, &mut || false) {
            eprintln!("step {step}: {e}");
            return;
        }
    }
}

fn same_bits(a: &[Vec2], b: &[Vec2]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| p.x.to_bits() == q.x.to_bits() && p.y.to_bits() == q.y.to_bits())
}

#[test]
fn restored_run_continues_bit_for_bit() {
    let (mut t, mut s, l0) = gripped_strip();
    stretch(&mut t, &mut s, l0, 1, 48);
    assert!(
        s.events.len() > 3,
        "the strip should have rearranged by stretch 1.48"
    );
    let n_saved = s.events.len();
    let saved = (t.to_state(), s.to_state(&t));
    let mut t2 = Tissue::from_state(&saved.0).unwrap();
    let mut s2 = Scene::from_state(&saved.1, &t2).unwrap();
    assert!(same_bits(&t.positions(), &t2.positions()));

    stretch(&mut t, &mut s, l0, 48, 70);
    stretch(&mut t2, &mut s2, l0, 48, 70);
    assert!(
        s.events.len() > n_saved,
        "no transitions after the save point"
    );
    assert_eq!(s.events, s2.events);
    assert!(same_bits(&t.positions(), &t2.positions()));
    assert_eq!(t.mesh().cell_vertices, t2.mesh().cell_vertices);
    assert_eq!(t.mesh().vertex_edges, t2.mesh().vertex_edges);
}

#[test]
fn damaged_state_is_refused_without_panic() {
    let (mut t, mut s, l0) = gripped_strip();
    stretch(&mut t, &mut s, l0, 1, 70);
    let (tb, sb) = (t.to_state(), s.to_state(&t));
    // Wrong kind, truncation at many lengths, foreign bytes.
    assert!(Tissue::from_state(&sb).is_err());
    assert!(Scene::from_state(&tb, &t).is_err());
    for cut in (0..tb.len()).step_by(97) {
        assert!(
            Tissue::from_state(&tb[..cut]).is_err(),
            "truncated at {cut} was accepted"
        );
    }
    for cut in (0..sb.len()).step_by(13) {
        assert!(Scene::from_state(&sb[..cut], &t).is_err());
    }
    assert!(Tissue::from_state(b"PK\x03\x04 not a state at all").is_err());
    // Single flipped bytes: accepted or refused, but never a panic.
    let mut rng = 0x2545F4914F6CDD1Du64;
    for _ in 0..400 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let mut b = tb.clone();
        let i = (rng % b.len() as u64) as usize;
        b[i] ^= 1 << ((rng >> 60) % 8);
        let r = std::panic::catch_unwind(|| {
            if let Ok(t) = Tissue::from_state(&b) {
                let _ = t.mesh().n_cells();
            }
        });
        assert!(r.is_ok(), "flipping byte {i} panicked");
    }
    // A scene against a tissue it does not belong to.
    let other = hexagonal_strip(6.0, 3.0).unwrap();
    assert!(Scene::from_state(&sb, &other).is_err());
}

#[test]
fn a_scene_state_is_refused_for_any_tissue_but_its_own() {
    // The same strip built twice has the same vertex keys, so the key check alone would accept
    // either; moved by one loading step, the strip is another state of the same tissue.
    let (mut t, mut s, l0) = gripped_strip();
    let (other, _, _) = gripped_strip();
    stretch(&mut t, &mut s, l0, 1, 5);
    let sb = s.to_state(&t);
    assert!(Scene::from_state(&sb, &t).is_ok());
    let err = Scene::from_state(&sb, &other).unwrap_err().to_string();
    assert!(err.contains("saved with another tissue"), "{err}");
    stretch(&mut t, &mut s, l0, 5, 6);
    assert!(Scene::from_state(&sb, &t).is_err());
}

#[test]
fn a_restored_tissue_reuses_vacated_slots_in_the_live_order() {
    // A 3 x 3 grid of squares: four four-fold vertices. Split them all (new slots), collapse
    // the new edges of the first and third (a live slot lies between theirs), in either order (a live slotmap reuses the slot freed last; a
    // freshly loaded one rebuilds its free list by slot index, so one of the orders differs).
    // Then save, restore and split again: both must put the new vertex in the same slot.
    for order in [[0usize, 2], [2, 0]] {
        let pts: Vec<Vec2> = (0..16)
            .map(|i| Vec2::new((i % 4) as f64 + 0.01 * (i as f64).sin(), (i / 4) as f64))
            .collect();
        let cells: Vec<Vec<i64>> = (0..3)
            .flat_map(|y| (0..3).map(move |x| 4 * y + x))
            .map(|c| vec![c, c + 1, c + 5, c + 4])
            .collect();
        let mut t = Tissue::from_polygons(&pts, &cells).unwrap();
        let centres: Vec<_> = [5usize, 6, 9, 10]
            .iter()
            .map(|&i| t.mesh().vertex_keys[i])
            .collect();
        let mut new_edges = Vec::new();
        for &v in &centres {
            let p = t.vertex(v).pos;
            let (tr, _) = t
                .split_fourfold(v, 0, p + Vec2::new(0.02, 0.03), p - Vec2::new(0.02, 0.03))
                .unwrap();
            new_edges.push(tr.halfedge);
        }
        t.collapse_edge(new_edges[order[0]]).unwrap();
        t.collapse_edge(new_edges[order[1]]).unwrap();
        let mut restored = Tissue::from_state(&t.to_state()).unwrap();
        // The restored tissue is the saved one to the last byte, vacant slots included (a
        // pickled tissue, a checkpoint restored twice).
        assert_eq!(restored.to_state(), t.to_state());
        for s in [&mut t, &mut restored] {
            let v = centres[0];
            let p = s.vertex(v).pos;
            s.split_fourfold(v, 1, p + Vec2::new(0.03, 0.0), p - Vec2::new(0.03, 0.0))
                .unwrap();
            s.check_topology().unwrap();
        }
        assert!(same_bits(&t.positions(), &restored.positions()));
        assert_eq!(t.mesh().cell_vertices, restored.mesh().cell_vertices);
        assert_eq!(t.mesh().edges, restored.mesh().edges);
    }
}
