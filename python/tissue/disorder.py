"""Disordered tissues and how they neck (Section 5, Figs 10, 11, S1, S2).

- :func:`voronoi_strip` builds a disordered strip (Voronoi tessellation, length along the load
  axis x) relaxed with T1s to its stress-free state; :func:`defect_statistics` counts its
  topological defects (non-hexagonal cells).
- The analysis functions read a :class:`tissue.StretchResult` (its ``curve``, ``events``,
  ``snapshots``, ``initial``): :func:`bifurcation` (the load maximum), :func:`thread_stretch`
  (the necked region has collapsed to a thread), :func:`propagation_stress`,
  :func:`neck_position`, :func:`count_necks`, :func:`failure_mode` ("catastrophic" or
  "propagating") and :func:`analyse`, which gathers them into one flat dict of scalars.
- :func:`ensemble` runs many samples through :func:`tissue.sweep.run`, one
  :func:`sample_run` each.

Rules and thresholds, and the numbers that chose them, are in docs/disorder.md. Units: lengths
in sqrt(A0), stresses in K_A A0 (tension positive).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from ._tissue import Tissue, check_parameter
from .builders import voronoi_tissue
from .defects import interior_cells
from .errors import InvalidParameterError, InvalidTissueError, TopologyError

#: Bifurcation: the load maximum that is followed by a drop of at least this fraction of it
#: before the load exceeds it again (docs/disorder.md, "Bifurcation").
BIFURCATION_DROP = 0.25
#: A thread: the narrowest cross-section is at most this many cell widths (row pitch 1.5 d of
#: a regular hexagon of the tissue's mean cell area).
THREAD_CELLS = 1.5
#: s_* is the median stress from this far past lambda_T (the drop itself is skipped) to the
#: thread (or rupture).
PROPAGATION_SKIP = 0.02
#: Failure mode: "catastrophic" when the stretch gained between the bifurcation and the
#: thread, lambda_thread - lambda_T, is below this; "propagating" otherwise.
CATASTROPHIC_STRETCH = 0.25
#: Necks: cross-sections narrower than this fraction of the un-necked width (90th percentile)
#: are necked; a neck is at least NECK_MIN_BINS consecutive necked slices one cell length wide.
NECK_WIDTH_FRACTION = 0.8
NECK_MIN_BINS = 2

MODES = ("catastrophic", "propagating", "unresolved", "none")


# --------------------------------------------------------------------------- building


def voronoi_strip(
    n_cells: int = 300,
    aspect: float = 3.0,
    seed: int = 0,
    lloyd: int = 0,
    *,
    kappa: float = 0.16,
    chi: float = 3.5,
    relax: bool = True,
    margin: float = 2.0,
    tol: float = 1e-8,
) -> Tissue:
    """A disordered strip of ``n_cells`` cells, L / W = ``aspect``, L W = ``n_cells``, length
    along the load axis x, bitwise reproducible from the arguments.

    ``relax=False``: :func:`tissue.voronoi_tissue` itself (uniform random seeds from ``seed``,
    ``lloyd`` Lloyd iterations, clipped to the L x W rectangle, mean cell area exactly 1).

    ``relax=True`` (default) gives the stress-free disordered strip (docs/disorder.md, "Straight
    ends"): the Voronoi tessellation of a rectangle ``margin`` longer at each end is relaxed
    free at ``kappa``, ``chi`` with T1 transitions (:class:`tissue.Scene`, d_T = 0.1; plain
    Voronoi cells have edges far below d_T, which collapse), which rounds its corners and ends by
    up to ~3 sqrt(A0); the ``n_cells`` cells whose centroids are nearest the middle in x are kept,
    which cuts the ends straight to within a cell, and the strip is relaxed free again (with
    T1s; if that relaxation runs away in a T1 flip-flop at the cut, the cut is moved by half a
    cell length and tried again). The grips of :func:`tissue.uniaxial_stretch` then hold most of each end
    (:func:`grip_coverage`)."""
    from .scene import Scene
    from .tensile import centroids

    if not relax:
        return voronoi_tissue(n_cells, aspect, seed=seed, lloyd=lloyd)
    kappa, chi = check_parameter("kappa", kappa), check_parameter("chi", chi)
    margin = check_parameter("margin", margin)
    n = int(n_cells)
    if n < 2:
        raise InvalidParameterError(f"n_cells must be >= 2, got {n_cells!r}")
    aspect = check_parameter("aspect", aspect, positive=True, allow_zero=False)
    width = math.sqrt(n / aspect)
    length = aspect * width
    n_big = int(round(n * (length + 2 * margin) / length))
    t = voronoi_tissue(n_big, (length + 2 * margin) / width, seed=seed, lloyd=lloyd)
    Scene(t, kappa, chi, tol=tol, t1=True).solve()
    if n_big > n:
        c = centroids(t)[:, 0]
        middle = 0.5 * (c.min() + c.max())
        error: TopologyError | None = None
        # A T1 flip-flop at the fresh cut (2 of 50 samples at N = 300: a boundary_edge and a
        # boundary_end transition on one cell undoing each other) makes the relaxation run
        # away; the cut is then moved by half a cell and tried again.
        for shift in (0.0, 0.5, -0.5, 1.0, -1.0):
            order = np.argsort(np.abs(c - middle - shift), kind="stable")
            cut = _keep_cells(t, np.sort(order[:n]))
            try:
                Scene(cut, kappa, chi, tol=tol, t1=True, max_transitions_per_solve=2000).solve()
                return cut
            except TopologyError as exc:
                error = exc
        raise TopologyError(f"relaxing the cut strip ran away for every cut tried (seed {seed}): {error}")
    return t


def _keep_cells(t: Tissue, cells: np.ndarray) -> Tissue:
    """A new tissue of the given cells only (vertices renumbered in order of first use)."""
    polys = [t.cells[int(c)] for c in cells]
    used = np.unique(np.concatenate(polys))
    remap = np.full(t.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Tissue.from_polygons(t.vertices[used], [remap[p] for p in polys])


def grip_coverage(t: Tissue) -> tuple[float, float]:
    """(left, right): the fraction of each end's width that the grips of
    :func:`tissue.uniaxial_stretch` (vertices within 0.75 cell lengths of the end) hold: the
    y-span of the gripped vertices over the y-span of the tissue within two cell lengths of that
    end. Over 0.9 for a hexagonal strip (1 and 0.94 for L = 30, W = 10)."""
    v = t.vertices
    lc = cell_length(t)
    out = []
    for x in (v[:, 0], -v[:, 0]):
        grip = x < x.min() + 0.75 * lc
        near = x < x.min() + 2 * lc
        span = float(np.ptp(v[near, 1]))
        out.append(float(np.ptp(v[grip, 1])) / span if span > 0 else math.nan)
    return out[0], out[1]


def defect_statistics(t: Tissue) -> dict[str, Any]:
    """Topological defects of a tissue: cells that are not hexagons.

    ``n_defects`` counts interior non-hexagonal cells (no vertex on the free boundary: the side
    count of a boundary cell includes its boundary edges, which says nothing about the
    lattice); this is the "number of initial defects" of Fig 11. Also: ``n_cells``,
    ``n_interior``, ``defect_fraction`` (interior), ``defect_fraction_all`` (every cell),
    ``mean_sides`` (interior; 6 for any tiling in the bulk), and the side-number distributions
    ``sides_interior`` / ``sides_all`` as {sides: count}.
    """
    sides = t.side_counts()
    inner = interior_cells(t)
    si = sides[inner]

    def dist(a: np.ndarray) -> dict[int, int]:
        n, c = np.unique(a, return_counts=True)
        return {int(k): int(v) for k, v in zip(n, c)}

    return {
        "n_cells": int(t.n_cells),
        "n_interior": int(inner.sum()),
        "n_defects": int((si != 6).sum()),
        "defect_fraction": float((si != 6).mean()) if len(si) else math.nan,
        "defect_fraction_all": float((sides != 6).mean()),
        "mean_sides": float(si.mean()) if len(si) else math.nan,
        "sides_interior": dist(si),
        "sides_all": dist(sides),
    }


def cell_width(t: Tissue) -> float:
    """Row pitch 1.5 d of a regular hexagon of the tissue's mean cell area a (d the edge,
    a = 3 sqrt(3) d^2 / 2): the width one cell row takes across the strip, sqrt(A0)."""
    a = float(t.areas().mean())
    return 1.5 * math.sqrt(2 * a / (3 * math.sqrt(3)))


def cell_length(t: Tissue) -> float:
    """sqrt(3) d for the same hexagon: the length one cell takes along a row, sqrt(A0)."""
    a = float(t.areas().mean())
    return math.sqrt(3) * math.sqrt(2 * a / (3 * math.sqrt(3)))


def mean_width(t: Tissue) -> float:
    """Area-equivalent width: total cell area over the x-extent, sqrt(A0). The width the
    nominal stress is taken over in this module (docs/disorder.md, "Nominal stress")."""
    return float(t.areas().sum() / np.ptp(t.vertices[:, 0]))


def stress_scale(result: Any) -> float:
    """Factor taking the tensile test's nominal stress (grip force over the y-extent W0 of
    the relaxed tissue) to the force over :func:`mean_width`: W0 / mean width. 1.05 for the
    30 x 10 hexagonal strip; about 1.3 for disordered strips, whose free edges are wavy, so
    that their y-extent overstates the width by a quarter."""
    w0 = result.summary.get("initial_width")
    if w0 is None:
        w0 = float(np.ptp(result.initial.vertices[:, 1]))
    return float(w0) / mean_width(result.initial)


def nominal_stress(result: Any) -> np.ndarray:
    """The run's nominal stress on the area-equivalent width (:func:`stress_scale`)."""
    return np.asarray(result.curve["stress"], float) * stress_scale(result)


# --------------------------------------------------------------------------- the curve


def bifurcation(curve: Mapping[str, np.ndarray], drop: float = BIFURCATION_DROP,
                until: float = math.inf) -> tuple[int, float, float]:
    """(index, lambda_T, s_T) of the necking bifurcation: the first load maximum that the
    stress then falls more than ``drop`` (a fraction) below, before it exceeds that maximum
    again, among maxima of at least half the largest stress of the run (so that round-off
    wiggles of the nearly unloaded strip do not count). T1s before it (the relaxation of a
    disordered lattice, the slip line from a defect pair) make small load drops; the
    bifurcation is the first large one. Only stretches up to ``until`` are looked at (the
    thread: a neck can collapse while the load still rises, carried by the thread). Without
    such a drop the largest stress up to ``until`` is returned. (-1, nan, nan) for an empty
    curve."""
    lam, s = np.asarray(curve["stretch"], float), np.asarray(curve["stress"], float)
    keep = lam <= until + 1e-12
    lam, s = lam[keep], s[keep]
    if len(s) == 0:
        return -1, math.nan, math.nan
    floor = 0.5 * float(s.max())
    i_max = 0
    for i in range(1, len(s)):
        if s[i] > s[i_max]:
            i_max = i
        elif s[i] < (1.0 - drop) * s[i_max] and s[i_max] >= floor and s[i_max] > 0:
            return i_max, float(lam[i_max]), float(s[i_max])
    i_max = int(np.argmax(s))
    return i_max, float(lam[i_max]), float(s[i_max])


def thread_stretch(curve: Mapping[str, np.ndarray], width: float, cells: float = THREAD_CELLS) -> float:
    """First stretch at which the narrowest cross-section (``curve["min_width"]``, grips
    excluded) is at most ``cells`` times the cell width ``width``: the neck has collapsed into
    a thread one or two cells wide. NaN if it never does."""
    w = np.asarray(curve["min_width"], float)
    hit = np.flatnonzero(w <= cells * width)
    return float(curve["stretch"][hit[0]]) if len(hit) else math.nan


def propagation_stress(curve: Mapping[str, np.ndarray], lambda_T: float, lambda_end: float,
                       skip: float = PROPAGATION_SKIP) -> float:
    """s_*: the median stress for lambda in [lambda_T + skip, lambda_end] (NaN if empty)."""
    lam, s = np.asarray(curve["stretch"], float), np.asarray(curve["stress"], float)
    if not (math.isfinite(lambda_T) and math.isfinite(lambda_end)):
        return math.nan
    sel = (lam >= lambda_T + skip) & (lam <= lambda_end)
    return float(np.median(s[sel])) if sel.any() else math.nan


# --------------------------------------------------------------------------- necks


def _grip_span(result: Any) -> tuple[float, float, float]:
    """(x of the left grip, initial length L0, cell length) of a run."""
    x0 = result.initial.vertices[:, 0]
    return float(x0.min()), float(np.ptp(x0)), cell_length(result.initial)


def width_profile(t: Tissue, stretch: float, result: Any) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres and widths (y-extent of the vertices) of ``t`` (a snapshot of ``result`` at
    ``stretch``) in slices of about one current cell length between the grips, the slice at
    each grip left out."""
    from .tensile import width_profile as wp

    x_left, L0, lc = _grip_span(result)
    bins = max(4, round(L0 / lc))
    xc, w = wp(t, x_left, x_left + L0 * stretch, bins)
    return xc[1:-1], w[1:-1]


def necked_regions(xc: np.ndarray, w: np.ndarray, fraction: float = NECK_WIDTH_FRACTION,
                   min_bins: int = NECK_MIN_BINS) -> list[tuple[float, float]]:
    """(x_start, x_end) of each neck in a width profile (slices about one cell length wide,
    grips left out, e.g. from :func:`width_profile`): the profile is smoothed by a running
    median of three slices; the un-necked width is its 90th percentile over the slices more
    than two slices from either grip (the clamps keep the ends wide); slices narrower than
    ``fraction`` of it are necked; one wider slice between necked ones does not separate them;
    a neck is a run of at least ``min_bins`` necked slices."""
    w = np.asarray(w, float)
    if len(w) < 3:
        return []
    ws = w.copy()
    ws[1:-1] = np.median(np.stack([w[:-2], w[1:-1], w[2:]]), axis=0)
    core = ws[2:-2] if len(ws) > 6 else ws
    ref = float(np.percentile(core, 90))
    narrow = ws < fraction * ref
    closed = narrow.copy()
    closed[1:-1] |= narrow[:-2] & narrow[2:]
    regions, i = [], 0
    while i < len(closed):
        if closed[i]:
            j = i
            while j + 1 < len(closed) and closed[j + 1]:
                j += 1
            if j - i + 1 >= min_bins:
                regions.append((float(xc[i]), float(xc[j])))
            i = j + 1
        else:
            i += 1
    return regions


def count_necks(result: Any, lambda_T: float | None = None, lambda_end: float | None = None) -> int:
    """Number of separate necks: in every snapshot with lambda_T + 0.05 <= stretch <=
    ``lambda_end`` (default: the thread, else the end of the run), the number of
    :func:`necked_regions`; the largest number seen in two consecutive such snapshots (a count
    seen once is taken as noise). When the neck collapses within 0.05 of lambda_T no snapshot
    is in that window, and the snapshot nearest ``lambda_end`` is counted instead. Several
    necks that later merge ("propagate towards each other", Fig 10b) count as several; 0 if
    the run has no snapshot after lambda_T."""
    if lambda_T is None or lambda_end is None:
        a = analyse_curve(result)
        lam_T = a["lambda_T"] if lambda_T is None else lambda_T
        lam_end = (a["lambda_thread"] if math.isfinite(a["lambda_thread"]) else a["lambda_end"]) if lambda_end is None else lambda_end
    else:
        lam_T, lam_end = lambda_T, lambda_end

    def n(snap: dict) -> int:
        xc, w = width_profile(snap["tissue"], snap["stretch"], result)
        return len(necked_regions(xc, w))

    snaps = sorted(result.snapshots, key=lambda s: s["stretch"])
    counts = [n(s) for s in snaps if lam_T + 0.05 <= s["stretch"] <= lam_end + 1e-9]
    if not counts:
        after = [s for s in snaps if s["stretch"] > lam_T]
        return n(min(after, key=lambda s: abs(s["stretch"] - lam_end))) if after else 0
    if len(counts) == 1:
        return counts[0]
    return int(max(min(p, q) for p, q in zip(counts[:-1], counts[1:])))


def neck_position(result: Any, site: float | None = None) -> dict[str, float]:
    """Where the neck starts, in the initial (material) x coordinate:

    - ``x_first_t1``: mean initial centroid x of the cells of the first loading step that
      had transitions (for a defect pair: the slip line leaving the defect);
    - ``x_bifurcation_t1``: the same for the transitions in the window lambda_T +- 0.02
      (around the load maximum; for disordered tissues, where scattered T1s start at once);
    - ``x_min_width``: in the first snapshot at least 0.05 past lambda_T, the median initial x
      of the cells whose centroids lie in the narrowest slice.

    With ``site`` (a defect's initial x) also each minus the site (``..._offset``). All NaN
    when there is nothing to measure.
    """
    from .tensile import centroids

    out = {"x_first_t1": math.nan, "x_bifurcation_t1": math.nan, "x_min_width": math.nan}
    x0 = centroids(result.initial)[:, 0]
    ev = result.events
    kinds = np.isin(np.asarray(ev["kind"]), ("bulk", "boundary_edge", "boundary_end", "rupture"))
    steps = np.asarray(ev["step"])[kinds]
    lam_T = analyse_curve(result)["lambda_T"]

    def cells_x(mask: np.ndarray) -> float:
        cs = np.concatenate([np.asarray(ev[f"cell_{k}"])[kinds][mask] for k in range(1, 5)])
        cs = cs[cs >= 0]
        return float(x0[cs].mean()) if len(cs) else math.nan

    if len(steps):
        out["x_first_t1"] = cells_x(steps == steps.min())
        if math.isfinite(lam_T):
            out["x_bifurcation_t1"] = cells_x(np.abs(np.asarray(ev["stretch"])[kinds] - lam_T) <= 0.02)
    if math.isfinite(lam_T):
        later = [s for s in result.snapshots if s["stretch"] >= lam_T + 0.05 - 1e-9]
        if later:
            snap = min(later, key=lambda s: s["stretch"])
            xc, w = width_profile(snap["tissue"], snap["stretch"], result)
            if len(w):
                i = int(np.argmin(w))
                half = 0.5 * (xc[1] - xc[0]) if len(xc) > 1 else 0.5
                c = centroids(snap["tissue"])[:, 0]
                inside = np.abs(c - xc[i]) <= half
                if inside.any():
                    out["x_min_width"] = float(np.median(x0[inside]))
    if site is not None:
        for k in list(out):
            out[k + "_offset"] = out[k] - float(site)
    return out


# --------------------------------------------------------------------------- failure mode


def classify_failure(lambda_T: float, lambda_thread: float, lambda_end: float, ruptured: bool = True,
                     threshold: float = CATASTROPHIC_STRETCH) -> str:
    """The failure-mode rule on scalars (so it can be re-applied to a stored table). The neck's
    life ends at the thread (``lambda_thread``) or, if no thread formed, at the end of the run
    (``lambda_end``: rupture, or the last stretch). Then:

    - "catastrophic" if it ended less than ``threshold`` past the bifurcation ``lambda_T``;
    - "propagating" if it lasted ``threshold`` or more;
    - "unresolved" if the run stopped (no thread, no rupture) less than ``threshold`` past
      lambda_T, so the rule cannot tell; "none" without a bifurcation.
    """
    if not math.isfinite(lambda_T):
        return "none"
    thread = math.isfinite(lambda_thread)
    end = lambda_thread if thread else lambda_end
    if end - lambda_T >= threshold:
        return "propagating"
    return "catastrophic" if thread or ruptured else "unresolved"


def failure_mode(result: Any, threshold: float = CATASTROPHIC_STRETCH) -> str:
    """"catastrophic" (the neck collapses to a thread soon after the bifurcation, without
    propagating) or "propagating" (the necked region grows along the strip first) for a
    tensile-test result; see :func:`classify_failure` and docs/disorder.md for the threshold."""
    a = analyse_curve(result)
    return classify_failure(a["lambda_T"], a["lambda_thread"], a["lambda_end"],
                            bool(result.summary.get("ruptured", False)), threshold)


def analyse_curve(result: Any) -> dict[str, Any]:
    """The curve-only numbers: lambda_T, s_T (:func:`bifurcation`), lambda_thread
    (:func:`thread_stretch`), lambda_end (rupture or the last stretch), s_star
    (:func:`propagation_stress` up to the thread or the end), failure_stretch (rupture, NaN if
    none), mode, stress_scale. Stresses are on the area-equivalent width
    (:func:`nominal_stress`)."""
    c = dict(result.curve)
    c["stress"] = nominal_stress(result)
    lam_thread = thread_stretch(c, cell_width(result.initial))
    _, lam_T, s_T = bifurcation(c, until=lam_thread if math.isfinite(lam_thread) else math.inf)
    ruptured = bool(result.summary.get("ruptured", False))
    lam_end = float(c["stretch"][-1]) if len(c["stretch"]) else math.nan
    end = lam_thread if math.isfinite(lam_thread) else lam_end
    return {
        "lambda_T": lam_T, "s_T": s_T, "lambda_thread": lam_thread, "lambda_end": lam_end,
        "s_star": propagation_stress(c, lam_T, end),
        "failure_stretch": float(result.summary.get("failure_stretch", math.nan)) if ruptured else math.nan,
        "mode": classify_failure(lam_T, lam_thread, lam_end, ruptured),
        "stress_scale": stress_scale(result),
    }


def analyse(result: Any, site: float | None = None) -> dict[str, Any]:
    """Every per-run number as a flat dict of scalars: :func:`analyse_curve`, the number of
    necks, the neck position (:func:`neck_position`), the initial defects
    (:func:`defect_statistics` of ``result.initial``), transition counts, ruptured, stopped."""
    a: dict[str, Any] = analyse_curve(result)
    end = a["lambda_thread"] if math.isfinite(a["lambda_thread"]) else a["lambda_end"]
    a["n_necks"] = count_necks(result, a["lambda_T"], end) if math.isfinite(a["lambda_T"]) else 0
    a.update(neck_position(result, site))
    d = defect_statistics(result.initial)
    a.update(n_defects=d["n_defects"], defect_fraction=d["defect_fraction"], n_interior=d["n_interior"],
             n_cells_built=d["n_cells"])
    a["grip_cover_left"], a["grip_cover_right"] = grip_coverage(result.initial)
    c = result.curve
    a["n_t1"] = int(c["t1_count"][-1]) if len(c["t1_count"]) else 0
    i_T = int(np.argmin(np.abs(c["stretch"] - a["lambda_T"]))) if math.isfinite(a["lambda_T"]) else -1
    a["n_t1_before_T"] = int(c["t1_count"][i_T]) if i_T >= 0 else 0
    a["rearranged_at_T"] = float(c["rearranged_fraction"][i_T]) if i_T >= 0 else math.nan
    a["rearranged_final"] = float(c["rearranged_fraction"][-1]) if len(c["stretch"]) else math.nan
    a["ruptured"] = bool(result.summary.get("ruptured", False))
    a["stopped"] = result.summary.get("stopped")
    return a


# --------------------------------------------------------------------------- ensembles

#: Parameters :func:`sample_run` understands, with their defaults.
SAMPLE_DEFAULTS: dict[str, Any] = {
    "seed": 0, "n_cells": 300, "aspect": 3.0, "chi": 3.5, "kappa": 0.16, "lloyd": 0,
    "step": 0.001, "max_stretch": 3.0, "snapshot_every": 0.025, "curves": None,
}


def sample_run(params: Mapping[str, Any]) -> dict[str, Any]:
    """One disordered sample, start to finish, for :func:`tissue.sweep.run`: build
    :func:`voronoi_strip` from ``seed``, ``n_cells``, ``aspect``, ``lloyd`` (relaxed at
    ``kappa``, ``chi``), stretch it (:func:`tissue.uniaxial_stretch`, ``step``, up to
    ``max_stretch``, a snapshot every ``snapshot_every``), and return :func:`analyse` plus
    ``wall_seconds`` and the ordered strip's theory values ``theory_s_T``, ``theory_s_star``,
    ``theory_lambda_T``. With ``curves`` (a folder), the run's curve, events, initial tissue and
    snapshots at lambda_T, half-way to the thread and at the thread are also saved there as
    ``<key>.npz`` (:func:`save_run`) for the figures. Unknown parameters are an error."""
    from . import theory
    from .tensile import uniaxial_stretch

    unknown = [k for k in params if k not in SAMPLE_DEFAULTS]
    if unknown:
        raise InvalidParameterError(f"unknown sample parameter(s) {', '.join(map(repr, unknown))}; "
                                    f"known: {', '.join(SAMPLE_DEFAULTS)}")
    p = {**SAMPLE_DEFAULTS, **params}
    t0 = time.perf_counter()
    t = voronoi_strip(int(p["n_cells"]), float(p["aspect"]), int(p["seed"]), int(p["lloyd"]),
                      kappa=float(p["kappa"]), chi=float(p["chi"]))
    every = float(p["snapshot_every"])
    snaps = tuple(np.round(np.arange(1.0, float(p["max_stretch"]) + 1e-9, every), 6))
    r = uniaxial_stretch(tissue=t, kappa=float(p["kappa"]), chi=float(p["chi"]), step=float(p["step"]),
                         max_stretch=float(p["max_stretch"]), snapshot_stretches=snaps)
    if r.summary.get("interrupted"):
        raise KeyboardInterrupt("tensile test interrupted")
    row = analyse(r)
    row["wall_seconds"] = time.perf_counter() - t0
    row["steps"] = int(r.summary["steps"])
    try:
        th = theory.necking(float(p["kappa"]), float(p["chi"]), 0.1)
        row.update(theory_s_T=th.s_T, theory_s_star=th.s_star, theory_lambda_T=th.lambda_T)
    except theory.TheoryError:
        row.update(theory_s_T=math.nan, theory_s_star=math.nan, theory_lambda_T=math.nan)
    if p["curves"]:
        lam_T, thread = row["lambda_T"], row["lambda_thread"]
        end = thread if math.isfinite(thread) else row["lambda_end"]
        save_run(Path(p["curves"]) / f"{sample_key(p)}.npz", r, snapshots=(lam_T, 0.5 * (lam_T + end), end))
    return {k: v for k, v in row.items() if k not in params}


def ordered_run(params: Mapping[str, Any]) -> dict[str, Any]:
    """The ordered reference for :func:`tissue.sweep.run`: a hexagonal strip (``length``,
    ``width``, default 30 x 10) stretched with ``chi``, ``kappa``, ``step``, ``max_stretch`` and
    analysed by the same rules as the disordered samples (:func:`analyse_curve`), so that
    ordered and disordered numbers compare like with like."""
    from .tensile import uniaxial_stretch

    known = {"length": 30.0, "width": 10.0, "chi": 3.5, "kappa": 0.16, "step": 0.001, "max_stretch": 3.0}
    unknown = [k for k in params if k not in known]
    if unknown:
        raise InvalidParameterError(f"unknown ordered-run parameter(s) {', '.join(map(repr, unknown))}; known: {', '.join(known)}")
    p = {**known, **params}
    t0 = time.perf_counter()
    r = uniaxial_stretch(length=float(p["length"]), width=float(p["width"]), chi=float(p["chi"]), kappa=float(p["kappa"]),
                         step=float(p["step"]), max_stretch=float(p["max_stretch"]), snapshot_stretches=(1.0,))
    row: dict[str, Any] = analyse_curve(r)
    row["wall_seconds"] = time.perf_counter() - t0
    return {k: v for k, v in row.items() if k not in params}


def sample_key(p: Mapping[str, Any]) -> str:
    """File stem for a sample's saved curve: n<N>_a<aspect>_chi<chi>_s<seed>."""
    p = {**SAMPLE_DEFAULTS, **p}
    return f"n{int(p['n_cells'])}_a{float(p['aspect']):g}_chi{float(p['chi']):g}_k{float(p['kappa']):g}_l{int(p['lloyd'])}_s{int(p['seed'])}"


def save_run(path: str | os.PathLike, result: Any, snapshots: Iterable[float] = ()) -> Path:
    """The curve (``curve_<column>``, with ``curve_nominal_stress`` the stress on the
    area-equivalent width), events (``event_<column>``), initial tissue and the snapshots
    nearest the given stretches (``snap<i>_...``) of a run, in one .npz; read it back with
    :func:`load_run`."""
    from .io import atomic_write

    arrays: dict[str, Any] = {f"curve_{k}": np.asarray(v) for k, v in result.curve.items()}
    arrays["curve_nominal_stress"] = nominal_stress(result)
    arrays.update({f"event_{k}": np.asarray(v) for k, v in result.events.items()})

    def put(prefix: str, t: Tissue, stretch: float, rearranged: np.ndarray) -> None:
        offsets, flat = t._core.cells_csr()
        arrays.update({f"{prefix}_vertices": t.vertices, f"{prefix}_offsets": np.asarray(offsets),
                       f"{prefix}_flat": np.asarray(flat), f"{prefix}_stretch": np.float64(stretch),
                       f"{prefix}_rearranged": np.asarray(rearranged, bool)})

    put("snap0", result.initial, 1.0, np.zeros(result.initial.n_cells, bool))
    wanted = [x for x in snapshots if math.isfinite(x)]
    for i, x in enumerate(wanted, start=1):
        if result.snapshots:
            snap = min(result.snapshots, key=lambda sn: abs(sn["stretch"] - x))
            put(f"snap{i}", snap["tissue"], snap["stretch"], snap["rearranged"])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def load_run(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], list[dict[str, Any]]]:
    """(curve, events, snapshots) saved by :func:`save_run`; each snapshot a dict with
    ``stretch``, ``tissue``, ``rearranged`` and ``invalid`` (the first is the initial tissue).
    A snapshot whose cells overlap (``Tissue.from_polygons`` refuses it; ``invalid`` says why)
    comes back as an object with ``vertices`` and ``cells`` only, enough to draw it."""
    with np.load(path) as z:
        curve = {k[6:]: z[k] for k in z.files if k.startswith("curve_")}
        events = {k[6:]: z[k] for k in z.files if k.startswith("event_")}
        snaps = []
        i = 0
        while f"snap{i}_vertices" in z.files:
            off, flat = z[f"snap{i}_offsets"], z[f"snap{i}_flat"]
            cells = [flat[off[c]:off[c + 1]] for c in range(len(off) - 1)]
            try:
                t: Any = Tissue.from_polygons(z[f"snap{i}_vertices"], cells)
                problem = None
            except InvalidTissueError as exc:
                # A run can fold its thread over itself (edges cross) without any check
                # noticing; keep the geometry for drawing.
                t, problem = SimpleNamespace(vertices=z[f"snap{i}_vertices"], cells=cells), str(exc)
            snaps.append({"stretch": float(z[f"snap{i}_stretch"]), "rearranged": z[f"snap{i}_rearranged"],
                          "tissue": t, "invalid": problem})
            i += 1
    return curve, events, snaps


def ensemble(
    n_samples: int,
    n_cells: int = 300,
    aspect: float = 3.0,
    chi: float = 3.5,
    kappa: float = 0.16,
    *,
    lloyd: int = 0,
    step: float = 0.001,
    max_stretch: float = 3.0,
    first_seed: int = 0,
    seeds: Iterable[int] | None = None,
    curves: str | os.PathLike | None = None,
    out: str | os.PathLike | None = None,
    resume: bool = True,
    workers: int | None = None,
    executor: Any = None,
    progress: bool = True,
) -> Any:
    """Stretch ``n_samples`` disordered strips (seeds ``first_seed`` ... or ``seeds``) through
    :func:`tissue.sweep.run` with :func:`sample_run`; returns its :class:`~tissue.sweep.SweepTable`
    (one row per sample: the parameters, n_defects, lambda_T, s_T, s_star, lambda_thread,
    failure_stretch, mode, n_necks, neck positions, wall_seconds, ...). ``out`` (a CSV) journals
    finished samples, and ``resume`` skips them when run again; ``curves`` keeps every sample's
    curve for the figures."""
    from . import sweep

    if seeds is None:
        if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
            raise InvalidParameterError(f"n_samples must be a positive integer, got {n_samples!r}")
        seeds = range(int(first_seed), int(first_seed) + int(n_samples))
    params = sweep.grid(seed=list(seeds), n_cells=int(n_cells), aspect=float(aspect), chi=float(chi),
                        kappa=float(kappa), lloyd=int(lloyd), step=float(step), max_stretch=float(max_stretch))
    if curves is not None:
        for p in params:
            p["curves"] = str(curves)
    return sweep.run(sample_run, params, executor=executor, workers=workers, progress=progress, out=out, resume=resume,
                     key=_key_without_curves)


def _key_without_curves(p: Mapping[str, Any]) -> str:
    from .sweep import default_key

    return default_key({k: v for k, v in p.items() if k != "curves"})
