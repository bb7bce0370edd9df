"""Stability of an equilibrium: the lowest eigenvalues and modes of the Hessian of Eq (2) under
a scene's constraints.

A quasi-static path stays on a stable branch while the stiffness (the Hessian of the energy
over the free degrees of freedom) is positive definite; the necking bifurcation of an elastic
strip is where its lowest eigenvalue crosses zero, and the shape of that eigenvector says how
the strip gives way: a symmetric neck (the two free edges move towards each other) or an
antisymmetric shear band / buckle (they move the same way). The paper's strips bifurcate by
T1s before that (docs/newton.md compares the two).

Units: eigenvalues in K_A A0 (energy per length^2), modes normalised to unit length over the
free degrees of freedom. Rigid motions the constraints leave free (a strip held in sliding
grips can slide along y) are projected out before the spectrum is taken.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import ArpackNoConvergence, eigsh
from scipy.spatial import cKDTree

from ._tissue import Tissue
from .errors import InvalidParameterError, NumericalError

__all__ = ["Modes", "free_mask", "lowest_modes", "mirror_symmetry", "mode_kind"]


@dataclass(frozen=True)
class Modes:
    """The lowest eigenpairs of a tissue's stiffness: ``values`` (k,) ascending, ``vectors``
    (k, V, 2) displacement fields (zero on fixed components), ``n_rigid`` rigid motions
    projected out."""

    values: np.ndarray
    vectors: np.ndarray
    n_rigid: int

    @property
    def lowest(self) -> float:
        """The lowest eigenvalue (K_A A0); < 0 means the equilibrium is unstable."""
        return float(self.values[0])


def free_mask(tissue: Tissue, fixed: Any = None) -> np.ndarray:
    """(2V,) bool over the degrees of freedom x0, y0, x1, y1, ...: True where free. ``fixed`` is
    None, a (V, 2) bool array (True holds that component), or a 1-d list of vertex indices held
    in both components."""
    v = tissue.n_vertices
    if fixed is None:
        return np.ones(2 * v, dtype=bool)
    a = np.asarray(fixed)
    if a.dtype == bool and a.shape == (v, 2):
        return ~a.reshape(-1)
    if a.ndim == 1 and (a.size == 0 or np.issubdtype(a.dtype, np.integer)):
        if a.size and (a.min() < 0 or a.max() >= v):
            raise InvalidParameterError(f"fixed vertex indices must be in [0, {v}), got {a.min()}..{a.max()}")
        m = np.ones((v, 2), dtype=bool)
        m[a] = False
        return m.reshape(-1)
    raise InvalidParameterError(f"fixed must be a ({v}, 2) bool array or a list of vertex indices, got {a.dtype} {a.shape}")


def _rigid_modes(tissue: Tissue, free: np.ndarray) -> np.ndarray:
    """Orthonormal columns spanning the rigid motions (translations, and the rotation of a
    tissue with no constraint at all) that the constraints leave free, restricted to the free
    degrees of freedom."""
    v = tissue.n_vertices
    held = ~free.reshape(v, 2)
    cols = []
    for axis in (0, 1):
        if not held[:, axis].any():
            u = np.zeros((v, 2))
            u[:, axis] = 1.0
            cols.append(u.reshape(-1)[free])
    if not held.any() and tissue.periodic_box() is None:
        x = tissue.vertices - tissue.vertices.mean(axis=0)
        cols.append(np.column_stack([-x[:, 1], x[:, 0]]).reshape(-1)[free])
    if not cols:
        return np.zeros((int(free.sum()), 0))
    q, _ = np.linalg.qr(np.column_stack(cols))
    return q


def lowest_modes(tissue: Tissue, kappa: Any, chi: Any = None, *, fixed: Any = None, k: int = 4,
                 hessian: sp.spmatrix | None = None) -> Modes:
    """The ``k`` lowest eigenvalues and modes of the Hessian of Eq (2) over the free degrees of
    freedom (``fixed`` as in :func:`free_mask`), rigid motions projected out.

    Small problems (<= 400 free degrees of freedom) use the dense symmetric solver; larger ones
    shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) about a shift just below zero, and, if
    that finds negative eigenvalues, again below the lowest one found, so that the most
    negative eigenvalues of an unstable equilibrium are not missed. ``hessian`` reuses a matrix
    from :meth:`Tissue.hessian`.
    """
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InvalidParameterError(f"k must be a positive integer, got {k!r}")
    free = free_mask(tissue, fixed)
    h = tissue.hessian(kappa, chi) if hessian is None else hessian
    h = sp.csr_matrix(h)[free][:, free]
    n = h.shape[0]
    rigid = _rigid_modes(tissue, free)
    # Lift the rigid motions far up the spectrum (P^T H P with a large penalty on them) so the
    # lowest modes are the tissue's own.
    scale = max(float(abs(h).sum(axis=1).max()), 1.0)
    if rigid.shape[1]:
        r = sp.csr_matrix(rigid)
        h = h + (10.0 * scale) * (r @ r.T)
    k_eff = min(int(k), n - 1)
    if k_eff < 1:
        raise InvalidParameterError(f"the tissue has {n} free degrees of freedom: no spectrum to take")
    if n <= 400:  # small: the dense solver is exact and quick
        w, u = np.linalg.eigh(h.toarray())
        w, u = w[:k_eff], u[:, :k_eff]
    else:
        sigma = -1e-6 * scale
        try:
            w, u = eigsh(h.tocsc(), k=k_eff, sigma=sigma, which="LM")
            if w.min() < sigma:  # negative eigenvalues: make sure none lower was missed
                w, u = eigsh(h.tocsc(), k=k_eff, sigma=1.5 * w.min() - 1e-6 * scale, which="LM")
        except (ArpackNoConvergence, RuntimeError) as exc:
            raise NumericalError(f"the lowest eigenvalues did not converge: {exc}") from None
        order = np.argsort(w)
        w, u = w[order], u[:, order]
    vec = np.zeros((k_eff, 2 * tissue.n_vertices))
    vec[:, free] = u.T
    return Modes(values=np.asarray(w), vectors=vec.reshape(k_eff, tissue.n_vertices, 2), n_rigid=int(rigid.shape[1]))


def mirror_symmetry(tissue: Tissue, mode: np.ndarray, axis_y: float | None = None) -> float:
    """Overlap of a displacement field with its mirror image about the strip's axis y = ``axis_y``
    (default: the middle of the tissue's y-extent): <u, M u> / <u, u> with M the reflection
    (x, y) -> (x, 2 y_c - y) acting on positions and on displacements ((u_x, u_y) -> (u_x, -u_y)).
    +1 for a mirror-symmetric field (a neck: the free edges move towards each other), -1 for an
    antisymmetric one (a shear band or buckle: both edges move the same way)."""
    x = tissue.vertices
    u = np.asarray(mode, dtype=float).reshape(-1, 2)
    if u.shape != x.shape:
        raise InvalidParameterError(f"mode must have shape ({len(x)}, 2), got {np.shape(mode)}")
    yc = 0.5 * (x[:, 1].min() + x[:, 1].max()) if axis_y is None else float(axis_y)
    mirrored = np.column_stack([x[:, 0], 2 * yc - x[:, 1]])
    # The mirror partner of each vertex: the vertex nearest to its reflected position.
    partner = cKDTree(x).query(mirrored)[1]
    mu = u[partner] * np.array([1.0, -1.0])
    norm = float((u * u).sum())
    return float((u * mu).sum() / norm) if norm > 0 else float("nan")


def mode_kind(symmetry: float, threshold: float = 0.5) -> str:
    """"symmetric" (a neck) if :func:`mirror_symmetry` is above ``threshold``,
    "antisymmetric" (a shear band) if below -``threshold``, else "mixed"."""
    if symmetry > threshold:
        return "symmetric"
    if symmetry < -threshold:
        return "antisymmetric"
    return "mixed"
