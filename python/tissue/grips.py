"""The grips of the tensile test (docs/tensile.md, "Grips"): which vertices they hold, how much
of each end they cover, and the stress-free state of a tissue held in them.

The grips hold the boundary vertices within :data:`GRIP_DEPTH` cell lengths of each end, i.e.
the outer vertical edge of the end cell of every row of a hexagonal strip. A tissue relaxed in
its grips (:func:`relax_in_grips`) keeps its ends as they were built, so that an irregular end
is held whole. The experiments (``tissue.tensile``) and the studies built on it
(``tissue.disorder``) both use them.
"""

from __future__ import annotations

import math

import numpy as np

from ._tissue import Tissue
from .errors import ConvergenceError
from .measure import cell_length
from .params import RelaxOptions, T1Options, VertexModel
from .scene import Scene

#: The kinds of grip: "clamp" holds the end vertices in x and y, "slide" in x only.
GRIPS = ("clamp", "slide")
#: The grips hold the boundary vertices within this many cell lengths of each end (docs/tensile.md).
GRIP_DEPTH = 0.75


def grip_vertices(t: Tissue) -> tuple[np.ndarray, np.ndarray]:
    """(left, right): the vertices the grips of :func:`tissue.uniaxial_stretch` hold, the boundary
    vertices within :data:`GRIP_DEPTH` cell lengths (:func:`tissue.measure.cell_length`) of each
    end. On a hexagonal strip, the outer vertical edge of the end cell of every row. A grip
    holds the end face: an interior vertex near the end, held, would pin an edge that cannot
    be transformed when it shortens (docs/tensile.md, "Grips for any end")."""
    x = t.vertices[:, 0]
    depth = GRIP_DEPTH * cell_length(t)
    boundary = t.boundary_vertices()
    return (np.flatnonzero(boundary & (x < x.min() + depth)), np.flatnonzero(boundary & (x > x.max() - depth)))


#: Secant steps :func:`relax_in_grips` may take to unload the right grip.
MAX_GRIP_STEPS = 30


def relax_in_grips(
    t: Tissue,
    model: VertexModel,
    left: np.ndarray,
    right: np.ndarray,
    options: RelaxOptions,
    t1: T1Options | None = None,
) -> Scene:
    """Relax ``t`` in place in its grips: the vertices ``left`` and ``right`` held in x (free in
    y, as sliding grips) and the right grip moved rigidly until it carries no x-force. This is
    the stress-free state of a tissue whose ends stay where they are: straight ends stay
    straight, where relaxing free would round an irregular end off and leave a grip holding part
    of it (docs/tensile.md, "Grips"). With ``t1`` the relaxation makes transitions (grip-face
    edges merge or flip on the grip lines, docs/topology.md). Returns the scene, its groups
    "left" and "right" held in x.

    The right grip's x-force is brought below ``options.tol`` times the vertex count (the
    accuracy of a grip force: each free vertex keeps up to ``tol``) by secant steps on the grip's
    displacement; ConvergenceError after :data:`MAX_GRIP_STEPS`."""
    scene = Scene(t, model, relax=options, t1=t1 if t1 is not None else False)
    for name, group in (("left", left), ("right", right)):
        scene.set_group(name, group)
        scene.fix_group(name, True, False)
    scene.solve()
    bound = options.tol * t.n_vertices
    f0 = float(scene.reaction("right")[0])
    # A first step of 1e-3 L0 against the force, then secant steps on (u, F(u)).
    u0, u1 = 0.0, -math.copysign(1e-3 * float(np.ptp(t.vertices[:, 0])), f0)
    f1 = f0
    for _ in range(MAX_GRIP_STEPS):
        if abs(f1) < bound:
            return scene
        _stretch_to_grip(scene, t, u1 - u0)
        scene.solve()
        f1 = float(scene.reaction("right")[0])
        if f1 == f0:
            break
        u0, u1, f0 = u1, u1 - f1 * (u1 - u0) / (f1 - f0), f1
    if abs(f1) < bound:
        return scene
    raise ConvergenceError(
        f"relaxing in the grips: the right grip still carries an x-force of {f1:.3g} "
        f"(bound {bound:.3g}) after {MAX_GRIP_STEPS} secant steps"
    )


def _stretch_to_grip(scene: Scene, t: Tissue, du: float) -> None:
    """Move the right grip by ``du`` in x and the free vertices affinely with it (about the
    left end), so that no thin cell next to the grip is inverted by the move."""
    x = t.vertices
    left, right = scene.group("left"), scene.group("right")  # current indices: merges renumber
    x_left, x_right = float(x[left, 0].mean()), float(x[right, 0].mean())
    free = np.ones(len(x), dtype=bool)
    free[left] = free[right] = False
    x[free, 0] = x_left + (x[free, 0] - x_left) * (1.0 + du / (x_right - x_left))
    t.vertices = x
    scene.move_group("right", du)


def grip_coverage(t: Tissue) -> tuple[float, float]:
    """(left, right): the fraction of each end's width that the grips of
    :func:`tissue.uniaxial_stretch` (vertices within GRIP_DEPTH cell lengths of the end) hold: the
    y-span of the gripped vertices over the y-span of the tissue within two cell lengths of that
    end. Over 0.9 for a hexagonal strip (1 and 0.94 for L = 30, W = 10)."""
    v = t.vertices
    lc = cell_length(t)
    out = []
    for x, grip in zip((v[:, 0], -v[:, 0]), grip_vertices(t)):
        near = x < x.min() + 2 * lc
        span = float(np.ptp(v[near, 1]))
        out.append(float(np.ptp(v[grip, 1])) / span if span > 0 else math.nan)
    return out[0], out[1]
