"""A single pentagon-heptagon defect pair (a lattice dislocation) in a hexagonal strip (Fig 9).

One bulk T1 on an edge of a regular lattice does not make one defect pair: the two cells that
lose the edge become pentagons and the two that gain it heptagons, a 5-7-5-7 quadrupole, which
is two dislocations of opposite Burgers vectors side by side (a dipole). :func:`defect_pair`
keeps one of them at the chosen site and moves the other one out of the tissue: after the T1
at the site, a T1 on the vertical edge of each further row along a 60 degree lattice line (the
slip line) glides the second dislocation one row on, until at the free edge it leaves the
lattice. What remains inside is one pentagon next to one heptagon; the exit point of the slip
line is a kink of the free boundary, where one boundary cell has five sides. :func:`slip_step`
runs the slip line through the whole strip instead (no interior defect, a kink on each free
edge): the control that separates the dislocation from the kink. docs/disorder.md explains the
choice (against a single T1, or a T1 next to the boundary) and shows the counts.

Units: lengths in sqrt(A0). Cells are "interior" when none of their vertices is on the free
boundary (:func:`interior_cells`); side counts of boundary cells count their boundary edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._tissue import Tissue
from .builders import hexagonal_strip
from .errors import InvalidParameterError, TopologyError
from .measure import centroids, edge_between, interior_cells
from .params import PAPER_CHI, PAPER_KAPPA, vertex_model

#: Directions (degrees from +x) of the slip line from the defect site to the free edge it ends
#: on: 60 up-right, 120 up-left, 240 down-left, 300 down-right.
ORIENTATIONS = (60, 120, 240, 300)


@dataclass(frozen=True)
class DefectSite:
    """Where :func:`defect_pair` put the dislocation.

    ``x``, ``y``: midpoint of the pentagon's and the heptagon's centroids in the returned
    tissue. ``pentagon``, ``heptagon``: their cell indices. ``orientation``: the slip line's
    direction (degrees). ``slip``: the cell pairs whose shared vertical edge was transformed,
    site first. ``boundary_defects``: boundary cells that are not hexagons, as {cell: sides}
    (the kink where the slip line meets the free edge).
    """

    x: float
    y: float
    pentagon: int
    heptagon: int
    orientation: int
    slip: tuple[tuple[int, int], ...] = field(repr=False)
    boundary_defects: dict[int, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """JSON-able dict of the defect site (positions in sqrt(A0))."""
        return {
            "x": self.x,
            "y": self.y,
            "pentagon": self.pentagon,
            "heptagon": self.heptagon,
            "orientation": self.orientation,
            "slip": [list(p) for p in self.slip],
            "boundary_defects": dict(self.boundary_defects),
        }


def _rows(c: np.ndarray) -> tuple[np.ndarray, float]:
    """Row index of every cell of a hexagonal strip, from its centroid's y, and the row pitch."""
    ys = np.unique(np.round(c[:, 1], 6))
    pitch = float(np.median(np.diff(ys))) if len(ys) > 1 else 1.0
    return np.rint((c[:, 1] - c[:, 1].min()) / pitch).astype(np.int64), pitch


def _vertical_edges(t: Tissue, rows: np.ndarray) -> list[tuple[int, float, int, int]]:
    """(row, midpoint x, left cell, right cell) of every edge shared by two cells of one row."""
    v, cells = t.vertices, t.cells
    out = []
    for (p, q), (c1, c2) in zip(t.edges(), t.edge_cells()):
        if c1 >= 0 and c2 >= 0 and rows[c1] == rows[c2]:
            a, b = sorted((int(c1), int(c2)), key=lambda ci: v[cells[ci]][:, 0].mean())
            out.append((int(rows[a]), 0.5 * (v[p, 0] + v[q, 0]), a, b))
    return out


def _slip_line(t: Tissue, site: tuple[float, float] | None, orientation: int, through: bool) -> list[tuple[int, int]]:
    """Cell pairs whose shared vertical edge lies on the slip line: the edge nearest ``site``
    in a row off the free edges, then one per row along ``orientation`` to the free edge (and,
    with ``through``, also the other way, to the opposite free edge)."""
    if orientation not in ORIENTATIONS:
        raise InvalidParameterError(f"orientation must be one of {ORIENTATIONS} (degrees), got {orientation!r}")
    c0 = centroids(t)
    rows, pitch = _rows(c0)
    n_rows = int(rows.max()) + 1
    if n_rows < 3:
        raise InvalidParameterError(f"a defect pair needs a strip of at least 3 rows, got {n_rows}")
    v0 = t.vertices
    x_lo, x_hi = float(v0[:, 0].min()), float(v0[:, 0].max())
    cell_len = float(np.median(np.diff(np.unique(np.round(c0[rows == 0, 0], 6)))))
    if site is None:
        site = (0.5 * (x_lo + x_hi), 0.5 * (c0[:, 1].min() + c0[:, 1].max()))
    try:
        sx, sy = float(site[0]), float(site[1])
    except (TypeError, ValueError, IndexError):
        raise InvalidParameterError(f"site must be an (x, y) pair of numbers, got {site!r}") from None
    if not (x_lo <= sx <= x_hi and c0[:, 1].min() - pitch <= sy <= c0[:, 1].max() + pitch):
        raise InvalidParameterError(
            f"site ({sx:g}, {sy:g}) is off the strip [{x_lo:.3g}, {x_hi:.3g}] x "
            f"[{c0[:, 1].min():.3g}, {c0[:, 1].max():.3g}]"
        )
    r0 = int(np.clip(round((sy - c0[:, 1].min()) / pitch), 1, n_rows - 2))
    up = orientation in (60, 120)
    dx_row = (0.5 if orientation in (60, 300) else -0.5) * cell_len
    vert = _vertical_edges(t, rows)
    in_row = {r: [e for e in vert if e[0] == r] for r in range(n_rows)}
    first = min(in_row[r0], key=lambda e: abs(e[1] - sx))
    legs = [(list(range(r0 + 1, n_rows)) if up else list(range(r0 - 1, -1, -1)), dx_row)]
    if through:  # the same lattice line on the other side of the site
        legs.append((list(range(r0 - 1, -1, -1)) if up else list(range(r0 + 1, n_rows)), -dx_row))
    slip = [(first[2], first[3])]
    xs = [first[1]]
    for path_rows, dx in legs:
        for k, r in enumerate(path_rows, start=1):
            target = first[1] + k * dx
            nearest = min(in_row[r], key=lambda ve: abs(ve[1] - target))
            if abs(nearest[1] - target) > 0.25 * cell_len:
                raise InvalidParameterError(
                    f"the slip line from ({first[1]:.3g}, row {r0}) at {orientation} degrees leaves the strip "
                    f"in row {r}, too close to a grip; move the site away from the ends"
                )
            slip.append((nearest[2], nearest[3]))
            xs.append(nearest[1])
    margin = 1.5 * cell_len
    if min(xs) < x_lo + margin or max(xs) > x_hi - margin:
        raise InvalidParameterError(
            f"the slip line spans x in [{min(xs):.3g}, {max(xs):.3g}], closer than {margin:.3g} to a grip "
            f"of the strip [{x_lo:.3g}, {x_hi:.3g}]; move the site or change the orientation"
        )
    return slip


def _apply_slip(t: Tissue, slip: list[tuple[int, int]]) -> None:
    d = float(np.median(t.edge_lengths()))
    for a, b in slip:
        edge = edge_between(t, a, b)
        if edge is None:
            raise TopologyError(f"cells {a} and {b} no longer share an edge: the slip line crossed itself")
        t.t1(edge, new_length=d)


def defect_pair(
    length: float = 30.0,
    width: float = 10.0,
    site: tuple[float, float] | None = None,
    orientation: int = 240,
    *,
    kappa: float = PAPER_KAPPA,
    chi: float = PAPER_CHI,
    relax: bool = True,
    tol: float | None = None,
) -> tuple[Tissue, DefectSite]:
    """A :func:`tissue.hexagonal_strip` with one pentagon-heptagon pair (a dislocation).

    ``site`` is the (x, y) near which to put it (default: the middle of the strip); the
    vertical edge (perpendicular to the load axis x) nearest to it, in a row that is not on the
    free edge, is the first T1. ``orientation`` (one of :data:`ORIENTATIONS`, degrees) is the
    direction of the slip line along which the partner dislocation is glided out of the tissue
    by one T1 per row; it sets the dislocation's Burgers vector (along the slip line, length one
    cell spacing) and on which free edge the boundary kink sits. With ``relax`` the tissue is
    relaxed (FIRE, no transitions, max |F| < ``tol``, default the core's) at ``kappa``, ``chi``.

    Returns the tissue and a :class:`DefectSite`. Raises InvalidParameterError if the strip is
    too small for the slip line to stay clear of the grips (1.5 cell lengths from each end) or
    the site is off the strip, and TopologyError if the construction did not leave exactly one
    interior pentagon and one interior heptagon (it always does on a hexagonal strip; the check
    guards the construction).
    """
    model = vertex_model(kappa, chi)
    t = hexagonal_strip(length, width)
    slip = _slip_line(t, site, orientation, through=False)
    _apply_slip(t, slip)
    if relax:
        t.relax(model, tol=tol)
    t.check()

    sides = t.side_counts()
    inner = interior_cells(t)
    five = np.flatnonzero(inner & (sides == 5))
    seven = np.flatnonzero(inner & (sides == 7))
    other = np.flatnonzero(inner & (sides != 5) & (sides != 6) & (sides != 7))
    if len(five) != 1 or len(seven) != 1 or len(other):
        raise TopologyError(
            f"the slip construction left interior side counts {dict(zip(*np.unique(sides[inner], return_counts=True)))}; "
            "expected one 5 and one 7"
        )
    c = centroids(t)
    mid = 0.5 * (c[five[0]] + c[seven[0]])
    bdef = {int(i): int(sides[i]) for i in np.flatnonzero(~inner & (sides != 6))}
    return t, DefectSite(float(mid[0]), float(mid[1]), int(five[0]), int(seven[0]), int(orientation), tuple(slip), bdef)


def slip_step(
    length: float = 30.0,
    width: float = 10.0,
    site: tuple[float, float] | None = None,
    orientation: int = 240,
    *,
    kappa: float = PAPER_KAPPA,
    chi: float = PAPER_CHI,
    relax: bool = True,
    tol: float | None = None,
) -> tuple[Tissue, dict[int, int]]:
    """The control for :func:`defect_pair`: the same slip line continued through the site to
    the opposite free edge, so that both dislocations of the first T1 leave the lattice. The
    interior is a perfect hexagonal lattice again; what remains are the two kinks where the
    slip line meets the free edges (one of them the kink of :func:`defect_pair`), i.e. the strip
    is sheared by one cell spacing along the line. Returns the tissue and its non-hexagonal
    boundary cells {cell: sides}. Separates the effect of the dislocation from that of the kink
    (docs/disorder.md)."""
    model = vertex_model(kappa, chi)
    t = hexagonal_strip(length, width)
    _apply_slip(t, _slip_line(t, site, orientation, through=True))
    if relax:
        t.relax(model, tol=tol)
    t.check()
    sides = t.side_counts()
    inner = interior_cells(t)
    if (sides[inner] != 6).any():
        raise TopologyError("the slip line through the strip left interior defects")
    return t, {int(i): int(sides[i]) for i in np.flatnonzero(~inner & (sides != 6))}
