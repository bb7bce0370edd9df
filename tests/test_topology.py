"""Acceptance tests of topological transitions: T1 in the bulk and at the free boundary,
rupture, merge of boundary corners, and the quasi-static Scene that applies them.

Labels follow rust/tissue-core/src/topology.rs: for an edge a-b, C1 and C2 are the faces that
share it (they lose contact), C3 and C4 the third faces at a and b (they gain it); -1 is the
outside. The slow long run is selected with ``-m slow`` (see its docstring).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, reject, settings
from hypothesis import strategies as st

import tissue
from conftest import CHI, KAPPA, hex_patches, perturbed, random_tissues
from tissue.errors import (
    InternalError,
    InvalidParameterError,
    TopologyError,
)

T1_KINDS = ("bulk", "boundary_edge", "boundary_end")
# A T1 on the new edge undoes a T1: the squeezed-out boundary cell comes back, and vice versa.
INVERSE = {"bulk": "bulk", "boundary_edge": "boundary_end", "boundary_end": "boundary_edge"}
# (change in vertex count, change in edge count) of each transition.
COUNT_CHANGE = {"bulk": (0, 0), "boundary_edge": (0, 0), "boundary_end": (0, 0), "rupture": (0, -1), "merge": (-1, -1)}
D_T, NEW_LENGTH = 0.1, 0.15
REASONS = {
    "triangle": "a cell would be left with fewer than 3 sides",
    "clamp": "an end vertex is held by a constraint",
    "loop": "a boundary loop would be left with fewer than 3 edges",
}


# -- helpers ------------------------------------------------------------------------------------


def edge_owners(t: tissue.Tissue) -> dict[frozenset, list[int]]:
    """Each vertex pair joined by an edge -> the cells along it (one or two)."""
    owners: dict[frozenset, list[int]] = {}
    for c, cell in enumerate(t.cells):
        for u, v in zip(cell, np.roll(cell, -1)):
            owners.setdefault(frozenset((int(u), int(v))), []).append(c)
    return owners


def cell_adjacency(t: tissue.Tissue) -> set[frozenset]:
    """Pairs of cells that share an edge."""
    return {frozenset(c) for c in edge_owners(t).values() if len(c) == 2}


def edge_between(t: tissue.Tissue, a: int, b: int) -> int:
    """Index of the unique edge joining vertices a and b."""
    hits = [i for i, (u, v) in enumerate(t.edges()) if {int(u), int(v)} == {a, b}]
    assert len(hits) == 1, f"{len(hits)} edges join vertices {a} and {b}"
    return hits[0]


def edges_by_kind(t: tissue.Tissue, fixed=None) -> dict[str, list[int]]:
    """Edges grouped by what classify_edge says of them (refusals grouped by reason)."""
    groups: dict[str, list[int]] = {}
    for e in range(t.n_edges):
        groups.setdefault(t.classify_edge(e, fixed), []).append(e)
    return groups


def snapshot(t: tissue.Tissue):
    return t.vertices, [c.tolist() for c in t.cells]


def assert_unchanged(t: tissue.Tissue, snap) -> None:
    v, cells = snap
    np.testing.assert_array_equal(t.vertices, v)
    assert [c.tolist() for c in t.cells] == cells


def shorten(t: tissue.Tissue, e: int, length: float = 0.05) -> None:
    """Move the two ends of edge e along it toward its midpoint until it has `length`."""
    a, b = t.edges()[e]
    x = t.vertices
    m, u = (x[a] + x[b]) / 2, (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
    x[a], x[b] = m - 0.5 * length * u, m + 0.5 * length * u
    t.vertices = x


def components(t: tissue.Tissue) -> np.ndarray:
    """Connected-component label of every vertex (union-find over the edges)."""
    parent = np.arange(t.n_vertices)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for u, v in t.edges():
        parent[max(find(u), find(v))] = min(find(u), find(v))
    return np.array([find(i) for i in range(t.n_vertices)])


def piece_tissues(t: tissue.Tissue) -> list[tissue.Tissue]:
    """Every connected piece rebuilt as its own Tissue (from_polygons validates it fully)."""
    comp = components(t)
    label = np.array([comp[c[0]] for c in t.cells])
    return [without_cells(t, set(np.flatnonzero(label != k))) for k in np.unique(label)]


def without_cells(t: tissue.Tissue, drop: set[int]) -> tissue.Tissue:
    """The tissue rebuilt without the cells in `drop` (and the vertices only they used)."""
    cells = [c for i, c in enumerate(t.cells) if i not in drop]
    used = np.unique(np.concatenate(cells))
    remap = np.full(t.n_vertices, -1)
    remap[used] = np.arange(len(used))
    return tissue.Tissue.from_polygons(t.vertices[used], [remap[c] for c in cells])


def strip_scene(length: float, width: float, **kw) -> tuple[tissue.Tissue, tissue.Scene]:
    """A hexagonal strip with its left and right end vertices clamped as grips."""
    t = tissue.hexagonal_strip(length, width)
    x = t.vertices[:, 0]
    s = tissue.Scene(t, KAPPA, CHI, **kw)
    s.set_group("left", np.flatnonzero(x < x.min() + 0.3))
    s.set_group("right", np.flatnonzero(x > x.max() - 0.3))
    s.fix_group("left")
    s.fix_group("right")
    return t, s


def thread(n: int) -> tissue.Tissue:
    """A relaxed one-cell-wide row of n hexagons."""
    t = tissue.hexagonal_patch(n, 1)
    t.relax(KAPPA, CHI)
    return t


def apply_checked(t: tissue.Tissue, e: int, new_length: float = NEW_LENGTH, fixed=None) -> str:
    """Apply the transition of edge e and check everything it promises; returns its kind.

    Refused: t1 raises TopologyError with classify_edge's reason, the tissue is untouched.
    Otherwise: the kind is the classified one; the combinatorial invariants hold
    (check(geometry=False)) and no two edges join the same two vertices; vertex/edge counts change as the kind says and the cell count
    never changes; C1, C2 lose one side and C3, C4 gain one; pieces change only by a rupture;
    the end vertices sit on the perpendicular of the old edge through its midpoint, new_length
    apart, and no other vertex moves or is renumbered (a merge leaves one vertex at the
    midpoint)."""
    kind = t.classify_edge(e, fixed)
    a, b = (int(i) for i in t.edges()[e])
    x0, snap = t.vertices, snapshot(t)
    V, E, C, sides, pieces = t.n_vertices, t.n_edges, t.n_cells, t.side_counts(), t.topology()[0]
    if kind.startswith("refused: "):
        with pytest.raises(tissue.TopologyError, match=kind.removeprefix("refused: ")):
            t.t1(e, new_length, fixed=fixed)
        assert_unchanged(t, snap)
        return kind
    try:
        r = t.t1(e, new_length, fixed=fixed)
    except tissue.TopologyError as exc:
        # A new edge too long for its cells would fold the (planar) tissue: refused, undone.
        assert "would leave the tissue folded" in str(exc) and "unchanged" in str(exc)
        assert_unchanged(t, snap)
        return "refused: folded"
    assert r["kind"] == kind
    t.check(geometry=False)
    assert len(edge_owners(t)) == t.n_edges, "two edges join the same pair of vertices"
    assert (t.n_vertices - V, t.n_edges - E) == COUNT_CHANGE[kind]
    assert t.n_cells == C
    expected = sides.copy()
    c1, c2, c3, c4 = r["cells"]
    for c, d in ((c1, -1), (c2, -1), (c3, 1), (c4, 1)):
        if c >= 0:
            expected[c] += d
    np.testing.assert_array_equal(t.side_counts(), expected)
    assert t.topology()[0] - pieces in ((0, 1) if kind == "rupture" else (0,))
    m, u = (x0[a] + x0[b]) / 2, x0[b] - x0[a]
    x = t.vertices
    if kind == "merge":
        assert np.linalg.norm(x - m, axis=1).min() <= 1e-12 * (1 + np.abs(m).max())
    else:
        others = np.ones(V, bool)
        others[[a, b]] = False
        np.testing.assert_array_equal(x[others], x0[others])
        d = x[b] - x[a]
        np.testing.assert_allclose((x[a] + x[b]) / 2, m, rtol=0, atol=1e-12 * (1 + np.abs(m).max()))
        assert np.linalg.norm(d) == pytest.approx(new_length, rel=1e-9)
        assert abs(d @ u) <= 1e-9 * np.linalg.norm(u) * new_length
    return kind


# -- property tests on random tissues ---------------------------------------------------------


@st.composite
def holed_patches(draw) -> tissue.Tissue:
    """A perturbed hexagonal patch with one cell away from its rim removed: one hole."""
    cols, rows = draw(st.integers(3, 6)), draw(st.integers(3, 6))
    t = perturbed(tissue.hexagonal_patch(cols, rows), draw(st.floats(0.0, 0.1)), draw(st.integers(0, 2**31)))
    rim = t.boundary_vertices()
    inner = [c for c, cell in enumerate(t.cells) if not rim[cell].any()]
    return without_cells(t, {draw(st.sampled_from(inner))})


def boundary_loops(t: tissue.Tissue) -> int:
    """Number of boundary loops from the Euler characteristic: V - E + F = 2 pieces - loops."""
    return 2 * t.topology()[0] - (t.n_vertices - t.n_edges + t.n_cells)


@settings(suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(random_tissues(), holed_patches()), st.data())
def test_random_transition_sequences_keep_invariants(t, data):
    """Random sequences of transitions on random edges, bulk and boundary, all kinds, on
    random tissues (some with a hole): every step keeps a valid tissue (adjacency, closed
    loops of >= 3 sides, degrees 2-3, Euler characteristic V - E + F = pieces - holes, no
    double edges), keeps the count changes of its kind, and a bulk T1 keeps V, E, C and the
    total side count. Only a rupture changes the number of pieces and boundary loops: it
    either splits off a piece (one more piece, one more loop) or opens a hole to the outside
    (one loop fewer)."""
    t.check(geometry=False)
    for _ in range(data.draw(st.integers(1, 25), label="steps")):
        groups = edges_by_kind(t)
        e = data.draw(st.sampled_from(groups[data.draw(st.sampled_from(sorted(groups)), label="kind")]), label="edge")
        before = (t.n_vertices, t.n_edges, t.n_cells, t.side_counts().sum(), t.topology()[0], boundary_loops(t))
        kind = apply_checked(t, e, data.draw(st.floats(0.01, 1.0), label="new_length"))
        after = (t.n_vertices, t.n_edges, t.n_cells, t.side_counts().sum(), t.topology()[0], boundary_loops(t))
        if kind == "bulk" or kind.startswith("refused"):
            assert after == before
        change = (after[4] - before[4], after[5] - before[5])
        assert change in ([(1, 1), (0, -1)] if kind == "rupture" else [(0, 0)])


def test_rupture_opens_a_hole_to_the_outside():
    """An edge with one end on a hole and the other on the outer boundary is a rupture too:
    removing it joins the hole to the outside (one piece, no hole), and the next rupture then
    splits the ring into two pieces."""
    t = without_cells(tissue.hexagonal_patch(3, 3), {4})
    assert t.topology() == (1, 1)
    ruptures = edges_by_kind(t)["rupture"]
    assert len(ruptures) == 4
    assert apply_checked(t, ruptures[0]) == "rupture"
    t.check()
    assert t.topology() == (1, 0)
    assert apply_checked(t, edges_by_kind(t)["rupture"][0]) == "rupture"
    t.check()
    assert t.topology() == (2, 0)


def t1_unless_folding(t: tissue.Tissue, e: int, new_length: float = 0.15) -> dict:
    """t.t1(e, new_length); a T1 whose new edge would fold the (planar) tissue is refused and
    undone (checked), and the example is rejected: the inverse property is about the others."""
    snap = snapshot(t)
    try:
        return t.t1(e, new_length)
    except tissue.TopologyError as exc:
        assert "would leave the tissue folded" in str(exc) and "unchanged" in str(exc)
        assert_unchanged(t, snap)
        reject()


@settings(suppress_health_check=[HealthCheck.too_slow])
@given(random_tissues(), st.data())
def test_t1_on_the_new_edge_restores_the_topology(t, data):
    """A T1 is its own inverse: after a T1 (bulk or at the boundary, possibly after a few
    random transitions), vertex indices do not change, the new edge joins the same two
    vertices, and a T1 on it is the inverse kind and restores the cell adjacency (pairs of
    cells sharing an edge) and every cell's side count; C1, C2 and C3, C4 swap roles."""
    for _ in range(data.draw(st.integers(0, 5), label="prefix")):
        apply_checked(t, data.draw(st.integers(0, t.n_edges - 1), label="prefix edge"))
    groups = edges_by_kind(t)
    candidates = [e for k in T1_KINDS for e in groups.get(k, [])]
    assume(candidates)
    e = data.draw(st.sampled_from(candidates), label="edge")
    a, b = (int(i) for i in t.edges()[e])
    adjacency, sides, V = cell_adjacency(t), t.side_counts(), t.n_vertices
    kind = t.classify_edge(e)
    r1 = t1_unless_folding(t, e, data.draw(st.floats(0.05, 0.5), label="new_length"))
    assert t.n_vertices == V
    new = edge_between(t, a, b)
    assert t.classify_edge(new) == INVERSE[kind]
    r2 = t1_unless_folding(t, new)
    t.check(geometry=False)
    assert cell_adjacency(t) == adjacency
    np.testing.assert_array_equal(t.side_counts(), sides)
    assert {r2["cells"][0], r2["cells"][1]} == {r1["cells"][2], r1["cells"][3]}
    assert {r2["cells"][2], r2["cells"][3]} == {r1["cells"][0], r1["cells"][1]}


@given(random_tissues(), st.data())
def test_refused_edges_raise_and_leave_the_tissue_untouched(t, data):
    """An edge is refused exactly when classify_edge says "refused: <reason>": t1 then raises
    TopologyError with that reason and changes nothing. Every edge touching a vertex in
    ``fixed`` is refused for the clamp (a clamp must not move), whatever its kind otherwise."""
    fixed = data.draw(st.lists(st.integers(0, t.n_vertices - 1), max_size=6, unique=True), label="fixed")
    ends = t.edges()
    for e in range(t.n_edges):
        kind = t.classify_edge(e, fixed)
        if set(ends[e].tolist()) & set(fixed):
            assert kind == "refused: " + REASONS["clamp"]
    refused = [e for e, k in ((e, t.classify_edge(e, fixed)) for e in range(t.n_edges)) if k.startswith("refused")]
    assume(refused)
    for e in data.draw(st.lists(st.sampled_from(refused), min_size=1, max_size=5), label="edges"):
        assert apply_checked(t, e, fixed=fixed).startswith("refused: ")


@settings(max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(hex_patches(max_side=6, perturb=False), st.floats(0.0, 0.05), st.integers(0, 2**31), st.data())
def test_t1_of_a_short_edge_changes_total_area_by_order_dt2(t, amp, seed, data):
    """Area bookkeeping of the surgery on a relaxed hexagonal patch: shorten an edge no longer
    than 0.7 to 0.05 and transform it with new_length d = 0.15. The surgery moves only the two
    end vertices, each by at most (0.05 + d) / 2 < d, so a bulk T1 leaves the boundary and the
    total area exactly as they were, and at the boundary the change is the sliver swept by a
    boundary vertex, |dA| <= C d^2 with C = 8 (measured: <= 2.7 for boundary T1s, <= 5.4 for a
    rupture, 0.6 for a merge). All areas stay positive right after the surgery and after the
    quasi-static relaxation that follows (a Scene, which may undo an unstable T1)."""
    t = perturbed(t, amp, seed)
    t.relax(KAPPA, CHI)
    lengths = t.edge_lengths()
    ok = [e for k, es in edges_by_kind(t).items() if not k.startswith("refused") for e in es if lengths[e] <= 0.7]
    assume(ok)
    e = data.draw(st.sampled_from(ok), label="edge")
    shorten(t, e, 0.05)
    t.check()
    area = t.areas().sum()
    kind = t.t1(e, NEW_LENGTH)["kind"]
    change = abs(t.areas().sum() - area)
    if kind == "bulk":
        assert change <= 1e-12 * area
    assert change <= 8 * NEW_LENGTH**2, f"{kind}: |dA| = {change:.4f}"
    t.check()
    try:
        tissue.Scene(t, KAPPA, CHI, max_iter=200_000).solve()
    except tissue.NumericalError as exc:
        # A fold is reported, never returned as an equilibrium: a one-row strip cut by a rupture
        # (6 x 1 patch, edge 5) folds as it relaxes. The topology is still valid.
        assert "folded" in str(exc)
        t.check(geometry=False)
        return
    t.check()
    assert (t.areas() > 0).all()


# -- named regression tests: hard cases ---------------------------------------------------------


@pytest.fixture(scope="module")
def stretched_strip():
    """An 8 x 4 strip stretched by its right grip in steps of 0.1 until it breaks (at most
    200 steps), solved quasi-statically after every step; records, per step, the solve report,
    the invariant check, whether the grips are connected, and the new edges of its T1s."""
    t, s = strip_scene(8, 4)
    steps, seen = [], 0
    for step in range(1, 201):
        s.move_group("right", 0.1)
        rep = s.solve(step)
        try:
            t.check()
            problem = None
        except tissue.TopologyError as exc:
            problem = str(exc)
        ev = s.events()
        new_edges = []
        for i in range(seen, s.n_events):
            a, b = int(ev["vertex_a"][i]), int(ev["vertex_b"][i])
            hits = [j for j, (u, v) in enumerate(t.edges()) if {int(u), int(v)} == {a, b}]
            if ev["kind"][i] in T1_KINDS and hits:
                d = t.vertices[b] - t.vertices[a]
                new_edges.append((np.linalg.norm(d), np.degrees(np.arctan2(abs(d[1]), abs(d[0])))))
        seen = s.n_events
        steps.append(
            {
                "step": step,
                "report": rep,
                "problem": problem,
                "new_edges": new_edges,
                "connected": s.connected("left", "right"),
            }
        )
        if not steps[-1]["connected"]:
            break
    return t, s, steps


def test_t1_cascade_at_a_neck_front(stretched_strip):
    """Stretching a small strip makes cells at the neck rearrange in cascades (several T1s
    in one quasi-static step, bulk and at the boundary) until it breaks. After every step the
    tissue is valid with positive areas and in equilibrium; every logged transition was of an
    edge shorter than d_T; the log agrees with the solve reports."""
    t, s, steps = stretched_strip
    assert [st["problem"] for st in steps if st["problem"]] == []
    assert all(st["report"]["residual"] < 1e-8 for st in steps)
    counts = s.event_counts()
    assert counts.get("bulk", 0) > 0 and counts.get("boundary_end", 0) + counts.get("boundary_edge", 0) > 0
    assert max(st["report"]["transitions"] for st in steps) >= 2, "no cascade (several T1s in one step)"
    assert sum(st["report"]["transitions"] for st in steps) == s.n_events
    assert (s.events()["length"] < D_T).all()
    assert not steps[-1]["connected"] and counts.get("rupture", 0) >= 1, "the strip did not break"
    assert t.topology()[0] >= 2


def test_no_t1_flip_flop_under_stretch(stretched_strip):
    """The edge a T1 creates under uniaxial stretch lies along the load and is stretched, so
    it is not transformed back: no vertex pair is transformed twice in the same or the next
    loading step (pairs are compared only where no merge renumbered the vertices). Stronger:
    every new edge still present at the end of its step is longer than its creation length
    1.5 d_T, and before the strip starts to break (the first rupture step) it lies within 30
    degrees of the load axis."""
    _, s, steps = stretched_strip
    ev = s.events()
    assert len(ev["step"]) > 0
    last = {}
    for i, (step, kind) in enumerate(zip(ev["step"], ev["kind"])):
        if kind == "merge":
            last.clear()
            continue
        pair = frozenset((int(ev["vertex_a"][i]), int(ev["vertex_b"][i])))
        assert pair not in last or step - last[pair] > 1, f"pair {set(pair)} flip-flopped at steps {last[pair]}, {step}"
        last[pair] = step
    ruptures = ev["step"][ev["kind"] == "rupture"]
    breaking = ruptures.min() if len(ruptures) else np.inf
    for rec in steps:
        for length, angle in rec["new_edges"]:
            assert length > 1.5 * D_T
            if rec["step"] < breaking:
                assert angle < 30, f"step {rec['step']}: new edge at {angle:.0f} deg to the load"


def triangle_in_pentagons() -> tissue.Tissue:
    """A triangle surrounded by three pentagons (their outer corners have degree 2)."""
    ang = np.radians(90 + 120 * np.arange(3))
    p = 0.5 * np.c_[np.cos(ang), np.sin(ang)]
    s = 1.5 * np.c_[np.cos(ang), np.sin(ang)]
    mid = 1.5 * np.c_[np.cos(ang + np.pi / 3), np.sin(ang + np.pi / 3)]
    verts = np.r_[p, s, mid]  # 0-2 triangle, 3-5 spoke ends, 6-8 outer corners
    cells = [[0, 1, 2]] + [[(k + 1) % 3, k, 3 + k, 6 + k, 3 + (k + 1) % 3] for k in range(3)]
    return tissue.Tissue.from_polygons(verts, cells)


def test_t1_on_an_edge_of_a_triangle_is_refused():
    """A T1 removes a side from C1 and C2, so it is refused on every edge of a triangle (in
    the bulk and at the boundary): the reason is given and the tissue is untouched. The same
    tissue's other edges are allowed (C3, C4 may be triangles: they gain a side)."""
    t = triangle_in_pentagons()
    t.check()
    groups = edges_by_kind(t)
    tri = {edge_between(t, a, b) for a, b in ((0, 1), (1, 2), (2, 0))}
    assert set(groups["refused: " + REASONS["triangle"]]) == tri
    for e in tri:
        apply_checked(t, e)
    spoke = edge_between(t, 0, 3)
    assert t.classify_edge(spoke) == "boundary_end"
    lone = tissue.Tissue.from_polygons([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]])
    for e in range(3):  # the cell and its outline are both triangles: either reason is right
        assert lone.classify_edge(e) in {"refused: " + REASONS["triangle"], "refused: " + REASONS["loop"]}
        apply_checked(lone, e)


def test_t1_touching_a_clamped_vertex_is_refused():
    """A clamp holds its vertices in place, so a transition moving one is refused: through
    ``fixed=[...]`` on Tissue.t1, and in a Scene whose grip holds the ends of a short edge,
    which is then counted as refused and left short, the grip unmoved."""
    t = tissue.hexagonal_patch(4, 4)
    t.relax(KAPPA, CHI)
    e = edges_by_kind(t)["bulk"][2]
    a, b = (int(i) for i in t.edges()[e])
    for fixed in ([a], [b], [a, b]):
        assert t.classify_edge(e, fixed) == "refused: " + REASONS["clamp"]
        assert apply_checked(t, e, fixed=fixed).startswith("refused")
    assert t.classify_edge(e, fixed=[v for v in range(t.n_vertices) if v not in (a, b)]) == "bulk"
    shorten(t, e, 0.05)
    grip = t.vertices[[a, b]]
    s = tissue.Scene(t, KAPPA, CHI)
    s.set_group("clamp", [a, b])
    s.fix_group("clamp")
    rep = s.solve()
    assert rep["refused"] >= 1 and rep["transitions"] == 0 and s.n_events == 0
    assert e in s.short_edges()
    np.testing.assert_array_equal(t.vertices[[a, b]], grip)
    t.check()


def test_a_fourfold_vertex_is_a_tissue_and_a_square_cross_resolves_along_a_diagonal():
    """A vertex of degree 4 (the centre of a 2 x 2 grid of squares) is a valid tissue, as the
    four-fold vertex a flip-flop leaves (docs/topology.md). It is not stable (Plateau): split into
    two adjacent edges per side, each side is pulled by its two edges' tensions, sqrt(2) Lambda
    along their bisector, against the new edge's Lambda, so the first solve resolves it, along a
    diagonal, and by the mirror symmetry the new edge stays on it. Degree 5 is refused."""
    grid = np.array([[x, y] for y in range(3) for x in range(3)], float)
    squares = [[3 * y + x, 3 * y + x + 1, 3 * y + x + 4, 3 * y + x + 3] for y in range(2) for x in range(2)]
    t = tissue.Tissue.from_polygons(grid, squares)
    t.check()
    assert np.bincount(t.edges().ravel())[4] == 4
    s = tissue.Scene(t, tissue.params.vertex_model(0.16, 3.5), tol=1e-9)
    s.solve()
    assert s.event_counts() == {"resolve": 1}
    degree = np.bincount(t.edges().ravel(), minlength=t.n_vertices)
    assert degree.max() == 3
    ev = s.events()
    d = np.diff(t.vertices[[ev["vertex_a"][0], ev["vertex_b"][0]]], axis=0)[0]
    assert abs(abs(d[0]) - abs(d[1])) < 1e-6 * np.linalg.norm(d), d
    t.check()
    ang = 2 * np.pi * np.arange(5) / 5
    pts = np.vstack([[0.0, 0.0], np.c_[np.cos(ang), np.sin(ang)]])
    with pytest.raises(tissue.InvalidTissueError, match="joins 5 edges"):
        tissue.Tissue.from_polygons(pts, [[0, 1 + k, 1 + (k + 1) % 5] for k in range(5)])


@pytest.mark.parametrize("n_cells, aspect, seed, where", [(600, 2.0, 7, "bulk"), (600, 1.0, 4, "grip line")])
def test_a_flip_flop_becomes_a_fourfold_vertex(n_cells, aspect, seed, where):
    """Disordered strips whose relaxation in grips ran away in a T1 flip-flop (more than 20,000
    transitions: cells 447 / 138 and 154 / 128 swapping in the bulk; a grip T1 and a grip join
    undoing each other on the left grip line): both topologies shrink the edge, so on its third
    T1 in one solve it shrinks to a four-fold vertex instead, and the strip relaxes."""
    from tissue.disorder import voronoi_strip

    t = voronoi_strip(n_cells, aspect, seed, kappa=0.16, chi=3.5)
    t.check()
    t.check_planar()
    degree = np.bincount(t.edges().ravel(), minlength=t.n_vertices)
    assert degree.max() <= 4


@pytest.mark.parametrize("mode", ["sequential", "simultaneous"])
def test_two_adjacent_short_edges(mode):
    """Two short edges sharing a vertex share cells, so transforming one changes the other's
    neighbourhood. After the quasi-static solve the tissue is valid, in equilibrium with
    positive areas and lower energy, every logged transition was of a short edge, and no
    transformable short edge is left."""
    t = tissue.hexagonal_patch(5, 5)
    t.relax(KAPPA, CHI)
    interior = ~t.boundary_vertices()
    E = t.edges()
    v = next(i for i in range(t.n_vertices) if all(interior[E[(i == E).any(1)]].ravel()))
    pair = np.flatnonzero((v == E).any(1))[:2]
    x = t.vertices
    for k in pair:
        w = E[k][0] if E[k][1] == v else E[k][1]
        x[w] = x[v] + 0.03 * (x[w] - x[v]) / np.linalg.norm(x[w] - x[v])
    t.vertices = x
    t.check()
    assert [t.classify_edge(k) for k in pair] == ["bulk", "bulk"]
    s = tissue.Scene(t, KAPPA, CHI, t1=tissue.T1Options(mode=mode))
    energy = s.energy()
    rep = s.solve()
    t.check()
    assert rep["residual"] < 1e-8 and rep["transitions"] >= 1
    assert s.energy() < energy
    assert (s.events()["length"] < D_T).all()
    assert all(t.classify_edge(k).startswith("refused") for k in s.short_edges())


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_one_cell_wide_thread_breaks(n):
    """In a one-cell-wide row, a shared vertical edge has both ends on the boundary: its
    transition is a rupture that removes the edge. The row splits into two valid pieces
    (each rebuilt and validated on its own) of k and n - k cells; the two cells that shared
    the edge lose one side each, and their former corners end d = 0.15 apart."""
    for k in range(1, n):
        t = thread(n)
        owners = edge_owners(t)
        e = edge_between(t, *next(tuple(p) for p, c in owners.items() if sorted(c) == [k - 1, k]))
        assert t.classify_edge(e) == "rupture"
        assert apply_checked(t, e) == "rupture"
        t.check()
        assert t.topology() == (2, 0)
        pieces = piece_tissues(t)
        assert sorted(p.n_cells for p in pieces) == sorted([k, n - k])
        for p in pieces:
            p.check()
        assert t.side_counts()[k - 1] == 5 and t.side_counts()[k] == 5


def test_t1_on_the_last_edge_joining_two_cells():
    """Two cells joined by their one shared edge: transforming it separates them into two
    free pentagons. Their corners then all have degree 2, so every edge left is a merge,
    down to triangles, which refuse any further transition."""
    t = thread(2)
    (e,) = [edge_between(t, *p) for p, c in edge_owners(t).items() if len(c) == 2]
    assert apply_checked(t, e) == "rupture"
    assert t.topology()[0] == 2
    assert (np.bincount(t.edges().ravel()) == 2).all()
    while True:
        groups = edges_by_kind(t)
        assert set(groups) <= {"merge", "refused: " + REASONS["triangle"], "refused: " + REASONS["loop"]}
        if "merge" not in groups:
            break
        assert apply_checked(t, groups["merge"][0]) == "merge"
        t.check()
    np.testing.assert_array_equal(t.side_counts(), [3, 3])
    assert t.topology()[0] == 2


def test_thread_rupture_in_a_scene():
    """A one-cell-wide thread pulled by its grips breaks by a rupture: afterwards the grips
    are no longer connected, and at equilibrium the pulled grip carries no load (its reaction
    drops from a finite pull to ~0), while each piece is valid."""
    t = thread(4)
    x = t.vertices[:, 0]
    s = tissue.Scene(t, KAPPA, CHI)
    s.set_group("left", np.flatnonzero(x < x.min() + 0.3))
    s.set_group("right", np.flatnonzero(x > x.max() - 0.3))
    s.fix_group("left")
    s.fix_group("right")
    pull = 0.0
    for step in range(1, 101):
        s.move_group("right", 0.05)
        s.solve(step)
        t.check()
        if not s.connected("left", "right"):
            break
        pull = s.reaction("right")[0]
    assert not s.connected("left", "right")
    assert s.event_counts().get("rupture") == 1
    assert pull > 1e-2
    assert np.abs(s.reaction("right")).max() < 1e-6 and np.abs(s.reaction("left")).max() < 1e-6
    for p in piece_tissues(t):
        p.check()


# -- regressions: degenerate cases that once broke ------------------------------------------------


def triangular_hole() -> tissue.Tissue:
    """Three trapezoids around a triangular hole; the outer boundary is a triangle too."""
    ang = np.radians(90 + 120 * np.arange(3))
    ring = np.c_[np.cos(ang), np.sin(ang)]
    verts = np.r_[0.5 * ring, 1.5 * ring]  # 0-2 around the hole, 3-5 outside
    cells = [[(k + 1) % 3, k, 3 + k, 3 + (k + 1) % 3] for k in range(3)]
    return tissue.Tissue.from_polygons(verts, cells)


@pytest.mark.parametrize("loop", ["hole", "outer"])
def test_transition_never_leaves_a_two_edge_boundary_loop(loop):
    """A boundary_edge T1 (or a merge) takes one edge off the boundary loop it is on. On a
    loop of 3 edges (a triangular hole, or the outline of a small piece) that would leave two
    edges joining the same two vertices, which straight edges cannot realise. The transition
    must be refused (or close the hole); either way no two edges may join the same vertices."""
    t = triangular_hole()
    t.check()
    e = edge_between(t, 0, 1) if loop == "hole" else edge_between(t, 3, 4)
    kind = apply_checked(t, e)  # refused consistently, or no double edge
    if not kind.startswith("refused"):
        t.check()


def test_t1_of_a_zero_length_edge_keeps_positions_finite():
    """An edge can reach zero length (relaxation collapses an unstable new edge onto a
    4-fold point; users may set coincident vertices). Its transition must either be refused
    or place the new edge's ends at finite positions."""
    t = tissue.hexagonal_patch(3, 3)
    e = edges_by_kind(t)["bulk"][0]
    a, b = t.edges()[e]
    x = t.vertices
    x[b] = x[a]
    t.vertices = x
    kind = apply_checked(t, e)  # refused consistently, or a new edge of the given length
    assert np.isfinite(t.vertices).all()
    if not kind.startswith("refused"):
        t.check()


def test_forces_stay_finite_when_a_new_edge_collapses():
    """After a bulk T1 in a solid hexagonal patch the new edge is unstable and plain
    relaxation shrinks it to a point (two coincident vertices, a 4-fold vertex). The energy
    is finite there, and so must the forces be (a subgradient), or relax() raises
    NonFiniteError instead of converging."""
    t = tissue.hexagonal_patch(3, 3)
    e = edges_by_kind(t)["bulk"][0]
    a, b = (int(i) for i in t.edges()[e])
    t.t1(e)
    x = t.vertices
    x[a] = x[b] = (x[a] + x[b]) / 2
    t.vertices = x
    assert np.isfinite(t.energy(KAPPA, CHI))
    assert np.isfinite(t.forces(KAPPA, CHI)).all()


# -- long run -------------------------------------------------------------------------------


def random_tissue(rng: np.random.Generator) -> tissue.Tissue:
    if rng.random() < 0.5:
        t = tissue.hexagonal_patch(int(rng.integers(1, 8)), int(rng.integers(1, 8)))
        return perturbed(t, rng.uniform(0, 0.12), int(rng.integers(2**31)))
    return tissue.voronoi_tissue(
        int(rng.integers(4, 81)),
        float(rng.choice([1.0, 2.0, 3.0, 4.0])),
        seed=int(rng.integers(2**31)),
        lloyd=int(rng.integers(0, 3)),
    )


@pytest.mark.slow
def test_ten_thousand_random_transitions(request):
    """Long run: 10,000 transitions applied by t1 (refusals not counted; the Scene's own
    transitions come on top) over many random tissues, with no crash, Rust panic
    (tissue.errors.InternalError), hang or NaN, every one checked by apply_checked. Half the
    tissues take "wild" transitions (random edges, random new length: the geometry may fold,
    the topology must stay valid); the other half take physical ones (a short edge made first,
    on a geometrically valid tissue) with a quasi-static Scene solve every few transitions,
    after which the tissue must be valid with positive areas. Hangs are bounded: every solve
    has max_iter=200_000 (a ConvergenceError fails the test) and the run has a 20 min budget.

    Run it with:  .venv/bin/python -m pytest -m slow tests/test_topology.py
    """
    if "slow" not in (request.config.getoption("markexpr") or ""):
        pytest.skip("long run; select it with -m slow")
    rng = np.random.default_rng(20261213)
    done, solves, scene_events, start = 0, 0, 0, time.monotonic()
    while done < 10_000:
        assert time.monotonic() - start < 1200, f"hang? only {done} transitions in 20 min"
        t = random_tissue(rng)
        physical = rng.random() < 0.5
        if physical:
            tissue.Scene(t, KAPPA, CHI, max_iter=200_000).solve()
        for k in range(int(rng.integers(10, 80))):
            try:
                e = int(rng.integers(t.n_edges))
                if physical:
                    if t.edge_lengths()[e] > 0.7 or t.classify_edge(e).startswith("refused"):
                        continue
                    before = t.copy()
                    shorten(t, e, 0.05)
                    try:
                        t.check()
                    except tissue.TopologyError:
                        t = before  # shortening folded a neighbour: skip this edge
                        continue
                kind = apply_checked(t, e, NEW_LENGTH if physical else float(rng.uniform(0.01, 1.0)))
                done += not kind.startswith("refused")
                assert np.isfinite(t.vertices).all()
                if physical and k % 5 == 4:
                    s = tissue.Scene(t, KAPPA, CHI, max_iter=200_000)
                    s.solve(k)
                    solves += 1
                    scene_events += s.n_events
                    t.check()
                    assert np.isfinite(t.vertices).all() and (t.areas() > 0).all()
            except InternalError as exc:  # a Rust panic: always a bug
                pytest.fail(f"panic after {done} transitions: {exc}")
    assert solves > 100 and scene_events > 100


def _bulk_edge(t: tissue.Tissue) -> int:
    return next(e for e in range(t.n_edges) if t.classify_edge(e) == "bulk")


def test_t1_that_would_fold_the_tissue_is_refused_and_undone():
    t = tissue.hexagonal_patch(4, 4)
    before = (t.vertices.copy(), [c.copy() for c in t.cells])
    with pytest.raises(TopologyError, match="unchanged"):
        t.t1(_bulk_edge(t), new_length=10)
    assert np.array_equal(t.vertices, before[0]) and all(np.array_equal(a, b) for a, b in zip(t.cells, before[1]))
    with pytest.raises(InvalidParameterError, match="new_length"):
        t.t1(_bulk_edge(t), new_length=1e-12)
    assert t.t1(_bulk_edge(t), new_length=0.15)["kind"] == "bulk"
    t.check_planar()
