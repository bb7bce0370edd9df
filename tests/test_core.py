"""Physics of the core engine: Eqs (2), (3), (5)-(8), relaxation, determinism."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings

import tissue
from conftest import CHI, KAPPA, perturbed, python_ok, random_tissues
from tissue.errors import InvalidParameterError

CHI_STAR = 2 * np.sqrt(6 * np.tan(np.pi / 6))


def fd_forces(t: tissue.Tissue, kappa: float, chi: float) -> np.ndarray:
    """-grad E by fourth-order central differences, with a step well below the shortest edge
    (Voronoi tissues can have very short ones)."""
    h = min(1e-4, 0.01 * t.edge_lengths().min())
    x0 = t.vertices

    def energy_at(v: int, ax: int, dx: float) -> float:
        x = x0.copy()
        x[v, ax] += dx
        t.vertices = x
        return t.energy(kappa, chi)

    out = np.zeros_like(x0)
    for v in range(len(x0)):
        for ax in range(2):
            d1 = energy_at(v, ax, h) - energy_at(v, ax, -h)
            d2 = energy_at(v, ax, 2 * h) - energy_at(v, ax, -2 * h)
            out[v, ax] = -(8 * d1 - d2) / (12 * h)
    t.vertices = x0
    return out


@settings(max_examples=15)
@given(random_tissues(max_side=5, max_cells=40))
def test_forces_are_minus_energy_gradient(t):
    for kappa, chi in [(KAPPA, CHI), (0.5, 3.4)]:
        f = t.forces(kappa, chi)
        fd = fd_forces(t, kappa, chi)
        assert np.abs(f - fd).max() <= 1e-7 * np.abs(f).max()


@given(random_tissues(max_side=6, max_cells=60))
def test_eq6_equals_eq5_sum(t):
    s6 = t.cell_stress(KAPPA, CHI)
    s5 = t.cell_stress_eq5(KAPPA, CHI)
    assert s6.shape == (t.n_cells, 2, 2)
    np.testing.assert_allclose(s6, s5, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s6, np.swapaxes(s6, 1, 2))


@given(random_tissues(max_side=6, max_cells=60))
def test_forces_sum_to_zero(t):
    """Translation invariance of Eq (2): internal forces have no net resultant."""
    f = t.forces(KAPPA, CHI)
    assert np.abs(f.sum(axis=0)).max() < 1e-10 * max(1.0, np.abs(f).max()) * t.n_vertices


def eq8_k(kappa: float, chi: float) -> float:
    roots = np.roots([2, 0, -2 + CHI_STAR**2 * kappa, -CHI_STAR * kappa * chi])
    real = roots[np.isreal(roots)].real
    return float(real[real > 0].max())


@pytest.mark.parametrize("chi", [3.5, 3.7])
def test_free_hexagonal_patch_relaxes_to_eq8(chi):
    t = perturbed(tissue.hexagonal_patch(8, 6), 0.05, 1)
    t.relax(KAPPA, chi, tol=1e-11)
    k = eq8_k(KAPPA, chi)
    np.testing.assert_allclose(t.areas(), k**2, rtol=0, atol=1e-8)
    np.testing.assert_allclose(t.perimeters(), k * CHI_STAR, rtol=0, atol=1e-8)
    # Every cell, boundary ones included, is stress-free there (docs/core.md).
    assert np.abs(t.cell_stress(KAPPA, chi)).max() < 1e-8


def test_euler_and_fire_reach_the_same_state():
    a = perturbed(tissue.hexagonal_patch(5, 4), 0.05, 2)
    b = a.copy()
    ia, _ = a.relax(KAPPA, 3.5, solver="fire", tol=1e-10)
    ib, _ = b.relax(KAPPA, 3.5, solver="euler", dt=0.1, tol=1e-10)
    np.testing.assert_allclose(a.areas(), b.areas(), atol=1e-9)
    assert ia < ib, "FIRE should need fewer iterations than forward Euler"


def test_relaxation_lowers_energy_and_respects_fixed_vertices():
    t = perturbed(tissue.hexagonal_patch(6, 5), 0.1, 3)
    fixed = np.zeros((t.n_vertices, 2), dtype=bool)
    fixed[:5] = True
    fixed[5:8, 1] = True
    x0, e0 = t.vertices, t.energy(KAPPA, CHI)
    t.relax(KAPPA, CHI, fixed=fixed, tol=1e-9)
    x1 = t.vertices
    assert t.energy(KAPPA, CHI) < e0
    np.testing.assert_array_equal(x1[:5], x0[:5])
    np.testing.assert_array_equal(x1[5:8, 1], x0[5:8, 1])
    f = t.forces(KAPPA, CHI)
    assert np.abs(f[8:]).max() < 1e-9


def test_nonconvergence_carries_residual_and_iterations():
    t = perturbed(tissue.hexagonal_patch(4, 4), 0.1, 4)
    with pytest.raises(tissue.ConvergenceError) as err:
        t.relax(KAPPA, CHI, max_iter=3)
    assert err.value.iterations == 3 and err.value.residual > 1e-8
    assert "did not converge" in str(err.value)


def test_euler_step_too_large_is_reported_not_carried_on():
    t = perturbed(tissue.hexagonal_patch(4, 4), 0.1, 5)
    with pytest.raises(tissue.NumericalError) as err:
        t.relax(KAPPA, CHI, solver="euler", dt=50.0, max_iter=10_000)
    assert "step" in str(err.value)


THREADS_SCRIPT = """
import hashlib, numpy as np, tissue
t = tissue.hexagonal_patch(80, 60)  # ~10^4 vertices: above the parallel split threshold
rng = np.random.default_rng(0)
t.vertices = t.vertices + rng.uniform(-0.1, 0.1, (t.n_vertices, 2))
f = t.forces(0.16, 3.7)
print(hashlib.sha256(f.tobytes()).hexdigest(), t.energy(0.16, 3.7).hex())
"""


def test_forces_bitwise_identical_for_1_and_2_threads():
    out = {}
    for n in ("1", "2"):
        env = dict(os.environ, RAYON_NUM_THREADS=n)
        out[n] = subprocess.run(
            [sys.executable, "-c", THREADS_SCRIPT], env=env, capture_output=True, text=True, check=True
        ).stdout
    assert out["1"] == out["2"]


def test_tissue_stress_equals_virial_of_clamp_forces():
    t = tissue.hexagonal_strip(10, 5)
    t.relax(KAPPA, CHI)
    x = t.vertices
    lo, hi = x[:, 0].min(), x[:, 0].max()
    grip = (x[:, 0] < lo + 0.6) | (x[:, 0] > hi - 0.6)
    x[:, 0] = lo + 1.08 * (x[:, 0] - lo)
    t.vertices = x
    t.relax(KAPPA, CHI, fixed=np.repeat(grip[:, None], 2, axis=1), tol=1e-12)
    x, f = t.vertices, t.forces(KAPPA, CHI)
    virial = np.einsum("vi,vj->ij", x[grip], -f[grip])
    total = t.tissue_stress(KAPPA, CHI) * t.areas().sum()
    np.testing.assert_allclose(total, virial, atol=1e-9 * np.abs(virial).max())
    assert total[0, 0] > 0


@given(random_tissues(max_side=6, max_cells=60))
def test_rust_forces_agree_with_the_numpy_reference(t):
    """Two independent implementations of Eq (3): the Rust edge-form gather and a plain
    corner-form numpy scatter (tissue.reference)."""
    from tissue.reference import NumpyVertexModel

    ref = NumpyVertexModel.from_tissue(t)
    x = t.vertices
    scale = max(1.0, np.abs(t.forces(KAPPA, CHI)).max())
    np.testing.assert_allclose(t.forces(KAPPA, CHI), ref.forces(x, KAPPA, CHI), rtol=0, atol=1e-12 * scale)
    assert t.energy(KAPPA, CHI) == pytest.approx(ref.energy(x, KAPPA, CHI), rel=1e-12)


def test_set_num_threads_before_the_first_simulation_and_not_after():
    p = python_ok("""
        import tissue
        assert tissue.set_num_threads(1) == 1
        tissue.hexagonal_strip(8, 4).forces(0.16, 3.7)
        assert tissue.set_num_threads(1) == 1          # its size already: a no-op
        try:
            tissue.set_num_threads(2)
        except tissue.errors.ThreadPoolError as exc:
            print(exc)
    """)
    assert "already has 1 threads and cannot be resized to n=2" in p.stdout
    with pytest.raises(InvalidParameterError):
        tissue.set_num_threads(0)
