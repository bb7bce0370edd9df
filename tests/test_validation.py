"""Bad input is refused with a ValueError subclass whose message names the culprit."""

from __future__ import annotations

import re

import numpy as np
import pytest

import tissue
from tissue import InvalidParameterError, InvalidTissueError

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
