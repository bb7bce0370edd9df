"""Shaped specimens for the tensile test (issue #23, docs/heterogeneity.md): a dog-bone (wide
shoulders in the grips, a narrower gauge, smooth fillets between), a strip with a notch in one
free edge, and any shape cut from the hexagonal lattice; and mechanical disorder, per-cell
parameters drawn about the model's (:func:`mechanical_disorder`).

Every specimen is cut from the lattice of :func:`tissue.hexagonal_patch` (unit-area regular
hexagons, two edges of every cell perpendicular to the load axis x): a cell is kept when its
centroid lies inside the shape, and of what is kept the largest connected piece. The lattice
spans the shape's x-extent exactly, so both ends are the lattice's own staggered ends, which the
grips hold as on a plain strip (:func:`tissue.grips.grip_vertices`).

Each builder records what it made in ``tissue.provenance["specimen"]``: the kind, the
dimensions, and the gauge (``"gauge": [x_a, x_b]``, in the tissue's coordinates), the section
whose stretch and stress :func:`tissue.uniaxial_stretch` reports as ``summary["gauge"]``.
Lengths in sqrt(A0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ._tissue import Tissue
from ._validate import check_parameter, checked_keywords
from .builders import hexagonal_patch
from .errors import InvalidParameterError

__all__ = [
    "NOTCH_SHAPES",
    "SPREAD_PARAMETERS",
    "cut_from_lattice",
    "hexagonal_dogbone",
    "mechanical_disorder",
    "notched_strip",
]

#: The notch shapes of :func:`notched_strip`.
NOTCH_SHAPES = ("v", "u", "slit")

_D = math.sqrt(2.0 / (3.0 * math.sqrt(3.0)))  # the unit hexagon's edge
_COL = math.sqrt(3.0) * _D  # the length one cell takes along a row
_ROW = 1.5 * _D  # the row spacing


def _lattice(length: float, width: float) -> Tissue:
    """The hexagonal patch spanning length x width, its lower left corner at the origin."""
    cols = max(2, round(length / _COL))
    rows = max(2, round(width / _ROW))
    t = hexagonal_patch(cols, rows)
    v = t.vertices
    t.vertices = v - v.min(axis=0)
    return t


def cut_from_lattice(shape: Any, *, length: float | None = None, width: float | None = None) -> Tissue:
    """The cells of a hexagonal lattice whose centroids lie inside ``shape``: a shapely
    ``Polygon`` (or ``MultiPolygon``), or a function ``inside(x, y) -> bool array`` of centroid
    coordinates. The lattice covers [0, length] x [0, width] (default: the polygon's bounding
    box, which must then start at x = 0, y = 0 for the lattice to line up; give the extent for
    a function). Of the kept cells, the largest connected piece (cells sharing an edge) is
    returned; cells of other pieces are dropped. InvalidParameterError if nothing is kept."""
    if callable(shape):
        inside: Callable[[np.ndarray, np.ndarray], np.ndarray] = shape
        if length is None or width is None:
            raise InvalidParameterError("a shape given as a function needs length= and width= (the lattice's extent)")
    else:
        import shapely

        if not hasattr(shape, "bounds"):
            raise InvalidParameterError(f"shape must be a shapely polygon or a function, got {type(shape).__name__}")
        x0, y0, x1, y1 = shape.bounds
        length = x1 if length is None else length
        width = y1 if width is None else width

        def inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            return shapely.contains_xy(shape, x, y)

    length = check_parameter("length", length, positive=True, allow_zero=False)
    width = check_parameter("width", width, positive=True, allow_zero=False)
    lattice = _lattice(length, width)
    c = lattice.centroids()
    keep = np.asarray(inside(c[:, 0], c[:, 1]), dtype=bool)
    if keep.shape != (lattice.n_cells,):
        raise InvalidParameterError(f"inside(x, y) returned shape {keep.shape}, expected ({lattice.n_cells},)")
    return _subset(lattice, keep)


def _subset(t: Tissue, keep: np.ndarray) -> Tissue:
    """The largest edge-connected piece of the cells ``keep`` of ``t``, as a new tissue."""
    if not keep.any():
        raise InvalidParameterError("the shape keeps no cell of the lattice")
    ec = t.edge_cells()
    both = (ec >= 0).all(axis=1)
    a, b = ec[both, 0], ec[both, 1]
    inner = keep[a] & keep[b]
    n = t.n_cells
    graph = coo_matrix((np.ones(int(inner.sum())), (a[inner], b[inner])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label[keep], minlength=label.max() + 1)
    piece = keep & (label == int(np.argmax(sizes)))
    cells = [cell for cell, k in zip(t.cells, piece) if k]
    used = np.unique(np.concatenate(cells))
    remap = np.full(t.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Tissue.from_polygons(t.vertices[used], [remap[cell] for cell in cells])


@checked_keywords
def hexagonal_dogbone(
    gauge_length: float = 30.0,
    gauge_width: float = 10.0,
    shoulder_width: float = 20.0,
    shoulder_length: float = 8.0,
    fillet_length: float = 10.0,
) -> Tissue:
    """A dog-bone specimen (as in materials testing, e.g. ASTM D638): a gauge section of
    ``gauge_length`` x ``gauge_width`` (the paper's 30 x 10 strip by default) between two
    shoulders of ``shoulder_width`` and ``shoulder_length`` that the grips hold, joined by
    fillets of ``fillet_length`` along which the half-width rises from the gauge's to the
    shoulder's on a half cosine (zero slope at both ends, no corner to start a neck). Total
    length 2 shoulder + 2 fillet + gauge; symmetric about y = shoulder_width / 2.

    ``provenance["specimen"]["gauge"]`` is the gauge section [x_a, x_b]."""
    lg = check_parameter("gauge_length", gauge_length, positive=True, allow_zero=False)
    wg = check_parameter("gauge_width", gauge_width, positive=True, allow_zero=False)
    ws = check_parameter("shoulder_width", shoulder_width, positive=True, allow_zero=False)
    ls = check_parameter("shoulder_length", shoulder_length, positive=True, allow_zero=False)
    lf = check_parameter("fillet_length", fillet_length)
    if ws < wg:
        raise InvalidParameterError(f"shoulder_width ({ws}) must be >= gauge_width ({wg})")
    total = 2 * ls + 2 * lf + lg
    # The lattice's own length, so the gauge is centred on what is built.
    built = max(2, round(total / _COL)) * _COL + 0.5 * _COL
    mid_x, mid_y = 0.5 * built, 0.5 * ws

    def half_width(x: np.ndarray) -> np.ndarray:
        s = np.abs(x - mid_x) - 0.5 * lg  # distance beyond the gauge's end
        ramp = np.clip(s / lf, 0.0, 1.0) if lf > 0 else (s > 0).astype(float)
        return 0.5 * wg + 0.25 * (ws - wg) * (1.0 - np.cos(math.pi * ramp))

    def inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.abs(y - mid_y) <= half_width(x)

    t = cut_from_lattice(inside, length=total, width=ws)
    t.provenance["specimen"] = {
        "kind": "dogbone",
        "gauge_length": lg,
        "gauge_width": wg,
        "shoulder_width": ws,
        "shoulder_length": ls,
        "fillet_length": lf,
        "gauge": [mid_x - 0.5 * lg, mid_x + 0.5 * lg],
    }
    return t


@checked_keywords
def notched_strip(
    length: float = 30.0,
    width: float = 10.0,
    depth: float = 2.0,
    notch_width: float = 3.0,
    shape: str = "v",
    position: float = 0.5,
) -> Tissue:
    """A strip of ``length`` x ``width`` with a notch cut into its upper free edge at
    ``position`` (a fraction of the length): ``shape`` "v" (a wedge ``notch_width`` wide at the
    edge, its tip ``depth`` deep), "u" (a half ellipse of that width and depth) or "slit" (a
    rectangle). Cells whose centroids fall in the notch are removed, so the notch is resolved
    to one cell: its depth and width are those of the drawn shape, the cut edge is the
    lattice's. ``provenance["specimen"]["gauge"]`` is the middle half of the strip, as for a
    plain one."""
    length = check_parameter("length", length, positive=True, allow_zero=False)
    width = check_parameter("width", width, positive=True, allow_zero=False)
    depth = check_parameter("depth", depth)
    nw = check_parameter("notch_width", notch_width, positive=True, allow_zero=False)
    position = check_parameter("position", position)
    if shape not in NOTCH_SHAPES:
        raise InvalidParameterError(f"shape must be one of {NOTCH_SHAPES}, got {shape!r}")
    if not 0.0 < position < 1.0:
        raise InvalidParameterError(f"position must be in (0, 1), got {position}")
    probe = _lattice(length, width)
    top = float(probe.vertices[:, 1].max())
    if depth >= top:
        raise InvalidParameterError(f"depth ({depth}) must be less than the strip's width ({top:.3f})")
    span = float(np.ptp(probe.vertices[:, 0]))
    xn = position * span

    def inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        u = np.abs(x - xn) / (0.5 * nw)  # 0 at the notch's axis, 1 at its edge
        below = top - y  # depth under the upper edge
        if shape == "v":
            cut = (u < 1.0) & (below < depth * (1.0 - u))
        elif shape == "u":
            cut = (u < 1.0) & (below < depth * np.sqrt(np.clip(1.0 - u * u, 0.0, None)))
        else:
            cut = (u < 1.0) & (below < depth)
        return ~cut

    t = _subset(probe, np.asarray(inside(*probe.centroids().T)))
    t.provenance["specimen"] = {
        "kind": "notch",
        "length": length,
        "width": width,
        "depth": depth,
        "notch_width": nw,
        "shape": shape,
        "position": position,
        "notch_x": xn,
        "gauge": [0.25 * span, 0.75 * span],
    }
    return t


#: The per-cell parameters :func:`mechanical_disorder` spreads, in the order of their random
#: streams (the j of ``SeedSequence([seed, j])``).
SPREAD_PARAMETERS = ("chi", "kappa", "area_stiffness")


def mechanical_disorder(
    n_cells: int,
    *,
    kappa: float,
    chi: float,
    chi_spread: float = 0.0,
    kappa_spread: float = 0.0,
    area_stiffness_spread: float = 0.0,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Per-cell parameters drawn about the model's: x_i = x (1 + spread z_i), z_i standard
    normal, for x = ``chi``, ``kappa`` and the area stiffness k = 1 (each spread a relative
    standard deviation: 0.03 is 3 %). Returns the parameters whose spread is not zero, as
    :meth:`Tissue.set_cell_parameters` keywords, (n_cells,) arrays in cell order.

    Reproducible: each parameter is drawn from its own stream, ``numpy.random.default_rng(
    SeedSequence([seed, j]))`` with j its place in :data:`SPREAD_PARAMETERS`, so the same seed
    gives the same values bit for bit, and spreading kappa too does not change the chi drawn.
    A draw that makes a value zero or negative is refused (InvalidParameterError naming the
    cell), not redrawn or clipped, which would change the distribution's mean and spread
    without saying so: at spreads up to 10 % a negative value needs z < -10, which never
    happens. Values above chi* (a floppy cell of its own) are kept: they are the spread."""
    if isinstance(n_cells, bool) or not isinstance(n_cells, (int, np.integer)) or n_cells < 1:
        raise InvalidParameterError(f"n_cells must be a whole number >= 1, got {n_cells!r}")
    n = int(n_cells)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidParameterError(f"seed must be a whole number >= 0, got {seed!r}")
    means = {
        "chi": check_parameter("chi", chi, positive=True, allow_zero=False),
        "kappa": check_parameter("kappa", kappa, positive=True, allow_zero=False),
        "area_stiffness": 1.0,
    }
    spreads = {"chi": chi_spread, "kappa": kappa_spread, "area_stiffness": area_stiffness_spread}
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(SPREAD_PARAMETERS):
        spread = check_parameter(f"{name}_spread", spreads[name])
        if spread == 0.0:
            continue
        z = np.random.default_rng(np.random.SeedSequence([int(seed), j])).standard_normal(n)
        values = means[name] * (1.0 + spread * z)
        bad = np.flatnonzero(values <= 0.0)
        if len(bad):
            c = int(bad[0])
            raise InvalidParameterError(
                f"{name}_spread {spread:g} (seed {seed}) draws {name} = {values[c]:.4g} <= 0 for cell {c} "
                f"(z = {z[c]:.3f}); a normal spread this wide reaches values below zero, which are refused "
                "rather than redrawn or clipped: take a smaller spread"
            )
        out[name] = values
    return out
