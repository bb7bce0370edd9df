"""Figures a paper would print: tissues coloured by a per-cell field, stress-stretch curves
(Figs 2, 3), and the constitutive curve with its Maxwell construction (Figs 5b, 6b).

Figures are made as :class:`matplotlib.figure.Figure` objects without pyplot, so plotting never
switches the user's backend and a notebook shows a returned Figure as it is. Figure-level
functions (:func:`fig2`, :func:`fig3`) return their Figure and also write it when given a path;
axes-level ones (:func:`draw_tissue`, :func:`stress_curve`, :func:`constitutive`) draw on the
Axes given (or a new Figure's) and return it. :func:`save` writes a figure atomically, in the
format of the file name's suffix (.png, .pdf, .svg).

House style: panel letters "(a)", "(b)" at the top left; units in parentheses, lengths in
sqrt(A0) and stresses in K_A A0; a sequential colour map for a field of one sign (sigma_xx),
a diverging one centred on 0 only where the sign matters (shear).
"""

from __future__ import annotations

from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib import colormaps
from matplotlib.colors import Normalize, TwoSlopeNorm
from matplotlib.figure import Figure

from . import theory
from ._tissue import Tissue
from .errors import TheoryError
from .io import atomic_write
from .params import D_T
from .tensile import StretchResult

STAGE_COLOURS = {"elastic": "#dbe9f6", "propagation": "#fde0c5", "stiffening": "#d9f0d3", "failure": "#f4cccc"}


class ShownFigure(Figure):
    """A :class:`matplotlib.figure.Figure` that a notebook displays as a PNG by itself: a figure
    made without pyplot is otherwise shown as its text repr unless the notebook ran
    ``%matplotlib inline`` first."""

    def _repr_png_(self) -> bytes:
        buf = BytesIO()
        self.savefig(buf, format="png", dpi=100, bbox_inches="tight")
        return buf.getvalue()


def figure(**kwargs: Any) -> Figure:
    """A new figure (``Figure(**kwargs)``, e.g. ``figsize``, ``layout``), not registered with
    pyplot: it needs no backend, is freed with its last reference, and displays itself in a
    notebook (:class:`ShownFigure`)."""
    return ShownFigure(**kwargs)


def save(fig: Figure, path: str | Path, dpi: int = 200) -> Path:
    """Write ``fig`` to ``path`` atomically, in the format of its suffix (default png)."""
    path = Path(path)
    atomic_write(path, lambda p: fig.savefig(p, dpi=dpi, bbox_inches="tight", format=path.suffix.lstrip(".") or "png"))
    return path


def stretch_figures(result: StretchResult, out: str | Path, fmt: str = "png") -> list[Path]:
    """Fig 2 and Fig 3 of a tensile test into the folder ``out`` (``fig2_necking.<fmt>``,
    ``fig3_slip_lines.<fmt>``); returns the two paths."""
    out = Path(out)
    paths = [out / f"fig2_necking.{fmt}", out / f"fig3_slip_lines.{fmt}"]
    fig2(result, paths[0])
    fig3(result, paths[1])
    return paths


def draw_tissue(ax: Axes, tissue: Tissue, values: np.ndarray | None = None, *, cmap: Any = "viridis", norm: Any = None,
                facecolor: Any = "#e8e8e8", edgecolor: Any = "k", linewidth: float = 0.3) -> PolyCollection:
    """Draw every cell as a polygon on ``ax``, filled by ``values`` (one per cell) if given
    (:meth:`tissue.Tissue.plot`). Returns the PolyCollection (pass it to ``colorbar``)."""
    tissue.plot(ax, facecolor if values is None else values, cmap=cmap, norm=norm, edgecolor=edgecolor,
                linewidth=linewidth)
    return ax.collections[-1]


def panel_letter(ax: Axes, letter: str) -> None:
    """Write "(a)", "(b)", ... above the top left corner of ``ax`` (its left-hand title, clear
    of the tick labels and of a centred title)."""
    ax.set_title(f"({letter})", loc="left", fontsize=10, fontweight="bold")


def stress_curve(ax: Axes, result: StretchResult, *, stages: bool = True, theory: bool = True, label: str | None = None,
                 mark: tuple[float, ...] = ()) -> Axes:
    """Nominal stress s against stretch lambda, with the stages of Fig 2b shaded and named, the
    theory's s_T and s_* as lines and the measured s_T marked; ``mark`` adds a dot on the curve
    at each of these stretches (e.g. the snapshots of a figure). Returns ``ax``."""
    c, sm = result.curve, result.summary
    if stages:
        for name, (a, b) in sm.get("stages", {}).items():
            ax.axvspan(a, b, color=STAGE_COLOURS[name], zorder=0, lw=0)
            ax.text(0.5 * (a + b), 0.02, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=7)
    ax.plot(c["stretch"], c["stress"], color="C3", lw=1.2, label=label or "vertex simulation")
    th = sm.get("theory", {})
    if theory and "s_star" in th:
        ax.axhline(th["s_T"], color="0.3", ls=":", lw=0.8, label=f"theory $s_T$ = {th['s_T']:.4f}")
        ax.axhline(th["s_star"], color="0.3", ls="--", lw=0.8, label=f"theory $s_*$ = {th['s_star']:.4f}")
    if np.isfinite(sm.get("s_T", np.nan)):
        ax.plot([sm["lambda_T"]], [sm["s_T"]], "v", color="k", ms=5, label=f"measured $s_T$ = {sm['s_T']:.4f}")
    if mark:
        s_at = np.interp(mark, c["stretch"], c["stress"])
        ax.plot(mark, s_at, "o", ms=4, mfc="white", mec="k", mew=0.8, zorder=5, label="snapshots in (a)")
    ax.set_xlim(1.0, float(c["stretch"][-1]))
    ax.set_ylim(bottom=min(0.0, float(np.min(c["stress"]))))
    ax.set_xlabel(r"stretch $\lambda$")
    ax.set_ylabel(r"nominal stress $s$ ($K_A A_0$)")
    ax.legend(fontsize=7, loc="upper left", framealpha=0.9, edgecolor="none")
    return ax


def fig2(result: StretchResult, path: str | Path | None = None, n_snapshots: int = 6) -> Figure:
    """Fig 2: (a) snapshots coloured by the uniaxial Cauchy stress sigma_xx, on one length
    scale, and (b) the stress-stretch curve with its four stages, the snapshots marked on it.
    Returns the Figure; also written to ``path`` if given."""
    snaps = result.snapshots[:n_snapshots]
    # Row heights from the strips' own extents (same x scale, equal aspect): no white bands.
    boxes = [np.ptp(np.concatenate(s["tissue"].cell_polygons()), axis=0) for s in snaps]
    xmin = min((s["tissue"].vertices[:, 0].min() for s in snaps), default=0.0) - 0.5
    xmax = max((s["tissue"].vertices[:, 0].max() for s in snaps), default=1.0) + 0.5
    width_in = 5.6  # the drawing width of the snapshots, inches
    heights = [max(0.25, width_in * (b[1] + 0.6) / (xmax - xmin)) for b in boxes]
    curve_in = 3.0
    fig = figure(figsize=(7.0, sum(heights) + curve_in + 0.9), layout="constrained")
    gs = fig.add_gridspec(len(snaps) + 1, 2, width_ratios=[40, 1], height_ratios=[*heights, curve_in])
    sxx = np.concatenate([s["cell_stress"][:, 0, 0] for s in snaps]) if snaps else np.zeros(1)
    # sigma_xx is tension almost everywhere: a sequential map from 0, not a diverging one
    # (which would show the stress-free strip as compression).
    norm = Normalize(vmin=min(0.0, float(np.percentile(sxx, 1))), vmax=float(np.percentile(sxx, 99)) or 1.0)
    pc = None
    for i, s in enumerate(snaps):
        ax = fig.add_subplot(gs[i, 0])
        pc = draw_tissue(ax, s["tissue"], s["cell_stress"][:, 0, 0], cmap="viridis", norm=norm, linewidth=0.2)
        ax.set_xlim(xmin, xmax)
        ax.text(-0.01, 0.5, rf"$\lambda$ = {s['stretch']:.2f}", transform=ax.transAxes, ha="right", va="center", fontsize=8)
        if i == 0:
            panel_letter(ax, "a")
    if pc is not None:
        cb = fig.colorbar(pc, cax=fig.add_subplot(gs[: len(snaps), 1]))
        cb.set_label(r"$\sigma_{xx}$ ($K_A A_0$)", fontsize=8)
        cb.ax.tick_params(labelsize=7)
    ax = fig.add_subplot(gs[-1, :])
    stress_curve(ax, result, mark=tuple(s["stretch"] for s in snaps))
    panel_letter(ax, "b")
    p = result.config
    fig.suptitle(f"Uniaxial stretching: L = {p.length:g}, W = {p.width:g} ($\\sqrt{{A_0}}$), $\\kappa$ = {p.kappa:g}, "
                 f"$\\chi$ = {p.chi:g}, $d_T$ = {p.d_t:g}", fontsize=9)
    if path is not None:
        save(fig, path)
    return fig


def fig3(result: StretchResult, path: str | Path | None = None) -> Figure:
    """Fig 3: during neck propagation, (a) the cells that changed neighbours, coloured by the
    stretch at which they first did (which shows the slip lines of the front), and (b) the
    shear stress tau = sigma_xy, localised at the front (a diverging map: its sign matters).
    Returns the Figure; also written to ``path`` if given."""
    snaps = [s for s in result.snapshots if s["rearranged"].any()]
    if not snaps:
        snaps = result.snapshots[-1:]
    frac = [s["rearranged"].mean() for s in snaps]
    s = snaps[int(np.argmin(np.abs(np.asarray(frac) - 0.5)))]
    ev = result.events
    first = np.full(s["tissue"].n_cells, np.nan)
    for i in range(len(ev["step"]) - 1, -1, -1):
        if ev["stretch"][i] > s["stretch"]:
            continue
        for k in range(1, 5):
            c = ev[f"cell_{k}"][i]
            if c >= 0:
                first[c] = ev["stretch"][i]
    fig = figure(figsize=(7.0, 4.6), layout="constrained")
    axes = fig.subplots(2, 1)
    ax = axes[0]
    have = np.isfinite(first)
    plasma = colormaps["plasma"].with_extremes(bad="#eeeeee")  # cells that kept their neighbours: grey
    lo, hi = (np.nanmin(first), np.nanmax(first)) if have.any() else (1.0, 2.0)
    pc = draw_tissue(ax, s["tissue"], first, cmap=plasma, norm=Normalize(lo, hi), linewidth=0.2)
    if have.any():
        cb = fig.colorbar(pc, ax=ax, fraction=0.03, pad=0.01)
        cb.set_label(r"$\lambda$ at first T1", fontsize=8)
        cb.ax.tick_params(labelsize=7)
    ax.set_title(rf"cells that changed neighbours (grey: none), $\lambda$ = {s['stretch']:.2f}", fontsize=9)
    panel_letter(ax, "a")
    ax = axes[1]
    tau = s["cell_stress"][:, 0, 1]
    lim = float(np.abs(tau).max()) or 1.0
    pc = draw_tissue(ax, s["tissue"], tau, cmap="RdBu_r", norm=TwoSlopeNorm(0.0, -lim, lim), linewidth=0.2)
    cb = fig.colorbar(pc, ax=ax, fraction=0.03, pad=0.01)
    cb.set_label(r"$\tau = \sigma_{xy}$ ($K_A A_0$)", fontsize=8)
    ax.set_title("shear stress", fontsize=9)
    panel_letter(ax, "b")
    if path is not None:
        save(fig, path)
    return fig


def constitutive(kappa: float, chi: float, d_t: float = D_T, ax: Axes | None = None, branch: str = "derived",
                 show_printed: bool = False, lam_max: float | None = None) -> Axes:
    """Fig 5b / 6b: the discontinuous curve of Eq 20 with the Maxwell line s_* (Eq 21).

    Draws the elastic and post-T1 branches, the stress drop at lambda_T, the line s = s_* from
    lambda_U to lambda_N, the two equal-area lobes shaded, and marks lambda_U, lambda_T, lambda_N.
    ``show_printed`` overlays the printed second branch of Eq 20. If there is no Maxwell
    solution, the curve is drawn and the reason shown in the title. Returns the Axes.
    """
    if ax is None:
        ax = figure(figsize=(5.0, 3.8), layout="constrained").subplots()
    lam_t = theory.lambda_T(kappa, chi, d_t)  # also checks kappa, chi, d_t
    if branch not in theory.BRANCHES:
        raise TheoryError(f"branch must be one of {theory.BRANCHES}, got branch={branch!r}")
    try:
        pred, reason = theory.necking(kappa, chi, d_t, branch), None
    except TheoryError as err:
        pred, reason = None, str(err)
    if lam_max is None:
        lam_max = max(1.2 * pred.lambda_N, lam_t + 0.4) if pred else lam_t + 0.8
    post = theory.post_t1_stress if branch == "derived" else theory.printed_post_t1_stress
    x_el = np.linspace(1.0, lam_t, 400)
    x_po = np.linspace(lam_t, lam_max, 400)
    s_el, s_po = theory.elastic_stress(x_el, kappa, chi), post(x_po, kappa, chi)

    ax.plot(x_el, s_el, color="C0", lw=2, label="elastic, Eq 17")
    ax.plot(x_po, s_po, color="C3", lw=2,
            label="post-T1 (derived)" if branch == "derived" else "post-T1 (Eq 20 as printed)")
    ax.plot([lam_t, lam_t], [s_el[-1], s_po[0]], color="0.4", lw=1, ls=":")
    if show_printed and branch == "derived":
        ax.plot(x_po, theory.printed_post_t1_stress(x_po, kappa, chi), color="C3", lw=1, ls="--",
                label="post-T1, Eq 20 as printed")
    if pred is not None:
        s = pred.s_star
        m1 = x_el >= pred.lambda_U
        ax.fill_between(x_el[m1], s_el[m1], s, color="C0", alpha=0.25, lw=0)
        m2 = x_po <= pred.lambda_N
        ax.fill_between(x_po[m2], s_po[m2], s, color="C3", alpha=0.25, lw=0)
        ax.plot([pred.lambda_U, pred.lambda_N], [s, s], color="k", lw=1.2, ls="--",
                label=f"Maxwell line $s_*$ = {s:.4g}")
        ax.plot([pred.lambda_U, pred.lambda_N], [s, s], "ko", ms=4)
        ax.plot([lam_t], [pred.s_T], "o", color="C0", ms=5)
        marks = ((pred.lambda_U, r"$\lambda_U$", 3), (lam_t, r"$\lambda_T$", -3), (pred.lambda_N, r"$\lambda_N$", 3))
        for x, name, dx in marks:  # lambda_T's label left of its line, clear of the post-T1 curve
            ax.axvline(x, color="0.75", lw=0.8, zorder=0)
            ax.annotate(name, (x, 0.0), xytext=(dx, 3), textcoords="offset points", fontsize=9,
                        ha="left" if dx > 0 else "right")
        ax.annotate(r"$s_T$", (lam_t, pred.s_T), xytext=(4, 2), textcoords="offset points", fontsize=9)
    title = rf"$\kappa$={kappa:g}, $\chi$={chi:g}, $d_T$={d_t:g}"
    if reason is not None:  # first clause of the reason; the full text is in the exception
        title += "\nno necking prediction: " + reason.split(":")[0]
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlim(1.0, lam_max)
    ax.set_xlabel(r"stretch $\lambda$")
    ax.set_ylabel(r"nominal stress $s$ ($K_A A_0$)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    return ax


#: The name the theory module had for :func:`constitutive`.
plot_constitutive = constitutive
