"""Periodic tissues and the homogeneous uniaxial test of Section 4.1, run by the engine itself.

A periodic tissue tiles a rectangular box (Lx, Ly) with periodic boundaries (a torus: no free
boundary, V - E + F = 0). Every edge carries an integer image shift S, and its vector is
r_dest - r_origin + S * (Lx, Ly); vertex positions are stored unwrapped in any image. See
docs/periodic.md.

:func:`periodic_uniaxial` is the constitutive test the theory (``tissue.theory``) describes: a
homogeneous periodic lattice with the box length imposed along x (stretch ``lam`` relative to
the relaxed box) and the box width relaxed so that the transverse stress vanishes (s' = 0,
i.e. sum_i a_i sigma_i,yy = 0), with T1s at d_T by the same quasi-static machinery as the
strip (``Scene``: relax, transform the shortest short edge, relax again).

Units: lengths in sqrt(A0), areas in A0, energies in K_A A0^2, stresses in K_A A0 (tension
positive). The nominal stress is s = F_x / W0 with F_x = sum_i a_i sigma_i,xx / Lx the force
across the box and W0 = Ly0 the relaxed width, i.e. d(energy per initial area)/d(lam) as in
Eq 17.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from . import _core, theory
from ._tissue import Tissue, as_cells, as_vertices, check_parameter
from .errors import InvalidParameterError, InvalidTissueError

__all__ = [
    "N_FULL_FLIP",
    "PeriodicResult",
    "from_periodic_polygons",
    "hexagonal_periodic",
    "hexagonal_periodic_rotated",
    "periodic_box",
    "edge_vectors",
    "cell_polygons",
    "cells_along_axes",
    "neighbour_sets",
    "edge_orientations",
    "periodic_uniaxial",
    "rearranged_lattice_stress",
    "rearranged_stress",
]

#: Cellular-to-tissue stretch ratio when *every* edge perpendicular to x flips (two cells along
#: x for every one before): n = l_I / (2 w_I) = 1 / sqrt(3). Compare theory.N_T1 = 4 sqrt(3)/9
#: (Eq 19, three for two).
N_FULL_FLIP: float = 1.0 / math.sqrt(3.0)


def _even_int(name: str, v: object, minimum: int = 2, even: bool = False) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum or (even and v % 2):
        need = f"an {'even ' if even else ''}integer >= {minimum}"
        raise InvalidParameterError(f"{name} must be {need}, got {v!r}")
    return int(v)


# ------------------------------------------------------------------------------ builders


def from_periodic_polygons(vertices, cells, images, box: tuple[float, float]) -> Tissue:
    """A periodic tissue on the box (Lx, Ly): corner j of cell c is vertex ``cells[c][j]`` in
    image ``images[c][j]`` (two integers), i.e. at vertices[v] + image * (Lx, Ly), and each
    cell's unwrapped corners run counterclockwise. Raises InvalidTissueError unless the cells
    tile the torus exactly once (every edge shared by two cells with opposite shifts, positive
    areas summing to Lx Ly, corners summing to 2 pi around every vertex)."""
    cells = as_cells(cells)
    try:
        imgs = [[(int(a), int(b)) for a, b in np.asarray(img, dtype=np.int64).reshape(-1, 2)] for img in images]
    except (TypeError, ValueError) as exc:
        raise InvalidTissueError(f"images must be lists of integer pairs, one per cell corner: {exc}") from None
    try:
        lx, ly = (float(x) for x in box)
    except (TypeError, ValueError):
        raise InvalidTissueError(f"box must be a pair (Lx, Ly), got {box!r}") from None
    return Tissue(_core.Tissue.from_periodic_polygons(as_vertices(vertices), cells, imgs, (lx, ly)))



def hexagonal_periodic(cols: int = 4, rows: int = 4) -> Tissue:
    """A periodic ``cols`` x ``rows`` lattice of unit-area regular hexagons in the paper's
    orientation (two edges of every cell perpendicular to x, odd rows shifted by half a cell),
    on the box (cols sqrt(3) d, rows 1.5 d), d the unit hexagon's edge. ``rows`` must be even,
    ``cols`` >= 2."""
    cols = _even_int("cols", cols)
    rows = _even_int("rows", rows, even=True)
    return Tissue(_core.Tissue.hexagonal_periodic(cols, rows))


def hexagonal_periodic_rotated(cols: int = 6, rows: int = 2) -> Tissue:
    """The same lattice turned by 90 degrees, two edges of every cell *parallel* to x (the
    rearranged, armchair-along-x lattice of Sec 4.1.3): ``cols`` columns along x (even),
    ``rows`` >= 2 cells per column, box (cols 1.5 d, rows sqrt(3) d)."""
    cols = _even_int("cols", cols, even=True)
    rows = _even_int("rows", rows)
    return Tissue(_core.Tissue.hexagonal_periodic_rotated(cols, rows))


# --------------------------------------------------------------------------- measurements


def periodic_box(t: Tissue) -> tuple[float, float] | None:
    """(Lx, Ly) of a periodic tissue, None for one with free boundaries."""
    return t._core.periodic_box()


def edge_vectors(t: Tissue) -> np.ndarray:
    """(E, 2) edge vectors, with the image shift of periodic edges (edges as ``t.edges()``)."""
    return t._core.edge_vectors()


def cell_polygons(t: Tissue) -> list[np.ndarray]:
    """Each cell's corners, counterclockwise; unwrapped on a periodic tissue (a cell may reach
    outside the box)."""
    offsets, pts = t._core.cell_polygons()
    return [pts[offsets[c] : offsets[c + 1]] for c in range(len(offsets) - 1)]


def cells_along_axes(t: Tissue) -> tuple[int, int]:
    """(n_x, n_y): the fewest cells a closed chain of neighbouring cells passes through to wind
    once around the periodic box along x, and along y.

    This counts cells "along the load" topologically. The regular ``cols`` x ``rows`` lattice
    gives (cols, rows); a rotated lattice of ``m`` columns of ``r`` cells gives (m, r). Eq 19
    (three cells replace two along x) predicts (3 cols / 2, 2 rows / 3) after the T1s; flipping
    every edge perpendicular to x gives (2 cols, rows / 2).
    """
    box = periodic_box(t)
    if box is None:
        raise InvalidParameterError("cells_along_axes needs a periodic tissue")
    lbox = np.asarray(box)
    offsets, pts = t._core.cell_polygons()
    _, cedges = t._core.cell_edges_csr()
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


def neighbour_sets(t: Tissue) -> list[frozenset[int]]:
    """The cells sharing an edge with each cell (cell indices are stable across T1s)."""
    offsets, cedges = t._core.cell_edges_csr()
    n = len(offsets) - 1
    owner: dict[int, list[int]] = {}
    for c in range(n):
        for e in cedges[offsets[c] : offsets[c + 1]]:
            owner.setdefault(int(e), []).append(c)
    nb: list[set[int]] = [set() for _ in range(n)]
    for pair in owner.values():
        if len(pair) == 2:  # an edge on a free boundary has one cell
            a, b = pair
            nb[a].add(b)
            nb[b].add(a)
    return [frozenset(x) for x in nb]


def edge_orientations(t: Tissue, tol_deg: float = 15.0) -> tuple[int, int]:
    """(parallel, perpendicular): edges within ``tol_deg`` of the x axis, and of the y axis.
    The regular lattice in the paper's orientation has (0, N) for N cells; any armchair-along-x
    (rotated) lattice has (N, 0)."""
    d = edge_vectors(t)
    ang = np.degrees(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0])))
    return int(np.sum(ang < tol_deg)), int(np.sum(ang > 90.0 - tol_deg))


# ------------------------------------------------------------------ the uniaxial box test


@dataclass
class PeriodicResult:
    """The homogeneous constitutive curve of a periodic lattice under uniaxial stress.

    Per loading step (arrays of equal length): ``stretch`` lam = Lx / Lx0, ``stress`` the
    nominal s = (sum a sigma_xx / Lx) / Ly0 (K_A A0), ``lateral`` lam' = Ly / Ly0, ``sigma`` the
    (2, 2) Cauchy tissue stress sum a sigma / (Lx Ly), ``energy`` per initial area,
    ``transitions`` T1s during the step, ``cells_along`` (n_x, n_y) after it
    (:func:`cells_along_axes`), ``changed`` the fraction of cells whose neighbours differ from
    the initial lattice's, ``orientations`` (edges parallel to x, perpendicular to x; see
    :func:`edge_orientations`), ``shortest_edge``. ``box0`` = (Lx0, Ly0) is the relaxed
    reference box. ``snapshots`` hold ``step``, ``stretch``, ``box``, ``transitions`` and
    ``polygons`` (unwrapped cells) of every step with transitions and of every
    ``snapshot_every``-th step; ``events`` is the T1 log (as ``Scene.events``).
    """

    kappa: float
    chi: float
    d_t: float
    shape: tuple[int, int]
    rotated: bool
    box0: tuple[float, float]
    stretch: np.ndarray
    stress: np.ndarray
    lateral: np.ndarray
    sigma: np.ndarray
    energy: np.ndarray
    transitions: np.ndarray
    cells_along: np.ndarray
    changed: np.ndarray
    orientations: np.ndarray
    shortest_edge: np.ndarray
    snapshots: list[dict] = field(default_factory=list)
    events: dict = field(default_factory=dict)

    @property
    def t1_count(self) -> np.ndarray:
        """Cumulative T1 count per step."""
        return np.cumsum(self.transitions)

    @property
    def lambda_T(self) -> float:
        """Stretch of the first step with a T1 (nan if none)."""
        idx = np.flatnonzero(self.transitions > 0)
        return float(self.stretch[idx[0]]) if idx.size else float("nan")

    def elastic(self) -> np.ndarray:
        """Mask of the steps before the first T1."""
        idx = np.flatnonzero(self.transitions > 0)
        out = np.ones(self.stretch.shape, dtype=bool)
        if idx.size:
            out[idx[0]:] = False
        return out


def periodic_uniaxial(
    cols: int = 4,
    rows: int = 4,
    kappa: float = 0.16,
    chi: float = 3.7,
    d_t: float = 0.1,
    step: float = 1e-3,
    max_stretch: float = 2.0,
    *,
    rotated: bool = False,
    stretches: np.ndarray | None = None,
    t1: bool = True,
    t1_mode: str = "sequential",
    new_length_factor: float = 1.5,
    one_t1_per_box: bool = False,
    tol: float = 1e-10,
    stress_tol: float = 1e-11,
    snapshot_every: int | None = None,
    progress: bool = False,
) -> PeriodicResult:
    """The homogeneous uniaxial test on a periodic ``cols`` x ``rows`` lattice (docs/periodic.md).

    The lattice (``hexagonal_periodic``, or ``hexagonal_periodic_rotated`` with ``rotated``) and
    its box are first relaxed to zero stress, giving (Lx0, Ly0). Each step then imposes
    Lx = lam Lx0, lam = 1 + i ``step`` up to ``max_stretch`` (or the given ``stretches``), and
    finds Ly with sum_i a_i sigma_i,yy = 0 by a secant iteration, each iterate a quasi-static
    solve at a fixed box with T1s at ``d_t`` (``t1_mode``, ``new_length_factor`` as in
    ``Scene``), vertices following the box affinely. Converged when max |F| < ``tol`` and
    |sum a sigma_yy| / (Lx Ly) < ``stress_tol``. ``one_t1_per_box`` re-relaxes the box after
    every single T1 instead of letting the scene run its cascade at a fixed box. ``progress``
    prints one line per step; ``snapshot_every`` keeps every that many steps' polygons.
    """
    kappa = check_parameter("kappa", kappa)
    chi = check_parameter("chi", chi)
    d_t = check_parameter("d_t", d_t, positive=True, allow_zero=False)
    t = hexagonal_periodic_rotated(cols, rows) if rotated else hexagonal_periodic(cols, rows)
    if stretches is None:
        step = check_parameter("step", step, positive=True, allow_zero=False)
        max_stretch = check_parameter("max_stretch", max_stretch, positive=True, allow_zero=False)
        stretches = 1.0 + step * np.arange(int(math.floor((max_stretch - 1.0) / step + 1e-9)) + 1)
    stretches = np.asarray(stretches, dtype=float)
    if stretches.ndim != 1 or not np.all(np.isfinite(stretches)) or np.any(stretches <= 0):
        raise InvalidParameterError("stretches must be a 1-d array of finite values > 0")
    box = _core.PeriodicUniaxial(
        t._core, kappa, chi, tol=check_parameter("tol", tol, positive=True, allow_zero=False),
        t1=bool(t1), d_t=d_t, new_length_factor=check_parameter("new_length_factor", new_length_factor),
        t1_mode=t1_mode, stress_tol=check_parameter("stress_tol", stress_tol, positive=True, allow_zero=False),
        one_t1_per_box=bool(one_t1_per_box),
    )
    lx0, ly0 = box.box0
    a0 = lx0 * ly0
    rows_out: list[tuple] = []
    snapshots: list[dict] = []
    nb0 = neighbour_sets(Tissue(box.tissue()))
    topo = None
    for i, lam in enumerate(stretches):
        st = box.stretch_to(float(lam), i)
        cur = Tissue(box.tissue())
        lx, ly = st["box"]
        s_sum = np.asarray(st["stress_sum"])
        if st["transitions"] or topo is None:
            frac = float(np.mean([a != b for a, b in zip(neighbour_sets(cur), nb0)]))
            topo = (cells_along_axes(cur), frac)
        lengths = np.linalg.norm(edge_vectors(cur), axis=1)
        rows_out.append((lam, s_sum[0, 0] / lx / ly0, ly / ly0, s_sum / (lx * ly), st["energy"] / a0,
                         st["transitions"], topo[0], topo[1], edge_orientations(cur), lengths.min()))
        if st["transitions"] or (snapshot_every and i % snapshot_every == 0):
            snapshots.append({"step": i, "stretch": float(lam), "box": (lx, ly),
                              "transitions": int(st["transitions"]), "polygons": cell_polygons(cur)})
        if progress:
            print(f"lam {lam:.4f}  s {rows_out[-1][1]: .6f}  lam' {ly / ly0:.5f}  T1s {st['transitions']}"
                  f"  cells along {topo[0]}", flush=True)
    lam, s, lat, sig, en, tr, along, changed, orient, short = zip(*rows_out)
    ev = box.events()
    ev["kind"] = np.asarray(ev["kind"], dtype="U16")
    return PeriodicResult(
        kappa=kappa, chi=chi, d_t=d_t, shape=(int(cols), int(rows)), rotated=bool(rotated),
        box0=(lx0, ly0), stretch=np.asarray(lam), stress=np.asarray(s), lateral=np.asarray(lat),
        sigma=np.asarray(sig), energy=np.asarray(en), transitions=np.asarray(tr, dtype=np.int64),
        cells_along=np.asarray(along, dtype=np.int64), changed=np.asarray(changed),
        orientations=np.asarray(orient, dtype=np.int64), shortest_edge=np.asarray(short),
        snapshots=snapshots, events=ev,
    )


# ----------------------------------------------------------- rearranged lattices (Eq 19-20)


def rearranged_stress(lam, kappa: float, chi: float, n: float = theory.N_T1):
    """Uniaxial stress of a homogeneously rearranged lattice whose cells are at cellular
    stretch ``n`` lam: n s_Eq17(n lam). ``n`` = theory.N_T1 (Eq 19, three cells for two) is
    ``theory.post_t1_stress``; ``n`` = :data:`N_FULL_FLIP` is the lattice in which every edge
    perpendicular to x has flipped (two cells for one)."""
    kappa, chi = theory._params(kappa, chi)
    lam = np.asarray(lam, dtype=float)
    kk = theory._eq8_minimum(kappa, chi)
    out = n * theory._s17(n * lam, kk, kappa, chi)
    return float(out) if out.ndim == 0 else out


def rearranged_lattice_stress(lam, kappa: float, chi: float, n: float = theory.N_T1,
                              cols: int = 6, rows: int = 2, tol: float = 1e-11) -> np.ndarray:
    """The post-T1 branch by direct minimisation with the engine: the nominal stress of the
    rotated periodic lattice (``hexagonal_periodic_rotated(cols, rows)``, relaxed box, every
    vertex free, s' = 0) at tissue stretch ``lam``, when the rearrangement puts ``n`` times the
    tissue stretch on each cell. The rotated lattice is stretched to n lam relative to its own
    relaxed box (Lx0r, Ly0r). The original tissue with the same cells has the same initial
    area and length Lx0 = n Lx0r, so its width is Ly0 = Ly0r / n and
    s = (sum a sigma_xx / Lx) / Ly0 = n (sum a sigma_xx / Lx) / Ly0r.
    ``n`` = theory.N_T1 (three columns for two, Eq 19) tests ``theory.post_t1_stress``;
    ``n`` = :data:`N_FULL_FLIP` the fully flipped lattice."""
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    order = np.argsort(lam)
    t = hexagonal_periodic_rotated(cols, rows)
    box = _core.PeriodicUniaxial(t._core, check_parameter("kappa", kappa), check_parameter("chi", chi),
                                 tol=tol, t1=False, stress_tol=tol)
    _, ly0 = box.box0
    out = np.empty_like(lam)
    for i in order:
        st = box.stretch_to(float(n * lam[i]), int(i))
        out[i] = n * np.asarray(st["stress_sum"])[0, 0] / st["box"][0] / ly0
    return out
