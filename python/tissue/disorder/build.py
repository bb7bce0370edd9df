"""Disordered strips: Voronoi tessellations relaxed with T1s to their stress-free state in
grips that keep their ends straight (docs/disorder.md, "Straight ends")."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._tissue import Tissue
from ..builders import voronoi_tissue
from ..errors import ConvergenceError, InvalidParameterError, NumericalError, TopologyError
from ..params import DISORDER_CHI, PAPER_KAPPA, RelaxOptions, T1Options, VertexModel, vertex_model
from ..tensile import relax_in_grips

#: The clipped tessellation's end vertices lie on x = 0 and x = L up to this round-off.
END_TOL = 1e-9
#: Transitions one solve of the build may make (its raw tessellation relaxes through long
#: T1 cascades).
BUILD_MAX_T1 = 20_000
#: How the build relaxes the tessellation in its grips, in order: "plain" (FIRE, the shortest
#: short edge transformed first, then relax: every strip of the landed ensembles), and, only
#: where the plain relaxation stops, the gentler "simultaneous" (every short edge that shares
#: no cell with another transformed at once, then relax: a cluster of small cells at a grip
#: or a notch changes together instead of one cell squeezing the next past the grip line),
#: then the same with FIRE's first step 0.01 instead of 0.05 (docs/disorder.md, "Every strip
#: builds"). Each is a function of the tessellation alone, so a seed gives one tissue.
BUILD_METHODS: tuple[tuple[str, str, float | None], ...] = (
    ("plain", "sequential", None),
    ("simultaneous", "simultaneous", None),
    ("simultaneous_dt0.01", "simultaneous", 0.01),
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
    (:func:`tissue.tensile.relax_in_grips`). Relaxed free instead, the ends round off by up to
    3 sqrt(A0) and a grip holds only part of them. The grips of :func:`tissue.uniaxial_stretch`
    then hold the whole of each end (:func:`grip_coverage`).

    About 1 in 250 tessellations stops the plain relaxation (a flip-flop, a stall or an
    inverted cell at a grip, docs/disorder.md, "Every strip builds"); those are relaxed again
    from the same tessellation by the next of :data:`BUILD_METHODS`. ``t.provenance["build"]``
    says how the strip was made: ``method``, ``plain_error`` (why the plain relaxation stopped,
    "" if it did not), ``cells_removed`` and ``edges_merged`` before the relaxation (0: the
    tessellation is relaxed as it is), ``n_cells`` and the relaxation's transitions by kind
    (``transitions``)."""
    if not relax:
        return voronoi_tissue(n_cells, aspect, seed=seed, lloyd=lloyd)
    n = int(n_cells)
    if n < 2:
        raise InvalidParameterError(f"n_cells must be >= 2, got {n_cells!r}")
    model = vertex_model(kappa, chi)
    raw = voronoi_tissue(n, aspect, seed=seed, lloyd=lloyd)
    errors: list[str] = []
    for i, (method, mode, dt) in enumerate(BUILD_METHODS):
        t = raw.copy() if i + 1 < len(BUILD_METHODS) else raw
        try:
            counts = _relax_in_end_grips(t, model, RelaxOptions(tol=tol, dt=dt), mode)
        except _STOPS as exc:
            if i + 1 == len(BUILD_METHODS):
                raise type(exc)(f"{exc} (the strip's {method!r} build, after: {'; '.join(errors)})") from exc
            errors.append(f"{method}: {type(exc).__name__}: {exc}")
            continue
        t.provenance["build"] = {"method": method, "plain_error": errors[0] if errors else "",
                                 "cells_removed": 0, "edges_merged": 0, "n_cells": t.n_cells, "transitions": counts}
        return t
    raise AssertionError("unreachable")  # the last method returns or raises


def _relax_in_end_grips(t: Tissue, model: VertexModel, options: RelaxOptions, mode: str) -> dict[str, Any]:
    """Relax ``t`` in place in grips on its end vertices (exactly on x = 0 and x = L) with T1s
    in ``mode``; returns the transitions made, by kind."""
    x = t.vertices[:, 0]
    left, right = np.flatnonzero(x < x.min() + END_TOL), np.flatnonzero(x > x.max() - END_TOL)
    scene = relax_in_grips(t, model, left, right, options, t1=T1Options(max_per_solve=BUILD_MAX_T1, mode=mode))
    return dict(scene.event_counts())
