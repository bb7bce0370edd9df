"""Measurements on a tissue shared by the experiments: cell centroids, widths and local
stretch, neighbours and edge-cell adjacency, interior cells and defect statistics, and the
topological counts of periodic lattices.

Units: lengths in sqrt(A0), areas in A0. Cell indices are those of ``t.cells`` (stable across
T1s; they change only when a rupture or merge removes a cell).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ._tissue import Tissue
from .errors import InvalidParameterError

__all__ = [
    "centroids",
    "local_stretch",
    "width_profile",
    "median3",
    "strip_outline",
    "neck_mode",
    "localization_symmetry",
    "cell_width",
    "cell_length",
    "mean_width",
    "interior_cells",
    "edge_between",
    "neighbour_sets",
    "defect_statistics",
    "cells_along_axes",
    "edge_orientations",
]


# ------------------------------------------------------------------------------- geometry


def centroids(t: Tissue) -> np.ndarray:
    """(C, 2) area centroids of the cells (:meth:`Tissue.centroids`)."""
    return t.centroids()


def local_stretch(x0: np.ndarray, x: np.ndarray, neighbours: int = 12) -> np.ndarray:
    """Per-cell longitudinal stretch F_xx of the affine map that best takes the initial
    centroids of a cell's ``neighbours`` nearest cells (initial configuration) to their current
    centroids (least squares)."""
    k = min(neighbours, len(x0))
    _, idx = cKDTree(x0).query(x0, k=k)
    dX = x0[idx] - x0[idx].mean(axis=1, keepdims=True)
    dx = x[idx] - x[idx].mean(axis=1, keepdims=True)
    A = np.einsum("cni,cnj->cij", dX, dX)
    B = np.einsum("cni,cnj->cij", dx, dX)
    F = B @ np.linalg.inv(A)
    return F[:, 0, 0]


def width_profile(t: Tissue, x_left: float, x_right: float, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, widths): the tissue's width (y-extent of its vertices) in ``bins`` equal
    slices between ``x_left`` and ``x_right``."""
    edges = np.linspace(x_left, x_right, bins + 1)
    top, bottom = _slice_extremes(t.vertices, edges)
    w = np.where(np.isfinite(top), top - bottom, 0.0)
    return 0.5 * (edges[1:] + edges[:-1]), w


def _slice_extremes(v: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(largest y, smallest y) of the vertices ``v`` in each slice between consecutive
    ``edges`` along x (-inf, inf in an empty slice); vertices outside go to the end slices."""
    bins = len(edges) - 1
    b = np.clip(np.searchsorted(edges, v[:, 0]) - 1, 0, bins - 1)
    top, bottom = np.full(bins, -np.inf), np.full(bins, np.inf)
    np.maximum.at(top, b, v[:, 1])
    np.minimum.at(bottom, b, v[:, 1])
    return top, bottom


def median3(a: np.ndarray) -> np.ndarray:
    """Running median over three neighbouring values, the two end values kept (a profile's
    smoothing against the half-cell zigzag of a free edge)."""
    a = np.asarray(a, float)
    out = a.copy()
    if len(a) >= 3:
        out[1:-1] = np.median(np.stack([a[:-2], a[1:-1], a[2:]]), axis=0)
    return out


def strip_outline(t: Tissue, margin: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, top, bottom): the strip's upper and lower outline in slices one cell length wide
    along x, leaving out ``margin`` cell lengths at each end (the grips). Each slice's top and
    bottom are the extreme y of its vertices, smoothed by a running median over three slices
    (the zigzag of a free edge is half a cell)."""
    v = t.vertices
    ell = cell_length(t)
    lo, hi = v[:, 0].min() + margin * ell, v[:, 0].max() - margin * ell
    edges = np.linspace(lo, hi, max(int((hi - lo) / ell), 3) + 1)
    top, bottom = _slice_extremes(v[(v[:, 0] >= lo) & (v[:, 0] <= hi)], edges)
    keep = np.isfinite(top)
    x, top, bottom = 0.5 * (edges[1:] + edges[:-1])[keep], top[keep], bottom[keep]
    return x, median3(top), median3(bottom)


#: A neck counts as formed once its depth (the unnecked width minus the narrowest) reaches
#: this fraction of the unnecked width; :func:`neck_mode` classifies only formed necks.
NECK_DEPTH = 0.25
#: Centre-line offset over neck depth above which the mode is a shear band (docs/validation.md).
SHEAR_OFFSET = 0.5


def neck_mode(t: Tissue, margin: float = 2.0) -> dict[str, Any]:
    """The mode of a deformed strip from its shape (docs/validation.md, Fig 8).

    From :func:`strip_outline`: the width profile w(x) = top - bottom and the centre line
    c(x) = (top + bottom) / 2. The unnecked ``width`` is the 90th percentile of w (the neck may
    have spread over most of the strip), the neck's ``depth`` width - min(w); the centre line's
    lateral ``offset`` is max(c) - min(c). A symmetric neck thins both edges alike and leaves
    the centre line straight (offset << depth); an antisymmetric shear band moves the two
    halves of the strip sideways against each other, so the centre line steps by about the
    depth. ``mode`` is "none" while depth < NECK_DEPTH * width, else "antisymmetric" if
    offset / depth > SHEAR_OFFSET, else "symmetric". ``neck_x`` is where w is smallest."""
    x, top, bottom = strip_outline(t, margin)
    w, c = top - bottom, 0.5 * (top + bottom)
    w_far = float(np.percentile(w, 90))
    depth = w_far - float(w.min())
    offset = float(c.max() - c.min())
    ratio = offset / depth if depth > 0 else math.inf
    if depth < NECK_DEPTH * w_far:
        mode = "none"
    else:
        mode = "antisymmetric" if ratio > SHEAR_OFFSET else "symmetric"
    return {
        "mode": mode,
        "depth": depth,
        "width": w_far,
        "offset": offset,
        "offset_ratio": ratio,
        "neck_x": float(x[np.argmin(w)]),
    }


def localization_symmetry(initial: Tissue, current: Tissue, neighbours: int = 12) -> float:
    """Mirror symmetry, about the strip's axis, of where the strain has localized between
    ``initial`` and ``current`` (the same cells): each cell's longitudinal stretch F_xx
    (:func:`local_stretch`) minus the median, correlated with its mirror image, each cell paired
    with the cell whose initial centroid is nearest to its mirrored one (x, 2 y_c - y).
    +1 for a mirror-symmetric pattern (a neck, or two crossing shear bands), about 0 or below
    for a single oblique band (an antisymmetric mode); NaN before anything localizes."""
    x0, x = initial.centroids(), current.centroids()
    if len(x0) != len(x):
        raise InvalidParameterError(f"initial and current must have the same cells, got {len(x0)} and {len(x)}")
    f = local_stretch(x0, x, neighbours)
    f = f - np.median(f)
    yc = 0.5 * (x0[:, 1].min() + x0[:, 1].max())
    _, partner = cKDTree(x0).query(np.column_stack([x0[:, 0], 2 * yc - x0[:, 1]]))
    norm = float(f @ f)
    return float(f @ f[partner] / norm) if norm > 1e-12 * len(f) else math.nan


def _hexagon_edge(t: Tissue) -> float:
    """Edge d of a regular hexagon of the tissue's mean cell area a = 3 sqrt(3) d^2 / 2."""
    return math.sqrt(2 * float(t.areas().mean()) / (3 * math.sqrt(3)))


def cell_width(t: Tissue) -> float:
    """Row pitch 1.5 d of a regular hexagon of the tissue's mean cell area: the width one cell
    row takes across the strip, sqrt(A0)."""
    return 1.5 * _hexagon_edge(t)


def cell_length(t: Tissue) -> float:
    """sqrt(3) d for the same hexagon: the length one cell takes along a row, sqrt(A0)
    (sqrt(3) d = sqrt(2 sqrt(3) a / 3), written so: the tensile test's grips and bins use it)."""
    return math.sqrt(2 * math.sqrt(3) / 3 * float(t.areas().mean()))


def mean_width(t: Tissue) -> float:
    """Area-equivalent width: total cell area over the x-extent, sqrt(A0)."""
    return float(t.areas().sum() / np.ptp(t.vertices[:, 0]))


# ------------------------------------------------------------------------------ adjacency


def interior_cells(t: Tissue) -> np.ndarray:
    """(C,) bool: cells none of whose vertices lies on a free boundary."""
    bd = t.boundary_vertices()
    offsets, flat = t.cells_csr()
    on = np.add.reduceat(bd[flat].astype(np.int64), offsets[:-1]) if len(flat) else np.zeros(0, np.int64)
    return on == 0


def edge_between(t: Tissue, a: int, b: int) -> int | None:
    """Index (into ``t.edges()``) of the edge cells ``a`` and ``b`` share, or None."""
    want = sorted((int(a), int(b)))
    hit = np.flatnonzero((np.sort(t.edge_cells(), axis=1) == want).all(axis=1))
    return int(hit[0]) if len(hit) else None


def neighbour_sets(t: Tissue) -> list[frozenset[int]]:
    """The cells sharing an edge with each cell (cell indices are stable across T1s)."""
    nb: list[set[int]] = [set() for _ in range(t.n_cells)]
    for a, b in t.edge_cells():
        if a >= 0 and b >= 0:  # an edge on a free boundary has one cell
            nb[a].add(int(b))
            nb[b].add(int(a))
    return [frozenset(x) for x in nb]


def defect_statistics(t: Tissue) -> dict[str, Any]:
    """Topological defects of a tissue: cells that are not hexagons.

    ``n_defects`` counts interior non-hexagonal cells (no vertex on the free boundary: the side
    count of a boundary cell includes its boundary edges, which says nothing about the
    lattice); this is the "number of initial defects" of Fig 11. Also: ``n_cells``,
    ``n_interior``, ``defect_fraction`` (interior), ``defect_fraction_all`` (every cell),
    ``mean_sides`` (interior; 6 for any tiling in the bulk), and the side-number distributions
    ``sides_interior`` / ``sides_all`` as {sides: count}.
    """
    sides = t.side_counts()
    inner = interior_cells(t)
    si = sides[inner]

    def dist(a: np.ndarray) -> dict[int, int]:
        n, c = np.unique(a, return_counts=True)
        return {int(k): int(v) for k, v in zip(n, c)}

    return {
        "n_cells": int(t.n_cells),
        "n_interior": int(inner.sum()),
        "n_defects": int((si != 6).sum()),
        "defect_fraction": float((si != 6).mean()) if len(si) else math.nan,
        "defect_fraction_all": float((sides != 6).mean()),
        "mean_sides": float(si.mean()) if len(si) else math.nan,
        "sides_interior": dist(si),
        "sides_all": dist(sides),
    }


# ---------------------------------------------------------------------- periodic lattices


def cells_along_axes(t: Tissue) -> tuple[int, int]:
    """(n_x, n_y): the fewest cells a closed chain of neighbouring cells passes through to wind
    once around the periodic box along x, and along y.

    This counts cells "along the load" topologically. The regular ``cols`` x ``rows`` lattice
    gives (cols, rows); a rotated lattice of ``m`` columns of ``r`` cells gives (m, r). Eq 19
    (three cells replace two along x) predicts (3 cols / 2, 2 rows / 3) after the T1s; flipping
    every edge perpendicular to x gives (2 cols, rows / 2).
    """
    box = t.periodic_box()
    if box is None:
        raise InvalidParameterError("cells_along_axes needs a periodic tissue")
    lbox = np.asarray(box)
    offsets, pts = t.cell_polygons_csr()
    _, cedges = t.cell_edges_csr()
    n = len(offsets) - 1
    # Where each edge is used: (cell, midpoint of that edge in the cell's unwrapped frame).
    uses: dict[int, list[tuple[int, np.ndarray]]] = {}
    for c in range(n):
        lo, hi = offsets[c], offsets[c + 1]
        poly = pts[lo:hi]
        for k in range(hi - lo):
            mid = 0.5 * (poly[k] + poly[(k + 1) % (hi - lo)])
            uses.setdefault(int(cedges[lo + k]), []).append((c, mid))
    adj: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
    for pair in uses.values():
        (c1, m1), (c2, m2) = pair
        sx, sy = np.rint((m1 - m2) / lbox).astype(int)  # c2 moved by S L touches c1
        adj[c1].append((c2, sx, sy))
        adj[c2].append((c1, -sx, -sy))
    # Breadth-first search on the universal cover, states (cell, image), from every cell,
    # never deeper than the shortest winding found so far.
    best = [n + 1, n + 1]
    for c0 in range(n):
        dist = {(c0, 0, 0): 0}
        queue = deque([(c0, 0, 0)])
        while queue:
            c, ix, iy = queue.popleft()
            d = dist[(c, ix, iy)] + 1
            if d > max(best):
                break
            for c2, sx, sy in adj[c]:
                state = (c2, ix + sx, iy + sy)
                if state in dist:
                    continue
                dist[state] = d
                if state == (c0, 1, 0):
                    best[0] = min(best[0], d)
                elif state == (c0, 0, 1):
                    best[1] = min(best[1], d)
                queue.append(state)
    return int(best[0]), int(best[1])


def edge_orientations(t: Tissue, tol_deg: float = 15.0) -> tuple[int, int]:
    """(parallel, perpendicular): edges within ``tol_deg`` of the x axis, and of the y axis.
    The regular lattice in the paper's orientation has (0, N) for N cells; any armchair-along-x
    (rotated) lattice has (N, 0)."""
    d = t.edge_vectors()
    ang = np.degrees(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0])))
    return int(np.sum(ang < tol_deg)), int(np.sum(ang > 90.0 - tol_deg))
