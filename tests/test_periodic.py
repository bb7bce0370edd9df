"""Periodic tissues and the engine's own homogeneous constitutive test (docs/periodic.md).

The physics checks: forces and the box derivative against finite differences on random
periodic patches, Eq (5) = Eq (6) per unwrapped cell, torus invariants after random T1
sequences, the uniaxial box against Eq 17 (elastic branch) and Eq 18 (lambda_T), the rearranged
lattices against the post-T1 branches, and what a real T1 sequence does (Eq 19).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tissue
from tissue import periodic as P
from tissue import theory
from tissue.errors import InvalidParameterError, InvalidTissueError

D = math.sqrt(2.0 / (3.0 * math.sqrt(3.0)))  # unit hexagon edge


def perturbed(t: tissue.Tissue, amp: float, seed: int, stretch: tuple[float, float] = (1.0, 1.0)) -> tissue.Tissue:
    rng = np.random.default_rng(seed)
    lx, ly = P.periodic_box(t)
    t._core.set_box(lx * stretch[0], ly * stretch[1], True)
    t.vertices = t.vertices + rng.uniform(-amp, amp, size=(t.n_vertices, 2))
    return t


@st.composite
def periodic_patches(draw, min_amp: float = 0.0) -> tissue.Tissue:
    if draw(st.booleans()):
        t = P.hexagonal_periodic(draw(st.integers(2, 5)), 2 * draw(st.integers(1, 3)))
    else:
        t = P.hexagonal_periodic_rotated(2 * draw(st.integers(1, 3)), draw(st.integers(2, 5)))
    sx, sy = draw(st.floats(0.8, 1.25)), draw(st.floats(0.8, 1.25))
    return perturbed(t, draw(st.floats(min_amp, 0.12)), draw(st.integers(0, 2**31)), (sx, sy))


# --------------------------------------------------------------------------- builders


@pytest.mark.parametrize("cols, rows", [(2, 2), (4, 4), (3, 6), (8, 6)])
def test_periodic_lattice(cols, rows):
    t = P.hexagonal_periodic(cols, rows)
    t.check()
    n = cols * rows
    assert (t.n_cells, t.n_vertices, t.n_edges) == (n, 2 * n, 3 * n)
    assert t.n_vertices - t.n_edges + t.n_cells == 0  # a torus
    assert P.periodic_box(t) == pytest.approx((cols * math.sqrt(3) * D, rows * 1.5 * D), rel=1e-14)
    np.testing.assert_allclose(t.areas(), 1.0, rtol=1e-12)
    assert not t.boundary_vertices().any()
    assert P.cells_along_axes(t) == (cols, rows)
    assert P.edge_orientations(t) == (0, n)
    # The edges perpendicular to x (the ones the load shortens) never wrap.
    d = P.edge_vectors(t)
    vertical = np.abs(d[:, 0]) < 1e-9
    assert vertical.sum() == n
    assert not t._core.edge_shifts()[vertical].any()


def test_rotated_lattice():
    t = P.hexagonal_periodic_rotated(6, 4)
    t.check()
    assert t.n_cells == 24
    assert P.periodic_box(t) == pytest.approx((6 * 1.5 * D, 4 * math.sqrt(3) * D), rel=1e-14)
    assert P.cells_along_axes(t) == (6, 4)
    assert P.edge_orientations(t) == (24, 0)
    np.testing.assert_allclose(t.areas(), 1.0, rtol=1e-12)


@pytest.mark.parametrize(
    "call",
    [
        lambda: P.hexagonal_periodic(4, 3),
        lambda: P.hexagonal_periodic(1, 4),
        lambda: P.hexagonal_periodic_rotated(3, 4),
        lambda: P.hexagonal_periodic(2.5, 4),
    ],
)
def test_builder_refuses_bad_shapes(call):
    with pytest.raises(InvalidParameterError):
        call()


def _as_polygon_input(t: tissue.Tissue):
    """(vertices, cells, images, box) of a periodic tissue, for from_periodic_polygons."""
    lbox = np.asarray(P.periodic_box(t))
    v = t.vertices
    polys = P.cell_polygons(t)
    images = [np.rint((p - v[c]) / lbox).astype(int) for p, c in zip(polys, t.cells)]
    return v, t.cells, images, tuple(lbox)


def test_from_periodic_polygons_round_trip_and_validation():
    t = perturbed(P.hexagonal_periodic(4, 4), 0.05, 1)
    v, cells, images, box = _as_polygon_input(t)
    u = P.from_periodic_polygons(v, cells, images, box)
    u.check()
    np.testing.assert_allclose(u.areas(), t.areas(), rtol=1e-12)
    np.testing.assert_allclose(u.energy(0.16, 3.7), t.energy(0.16, 3.7), rtol=1e-12)
    bad = [img.copy() for img in images]
    bad[0][0] += (1, 0)  # a corner in the wrong image: its edges have no twins
    with pytest.raises(InvalidTissueError, match="twin|tile|area"):
        P.from_periodic_polygons(v, cells, bad, box)
    # Clockwise cells (every cell reversed) tile the torus with degree -1.
    with pytest.raises(InvalidTissueError, match="clockwise"):
        P.from_periodic_polygons(v, [c[::-1] for c in cells], [i[::-1] for i in images], box)
    # Stretching the box with the vertices fixed only reshapes the wrapped cells: still valid.
    P.from_periodic_polygons(v, cells, images, (box[0] * 1.1, box[1])).check()
    with pytest.raises(InvalidTissueError, match="box"):
        P.from_periodic_polygons(v, cells, images, (box[0], -1.0))
    with pytest.raises(InvalidTissueError, match="twin"):  # drop a cell: a hole is a boundary
        P.from_periodic_polygons(v, cells[1:], images[1:], box)


def test_non_periodic_tissues_are_unchanged():
    t = tissue.hexagonal_strip(8, 4)
    assert P.periodic_box(t) is None
    e = t.edges()
    v = t.vertices
    assert np.array_equal(P.edge_vectors(t), v[e[:, 1]] - v[e[:, 0]])
    assert not t._core.edge_shifts().any()
    with pytest.raises(InvalidParameterError, match="not periodic"):
        t._core.set_box(1.0, 1.0, True)
    with pytest.raises(InvalidParameterError):
        P.cells_along_axes(t)


# ---------------------------------------------------------------------------- physics


def _fd_forces(t: tissue.Tissue, kappa: float, chi: float, h: float = 1e-6) -> float:
    f = t.forces(kappa, chi)
    v0 = t.vertices
    err = 0.0
    for i in range(t.n_vertices):
        for ax in range(2):
            v = v0.copy()
            v[i, ax] += h
            t.vertices = v
            ep = t.energy(kappa, chi)
            v[i, ax] -= 2 * h
            t.vertices = v
            em = t.energy(kappa, chi)
            err = max(err, abs(-(ep - em) / (2 * h) - f[i, ax]))
    t.vertices = v0
    return err / np.abs(f).max()


def _fd_box(t: tissue.Tissue, kappa: float, chi: float) -> float:
    lbox = np.asarray(P.periodic_box(t))
    virial = t.stress_sum(kappa, chi)
    worst = 0.0
    for ax in range(2):
        h = 1e-6 * lbox[ax]
        e = []
        for sgn in (1, -1):
            u = t.copy()
            lb = lbox.copy()
            lb[ax] += sgn * h
            u._core.set_box(lb[0], lb[1], True)
            e.append(u.energy(kappa, chi))
        fd = (e[0] - e[1]) / (2 * h)
        an = virial[ax, ax] / lbox[ax]
        worst = max(worst, abs(fd - an) / max(abs(an), 1e-3))
    return worst


@settings(max_examples=15, deadline=None)
@given(periodic_patches(min_amp=0.04), st.sampled_from([(0.16, 3.7), (0.05, 3.5), (1.0, 4.0)]))
def test_forces_and_box_derivative_match_finite_differences(t, params):
    kappa, chi = params
    assert _fd_forces(t, kappa, chi) <= 1e-7
    assert _fd_box(t, kappa, chi) <= 1e-7
    assert np.abs(t.forces(kappa, chi).sum(axis=0)).max() < 1e-12  # no external load on a torus


@settings(max_examples=10, deadline=None)
@given(periodic_patches())
def test_eq6_equals_eq5_and_stresses_use_unwrapped_cells(t):
    s6, s5 = t.cell_stress(0.16, 3.7), t.cell_stress_eq5(0.16, 3.7)
    np.testing.assert_allclose(s6, s5, atol=1e-12)
    a = t.areas()
    assert a.sum() == pytest.approx(np.prod(P.periodic_box(t)), rel=1e-12)
    np.testing.assert_allclose(np.einsum("c,cij->ij", a, s6), t.stress_sum(0.16, 3.7), atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(periodic_patches(), st.integers(0, 2**31), st.integers(5, 40))
def test_random_t1_sequences_keep_the_torus_valid(t, seed, n_t1):
    rng = np.random.default_rng(seed)
    box_area = np.prod(P.periodic_box(t))
    counts = (t.n_vertices, t.n_edges, t.n_cells)
    done = 0
    for _ in range(4 * n_t1):
        e = int(rng.integers(t.n_edges))
        if t.classify_edge(e).startswith("refused"):
            continue
        new_length = float(rng.uniform(0.05, 0.2))
        assert t.t1(e, new_length)["kind"] == "bulk"  # a torus has no boundary
        t.check(geometry=False)  # adjacency, shifts, closed cells, V - E + F = 0
        assert (t.n_vertices, t.n_edges, t.n_cells) == counts
        # Signed areas of a torus tiling sum to the box area whenever the shifts are right,
        # even if an arbitrary T1 folded a cell.
        assert t.areas().sum() == pytest.approx(box_area, rel=1e-10)
        if (t.areas() > 0).all():
            t.check()
        done += 1
        if done == n_t1:
            break
    e0 = t.energy(0.16, 3.7)
    t._core.rebase_images()
    t.check(geometry=False)
    assert t.energy(0.16, 3.7) == pytest.approx(e0, rel=1e-10, abs=1e-12)


def test_rebase_images_zeroes_short_edge_shifts():
    t = perturbed(P.hexagonal_periodic(4, 4), 0.1, 2, (1.4, 0.7))
    d0 = P.edge_vectors(t)
    t._core.rebase_images()
    d = P.edge_vectors(t)
    np.testing.assert_allclose(d, d0, atol=1e-12)
    short = np.linalg.norm(d, axis=1) < 0.5
    assert short.any()
    assert not t._core.edge_shifts()[short].any()


# ------------------------------------------------------------- the uniaxial periodic box


@pytest.fixture(scope="module", params=[3.5, 3.7])
def elastic_run(request):
    chi = request.param
    lt = theory.lambda_T(0.16, chi)
    step = 1e-3
    grid = 1.0 + step * np.arange(int((lt + 0.005 - 1.0) / step) + 1)
    coarse = grid[(grid < lt - 0.01) & (np.arange(grid.size) % 25 == 0)]
    fine = grid[grid >= lt - 0.01]
    lams = np.r_[coarse, fine]
    return chi, lt, step, P.periodic_uniaxial(4, 4, 0.16, chi, stretches=lams)


def test_reference_box_is_the_eq8_state(elastic_run):
    chi, *_, r = elastic_run
    g = theory.stress_free_geometry(0.16, chi)
    assert r.box0 == pytest.approx((4 * g["l_I"], 4 * g["w_I"]), rel=1e-8)
    assert r.stress[0] == pytest.approx(0.0, abs=1e-10)


def test_elastic_branch_is_eq17(elastic_run):
    chi, lt, _, r = elastic_run
    el = r.elastic()
    s_th = theory.elastic_stress(r.stretch[el], 0.16, chi)
    scale = theory.elastic_stress(lt, 0.16, chi)
    assert np.abs(r.stress[el] - s_th).max() <= 1e-6 * scale
    np.testing.assert_allclose(r.lateral[el], theory.transverse_stretch(r.stretch[el], 0.16, chi), rtol=1e-7)
    np.testing.assert_allclose(r.shortest_edge[el], theory.short_edge_length(r.stretch[el], 0.16, chi), rtol=1e-6)
    # s = sigma_xx lam' (the paper's measurement): the same number.
    np.testing.assert_allclose(r.sigma[el, 0, 0] * r.lateral[el], r.stress[el], rtol=1e-12, atol=1e-15)
    assert np.abs(r.sigma[el, 1, 1]).max() < 1e-10


def test_first_t1_is_at_eq18(elastic_run):
    chi, lt, step, r = elastic_run
    # The first loading step at or past lambda_T (d = d_T exactly there).
    assert lt - 1e-9 <= r.lambda_T < lt + step
    assert r.transitions[r.elastic()].sum() == 0


def test_rearranged_lattices_are_the_post_t1_branches():
    """Direct minimisation with the engine: the rotated lattice at cellular stretch n lam."""
    lam = np.array([1.3, 1.5317, 1.7, 2.0, 2.4])
    for kappa, chi in [(0.16, 3.7), (0.5, 3.5)]:
        s = P.rearranged_lattice_stress(lam, kappa, chi)
        der = theory.post_t1_stress(lam, kappa, chi)
        assert np.abs(s - der).max() <= 1e-8 * np.abs(der).max()
        printed = theory.printed_post_t1_stress(lam, kappa, chi)
        assert np.abs(printed - s).max() > 0.05 * np.abs(der).max()
        full = P.rearranged_lattice_stress(lam, kappa, chi, n=P.N_FULL_FLIP)
        assert np.abs(full - P.rearranged_stress(lam, kappa, chi, P.N_FULL_FLIP)).max() <= 1e-8 * np.abs(full).max()


@pytest.mark.parametrize("cols, rows", [(4, 4), (4, 6)])
def test_t1_sequence_ends_in_the_fully_flipped_lattice(cols, rows):
    """What a real T1 sequence does (Eq 19): every edge perpendicular to x flips, giving twice
    the cells along x and half along y (not 3/2 and 2/3), and the stress then follows
    n s_17(n lam) with n = 1/sqrt(3), not the 3-for-2 branch."""
    r = P.periodic_uniaxial(cols, rows, 0.16, 3.7, step=2e-3, max_stretch=2.2)
    lt = theory.lambda_T(0.16, 3.7)
    assert lt - 1e-9 <= r.lambda_T < lt + 2e-3
    n = cols * rows
    assert r.transitions.sum() == n  # one T1 per cell: each perpendicular edge once
    assert tuple(r.cells_along[-1]) == (2 * cols, rows // 2)
    assert tuple(r.orientations[-1]) == (n, 0)
    assert r.changed[-1] == 1.0
    done = np.flatnonzero(np.cumsum(r.transitions) == n)[0]
    lam = r.stretch[done:]
    np.testing.assert_allclose(r.stress[done:], P.rearranged_stress(lam, 0.16, 3.7, P.N_FULL_FLIP), atol=1e-8)
    assert np.abs(r.stress[done:] - theory.post_t1_stress(lam, 0.16, 3.7)).max() > 0.02


def test_periodic_uniaxial_validates():
    with pytest.raises(InvalidParameterError):
        P.periodic_uniaxial(4, 4, kappa=-1.0)
    with pytest.raises(InvalidParameterError):
        P.periodic_uniaxial(4, 4, stretches=np.array([1.0, np.nan]))
    with pytest.raises(InvalidParameterError):
        P.periodic_uniaxial(4, 4, t1_mode="bogus", stretches=np.array([1.0]))
    with pytest.raises(InvalidParameterError, match="periodic"):
        tissue._core.PeriodicUniaxial(
            tissue.hexagonal_patch(3, 3)._core,
            tissue.VertexModel(0.16, 3.7),
            tissue.RelaxOptions(),
            None,
            tissue.BoxOptions(),
        )


def test_a_short_wrapped_edge_is_found_and_transformed():
    """An edge that crosses the box (non-zero image shift) is measured through the box: shrunk
    below d_T it is listed as short, and a scene solve transforms it."""
    t = P.hexagonal_periodic(4, 4)
    shifts = t._core.edge_shifts()
    e = int(np.flatnonzero(np.any(shifts != 0, axis=1))[0])
    a, b = t.edges()[e]
    d = P.edge_vectors(t)[e]
    x = t.vertices
    x[a] += 0.47 * d  # both ends towards the middle: length 0.06 d_hex through the box
    x[b] -= 0.47 * d
    t.vertices = x
    assert np.linalg.norm(P.edge_vectors(t)[e]) < 0.1
    scene = tissue.Scene(t, 0.16, 3.7, t1=True)
    assert e in scene.short_edges()
    scene.solve()
    assert scene.event_counts().get("bulk", 0) >= 1
    t.check()
