"""Bad input is refused with a ValueError subclass whose message names the culprit."""

from __future__ import annotations

import re

import numpy as np
import pytest

import tissue
from conftest import python_child
from tissue import InvalidParameterError, InvalidTissueError, _core
from tissue._validate import available_memory
from tissue.errors import TissueError

SQUARE = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
# Two unit squares side by side: vertices 0-5, cells ccw.
TWO = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]], dtype=float)
TWO_CELLS = [[0, 1, 4, 5], [1, 2, 3, 4]]


def test_valid_inputs_build():
    t = tissue.Tissue.from_polygons(TWO, TWO_CELLS)
    t.check()
    assert (t.n_vertices, t.n_edges, t.n_cells) == (6, 7, 2)
    assert [list(c) for c in t.cells] == TWO_CELLS
    np.testing.assert_array_equal(t.vertices, TWO)


BAD = {
    "nan coordinate": (np.array([[0, 0], [1, np.nan], [1, 1], [0, 1.0]]), [[0, 1, 2, 3]], "non-finite"),
    "inf coordinate": (np.array([[0, 0], [np.inf, 0], [1, 1], [0, 1.0]]), [[0, 1, 2, 3]], "non-finite"),
    "wrong shape": (np.zeros((4, 3)), [[0, 1, 2]], "shape (V, 2)"),
    "1-d vertices": (np.zeros(8), [[0, 1, 2]], "shape (V, 2)"),
    "string dtype": (np.array([["a", "b"]] * 4), [[0, 1, 2]], "real numbers"),
    "complex dtype": (SQUARE.astype(complex), [[0, 1, 2, 3]], "real numbers"),
    "ragged vertices": ([[0, 0], [1]], [[0, 1]], "could not be read"),
    "too few vertices in cell": (SQUARE, [[0, 1]], "at least 3"),
    "index out of range": (SQUARE, [[0, 1, 7]], "out of range"),
    "negative index": (SQUARE, [[0, 1, -1]], "negative"),
    "repeated index": (SQUARE, [[0, 1, 2, 1]], "more than once"),
    "float indices": (SQUARE, [[0.0, 1.0, 2.0]], "non-integer"),
    "clockwise cell": (SQUARE, [[0, 3, 2, 1]], "clockwise"),
    "self-intersecting cell": (SQUARE, [[0, 2, 1, 3]], "intersect"),
    "coincident vertices": (
        np.array([[0, 0], [1, 0], [1, 1], [0, 1], [1, 1]], dtype=float),
        [[0, 1, 2, 3], [1, 4, 3]],
        "coincide",
    ),
    "unused vertex": (np.vstack([SQUARE, [[5, 5]]]), [[0, 1, 2, 3]], "belongs to no cell"),
    "edge used twice in one direction": (TWO, [[0, 1, 4, 5], [0, 1, 4, 5]], "used twice"),
    "overlapping cells": (
        np.array([[0, 0], [2, 0], [2, 2], [0, 2], [1, 1], [3, 1], [3, 3], [1, 3]], dtype=float),
        [[0, 1, 2, 3], [4, 5, 6, 7]],
        "intersect",
    ),
    "nested cell": (
        np.array([[0, 0], [4, 0], [4, 4], [0, 4], [1, 1], [2, 1], [2, 2]], dtype=float),
        [[0, 1, 2, 3], [4, 5, 6]],
        "inside",
    ),
    "no cells": (SQUARE, [], "no cells"),
    "cells not a list": (SQUARE, 5, "sequence"),
    "pinch point": (
        np.array([[0, 0], [1, 0], [1, 1], [2, 1], [2, 2], [1, 2], [0, 1]], dtype=float),
        [[0, 1, 2, 6], [2, 3, 4, 5]],
        "pinch",
    ),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_bad_tissue_is_refused_with_a_clear_message(case):
    vertices, cells, words = BAD[case]
    with pytest.raises(InvalidTissueError, match=re.escape(words)) as err:
        tissue.Tissue.from_polygons(vertices, cells)
    assert isinstance(err.value, ValueError)


def test_a_fivefold_vertex_is_refused():
    # Five triangles meeting at the centre vertex 0 (a four-fold vertex is a valid tissue).
    ang = 2 * np.pi * np.arange(5) / 5
    v = np.vstack([[0.0, 0.0], np.c_[np.cos(ang), np.sin(ang)]])
    cells = [[0, 1 + k, 1 + (k + 1) % 5] for k in range(5)]
    with pytest.raises(InvalidTissueError, match="vertex 0 joins 5 edges"):
        tissue.Tissue.from_polygons(v, cells)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(kappa=float("nan"), chi=3.7), "kappa"),
        (dict(kappa=-0.1, chi=3.7), "kappa"),
        (dict(kappa=0.16, chi=float("inf")), "chi"),
        (dict(kappa=0.16, chi=-1), "chi"),
        (dict(kappa="a", chi=3.7), "kappa"),
    ],
)
def test_bad_parameters_are_refused(kwargs, words):
    t = tissue.hexagonal_patch(2, 2)
    for method in (t.energy, t.forces, t.cell_stress, t.relax):
        with pytest.raises(InvalidParameterError, match=words):
            method(**kwargs)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(solver="gauss-seidel"), "solver"),
        (dict(tol=0), "tol"),
        (dict(tol=-1), "tol"),
        (dict(dt=-0.1), "dt"),
        (dict(max_iter=0), "max_iter"),
        (dict(fixed=np.zeros((3, 2), dtype=bool)), "fixed"),
        (dict(fixed=np.zeros((16, 2))), "fixed"),
    ],
)
def test_bad_solver_options_are_refused(kwargs, words):
    t = tissue.hexagonal_patch(2, 2)
    with pytest.raises(InvalidParameterError, match=words):
        t.relax(0.16, 3.7, **kwargs)


@pytest.mark.parametrize("args", [(0, 3), (3, -1), (2.5, 2), (True, 2)])
def test_bad_builder_sizes(args):
    with pytest.raises(InvalidParameterError):
        tissue.hexagonal_patch(*args)


@pytest.mark.parametrize("args", [(0, 3), (float("nan"), 3), (10, -1)])
def test_bad_strip_sizes(args):
    with pytest.raises(InvalidParameterError):
        tissue.hexagonal_strip(*args)


def test_setting_bad_vertices_is_refused():
    t = tissue.hexagonal_patch(2, 2)
    with pytest.raises(InvalidTissueError):
        t.vertices = np.zeros((3, 2))
    with pytest.raises(InvalidTissueError):
        t.vertices = np.full((t.n_vertices, 2), np.nan)


# -- large requests: refused before allocating, never an abort (issue #14) -------------------------


def test_huge_patch_is_refused_not_aborted():
    """hexagonal_patch(100000, 100000) used to abort the interpreter (SIGABRT, 240 GB)."""
    r = python_child("""
        import tissue
        try:
            tissue.hexagonal_patch(100000, 100000)
        except tissue.InvalidParameterError as exc:
            print("refused:", exc)
    """)
    assert r.returncode == 0, r.stderr
    assert "refused:" in r.stdout and "100000 x 100000" in r.stdout


@pytest.mark.parametrize(
    "build",
    [
        lambda: tissue.hexagonal_periodic(2**32, 2**32),
        lambda: tissue.hexagonal_periodic_rotated(2**32, 2**32),
        lambda: tissue.hexagonal_patch(2**70, 1),
        lambda: tissue.hexagonal_patch(2**33, 2**33),
        lambda: tissue.hexagonal_strip(2**32 * 1.87, 2**32 * 1.24),
        lambda: tissue.hexagonal_strip(1e300, 1.0),
    ],
)
def test_sizes_that_wrap_are_refused(build):
    with pytest.raises(InvalidParameterError, match="too large|would need"):
        build()


def test_a_request_beyond_available_memory_names_what_it_needs():
    cols = rows = 7000  # 4.9e7 cells, under the cap: ~44 GB
    free = available_memory()
    if free is None or free > cols * rows * _core.BYTES_PER_CELL:
        pytest.skip("this machine has the memory for it")
    with pytest.raises(InvalidParameterError, match=r"would need about .* GiB .* available"):
        tissue.hexagonal_patch(cols, rows)


def test_overflowing_cells_are_refused():
    square = [[0, 1, 2, 3]]
    for scale in (1e155, 1e101):
        v = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float) * scale
        with pytest.raises(InvalidTissueError, match="too large|beyond"):
            tissue.Tissue.from_polygons(v, square)
    v = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float) * 1e40  # large but finite energy
    assert np.isfinite(tissue.Tissue.from_polygons(v, square).energy(0.16, 3.7))


# -- validation stays near-linear far from the origin ----------------------------------------------


def test_coincident_vertices_are_found_far_from_the_origin():
    t = tissue.hexagonal_patch(3, 3)
    for offset in (1e11, 1e14, -3e12):
        v = t.vertices + offset
        tissue.Tissue.from_polygons(v, t.cells)  # valid, and not quadratic (Rust test: bin sizes)
        v[5] = v[4]  # coincident far from the origin: found (the hash used to saturate)
        with pytest.raises(InvalidTissueError):
            tissue.Tissue.from_polygons(v, t.cells)


def test_far_apart_pieces_are_validated():
    a = tissue.hexagonal_patch(4, 4)
    v, cells = a.vertices, a.cells
    both = tissue.Tissue.from_polygons(np.vstack([v, v + 1e11]), [*cells, *[c + len(v) for c in cells]])
    assert both.topology() == (2, 0)
    w = np.vstack([v, v + 1e11])
    far = next(c for c in cells if 3 not in c)
    w[len(v) + 3] = w[len(v) + far].mean(axis=0)  # a vertex moved into another cell of the far piece
    with pytest.raises(InvalidTissueError):
        tissue.Tissue.from_polygons(w, [*cells, *[c + len(v) for c in cells]])


# -- unclear or missing errors: each a TissueError naming the argument -----------------------------


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda t: t.t1(2**70), "edge"),
        (lambda t: t.t1(-1), "edge"),
        (lambda t: t.t1(10**6), "out of range"),
        (lambda t: t.classify_edge(0, fixed=[10**6]), "fixed entry 1000000 out of range"),
        (lambda t: t.t1(0, fixed=[2**70]), "fixed"),
        (lambda t: t.t1(0, fixed=[-3]), "fixed"),
        (lambda t: t.relax(0.16, 3.7, max_iter=2**70), "max_iter"),
        (lambda t: t.relax(0.16, 3.7, max_iter=1.5), "max_iter"),
        (lambda t: t.relax(0.16, 3.7, max_iter=True), "max_iter"),
        (lambda t: t.relax(0.16, 3.7, max_iter=-1), "max_iter"),
        (
            lambda t: t.relax(0.16, 3.7, fixed=np.ma.masked_array(np.zeros((t.n_vertices, 2), bool), mask=True)),
            "masked",
        ),
        (lambda t: tissue.Scene(t, 0.16, 3.7).solve(step=2**70), "step"),
        (lambda t: tissue.Scene(t, 0.16, 3.7).set_group("g", [t.n_vertices]), "out of range"),
    ],
)
def test_bad_arguments_are_tissue_errors(call, match):
    t = tissue.hexagonal_patch(3, 3)
    with pytest.raises(TissueError, match=match):
        call(t)


@pytest.mark.parametrize(
    "make",
    [
        lambda: tissue.RelaxOptions(max_iter=True),
        lambda: tissue.RelaxOptions(max_iter=2.0),
        lambda: tissue.RelaxOptions(max_iter=2**64),
        lambda: tissue.T1Options(max_per_solve=False),
        lambda: tissue.BoxOptions(max_iter=2**70),
    ],
)
def test_count_options_refuse_bools_floats_and_overflow(make):
    with pytest.raises(InvalidParameterError):
        make()


def test_nan_displacement_is_refused():
    t = tissue.hexagonal_patch(3, 3)
    s = tissue.Scene(t, 0.16, 3.7)
    s.set_group("g", [0, 1])
    for dx, dy in ((np.nan, 0.0), (0.0, np.inf)):
        with pytest.raises(InvalidParameterError, match="finite"):
            s.move_group("g", dx, dy)


def test_masked_vertices_are_refused():
    t = tissue.hexagonal_patch(2, 2)
    v = np.ma.masked_array(t.vertices, mask=np.zeros_like(t.vertices, bool))
    v.mask[0, 0] = True
    with pytest.raises(InvalidTissueError, match="masked"):
        tissue.Tissue.from_polygons(v, t.cells)
    with pytest.raises(InvalidTissueError, match="masked"):
        t.vertices = v


def test_huge_image_shifts_are_refused():
    t = tissue.hexagonal_periodic(2, 2)
    v, cells = t.vertices, t.cells
    images = [np.zeros((len(c), 2), np.int64) for c in cells]
    images[0][0] = (2**40, 0)
    with pytest.raises(InvalidTissueError, match="image"):
        tissue.from_periodic_polygons(v, cells, images, t.periodic_box())


# -- typos: answered with the nearest valid name ---------------------------------------------------


@pytest.mark.parametrize(
    "call, nearest",
    [
        (lambda: tissue.uniaxial_stretch(lenght=8), "'length'"),
        (lambda: tissue.uniaxial_stretch(progres=True), "'progress'"),
        (lambda: tissue.Scene(tissue.hexagonal_strip(4, 2), 0.16, 3.7, tole=1e-8), "'tol'"),
        (lambda: tissue.Scene(tissue.hexagonal_strip(4, 2), 0.16, 3.7, d_T=0.1), "'d_t'"),
        (lambda: tissue.hexagonal_strip(4, 2).relax(0.16, 3.7, solvr="fire"), "'solver'"),
        (
            lambda: tissue.RelaxOptions(max_iters=10) if False else tissue.params.relax_options(max_iters=10),
            "'max_iter'",
        ),
        (lambda: tissue.tensile.stretch_run({"lenght": 8}), "'length'"),
        (lambda: tissue.disorder.sample_run({"n_cell": 8}), "'n_cells'"),
        (lambda: tissue.periodic_uniaxial(col=4), "'cols'"),
    ],
)
def test_an_unknown_keyword_names_the_nearest_valid_one(call, nearest):
    with pytest.raises(InvalidParameterError, match=f"unknown .*did you mean {nearest}"):
        call()


def test_an_unknown_keyword_far_from_any_lists_the_valid_ones():
    with pytest.raises(InvalidParameterError, match="the valid ones are .*solver.*tol"):
        tissue.hexagonal_strip(4, 2).relax(0.16, 3.7, zzz=1)
