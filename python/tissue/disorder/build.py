"""Disordered strips: Voronoi tessellations relaxed with T1s to their stress-free state in
grips that keep their ends straight (docs/disorder.md, "Straight ends")."""

from __future__ import annotations

import numpy as np

from .._tissue import Tissue
from ..builders import voronoi_tissue
from ..errors import InvalidParameterError
from ..grips import relax_in_grips
from ..params import DISORDER_CHI, PAPER_KAPPA, RelaxOptions, T1Options, vertex_model

#: The clipped tessellation's end vertices lie on x = 0 and x = L up to this round-off.
END_TOL = 1e-9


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
    then hold the whole of each end (:func:`grip_coverage`)."""
    if not relax:
        return voronoi_tissue(n_cells, aspect, seed=seed, lloyd=lloyd)
    n = int(n_cells)
    if n < 2:
        raise InvalidParameterError(f"n_cells must be >= 2, got {n_cells!r}")
    model = vertex_model(kappa, chi)
    t = voronoi_tissue(n, aspect, seed=seed, lloyd=lloyd)
    x = t.vertices[:, 0]
    left, right = np.flatnonzero(x < x.min() + END_TOL), np.flatnonzero(x > x.max() - END_TOL)
    relax_in_grips(t, model, left, right, RelaxOptions(tol=tol), t1=T1Options(max_per_solve=20_000))
    return t
