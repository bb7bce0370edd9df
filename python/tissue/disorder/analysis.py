"""How a disordered strip necks, read from a tensile test's result (its ``curve``, ``events``,
``snapshots``, ``initial``): the bifurcation, the thread, the propagation stress, the necks,
where the neck starts and the failure mode (docs/disorder.md has the rules and the numbers
that chose their thresholds). Units: lengths in sqrt(A0), stresses in K_A A0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._tissue import Tissue
from ..grips import grip_coverage
from ..measure import cell_length, cell_width, centroids, defect_statistics, median3
from ..measure import width_profile as _width_profile
from ..stretch_config import T1_KINDS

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


def nominal_stress(result: Any) -> np.ndarray:
    """The run's nominal stress: the grip force over the tensile test's W0, the area-equivalent
    width between the grip faces, which is the width Eq 17 takes for ordered and disordered
    strips alike (docs/tensile.md, "Nominal stress")."""
    return np.asarray(result.curve["stress"], float)


def bifurcation(
    curve: Mapping[str, np.ndarray], drop: float = BIFURCATION_DROP, until: float = math.inf
) -> tuple[int, float, float]:
    """(index, lambda_T, s_T) of the necking bifurcation: the first load maximum that the
    stress then falls more than ``drop`` (a fraction) below, before it exceeds that maximum
    again, among maxima of at least half the largest stress of the run (so that round-off
    wiggles of the nearly unloaded strip do not count). T1s before it (the relaxation of a
    disordered lattice, the slip line from a defect pair) make small load drops; the
    bifurcation is the first large one. Only stretches up to ``until`` are looked at (the
    thread: a neck can collapse while the load still rises, carried by the thread). Without
    such a drop the largest stress up to ``until`` is returned. (-1, nan, nan) for an empty
    curve."""
    return _bifurcation(curve, drop, until)[:3]


def _bifurcation(
    curve: Mapping[str, np.ndarray], drop: float = BIFURCATION_DROP, until: float = math.inf
) -> tuple[int, float, float, bool]:
    """:func:`bifurcation` and whether a load drop was found (False: the largest stress)."""
    lam, s = np.asarray(curve["stretch"], float), np.asarray(curve["stress"], float)
    keep = lam <= until + 1e-12
    lam, s = lam[keep], s[keep]
    if len(s) == 0:
        return -1, math.nan, math.nan, False
    floor = 0.5 * float(s.max())
    i_max = 0
    for i in range(1, len(s)):
        if s[i] > s[i_max]:
            i_max = i
        elif s[i] < (1.0 - drop) * s[i_max] and s[i_max] >= floor and s[i_max] > 0:
            return i_max, float(lam[i_max]), float(s[i_max]), True
    i_max = int(np.argmax(s))
    return i_max, float(lam[i_max]), float(s[i_max]), False


def thread_stretch(curve: Mapping[str, np.ndarray], width: float, cells: float = THREAD_CELLS) -> float:
    """First stretch at which the narrowest cross-section (``curve["min_width"]``, grips
    excluded) is at most ``cells`` times the cell width ``width``: the neck has collapsed into
    a thread one or two cells wide. NaN if it never does."""
    w = np.asarray(curve["min_width"], float)
    hit = np.flatnonzero(w <= cells * width)
    return float(curve["stretch"][hit[0]]) if len(hit) else math.nan


def propagation_stress(
    curve: Mapping[str, np.ndarray], lambda_T: float, lambda_end: float, skip: float = PROPAGATION_SKIP
) -> float:
    """s_*: the median stress for lambda in [lambda_T + skip, lambda_end] (NaN if empty)."""
    lam, s = np.asarray(curve["stretch"], float), np.asarray(curve["stress"], float)
    if not (math.isfinite(lambda_T) and math.isfinite(lambda_end)):
        return math.nan
    sel = (lam >= lambda_T + skip) & (lam <= lambda_end)
    return float(np.median(s[sel])) if sel.any() else math.nan


def _grip_span(result: Any) -> tuple[float, float, float]:
    """(x of the left grip, initial length L0, cell length) of a run."""
    x0 = result.initial.vertices[:, 0]
    return float(x0.min()), float(np.ptp(x0)), cell_length(result.initial)


def width_profile(t: Tissue, stretch: float, result: Any) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres and widths (y-extent of the vertices) of ``t`` (a snapshot of ``result`` at
    ``stretch``) in slices of about one current cell length between the grips, the slice at
    each grip left out."""
    x_left, L0, lc = _grip_span(result)
    bins = max(4, round(L0 / lc))
    xc, w = _width_profile(t, x_left, x_left + L0 * stretch, bins)
    return xc[1:-1], w[1:-1]


def necked_regions(
    xc: np.ndarray, w: np.ndarray, fraction: float = NECK_WIDTH_FRACTION, min_bins: int = NECK_MIN_BINS
) -> list[tuple[float, float]]:
    """(x_start, x_end) of each neck in a width profile (slices about one cell length wide,
    grips left out, e.g. from :func:`width_profile`): the profile is smoothed by a running
    median of three slices; the un-necked width is its 90th percentile over the slices more
    than two slices from either grip (the clamps keep the ends wide); slices narrower than
    ``fraction`` of it are necked; one wider slice between necked ones does not separate them;
    a neck is a run of at least ``min_bins`` necked slices."""
    w = np.asarray(w, float)
    if len(w) < 3:
        return []
    ws = median3(w)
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
        lam_end = (
            (a["lambda_thread"] if math.isfinite(a["lambda_thread"]) else a["lambda_end"])
            if lambda_end is None
            else lambda_end
        )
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
    out = {"x_first_t1": math.nan, "x_bifurcation_t1": math.nan, "x_min_width": math.nan}
    x0 = centroids(result.initial)[:, 0]
    ev = result.events
    kinds = np.isin(np.asarray(ev["kind"]), T1_KINDS)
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


def classify_failure(
    lambda_T: float,
    lambda_thread: float,
    lambda_end: float,
    ruptured: bool = True,
    threshold: float = CATASTROPHIC_STRETCH,
) -> str:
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
    """ "catastrophic" (the neck collapses to a thread soon after the bifurcation, without
    propagating) or "propagating" (the necked region grows along the strip first) for a
    tensile-test result; see :func:`classify_failure` and docs/disorder.md for the threshold."""
    a = analyse_curve(result)
    return classify_failure(
        a["lambda_T"], a["lambda_thread"], a["lambda_end"], bool(result.summary.get("ruptured", False)), threshold
    )


def analyse_curve(result: Any) -> dict[str, Any]:
    """The curve-only numbers: lambda_T, s_T (:func:`bifurcation`), lambda_thread
    (:func:`thread_stretch`), lambda_end (rupture or the last stretch), s_star
    (:func:`propagation_stress` up to the thread or the end), failure_stretch (rupture, NaN if
    none), mode, and ``unresolved``: why lambda_T is NaN where the run cannot say ("" else).
    Stresses are on the area-equivalent width (:func:`nominal_stress`)."""
    c = dict(result.curve)
    c["stress"] = nominal_stress(result)
    lam_thread = thread_stretch(c, cell_width(result.initial))
    _, lam_T, s_T, dropped = _bifurcation(c, until=lam_thread if math.isfinite(lam_thread) else math.inf)
    ruptured = bool(result.summary.get("ruptured", False))
    lam_end = float(c["stretch"][-1]) if len(c["stretch"]) else math.nan
    unresolved = ""
    t1 = np.asarray(c.get("t1_count", ()))
    if not ruptured and not (len(t1) and t1[-1] > 0) and not dropped:
        # No transition, no load drop, no rupture: the strip only thinned elastically (a strip a
        # few cells wide reaches the thread width that way). Nothing necked.
        unresolved = (
            "lambda_T: no T1 transition, no load drop and no rupture: the strip stretched elastically to the end"
        )
        lam_T = s_T = lam_thread = math.nan
    end = lam_thread if math.isfinite(lam_thread) else lam_end
    out = {
        "lambda_T": lam_T,
        "s_T": s_T,
        "lambda_thread": lam_thread,
        "lambda_end": lam_end,
        "s_star": propagation_stress(c, lam_T, end),
        "failure_stretch": float(result.summary.get("failure_stretch", math.nan)) if ruptured else math.nan,
        "mode": classify_failure(lam_T, lam_thread, lam_end, ruptured),
        "unresolved": unresolved,
    }
    return out


def analyse(result: Any, site: float | None = None) -> dict[str, Any]:
    """Every per-run number as a flat dict of scalars: :func:`analyse_curve`, the number of
    necks, the neck position (:func:`neck_position`), the initial defects
    (:func:`defect_statistics` of ``result.initial``), transition counts, ruptured, stopped."""
    a: dict[str, Any] = analyse_curve(result)
    end = a["lambda_thread"] if math.isfinite(a["lambda_thread"]) else a["lambda_end"]
    a["n_necks"] = count_necks(result, a["lambda_T"], end) if math.isfinite(a["lambda_T"]) else 0
    a.update(neck_position(result, site))
    d = defect_statistics(result.initial)
    a.update(
        n_defects=d["n_defects"],
        defect_fraction=d["defect_fraction"],
        n_interior=d["n_interior"],
        n_cells_built=d["n_cells"],
    )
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
