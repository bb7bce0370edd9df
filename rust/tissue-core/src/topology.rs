//! Topological transitions: T1 neighbour exchange in the bulk and at the free boundary,
//! rupture, and removal of short boundary corners.
//!
//! Labels used throughout, for the half-edge h = a->b and its twin t = b->a:
//!
//! ```text
//!        x           y          C1 = cell(h) (left of a->b), C2 = cell(t)
//!         \   C1    /           C3 = the third face at a, C4 = the third face at b
//!     C3   a ----- b   C4       (any face may be the outside, `None`)
//!         /   C2    \
//!        x'          y'
//! ```
//!
//! A T1 replaces the edge by a perpendicular one of length `new_length` through its midpoint:
//! C1 and C2 lose contact, C3 and C4 gain it, a keeps x and takes y, b keeps y' and takes x'.
//! Every boundary case is the same surgery with some faces outside:
//! - C1 or C2 outside: a boundary edge; its inner cell is squeezed out of the boundary.
//! - C3 (or C4) outside: one end on the boundary; C4 (or C3) reaches the boundary.
//! - C3 and C4 outside: both ends on the boundary (a one-cell-wide neck). The new edge would
//!   have the outside on both sides, so it is removed instead: the tissue ruptures there.
//!
//! On a periodic tissue (no outside, so only bulk T1s) the image shifts follow the surgery:
//! b->y becomes a->y with shift S(a->b) + S(b->y), a->x' becomes b->x' with
//! S(b->a) + S(a->x'), twins negated. The new edge is placed with the unwrapped edge vector:
//! midpoint in a's frame, b put back in its own frame (minus S(a->b) L) so its other shifts
//! stay valid. A merge re-origins the removed vertex's edges the same way.
//!
//! **Grip faces.** A sliding grip holds its vertices in one coordinate and lets them slide
//! along the grip line; as the end contracts, the face edges between two of them shorten. Their
//! two ends are on the line and must stay there, so the ordinary transitions (which move both
//! ends off it) are replaced by ones that keep the grip line covered (docs/topology.md):
//! - an end of degree 2 (a corner of one end cell): the two vertices merge into one at the
//!   midpoint, which is on the line (`GripMerge`);
//! - both ends of degree 3 (a boundary edge: C1 or C2 outside): the T1 of a boundary edge,
//!   with the new edge along the grip's axis: its outer end on the line where the old edge's
//!   midpoint was (still gripped), its inner end inside the tissue, released (`GripT1`);
//! - an edge from a vertex of the grip face into the tissue (its gripped end has the outside
//!   as third face, its other end is free): the boundary-end T1, with the new edge laid on
//!   the grip line, both ends gripped; the cell beyond the free end joins the grip face
//!   (`GripJoin`, the reverse of `GripT1`).

use crate::error::{CoreError, Result};
use crate::geometry::{perp, Vec2};
use crate::graph::{shift_add, shift_neg, shift_offset, CellKey, HalfEdgeKey, Tissue, VertexKey};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TransitionKind {
    /// All four faces are cells.
    Bulk,
    /// The edge lies on the boundary (C1 or C2 outside).
    BoundaryEdge,
    /// One end on the boundary (C3 or C4 outside).
    BoundaryEnd,
    /// Both ends on the boundary: the edge is removed and the tissue separates there.
    Rupture,
    /// A boundary corner of degree 2 on a short edge is merged into its neighbour.
    Merge,
    /// Two vertices sliding on one grip line, one of degree 2, merge into one on that line.
    GripMerge,
    /// A grip-face edge between two degree-3 vertices on one grip line: a boundary-edge T1
    /// whose outer vertex stays on the line and whose inner vertex leaves the grip.
    GripT1,
    /// An edge from a grip-face vertex into the tissue: a boundary-end T1 whose new edge lies
    /// on the grip line, both ends gripped; the cell beyond the free end joins the grip face.
    GripJoin,
    /// A short edge whose T1 was already undone once in the same solve (both topologies
    /// collapse it) shrunk to one four-fold vertex at its midpoint (docs/topology.md).
    FourFold,
    /// A four-fold vertex split into two three-fold ones along the direction that lowers the
    /// energy, when its pull exceeds the new edge's line tension.
    Resolve,
}

impl TransitionKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Bulk => "bulk",
            Self::BoundaryEdge => "boundary_edge",
            Self::BoundaryEnd => "boundary_end",
            Self::Rupture => "rupture",
            Self::Merge => "merge",
            Self::GripMerge => "grip_merge",
            Self::GripT1 => "grip_t1",
            Self::GripJoin => "grip_join",
            Self::FourFold => "four_fold",
            Self::Resolve => "resolve",
        }
    }
}

/// Smallest length of a T1's new edge: shorter, its two ends would count as coincident vertices.
pub const MIN_NEW_LENGTH: f64 = crate::graph::COINCIDENT_TOL;

/// What a transition did, with the faces involved (keys are stable across transitions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub kind: TransitionKind,
    /// The edge's half-edge (it survives a T1; it is gone after a rupture or merge).
    pub halfedge: HalfEdgeKey,
    pub vertices: [VertexKey; 2],
    /// [C1, C2, C3, C4]: C1, C2 lost contact, C3, C4 gained it (`None` = outside).
    pub cells: [Option<CellKey>; 4],
    /// Midpoint of the old edge (wrapped into the box on a periodic tissue).
    pub position: Vec2,
    /// Length of the old edge.
    pub length: f64,
}

/// Why a transition cannot be done on an edge; the edge is then left as it is.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// A cell (or, for `None`, a boundary loop) would be left with fewer than 3 sides.
    Triangle(Option<CellKey>),
    /// An end vertex is held by a constraint (a clamp): moving it would break the clamp.
    Constrained(VertexKey),
    /// The same cell lies on both ends (C3 == C4): the new edge would border one cell twice.
    SameCell,
    /// An end vertex has degree other than 2 or 3.
    Degree(VertexKey, usize),
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Triangle(Some(_)) => write!(f, "a cell would be left with fewer than 3 sides"),
            Refusal::Triangle(None) => {
                write!(f, "a boundary loop would be left with fewer than 3 edges")
            }
            Refusal::Constrained(_) => write!(f, "an end vertex is held by a constraint"),
            Refusal::SameCell => write!(f, "the same cell lies on both ends of the edge"),
            Refusal::Degree(_, d) => write!(f, "an end vertex has degree {d}"),
        }
    }
}

impl Tissue {
    /// Side count of the face of half-edge `h` (a cell or a boundary loop).
    fn loop_len(&self, h: HalfEdgeKey) -> usize {
        self.face_loop(h).count()
    }

    /// The transition an edge would undergo, or why none is possible. `held` tells whether a
    /// vertex is constrained.
    pub fn classify_edge(
        &self,
        h: HalfEdgeKey,
        held: &dyn Fn(VertexKey) -> bool,
    ) -> std::result::Result<TransitionKind, Refusal> {
        let he = &self.halfedges[h];
        let t = he.twin;
        let (a, b) = (he.origin, self.halfedges[t].origin);
        for v in [a, b] {
            if held(v) {
                return Err(Refusal::Constrained(v));
            }
        }
        let (da, db) = (self.degree(a), self.degree(b));
        if da == 2 || db == 2 {
            // A boundary corner: merge it away unless its cell, or the boundary loop, would be
            // left with fewer than 3 sides.
            for k in [h, t] {
                if self.loop_len(k) <= 3 {
                    return Err(Refusal::Triangle(self.halfedges[k].cell));
                }
            }
            return Ok(TransitionKind::Merge);
        }
        for (v, d) in [(a, da), (b, db)] {
            if d != 3 {
                return Err(Refusal::Degree(v, d));
            }
        }
        let [c1, c2, c3, c4] = self.t1_faces(h);
        // C1 and C2 each lose a side; a boundary loop of 3 edges would become a double edge.
        for k in [h, t] {
            if self.loop_len(k) <= 3 {
                return Err(Refusal::Triangle(self.halfedges[k].cell));
            }
        }
        if c3.is_some() && c3 == c4 {
            return Err(Refusal::SameCell);
        }
        Ok(match (c1, c2, c3, c4) {
            (_, _, None, None) => TransitionKind::Rupture,
            (None, _, _, _) | (_, None, _, _) => TransitionKind::BoundaryEdge,
            (_, _, None, _) | (_, _, _, None) => TransitionKind::BoundaryEnd,
            _ => TransitionKind::Bulk,
        })
    }

    /// The faces a transition of this edge touches: [C1, C2, C3, C4] when both ends have
    /// degree 3, else the two faces of the edge.
    pub fn faces_around_edge(&self, h: HalfEdgeKey) -> [Option<CellKey>; 4] {
        let (a, b) = (self.halfedges[h].origin, self.dest(h));
        if self.degree(a) == 3 && self.degree(b) == 3 {
            self.t1_faces(h)
        } else {
            [
                self.halfedges[h].cell,
                self.halfedges[self.halfedges[h].twin].cell,
                None,
                None,
            ]
        }
    }

    /// [C1, C2, C3, C4] around the edge of `h` (both ends of degree 3).
    fn t1_faces(&self, h: HalfEdgeKey) -> [Option<CellKey>; 4] {
        let he = &self.halfedges[h];
        let t = &self.halfedges[he.twin];
        let c3 = self.halfedges[self.halfedges[t.next].twin].cell; // x'->a
        let c4 = self.halfedges[self.halfedges[he.next].twin].cell; // y->b
        [he.cell, t.cell, c3, c4]
    }

    /// Apply the transition `classify_edge` allows on the edge of `h`: a T1 (new edge of
    /// length `new_length`), a rupture or a merge.
    pub fn transition(
        &mut self,
        h: HalfEdgeKey,
        new_length: f64,
        held: &dyn Fn(VertexKey) -> bool,
    ) -> Result<Transition> {
        if !self.halfedges.contains_key(h) {
            return Err(CoreError::Topology("no such edge".into()));
        }
        let kind = self.classify_edge(h, held).map_err(|r| {
            CoreError::Topology(format!("no transition possible on this edge: {r}"))
        })?;
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        let (ra, rb) = (self.vertices[a].pos, self.vertices[b].pos);
        let periodic = self.periodic_box;
        // The old edge's vector, midpoint (a's frame) and length.
        let (d, position) = match periodic {
            None => (rb - ra, 0.5 * (ra + rb)),
            Some(_) => {
                let d = self.edge_vector(h);
                (d, ra + 0.5 * d)
            }
        };
        let length = d.norm();
        let cells = if kind == TransitionKind::Merge {
            [self.halfedges[h].cell, self.halfedges[t].cell, None, None]
        } else {
            self.t1_faces(h)
        };
        match kind {
            TransitionKind::Merge => self.merge_corner(h),
            _ => {
                // Direction of the old edge; for a collapsed edge, that of its neighbours in C1.
                let u = if length > 1e-12 {
                    d / length
                } else {
                    let (p1, n1) = (self.halfedges[h].prev, self.halfedges[h].next);
                    let xy = match periodic {
                        None => {
                            let x = self.vertices[self.halfedges[p1].origin].pos;
                            let y = self.vertices[self.dest(n1)].pos;
                            y - x
                        }
                        Some(_) => self.edge_vector(p1) + d + self.edge_vector(n1),
                    };
                    xy.try_normalize(0.0).unwrap_or_else(|| Vec2::new(1.0, 0.0))
                };
                self.t1_surgery(h);
                let (pa, pb) = (
                    position + 0.5 * new_length * perp(u),
                    position - 0.5 * new_length * perp(u),
                );
                self.vertices[a].pos = pa;
                // b back in its own frame: S(a->b) is unchanged by the surgery.
                self.vertices[b].pos = match periodic {
                    None => pb,
                    Some(l) => pb - shift_offset(self.halfedges[h].shift, l),
                };
                if kind == TransitionKind::Rupture {
                    self.remove_bridge(h);
                }
            }
        }
        self.topology_changed();
        // Report the midpoint inside the box on a periodic tissue.
        let position = match periodic {
            None => position,
            Some(l) => Vec2::new(position.x.rem_euclid(l.x), position.y.rem_euclid(l.y)),
        };
        Ok(Transition {
            kind,
            halfedge: h,
            vertices: [a, b],
            cells,
            position,
            length,
        })
    }

    /// [`Tissue::transition`] for one T1 made by hand, outside a scene, with the two rules a
    /// scene's relaxation otherwise keeps: `new_length` finite and at least [`MIN_NEW_LENGTH`],
    /// and a new edge too long for its cells (it inverts or overlaps them) refused, the tissue
    /// given back as it was. The fold check applies only to a tissue planar before, so that one
    /// the user deformed can still be transformed.
    pub fn transition_checked(
        &mut self,
        h: HalfEdgeKey,
        new_length: f64,
        held: &dyn Fn(VertexKey) -> bool,
    ) -> Result<Transition> {
        if !(new_length.is_finite() && new_length >= MIN_NEW_LENGTH) {
            return Err(CoreError::InvalidParameter(format!(
                "new_length must be finite and >= {MIN_NEW_LENGTH:e} (shorter, the new \
                 edge's ends coincide), got {new_length}"
            )));
        }
        let before = self.check_planar().is_ok().then(|| self.clone());
        let tr = self.transition(h, new_length, held)?;
        if let Some(before) = before {
            if let Err(e) = self.check_planar() {
                *self = before;
                let edge = self.dense_edge(h);
                return Err(CoreError::Topology(format!(
                    "a transition of edge {edge} with new_length {new_length} would leave \
                     the tissue folded ({e}); the tissue is unchanged (use a shorter \
                     new_length)"
                )));
            }
        }
        Ok(tr)
    }

    /// The dense index of the edge of `h` in the current mesh (a linear search: for messages).
    fn dense_edge(&self, h: HalfEdgeKey) -> usize {
        let t = self.halfedges[h].twin;
        let edges = &self.mesh().edge_halfedges;
        edges
            .iter()
            .position(|&k| k == h || k == t)
            .unwrap_or(edges.len())
    }

    /// The transition of an edge whose two ends both slide on one grip line (the caller, which
    /// knows the grips, says so), or why none is possible: `GripMerge` if an end has degree 2,
    /// `GripT1` for a boundary edge between two degree-3 vertices (module docs). Any other edge
    /// between gripped vertices (one crossing the tissue, or a one-cell-wide neck at the grip)
    /// is refused as constrained.
    pub fn classify_grip_edge(
        &self,
        h: HalfEdgeKey,
    ) -> std::result::Result<TransitionKind, Refusal> {
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        let (da, db) = (self.degree(a), self.degree(b));
        // C1 and C2 (or, for a merge, the end cell and the boundary loop) each lose a side.
        for k in [h, t] {
            if self.loop_len(k) <= 3 {
                return Err(Refusal::Triangle(self.halfedges[k].cell));
            }
        }
        if da == 2 || db == 2 {
            return Ok(TransitionKind::GripMerge);
        }
        for (v, d) in [(a, da), (b, db)] {
            if d != 3 {
                return Err(Refusal::Degree(v, d));
            }
        }
        match self.t1_faces(h) {
            [Some(_), None, Some(c3), Some(c4)] | [None, Some(_), Some(c3), Some(c4)]
                if c3 != c4 =>
            {
                Ok(TransitionKind::GripT1)
            }
            [_, _, Some(c3), Some(c4)] if c3 == c4 => Err(Refusal::SameCell),
            _ => Err(Refusal::Constrained(a)),
        }
    }

    /// Apply the transition [`Tissue::classify_grip_edge`] allows on the edge of `h`, whose two
    /// ends slide on the line where coordinate `axis` (0: x, 1: y) is held. Returns the
    /// transition and the vertex that leaves the grip: the one removed by a merge, or the
    /// inner end of the new edge of a grip T1 (placed `new_length` inside the tissue along
    /// `axis`). The vertex that stays has the old edge's midpoint as its held coordinate.
    pub fn grip_transition(
        &mut self,
        h: HalfEdgeKey,
        axis: usize,
        new_length: f64,
    ) -> Result<(Transition, VertexKey)> {
        if !self.halfedges.contains_key(h) {
            return Err(CoreError::Topology("no such edge".into()));
        }
        if axis > 1 || self.periodic_box.is_some() {
            return Err(CoreError::Topology(format!(
                "a grip transition needs a free boundary and a held axis 0 or 1 (axis {axis}, \
                 periodic: {})",
                self.periodic_box.is_some()
            )));
        }
        let kind = self.classify_grip_edge(h).map_err(|r| {
            CoreError::Topology(format!("no grip transition possible on this edge: {r}"))
        })?;
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        let (ra, rb) = (self.vertices[a].pos, self.vertices[b].pos);
        let position = 0.5 * (ra + rb);
        let length = (rb - ra).norm();
        if kind == TransitionKind::GripMerge {
            let cells = [self.halfedges[h].cell, self.halfedges[t].cell, None, None];
            self.merge_corner(h); // the kept vertex goes to the midpoint, on the grip line
            self.topology_changed();
            let gone = if self.vertices.contains_key(a) { b } else { a };
            let tr = Transition {
                kind,
                halfedge: h,
                vertices: [a, b],
                cells,
                position,
                length,
            };
            return Ok((tr, gone));
        }
        // The plain boundary-edge T1, then the new edge turned onto the grip's axis: a stays
        // in C1 and b in C2 (module docs), so the end whose face is the outside is the outer one.
        let outside_is_c2 = self.halfedges[t].cell.is_none();
        let mut tr = self.transition(h, new_length, &|_| false)?;
        let (outer, inner) = if outside_is_c2 { (b, a) } else { (a, b) };
        let inward = self.vertices[inner].pos[axis] - self.vertices[outer].pos[axis];
        let mut p_inner = position;
        p_inner[axis] += new_length.copysign(inward);
        self.vertices[outer].pos = position;
        self.vertices[inner].pos = p_inner;
        tr.kind = kind;
        Ok((tr, inner))
    }

    /// Whether the edge of `h`, whose end `gripped` slides on a grip line and whose other end
    /// is free, can join the grip face ([`TransitionKind::GripJoin`]): both ends of degree 3,
    /// the outside the third face at the gripped end, three distinct cells around the edge,
    /// and neither cell of the edge left with fewer than 3 sides.
    pub fn classify_grip_join(
        &self,
        h: HalfEdgeKey,
        gripped: VertexKey,
    ) -> std::result::Result<TransitionKind, Refusal> {
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        for v in [a, b] {
            let d = self.degree(v);
            if d != 3 {
                return Err(Refusal::Degree(v, d));
            }
        }
        for k in [h, t] {
            if self.loop_len(k) <= 3 {
                return Err(Refusal::Triangle(self.halfedges[k].cell));
            }
        }
        let free = if gripped == a { b } else { a };
        let [c1, c2, c3, c4] = self.t1_faces(h);
        // C3 is the third face at a, C4 at b: the outside must be at the gripped end only.
        let (at_gripped, at_free) = if gripped == a { (c3, c4) } else { (c4, c3) };
        match (c1, c2, at_gripped, at_free) {
            (Some(x), Some(y), None, Some(z)) if x != y && y != z && x != z => {
                Ok(TransitionKind::GripJoin)
            }
            _ => Err(Refusal::Constrained(free)),
        }
    }

    /// Apply [`Tissue::classify_grip_join`] to the edge of `h`: the T1 of a boundary end, then
    /// both ends of the new edge put on the grip line (coordinate `axis` equal to the gripped
    /// end's), `new_length` apart along it about the old edge's midpoint, in the order the T1
    /// gave them. Returns the transition and the vertex that joins the grip (the free end).
    pub fn grip_join(
        &mut self,
        h: HalfEdgeKey,
        gripped: VertexKey,
        axis: usize,
        new_length: f64,
    ) -> Result<(Transition, VertexKey)> {
        if !self.halfedges.contains_key(h) || axis > 1 || self.periodic_box.is_some() {
            return Err(CoreError::Topology(
                "a grip join needs an edge of a tissue with a free boundary and a held axis 0 or 1"
                    .into(),
            ));
        }
        let kind = self
            .classify_grip_join(h, gripped)
            .map_err(|r| CoreError::Topology(format!("no grip join possible on this edge: {r}")))?;
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        let joining = if gripped == a { b } else { a };
        let line = self.vertices[gripped].pos[axis];
        let mut tr = self.transition(h, new_length, &|_| false)?;
        let along = 1 - axis;
        let sign = (self.vertices[a].pos[along] - self.vertices[b].pos[along]).signum();
        let sign = if sign == 0.0 { 1.0 } else { sign };
        let mut pa = tr.position;
        pa[axis] = line;
        let mut pb = pa;
        pa[along] += 0.5 * new_length * sign;
        pb[along] -= 0.5 * new_length * sign;
        self.vertices[a].pos = pa;
        self.vertices[b].pos = pb;
        tr.kind = kind;
        Ok((tr, joining))
    }

    /// Shrink the edge of `h` (both ends of degree 3, a free boundary) to one vertex of
    /// degree 4 at its midpoint: its origin is kept, its other end removed. Both faces of the
    /// edge lose a side (each must keep at least 3). Returns the transition, with [C1, C2] the
    /// edge's faces (they lose contact) and [C3, C4] the third faces at its ends (they now
    /// meet at the vertex).
    pub fn collapse_edge(&mut self, h: HalfEdgeKey) -> Result<Transition> {
        if !self.halfedges.contains_key(h) || self.periodic_box.is_some() {
            return Err(CoreError::Topology(
                "a four-fold vertex needs an edge of a tissue with a free boundary".into(),
            ));
        }
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        if self.degree(a) != 3
            || self.degree(b) != 3
            || self.loop_len(h) <= 3
            || self.loop_len(t) <= 3
        {
            return Err(CoreError::Topology(
                "an edge shrinks to a four-fold vertex only between two three-fold vertices, \
                 with faces of more than 3 sides"
                    .into(),
            ));
        }
        let cells = self.t1_faces(h);
        let (ra, rb) = (self.vertices[a].pos, self.vertices[b].pos);
        let (position, length) = (0.5 * (ra + rb), (rb - ra).norm());
        let (hp, hn) = (self.halfedges[h].prev, self.halfedges[h].next); // x->a, b->y
        let (tp, tn) = (self.halfedges[t].prev, self.halfedges[t].next); // y'->b, a->x'
        let leaving: Vec<HalfEdgeKey> = self.outgoing(b).filter(|&k| k != t).collect();
        for k in leaving {
            self.halfedges[k].origin = a;
        }
        self.link(hp, hn);
        self.link(tp, tn);
        for (face, keep) in [(self.halfedges[h].cell, hn), (self.halfedges[t].cell, tn)] {
            if let Some(c) = face {
                self.cells[c].halfedge = keep;
            }
        }
        self.vertices[a].halfedge = hn;
        self.vertices[a].pos = position;
        self.remove_halfedge(h);
        self.remove_halfedge(t);
        self.remove_vertex(b);
        self.topology_changed();
        Ok(Transition {
            kind: TransitionKind::FourFold,
            halfedge: hn,
            vertices: [a, b],
            cells,
            position,
            length,
        })
    }

    /// The half-edges leaving the four-fold vertex `v` in the order of [`Tissue::outgoing`]
    /// (None unless `v` has degree 4).
    pub fn fourfold_fan(&self, v: VertexKey) -> Option<[HalfEdgeKey; 4]> {
        let out: Vec<HalfEdgeKey> = self.outgoing(v).collect();
        <[HalfEdgeKey; 4]>::try_from(out).ok()
    }

    /// Split the four-fold vertex `v` into itself, at `pa`, keeping its edges `fan[i + 2]` and
    /// `fan[i + 3]`, and a new vertex at `pb` taking `fan[i]` and `fan[i + 1]` (`fan` from
    /// [`Tissue::fourfold_fan`], indices mod 4), joined by a new edge. Returns the transition
    /// (C1, C2: the faces that touched only one side of the split; C3, C4: the faces the new
    /// edge lies between) and the new vertex.
    pub fn split_fourfold(
        &mut self,
        v: VertexKey,
        i: usize,
        pa: Vec2,
        pb: Vec2,
    ) -> Result<(Transition, VertexKey)> {
        let Some(fan) = self.fourfold_fan(v).filter(|_| self.periodic_box.is_none()) else {
            return Err(CoreError::Topology(
                "only a four-fold vertex of a tissue with a free boundary can be split".into(),
            ));
        };
        let o = |k: usize| fan[(i + k) % 4];
        // face[k] lies between o(k) and o(k + 1).
        let face: [Option<CellKey>; 4] =
            std::array::from_fn(|k| self.halfedges[self.halfedges[o(k)].twin].cell);
        let cells = [face[0], face[2], face[1], face[3]];
        let position = self.vertices[v].pos;
        let b = self.insert_vertex(crate::graph::Vertex {
            pos: pb,
            halfedge: o(0),
        });
        let hab = self.insert_halfedge(crate::graph::HalfEdge {
            origin: v,
            twin: HalfEdgeKey::default(),
            next: o(0),
            prev: o(0),
            cell: face[3],
            shift: Default::default(),
        });
        let hba = self.insert_halfedge(crate::graph::HalfEdge {
            origin: b,
            twin: hab,
            next: o(2),
            prev: o(2),
            cell: face[1],
            shift: Default::default(),
        });
        self.halfedges[hab].twin = hba;
        let (in1, in3) = (self.halfedges[o(1)].twin, self.halfedges[o(3)].twin);
        self.halfedges[o(0)].origin = b;
        self.halfedges[o(1)].origin = b;
        // Face between o(1) and o(2): ... -> b, b -> v, then o(2). Between o(3) and o(0): ... -> v, v -> b, o(0).
        self.link(in1, hba);
        self.link(hba, o(2));
        self.link(in3, hab);
        self.link(hab, o(0));
        self.vertices[v].halfedge = o(2);
        self.vertices[v].pos = pa;
        self.topology_changed();
        let tr = Transition {
            kind: TransitionKind::Resolve,
            halfedge: hab,
            vertices: [v, b],
            cells,
            position,
            length: 0.0,
        };
        Ok((tr, b))
    }

    /// The T1 rewiring (see the module docs for the labels).
    fn t1_surgery(&mut self, h: HalfEdgeKey) {
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        let (p1, n1) = (self.halfedges[h].prev, self.halfedges[h].next); // x->a, b->y
        let (p2, n2) = (self.halfedges[t].prev, self.halfedges[t].next); // y'->b, a->x'
        let (tn1, tp1) = (self.halfedges[n1].twin, self.halfedges[p1].twin); // y->b, a->x
        let (tn2, tp2) = (self.halfedges[n2].twin, self.halfedges[p2].twin); // x'->a, b->y'
        let [c1, c2, c3, c4] = self.t1_faces(h);
        // a takes y, b takes x'.
        self.halfedges[n1].origin = a;
        self.halfedges[n2].origin = b;
        if self.periodic_box.is_some() {
            let s_ab = self.halfedges[h].shift;
            let s_ay = shift_add(s_ab, self.halfedges[n1].shift); // a->b->y
            let s_bx = shift_add(shift_neg(s_ab), self.halfedges[n2].shift); // b->a->x'
            self.halfedges[n1].shift = s_ay;
            self.halfedges[tn1].shift = shift_neg(s_ay);
            self.halfedges[n2].shift = s_bx;
            self.halfedges[tn2].shift = shift_neg(s_bx);
        }
        // C1: x->a->y.   C2: y'->b->x'.
        self.link(p1, n1);
        self.link(p2, n2);
        // C4: y->a->b->y'.   C3: x'->b->a->x.
        self.link(tn1, h);
        self.link(h, tp2);
        self.link(tn2, t);
        self.link(t, tp1);
        self.halfedges[h].cell = c4;
        self.halfedges[t].cell = c3;
        if let Some(c) = c1 {
            self.cells[c].halfedge = p1;
        }
        if let Some(c) = c2 {
            self.cells[c].halfedge = p2;
        }
        self.vertices[a].halfedge = h;
        self.vertices[b].halfedge = t;
    }

    /// After the surgery of a rupture, the edge a-b has the outside on both sides: drop it.
    fn remove_bridge(&mut self, h: HalfEdgeKey) {
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        let (hp, hn) = (self.halfedges[h].prev, self.halfedges[h].next);
        let (tp, tn) = (self.halfedges[t].prev, self.halfedges[t].next);
        // Outside loops y->a->x and x'->b->y' (a kept C1's side, b C2's).
        self.link(hp, tn);
        self.link(tp, hn);
        self.vertices[a].halfedge = tn;
        self.vertices[b].halfedge = hn;
        self.remove_halfedge(h);
        self.remove_halfedge(t);
    }

    /// Remove the degree-2 end of the edge of `h` (a boundary corner of a single cell), joining
    /// its other edge to the surviving vertex, which moves to the midpoint.
    fn merge_corner(&mut self, h: HalfEdgeKey) {
        // Orient so that `h` runs inside the cell and `t` along the outside.
        let h = if self.halfedges[h].cell.is_some() {
            h
        } else {
            self.halfedges[h].twin
        };
        let t = self.halfedges[h].twin;
        let (a, b) = (self.halfedges[h].origin, self.halfedges[t].origin);
        let cell = self.halfedges[h].cell.expect("oriented inside");
        let (hp, hn) = (self.halfedges[h].prev, self.halfedges[h].next);
        let (tp, tn) = (self.halfedges[t].prev, self.halfedges[t].next);
        let (keep, gone) = if self.degree(a) == 2 { (b, a) } else { (a, b) };
        // keep -> gone, to re-origin gone's edges and to take the midpoint in keep's frame.
        let to_gone = if keep == a { h } else { t };
        let mid = match self.periodic_box {
            None => 0.5 * (self.vertices[a].pos + self.vertices[b].pos),
            Some(_) => self.vertices[keep].pos + 0.5 * self.edge_vector(to_gone),
        };
        let s_kg = self.halfedges[to_gone].shift;
        // Every half-edge leaving `gone` (other than h/t) now leaves `keep`.
        let leaving: Vec<HalfEdgeKey> = self.outgoing(gone).filter(|&k| k != h && k != t).collect();
        for k in leaving {
            self.halfedges[k].origin = keep;
            if self.periodic_box.is_some() {
                let s = shift_add(s_kg, self.halfedges[k].shift);
                let tw = self.halfedges[k].twin;
                self.halfedges[k].shift = s;
                self.halfedges[tw].shift = shift_neg(s);
            }
        }
        self.link(hp, hn);
        self.link(tp, tn);
        self.cells[cell].halfedge = hn;
        self.vertices[keep].halfedge = if self.halfedges[hn].origin == keep {
            hn
        } else {
            tn
        };
        self.vertices[keep].pos = mid;
        self.remove_halfedge(h);
        self.remove_halfedge(t);
        self.remove_vertex(gone);
    }

    #[inline]
    fn link(&mut self, from: HalfEdgeKey, to: HalfEdgeKey) {
        self.halfedges[from].next = to;
        self.halfedges[to].prev = from;
    }

    /// Half-edge of the dense edge `e` of the current mesh.
    pub fn edge_halfedge(&self, e: usize) -> Option<HalfEdgeKey> {
        self.mesh().edge_halfedges.get(e).copied()
    }
}
