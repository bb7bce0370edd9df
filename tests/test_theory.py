"""Tests of tissue.theory (paper Section 4, Eqs 8-21) against independent calculations.

The reference is a direct minimisation of the vertex-model energy (Eq 2) of a periodic
honeycomb with every vertex free and the transverse box length relaxed (s' = 0): nothing in it
uses the isogonal ansatz, Eq 8 or Eq 19's formula for n, only the 3-for-2 cell count.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq, minimize, minimize_scalar

from tissue import plotting, theory

ROOT = pathlib.Path(__file__).resolve().parents[1]

TheoryError = theory.TheoryError
CS = theory.CHI_STAR
SQ3 = math.sqrt(3.0)

KAPPAS = (0.05, 0.16, 0.5)
CHIS = (3.5, 3.6, 3.7)


# ------------------------------------------------------------- periodic vertex-model lattice


def honeycomb(orientation: str, d: float, mx: int = 1, my: int = 1):
    """Periodic honeycomb of edge d in an (mx x my) repeat of its 2-cell rectangular box.

    "original": two edges of every cell parallel to y (flats across x); box sqrt(3) d x 3 d.
    "rotated": the same turned by 90 degrees, two edges parallel to x; box 3 d x sqrt(3) d.
    Returns vertex positions (Nv, 2), cells (Nc, 6) of vertex indices in counter-clockwise
    order, integer image shifts (Nc, 6, 2) and the box lengths.
    """
    if orientation == "original":
        ux, uy, offset, ang0 = SQ3 * d, 3.0 * d, (SQ3 * d / 2, 1.5 * d), math.pi / 6
    else:
        ux, uy, offset, ang0 = 3.0 * d, SQ3 * d, (1.5 * d, SQ3 * d / 2), 0.0
    box = np.array([mx * ux, my * uy])
    verts: list[np.ndarray] = []
    cells, shifts = [], []
    for i in range(mx):
        for j in range(my):
            for dx, dy in ((0.0, 0.0), offset):
                centre = np.array([i * ux + dx + 0.25 * ux, j * uy + dy + 0.25 * uy])
                row, srow = [], []
                for a in ang0 + np.pi / 3 * np.arange(6):
                    p = centre + d * np.array([math.cos(a), math.sin(a)])
                    q = p - np.floor(p / box) * box
                    for idx, v in enumerate(verts):  # noqa: B007 (idx, the match, is read after the loop)
                        f = (v - q) / box
                        if np.all(np.abs(f - np.round(f)) < 1e-9):
                            break
                    else:
                        idx = len(verts)
                        verts.append(q)
                    row.append(idx)
                    srow.append(np.round((p - verts[idx]) / box))
                cells.append(row)
                shifts.append(srow)
    return np.array(verts), np.array(cells), np.array(shifts, dtype=float), box


def lattice_energy(r, lx, ly, cells, shifts, kappa, chi):
    """Total Eq 2 energy and its gradient w.r.t. vertex positions and both box lengths."""
    big_r = r[cells] + shifts * np.array([lx, ly])
    x, y = big_r[..., 0], big_r[..., 1]
    xn, yn, xp, yp = (np.roll(c, s, 1) for c, s in ((x, -1), (y, -1), (x, 1), (y, 1)))
    area = 0.5 * np.sum(x * yn - xn * y, axis=1)
    edge = np.stack([xn - x, yn - y], -1)
    length = np.linalg.norm(edge, axis=-1)
    perim = length.sum(1)
    energy = 0.5 * np.sum((area - 1.0) ** 2 + kappa * (perim - chi) ** 2)
    unit = edge / length[..., None]
    d_area = 0.5 * np.stack([yn - yp, xp - xn], -1)
    d_perim = np.roll(unit, 1, 1) - unit
    g = (area - 1.0)[:, None, None] * d_area + kappa * (perim - chi)[:, None, None] * d_perim
    g_r = np.zeros_like(r)
    np.add.at(g_r, cells.ravel(), g.reshape(-1, 2))
    return energy, g_r, float(np.sum(g[..., 0] * shifts[..., 0])), float(np.sum(g[..., 1] * shifts[..., 1]))


def relax(r0, lx, ly0, cells, shifts, kappa, chi, free_lx=False):
    """Minimise over all vertices and the box height (and width if free_lx): s' = 0 (and s = 0).

    BFGS with the analytic gradient, then Newton steps on a finite-difference Hessian of it so
    the energy is converged to round-off (needed for finite-difference stresses).
    """
    nv = r0.size

    def fun(z):
        lx_ = z[-1] if free_lx else lx
        e, g_r, g_lx, g_ly = lattice_energy(z[:nv].reshape(-1, 2), lx_, z[nv], cells, shifts, kappa, chi)
        return e, np.concatenate([g_r.ravel(), [g_ly], [g_lx] if free_lx else []])

    z = np.concatenate([r0.ravel(), [ly0], [lx] if free_lx else []])
    z = minimize(fun, z, jac=True, method="BFGS", options={"gtol": 1e-11, "maxiter": 20000}).x
    eye, h = np.eye(z.size), 1e-6
    for _ in range(2):
        hess = np.array([(fun(z + h * eye[i])[1] - fun(z - h * eye[i])[1]) / (2 * h) for i in range(z.size)])
        z = z + np.linalg.lstsq(0.5 * (hess + hess.T), -fun(z)[1], rcond=1e-10)[0]
    e, g = fun(z)
    assert np.linalg.norm(g) < 1e-11, np.linalg.norm(g)
    return e, z


@dataclasses.dataclass
class Reference:
    l_i: float  # stress-free cell length along x (box width of the original 2-cell box)
    w_i: float  # stress-free row spacing along y
    a_i: float  # stress-free area per cell
    e_i: float  # stress-free energy per cell


def reference(kappa, chi) -> Reference:
    """Stress-free lattice: both box lengths relaxed too (no external load)."""
    r, cells, shifts, box = honeycomb("original", 0.6)
    e, z = relax(r, box[0], box[1], cells, shifts, kappa, chi, free_lx=True)
    lx, ly = z[-1], z[-2]
    return Reference(l_i=lx, w_i=ly / 2, a_i=lx * ly / 2, e_i=e / 2)


def stretched(orientation, lam, kappa, chi, ref, mx=1, my=1, seed=0):
    """Relaxed lattice at tissue stretch lam: energy per initial area, box height, config.

    The rotated (post-T1) lattice holds 3 columns of cells per 2 original cells along x
    (Eq 19's count), i.e. a column spacing lam l_I / 1.5 at tissue stretch lam.
    """
    d = ref.l_i / SQ3
    r, cells, shifts, box = honeycomb(orientation, d, mx, my)
    lx = lam * box[0] if orientation == "original" else 2 * mx * lam * ref.l_i / 1.5
    scale = np.array([lx / box[0], 1.0 / math.sqrt(lam)])
    rng = np.random.default_rng(seed)
    r0 = r * scale + 0.02 * d * rng.standard_normal(r.shape)  # start off the symmetric state
    e, z = relax(r0, lx, box[1] * scale[1], cells, shifts, kappa, chi)
    return e / (len(cells) * ref.a_i), z[r.size], (z[: r.size].reshape(-1, 2), cells, shifts, lx)


def brute_stress(orientation, lam, kappa, chi, ref, h=1e-3, **kw):
    """Nominal stress: 5-point finite difference of the relaxed energy per initial area."""
    e = [stretched(orientation, lam + j * h, kappa, chi, ref, **kw)[0] for j in (-2, -1, 1, 2)]
    return (e[0] - 8 * e[1] + 8 * e[2] - e[3]) / (12 * h)


def edge_lengths(config, ly):
    """Lengths of cell 0's six edges and their x components."""
    r, cells, shifts, lx = config
    p = r[cells[0]] + shifts[0] * np.array([lx, ly])
    e = np.roll(p, -1, 0) - p
    return np.linalg.norm(e, axis=1), e[:, 0]


@pytest.fixture(scope="module")
def references():
    return {(ka, chi): reference(ka, chi) for ka in KAPPAS for chi in CHIS}


# --------------------------------------------------------------------- Eqs 8-10, stress-free


def test_chi_star_is_perimeter_of_unit_regular_hexagon():
    d = CS / 6
    assert 1.5 * SQ3 * d**2 == pytest.approx(1.0, rel=1e-14)
    assert pytest.approx(3.7224194364, rel=1e-10) == CS


@settings(max_examples=200, deadline=None)
@given(kappa=st.floats(1e-3, 10.0), chi=st.floats(0.1, 6.0))
def test_eq8_root_is_the_unique_positive_minimum(kappa, chi):
    kk = theory.k(kappa, chi)
    assert kk > 0
    scale = 2 * kk**3 + 2 * kk + kappa * CS * (kk * CS + chi)
    assert abs(2 * kk * (kk**2 - 1) + CS * kappa * (kk * CS - chi)) < 1e-13 * scale
    assert 6 * kk**2 - 2 + kappa * CS**2 > 0  # d^2 e_I / dk^2 > 0
    roots = np.roots([2, 0, kappa * CS**2 - 2, -kappa * CS * chi])
    positive_real = roots[(np.abs(roots.imag) < 1e-9) & (roots.real > 0)].real
    assert len(positive_real) == 1


@pytest.mark.parametrize("kappa,chi", [(0.16, 3.7), (0.05, 3.4), (0.01, 3.5), (1.0, 3.72)])
def test_eq8_root_minimises_the_hexagon_energy(kappa, chi):
    """Direct minimisation of e_I(d) of a regular hexagon, no Eq 8."""

    def e_i(d):
        return 0.5 * ((1.5 * SQ3 * d * d - 1) ** 2 + kappa * (6 * d - chi) ** 2)

    d = minimize_scalar(e_i, bounds=(0.05, 2.0), method="bounded", options={"xatol": 1e-12}).x
    assert theory.k(kappa, chi) == pytest.approx(6 * d / CS, rel=1e-8)


def test_eq8_picks_the_minimum_among_three_real_roots():
    kappa, chi = 0.01, 3.5  # kappa chi*^2 < 2: Eq 8 has three real roots
    roots = np.sort(np.roots([2, 0, kappa * CS**2 - 2, -kappa * CS * chi]).real)
    assert np.all(np.abs(np.roots([2, 0, kappa * CS**2 - 2, -kappa * CS * chi]).imag) < 1e-12)
    kk = theory.k(kappa, chi)
    assert kk == pytest.approx(roots[-1], rel=1e-12)
    for r in roots[:-1]:  # the others are negative and one of them is a maximum
        assert r < 0


def test_eq8_without_positive_minimum_raises():
    # chi < 0 with kappa chi*^2 > 2: every coefficient of the cubic is positive, no positive root
    with pytest.raises(TheoryError, match="no positive root"):
        theory._eq8_minimum(1.0, -1.0)
    with pytest.raises(TheoryError, match="chi"):
        theory.k(0.16, -1.0)


@pytest.mark.parametrize("kappa", KAPPAS)
def test_k_tends_to_one_with_zero_energy_at_chi_star(kappa):
    assert theory.k(kappa, CS) == pytest.approx(1.0, abs=1e-14)
    assert theory.stress_free_geometry(kappa, CS)["e_I"] == pytest.approx(0.0, abs=1e-28)
    ks = [theory.k(kappa, CS - eps) for eps in (1e-1, 1e-2, 1e-3, 1e-4)]
    assert np.all(np.diff(ks) > 0) and abs(ks[-1] - 1) < 1e-4
    es = [theory.stress_free_geometry(kappa, CS - eps)["e_I"] for eps in (1e-1, 1e-2, 1e-3)]
    assert es[0] > es[1] > es[2] > 0


def test_stress_free_geometry_eqs_9_10():
    g = theory.stress_free_geometry(0.16, 3.7)
    kk = g["k"]
    assert g["a_I"] == pytest.approx(kk**2) and g["a_I"] == pytest.approx(1.5 * SQ3 * g["d_I"] ** 2)
    assert g["p_I"] == pytest.approx(kk * CS) and g["p_I"] == pytest.approx(6 * g["d_I"])
    assert g["l_I"] == pytest.approx(kk * CS / (2 * SQ3))
    assert g["w_I"] == pytest.approx(kk * CS / 4)
    theta = g["theta_I"]
    assert g["l_I"] == pytest.approx(2 * g["d_I"] * math.sin(theta))
    assert g["w_I"] == pytest.approx(g["d_I"] * (1 - math.cos(theta)))
    assert g["l_I"] * g["w_I"] == pytest.approx(g["a_I"])


@pytest.mark.parametrize("kappa", KAPPAS)
@pytest.mark.parametrize("chi", CHIS)
def test_stress_free_geometry_matches_relaxed_lattice(kappa, chi, references):
    ref, g = references[kappa, chi], theory.stress_free_geometry(kappa, chi)
    assert ref.l_i == pytest.approx(g["l_I"], rel=1e-10)
    assert ref.w_i == pytest.approx(g["w_I"], rel=1e-10)
    assert ref.e_i == pytest.approx(g["e_I"], rel=1e-8, abs=1e-16)


# ------------------------------------------------------------------ Eqs 11-17, elastic branch


def test_eq14_perimeter_is_minimised_by_120_degree_angles():
    """For fixed cell length L and row spacing W, minimise the perimeter over the free edge."""
    kk = theory.k(0.16, 3.7)
    d_i = kk * CS / 6
    for lam, lam_t in [(1.0, 1.0), (1.3, 0.8), (1.5, 0.62), (0.9, 1.2)]:
        big_l, big_w = lam * SQ3 * d_i, lam_t * 1.5 * d_i

        def perim(b, big_l=big_l, big_w=big_w):  # two edges of length b along y, four oblique
            return 2 * b + 4 * math.hypot(big_l / 2, big_w - b)

        res = minimize_scalar(perim, bounds=(0.0, big_w), method="bounded", options={"xatol": 1e-12})
        assert res.fun == pytest.approx((lam + lam_t) * kk * CS / 2, rel=1e-10)  # Eq 11
        # the minimiser itself, to round-off: dp/db = 0
        b = brentq(lambda b, L=big_l, W=big_w: 2 - 4 * (W - b) / math.hypot(L / 2, W - b), -big_w, big_w, xtol=1e-15)
        assert b == pytest.approx(res.x, abs=1e-7)
        angle = math.degrees(math.atan2(big_l / 2, big_w - b))  # oblique edge vs y: 60 deg <=> 120 deg corners
        assert angle == pytest.approx(60.0, abs=1e-10)
        assert b == pytest.approx((3 * lam_t - lam) * d_i / 2, abs=1e-13)  # short edge, Sec 4.1.3


@pytest.mark.parametrize("kappa,chi", [(0.16, 3.7), (0.05, 3.5), (0.5, 3.6)])
def test_eqs_15_16_are_derivatives_of_eq_12(kappa, chi):
    kk, h = theory.k(kappa, chi), 1e-5
    lam, lam_t = np.array([1.0, 1.2, 1.5, 2.0]), np.array([1.0, 0.9, 0.7, 0.6])
    s, s_t = theory.elastic_stresses(lam, lam_t, kappa, chi)
    e = lambda a, b: theory.cell_energy(a, b, kappa, chi) / kk**2  # noqa: E731
    np.testing.assert_allclose(s, (e(lam + h, lam_t) - e(lam - h, lam_t)) / (2 * h), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(s_t, (e(lam, lam_t + h) - e(lam, lam_t - h)) / (2 * h), rtol=1e-8, atol=1e-10)
    s1, st1 = theory.elastic_stresses(1.0, 1.0, kappa, chi)
    assert abs(s1) < 1e-14 and abs(st1) < 1e-14  # the reference is stress-free


@pytest.mark.parametrize("kappa", KAPPAS)
@pytest.mark.parametrize("chi", CHIS)
def test_eq17_is_eq15_at_a_numerical_root_of_s_prime(kappa, chi):
    lams = np.linspace(1.0, 2.5, 16)
    s17 = theory.elastic_stress(lams, kappa, chi)
    lt17 = theory.transverse_stretch(lams, kappa, chi)
    for lam, s, lt in zip(lams, s17, lt17):
        root = brentq(lambda x, lam=lam: theory.elastic_stresses(lam, x, kappa, chi)[1], 0.05, 3.0, xtol=1e-15)
        assert lt == pytest.approx(root, rel=1e-12)
        assert s == pytest.approx(theory.elastic_stresses(lam, root, kappa, chi)[0], rel=1e-10, abs=1e-15)


def test_elastic_stress_is_vectorised_and_scalar_in_scalar_out():
    lams = np.linspace(1.0, 1.5, 7)
    vec = theory.elastic_stress(lams, 0.16, 3.7)
    assert vec.shape == lams.shape
    loop = [theory.elastic_stress(float(x), 0.16, 3.7) for x in lams]
    assert all(isinstance(v, float) for v in loop)
    np.testing.assert_array_equal(vec, loop)
    assert theory.elastic_stress(lams.reshape(7, 1), 0.16, 3.7).shape == (7, 1)


def test_energy_density_and_tangent_are_consistent_with_eq17():
    lams, h = np.linspace(1.05, 2.0, 9), 1e-5
    psi = lambda x: theory.elastic_energy_density(x, 0.16, 3.7)  # noqa: E731
    s = lambda x: theory.elastic_stress(x, 0.16, 3.7)  # noqa: E731
    np.testing.assert_allclose((psi(lams + h) - psi(lams - h)) / (2 * h), s(lams), rtol=1e-8)
    np.testing.assert_allclose(
        (s(lams + h) - s(lams - h)) / (2 * h), theory.tangent_modulus(lams, 0.16, 3.7), rtol=1e-7
    )
    # initial modulus changes sign at chi* (k = 1)
    assert theory.tangent_modulus(1.0, 0.16, 3.7) > 0 > theory.tangent_modulus(1.0, 0.16, 3.75)


# ------------------------------------------------------------------ brute force, both lattices


@pytest.mark.parametrize("kappa", KAPPAS)
@pytest.mark.parametrize("chi", CHIS)
def test_elastic_stress_matches_relaxed_lattice(kappa, chi, references):
    ref, lam_t1 = references[kappa, chi], theory.lambda_T(kappa, chi)
    for lam in (1.1, 0.5 * (1 + lam_t1), lam_t1 - 0.01):
        s = brute_stress("original", lam, kappa, chi, ref)
        assert s == pytest.approx(theory.elastic_stress(lam, kappa, chi), rel=1e-6)


@pytest.mark.parametrize("kappa", KAPPAS)
@pytest.mark.parametrize("chi", CHIS)
def test_post_t1_stress_matches_relaxed_rotated_lattice(kappa, chi, references):
    ref, lam_t1 = references[kappa, chi], theory.lambda_T(kappa, chi)
    for lam in (lam_t1, 1.8, 2.2):
        s = brute_stress("rotated", lam, kappa, chi, ref)
        assert s == pytest.approx(theory.post_t1_stress(lam, kappa, chi), rel=1e-6)
        # the branch as printed fails the same check: it is not the rearranged lattice's stress
        assert abs(theory.printed_post_t1_stress(lam, kappa, chi) / s - 1) > 0.01


@pytest.mark.parametrize("orientation,lam", [("original", 1.4), ("rotated", 1.9)])
def test_larger_periodic_patch_gives_the_same_stress(orientation, lam, references):
    """A 2x2 repeat (8 cells) allows non-uniform modes the 2-cell box cannot express."""
    kappa, chi = 0.16, 3.7
    ref = references[kappa, chi]
    s = brute_stress(orientation, lam, kappa, chi, ref, mx=2, my=2)
    f = theory.elastic_stress if orientation == "original" else theory.post_t1_stress
    assert s == pytest.approx(f(lam, kappa, chi), rel=1e-6)


@pytest.mark.parametrize("kappa,chi", [(0.16, 3.7), (0.05, 3.5), (0.5, 3.6)])
def test_relaxed_lattice_shape_matches_theory(kappa, chi, references):
    ref = references[kappa, chi]
    lam = 1.4
    _, ly, config = stretched("original", lam, kappa, chi, ref)
    assert ly / (2 * ref.w_i) == pytest.approx(theory.transverse_stretch(lam, kappa, chi), rel=1e-9)
    lengths, dx = edge_lengths(config, ly)
    short = lengths[np.argsort(np.abs(dx))[:2]]  # the two edges perpendicular to x
    np.testing.assert_allclose(short, theory.short_edge_length(lam, kappa, chi), rtol=1e-8)

    lam = 1.9
    _, ly, config = stretched("rotated", lam, kappa, chi, ref)
    # 2/3 as many rows after the T1s, each one box height tall: width = (2/3) N_y ly = lam' N_y w_I
    assert (2 / 3) * ly / ref.w_i == pytest.approx(theory.post_t1_transverse_stretch(lam, kappa, chi), rel=1e-9)
    lengths, dx = edge_lengths(config, ly)
    d_par, d_obl = theory.post_t1_edge_lengths(lam, kappa, chi)
    order = np.argsort(-np.abs(dx))
    np.testing.assert_allclose(lengths[order[:2]], d_par, rtol=1e-8)
    np.testing.assert_allclose(lengths[order[2:]], d_obl, rtol=1e-8)


# ----------------------------------------------------------------------- Eq 18, T1 threshold


@pytest.mark.parametrize("kappa", (0.01, *KAPPAS, 1.0))
@pytest.mark.parametrize("chi", (3.4, *CHIS, 3.72))
@pytest.mark.parametrize("d_t", (0.05, 0.1, 0.3))
def test_eq18_is_the_geometric_condition_d_equals_d_t(kappa, chi, d_t):
    lam_t1 = theory.lambda_T(kappa, chi, d_t)
    assert lam_t1 > 1
    g = theory.stress_free_geometry(kappa, chi)
    d = lambda x: (3 * theory.transverse_stretch(x, kappa, chi) - x) * g["d_I"] / 2  # noqa: E731
    first = brentq(lambda x: d(x) - d_t, 1.0, 1.05 * lam_t1, xtol=1e-15)
    assert lam_t1 == pytest.approx(first, rel=1e-12)
    assert theory.short_edge_length(lam_t1, kappa, chi) == pytest.approx(d_t, rel=1e-10)
    xs = np.linspace(1.0, lam_t1, 200)[:-1]
    assert np.all(theory.short_edge_length(xs, kappa, chi) > d_t)  # the first crossing


def test_text_formula_with_extra_k_is_not_eq18():
    """Sec 4.1.3 prints d = (3 lam' - lam) k d_I / 2; Eq 18 needs d = (3 lam' - lam) d_I / 2."""
    kappa, chi, d_t = 0.16, 3.4, 0.1
    g = theory.stress_free_geometry(kappa, chi)
    lam_t1 = theory.lambda_T(kappa, chi, d_t)
    printed = (3 * theory.transverse_stretch(lam_t1, kappa, chi) - lam_t1) * g["k"] * g["d_I"] / 2
    assert abs(printed - d_t) > 1e-3


# --------------------------------------------------------------- Eq 20 and the Maxwell line


def test_stress_has_two_branches_with_a_drop_at_lambda_t():
    kappa, chi, d_t = 0.16, 3.7, 0.1
    lam_t1 = theory.lambda_T(kappa, chi, d_t)
    lams = np.linspace(1.0, 2.5, 301)
    s = theory.stress(lams, kappa, chi, d_t)
    pre = lams <= lam_t1
    np.testing.assert_array_equal(s[pre], theory.elastic_stress(lams[pre], kappa, chi))
    np.testing.assert_array_equal(s[~pre], theory.post_t1_stress(lams[~pre], kappa, chi))
    sp = theory.stress(lams, kappa, chi, d_t, branch="printed")
    np.testing.assert_array_equal(sp[~pre], theory.printed_post_t1_stress(lams[~pre], kappa, chi))
    assert theory.stress(lam_t1, kappa, chi, d_t) > theory.stress(lam_t1 * (1 + 1e-12), kappa, chi, d_t)
    # Eq 19: the post-T1 branch is the elastic one at cellular stretch n lam, scaled by n
    n = theory.N_T1
    assert n == pytest.approx(2 * SQ3 / (3 * 1.5))  # 2 l_I = 3 n w_I
    np.testing.assert_allclose(theory.post_t1_stress(lams, kappa, chi), n * theory.elastic_stress(n * lams, kappa, chi))


@pytest.mark.parametrize("kappa", KAPPAS)
def test_printed_branch_is_three_quarters_of_derived_once_its_denominator_is_fixed(kappa):
    """docs/theory.md: printed = s_17(n lam)/sqrt(3) with kappa chi* for kappa chi*^2 in the denominator."""
    chi, lams = 3.7, np.linspace(1.2, 3.0, 10)
    kk, m = theory.k(kappa, chi), theory.N_T1 * lams
    fix = ((kappa * CS + 4 * kk**2 * m**2) / (kappa * CS**2 + 4 * kk**2 * m**2)) ** 2
    np.testing.assert_allclose(
        theory.printed_post_t1_stress(lams, kappa, chi) * fix,
        0.75 * theory.post_t1_stress(lams, kappa, chi),
        rtol=1e-12,
    )


@pytest.mark.parametrize("branch", theory.BRANCHES)
@pytest.mark.parametrize("kappa", KAPPAS)
@pytest.mark.parametrize("chi", (3.4, *CHIS, 3.72))
def test_maxwell_equal_areas_by_quadrature(kappa, chi, branch):
    p = theory.necking(kappa, chi, 0.1, branch)
    post = theory.post_t1_stress if branch == "derived" else theory.printed_post_t1_stress
    el = lambda x: theory.elastic_stress(x, kappa, chi)  # noqa: E731
    lobe_u = quad(lambda x: el(x) - p.s_star, p.lambda_U, p.lambda_T, epsabs=1e-14, epsrel=1e-13)[0]
    lobe_n = quad(lambda x: p.s_star - post(x, kappa, chi), p.lambda_T, p.lambda_N, epsabs=1e-14, epsrel=1e-13)[0]
    assert lobe_u > 0 and lobe_n > 0
    assert abs(lobe_u - lobe_n) < 1e-8 * lobe_u
    assert p.lobe_area == pytest.approx(lobe_u, rel=1e-8)
    assert theory.stress(p.lambda_U, kappa, chi, 0.1, branch) == pytest.approx(p.s_star, rel=1e-10)
    assert theory.stress(p.lambda_N, kappa, chi, 0.1, branch) == pytest.approx(p.s_star, rel=1e-10)
    assert 1 < p.lambda_U < p.lambda_T < p.lambda_N
    assert p.s_T_plus < p.s_star < p.s_T
    assert p.s_T == pytest.approx(theory.elastic_stress(p.lambda_T, kappa, chi))
    # Eq 21 directly: the rectangle equals the area under the curve
    total = (
        quad(el, p.lambda_U, p.lambda_T, epsabs=1e-14)[0]
        + quad(lambda x: post(x, kappa, chi), p.lambda_T, p.lambda_N, epsabs=1e-14)[0]
    )
    assert p.s_star * (p.lambda_N - p.lambda_U) == pytest.approx(total, rel=1e-9)


def test_necking_prediction_is_a_frozen_record():
    p = theory.necking(0.16, 3.7)
    d = p.as_dict()
    assert set(d) >= {"k", "lambda_T", "s_T", "s_star", "lambda_U", "lambda_N"}
    assert all(isinstance(v, float) for key, v in d.items() if key != "branch")
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.s_star = 0.0  # type: ignore[misc]
    assert p.lambda_t_U == pytest.approx(theory.transverse_stretch(p.lambda_U, 0.16, 3.7))
    assert p.lambda_t_N == pytest.approx(theory.post_t1_transverse_stretch(p.lambda_N, 0.16, 3.7))


def test_defaults_regression():
    """Values reported in docs/theory.md for kappa = 0.16, chi = 3.7, d_t = 0.1."""
    p = theory.necking(0.16, 3.7, 0.1)
    expected = dict(
        k=0.997848, lambda_T=1.531713, s_T=0.0521357, s_star=0.0200861, lambda_U=1.349555, lambda_N=1.807673
    )
    for key, value in expected.items():
        assert getattr(p, key) == pytest.approx(value, rel=1e-5), key


@settings(max_examples=60, deadline=None)
@given(
    chi=st.floats(3.4, 3.72),
    kappa=st.floats(0.05, 1.0),
    d_t=st.floats(0.01, 0.65),
    branch=st.sampled_from(theory.BRANCHES),
)
def test_necking_is_a_valid_prediction_or_a_theory_error(chi, kappa, d_t, branch):
    try:
        p = theory.necking(kappa, chi, d_t, branch)
    except TheoryError as err:
        assert str(err)
        return
    values = [v for v in p.as_dict().values() if isinstance(v, float)]
    assert np.all(np.isfinite(values))
    assert 1 < p.lambda_U < p.lambda_T < p.lambda_N
    assert 0 < p.s_star < p.s_T
    post = theory.post_t1_stress if branch == "derived" else theory.printed_post_t1_stress
    lobe_u = quad(lambda x: theory.elastic_stress(x, kappa, chi) - p.s_star, p.lambda_U, p.lambda_T, epsabs=1e-14)[0]
    lobe_n = quad(lambda x: p.s_star - post(x, kappa, chi), p.lambda_T, p.lambda_N, epsabs=1e-14)[0]
    assert abs(lobe_u - lobe_n) <= 1e-8 * max(lobe_u, 1e-6)


# ---------------------------------------------------------------------- no-solution paths


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(kappa=0.0, chi=3.7), "kappa"),
        (dict(kappa=-1.0, chi=3.7), "kappa"),
        (dict(kappa=float("nan"), chi=3.7), "kappa"),
        (dict(kappa=0.16, chi=0.0), "chi"),
        (dict(kappa=0.16, chi=float("inf")), "chi"),
        (dict(kappa=0.16, chi=3.7, d_t=0.0), "d_t"),
        (dict(kappa=0.16, chi=3.7, d_t=-0.1), "d_t"),
        (dict(kappa=0.16, chi=3.7, d_t=float("nan")), "d_t"),
        (dict(kappa="0.16", chi=3.7), "kappa"),
        (dict(kappa=0.16, chi=3.7, branch="S2"), "branch"),
    ],
)
def test_invalid_parameters_are_named(kwargs, name):
    with pytest.raises(TheoryError, match=name) as info:
        theory.necking(**kwargs)
    assert isinstance(info.value, ValueError)


def test_invalid_stretch_is_named():
    with pytest.raises(TheoryError, match="lam"):
        theory.elastic_stress(np.array([1.0, -0.5]), 0.16, 3.7)
    with pytest.raises(TheoryError, match="lam"):
        theory.stress(float("nan"), 0.16, 3.7)


def test_t1_at_or_before_the_stress_free_state_raises():
    d_i = theory.stress_free_geometry(0.16, 3.7)["d_I"]
    for d_t in (d_i, d_i + 0.01, 5.0):
        with pytest.raises(TheoryError, match="lambda_T <= 1"):
            theory.lambda_T(0.16, 3.7, d_t)
        with pytest.raises(TheoryError, match="lambda_T <= 1"):
            theory.necking(0.16, 3.7, d_t)
    assert theory.lambda_T(0.16, 3.7, d_i - 1e-6) == pytest.approx(1.0, abs=1e-4)


def test_chi_at_or_above_chi_star_has_no_stable_elastic_branch():
    for chi in (CS, 3.75, 4.0):
        with pytest.raises(TheoryError, match="chi\\*"):
            theory.necking(0.16, chi)


def test_no_maxwell_solution_when_lambda_t_is_close_to_one():
    """With d_t near d_I the post-T1 branch starts in compression and its lobe outweighs the elastic one."""
    with pytest.raises(TheoryError, match="no Maxwell solution"):
        theory.necking(0.16, 3.7, 0.5)


def test_printed_branch_without_stress_drop_has_no_necking():
    """Stiff cells and a small threshold: the printed branch starts above s_T, the derived one does not."""
    kappa, chi, d_t = 3.0, 3.0, 0.01
    with pytest.raises(TheoryError, match="no stress drop"):
        theory.necking(kappa, chi, d_t, branch="printed")
    p = theory.necking(kappa, chi, d_t)
    assert p.s_T_plus < p.s_star < p.s_T


def test_rearranged_lattice_with_an_edge_below_d_t_raises():
    """A threshold so large that the new edges parallel to x start below it: they would flip back."""
    with pytest.raises(TheoryError, match="shorter than d_t"):
        theory.necking(0.17320508075688776, 3.4, 0.45)


def test_post_t1_branch_that_never_reaches_s_star_raises():
    """The Maxwell solver with a post-T1 branch that saturates far below the elastic lobe."""
    lam_t1, eps = 1.5, 1e-6

    def s_el(x):
        return 0.1 * (x - 1.0)

    def s_post(x):
        return eps * (1.0 - np.exp(-(x - lam_t1)))

    def work(f):
        return lambda a, b: quad(f, a, b)[0]

    with pytest.raises(TheoryError, match="never reaches"):
        theory._maxwell(s_el, work(s_el), s_post, work(s_post), lam_t1)
    # and with a rising post-T1 branch the same solver finds the equal-area line
    s_star, lu, ln, lobe = theory._maxwell(
        s_el, work(s_el), lambda x: 0.1 * (x - lam_t1), work(lambda x: 0.1 * (x - lam_t1)), lam_t1
    )
    assert s_star == pytest.approx(0.025) and lu == pytest.approx(1.25) and ln == pytest.approx(1.75)


def test_transverse_stretch_outside_domain_raises():
    # kappa > 4/chi*^2: the relaxed lam' changes sign at large lam
    with pytest.raises(TheoryError, match="lam'"):
        theory.transverse_stretch(20.0, 0.5, 3.6)


# --------------------------------------------------------------------------------- figure


def test_plot_constitutive(tmp_path):
    ax = plotting.constitutive(0.16, 3.7, 0.1, show_printed=True)
    p = theory.necking(0.16, 3.7, 0.1)
    maxwell = [ln for ln in ax.lines if np.allclose(ln.get_ydata(), p.s_star) and len(ln.get_ydata()) == 2]
    assert maxwell and np.allclose(maxwell[0].get_xdata(), [p.lambda_U, p.lambda_N])
    assert len(ax.collections) == 2  # the two shaded lobes
    plotting.save(ax.figure, tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 0

    ax2 = plotting.figure().subplots()
    assert plotting.constitutive(0.16, 3.7, 0.5, ax=ax2) is ax2  # no Maxwell solution: curve only
    assert "no Maxwell" in ax2.get_title()


def test_example_script_writes_png(tmp_path):
    probe = subprocess.run([sys.executable, "-c", "import tissue.theory"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("package `tissue` not importable yet (Rust extension not built)")
    out = tmp_path / "fig6b.png"
    subprocess.run(
        [sys.executable, str(ROOT / "examples" / "fig5_fig6_theory.py"), "--out", str(out)],
        check=True,
        capture_output=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
