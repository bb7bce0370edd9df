"""Disordered strips: Voronoi tessellations relaxed with T1s to their stress-free state in
grips that keep their ends straight (docs/disorder.md, "Straight ends")."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._tissue import Tissue
from .._validate import int_at_least
from ..builders import voronoi_tissue
from ..errors import ConvergenceError, InvalidParameterError, NumericalError, TopologyError
from ..grips import relax_in_grips
from ..params import DISORDER_CHI, PAPER_KAPPA, RelaxOptions, T1Options, VertexModel, vertex_model

#: The clipped tessellation's end vertices lie on x = 0 and x = L up to this round-off.
END_TOL = 1e-9
#: Transitions one solve of the build may make (its raw tessellation relaxes through long
#: T1 cascades).
BUILD_MAX_T1 = 20_000
#: The "regularised" build merges cells smaller than this (A0) into a neighbour: the
#: stopped builds' culprits are cells of 0.008-0.1 at a grip face (about 1 % of a Poisson
#: Voronoi tessellation's cells are below 0.15).
REGULARISE_AREA = 0.15
#: How the build relaxes the tessellation in its grips, in order, as (name, T1 mode, smallest
#: cell area kept): "plain" (the tessellation as it is, the shortest short edge transformed
#: first, then relax: every strip of the landed ensembles) and, only where the relaxation
#: before stops, "simultaneous" (every short edge that shares no cell with another
#: transformed at once, then relax: a cluster of small cells at a grip or a notch changes
#: together instead of one cell squeezing the next past the grip line) and "regularised"
#: (first every cell smaller than :data:`REGULARISE_AREA` merged into its neighbour across
#: their longest edge, smallest first; then as "simultaneous") (docs/disorder.md, "Every
#: strip builds"). Each is a function of the tessellation alone, so a seed gives one tissue.
BUILD_METHODS: tuple[tuple[str, str, float], ...] = (
    ("plain", "sequential", 0.0),
    ("simultaneous", "simultaneous", 0.0),
    ("regularised", "simultaneous", REGULARISE_AREA),
)
#: The errors with which a relaxation stops on a tessellation (a runaway cascade or flip-flop,
#: a stall, an inverted or folded cell); anything else is a bug and is raised.
_STOPS = (TopologyError, ConvergenceError, NumericalError)


def voronoi_strip(
    n_cells: int = 300,
    aspect: float = 3.0,
    seed: int = 0,
    lloyd: int = 0,
    *,
    kappa: float = PAPER_KAPPA,
    chi: float = DISORDER_CHI,
    relax: bool = True,
    tol: float | None = None,
) -> Tissue:
    """A disordered strip of ``n_cells`` cells, L / W = ``aspect``, L W = ``n_cells``, length
    along the load axis x, bitwise reproducible from the arguments.

    ``relax=False``: :func:`tissue.voronoi_tissue` itself (uniform random seeds from ``seed``,
    ``lloyd`` Lloyd iterations, clipped to the L x W rectangle, mean cell area exactly 1).

    ``relax=True`` (default) gives the stress-free disordered strip with straight ends
    (docs/disorder.md, "Straight ends"): the clipped tessellation, whose end vertices lie on
    x = 0 and x = L, relaxed at ``kappa``, ``chi`` with T1 transitions (d_T = 0.1; plain Voronoi
    cells have edges far below d_T, which collapse) *in grips*: the end vertices held in x, free
    in y, and the right end moved until it carries no force
    (:func:`tissue.grips.relax_in_grips`). Relaxed free instead, the ends round off by up to
    3 sqrt(A0) and a grip holds only part of them. The grips of :func:`tissue.uniaxial_stretch`
    then hold the whole of each end (:func:`grip_coverage`).

    About 1 in 400 tessellations stops the plain relaxation (6 of 2,598 untuned seeds: a
    flip-flop, a stall or an inverted cell at a grip, docs/disorder.md, "Every strip builds"); those are relaxed again
    from the same tessellation by the next of :data:`BUILD_METHODS`. ``t.provenance["build"]``
    says how the strip was made: ``method``, ``plain_error`` (why the plain relaxation stopped,
    "" if it did not), ``cells_removed`` (merged into a neighbour) and ``edges_removed`` before
    the relaxation (0 and 0: the tessellation is relaxed as it is), ``n_cells`` (``n_cells``
    less ``cells_removed``) and the relaxation's transitions by kind (``transitions``)."""
    if not isinstance(relax, (bool, np.bool_)):
        raise InvalidParameterError(f"relax must be True or False, got {relax!r}")
    if not relax:
        return voronoi_tissue(n_cells, aspect, seed=seed, lloyd=lloyd)
    n = int_at_least("n_cells", n_cells, 2)
    model = vertex_model(kappa, chi)
    raw = voronoi_tissue(n, aspect, seed=seed, lloyd=lloyd)
    errors: list[str] = []
    for i, (method, mode, min_area) in enumerate(BUILD_METHODS):
        t, removed, merged = _merge_small_cells(raw, min_area) if min_area > 0 else (raw.copy(), 0, 0)
        try:
            counts = _relax_in_end_grips(t, model, RelaxOptions(tol=tol), mode)
        except _STOPS as exc:
            if i + 1 == len(BUILD_METHODS):
                raise type(exc)(f"{exc} (the strip's {method!r} build, after: {'; '.join(errors)})") from exc
            errors.append(f"{method}: {type(exc).__name__}: {exc}")
            continue
        t.provenance["build"] = {
            "method": method,
            "plain_error": errors[0] if errors else "",
            "cells_removed": removed,
            "edges_removed": merged,
            "n_cells": t.n_cells,
            "transitions": counts,
        }
        return t
    raise AssertionError("unreachable")  # the last method returns or raises


def _merge_small_cells(t: Tissue, min_area: float) -> tuple[Tissue, int, int]:
    """A copy of the (unrelaxed) tissue ``t`` in which every cell smaller than ``min_area`` is
    merged into the neighbour it shares its longest edge with (of those that share one edge
    only with it), smallest cell first (a merged cell is measured again), and every vertex left
    between only two cells inside the tissue is removed (its two edges become one). Returns
    (tissue, cells removed, edges removed: the shared edges and those joined at the removed
    vertices)."""
    v = t.vertices
    cells = [list(map(int, c)) for c in t.cells]
    removed = merged = 0
    while True:
        areas = [_area(v[c]) for c in cells]
        order = sorted((a, i) for i, a in enumerate(areas) if a < min_area)
        done = False
        for _, i in order:
            j, k = _longest_shared_edge(cells, i, v)
            if j < 0:
                continue
            c, d = cells[i], cells[j]
            u, w = c[k], c[(k + 1) % len(c)]  # c runs u -> w, so d runs w -> u
            cr = c[c.index(w) :] + c[: c.index(w)]  # w ... u
            dr = d[d.index(u) :] + d[: d.index(u)]  # u ... w
            cells[j] = cr + dr[1:-1]
            del cells[i]
            removed, merged, done = removed + 1, merged + 1, True
            break
        if not done:
            break
    # Vertices inside the tissue now between two cells only (degree 2) are removed.
    boundary = set(map(int, np.flatnonzero(t.boundary_vertices())))
    count: dict[int, int] = {}
    for c in cells:
        for x in c:
            count[x] = count.get(x, 0) + 1
    drop = {x for x, n in count.items() if n == 2 and x not in boundary}
    merged += len(drop)
    cells = [[x for x in c if x not in drop] for c in cells]
    used = sorted({x for c in cells for x in c})
    index = {x: i for i, x in enumerate(used)}
    out = Tissue.from_polygons(v[used], [[index[x] for x in c] for c in cells])
    return out, removed, merged


def _longest_shared_edge(cells: list[list[int]], i: int, v: np.ndarray) -> tuple[int, int]:
    """(j, k): the cell j sharing the longest edge with cell i, that edge being i's k-th
    (from corner k to k + 1); (-1, -1) if cell i has no neighbour or a merge would leave a
    cell of fewer than 3 corners."""
    c = cells[i]
    edge_of = {}
    for j, d in enumerate(cells):
        if j != i:
            for m in range(len(d)):
                edge_of[(d[m], d[(m + 1) % len(d)])] = j
    best = (-1.0, -1, -1)
    for k in range(len(c)):
        u, w = c[k], c[(k + 1) % len(c)]
        j = edge_of.get((w, u), -1)
        if j >= 0 and len(c) + len(cells[j]) - 2 >= 3 and sum(x in cells[j] for x in c) == 2:
            best = max(best, (float(np.linalg.norm(v[w] - v[u])), j, k))
    return best[1], best[2]


def _area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _relax_in_end_grips(t: Tissue, model: VertexModel, options: RelaxOptions, mode: str) -> dict[str, Any]:
    """Relax ``t`` in place in grips on its end vertices (exactly on x = 0 and x = L) with T1s
    in ``mode``; returns the transitions made, by kind."""
    x = t.vertices[:, 0]
    left, right = np.flatnonzero(x < x.min() + END_TOL), np.flatnonzero(x > x.max() - END_TOL)
    scene = relax_in_grips(t, model, left, right, options, t1=T1Options(max_per_solve=BUILD_MAX_T1, mode=mode))
    return dict(scene.event_counts())
