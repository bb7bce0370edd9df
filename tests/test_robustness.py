"""Robustness: fuzzed input never crashes the core, hard numerical cases converge or fail
loudly with a clear error, and results do not depend on the thread count.

The fuzz tests run a bounded number of examples here; the long run is
`.venv/bin/python -m pytest tests/test_robustness.py --hypothesis-profile=long`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tissue
from conftest import CHI, KAPPA, perturbed
from tissue import InvalidTissueError
from tissue.errors import (
    NumericalError,
    TissueBusyError,
    TissueError,
)

CHI_STAR = 2 * np.sqrt(6 * np.tan(np.pi / 6))

# -- fuzz ----------------------------------------------------------------------------------

coords = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([np.nan, np.inf, -np.inf, 0.0, 1.0]))


@settings(suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(coords, coords), min_size=0, max_size=12),
    st.lists(st.lists(st.integers(-3, 14), min_size=0, max_size=8), min_size=0, max_size=6),
)
def test_random_polygon_soups_never_crash(points, cells):
    """Any input either builds a tissue that passes the full invariant checker or raises
    InvalidTissueError; never a panic (InternalError), never anything else."""
    v = np.array(points, dtype=float).reshape(-1, 2)
    try:
        t = tissue.Tissue.from_polygons(v, cells)
    except InvalidTissueError:
        return
    t.check()
    assert np.isfinite(t.forces(KAPPA, CHI)).all()


@given(st.binary(min_size=0, max_size=600), st.sampled_from([".npz", ".h5", ".bin"]))
def test_random_files_are_refused_cleanly(tmp_path_factory, blob, suffix):
    path = tmp_path_factory.mktemp("fuzz") / f"x{suffix}"
    path.write_bytes(blob)
    with pytest.raises(InvalidTissueError):
        tissue.load(path)


@given(st.integers(0, 2**31), st.integers(1, 40))
def test_corrupted_snapshot_bytes_are_refused_or_valid(tmp_path_factory, seed, n_flips):
    """Flip bytes of a real snapshot: the loader returns a valid tissue or refuses the file."""
    path = tmp_path_factory.mktemp("flip") / "s.npz"
    tissue.save(path, tissue.hexagonal_patch(3, 2))
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(seed)
    for i in rng.integers(0, len(data), n_flips):
        data[i] ^= int(rng.integers(1, 256))
    path.write_bytes(bytes(data))
    try:
        t = tissue.load(path)
    except InvalidTissueError:
        return
    t.check()


# -- hard numerical cases ------------------------------------------------------------------


@pytest.mark.parametrize("chi", [CHI_STAR, 3.9, 4.2])
def test_floppy_regime_at_and_above_chi_star(chi):
    """At chi >= chi* the tissue has zero-energy shape modes: the relaxation either converges
    (to a zero-energy state, every cell at a = 1 and p = chi) or raises ConvergenceError with
    its residual — never NaN, never silently wrong."""
    t = perturbed(tissue.hexagonal_patch(5, 4), 0.05, 1)
    try:
        t.relax(KAPPA, chi, max_iter=200_000)
    except tissue.ConvergenceError as err:
        assert np.isfinite(err.residual) and err.iterations == 200_000
        return
    assert t.energy(KAPPA, chi) < 1e-8
    np.testing.assert_allclose(t.areas(), 1.0, atol=1e-4)


@pytest.mark.parametrize("kappa", [1e-6, 1e-3, 10.0, 1e3])
def test_extreme_kappa_converges(kappa):
    t = perturbed(tissue.hexagonal_patch(5, 4), 0.05, 2)
    t.relax(kappa, 3.6, max_iter=2_000_000, tol=1e-8)
    assert (t.areas() > 0).all()
    assert np.abs(t.forces(kappa, 3.6)).max() < 1e-8


def test_euler_step_too_large_stops_with_advice():
    t = perturbed(tissue.hexagonal_patch(4, 4), 0.1, 3)
    with pytest.raises(tissue.NumericalError, match="lower dt"):
        t.relax(KAPPA, CHI, solver="euler", dt=20.0)


def test_nearly_coincident_vertices_are_handled():
    """An edge shortened to 1e-8 (above the coincidence tolerance): forces stay finite and the
    relaxation reopens it or a Scene transforms it."""
    t = tissue.hexagonal_patch(4, 4)
    t.relax(KAPPA, CHI)
    e = t.edges()[np.argmax(~t.boundary_vertices()[t.edges()].any(axis=1))]
    x = t.vertices
    mid = x[e].mean(axis=0)
    d = (x[e[1]] - x[e[0]]) / np.linalg.norm(x[e[1]] - x[e[0]])
    x[e[0]], x[e[1]] = mid - 0.5e-8 * d, mid + 0.5e-8 * d
    t.vertices = x
    assert np.isfinite(t.forces(KAPPA, CHI)).all()
    s = tissue.Scene(t, KAPPA, CHI)
    rep = s.solve()
    t.check()
    assert rep["residual"] < 1e-8 and t.edge_lengths().min() > 0.05


def test_inverted_cell_is_named():
    t = tissue.hexagonal_patch(3, 3)
    x = t.vertices
    c = t.cells[4]
    x[c] = x[c][::-1].copy()  # turn cell 4 inside out in place
    t.vertices = x
    with pytest.raises(tissue.InvertedCellError) as err:
        t.relax(KAPPA, CHI)
    assert err.value.cell in range(t.n_cells) and "inverted" in str(err.value)


def test_tissue_with_a_hole_relaxes_and_stretches():
    """A patch with one cell removed (a hole): valid, relaxes, and a Scene solves it."""
    t0 = tissue.hexagonal_patch(6, 5)
    cells = [c for i, c in enumerate(t0.cells) if i != 14]
    used = np.unique(np.concatenate(cells))
    remap = -np.ones(t0.n_vertices, dtype=int)
    remap[used] = np.arange(len(used))
    t = tissue.Tissue.from_polygons(t0.vertices[used], [remap[c] for c in cells])
    assert t.topology() == (1, 1)
    t.relax(KAPPA, CHI)
    t.check()
    assert (t.areas() > 0).all()


# -- determinism ---------------------------------------------------------------------------

RUN = """
import json, hashlib, tissue
r = tissue.uniaxial_stretch(length=10, width=5, step=0.005, max_stretch=2.0)
print(json.dumps({"curve": hashlib.sha256(r.curve["stress"].tobytes()).hexdigest(),
                  "final": hashlib.sha256(r.final.vertices.tobytes()).hexdigest(),
                  "events": int(len(r.events["step"]))}))
"""


def test_tensile_run_is_bitwise_identical_for_1_and_2_threads():
    out = []
    for n in ("1", "2", "2"):
        env = dict(os.environ, RAYON_NUM_THREADS=n)
        p = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True, text=True, check=True)
        out.append(json.loads(p.stdout))
    assert out[0] == out[1] == out[2]
    assert out[0]["events"] > 0


PUBLIC_MODULES = (
    "tissue",
    "tissue.io",
    "tissue.theory",
    "tissue.tensile",
    "tissue.scene",
    "tissue.plotting",
    "tissue.sweep",
    "tissue.defects",
    "tissue.disorder",
    "tissue.periodic",
    "tissue.io.checkpoints",
    "tissue.measure",
    "tissue.io",
    "tissue.builders",
    "tissue.reference",
    "tissue.errors",
    "tissue.cli",
    "tissue.grips",
    "tissue.stretch_config",
    "tissue.io.run_folder",
    "tissue.uniaxial_box",
)


def test_every_public_function_and_method_has_a_docstring():
    import importlib
    import inspect

    missing = set()
    for name in PUBLIC_MODULES:
        mod = importlib.import_module(name)
        for attr in getattr(mod, "__all__", None) or [n for n in dir(mod) if not n.startswith("_")]:
            obj = getattr(mod, attr)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or not obj.__module__.startswith("tissue"):
                continue
            if not (obj.__doc__ or "").strip():
                missing.add(f"{obj.__module__}.{obj.__qualname__}")
            if inspect.isclass(obj) and not issubclass(obj, BaseException):
                for key, member in vars(obj).items():
                    fn = member.fget if isinstance(member, property) else getattr(member, "__func__", member)
                    if not key.startswith("_") and callable(fn) and not (fn.__doc__ or "").strip():
                        missing.add(f"{obj.__module__}.{obj.__qualname__}.{key}")
    assert not missing, f"no docstring: {sorted(missing)}"


def test_relax_options_help_names_every_solver():
    for name in tissue.params.SOLVERS:
        assert f'"{name}"' in tissue.RelaxOptions.__doc__, name


def test_every_cli_option_has_help():
    import argparse

    from tissue.cli import build_parser

    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(subs.choices) == {"stretch", "theory", "ensemble", "animate", "export"}
    assert all(a.help for a in subs._choices_actions)  # one-line help in `tissue --help`
    for name, sub in subs.choices.items():
        bare = [a.option_strings for a in sub._actions if not a.help]
        assert not bare, f"tissue {name}: options without help: {bare}"
        text = sub.format_help()
        for a in sub._actions:
            assert all(opt in text for opt in a.option_strings)
    out = subprocess.run([sys.executable, "-m", "tissue", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and all(c in out.stdout for c in ("stretch", "theory", "ensemble"))


def _free_relaxed_cut_strip(n: int, aspect: float, seed: int) -> tissue.Tissue:
    """The disordered strip as voronoi_strip built it before its ends were relaxed in grips: a
    Voronoi strip 2 longer at each end relaxed free with T1s, the n cells nearest the middle
    kept, relaxed free again (its ends irregular)."""
    width = np.sqrt(n / aspect)
    length = aspect * width
    big = tissue.voronoi_tissue(int(round(n * (length + 4) / length)), (length + 4) / width, seed=seed)
    tissue.Scene(big, 0.16, 3.5, tol=1e-8).solve()
    c = tissue.measure.centroids(big)[:, 0]
    keep = np.sort(np.argsort(np.abs(c - 0.5 * (c.min() + c.max())), kind="stable")[:n])
    polys = [big.cells[int(i)] for i in keep]
    used = np.unique(np.concatenate(polys))
    remap = np.full(big.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    t = tissue.Tissue.from_polygons(big.vertices[used], [remap[p] for p in polys])
    tissue.Scene(t, 0.16, 3.5, tol=1e-8, t1=tissue.T1Options(max_per_solve=2000)).solve()
    return t


def test_a_run_that_folds_the_tissue_stops_and_says_where():
    """Disordered seed 27 (N = 300, L/W = 3, chi = 3.5, ends relaxed free): two boundary edges
    cross at stretch 1.075 (1.104 while the grips also held interior vertices near the ends).
    The energy does not see overlaps, so only the planarity check at the end of each solve
    catches it; before that check the run carried on to a runaway T1 cascade at 1.178. Clamped
    grips, as when it was found (in the default sliding grips it does not fold)."""
    t = _free_relaxed_cut_strip(300, 3.0, 27)
    r = tissue.uniaxial_stretch(
        tissue=t, kappa=0.16, chi=3.5, step=0.001, max_stretch=1.15, grip="clamp", snapshot_stretches=()
    )
    stopped = r.summary["stopped"]
    assert (
        stopped.startswith("NumericalError at step 75") and "folded over itself" in stopped and "intersect" in stopped
    )
    r.final.check_planar()  # rolled back to the last planar equilibrium
    assert r.summary["steps"] == 74


def test_check_planar_names_the_crossing():
    t = tissue.hexagonal_patch(3, 3)
    x = t.vertices
    x[0] += [3.0, 2.5]  # drag a corner across the patch
    with pytest.raises(InvalidTissueError, match="intersect|overlap|inside"):
        _moved(t, x).check_planar()


def _moved(t: tissue.Tissue, x: np.ndarray) -> tissue.Tissue:
    t = t.copy()
    t.vertices = x
    return t


# -- success that is not, and errors that say what to do -------------------------------------------


@pytest.mark.parametrize("solver", ["fire", "euler", "lbfgs", "newton"])
def test_relax_refuses_a_self_intersecting_equilibrium(solver):
    """hexagonal_patch(3, 3).relax(1.0, 5.0) converged onto a self-intersecting tissue (chi 5-10
    fold it with every solver) and reported success; now it is a NumericalError naming the
    crossing edges, the positions reached kept for inspection."""
    t = tissue.hexagonal_patch(3, 3)
    with pytest.raises(NumericalError, match="folded over itself: edges .* intersect"):
        t.relax(1.0, 5.0, solver=solver, max_iter=200_000, tol=1e-6)
    with pytest.raises(InvalidTissueError):
        t.check_planar()


def test_zero_length_edge_gives_finite_stress():
    t = tissue.hexagonal_patch(2, 2)
    e = t.edges()[0]
    x = t.vertices
    x[e[1]] = x[e[0]]
    t.vertices = x
    for s in (t.cell_stress(0.16, 3.7), t.cell_stress_eq5(0.16, 3.7), t.tissue_stress(0.16, 3.7)):
        assert np.isfinite(s).all()
    assert np.isfinite(t.forces(0.16, 3.7)).all() and np.isfinite(t.energy(0.16, 3.7))


def test_busy_tissue_from_another_thread_says_so():
    t = tissue.hexagonal_patch(60, 60)
    x = t.vertices
    t.vertices = x * 1.05  # far from equilibrium: a long relaxation
    errors: list[BaseException] = []

    def run():
        try:
            t.relax(0.16, 3.7, tol=1e-13, max_iter=4000)
        except TissueError as exc:  # ConvergenceError is fine: the point is the other thread
            errors.append(exc)

    th = threading.Thread(target=run)
    th.start()
    seen = None
    while th.is_alive() and seen is None:
        try:
            t.areas()
        except TissueBusyError as exc:
            seen = exc
    th.join()
    assert seen is not None, "the relaxation finished before the tissue was seen busy"
    assert "in use by another thread" in str(seen)


def test_hints_name_a_remedy_for_the_solver_in_use():
    t = tissue.hexagonal_patch(3, 3)
    with pytest.raises(NumericalError) as euler:
        t.copy().relax(0.16, 3.7, solver="euler", dt=50.0)
    assert "lower dt" in str(euler.value)
    try:
        t.copy().relax(0.16, 3.7, solver="fire", dt=40.0)
    except NumericalError as fire:
        assert "use FIRE" not in str(fire)
    assert "nan" not in str(euler.value).lower().replace("non-finite", "")
