"""The `Tissue` class: a vertex-model tissue and what can be measured on it.

Units: areas in A0, lengths in sqrt(A0), energies in K_A A0^2, forces in K_A A0^(3/2), stresses
in K_A A0 (tension positive). ``kappa = K_P / (K_A A0)`` and ``chi = P0 / sqrt(A0)`` as in Eq (2).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from . import _core
from ._validate import as_cells, as_vertices, check_parameter, index as _index, index_list
from .errors import InvalidParameterError, InvalidTissueError, busy_aware
from .params import RelaxOptions, VertexModel, relax_options, vertex_model


#: Largest coordinate magnitude a tissue accepts, sqrt(A0) (the core's).
MAX_COORDINATE: float = _core.MAX_COORDINATE


@busy_aware
class Tissue:
    """A confluent sheet of polygonal cells (vertex model).

    Cells are counterclockwise polygons sharing vertices and edges; the outside of the tissue is
    explicit, so free boundaries, holes and several pieces are all valid. Vertex and cell order
    are those of construction (``from_polygons`` keeps the input order).
    """

    __slots__ = ("_core",)

    def __init__(self, core: _core.Tissue):
        if not isinstance(core, _core.Tissue):
            raise TypeError("use Tissue.from_polygons(...) or a builder such as tissue.hexagonal_strip()")
        self._core = core

    # -- construction ----------------------------------------------------------------------

    @classmethod
    def from_polygons(cls, vertices: Any, cells: Any) -> Tissue:
        """Build a tissue from ``vertices`` ((V, 2) floats) and ``cells`` (counterclockwise lists
        of vertex indices). Raises :class:`InvalidTissueError` (a ValueError) naming the culprit
        for anything that is not a valid planar tissue: non-finite coordinates, cells with fewer
        than 3 vertices, bad or repeated indices, clockwise or self-intersecting cells, coincident
        or unused vertices, edges used twice in one direction, overlapping cells, pinch points."""
        return cls(_core.Tissue.from_polygons(as_vertices(vertices), as_cells(cells)))

    def copy(self) -> Tissue:
        """An independent copy (the graph and positions)."""
        return Tissue(self._core.copy())

    def to_state(self) -> bytes:
        """The exact internal state (the graph slot for slot), for checkpoints: a tissue
        restored by :meth:`from_state` continues a run bit for bit, which one rebuilt from its
        polygons does not (docs/robustness.md). Not a data format; use :func:`tissue.save`."""
        return self._core.to_state()

    @classmethod
    def from_state(cls, state: bytes) -> Tissue:
        """The tissue saved by :meth:`to_state`; raises InvalidTissueError for bytes that
        are not a saved state of this format version, TopologyError for a damaged graph."""
        if not isinstance(state, (bytes, bytearray, memoryview)):
            raise InvalidParameterError(f"state must be bytes, got {type(state).__name__}")
        return cls(_core.Tissue.from_state(bytes(state)))

    # -- geometry --------------------------------------------------------------------------

    @property
    def vertices(self) -> np.ndarray:
        """(V, 2) vertex positions (a copy)."""
        return self._core.vertices()

    @vertices.setter
    def vertices(self, value: Any) -> None:
        a = as_vertices(value)
        if a.shape[0] != self.n_vertices:
            raise InvalidTissueError(f"vertices has {a.shape[0]} rows but the tissue has {self.n_vertices} vertices")
        if not np.isfinite(a).all():
            raise InvalidTissueError("vertices must be finite")
        if a.size and np.abs(a).max() > MAX_COORDINATE:
            raise InvalidTissueError(f"vertices beyond {MAX_COORDINATE:g} (got {np.abs(a).max():g}): the geometry would overflow")
        self._core.set_vertices(a)

    @property
    def cells(self) -> list[np.ndarray]:
        """Cells as counterclockwise arrays of vertex indices."""
        offsets, flat = self._core.cells_csr()
        return [flat[offsets[c] : offsets[c + 1]].astype(np.int64) for c in range(len(offsets) - 1)]

    @property
    def n_vertices(self) -> int:
        """Number of vertices V."""
        return self._core.n_vertices

    @property
    def n_cells(self) -> int:
        """Number of cells C."""
        return self._core.n_cells

    @property
    def n_edges(self) -> int:
        """Number of edges E (each shared edge once)."""
        return self._core.n_edges

    def edges(self) -> np.ndarray:
        """(E, 2) vertex indices of every edge (each once)."""
        return self._core.edges().astype(np.int64)

    def edge_vectors(self) -> np.ndarray:
        """(E, 2) dest - origin of every edge, periodic images included (edges() order)."""
        return self._core.edge_vectors()

    def edge_lengths(self) -> np.ndarray:
        """(E,) edge lengths (through periodic boundaries for a periodic tissue)."""
        return np.linalg.norm(self.edge_vectors(), axis=1)

    def periodic_box(self) -> tuple[float, float] | None:
        """(Lx, Ly) of a periodic tissue's box, None for a tissue with free boundaries."""
        return self._core.periodic_box()

    def cell_polygons(self) -> list[np.ndarray]:
        """Each cell's corners, counterclockwise; unwrapped on a periodic tissue (a cell may
        reach outside the box)."""
        offsets, pts = self._core.cell_polygons()
        return [pts[offsets[c] : offsets[c + 1]] for c in range(len(offsets) - 1)]

    def boundary_vertices(self) -> np.ndarray:
        """(V,) bool: vertices on a free boundary (outer or hole)."""
        return self._core.boundary_vertices()

    def centroids(self) -> np.ndarray:
        """(C, 2) area centroids of the cells (of the unwrapped polygons on a periodic tissue)."""
        return self._core.centroids()

    def edge_cells(self) -> np.ndarray:
        """(E, 2) the cells on the left and the right of each edge as oriented in :meth:`edges`,
        -1 for the outside."""
        return self._core.edge_cells()

    def areas(self) -> np.ndarray:
        """(C,) cell areas a_i, in A0."""
        return self._core.areas()

    def perimeters(self) -> np.ndarray:
        """(C,) cell perimeters p_i, in sqrt(A0)."""
        return self._core.perimeters()

    def side_counts(self) -> np.ndarray:
        """(C,) number of sides of each cell."""
        offsets, _ = self._core.cells_csr()
        return np.diff(offsets).astype(np.int64)

    def topology(self) -> tuple[int, int]:
        """(pieces, holes)."""
        return self._core.topology()

    def check(self, geometry: bool = True) -> None:
        """Raise :class:`TopologyError` naming the first broken invariant: adjacency, closed cell
        loops of >= 3 distinct vertices, degree 2 or 3, no pinch points, V - E + F = pieces -
        holes, and (``geometry=True``) positive cell areas."""
        self._core.check(bool(geometry))

    def check_planar(self) -> None:
        """Raise :class:`InvalidTissueError` if the tissue is not embedded in the plane any more:
        crossing edges, overlapping, folded or inverted cells (what :meth:`from_polygons`
        refuses). The energy does not see overlaps, so a run can converge onto such a state;
        :meth:`Scene.solve` checks at the end of every solve. No-op for a periodic tissue."""
        self._core.check_planar()

    # -- topological transitions ------------------------------------------------------------

    def classify_edge(self, edge: int, fixed: Sequence[int] | None = None) -> str:
        """What :meth:`t1` would do on ``edge`` (an index into :meth:`edges`): ``"bulk"``,
        ``"boundary_edge"``, ``"boundary_end"``, ``"rupture"``, ``"merge"``, or
        ``"refused: <reason>"``. ``fixed`` lists vertices that must not move."""
        return self._core.classify_edge(_index("edge", edge, self.n_edges, "edges"), self._fixed_list(fixed))

    def t1(self, edge: int, new_length: float = 0.15, fixed: Sequence[int] | None = None) -> dict:
        """Apply a topological transition to ``edge`` (an index into :meth:`edges`) in place.

        In the bulk, the edge is replaced by a perpendicular one of length ``new_length``
        through its midpoint: the two cells that shared it lose contact, the two at its ends
        gain it. At the free boundary the same move squeezes a cell out of the boundary or lets
        one reach it; an edge with both ends on the boundary is removed instead (rupture); a
        short edge at a boundary corner of degree 2 is merged away. Returns
        ``{"kind": ..., "cells": [C1, C2, C3, C4]}`` (C1, C2 lost contact, C3, C4 gained it;
        -1 is the outside). Raises TopologyError if the move is impossible (it would leave a
        cell with fewer than 3 sides, or touch a vertex in ``fixed``). Edge and vertex indices
        change after a transition: call :meth:`edges` again.
        """
        new_length = check_parameter("new_length", new_length, positive=True, allow_zero=False)
        kind, cells = self._core.transition(_index("edge", edge, self.n_edges, "edges"), new_length, self._fixed_list(fixed))
        return {"kind": kind, "cells": cells}

    def _fixed_list(self, fixed: Sequence[int] | None) -> list[int] | None:
        return None if fixed is None else index_list("fixed", fixed, self.n_vertices, "vertices")

    # -- mechanics (Eqs 2, 3, 5-7) ---------------------------------------------------------
    # Each takes a tissue.VertexModel, or its kappa and chi as two numbers.

    def energy(self, kappa: float | VertexModel, chi: float | None = None) -> float:
        """Total energy sum_i e_i, Eq (2), in K_A A0^2."""
        return self._core.energy(vertex_model(kappa, chi))

    def forces(self, kappa: float | VertexModel, chi: float | None = None) -> np.ndarray:
        """(V, 2) vertex forces F = -grad E, Eq (3), rows in vertex order, K_A A0^(3/2)."""
        return self._core.forces(vertex_model(kappa, chi))

    def cell_stress(self, kappa: float | VertexModel, chi: float | None = None) -> np.ndarray:
        """(C, 2, 2) Cauchy stress of every cell, Eq (6) with the shape tensor of Eq (7), K_A A0."""
        return self._core.cell_stress(vertex_model(kappa, chi))

    def cell_stress_eq5(self, kappa: float | VertexModel, chi: float | None = None) -> np.ndarray:
        """(C, 2, 2) the same stress from the vertex-force sum, Eq (5), K_A A0."""
        return self._core.cell_stress_eq5(vertex_model(kappa, chi))

    def stress_sum(self, kappa: float | VertexModel, chi: float | None = None) -> np.ndarray:
        """(2, 2) sum_i a_i sigma_i, K_A A0^2: for a periodic tissue the box's virial, whose
        -[1, 1] / Ly is the force conjugate to Ly at fixed scaled coordinates."""
        return self._core.stress_sum(vertex_model(kappa, chi))

    def tissue_stress(self, kappa: float | VertexModel, chi: float | None = None) -> np.ndarray:
        """(2, 2) area-weighted tissue stress sum_i a_i sigma_i / sum_i a_i, K_A A0."""
        return self._core.tissue_stress(vertex_model(kappa, chi))

    def hessian(self, kappa: float | VertexModel, chi: float | None = None, *, fixed: Any = None) -> sp.csr_matrix:
        """The Hessian of the total energy of Eq (2), d2E / dr dr, as a symmetric
        ``scipy.sparse.csr_matrix`` in K_A A0 (energy per length^2): 2V x 2V, rows and columns
        ordered x0, y0, x1, y1, ... (analytic; tests/test_hessian.py checks it against central
        differences of :meth:`forces`). ``fixed`` (a (V, 2) bool array, True = held) leaves the
        held components' rows and columns out: the matrix is then over the free degrees of
        freedom only, in the same order (``~fixed.ravel()`` maps them)."""
        indptr, indices, data = self._core.hessian(vertex_model(kappa, chi))
        n = 2 * self.n_vertices
        h = sp.csr_matrix((data, indices, indptr), shape=(n, n))
        if fixed is None:
            return h
        if np.ma.is_masked(fixed):
            raise InvalidParameterError("fixed is a masked array with masked entries; give a plain bool array")
        held = np.asarray(fixed)
        if held.dtype != bool or held.shape != (self.n_vertices, 2):
            raise InvalidParameterError(f"fixed must be a ({self.n_vertices}, 2) bool array, got {held.dtype} {held.shape}")
        free = np.flatnonzero(~held.reshape(-1))
        return h[free][:, free]

    # -- relaxation ------------------------------------------------------------------------

    def relax(
        self,
        kappa: float | VertexModel,
        chi: float | None = None,
        *,
        options: RelaxOptions | None = None,
        fixed: Any = None,
        **settings: Any,
    ) -> tuple[int, float]:
        """Relax in place to mechanical equilibrium; returns (iterations, residual).

        ``options`` is a :class:`tissue.RelaxOptions`, or give its settings as keywords:
        ``solver`` ``"fire"`` (Bitzek et al. 2006, the default), ``"euler"`` (forward Euler on
        Eq (3)), ``"lbfgs"`` (limited-memory BFGS with an Armijo line search) or ``"newton"``
        (modified Newton on the analytic Hessian, docs/newton.md); ``tol`` (the
        default 1e-8), ``max_iter``, ``dt``. Converged when max |F| over free degrees of freedom
        < ``tol``. ``fixed`` is an optional (V, 2) bool array: True holds that coordinate of that
        vertex. Raises ConvergenceError, NonFiniteError or InvertedCellError (naming the cell).
        """
        model = vertex_model(kappa, chi)
        opts = relax_options(options, **settings)
        if fixed is not None:
            if np.ma.is_masked(fixed):
                raise InvalidParameterError("fixed is a masked array with masked entries; give a plain bool array")
            fixed = np.asarray(fixed)
            if fixed.dtype != bool or fixed.shape != (self.n_vertices, 2):
                raise InvalidParameterError(f"fixed must be a ({self.n_vertices}, 2) bool array, got {fixed.dtype} {fixed.shape}")
            fixed = np.ascontiguousarray(fixed)
        return self._core.relax(model, opts, fixed)

    def __repr__(self) -> str:
        pieces, holes = self.topology()
        return f"Tissue({self.n_cells} cells, {self.n_vertices} vertices, {self.n_edges} edges, {pieces} piece(s), {holes} hole(s))"
