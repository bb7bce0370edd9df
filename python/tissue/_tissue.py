"""The `Tissue` class: a vertex-model tissue and what can be measured on it.

Units: areas in A0, lengths in sqrt(A0), energies in K_A A0^2, forces in K_A A0^(3/2), stresses
in K_A A0 (tension positive). ``kappa = K_P / (K_A A0)`` and ``chi = P0 / sqrt(A0)`` as in Eq (2).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from io import BytesIO
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp

from . import _core
from ._polygons import chain_loops, merge_corners, signed_area
from ._validate import as_cells, as_vertices, check_parameter, index_list
from ._validate import index as _index
from .errors import InvalidParameterError, InvalidTissueError, busy_aware
from .params import RelaxOptions, VertexModel, relax_options, vertex_model

#: Largest coordinate magnitude a tissue accepts, sqrt(A0) (the core's).
MAX_COORDINATE: float = _core.MAX_COORDINATE


class Relaxation(NamedTuple):
    """What :meth:`Tissue.relax` returns: the solver's ``iterations`` and the ``residual``, the
    max |F| over free degrees of freedom at the end (K_A A0^(3/2), below the tolerance). A tuple,
    so ``iterations, residual = t.relax(...)`` works; printed with its names."""

    iterations: int
    residual: float


@busy_aware
class Tissue:
    """A confluent sheet of polygonal cells (vertex model).

    Cells are counterclockwise polygons sharing vertices and edges; the outside of the tissue is
    explicit, so free boundaries, holes and several pieces are all valid. Vertex and cell order
    are those of construction (``from_polygons`` keeps the input order).

    ``provenance`` is a dict of how a builder made the tissue (e.g. ``"build"``: what
    :func:`tissue.disorder.voronoi_strip` did to the tessellation); empty unless a builder says
    so, kept by :meth:`copy`, not saved with the tissue.
    """

    __slots__ = ("_core", "provenance")

    def __init__(self, core: _core.Tissue):
        if not isinstance(core, _core.Tissue):
            raise TypeError("use Tissue.from_polygons(...) or a builder such as tissue.hexagonal_strip()")
        self._core = core
        self.provenance: dict[str, Any] = {}

    # -- construction ----------------------------------------------------------------------

    @classmethod
    def from_polygons(cls, vertices: Any, cells: Any) -> Tissue:
        """Build a tissue from ``vertices`` ((V, 2) floats) and ``cells`` (counterclockwise lists
        of vertex indices). Raises :class:`InvalidTissueError` (a ValueError) naming the culprit
        for anything that is not a valid planar tissue: non-finite coordinates, cells with fewer
        than 3 vertices, bad or repeated indices, clockwise or self-intersecting cells, coincident
        or unused vertices, edges used twice in one direction, overlapping cells, pinch points."""
        return cls(_core.Tissue.from_polygons(as_vertices(vertices), as_cells(cells)))

    # -- other libraries (each an optional dependency) --------------------------------------

    @classmethod
    def from_shapely(cls, polygons: Any, merge_tol: float = 1e-9) -> Tissue:
        """Build a tissue from shapely polygons (a list of ``Polygon``, a ``MultiPolygon`` or a
        ``GeometryCollection`` of them), one cell each, in order. Corners closer than
        ``merge_tol`` (sqrt(A0)) are merged into one vertex (their mean), and a corner within
        ``merge_tol`` of a neighbour's side is inserted into that side, so polygons that were
        drawn or computed separately (a segmentation, a GIS layer) share their vertices as a
        tissue must. Clockwise polygons are reoriented; a polygon with holes is refused
        (InvalidTissueError), and so is anything :meth:`from_polygons` refuses."""
        import shapely
        from shapely.geometry import Polygon
        from shapely.geometry.polygon import orient

        geoms = list(getattr(polygons, "geoms", polygons))
        rings = []
        for c, g in enumerate(geoms):
            if not isinstance(g, Polygon):
                raise InvalidTissueError(f"polygons[{c}] is a {type(g).__name__}, not a shapely Polygon")
            if len(g.interiors):
                raise InvalidTissueError(f"polygons[{c}] has {len(g.interiors)} hole(s); a cell is a simple polygon")
            if g.is_empty or not shapely.is_valid(g):
                raise InvalidTissueError(
                    f"polygons[{c}] is empty or not a valid polygon ({shapely.is_valid_reason(g)})"
                )
            rings.append(np.asarray(orient(g, 1.0).exterior.coords)[:-1, :2])
        vertices, cells = merge_corners(rings, check_parameter("merge_tol", merge_tol))
        return cls.from_polygons(vertices, cells)

    def to_shapely(self) -> list[Any]:
        """Every cell as a shapely ``Polygon`` (counterclockwise), in cell order; a periodic
        tissue's cells unwrapped (:meth:`cell_polygons`)."""
        from shapely.geometry import Polygon

        return [Polygon(p) for p in self.cell_polygons()]

    def to_tyssue(self) -> Any:
        """This tissue as a tyssue ``Sheet`` (2D, its geometry updated by ``PlanarGeometry``):
        ``vert_df`` x, y in vertex order; ``face_df`` one face per cell, in cell order;
        ``edge_df`` one half-edge per cell side, srce -> trgt counterclockwise around its face
        (tyssue's orientation, positive areas). tyssue is optional; :meth:`tyssue_datasets`
        gives the same tables without it (pandas only). Free boundaries only."""
        from tyssue import PlanarGeometry, Sheet, config

        sheet = Sheet("tissue", self.tyssue_datasets(), specs=config.geometry.planar_spec(), coords=["x", "y"])
        PlanarGeometry.update_all(sheet)
        return sheet

    def tyssue_datasets(self) -> dict[str, Any]:
        """The ``{"vert", "edge", "face"}`` DataFrames a tyssue ``Sheet`` is built from (see
        :meth:`to_tyssue`; pandas is optional)."""
        import pandas as pd

        if self.periodic_box() is not None:
            raise InvalidParameterError("a periodic tissue has no tyssue Sheet equivalent here (free boundaries only)")
        cells = self.cells
        srce = np.concatenate(cells)
        trgt = np.concatenate([np.roll(c, -1) for c in cells])
        face = np.repeat(np.arange(self.n_cells), [len(c) for c in cells])
        v = self.vertices
        return {
            "vert": pd.DataFrame({"x": v[:, 0], "y": v[:, 1]}, index=pd.RangeIndex(self.n_vertices, name="vert")),
            "edge": pd.DataFrame(
                {"srce": srce, "trgt": trgt, "face": face}, index=pd.RangeIndex(len(srce), name="edge")
            ),
            "face": pd.DataFrame(
                {"area": self.areas(), **self._tyssue_face_columns()}, index=pd.RangeIndex(self.n_cells, name="face")
            ),
        }

    #: tyssue's per-face columns of the planar vertex model (``tyssue.config.dynamics``'s
    #: quasistatic_plane_spec) for this package's per-cell parameters.
    TYSSUE_COLUMNS = {
        "area_stiffness": "area_elasticity",
        "area0": "prefered_area",
        "kappa": "perimeter_elasticity",
        "chi": "prefered_perimeter",
    }

    def _tyssue_face_columns(self) -> dict[str, np.ndarray]:
        """The cells' own parameters as tyssue face columns (only those some cell has; NaN
        where a cell takes the model's)."""
        return {self.TYSSUE_COLUMNS[n]: a for n, a in self.own_cell_parameters().items()}

    @classmethod
    def from_tyssue(cls, sheet: Any) -> Tissue:
        """A tissue from a 2D tyssue ``Sheet`` (or anything with its ``vert_df`` (x, y),
        ``edge_df`` (srce, trgt, face) and ``face_df``): one cell per face in ``face_df``
        order, its corners chained from the face's half-edges and made counterclockwise;
        vertices in ``vert_df`` order (unused ones dropped). tyssue's per-face
        ``area_elasticity``, ``prefered_area``, ``perimeter_elasticity`` and
        ``prefered_perimeter`` columns, where present, become the cells' own parameters
        (:meth:`set_cell_parameters`; in the reference cell's units, NaN for a cell that takes
        the model's), and :meth:`tyssue_datasets` writes them back. Raises InvalidTissueError for a
        face whose edges are not one loop, and whatever :meth:`from_polygons` refuses."""
        vert, edge, face = sheet.vert_df, sheet.edge_df, sheet.face_df
        vpos = {k: i for i, k in enumerate(vert.index)}
        xy = vert[["x", "y"]].to_numpy(dtype=float)
        loops = chain_loops(
            edge["srce"].map(vpos).to_numpy(), edge["trgt"].map(vpos).to_numpy(), edge["face"].to_numpy()
        )
        cells = []
        for f in face.index:
            if f not in loops:
                raise InvalidTissueError(f"face {f} has no edges")
            loop = loops[f]
            cells.append(loop if signed_area(xy[loop]) > 0 else loop[::-1])
        used = np.unique(np.concatenate(cells)) if cells else np.zeros(0, dtype=int)
        remap = np.full(len(xy), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        t = cls.from_polygons(xy[used], [remap[c] for c in cells])
        own = {n: face[col].to_numpy(dtype=float) for n, col in cls.TYSSUE_COLUMNS.items() if col in face.columns}
        if own:
            t.set_own_cell_parameters(own)
        return t

    def copy(self) -> Tissue:
        """An independent copy (the graph, positions and provenance)."""
        t = Tissue(self._core.copy())
        t.provenance = copy.deepcopy(self.provenance)
        return t

    def __copy__(self) -> Tissue:
        # A Tissue is mutable: a "shallow" copy sharing the graph would move with the original.
        return self.copy()

    def __deepcopy__(self, memo: dict[int, Any]) -> Tissue:
        t = Tissue(self._core.copy())
        t.provenance = copy.deepcopy(self.provenance, memo)
        return t

    def __reduce__(self) -> tuple[Any, ...]:
        # Pickled as its exact state (to_state): unpickled, it continues a run bit for bit.
        return (_restore_tissue, (self.to_state(), self.provenance))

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
            raise InvalidTissueError(
                f"vertices beyond {MAX_COORDINATE:g} (got {np.abs(a).max():g}): the geometry would overflow"
            )
        self._core.set_vertices(a)

    @property
    def cells(self) -> list[np.ndarray]:
        """Cells as counterclockwise arrays of vertex indices."""
        offsets, flat = self._core.cells_csr()
        return [flat[offsets[c] : offsets[c + 1]].astype(np.int64) for c in range(len(offsets) - 1)]

    def cells_csr(self) -> tuple[np.ndarray, np.ndarray]:
        """The cells in compressed sparse row form, ``(offsets, vertices)`` (uint32, as the
        engine holds them): cell c's vertices, counterclockwise, are
        ``vertices[offsets[c] : offsets[c + 1]]``. One pair of arrays where :attr:`cells` makes
        an array per cell."""
        return self._core.cells_csr()

    def cell_polygons_csr(self) -> tuple[np.ndarray, np.ndarray]:
        """Every cell's corners in compressed sparse row form, ``(offsets, corners)``: cell c's
        polygon is ``corners[offsets[c] : offsets[c + 1]]`` ((sum of sides, 2), in the order of
        :meth:`cells_csr`), unwrapped on a periodic tissue as in :meth:`cell_polygons`."""
        return self._core.cell_polygons()

    def cell_edges_csr(self) -> tuple[np.ndarray, np.ndarray]:
        """Every cell's edges in compressed sparse row form, ``(offsets, edges)``: the index
        (into :meth:`edges`) of the edge leaving each corner of cell c is
        ``edges[offsets[c] : offsets[c + 1]]``, in the order of :meth:`cells_csr`."""
        return self._core.cell_edges_csr()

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
        loops of >= 3 distinct vertices, degree 2 or 3 (4 at a four-fold vertex), no pinch points, V - E + F = pieces -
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
        kind, cells = self._core.transition(
            _index("edge", edge, self.n_edges, "edges"), new_length, self._fixed_list(fixed)
        )
        return {"kind": kind, "cells": cells}

    def _fixed_list(self, fixed: Sequence[int] | None) -> list[int] | None:
        return None if fixed is None else index_list("fixed", fixed, self.n_vertices, "vertices")

    # -- per-cell mechanics (docs/heterogeneity.md) ---------------------------------------

    #: The per-cell parameters, in the order of the core's table.
    CELL_PARAMETERS = ("area_stiffness", "area0", "kappa", "chi")

    def set_cell_parameters(
        self, *, area_stiffness: Any = None, area0: Any = None, kappa: Any = None, chi: Any = None
    ) -> None:
        """Give cells their own mechanics, so that the energy is
        E = sum_i [k_i / 2 (a_i - a0_i)^2 + kappa_i / 2 (p_i - chi_i)^2] (Eq 2 per cell, in the
        reference cell's units): ``area_stiffness`` k_i = K_A,i / K_A, ``area0`` a0_i = A0,i / A0,
        ``kappa`` kappa_i = K_P,i / (K_A A0), ``chi`` chi_i = P0,i / sqrt(A0).

        Each is a number (every cell) or an array of one value per cell in cell order; any
        subset may be given, the others are left as they are. A parameter never set per cell
        comes from the model each computation is given (k = a0 = 1 and its kappa, chi), and
        values equal to the model's give its results bit for bit. Every energy, force, Hessian,
        stress (Eqs 5-7), relaxation, stability analysis, tensile and periodic test uses them.
        Cells keep their values through T1s, ruptures and merges (no transition creates or
        deletes a cell). Saved by :meth:`to_state`, :func:`tissue.save` and the VTK export.
        Bad values (non-finite, negative, a zero ``area0``, a wrong length) raise
        InvalidParameterError naming the cell, and then nothing is changed.
        :meth:`clear_cell_parameters` returns parameters to the model's."""
        given = {"area_stiffness": area_stiffness, "area0": area0, "kappa": kappa, "chi": chi}
        arrays = {}
        for name, value in given.items():
            if value is None:
                continue
            a = _cell_values(name, value, self.n_cells)
            bad = ~np.isfinite(a) | (a < 0) | ((a == 0) if name == "area0" else False)
            if bad.any():
                c = int(np.flatnonzero(bad)[0])
                need = "> 0" if name == "area0" else ">= 0"
                raise InvalidParameterError(f"cell {c}: {name} must be finite and {need}, got {a[c]}")
            arrays[name] = a
        for name, a in arrays.items():
            self._core.set_cell_param(self.CELL_PARAMETERS.index(name), a)

    def clear_cell_parameters(self, *names: str) -> None:
        """Return the named per-cell parameters (all four if none are named) to the model's."""
        for name in names or self.CELL_PARAMETERS:
            if name not in self.CELL_PARAMETERS:
                raise InvalidParameterError(f"no cell parameter {name!r}; the parameters are {self.CELL_PARAMETERS}")
            self._core.set_cell_param(self.CELL_PARAMETERS.index(name), None)

    def cell_parameters(
        self, kappa: float | VertexModel | None = None, chi: float | None = None
    ) -> dict[str, np.ndarray]:
        """Every cell's ``area_stiffness``, ``area0``, ``kappa`` and ``chi`` as (C,) arrays.
        Where a cell has no value of its own, k and a0 are 1, and kappa and chi are the model's
        if one is given (a VertexModel, or kappa and chi), NaN otherwise."""
        table = self._core.cell_params()
        out = dict(zip(self.CELL_PARAMETERS, table))
        for name in ("area_stiffness", "area0"):
            out[name] = np.where(np.isnan(out[name]), 1.0, out[name])
        if kappa is not None:
            m = vertex_model(kappa, chi)
            out["kappa"] = np.where(np.isnan(out["kappa"]), m.kappa, out["kappa"])
            out["chi"] = np.where(np.isnan(out["chi"]), m.chi, out["chi"])
        return out

    def own_cell_parameters(self) -> dict[str, np.ndarray]:
        """The parameters some cell has of its own, as (C,) arrays with NaN where a cell takes
        the model's (what files store); empty for a tissue of the scalar model."""
        table = self._core.cell_params()
        return {n: a for n, a in zip(self.CELL_PARAMETERS, table) if not np.isnan(a).all()}

    def set_own_cell_parameters(self, params: dict[str, Any]) -> None:
        """Restore what :meth:`own_cell_parameters` gave: each (C,) array, NaN where a cell
        takes the model's."""
        for name, values in params.items():
            if name not in self.CELL_PARAMETERS:
                raise InvalidParameterError(f"no cell parameter {name!r}; the parameters are {self.CELL_PARAMETERS}")
            # NaN: that cell takes the model's; the core refuses any other bad value by cell.
            self._core.set_cell_param(self.CELL_PARAMETERS.index(name), _cell_values(name, values, self.n_cells))

    def cell_energies(self, kappa: float | VertexModel, chi: float | None = None) -> np.ndarray:
        """(C,) each cell's energy e_i (its own parameters where it has them), K_A A0^2."""
        return self._core.cell_energies(vertex_model(kappa, chi))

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
            raise InvalidParameterError(
                f"fixed must be a ({self.n_vertices}, 2) bool array, got {held.dtype} {held.shape}"
            )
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
    ) -> Relaxation:
        """Relax in place to mechanical equilibrium; returns a :class:`Relaxation`, the named
        tuple (iterations, residual).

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
                raise InvalidParameterError(
                    f"fixed must be a ({self.n_vertices}, 2) bool array, got {fixed.dtype} {fixed.shape}"
                )
            fixed = np.ascontiguousarray(fixed)
        return Relaxation(*self._core.relax(model, opts, fixed))

    # -- drawing (matplotlib, imported on first use) ----------------------------------------

    def plot(
        self,
        ax: Any = None,
        color: Any = None,
        *,
        cmap: str | Any = "viridis",
        norm: Any = None,
        edgecolor: Any = "k",
        linewidth: float = 0.3,
    ) -> Any:
        """Draw every cell as a polygon on ``ax`` (a matplotlib Axes; None: on a new Figure,
        made without pyplot, so the backend never changes). Returns the Axes; the cells are its
        last collection (``ax.collections[-1]``, e.g. for ``fig.colorbar``).

        ``color`` is None (light grey), one matplotlib colour for every cell, or one number per
        cell (e.g. ``t.areas()`` or a stress component), mapped through ``cmap`` and ``norm``;
        NaN values are drawn in the colour map's "bad" colour (transparent by default). A
        periodic tissue is drawn with its cells unwrapped (:meth:`cell_polygons`)."""
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure

        if ax is None:
            ax = Figure(figsize=(6.0, 6.0 * _aspect(self))).subplots()
        pc = PolyCollection(self.cell_polygons(), edgecolors=edgecolor, linewidths=linewidth)
        values = None if color is None or isinstance(color, str) else np.asarray(color)
        if values is not None and values.ndim == 1 and values.dtype.kind in "iuf":
            if len(values) != self.n_cells:
                raise InvalidParameterError(f"color has {len(values)} values but the tissue has {self.n_cells} cells")
            pc.set_array(values)
            pc.set_cmap(cmap)
            if norm is not None:
                pc.set_norm(norm)
        else:
            pc.set_facecolor("#e8e8e8" if color is None else color)
        ax.add_collection(pc)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_axis_off()
        return ax

    #: Above this many cells a notebook shows the text repr rather than a drawing (drawing 1e5
    #: polygons takes seconds).
    MAX_DRAWN_CELLS = 20_000

    def _repr_png_(self) -> bytes | None:
        """The tissue drawn, for Jupyter's rich display (None above MAX_DRAWN_CELLS cells or
        without matplotlib: the text repr is shown instead)."""
        if self.n_cells > self.MAX_DRAWN_CELLS:
            return None
        try:
            ax = self.plot()
        except ImportError:
            return None
        buf = BytesIO()
        ax.figure.savefig(buf, format="png", dpi=80, bbox_inches="tight")
        return buf.getvalue()

    def __repr__(self) -> str:
        pieces, holes = self.topology()
        return f"Tissue({self.n_cells} cells, {self.n_vertices} vertices, {self.n_edges} edges, {pieces} piece(s), {holes} hole(s))"


def _cell_values(name: str, value: Any, n: int) -> np.ndarray:
    """A number or one value per cell, as a (n,) float array (InvalidParameterError otherwise)."""
    raw = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if raw is None or raw.dtype.kind not in "iuf":  # a bool or a string is no value of a cell
        raise InvalidParameterError(
            f"{name} must be a number or one number per cell, got {type(value).__name__}"
            + (f" of {raw.dtype}" if raw is not None and raw.ndim else "")
        )
    a = raw.astype(np.float64)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise InvalidParameterError(f"{name} has shape {a.shape} but the tissue has {n} cells: give ({n},) values")
    return np.ascontiguousarray(a)


def _aspect(t: Tissue) -> float:
    """Height over width of the tissue's bounding box, clamped to [0.05, 1.5] for a figure."""
    if t.n_vertices == 0:
        return 1.0
    pts = np.concatenate(t.cell_polygons()) if t.n_cells else t.vertices
    w, h = np.ptp(pts, axis=0)
    return float(np.clip(h / w if w > 0 else 1.0, 0.05, 1.5))


def _restore_tissue(state: bytes, provenance: dict[str, Any]) -> Tissue:
    """A pickled Tissue (:meth:`Tissue.__reduce__`)."""
    t = Tissue.from_state(state)
    t.provenance = provenance
    return t
