"""Tissue builders: regular hexagonal strips and patches, disordered Voronoi tissues, and
periodic tissues (hexagonal lattices on a box, or any polygons with corner images).

Every builder returns cells of unit mean area (A0 = 1) before relaxation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import Voronoi

from . import _core
from ._tissue import Tissue
from ._validate import (
    as_cells,
    as_vertices,
    check_lattice_memory,
    check_parameter,
    checked_keywords,
    int_at_least,
    positive_int,
)
from .errors import InvalidParameterError, InvalidTissueError


@checked_keywords
def hexagonal_strip(length: float = 30.0, width: float = 10.0) -> Tissue:
    """A strip of unit-area regular hexagons, ``length`` along the load axis x and ``width``
    along y (sqrt(A0)), oriented as in the paper: two edges of every cell perpendicular to x.
    It holds round(length / (sqrt(3) d)) cells per row and round(width / (1.5 d)) rows, d the
    unit hexagon's edge; odd rows are shifted by half a cell in +x."""
    length = check_parameter("length", length, positive=True, allow_zero=False)
    width = check_parameter("width", width, positive=True, allow_zero=False)
    check_lattice_memory("strip", *_core.strip_shape(length, width))
    return Tissue(_core.Tissue.hexagonal_strip(length, width))


@checked_keywords
def hexagonal_patch(cols: int, rows: int) -> Tissue:
    """A ``cols`` x ``rows`` patch of unit-area regular hexagons (same orientation as the strip)."""
    cols, rows = positive_int("cols", cols), positive_int("rows", rows)
    check_lattice_memory("hexagonal patch", cols, rows)
    return Tissue(_core.Tissue.hexagonal_patch(cols, rows))


@checked_keywords
def voronoi_tissue(n_cells: int, aspect: float = 1.0, seed: int = 0, lloyd: int = 0) -> Tissue:
    """A disordered tissue: the Voronoi tessellation of ``n_cells`` uniform random seeds in an
    L x W rectangle with L / W = ``aspect`` and L W = n_cells (mean cell area 1), clipped
    exactly to the rectangle by mirroring the seeds across its sides. ``lloyd`` Lloyd iterations
    (seeds moved to their cells' centroids) make the tissue more regular. Reproducible from
    ``seed``."""
    n = positive_int("n_cells", n_cells)
    if n < 2:
        raise InvalidParameterError("n_cells must be >= 2 for a Voronoi tissue")
    aspect = check_parameter("aspect", aspect, positive=True, allow_zero=False)
    lloyd = int_at_least("lloyd", lloyd, 0)
    seed = int_at_least("seed", seed, 0)
    width = float(np.sqrt(n / aspect))
    length = aspect * width
    rng = np.random.default_rng(seed)
    seeds = rng.random((n, 2)) * [length, width]
    for it in range(lloyd + 1):
        mirrored = np.concatenate(
            [
                seeds,
                np.c_[-seeds[:, 0], seeds[:, 1]],
                np.c_[2 * length - seeds[:, 0], seeds[:, 1]],
                np.c_[seeds[:, 0], -seeds[:, 1]],
                np.c_[seeds[:, 0], 2 * width - seeds[:, 1]],
            ]
        )
        vor = Voronoi(mirrored)
        polys = []
        for i in range(n):
            region = [v for v in vor.regions[vor.point_region[i]] if v >= 0]
            pts = vor.vertices[region]
            order = np.argsort(np.arctan2(pts[:, 1] - seeds[i, 1], pts[:, 0] - seeds[i, 0]))
            polys.append(np.asarray(region)[order])
        if it < lloyd:
            seeds = np.array([_centroid(vor.vertices[p]) for p in polys])
    used = np.unique(np.concatenate(polys))
    # Snap onto the rectangle: mirrored Voronoi puts boundary vertices on it up to round-off.
    verts = vor.vertices[used].copy()
    verts[:, 0] = np.clip(verts[:, 0], 0.0, length)
    verts[:, 1] = np.clip(verts[:, 1], 0.0, width)
    remap = np.full(len(vor.vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Tissue.from_polygons(verts, [remap[p] for p in polys])


def _centroid(pts: np.ndarray) -> np.ndarray:
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = cross.sum() / 2
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * a)


# ------------------------------------------------------------------------- periodic tissues


def from_periodic_polygons(vertices: Any, cells: Any, images: Any, box: tuple[float, float]) -> Tissue:
    """A periodic tissue on the box (Lx, Ly): corner j of cell c is vertex ``cells[c][j]`` in
    image ``images[c][j]`` (two integers), i.e. at vertices[v] + image * (Lx, Ly), and each
    cell's unwrapped corners run counterclockwise. Raises InvalidTissueError unless the cells
    tile the torus exactly once (every edge shared by two cells with opposite shifts, positive
    areas summing to Lx Ly, corners summing to 2 pi around every vertex)."""
    cells = as_cells(cells)
    try:
        imgs = [[(int(a), int(b)) for a, b in np.asarray(img, dtype=np.int64).reshape(-1, 2)] for img in images]
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidTissueError(f"images must be lists of integer pairs, one per cell corner: {exc}") from None
    # The core stores image shifts as 32-bit integers; a tissue spans a few boxes at most.
    for c, img in enumerate(imgs):
        for shift in img:
            if max(abs(shift[0]), abs(shift[1])) > 2**20:
                raise InvalidTissueError(
                    f"cell {c} has corner image {shift}: image shifts must be within +-{2**20} boxes"
                )
    try:
        lx, ly = (float(x) for x in box)
    except (TypeError, ValueError):
        raise InvalidTissueError(f"box must be a pair (Lx, Ly), got {box!r}") from None
    return Tissue(_core.Tissue.from_periodic_polygons(as_vertices(vertices), cells, imgs, (lx, ly)))


@checked_keywords
def hexagonal_periodic(cols: int = 4, rows: int = 4) -> Tissue:
    """A periodic ``cols`` x ``rows`` lattice of unit-area regular hexagons in the paper's
    orientation (two edges of every cell perpendicular to x, odd rows shifted by half a cell),
    on the box (cols sqrt(3) d, rows 1.5 d), d the unit hexagon's edge. ``rows`` must be even,
    ``cols`` >= 2."""
    cols = int_at_least("cols", cols, 2)
    rows = int_at_least("rows", rows, 2, even=True)
    check_lattice_memory("periodic lattice", cols, rows)
    return Tissue(_core.Tissue.hexagonal_periodic(cols, rows))


@checked_keywords
def hexagonal_periodic_rotated(cols: int = 6, rows: int = 2) -> Tissue:
    """The same lattice turned by 90 degrees, two edges of every cell *parallel* to x (the
    rearranged, armchair-along-x lattice of Sec 4.1.3): ``cols`` columns along x (even),
    ``rows`` >= 2 cells per column, box (cols 1.5 d, rows sqrt(3) d)."""
    cols = int_at_least("cols", cols, 2, even=True)
    rows = int_at_least("rows", rows, 2)
    check_lattice_memory("rotated periodic lattice", cols, rows)
    return Tissue(_core.Tissue.hexagonal_periodic_rotated(cols, rows))
