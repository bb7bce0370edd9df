//! Topological transitions (`topology.rs`): each kind checked for the topology it leaves (side
//! counts of C1..C4, who borders whom, counts of vertices, edges, cells and pieces, `check`),
//! each refusal for its error, and random T1 sequences for the invariants.

use crate::common;

use common::{perturbed_patch, polygons};
use proptest::prelude::*;
use tissue_core::builders::hexagonal_patch;
use tissue_core::topology::{Refusal, TransitionKind};
use tissue_core::{CellGeometry, CellKey, CoreError, HalfEdgeKey, Tissue, Vec2, VertexKey};

fn free(_: VertexKey) -> bool {
    false
}

fn sides(t: &Tissue, c: CellKey) -> usize {
    t.cell_loop(c).count()
}

/// Whether cell `a` shares an edge with face `b` (`None` = the outside).
fn borders(t: &Tissue, a: CellKey, b: Option<CellKey>) -> bool {
    t.cell_loop(a)
        .any(|h| t.halfedge(t.halfedge(h).twin).cell == b)
}

fn counts(t: &Tissue) -> (usize, usize, usize) {
    (t.n_vertices(), t.n_edges(), t.n_cells())
}

/// V - E + F with the cells as faces (1 for a disc).
fn euler(t: &Tissue) -> i64 {
    t.n_vertices() as i64 - t.n_edges() as i64 + t.n_cells() as i64
}

/// The first edge (dense order) that `classify_edge` gives `kind`.
fn edge_of_kind(t: &Tissue, kind: TransitionKind) -> HalfEdgeKey {
    (0..t.n_edges())
        .map(|e| t.edge_halfedge(e).unwrap())
        .find(|&h| t.classify_edge(h, &free) == Ok(kind))
        .unwrap_or_else(|| panic!("no {} edge", kind.name()))
}

fn tissue(vertices: &[(f64, f64)], cells: &[&[i64]]) -> Tissue {
    let v: Vec<Vec2> = vertices.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
    let c: Vec<Vec<i64>> = cells.iter().map(|c| c.to_vec()).collect();
    Tissue::from_polygons(&v, &c).unwrap()
}

#[test]
fn bulk_t1_exchanges_neighbours() {
    let mut t = hexagonal_patch(4, 4).unwrap();
    let h = edge_of_kind(&t, TransitionKind::Bulk);
    let faces = t.faces_around_edge(h);
    let [c1, c2, c3, c4] = faces.map(|c| c.expect("a bulk edge has four cells"));
    let before = [c1, c2, c3, c4].map(|c| sides(&t, c));
    assert!(borders(&t, c1, Some(c2)) && !borders(&t, c3, Some(c4)));
    let n = counts(&t);
    let tr = t.transition(h, 0.15, &free).unwrap();
    assert_eq!(tr.kind, TransitionKind::Bulk);
    assert_eq!(tr.cells, faces);
    let after = [c1, c2, c3, c4].map(|c| sides(&t, c));
    assert_eq!(
        after,
        [before[0] - 1, before[1] - 1, before[2] + 1, before[3] + 1]
    );
    assert!(!borders(&t, c1, Some(c2)) && borders(&t, c3, Some(c4)));
    assert_eq!(counts(&t), n);
    // The edge survives, now between C4 (left) and C3, with the requested length.
    assert_eq!(t.halfedge(h).cell, Some(c4));
    assert!((t.edge_vector(h).norm() - 0.15).abs() < 1e-12);
    t.check().unwrap();
    t.check_planar().unwrap();
}

#[test]
fn boundary_edge_t1_squeezes_its_cell_out_of_the_boundary() {
    let mut t = hexagonal_patch(4, 4).unwrap();
    let h = edge_of_kind(&t, TransitionKind::BoundaryEdge);
    let faces = t.faces_around_edge(h);
    let [c1, c2, c3, c4] = faces;
    let inner = c1.or(c2).unwrap();
    assert!(
        c1.is_none() != c2.is_none(),
        "one side of a boundary edge is the outside"
    );
    let (c3, c4) = (c3.unwrap(), c4.unwrap());
    let before = [inner, c3, c4].map(|c| sides(&t, c));
    let n = counts(&t);
    let tr = t.transition(h, 0.15, &free).unwrap();
    assert_eq!(tr.kind, TransitionKind::BoundaryEdge);
    assert_eq!(tr.cells, faces);
    assert_eq!(
        [inner, c3, c4].map(|c| sides(&t, c)),
        [before[0] - 1, before[1] + 1, before[2] + 1]
    );
    assert!(borders(&t, c3, Some(c4)));
    assert_eq!(counts(&t), n);
    t.check().unwrap();
    t.check_planar().unwrap();
}

#[test]
fn boundary_end_t1_brings_a_cell_to_the_boundary() {
    let mut t = hexagonal_patch(4, 4).unwrap();
    let h = edge_of_kind(&t, TransitionKind::BoundaryEnd);
    let faces = t.faces_around_edge(h);
    let [c1, c2, c3, c4] = faces;
    let (c1, c2) = (c1.unwrap(), c2.unwrap());
    assert!(
        c3.is_none() != c4.is_none(),
        "exactly one end on the boundary"
    );
    let reaching = c3.or(c4).unwrap();
    let before = [c1, c2, reaching].map(|c| sides(&t, c));
    let n = counts(&t);
    let tr = t.transition(h, 0.15, &free).unwrap();
    assert_eq!(tr.kind, TransitionKind::BoundaryEnd);
    assert_eq!(tr.cells, faces);
    assert_eq!(
        [c1, c2, reaching].map(|c| sides(&t, c)),
        [before[0] - 1, before[1] - 1, before[2] + 1]
    );
    assert!(!borders(&t, c1, Some(c2)));
    // The new edge joins the reaching cell to the outside.
    assert!(borders(&t, reaching, None));
    assert_eq!(counts(&t), n);
    t.check().unwrap();
    t.check_planar().unwrap();
}

#[test]
fn rupture_splits_a_one_cell_wide_strip() {
    let mut t = hexagonal_patch(3, 1).unwrap();
    let h = edge_of_kind(&t, TransitionKind::Rupture);
    let faces = t.faces_around_edge(h);
    assert_eq!(&faces[2..], &[None, None]);
    let (c1, c2) = (faces[0].unwrap(), faces[1].unwrap());
    let before = [c1, c2].map(|c| sides(&t, c));
    let (v, e, f) = counts(&t);
    let tr = t.transition(h, 0.15, &free).unwrap();
    assert_eq!(tr.kind, TransitionKind::Rupture);
    assert_eq!(tr.cells, faces);
    assert_eq!(
        [c1, c2].map(|c| sides(&t, c)),
        [before[0] - 1, before[1] - 1]
    );
    assert!(!borders(&t, c1, Some(c2)));
    // The edge is gone and the strip is in two pieces.
    assert_eq!(counts(&t), (v, e - 1, f));
    assert_eq!(t.topology_summary().pieces, 2);
    t.check().unwrap();
    let err = t.transition(h, 0.15, &free).unwrap_err();
    assert_eq!(err.to_string(), "no such edge");
}

#[test]
fn merge_removes_a_boundary_corner() {
    let mut t = hexagonal_patch(4, 4).unwrap();
    let h = edge_of_kind(&t, TransitionKind::Merge);
    let he = t.halfedge(h);
    let (a, b) = (he.origin, t.dest(h));
    assert!(t.degree(a) == 2 || t.degree(b) == 2);
    let cell = he.cell.or(t.halfedge(he.twin).cell).unwrap();
    let before = sides(&t, cell);
    let (v, e, f) = counts(&t);
    let tr = t.transition(h, 0.15, &free).unwrap();
    assert_eq!(tr.kind, TransitionKind::Merge);
    assert!(tr.cells[..2].contains(&Some(cell)) && tr.cells[2..] == [None, None]);
    assert_eq!(sides(&t, cell), before - 1);
    assert_eq!(counts(&t), (v - 1, e - 1, f));
    t.check().unwrap();
    t.check_planar().unwrap();
}

/// The half-edge from vertex `a` to vertex `b` (dense indices).
fn halfedge_between(t: &Tissue, a: usize, b: usize) -> HalfEdgeKey {
    let m = t.mesh();
    let (ka, kb) = (m.vertex_keys[a], m.vertex_keys[b]);
    t.outgoing(ka)
        .find(|&h| t.dest(h) == kb)
        .expect("an edge a->b")
}

fn refusal_message(t: &mut Tissue, h: HalfEdgeKey, held: &dyn Fn(VertexKey) -> bool) -> String {
    let before = t.to_state();
    let err = t.transition(h, 0.15, held).unwrap_err();
    assert_eq!(
        t.to_state(),
        before,
        "a refused transition leaves the tissue as it was"
    );
    err.to_string()
}

#[test]
fn a_triangle_cannot_lose_a_side() {
    // A triangle on top of a square; the shared edge 0-1 has degree-3 ends.
    let mut t = tissue(
        &[(0.0, 0.0), (1.0, 0.0), (0.5, 0.8), (0.0, -1.0), (1.0, -1.0)],
        &[&[0, 1, 2], &[0, 3, 4, 1]],
    );
    let h = halfedge_between(&t, 0, 1);
    let tri = t.halfedge(h).cell;
    assert_eq!(t.classify_edge(h, &free), Err(Refusal::Triangle(tri)));
    let msg = refusal_message(&mut t, h, &free);
    assert_eq!(
        msg,
        "no transition possible on this edge: a cell would be left with fewer than 3 sides"
    );
}

#[test]
fn a_three_edge_boundary_loop_cannot_lose_an_edge() {
    // Three quadrilaterals around a central triangle fill a triangle: the outside is a loop of
    // three edges, every cell on it has four sides.
    let mut t = tissue(
        &[
            (0.0, 0.0),
            (4.0, 0.0),
            (2.0, 3.5),
            (1.5, 1.0),
            (2.5, 1.0),
            (2.0, 1.9),
        ],
        &[&[0, 1, 4, 3], &[1, 2, 5, 4], &[2, 0, 3, 5], &[3, 4, 5]],
    );
    let h = halfedge_between(&t, 1, 0); // the outside half-edge
    assert_eq!(t.halfedge(h).cell, None);
    assert_eq!(t.classify_edge(h, &free), Err(Refusal::Triangle(None)));
    let msg = refusal_message(&mut t, h, &free);
    assert_eq!(msg, "no transition possible on this edge: a boundary loop would be left with fewer than 3 edges");
}

#[test]
fn a_gripped_vertex_is_not_moved() {
    let mut t = hexagonal_patch(4, 4).unwrap();
    let h = edge_of_kind(&t, TransitionKind::Bulk);
    let a = t.halfedge(h).origin;
    let held = move |v: VertexKey| v == a;
    assert_eq!(t.classify_edge(h, &held), Err(Refusal::Constrained(a)));
    let msg = refusal_message(&mut t, h, &held);
    assert_eq!(
        msg,
        "no transition possible on this edge: an end vertex is held by a constraint"
    );
}

#[test]
fn the_same_cell_on_both_ends_is_refused() {
    // C1 (top, 0 1 5 4) and C2 (bottom, 1 0 2 3) share the edge 0-1; C3 is a U around C2 that
    // touches C1 on both sides, so it is the third face at both ends.
    let mut t = tissue(
        &[
            (1.0, 0.0),
            (2.0, 0.0),
            (1.0, -1.0),
            (2.0, -1.0),
            (1.0, 1.0),
            (2.0, 1.0),
            (0.0, 1.0),
            (0.0, -2.0),
            (3.0, -2.0),
            (3.0, 1.0),
        ],
        &[
            &[0, 1, 5, 4],
            &[1, 0, 2, 3],
            &[6, 7, 8, 9, 5, 1, 3, 2, 0, 4],
        ],
    );
    let h = halfedge_between(&t, 0, 1);
    let [_, _, c3, c4] = t.faces_around_edge(h);
    assert!(c3.is_some() && c3 == c4);
    assert_eq!(t.classify_edge(h, &free), Err(Refusal::SameCell));
    let msg = refusal_message(&mut t, h, &free);
    assert_eq!(
        msg,
        "no transition possible on this edge: the same cell lies on both ends of the edge"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Random T1 sequences on random bulk edges of a perturbed patch: after each, the four
    /// cells' side counts change by -1, -1, +1, +1, the counts of vertices, edges and cells and
    /// the Euler characteristic stay, and the invariants hold (`check` too whenever every cell
    /// still has positive area: a T1 on a long edge may fold a cell).
    #[test]
    fn random_bulk_t1s_keep_the_tissue_valid(
        seed in 0u64..1_000,
        picks in proptest::collection::vec(any::<u32>(), 1..30),
    ) {
        let mut t = perturbed_patch(5, 4, 0.05, seed);
        let (n, chi) = (counts(&t), euler(&t));
        for pick in picks {
            let bulk: Vec<HalfEdgeKey> = (0..t.n_edges())
                .map(|e| t.edge_halfedge(e).unwrap())
                .filter(|&h| t.classify_edge(h, &free) == Ok(TransitionKind::Bulk))
                .collect();
            if bulk.is_empty() {
                break;
            }
            let h = bulk[pick as usize % bulk.len()];
            let faces = t.faces_around_edge(h);
            let cells = faces.map(|c| c.unwrap());
            let before = cells.map(|c| sides(&t, c));
            let tr = t.transition(h, 0.1, &free).unwrap();
            prop_assert_eq!(tr.kind, TransitionKind::Bulk);
            prop_assert_eq!(tr.cells, faces);
            prop_assert_eq!(cells.map(|c| sides(&t, c)), [before[0] - 1, before[1] - 1, before[2] + 1, before[3] + 1]);
            prop_assert_eq!(counts(&t), n);
            prop_assert_eq!(euler(&t), chi);
            prop_assert!(t.check_topology().is_ok(), "{:?}", t.check_topology());
            let mut g = CellGeometry::default();
            g.update(t.mesh(), &t.positions());
            if g.area.iter().all(|&a| a > 0.0) {
                prop_assert!(t.check().is_ok(), "{:?}", t.check());
            }
        }
    }
}

/// The face edges of a patch's left end: both ends within half a cell of the leftmost x and at
/// the same x (the vertical edges a sliding grip's lines hold).
fn left_face_edges(t: &Tissue) -> Vec<HalfEdgeKey> {
    let x_min = t
        .vertex_keys()
        .map(|v| t.vertex(v).pos.x)
        .fold(f64::INFINITY, f64::min);
    let near = |v: VertexKey| t.vertex(v).pos.x < x_min + 0.6;
    (0..t.n_edges())
        .map(|e| t.edge_halfedge(e).unwrap())
        .filter(|&h| {
            let (a, b) = (t.halfedge(h).origin, t.dest(h));
            near(a) && near(b) && (t.vertex(a).pos.x - t.vertex(b).pos.x).abs() < 1e-9
        })
        .collect()
}

#[test]
fn grip_face_edges_merge_or_flip_on_the_grip_line() {
    let t0 = hexagonal_patch(4, 5).unwrap();
    let faces = left_face_edges(&t0);
    let mut seen = (0, 0);
    for h in faces {
        let mut t = t0.clone();
        let (a, b) = (t.halfedge(h).origin, t.dest(h));
        let mid = 0.5 * (t.vertex(a).pos + t.vertex(b).pos);
        let corner = t.degree(a) == 2 || t.degree(b) == 2;
        let n = counts(&t);
        let kind = t.classify_grip_edge(h).unwrap();
        let (tr, released) = t.grip_transition(h, 0, 0.15).unwrap();
        assert_eq!(tr.kind, kind);
        assert_eq!(
            kind == TransitionKind::GripMerge,
            corner,
            "a merge exactly at a corner"
        );
        t.check_topology().unwrap();
        let stays = if released == a { b } else { a };
        assert_eq!(
            t.vertex(stays).pos,
            mid,
            "the vertex that stays is on the grip line"
        );
        assert!(t.is_boundary_vertex(stays));
        match kind {
            TransitionKind::GripMerge => {
                seen.0 += 1;
                assert!(t.vertex_keys().all(|v| v != released), "merged away");
                assert_eq!(counts(&t), (n.0 - 1, n.1 - 1, n.2));
            }
            TransitionKind::GripT1 => {
                seen.1 += 1;
                assert_eq!(counts(&t), n);
                // The new edge lies along the held axis, its inner end inside the tissue.
                assert_eq!(t.vertex(released).pos, mid + Vec2::new(0.15, 0.0));
                assert!(!t.is_boundary_vertex(released));
            }
            other => panic!("a grip face edge gave {}", other.name()),
        }
    }
    assert!(
        seen.0 > 0 && seen.1 > 0,
        "both kinds on a hexagonal end: {seen:?}"
    );
}

#[test]
fn grip_transitions_refuse_edges_that_cross_the_tissue() {
    let mut t = hexagonal_patch(4, 4).unwrap();
    let h = edge_of_kind(&t, TransitionKind::Bulk);
    let a = t.halfedge(h).origin;
    assert_eq!(t.classify_grip_edge(h), Err(Refusal::Constrained(a)));
    let err = t.grip_transition(h, 0, 0.15).unwrap_err().to_string();
    assert!(
        err.contains("no grip transition possible") && err.contains("held"),
        "{err}"
    );
}

#[test]
fn a_t1_by_hand_checks_its_new_length_and_gives_back_one_that_folds() {
    let mut t = hexagonal_patch(4, 4).unwrap();
    let h = edge_of_kind(&t, TransitionKind::Bulk);
    let edge = (0..t.n_edges())
        .find(|&e| t.edge_halfedge(e) == Some(h))
        .unwrap();
    let before = polygons(&t);
    for bad in [1e-12, 0.0, -0.15, f64::NAN, f64::INFINITY] {
        let err = t.transition_checked(h, bad, &free).unwrap_err();
        assert!(
            matches!(err, CoreError::InvalidParameter(_))
                && err
                    .to_string()
                    .contains("new_length must be finite and >= 1e-9"),
            "{err}"
        );
    }
    // A new edge far longer than its cells folds the tissue: refused, the tissue as it was.
    let err = t.transition_checked(h, 10.0, &free).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, CoreError::Topology(_)), "{msg}");
    assert!(
        msg.contains(&format!(
            "a transition of edge {edge} with new_length 10 would leave"
        )) && msg.contains("folded")
            && msg.contains("the tissue is unchanged"),
        "{msg}"
    );
    assert_eq!(polygons(&t), before);
    t.check_planar().unwrap();
    // A refusal of the transition itself is the plain one, the tissue untouched.
    let a = t.halfedge(h).origin;
    let err = t.transition_checked(h, 0.15, &|v| v == a).unwrap_err();
    assert!(err.to_string().contains("held by a constraint"), "{err}");
    assert_eq!(polygons(&t), before);
    // A tissue its user already folded is transformed all the same.
    let mut folded = t.clone();
    let far = t.vertex_keys().find(|&v| v != a && v != t.dest(h)).unwrap();
    folded.set_position(far, t.vertex(a).pos + Vec2::new(0.01, 0.01));
    assert!(folded.check_planar().is_err());
    assert!(folded.transition_checked(h, 10.0, &free).is_ok());
    // A new edge of a sensible length is the ordinary T1.
    assert_eq!(
        t.transition_checked(h, 0.15, &free).unwrap().kind,
        TransitionKind::Bulk
    );
    t.check_planar().unwrap();
}
