"""The analytic Hessian of Eq (2) against central differences of the forces, on every kind of
mesh; the Newton solver through Python; the stability modes (tissue.stability)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tissue
from conftest import CHI, KAPPA, perturbed
from tissue import stability


def fd_hessian_columns(t: tissue.Tissue, model: tissue.VertexModel, cols: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """-(F(x + h e_k) - F(x - h e_k)) / 2h for the DOFs ``cols`` (a (2V, len(cols)) array)."""
    x0 = t.vertices.reshape(-1).copy()
    out = np.empty((x0.size, len(cols)))
    for j, k in enumerate(cols):
        for sign in (1, -1):
            x = x0.copy()
            x[k] += sign * h
            t.vertices = x.reshape(-1, 2)
            f = t.forces(model).reshape(-1)
            out[:, j] = out[:, j] - sign * f / (2 * h) if sign == -1 else -f / (2 * h)
    t.vertices = x0.reshape(-1, 2)
    return out


def assert_matches_fd(t: tissue.Tissue, model: tissue.VertexModel, n_cols: int = 40, seed: int = 0) -> float:
    h = t.hessian(model)
    n = 2 * t.n_vertices
    assert h.shape == (n, n)
    assert abs(h - h.T).max() == 0.0  # assembled symmetric, bit for bit
    cols = np.random.default_rng(seed).choice(n, size=min(n_cols, n), replace=False)
    fd = fd_hessian_columns(t, model, cols)
    err = np.abs(h[:, cols].toarray() - fd).max() / abs(h).max()
    assert err < 1e-6, f"Hessian differs from central differences by {err:.2e} (relative)"
    return err


MODEL = tissue.VertexModel(KAPPA, CHI)


@pytest.mark.parametrize(
    "build",
    [
        lambda: tissue.hexagonal_patch(4, 3),
        lambda: perturbed(tissue.hexagonal_strip(12, 5), 0.08, 3),
        lambda: tissue.voronoi_tissue(40, aspect=2.0, seed=5),
        lambda: perturbed(tissue.hexagonal_periodic(4, 4), 0.05, 1),
        lambda: perturbed(tissue.hexagonal_periodic_rotated(6, 2), 0.05, 2),
    ],
    ids=["hexagonal", "perturbed strip", "voronoi", "periodic", "periodic rotated"],
)
def test_hessian_matches_central_differences(build):
    assert_matches_fd(build(), MODEL)


@settings(max_examples=15, deadline=None)
@given(
    st.integers(1, 5),
    st.integers(1, 5),
    st.floats(0.0, 0.1),
    st.integers(0, 2**31),
    st.floats(0.01, 1.0),
    st.floats(3.0, 4.5),
)
def test_hessian_matches_central_differences_on_random_tissues(cols, rows, amp, seed, kappa, chi):
    t = perturbed(tissue.hexagonal_patch(cols, rows), amp, seed)
    assert_matches_fd(t, tissue.VertexModel(kappa, chi), n_cols=12, seed=seed)


def test_rigid_motions_are_null_modes_of_a_free_tissue():
    t = perturbed(tissue.hexagonal_patch(4, 4), 0.05, 7)
    t.relax(MODEL, tol=1e-12)
    h = t.hessian(MODEL)
    for u in (np.tile([1.0, 0.0], t.n_vertices), np.tile([0.0, 1.0], t.n_vertices)):
        assert np.abs(h @ u).max() < 1e-10 * abs(h).max()
    x = t.vertices - t.vertices.mean(axis=0)
    rot = np.column_stack([-x[:, 1], x[:, 0]]).reshape(-1)
    assert np.abs(h @ rot).max() < 1e-7 * abs(h).max()  # at equilibrium only: forces vanish


def test_fixed_rows_and_columns_are_left_out():
    t = tissue.hexagonal_strip(8, 4)
    fixed = np.zeros((t.n_vertices, 2), bool)
    fixed[:5, 0] = True
    fixed[7, :] = True
    full = t.hessian(MODEL)
    reduced = t.hessian(MODEL, fixed=fixed)
    free = np.flatnonzero(~fixed.reshape(-1))
    assert reduced.shape == (len(free), len(free))
    assert (reduced != full[free][:, free]).nnz == 0
    with pytest.raises(tissue.InvalidParameterError, match="fixed"):
        t.hessian(MODEL, fixed=np.zeros((3, 2), bool))


def test_hessian_is_bitwise_the_same_on_one_and_two_threads():
    code = (
        "import hashlib, tissue; t = tissue.voronoi_tissue(3000, seed=1); h = t.hessian(0.16, 3.7); "
        "print(h.nnz, hashlib.sha256(h.data.tobytes() + h.indices.tobytes()).hexdigest())"
    )
    outs = []
    for threads in ("1", "2"):
        env = {**os.environ, "RAYON_NUM_THREADS": threads}
        outs.append(
            subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
        )
    assert outs[0] == outs[1]


def test_newton_relaxes_to_the_fire_equilibrium_in_few_iterations():
    base = perturbed(tissue.hexagonal_strip(16, 6), 0.06, 11)
    a, b = base.copy(), base.copy()
    it_f, _ = a.relax(MODEL, solver="fire", tol=1e-11)
    it_n, res = b.relax(MODEL, solver="newton", tol=1e-11)
    assert res < 1e-11
    assert it_n < 30 < it_f
    # The same equilibrium up to a rigid motion (a free tissue has three null modes).
    np.testing.assert_allclose(b.edge_lengths(), a.edge_lengths(), atol=1e-9)
    np.testing.assert_allclose(b.areas(), a.areas(), atol=1e-9)


def test_newton_refuses_a_dt():
    with pytest.raises(tissue.InvalidParameterError, match="Newton takes no dt"):
        tissue.RelaxOptions(solver="newton", dt=0.1)


# ------------------------------------------------------------------------------- stability


def test_a_relaxed_free_patch_is_stable_up_to_its_rigid_motions():
    t = tissue.hexagonal_patch(5, 4)
    t.relax(MODEL, tol=1e-12)
    modes = stability.lowest_modes(t, MODEL, k=3)
    assert modes.n_rigid == 3
    assert modes.lowest > 0


def test_the_lowest_mode_is_found_by_the_sparse_and_the_dense_solver_alike():
    t = perturbed(tissue.hexagonal_strip(24, 8), 0.02, 4)
    t.relax(MODEL, tol=1e-12)
    x = t.vertices[:, 0]
    fixed = np.zeros((t.n_vertices, 2), bool)
    fixed[(x < x.min() + 0.5) | (x > x.max() - 0.5)] = True
    sparse = stability.lowest_modes(t, MODEL, fixed=fixed, k=2)
    free = ~fixed.reshape(-1)
    dense = np.linalg.eigvalsh(t.hessian(MODEL, fixed=fixed).toarray())
    assert free.sum() > 400  # the sparse path
    np.testing.assert_allclose(sparse.values, dense[:2], rtol=1e-8, atol=1e-12)


def test_an_unstable_equilibrium_has_a_negative_eigenvalue():
    """A regular patch at chi > chi* (docs/theory.md: the stress-free lattice is no solid any more)
    squeezed into a box of fixed boundary vertices: the hexagons stay an equilibrium by symmetry,
    and the stiffness is indefinite there."""
    t = tissue.hexagonal_patch(6, 6)
    fixed = np.repeat(t.boundary_vertices()[:, None], 2, axis=1)
    model = tissue.VertexModel(1.0, 4.2)
    assert np.abs(t.forces(model)[~fixed[:, 0]]).max() < 1e-9
    assert stability.lowest_modes(t, model, fixed=fixed).lowest < 0


def test_mirror_symmetry_tells_a_neck_from_a_shear_band():
    t = tissue.hexagonal_strip(20, 8)
    x = t.vertices
    yc = 0.5 * (x[:, 1].min() + x[:, 1].max())
    bump = np.exp(-(((x[:, 0] - x[:, 0].mean()) / 3) ** 2))
    neck = np.column_stack([np.zeros(len(x)), -(x[:, 1] - yc) * bump])  # edges towards each other
    shear = np.column_stack([np.zeros(len(x)), bump])  # both edges the same way
    assert stability.mirror_symmetry(t, neck) > 0.95
    assert stability.mirror_symmetry(t, shear) < -0.95
    assert stability.mode_kind(stability.mirror_symmetry(t, neck)) == "symmetric"
    assert stability.mode_kind(stability.mirror_symmetry(t, shear)) == "antisymmetric"


def test_the_tensile_test_records_the_stiffness(tmp_path):
    r = tissue.uniaxial_stretch(
        length=8, width=4, step=0.01, max_stretch=1.2, stability=True, snapshot_stretches=(1.0,)
    )
    c = r.curve
    assert np.all(np.isfinite(c["lowest_eigenvalue"])) and np.all(np.abs(c["mode_symmetry"]) <= 1 + 1e-9)
    before = c["t1_count"] == 0
    assert np.all(c["lowest_eigenvalue"][before] > 0)  # clamped and elastic: stable
    st = r.summary["stability"]
    assert {"first_t1_stretch", "crossing_stretch", "mode", "mode_symmetry"} <= set(st)
    r.write(tmp_path)
    header = (tmp_path / "curve.csv").read_text().splitlines()[0].split(",")
    assert header[-3:] == ["lowest_eigenvalue", "mode_symmetry", "lowest_neck_eigenvalue"]


def test_the_periodic_elastic_branch_stays_stable():
    r = tissue.periodic_uniaxial(4, 4, step=0.05, max_stretch=1.5, t1=False, stability=True)
    assert r.lowest_eigenvalue.shape == r.stretch.shape
    assert np.all(r.lowest_eigenvalue > 0)


@pytest.mark.parametrize("width", [4, 5, 9, 10])
def test_mirror_partners_pair_strips_of_either_row_parity(width):
    """Strips with an even number of rows map onto themselves only after a half-cell shift."""
    t = tissue.hexagonal_strip(20, width)
    partners = stability.mirror_partners(t)
    assert partners is not None and (partners >= 0).mean() > 0.95
    hit = partners[partners >= 0]
    assert len(np.unique(hit)) == len(hit)
    x = t.vertices
    yc = 0.5 * (x[:, 1].min() + x[:, 1].max())
    neck = np.column_stack([np.zeros(len(x)), -(x[:, 1] - yc)])
    assert stability.mirror_symmetry(t, neck, partners=partners) > 0.99


def test_lowest_modes_are_reproducible_bit_for_bit():
    t = perturbed(tissue.hexagonal_strip(24, 8), 0.02, 9)
    a = stability.lowest_modes(t, MODEL, k=3)
    b = stability.lowest_modes(t, MODEL, k=3)
    assert a.values.tobytes() == b.values.tobytes()


def test_scene_takes_t1_settings_as_keywords():
    s = tissue.Scene(tissue.hexagonal_strip(8, 4), KAPPA, CHI, d_t=0.2, mode="simultaneous", tol=1e-9)
    assert s.t1 == tissue.T1Options(d_t=0.2, mode="simultaneous") and s.relax.tol == 1e-9
    with pytest.raises(tissue.InvalidParameterError, match="transitions are off"):
        tissue.Scene(tissue.hexagonal_strip(8, 4), KAPPA, CHI, t1=False, d_t=0.2)
    with pytest.raises(tissue.InvalidParameterError, match="not both"):
        tissue.Scene(tissue.hexagonal_strip(8, 4), KAPPA, CHI, t1=tissue.T1Options(), d_t=0.2)
