"""Disordered strips: Voronoi tessellations relaxed with T1s to their stress-free state, with
ends cut straight (docs/disorder.md, "Straight ends")."""

from __future__ import annotations

import math

import numpy as np

from .._tissue import Tissue
from .._validate import check_parameter
from ..builders import voronoi_tissue
from ..errors import InvalidParameterError, TopologyError
from ..measure import centroids
from ..params import T1Options, vertex_model
from ..scene import Scene


def voronoi_strip(
    n_cells: int = 300,
    aspect: float = 3.0,
    seed: int = 0,
    lloyd: int = 0,
    *,
    kappa: float = 0.16,
    chi: float = 3.5,
    relax: bool = True,
    margin: float = 2.0,
    tol: float = 1e-8,
) -> Tissue:
    """A disordered strip of ``n_cells`` cells, L / W = ``aspect``, L W = ``n_cells``, length
    along the load axis x, bitwise reproducible from the arguments.

    ``relax=False``: :func:`tissue.voronoi_tissue` itself (uniform random seeds from ``seed``,
    ``lloyd`` Lloyd iterations, clipped to the L x W rectangle, mean cell area exactly 1).

    ``relax=True`` (default) gives the stress-free disordered strip (docs/disorder.md, "Straight
    ends"): the Voronoi tessellation of a rectangle ``margin`` longer at each end is relaxed
    free at ``kappa``, ``chi`` with T1 transitions (:class:`tissue.Scene`, d_T = 0.1; plain
    Voronoi cells have edges far below d_T, which collapse), which rounds its corners and ends by
    up to ~3 sqrt(A0); the ``n_cells`` cells whose centroids are nearest the middle in x are kept,
    which cuts the ends straight to within a cell, and the strip is relaxed free again (with
    T1s; if that relaxation runs away in a T1 flip-flop at the cut, the cut is moved by half a
    cell length and tried again). The grips of :func:`tissue.uniaxial_stretch` then hold most of each end
    (:func:`grip_coverage`)."""
    if not relax:
        return voronoi_tissue(n_cells, aspect, seed=seed, lloyd=lloyd)
    model = vertex_model(kappa, chi)
    margin = check_parameter("margin", margin)
    n = int(n_cells)
    if n < 2:
        raise InvalidParameterError(f"n_cells must be >= 2, got {n_cells!r}")
    aspect = check_parameter("aspect", aspect, positive=True, allow_zero=False)
    width = math.sqrt(n / aspect)
    length = aspect * width
    n_big = int(round(n * (length + 2 * margin) / length))
    t = voronoi_tissue(n_big, (length + 2 * margin) / width, seed=seed, lloyd=lloyd)
    Scene(t, model, tol=tol).solve()
    if n_big > n:
        c = centroids(t)[:, 0]
        middle = 0.5 * (c.min() + c.max())
        error: TopologyError | None = None
        # A T1 flip-flop at the fresh cut (2 of 50 samples at N = 300: a boundary_edge and a
        # boundary_end transition on one cell undoing each other) makes the relaxation run
        # away; the cut is then moved by half a cell and tried again.
        for shift in (0.0, 0.5, -0.5, 1.0, -1.0):
            order = np.argsort(np.abs(c - middle - shift), kind="stable")
            cut = _keep_cells(t, np.sort(order[:n]))
            try:
                Scene(cut, model, tol=tol, t1=T1Options(max_per_solve=2000)).solve()
                return cut
            except TopologyError as exc:
                error = exc
        raise TopologyError(f"relaxing the cut strip ran away for every cut tried (seed {seed}): {error}")
    return t


def _keep_cells(t: Tissue, cells: np.ndarray) -> Tissue:
    """A new tissue of the given cells only (vertices renumbered in order of first use)."""
    polys = [t.cells[int(c)] for c in cells]
    used = np.unique(np.concatenate(polys))
    remap = np.full(t.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Tissue.from_polygons(t.vertices[used], [remap[p] for p in polys])
