"""The paper's multiscale constitutive model of a stretched hexagonal tissue (Section 4, Eqs 8-21).

Units: energies in K_A A0^2, lengths in sqrt(A0), areas in A0 (A0 = 1). Stresses are nominal,
``s`` = force per initial tissue width = d(energy per initial area)/d(lambda), in K_A A0,
tension positive.

Parameters, named as in the paper:

* ``kappa`` = K_P / (K_A A0), the rigidity ratio (Eq 2), > 0;
* ``chi`` = P0 / sqrt(A0), the shape index (Eq 2), > 0; the stress-free regular lattice is a
  stable solid only for chi < CHI_STAR;
* ``d_t``, the T1 threshold edge length (Section 4.1.3), > 0, default the paper's 0.1
  (``tissue.params.D_T``).

Geometry. The load axis x runs across the hexagons' flats: two edges of every cell are
perpendicular to x. A cell of edge d then has length l = sqrt(3) d along x and row spacing
("width") w = 1.5 d along y, and area l w = (3 sqrt(3)/2) d^2. ``lam`` and ``lam_t`` are the tissue
stretch ratios along x (length) and y (width), referred to the stress-free state; ``lam_T``
is the stretch of the T1, lambda_T (Eq 18).

The second branch of Eq (20) is *derived* here (see docs/theory.md), not copied: after the
T1s the lattice is the same honeycomb rotated by 90 degrees, with three cells along x where
there were two (Eq 19), and its energy per cell is the elastic one at the cellular stretch
n*lam, so ``s = n * s_Eq17(n*lam)``. The formula as printed is kept as
:func:`printed_post_t1_stress` for comparison; both are checked against direct minimisation
of periodic vertex-model lattices in tests/test_theory.py.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from numbers import Real

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

from .errors import TheoryError
from .params import D_T

__all__ = [
    "BRANCHES",
    "CHI_STAR",
    "N_T1",
    "TheoryError",
    "NeckingPrediction",
    "k",
    "stress_free_geometry",
    "cell_energy",
    "elastic_stresses",
    "transverse_stretch",
    "elastic_stress",
    "elastic_energy_density",
    "tangent_modulus",
    "short_edge_length",
    "lambda_T",
    "post_t1_stress",
    "post_t1_transverse_stretch",
    "post_t1_edge_lengths",
    "printed_post_t1_stress",
    "stress",
    "necking",
    "rearranged_stress",
]

#: Shape index at which a regular hexagon of unit area has zero energy, 2 sqrt(6 tan(pi/6)) (Sec 4.1.1).
CHI_STAR: float = 2.0 * math.sqrt(6.0 * math.tan(math.pi / 6.0))

#: Cellular-to-tissue stretch ratio after the T1s, n = 4 sqrt(3)/9 (Eq 19): 2 l_I = 3 n w_I.
N_T1: float = 4.0 * math.sqrt(3.0) / 9.0

BRANCHES = ("derived", "printed")

# Largest tissue stretch searched for lambda_N. Far beyond any physical stretch (cells would
# be 50 times their length); only reached by a post-T1 branch that saturates.
_LAM_MAX = 50.0
# Samples used to check that a branch is monotonic where the Maxwell construction uses it.
_MONOTONIC_SAMPLES = 801


# --------------------------------------------------------------------------- validation


def _positive(name: str, value: object) -> float:
    """``value`` as a float, or TheoryError naming the parameter when it is not finite and > 0."""
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise TheoryError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    if not math.isfinite(x) or x <= 0.0:
        raise TheoryError(f"{name} must be finite and > 0, got {name}={value!r}")
    return x


def _params(kappa: object, chi: object) -> tuple[float, float]:
    return _positive("kappa", kappa), _positive("chi", chi)


def _stretch(lam: object, name: str = "lam") -> np.ndarray:
    """Stretch ratios as a float array; TheoryError if any is not finite and > 0."""
    a = np.asarray(lam, dtype=float)
    bad = ~np.isfinite(a) | (a <= 0.0)
    if np.any(bad):
        raise TheoryError(f"{name} must be finite and > 0, got {name}={float(a[bad].ravel()[0])!r}")
    return a


def _out(a: np.ndarray):
    """A float for 0-d results, the array otherwise."""
    return float(a) if np.ndim(a) == 0 else a


def _check_branch(branch: str) -> str:
    if branch not in BRANCHES:
        raise TheoryError(f"branch must be one of {BRANCHES}, got branch={branch!r}")
    return branch


# --------------------------------------------------------------- stress-free state (Eqs 8-10)


def _eq8_minimum(kappa: float, chi: float) -> float:
    """Positive root of Eq 8 that is a minimum of e_I(k); no parameter validation.

    Eq 8 is the cubic 2k^3 + (kappa chi*^2 - 2) k - kappa chi* chi = 0 (de_I/dk = 0 with
    e_I = [(k^2 - 1)^2 + kappa (k chi* - chi)^2]/2); d^2e_I/dk^2 = 6k^2 - 2 + kappa chi*^2.
    """
    cs = CHI_STAR
    coeffs = [2.0, 0.0, kappa * cs**2 - 2.0, -kappa * cs * chi]
    roots = np.roots(coeffs)
    real = roots[np.abs(roots.imag) <= 1e-9 * max(1.0, float(np.max(np.abs(roots))))].real
    candidates = []
    for r in real:
        for _ in range(3):  # Newton polish of the eigenvalue-based root
            f = np.polyval(coeffs, r)
            fp = 6.0 * r * r + kappa * cs**2 - 2.0
            if fp != 0.0:
                r -= f / fp
        if r > 0.0 and 6.0 * r * r - 2.0 + kappa * cs**2 > 0.0:
            candidates.append(float(r))
    if not candidates:
        raise TheoryError(
            f"Eq 8 has no positive root that is an energy minimum for kappa={kappa!r}, chi={chi!r} "
            f"(real roots: {sorted(float(r) for r in real)})"
        )
    # Several minima can only occur for chi < 0; take the lowest energy one.
    return min(candidates, key=lambda r: (r * r - 1.0) ** 2 + kappa * (r * cs - chi) ** 2)


def k(kappa: float, chi: float) -> float:
    """Relative edge length k = 6 d_I / chi* of the stress-free regular hexagon (Eq 8).

    The real root of 2k(k^2 - 1) + chi* kappa (k chi* - chi) = 0 at which the cell energy
    e_I(k) is a minimum. For kappa > 0 and chi > 0 there is exactly one positive root and it is
    a minimum (the roots sum to 0 and multiply to kappa chi* chi / 2 > 0, so the other two are
    negative or complex). k < 1 for chi < chi*, k = 1 at chi = chi*.

    Raises TheoryError for invalid parameters or when no positive minimum exists.
    """
    return _eq8_minimum(*_params(kappa, chi))


def stress_free_geometry(kappa: float, chi: float) -> dict:
    """Stress-free regular hexagon (Eqs 9-10).

    Returns a dict with ``k`` (Eq 8), edge ``d_I`` = k chi*/6, area ``a_I`` = k^2, perimeter
    ``p_I`` = k chi*, length along x ``l_I`` = sqrt(3) d_I = k chi*/(2 sqrt 3), row spacing along y
    ``w_I`` = 1.5 d_I = k chi*/4 (lengths in sqrt(A0), area in A0), interior angle ``theta_I`` =
    2 pi/3 (rad) and cell energy ``e_I`` (K_A A0^2, Eq 2).
    """
    kappa, chi = _params(kappa, chi)
    kk = _eq8_minimum(kappa, chi)
    d_i = kk * CHI_STAR / 6.0
    return {
        "k": kk,
        "d_I": d_i,
        "a_I": kk * kk,
        "p_I": kk * CHI_STAR,
        "l_I": math.sqrt(3.0) * d_i,
        "w_I": 1.5 * d_i,
        "theta_I": 2.0 * math.pi / 3.0,
        "e_I": 0.5 * ((kk * kk - 1.0) ** 2 + kappa * (kk * CHI_STAR - chi) ** 2),
    }


# ---------------------------------------------------------- elastic branch (Eqs 11-17)


def _lt_uniaxial(lam, kk, kappa, chi):
    """lam' solving s' = 0 (Eq 16), which is linear in lam'."""
    cs = CHI_STAR
    return (4.0 * kk * lam - kappa * kk * cs**2 * lam + 2.0 * kappa * cs * chi) / (
        kk * (4.0 * kk**2 * lam**2 + kappa * cs**2)
    )


def _s17(lam, kk, kappa, chi):
    """Eq 17 as printed."""
    cs = CHI_STAR
    return (
        2.0
        * kappa
        * cs
        * (cs - 2.0 * kk * chi * lam + kk**2 * cs * lam**2)
        * (kappa * cs * (-chi + kk * cs * lam) + 2.0 * kk * lam * (-1.0 + kk**2 * lam**2))
        / (kk * (kappa * cs**2 + 4.0 * kk**2 * lam**2) ** 2)
    )


def _e12(lam, lam_t, kk, kappa, chi):
    """Eq 12 at theta = 120 degrees, f(theta) = sqrt(3): e per cell."""
    p = (lam + lam_t) * kk * CHI_STAR / 2.0
    return 0.5 * (lam * lam_t * kk**2 - 1.0) ** 2 + 0.5 * kappa * (p - chi) ** 2


def _check_domain(lam, lam_t, what):
    bad = lam_t <= 0.0
    if np.any(bad):
        i = np.flatnonzero(np.ravel(bad))[0]
        raise TheoryError(
            f"{what}: the relaxed transverse stretch lam'={float(np.ravel(lam_t)[i]):.6g} <= 0 at "
            f"lam={float(np.ravel(lam)[i]):.6g}, outside the uniaxial branch's domain"
        )


def cell_energy(lam, lam_t, kappa: float, chi: float):
    """Energy of one isogonally deformed cell, Eq 12 with theta = 120 degrees (Eq 14), in K_A A0^2.

    a = lam lam' k^2 and p = (lam + lam') k chi*/2 (Eq 11 with f(120 deg) = sqrt(3)).
    Broadcasts over ``lam`` and ``lam_t``.
    """
    kappa, chi = _params(kappa, chi)
    lam, lam_t = _stretch(lam), _stretch(lam_t, "lam_t")
    return _out(_e12(lam, lam_t, _eq8_minimum(kappa, chi), kappa, chi))


def elastic_stresses(lam, lam_t, kappa: float, chi: float):
    """Nominal stresses (s, s') of the isogonally stretched lattice, Eqs 15-16.

    s = lam'(k^2 lam lam' - 1) + kappa chi* [-2 chi + k chi* (lam + lam')] / (4k) along x and
    s' = lam (k^2 lam lam' - 1) + (same) along y, i.e. (1/k^2) de/dlam and (1/k^2) de/dlam' of
    Eq 12 (Eq 13). Broadcasts over ``lam`` and ``lam_t``; in K_A A0.
    """
    kappa, chi = _params(kappa, chi)
    lam, lam_t = _stretch(lam), _stretch(lam_t, "lam_t")
    kk = _eq8_minimum(kappa, chi)
    line = kappa * CHI_STAR * (-2.0 * chi + kk * CHI_STAR * (lam + lam_t)) / (4.0 * kk)
    area = kk**2 * lam * lam_t - 1.0
    return _out(lam_t * area + line), _out(lam * area + line)


def transverse_stretch(lam, kappa: float, chi: float):
    """Transverse stretch lam' of the uniaxially stretched elastic lattice (s' = 0 in Eq 16).

    Eq 16 is linear in lam', so
    lam' = [4 k lam - kappa k chi*^2 lam + 2 kappa chi* chi] / [k (4 k^2 lam^2 + kappa chi*^2)].
    Raises TheoryError where lam' <= 0 (possible only for kappa > 4/chi*^2 at large lam).
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    lt = _lt_uniaxial(lam, _eq8_minimum(kappa, chi), kappa, chi)
    _check_domain(lam, lt, "transverse_stretch")
    return _out(lt)


def elastic_stress(lam, kappa: float, chi: float):
    """Uniaxial nominal stress of the elastic (pre-T1) lattice, Eq 17 (Eq 15 with s' = 0).

    Vectorised over ``lam``; s(1) = 0. Raises TheoryError where the relaxed lam' <= 0.
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    kk = _eq8_minimum(kappa, chi)
    _check_domain(lam, _lt_uniaxial(lam, kk, kappa, chi), "elastic_stress")
    return _out(_s17(lam, kk, kappa, chi))


def elastic_energy_density(lam, kappa: float, chi: float):
    """Energy per initial area psi(lam) = e(lam, lam'(lam))/k^2 along the uniaxial elastic path.

    By the envelope theorem d psi/d lam = s of Eq 17, so the integrals of Eq 21 are differences
    of psi. Includes the stress-free energy e_I/k^2 at lam = 1.
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    kk = _eq8_minimum(kappa, chi)
    lt = _lt_uniaxial(lam, kk, kappa, chi)
    _check_domain(lam, lt, "elastic_energy_density")
    return _out(_e12(lam, lt, kk, kappa, chi) / kk**2)


def _tangent(lam, kk, kappa, chi):
    """d s/d lam on the uniaxial elastic branch: (e_ll - e_ll'^2 / e_l'l') / k^2 from Eq 12."""
    lt = _lt_uniaxial(lam, kk, kappa, chi)
    q2 = kappa * (kk * CHI_STAR / 2.0) ** 2
    e_ll = kk**4 * lt**2 + q2
    e_tt = kk**4 * lam**2 + q2
    e_lt = kk**2 * (2.0 * kk**2 * lam * lt - 1.0) + q2
    return (e_ll - e_lt**2 / e_tt) / kk**2


def tangent_modulus(lam, kappa: float, chi: float):
    """Tangent modulus ds/dlam of the uniaxial elastic branch (derivative of Eq 17).

    At lam = 1 it equals (1 - k^2)(e_ll + e_ll')/e_ll with e_ll = k^4 + kappa k^2 chi*^2/4,
    e_ll' = k^2(2k^2 - 1) + kappa k^2 chi*^2/4: positive iff k < 1, i.e. chi < chi*.
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    return _out(_tangent(lam, _eq8_minimum(kappa, chi), kappa, chi))


def short_edge_length(lam, kappa: float, chi: float):
    """Length d of the two edges perpendicular to x on the uniaxial elastic branch (Sec 4.1.3).

    For the isogonal hexagon of length L = lam l_I and row spacing W = lam' w_I, the oblique
    edges have length L/sqrt(3) and rise L/(2 sqrt 3), so d = W - L/(2 sqrt 3) =
    (3 lam' - lam) d_I / 2. The text above Eq 18 prints an extra factor k, (3 lam' - lam) k d_I/2;
    Eq 18 itself follows from the formula without it (docs/theory.md).
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    kk = _eq8_minimum(kappa, chi)
    lt = _lt_uniaxial(lam, kk, kappa, chi)
    return _out((3.0 * lt - lam) * (kk * CHI_STAR / 6.0) / 2.0)


def _lambda_T(kappa: float, chi: float, d_t: float, kk: float) -> float:
    cs = CHI_STAR
    d_i = kk * cs / 6.0
    if d_t >= d_i:
        raise TheoryError(
            f"d_t={d_t!r} >= d_I={d_i:.6g}: the edges perpendicular to x are already at or below the "
            f"T1 threshold in the stress-free state, so the T1 would happen at lambda_T <= 1"
        )
    # Eq 18 rearranged as a cubic in lambda_T; it equals 6 (kappa chi*^2 + 4 k^2 lam^2)(d - d_t)/chi*.
    coeffs = [
        -2.0 * kk**3 * cs,
        -24.0 * kk**2 * d_t,
        6.0 * kk * cs - 2.0 * kappa * kk * cs**3,
        3.0 * kappa * cs**2 * chi - 6.0 * kappa * cs**2 * d_t,
    ]
    roots = np.roots(coeffs)
    real = np.sort(roots[np.abs(roots.imag) <= 1e-9 * float(np.max(np.abs(roots)))].real)
    above = real[real > 1.0]
    if above.size == 0:  # unreachable: d(1) = d_I > d_t and d -> -infinity as lam -> infinity
        raise TheoryError(f"the short edges never reach d_t={d_t!r} for lam > 1 (kappa={kappa!r}, chi={chi!r})")
    dpoly = np.polyder(coeffs)
    lam_T = float(above[0])
    for _ in range(3):  # Newton polish
        lam_T = float(lam_T - np.polyval(coeffs, lam_T) / np.polyval(dpoly, lam_T))
    return lam_T


def lambda_T(kappa: float, chi: float, d_t: float = D_T) -> float:
    """Tissue stretch at the T1 transition, Eq 18: the smallest lam > 1 with d(lam) = d_t.

    chi* [6 k lam - 2 k^3 lam^3 + kappa chi* (3 chi - 2 k chi* lam)] = 6 (kappa chi*^2 + 4 k^2 lam^2) d_t,
    i.e. :func:`short_edge_length` = d_t on the uniaxial elastic branch.
    Raises TheoryError when d_t >= d_I (T1 at lam <= 1).
    """
    kappa, chi = _params(kappa, chi)
    d_t = _positive("d_t", d_t)
    return _lambda_T(kappa, chi, d_t, _eq8_minimum(kappa, chi))


# --------------------------------------------------------------- post-T1 branch (Eqs 19-20)


def post_t1_stress(lam, kappa: float, chi: float):
    """Uniaxial nominal stress of the rearranged (post-T1) lattice, second branch of Eq 20, derived.

    After the T1s the lattice is the honeycomb rotated by 90 degrees (edges parallel to x) with
    three cells along x for every two before (Eq 19). Referred to the rotated stress-free cell
    (x-spacing w_I, y-spacing l_I) the cellular stretches are n lam and lam'/n (cell number
    conserved), the energy per cell is Eq 12 at those stretches (the free angles again relax to
    120 degrees), and s = (1/k^2) de/dlam = n s_Eq17(n lam), n = 4 sqrt(3)/9.
    Vectorised over ``lam``.
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    kk = _eq8_minimum(kappa, chi)
    _check_domain(lam, _lt_uniaxial(N_T1 * lam, kk, kappa, chi), "post_t1_stress")
    return _out(N_T1 * _s17(N_T1 * lam, kk, kappa, chi))


def post_t1_transverse_stretch(lam, kappa: float, chi: float):
    """Tissue transverse stretch lam' on the post-T1 branch: n lam'_el(n lam).

    The cellular transverse stretch (referred to l_I) relaxes to lam'_el(n lam); with 2/3 as many
    rows, the tissue width is n times it. At lam_T the width jumps from lam'_el(lam_T) to this.
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    lt = _lt_uniaxial(N_T1 * lam, _eq8_minimum(kappa, chi), kappa, chi)
    _check_domain(lam, lt, "post_t1_transverse_stretch")
    return _out(N_T1 * lt)


def post_t1_edge_lengths(lam, kappa: float, chi: float):
    """Edge lengths (d_parallel, d_oblique) of the rearranged lattice on the post-T1 branch.

    The two edges parallel to x have length (3 n lam - lam'_c) d_I/2 and the four oblique ones
    lam'_c d_I, with lam'_c = lam'_el(n lam) the cellular transverse stretch (same isogonal
    geometry as :func:`short_edge_length`, axes swapped).
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    kk = _eq8_minimum(kappa, chi)
    d_i = kk * CHI_STAR / 6.0
    lc = N_T1 * lam
    ltc = _lt_uniaxial(lc, kk, kappa, chi)
    return _out((3.0 * lc - ltc) * d_i / 2.0), _out(ltc * d_i)


def _printed(lam, kk, kappa, chi):
    cs, m = CHI_STAR, N_T1 * lam
    return (
        2.0
        * kappa
        * cs
        * (cs - 2.0 * kk * chi * m + kk**2 * cs * m**2)
        * (kappa * cs * (-chi + kk * cs * m) + 2.0 * kk * m * (-1.0 + kk**2 * m**2))
        / (math.sqrt(3.0) * kk * (kappa * cs + 4.0 * kk**2 * m**2) ** 2)
    )


def printed_post_t1_stress(lam, kappa: float, chi: float):
    """Second branch of Eq 20 exactly as printed (note kappa chi*, not kappa chi*^2, and 1/sqrt 3).

    Kept for comparison only: it does not follow from Eq 19 and the first branch; see
    :func:`post_t1_stress` and docs/theory.md.
    """
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    return _out(_printed(lam, _eq8_minimum(kappa, chi), kappa, chi))


def stress(lam, kappa: float, chi: float, d_t: float = D_T, branch: str = "derived"):
    """Uniaxial nominal stress with the T1 transition, Eq 20.

    Eq 17 for lam <= lambda_T (the T1 fires once d falls below d_t) and the post-T1 branch for
    lam > lambda_T: :func:`post_t1_stress` for ``branch="derived"`` (default),
    :func:`printed_post_t1_stress` for ``branch="printed"``. Vectorised over ``lam``.
    """
    kappa, chi = _params(kappa, chi)
    d_t = _positive("d_t", d_t)
    _check_branch(branch)
    lam = _stretch(lam)
    kk = _eq8_minimum(kappa, chi)
    lam_T = _lambda_T(kappa, chi, d_t, kk)
    post = lam > lam_T
    out = np.empty_like(lam)
    out[~post] = elastic_stress(lam[~post], kappa, chi)
    f = post_t1_stress if branch == "derived" else printed_post_t1_stress
    out[post] = f(lam[post], kappa, chi)
    return _out(out)


# ------------------------------------------------------------------ necking (Section 4.2)


@dataclass(frozen=True)
class NeckingPrediction:
    """Necking bifurcation and propagation state predicted from Eq 20 (Section 4.2).

    Stretches are tissue stretches (dimensionless), stresses nominal in K_A A0, lobe area
    (energy per initial area) in K_A A0.
    """

    kappa: float
    chi: float
    d_t: float
    branch: str  #: "derived" or "printed" second branch of Eq 20
    k: float  #: Eq 8
    lambda_T: float  #: bifurcation stretch, Eq 18
    s_T: float  #: bifurcation stress s(lambda_T), elastic side
    s_T_plus: float  #: post-T1 stress at lambda_T (bottom of the stress drop)
    s_star: float  #: propagation stress, Eq 21
    lambda_U: float  #: stretch of the un-necked region, s(lambda_U) = s_star, lambda_U < lambda_T
    lambda_N: float  #: stretch of the necked region, s(lambda_N) = s_star, lambda_N > lambda_T
    lambda_t_U: float  #: transverse stretch of the un-necked region
    lambda_t_N: float  #: transverse stretch of the necked region
    lobe_area: float  #: area of each of the two equal lobes of Fig 6b

    def as_dict(self) -> dict:
        """The predictions as a plain dict (stresses in K_A A0, stretches dimensionless)."""
        return asdict(self)


def _increasing(f: Callable, a: float, b: float) -> tuple[bool, float]:
    """Whether f rises strictly on [a, b] (sampled); else the first lam where it stops rising."""
    x = np.linspace(a, b, _MONOTONIC_SAMPLES)
    dy = np.diff(f(x))
    if np.all(dy > 0.0):
        return True, b
    return False, float(x[np.flatnonzero(dy <= 0.0)[0]])


def _maxwell(
    s_el: Callable, work_el: Callable, s_post: Callable, work_post: Callable, lam_T: float, lam_max: float = _LAM_MAX
) -> tuple[float, float, float, float]:
    """Maxwell construction, Eq 21, on a curve that jumps down at lam_T.

    ``s_el`` must rise on [1, lam_T] with s_el(1) = 0 and ``s_post`` rise after lam_T;
    ``work_*(a, b)`` is the integral of the branch from a to b. Returns
    (s_star, lambda_U, lambda_N, lobe area) or raises TheoryError with the reason.
    """
    s_t, s_tp = float(s_el(lam_T)), float(s_post(lam_T))
    if not s_tp < s_t:
        raise TheoryError(
            f"no stress drop at the T1 (s_T={s_t:.6g}, post-T1 s={s_tp:.6g}): no necking and no Maxwell solution"
        )

    def lam_u(s):
        return 1.0 if s <= 0.0 else brentq(lambda x: s_el(x) - s, 1.0, lam_T, xtol=1e-15, rtol=1e-15)

    def lam_n(s):
        if s <= s_tp:
            return lam_T
        hi = lam_T
        while s_post(hi) < s:
            if hi >= lam_max:
                return None
            hi = min(1.25 * hi, lam_max)
        return brentq(lambda x: s_post(x) - s, lam_T, hi, xtol=1e-15, rtol=1e-15)

    def lobes(s, ln):
        lu = lam_u(s)
        upper = work_el(lu, lam_T) - s * (lam_T - lu)  # above the line, lambda_U..lambda_T
        lower = s * (ln - lam_T) - work_post(lam_T, ln)  # below the line, lambda_T..lambda_N
        return upper, lower

    def g(s):
        ln = lam_n(s)
        up, lo = lobes(s, ln)
        return up - lo

    s_lo = max(s_tp, 0.0)
    if g(s_lo) <= 0.0:
        raise TheoryError(
            f"no Maxwell solution with s_* > 0: the post-T1 branch starts at s={s_tp:.6g} < 0 and the "
            "area it encloses below s = 0 already exceeds the whole elastic lobe (lambda_T too close to 1)"
        )
    if lam_n(s_t) is not None:
        s_hi = s_t
    else:
        s_hi = float(s_post(lam_max))
        up, lo = lobes(s_hi, lam_max)
        if up - lo >= 0.0:
            raise TheoryError(
                f"the post-T1 branch never reaches the propagation stress: it stays below "
                f"s={s_hi:.6g} up to lam={lam_max:g} and its lobe cannot balance the elastic one"
            )
    s_star = brentq(g, s_lo, s_hi, xtol=1e-15, rtol=1e-15)
    ln = lam_n(s_star)
    if ln is None:  # g was continuous on the bracket, so this cannot happen
        raise TheoryError(f"the post-T1 branch does not reach s_*={s_star:.6g} below lam={lam_max:g}")
    return float(s_star), float(lam_u(s_star)), float(ln), float(lobes(s_star, ln)[0])


def necking(kappa: float, chi: float, d_t: float = D_T, branch: str = "derived") -> NeckingPrediction:
    """Necking bifurcation (lambda_T, s_T) and propagation (s_*, lambda_U, lambda_N), Section 4.2.

    The bifurcation is the stress maximum of Eq 20, at the T1 (lambda_T, Eq 18); s_* solves
    Maxwell's equal-area condition, Eq 21, with s(lambda_U) = s(lambda_N) = s_*.
    ``branch`` selects the second branch of Eq 20: "derived" (default, verified by direct
    minimisation) or "printed".

    Raises TheoryError with the reason when there is no prediction: invalid parameters,
    chi >= chi* (the stress-free lattice is not stable under uniaxial load), d_t >= d_I, a
    stress maximum before the T1, no stress drop, no Maxwell solution with s_* > 0, a branch
    that is not monotonic where it is used, or a rearranged lattice with an edge below d_t.
    """
    kappa, chi = _params(kappa, chi)
    d_t = _positive("d_t", d_t)
    _check_branch(branch)
    kk = _eq8_minimum(kappa, chi)
    if chi >= CHI_STAR or kk >= 1.0:
        raise TheoryError(
            f"chi={chi!r} >= chi*={CHI_STAR:.6f} (k={kk:.6g} >= 1): the stress-free regular lattice "
            "has zero or negative uniaxial modulus, the homogeneous elastic branch is unstable"
        )
    lam_T = _lambda_T(kappa, chi, d_t, kk)

    def s_el(x):
        return _s17(x, kk, kappa, chi)

    def psi(x):  # energy per initial area along the uniaxial elastic path
        return _e12(x, _lt_uniaxial(x, kk, kappa, chi), kk, kappa, chi) / kk**2

    def work_el(a, b):
        return psi(b) - psi(a)

    x = np.linspace(1.0, lam_T, _MONOTONIC_SAMPLES)[1:]
    soft = _tangent(x, kk, kappa, chi) <= 0.0
    if np.any(soft):
        raise TheoryError(
            f"the elastic branch (Eq 17) stops rising at lam={x[np.flatnonzero(soft)[0]]:.6g}, before "
            f"the T1 at lambda_T={lam_T:.6g}: the bifurcation does not coincide with the T1"
        )

    if branch == "derived":

        def s_post(x):
            return N_T1 * _s17(N_T1 * x, kk, kappa, chi)

        def work_post(a, b):  # d/dlam psi(n lam) = n s_Eq17(n lam)
            return psi(N_T1 * b) - psi(N_T1 * a)
    else:

        def s_post(x):
            return _printed(x, kk, kappa, chi)

        def work_post(a, b):
            return quad(s_post, a, b, epsabs=1e-14, epsrel=1e-12, limit=200)[0]

    # The post-T1 lattice must exist where it is used: positive relaxed width.
    if _lt_uniaxial(N_T1 * lam_T, kk, kappa, chi) <= 0.0:
        raise TheoryError(f"the rearranged lattice has lam' <= 0 at lambda_T={lam_T:.6g}")

    s_star, lam_u, lam_n, lobe = _maxwell(s_el, work_el, s_post, work_post, lam_T)

    rising, where = _increasing(s_post, lam_T, lam_n)
    if not rising:
        raise TheoryError(
            f"the post-T1 branch stops rising at lam={where:.6g} < lambda_N={lam_n:.6g}: "
            "the Maxwell construction is ambiguous"
        )
    # Edges of the rearranged lattice on [lambda_T, lambda_N] (post_t1_edge_lengths): all must stay
    # above d_t, or the new cells would rearrange again, which the model does not describe.
    xs = np.linspace(lam_T, lam_n, 201)
    lt_c = _lt_uniaxial(N_T1 * xs, kk, kappa, chi)
    if np.any(lt_c <= 0.0):
        raise TheoryError(f"the rearranged lattice has lam' <= 0 before lambda_N={lam_n:.6g}")
    d_i = kk * CHI_STAR / 6.0
    d_par = (3.0 * N_T1 * xs - lt_c) * d_i / 2.0
    d_obl = lt_c * d_i
    if min(d_par.min(), d_obl.min()) <= d_t:
        raise TheoryError(
            f"the rearranged lattice has an edge shorter than d_t={d_t!r} on [lambda_T, lambda_N] "
            f"(parallel edges down to {d_par.min():.4g}, oblique down to {d_obl.min():.4g}): "
            "further T1s, outside the model"
        )
    return NeckingPrediction(
        kappa=kappa,
        chi=chi,
        d_t=d_t,
        branch=branch,
        k=kk,
        lambda_T=lam_T,
        s_T=float(s_el(lam_T)),
        s_T_plus=float(s_post(lam_T)),
        s_star=s_star,
        lambda_U=lam_u,
        lambda_N=lam_n,
        lambda_t_U=float(_lt_uniaxial(lam_u, kk, kappa, chi)),
        lambda_t_N=float(N_T1 * lt_c[-1]),
        lobe_area=lobe,
    )


def rearranged_stress(lam, kappa: float, chi: float, n: float = N_T1):
    """Uniaxial stress of a homogeneously rearranged lattice whose cells are at cellular
    stretch ``n`` lam: n s_Eq17(n lam). ``n`` = N_T1 (Eq 19, three cells for two) is
    :func:`post_t1_stress`; ``n`` = 1/sqrt(3) (``tissue.periodic.N_FULL_FLIP``) is the lattice
    in which every edge perpendicular to x has flipped (two cells for one)."""
    kappa, chi = _params(kappa, chi)
    lam = _stretch(lam)
    kk = _eq8_minimum(kappa, chi)
    return _out(n * _s17(n * lam, kk, kappa, chi))
