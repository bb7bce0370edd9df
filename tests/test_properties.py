"""Hypothesis: random valid tissues pass the invariant checker and round-trip through
from_polygons; random corruptions of them are refused with InvalidTissueError."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tissue
from conftest import random_tissues


@given(random_tissues())
def test_random_valid_tissues_satisfy_invariants(t):
    t.check()
    pieces, holes = t.topology()
    assert (pieces, holes) == (1, 0)
    assert t.n_vertices - t.n_edges + t.n_cells == pieces - holes
    assert (t.side_counts() >= 3).all() and (t.areas() > 0).all()
    u = tissue.Tissue.from_polygons(t.vertices, t.cells)
    np.testing.assert_array_equal(u.vertices, t.vertices)
    assert [list(c) for c in u.cells] == [list(c) for c in t.cells]


CORRUPTIONS = ("reverse", "duplicate", "drop_to_two", "nan", "out_of_range", "negative", "coincide", "unused")


@given(random_tissues(max_side=5, max_cells=40), st.sampled_from(CORRUPTIONS), st.data())
def test_corrupted_tissues_are_refused(t, how, data):
    v, cells = t.vertices, [list(c) for c in t.cells]
    c = data.draw(st.integers(0, len(cells) - 1))
    if how == "reverse":
        cells[c] = cells[c][::-1]
    elif how == "duplicate":
        cells[c] = cells[c] + [cells[c][0]]
    elif how == "drop_to_two":
        cells[c] = cells[c][:2]
    elif how == "nan":
        v[data.draw(st.integers(0, len(v) - 1)), data.draw(st.integers(0, 1))] = np.nan
    elif how == "out_of_range":
        cells[c][0] = len(v) + data.draw(st.integers(0, 5))
    elif how == "negative":
        cells[c][0] = -1 - data.draw(st.integers(0, 5))
    elif how == "coincide":
        a, b = cells[c][0], cells[c][1]
        v[b] = v[a]
    elif how == "unused":
        v = np.vstack([v, v.max(axis=0) + 10.0])
    with pytest.raises(tissue.InvalidTissueError):
        tissue.Tissue.from_polygons(v, cells)
