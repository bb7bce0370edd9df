"""Per-cell mechanics (issue #23, docs/heterogeneity.md): the energy with hypothesis-random
per-cell parameters on disordered tissues against an independent Python sum, the forces and the
Hessian against finite differences; the model's values per cell give the scalar model bit for
bit; setting and reading them, refusals naming the cell; the values kept through T1s, copies,
states, files (npz, HDF5, VTK) and tyssue's face columns; a tensile test with a soft stripe."""

from __future__ import annotations

import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tissue
from conftest import CHI, KAPPA, perturbed, random_tissues

MODEL = tissue.VertexModel(KAPPA, CHI)
NAMES = tissue.Tissue.CELL_PARAMETERS


@st.composite
def cell_parameters(draw, n: int) -> dict[str, np.ndarray]:
    """Any subset of the four parameters, each an array of n values in plausible ranges."""
    ranges = {"area_stiffness": (0.2, 4.0), "area0": (0.5, 2.0), "kappa": (0.0, 1.0), "chi": (2.5, 5.0)}
    chosen = draw(st.lists(st.sampled_from(NAMES), min_size=1, max_size=4, unique=True))
    return {name: np.array(draw(st.lists(st.floats(*ranges[name]), min_size=n, max_size=n))) for name in chosen}


def independent_energy(t: tissue.Tissue, p: dict[str, np.ndarray]) -> float:
    """sum_i k_i/2 (a_i - a0_i)^2 + kappa_i/2 (p_i - chi_i)^2, each cell's area and perimeter
    from its own polygon (numpy, not the engine)."""
    total = 0.0
    for c, pts in enumerate(t.cell_polygons()):
        nxt = np.roll(pts, -1, axis=0)
        a = 0.5 * float(np.sum(pts[:, 0] * nxt[:, 1] - nxt[:, 0] * pts[:, 1]))
        per = float(np.linalg.norm(nxt - pts, axis=1).sum())
        total += 0.5 * p["area_stiffness"][c] * (a - p["area0"][c]) ** 2
        total += 0.5 * p["kappa"][c] * (per - p["chi"][c]) ** 2
    return total


def fd_forces(t: tissue.Tissue, model: tissue.VertexModel, h: float = 1e-6) -> np.ndarray:
    x0 = t.vertices
    out = np.empty_like(x0)
    for v in range(t.n_vertices):
        for ax in range(2):
            e = []
            for sign in (1, -1):
                x = x0.copy()
                x[v, ax] += sign * h
                t.vertices = x
                e.append(t.energy(model))
            out[v, ax] = -(e[0] - e[1]) / (2 * h)
    t.vertices = x0
    return out


@settings(max_examples=15, deadline=None)
@given(random_tissues(max_side=4, max_cells=20), st.data())
def test_energy_forces_and_hessian_with_random_per_cell_parameters(t, data):
    params = data.draw(cell_parameters(t.n_cells))
    t.set_cell_parameters(**params)
    full = t.cell_parameters(MODEL)
    assert set(full) == set(NAMES)
    for name, values in params.items():
        np.testing.assert_array_equal(full[name], values)
    e = t.energy(MODEL)
    assert e == pytest.approx(independent_energy(t, full), rel=1e-12, abs=1e-12)
    assert t.cell_energies(MODEL).sum() == pytest.approx(e, rel=1e-12, abs=1e-12)
    f = t.forces(MODEL)
    scale = max(np.abs(f).max(), 1e-3)
    assert np.abs(f - fd_forces(t, MODEL)).max() / scale < 1e-5
    # The Hessian against central differences of the forces.
    h = t.hessian(MODEL)
    assert abs(h - h.T).max() == 0.0
    x0 = t.vertices.reshape(-1)
    k = data.draw(st.integers(0, x0.size - 1))
    cols = []
    for sign in (1, -1):
        x = x0.copy()
        x[k] += sign * 1e-6
        t.vertices = x.reshape(-1, 2)
        cols.append(t.forces(MODEL).reshape(-1))
    t.vertices = x0.reshape(-1, 2)
    fd = -(cols[0] - cols[1]) / 2e-6
    assert np.abs(h[:, k].toarray().ravel() - fd).max() / max(abs(h).max(), 1e-3) < 1e-5


def test_stress_eq5_equals_eq6_and_the_virial_with_per_cell_parameters():
    t = perturbed(tissue.voronoi_tissue(30, seed=4), 0.02, 1)
    rng = np.random.default_rng(0)
    t.set_cell_parameters(area_stiffness=rng.uniform(0.5, 2, t.n_cells), chi=rng.uniform(3, 4.5, t.n_cells))
    np.testing.assert_allclose(t.cell_stress(MODEL), t.cell_stress_eq5(MODEL), atol=1e-12)
    a = t.areas()
    np.testing.assert_allclose(t.stress_sum(MODEL), (t.cell_stress(MODEL) * a[:, None, None]).sum(0), atol=1e-12)
    # Eq 6 per cell by hand: k (a - a0) I + kappa p (p - chi) / a M.
    p = t.cell_parameters(MODEL)
    s = t.cell_stress(MODEL)
    tr = s[:, 0, 0] + s[:, 1, 1]
    per = t.perimeters()
    expect = 2 * p["area_stiffness"] * (a - p["area0"]) + p["kappa"] * per * (per - p["chi"]) / a
    np.testing.assert_allclose(tr, expect, atol=1e-12)  # trace M = 1


def test_the_models_values_per_cell_give_the_scalar_model_bit_for_bit():
    plain = perturbed(tissue.hexagonal_strip(10, 5), 0.05, 2)
    per = plain.copy()
    per.set_cell_parameters(area_stiffness=1.0, area0=1.0, kappa=MODEL.kappa, chi=MODEL.chi)
    assert per.own_cell_parameters() and not plain.own_cell_parameters()
    assert plain.energy(MODEL) == per.energy(MODEL)
    for method in ("forces", "cell_stress", "cell_stress_eq5", "stress_sum", "cell_energies"):
        np.testing.assert_array_equal(getattr(plain, method)(MODEL), getattr(per, method)(MODEL))
    np.testing.assert_array_equal(plain.hessian(MODEL).data, per.hessian(MODEL).data)
    for solver in ("fire", "newton"):
        a, b = plain.copy(), per.copy()
        a.relax(MODEL, solver=solver)
        b.relax(MODEL, solver=solver)
        np.testing.assert_array_equal(a.vertices, b.vertices)


def test_setting_reading_and_clearing():
    t = tissue.hexagonal_strip(8, 4)
    n = t.n_cells
    t.set_cell_parameters(chi=3.9)
    p = t.cell_parameters()
    np.testing.assert_array_equal(p["chi"], np.full(n, 3.9))
    assert np.isnan(p["kappa"]).all() and (p["area_stiffness"] == 1).all() and (p["area0"] == 1).all()
    assert (t.cell_parameters(0.3, 3.5)["kappa"] == 0.3).all()
    k = np.linspace(0.5, 2.0, n)
    t.set_cell_parameters(area_stiffness=k)  # chi kept
    np.testing.assert_array_equal(t.cell_parameters()["area_stiffness"], k)
    np.testing.assert_array_equal(t.cell_parameters()["chi"], np.full(n, 3.9))
    # An unset parameter follows the model given.
    assert t.energy(0.1, 3.5) != t.energy(0.2, 3.5)
    t.clear_cell_parameters("chi")
    assert set(t.own_cell_parameters()) == {"area_stiffness"}
    t.clear_cell_parameters()
    assert not t.own_cell_parameters()


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"kappa": -1.0}, "cell 0: kappa must be finite and >= 0"),
        ({"area0": 0.0}, "cell 0: area0 must be finite and > 0"),
        ({"chi": float("nan")}, "cell 0: chi"),
        ({"area_stiffness": [1.0, 2.0]}, "the tissue has"),
        ({"chi": "soft"}, "chi must be a number"),
    ],
)
def test_bad_values_are_refused_naming_the_cell(kw, match):
    t = tissue.hexagonal_strip(8, 4)
    with pytest.raises(tissue.InvalidParameterError, match=match):
        t.set_cell_parameters(**kw)
    bad = np.ones(t.n_cells)
    bad[5] = np.inf
    with pytest.raises(tissue.InvalidParameterError, match="cell 5: area_stiffness"):
        t.set_cell_parameters(chi=3.0, area_stiffness=bad)
    assert not t.own_cell_parameters(), "nothing was set"
    with pytest.raises(ValueError):
        t.set_cell_parameters(kappa=-1.0)


def test_values_are_kept_through_t1s_copies_states_and_files(tmp_path):
    t = perturbed(tissue.hexagonal_patch(5, 4), 0.03, 5)
    rng = np.random.default_rng(3)
    t.set_cell_parameters(kappa=rng.uniform(0, 1, t.n_cells), area0=rng.uniform(0.8, 1.2, t.n_cells))
    own = t.own_cell_parameters()
    bulk = [e for e in range(t.n_edges) if t.classify_edge(e) == "bulk"]
    t.t1(bulk[len(bulk) // 2])
    for name, values in own.items():  # cells keep their indices and their values
        np.testing.assert_array_equal(t.own_cell_parameters()[name], values)
    e = t.energy(MODEL)
    for back in (t.copy(), tissue.Tissue.from_state(t.to_state())):
        assert back.energy(MODEL) == e
    for suffix in (".npz", ".h5"):
        path = tmp_path / f"t{suffix}"
        tissue.save(path, t)
        back = tissue.load(path)
        for name, values in own.items():
            np.testing.assert_array_equal(back.own_cell_parameters()[name], values)
        assert back.energy(MODEL) == pytest.approx(e, rel=1e-12)
    mesh = tissue.io.vtk_mesh(t)
    kappa = np.concatenate(mesh.cell_data["kappa"])
    np.testing.assert_array_equal(kappa, own["kappa"])
    # A tissue of the scalar model writes no parameter field: its files are as before.
    plain = tissue.hexagonal_patch(3, 3)
    tissue.save(tmp_path / "plain.npz", plain)
    assert not any(
        k.startswith("cell_") and k != "cell_offsets" and k != "cell_vertices" and k != "cell_stress"
        for k in np.load(tmp_path / "plain.npz").files
    )


def test_mixed_values_and_tyssue_face_columns_round_trip():
    t = tissue.hexagonal_patch(4, 3)
    chi = np.full(t.n_cells, np.nan)
    chi[::2] = 4.1
    t.set_own_cell_parameters({"chi": chi})
    np.testing.assert_array_equal(t.own_cell_parameters()["chi"], chi)
    ds = t.tyssue_datasets()
    assert "prefered_perimeter" in ds["face"].columns
    sheet = types.SimpleNamespace(vert_df=ds["vert"], edge_df=ds["edge"], face_df=ds["face"])
    back = tissue.Tissue.from_tyssue(sheet)
    np.testing.assert_array_equal(back.own_cell_parameters()["chi"], chi)
    assert back.energy(MODEL) == pytest.approx(t.energy(MODEL), rel=1e-12)


def test_a_soft_stripe_changes_the_tensile_test():
    """A band of cells with larger chi (softer: lower line tension) across a small strip: the
    run goes through the per-cell path, and its stress is lower than the plain strip's."""
    plain = tissue.hexagonal_strip(8, 4)
    soft = plain.copy()
    x = soft.centroids()[:, 0]
    chi = np.where(np.abs(x - x.mean()) < 1.5, 4.0, 3.7)
    soft.set_cell_parameters(chi=chi)
    kw = dict(step=0.01, max_stretch=1.03, snapshot_stretches=())
    a = tissue.uniaxial_stretch(tissue=plain, **kw)
    b = tissue.uniaxial_stretch(tissue=soft, **kw)
    assert (b.curve["stress"][1:] < a.curve["stress"][1:]).all()
    assert b.final.own_cell_parameters()["chi"].tolist() == chi.tolist()
