"""Other libraries' tissues: shapely polygons and tyssue tables, in and out."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import tissue
from tissue.errors import InvalidTissueError


def test_shapely_round_trip_merges_nearby_corners():
    pytest.importorskip("shapely")
    from shapely.geometry import Polygon

    t = tissue.voronoi_tissue(30, 2.0, seed=3)
    rng = np.random.default_rng(0)
    # Each polygon on its own, corners jittered by 1e-10: no two cells share a corner exactly.
    polys = [Polygon(p + rng.uniform(-1e-10, 1e-10, p.shape)) for p in t.cell_polygons()]
    back = tissue.Tissue.from_shapely(polys, merge_tol=1e-8)
    assert (back.n_vertices, back.n_cells, back.n_edges) == (t.n_vertices, t.n_cells, t.n_edges)
    assert np.allclose(back.areas(), t.areas(), atol=1e-8)
    assert np.allclose([p.area for p in back.to_shapely()], back.areas())
    with pytest.raises(InvalidTissueError):  # without merging, the jittered corners overlap or coincide
        tissue.Tissue.from_shapely(polys, merge_tol=0)


def test_shapely_t_junction_is_inserted_and_holes_refused():
    pytest.importorskip("shapely")
    from shapely.geometry import Polygon, box

    # The unit square's corner (1, 1) lies on the side x = 1 of the 1 x 2 rectangle beside it.
    t = tissue.Tissue.from_shapely([box(0, 0, 1, 1), Polygon([(1, 0), (2, 0), (2, 2), (1, 2)][::-1])], merge_tol=1e-9)
    assert t.n_vertices == 7 and np.allclose(t.areas(), [1.0, 2.0]) and t.side_counts().tolist() == [4, 5]
    t.check()
    with pytest.raises(InvalidTissueError, match="hole"):
        tissue.Tissue.from_shapely([box(0, 0, 3, 3).difference(box(1, 1, 2, 2))])


def test_tyssue_tables_round_trip_without_tyssue():
    pytest.importorskip("pandas")
    t = tissue.voronoi_tissue(25, 2.0, seed=5)
    d = t.tyssue_datasets()
    back = tissue.Tissue.from_tyssue(SimpleNamespace(vert_df=d["vert"], edge_df=d["edge"], face_df=d["face"]))
    assert np.array_equal(back.vertices, t.vertices)
    assert [c.tolist() for c in back.cells] == [c.tolist() for c in t.cells]
    # Edges listed clockwise and shuffled: chained and reoriented all the same.
    e = d["edge"].rename(columns={"srce": "trgt", "trgt": "srce"}).sample(frac=1.0, random_state=0)
    back = tissue.Tissue.from_tyssue(SimpleNamespace(vert_df=d["vert"], edge_df=e, face_df=d["face"]))
    assert np.allclose(back.areas(), t.areas())


def test_tyssue_sheet_round_trip():
    pytest.importorskip("tyssue")  # needs CGAL to build: tested where it is installed
    t = tissue.voronoi_tissue(25, 2.0, seed=5)
    sheet = t.to_tyssue()
    assert np.allclose(sheet.face_df["area"].to_numpy(), t.areas())
    back = tissue.Tissue.from_tyssue(sheet)
    assert np.allclose(back.areas(), t.areas()) and back.n_vertices == t.n_vertices
