"""Stability of an equilibrium: the lowest eigenvalues and modes of the Hessian of Eq (2) under
a scene's constraints.

A quasi-static path stays on a stable branch while the stiffness (the Hessian of the energy
over the free degrees of freedom) is positive definite; the necking bifurcation of an elastic
strip is where its lowest eigenvalue crosses zero, and the shape of that eigenvector says how
the strip gives way: a symmetric neck (the two free edges move towards each other) or an
antisymmetric shear band / buckle (they move the same way). The paper's strips bifurcate by
T1s before that (docs/stability.md has the measurements).

Units: eigenvalues in K_A A0 (energy per length^2), modes normalised to unit length over the
free degrees of freedom. Rigid motions the constraints leave free (a strip held in sliding
grips can slide along y) are projected out before the spectrum is taken.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigsh, splu
from scipy.spatial import cKDTree

from ._tissue import Tissue
from ._validate import positive_int
from .errors import ConvergenceError, InvalidParameterError
from .measure import cell_length

__all__ = ["Modes", "free_mask", "lowest_modes", "mirror_partners", "mirror_symmetry", "mode_kind"]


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

    def __repr__(self) -> str:
        vals = ", ".join(f"{v:.4g}" for v in self.values[:6])
        return f"Modes({len(self.values)} modes of {self.vectors.shape[1]} vertices, eigenvalues {vals} (K_A A0), {self.n_rigid} rigid)"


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
    raise InvalidParameterError(
        f"fixed must be a ({v}, 2) bool array or a list of vertex indices, got {a.dtype} {a.shape}"
    )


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


#: Up to this many free degrees of freedom the dense symmetric solver is used (exact, and quicker
#: than Lanczos at this size); above it, shift-invert Lanczos. The dense solver is also the
#: fallback up to DENSE_FALLBACK when Lanczos does not converge (clustered near-zero spectra).
DENSE_MAX = 400
DENSE_FALLBACK = 3000


def lowest_modes(
    tissue: Tissue, kappa: Any, chi: Any = None, *, fixed: Any = None, k: int = 4, hessian: sp.spmatrix | None = None
) -> Modes:
    """The ``k`` lowest eigenvalues and modes of the Hessian of Eq (2) over the free degrees of
    freedom (``fixed`` as in :func:`free_mask`), the rigid motions the constraints leave free
    projected out.

    Small problems (<= DENSE_MAX free degrees of freedom) use the dense symmetric solver; larger
    ones shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) on the projected operator about a
    shift just below zero, from a fixed starting vector (the same input gives the same bits),
    and, if that finds negative eigenvalues, again below the lowest one found, so that the most
    negative eigenvalues of an unstable equilibrium are not missed. ``hessian`` reuses the full
    2V x 2V matrix of :meth:`Tissue.hessian` (without ``fixed``). Raises ConvergenceError if
    the eigenvalues cannot be found.
    """
    positive_int("k", k)
    free = free_mask(tissue, fixed)
    n_all = 2 * tissue.n_vertices
    h = tissue.hessian(kappa, chi) if hessian is None else sp.csr_matrix(hessian)
    if h.shape != (n_all, n_all):
        raise InvalidParameterError(
            f"hessian must be the full ({n_all}, {n_all}) matrix of Tissue.hessian "
            f"(without fixed=), got shape {h.shape}"
        )
    h = h[free][:, free]
    n = h.shape[0]
    k_eff = min(int(k), n - 1)
    if k_eff < 1:
        raise InvalidParameterError(f"the tissue has {n} free degrees of freedom: no spectrum to take")
    rigid = _rigid_modes(tissue, free)
    if n <= DENSE_MAX:
        w, u = _dense_lowest(h, rigid, k_eff)
    else:
        try:
            w, u = _sparse_lowest(h, rigid, k_eff)
        except (ArpackNoConvergence, RuntimeError) as exc:
            if n > DENSE_FALLBACK:
                raise ConvergenceError(
                    f"the lowest {k_eff} eigenvalues of the stiffness did not converge ({n} degrees of freedom): {exc}"
                ) from None
            w, u = _dense_lowest(h, rigid, k_eff)
    vec = np.zeros((k_eff, n_all))
    vec[:, free] = u.T
    return Modes(values=np.asarray(w), vectors=vec.reshape(k_eff, tissue.n_vertices, 2), n_rigid=int(rigid.shape[1]))


def _dense_lowest(h: sp.csr_matrix, rigid: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest eigenpairs of P H P on the complement of the rigid motions (dense)."""
    a = h.toarray()
    if rigid.shape[1]:
        # Project, then lift the rigid motions far above the spectrum.
        p = np.eye(len(a)) - rigid @ rigid.T
        a = p @ a @ p + (10.0 * max(np.abs(a).sum(axis=1).max(), 1.0)) * (rigid @ rigid.T)
    w, u = np.linalg.eigh(a)
    return w[:k], u[:, :k]


def _sparse_lowest(h: sp.csr_matrix, rigid: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest eigenpairs of H on the complement of the rigid motions: shift-invert Lanczos whose
    inverse operator projects the rigid motions out, H itself staying sparse."""
    n = h.shape[0]

    def project(v: np.ndarray) -> np.ndarray:
        return v - rigid @ (rigid.T @ v) if rigid.shape[1] else v

    v0 = project(np.random.default_rng(0).standard_normal(n))  # fixed: reproducible bits
    scale = max(float(abs(h).sum(axis=1).max()), 1.0)
    ncv = min(n - 1, max(4 * k, 40))

    def near(sigma: float) -> tuple[np.ndarray, np.ndarray]:
        lu = splu((h - sigma * sp.identity(n, format="csr")).tocsc())
        opinv = LinearOperator((n, n), matvec=lambda v: project(lu.solve(project(np.ravel(v)))), dtype=float)
        w, u = eigsh(h, k=k, sigma=sigma, which="LM", OPinv=opinv, v0=v0, ncv=ncv, maxiter=max(1000, 10 * n))
        order = np.argsort(w)
        return w[order], u[:, order]

    sigma = -1e-6 * scale
    w, u = near(sigma)
    if w.min() < sigma:  # negative eigenvalues: make sure none lower was missed
        w, u = near(1.5 * w.min() - 1e-6 * scale)
    return w, u


#: A vertex has a mirror partner if its image lies within this many cell lengths of a vertex.
MIRROR_TOL = 0.25
#: The tissue is mirror symmetric enough to measure against if this fraction of vertices has one.
MIRROR_MIN_FRACTION = 0.8


def mirror_partners(tissue: Tissue, axis_y: float | None = None) -> np.ndarray | None:
    """The mirror partner of every vertex about the strip's axis y = ``axis_y`` (default: the
    middle of the tissue's y-extent), for :func:`mirror_symmetry`: vertex i's image
    (x_i + s, 2 y_c - y_i) lies within MIRROR_TOL cell lengths of vertex partner[i], -1 where no
    vertex does. A hexagonal strip with an even number of rows maps onto itself only after a
    shift s of half a cell along x (and then not at its ends, where the rows end half a cell
    apart), so s is searched over one cell length and the shift that pairs the most vertices one
    to one is taken. None if fewer than MIRROR_MIN_FRACTION of the vertices find a partner (the
    tissue has no mirror symmetry to measure against)."""
    x = tissue.vertices
    yc = 0.5 * (x[:, 1].min() + x[:, 1].max()) if axis_y is None else float(axis_y)
    lc = cell_length(tissue)
    tree = cKDTree(x)
    best: np.ndarray | None = None
    for shift in np.linspace(-lc, lc, 41):
        dist, partner = tree.query(np.column_stack([x[:, 0] + shift, 2 * yc - x[:, 1]]))
        partner = np.where(dist <= MIRROR_TOL * lc, partner, -1)
        hit = partner[partner >= 0]
        if len(np.unique(hit)) != len(hit):  # not one to one
            continue
        if best is None or len(hit) > int((best >= 0).sum()):
            best = partner
    if best is None or (best >= 0).mean() < MIRROR_MIN_FRACTION:
        return None
    return best


def mirror_symmetry(
    tissue: Tissue, mode: np.ndarray, axis_y: float | None = None, partners: np.ndarray | None = None
) -> float:
    """Overlap of a displacement field with its mirror image about the strip's axis:
    <u, M u> / <u, u> over the vertices that have a mirror partner, with M the reflection of
    :func:`mirror_partners` acting on positions and on displacements ((u_x, u_y) ->
    (u_x, -u_y)). +1 for a mirror-symmetric field (a neck: the free edges move towards each
    other), -1 for an antisymmetric one (a shear band or a bending mode: both edges move the same
    way); NaN when the tissue has no mirror symmetry. ``partners`` reuses
    :func:`mirror_partners` of the same tissue for several modes."""
    u = np.asarray(mode, dtype=float).reshape(-1, 2)
    if u.shape != (tissue.n_vertices, 2):
        raise InvalidParameterError(f"mode must have shape ({tissue.n_vertices}, 2), got {np.shape(mode)}")
    if partners is None:
        partners = mirror_partners(tissue, axis_y)
    if partners is None:
        return float("nan")
    paired = partners >= 0
    v, mu = u[paired], u[partners[paired]] * np.array([1.0, -1.0])
    norm = float((v * v).sum())
    return float((v * mu).sum() / norm) if norm > 0 else float("nan")


def mode_kind(symmetry: float, threshold: float = 0.5) -> str:
    """ "symmetric" (a neck) if :func:`mirror_symmetry` is above ``threshold``,
    "antisymmetric" (a shear band or bending) if below -``threshold``, "mixed" between, and
    "unknown" for NaN (no mirror symmetry to measure against)."""
    if not np.isfinite(symmetry):
        return "unknown"
    if symmetry > threshold:
        return "symmetric"
    if symmetry < -threshold:
        return "antisymmetric"
    return "mixed"
