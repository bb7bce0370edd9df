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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import theory
from ._tissue import Tissue
from ._validate import check_parameter, checked_keywords
from .builders import from_periodic_polygons, hexagonal_periodic, hexagonal_periodic_rotated
from .errors import InvalidParameterError
from .measure import cells_along_axes, edge_orientations, neighbour_sets
from .params import D_T, DEFAULT_T1, PAPER_CHI, PAPER_KAPPA, BoxOptions, RelaxOptions, T1Options, vertex_model
from .stability import lowest_modes
from .theory import rearranged_stress
from .uniaxial_box import UniaxialBox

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


def periodic_box(t: Tissue) -> tuple[float, float] | None:
    """(Lx, Ly) of a periodic tissue, None for one with free boundaries (:meth:`Tissue.periodic_box`)."""
    return t.periodic_box()


def edge_vectors(t: Tissue) -> np.ndarray:
    """(E, 2) edge vectors, with the image shift of periodic edges (:meth:`Tissue.edge_vectors`)."""
    return t.edge_vectors()


def cell_polygons(t: Tissue) -> list[np.ndarray]:
    """Each cell's unwrapped corners (:meth:`Tissue.cell_polygons`)."""
    return t.cell_polygons()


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
    #: With ``stability=True``: the lowest eigenvalue of the stiffness at each step (the Hessian
    #: of Eq (2) over the vertices at the step's box, the two translations projected out), K_A A0.
    lowest_eigenvalue: np.ndarray | None = None

    def __repr__(self) -> str:
        lt = self.lambda_T
        first = f", the first at stretch {lt:.4f}" if math.isfinite(lt) else ""
        return (
            f"PeriodicResult({self.shape[0]} x {self.shape[1]}{' rotated' if self.rotated else ''} lattice, "
            f"kappa {self.kappa:g}, chi {self.chi:g}, d_t {self.d_t:g};\n"
            f"  {len(self.stretch)} steps to stretch {self.stretch[-1]:.4f}, s from {self.stress.min():.4f} to "
            f"{self.stress.max():.4f} (K_A A0);\n"
            f"  {int(self.transitions.sum())} T1s{first}; {len(self.snapshots)} snapshots)"
        )

    def to_frame(self) -> Any:
        """The per-step curve as a ``pandas.DataFrame``: stretch, stress, lateral, sigma_xx,
        sigma_xy, sigma_yy, energy, transitions, t1_count, changed, shortest_edge (pandas is
        optional)."""
        import pandas as pd

        cols = {
            "stretch": self.stretch,
            "stress": self.stress,
            "lateral": self.lateral,
            "sigma_xx": self.sigma[:, 0, 0],
            "sigma_xy": self.sigma[:, 0, 1],
            "sigma_yy": self.sigma[:, 1, 1],
            "energy": self.energy,
            "transitions": self.transitions,
            "t1_count": self.t1_count,
            "changed": self.changed,
            "shortest_edge": self.shortest_edge,
        }
        if self.lowest_eigenvalue is not None:
            cols["lowest_eigenvalue"] = self.lowest_eigenvalue
        return pd.DataFrame(cols)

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
            out[idx[0] :] = False
        return out


@checked_keywords
def periodic_uniaxial(
    cols: int = 4,
    rows: int = 4,
    kappa: float = PAPER_KAPPA,
    chi: float = PAPER_CHI,
    d_t: float = D_T,
    step: float = 1e-3,
    max_stretch: float = 2.0,
    *,
    rotated: bool = False,
    stretches: np.ndarray | None = None,
    t1: bool = True,
    t1_mode: str = DEFAULT_T1.mode,
    new_length_factor: float = DEFAULT_T1.new_length_factor,
    one_t1_per_box: bool = False,
    tol: float = 1e-10,
    stress_tol: float = 1e-11,
    snapshot_every: int | None = None,
    progress: bool = False,
    stability: bool = False,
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
    prints one line per step; ``snapshot_every`` keeps every that many steps' polygons;
    ``stability`` records the lowest eigenvalue of the stiffness at every step
    (:func:`tissue.stability.lowest_modes`).
    """
    if snapshot_every is not None and (
        isinstance(snapshot_every, bool) or not isinstance(snapshot_every, (int, np.integer)) or snapshot_every < 1
    ):
        raise InvalidParameterError(f"snapshot_every must be None or a positive integer, got {snapshot_every!r}")
    model = vertex_model(kappa, chi)
    t1_opts = T1Options(d_t=d_t, new_length_factor=new_length_factor, mode=t1_mode) if t1 else None
    t = hexagonal_periodic_rotated(cols, rows) if rotated else hexagonal_periodic(cols, rows)
    if stretches is None:
        step = check_parameter("step", step, positive=True, allow_zero=False)
        max_stretch = check_parameter("max_stretch", max_stretch, positive=True, allow_zero=False)
        stretches = 1.0 + step * np.arange(int(math.floor((max_stretch - 1.0) / step + 1e-9)) + 1)
    stretches = np.asarray(stretches, dtype=float)
    if stretches.ndim != 1 or not np.all(np.isfinite(stretches)) or np.any(stretches <= 0):
        raise InvalidParameterError("stretches must be a 1-d array of finite values > 0")
    # Relaxes t and its box in place to the stress-free reference (the driver borrows t).
    box = UniaxialBox(
        t,
        model,
        RelaxOptions(tol=tol),
        t1_opts,
        BoxOptions(stress_tol=stress_tol, one_t1_per_box=bool(one_t1_per_box)),
    )
    lx0, ly0 = box.box0
    a0 = lx0 * ly0
    rows_out: list[tuple] = []
    snapshots: list[dict] = []
    nb0 = neighbour_sets(t)
    topo = None
    lowest: list[float] = []
    for i, lam in enumerate(stretches):
        st = box.stretch_to(float(lam), i)
        lx, ly = st["box"]
        s_sum = np.asarray(st["stress_sum"])
        if st["transitions"] or topo is None:
            frac = float(np.mean([a != b for a, b in zip(neighbour_sets(t), nb0)]))
            topo = (cells_along_axes(t), frac)
        lengths = np.linalg.norm(t.edge_vectors(), axis=1)
        rows_out.append(
            (
                lam,
                s_sum[0, 0] / lx / ly0,
                ly / ly0,
                s_sum / (lx * ly),
                st["energy"] / a0,
                st["transitions"],
                topo[0],
                topo[1],
                edge_orientations(t),
                lengths.min(),
            )
        )
        if st["transitions"] or (snapshot_every and i % snapshot_every == 0):
            snapshots.append(
                {
                    "step": i,
                    "stretch": float(lam),
                    "box": (lx, ly),
                    "transitions": int(st["transitions"]),
                    "polygons": t.cell_polygons(),
                }
            )
        if stability:
            lowest.append(lowest_modes(t, model, k=1).lowest)
        if progress:
            print(
                f"lam {lam:.4f}  s {rows_out[-1][1]: .6f}  lam' {ly / ly0:.5f}  T1s {st['transitions']}"
                f"  cells along {topo[0]}",
                flush=True,
            )
    lam, s, lat, sig, en, tr, along, changed, orient, short = zip(*rows_out)
    ev = {("stretch" if k == "load" else k): v for k, v in box.events().items()}  # the load is the stretch
    ev["kind"] = np.asarray(ev["kind"], dtype="U16")
    return PeriodicResult(
        kappa=model.kappa,
        chi=model.chi,
        d_t=float(d_t),
        shape=(int(cols), int(rows)),
        rotated=bool(rotated),
        box0=(lx0, ly0),
        stretch=np.asarray(lam),
        stress=np.asarray(s),
        lateral=np.asarray(lat),
        sigma=np.asarray(sig),
        energy=np.asarray(en),
        transitions=np.asarray(tr, dtype=np.int64),
        cells_along=np.asarray(along, dtype=np.int64),
        changed=np.asarray(changed),
        orientations=np.asarray(orient, dtype=np.int64),
        shortest_edge=np.asarray(short),
        snapshots=snapshots,
        events=ev,
        lowest_eigenvalue=np.asarray(lowest) if stability else None,
    )


# ----------------------------------------------------------- rearranged lattices (Eq 19-20)


def rearranged_lattice_stress(
    lam, kappa: float, chi: float, n: float = theory.N_T1, cols: int = 6, rows: int = 2, tol: float = 1e-11
) -> np.ndarray:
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
    box = UniaxialBox(t, vertex_model(kappa, chi), RelaxOptions(tol=tol), None, BoxOptions(stress_tol=tol))
    _, ly0 = box.box0
    out = np.empty_like(lam)
    for i in order:
        st = box.stretch_to(float(n * lam[i]), int(i))
        out[i] = n * np.asarray(st["stress_sum"])[0, 0] / st["box"][0] / ly0
    return out
