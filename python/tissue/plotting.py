"""Figures a paper would print: tissues coloured by a per-cell field, stress-stretch curves
(Figs 2, 3), and the constitutive curve with its Maxwell construction (Figs 5b, 6b); and
movies of a tensile run (:func:`animate`: GIF through Pillow, MP4 through imageio-ffmpeg).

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

import os
from collections.abc import Sequence
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from PIL import Image

from . import theory
from ._tissue import Tissue
from ._validate import positive_int
from .errors import InvalidParameterError, TheoryError
from .io import atomic_write
from .params import D_T
from .tensile import StretchResult, load_frames, load_run

STAGE_COLOURS = {"elastic": "#dbe9f6", "propagation": "#fde0c5", "stiffening": "#d9f0d3", "failure": "#f4cccc"}

#: The one font scale of the figures, points: ``text`` for axis labels, titles and labels in the
#: panels, ``small`` for tick labels, legends and stage names, ``letter`` for panel letters.
#: Movies use the same scale times :data:`MOVIE_FONT_SCALE` (they are seen smaller).
FONT = {"text": 8.0, "small": 7.0, "letter": 9.0}
MOVIE_FONT_SCALE = 1.5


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


def figure_format(path: str | Path) -> str:
    """The image format of a file name's suffix (png without one); InvalidParameterError,
    naming the file and the formats there are, for a suffix matplotlib cannot write."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    formats = FigureCanvasBase.get_supported_filetypes()
    if fmt not in formats:
        raise InvalidParameterError(
            f"cannot draw a figure into {path}: .{fmt} is not an image format matplotlib "
            f"writes (use one of {', '.join('.' + f for f in sorted(formats))})"
        )
    return fmt


def save(fig: Figure, path: str | Path, dpi: int = 200) -> Path:
    """Write ``fig`` to ``path`` atomically, in the format of its suffix (default png)."""
    path = Path(path)
    fmt = figure_format(path)
    atomic_write(path, lambda p: fig.savefig(p, dpi=dpi, bbox_inches="tight", format=fmt))
    return path


def stretch_figures(result: StretchResult, out: str | Path, fmt: str = "png") -> list[Path]:
    """Fig 2 and Fig 3 of a tensile test into the folder ``out`` (``fig2_necking.<fmt>``,
    ``fig3_slip_lines.<fmt>``); returns the two paths."""
    out = Path(out)
    paths = [out / f"fig2_necking.{fmt}", out / f"fig3_slip_lines.{fmt}"]
    fig2(result, paths[0])
    fig3(result, paths[1])
    return paths


def draw_tissue(
    ax: Axes,
    tissue: Tissue,
    values: np.ndarray | None = None,
    *,
    cmap: Any = "viridis",
    norm: Any = None,
    facecolor: Any = "#e8e8e8",
    edgecolor: Any = "k",
    linewidth: float = 0.3,
) -> PolyCollection:
    """Draw every cell as a polygon on ``ax``, filled by ``values`` (one per cell) if given
    (:meth:`tissue.Tissue.plot`). Returns the PolyCollection (pass it to ``colorbar``)."""
    tissue.plot(
        ax, facecolor if values is None else values, cmap=cmap, norm=norm, edgecolor=edgecolor, linewidth=linewidth
    )
    return ax.collections[-1]


def panel_letter(ax: Axes, letter: str) -> None:
    """Write "(a)", "(b)", ... above the top left corner of ``ax`` (its left-hand title, clear
    of the tick labels and of a centred title)."""
    ax.set_title(f"({letter})", loc="left", fontsize=FONT["letter"], fontweight="bold")


def style_axes(ax: Axes, scale: float = 1.0) -> Axes:
    """Put ``ax``'s axis labels and tick labels on the font scale (:data:`FONT`, times
    ``scale``); returns ``ax``."""
    ax.tick_params(labelsize=FONT["small"] * scale)
    ax.xaxis.label.set_fontsize(FONT["text"] * scale)
    ax.yaxis.label.set_fontsize(FONT["text"] * scale)
    return ax


def style_colorbar(cb: Any, label: str, scale: float = 1.0) -> Any:
    """Label a colourbar and put its text on the font scale; returns it."""
    cb.set_label(label, fontsize=FONT["text"] * scale)
    cb.ax.tick_params(labelsize=FONT["small"] * scale)
    return cb


def bar_length(span: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) of at most a sixth of ``span``: the
    length of a scale bar on a drawing ``span`` wide."""
    target = max(span / 6.0, 1e-12)
    power = 10.0 ** np.floor(np.log10(target))
    return float(max(m * power for m in (1.0, 2.0, 5.0) if m * power <= target))


def bar_room(span: float, width_in: float, scale: float = 1.0) -> float:
    """The room, sqrt(A0), to keep under a tissue drawn ``span`` sqrt(A0) wide on ``width_in``
    inches for its scale bar and label (:func:`scale_bar` at font scale ``scale``): the label's
    line, the gap and the bar, about 1.7 times the label's size in points."""
    return 1.7 * FONT["small"] * scale / 72.0 * span / width_in


def scale_bar(ax: Axes, length: float, *, loc: str = "lower right", scale: float = 1.0) -> AnchoredSizeBar:
    """Draw a scale bar ``length`` sqrt(A0) long on a tissue panel (data units, equal aspect),
    labelled with its length; keep :func:`bar_room` under the tissue for it. Returns the artist."""
    bar = AnchoredSizeBar(
        ax.transData,
        length,
        f"{length:g} $\\sqrt{{A_0}}$",
        loc,
        pad=0.1,
        borderpad=0.2,
        sep=2,
        frameon=False,
        size_vertical=0.15,
        fontproperties=FontProperties(size=FONT["small"] * scale),
    )
    ax.add_artist(bar)
    return bar


def stress_curve(
    ax: Axes,
    result: StretchResult,
    *,
    stages: bool = True,
    theory: bool = True,
    label: str | None = None,
    mark: tuple[float, ...] = (),
    scale: float = 1.0,
) -> Axes:
    """Nominal stress s against stretch lambda, with the stages the run reached shaded and
    named (their boundaries are the summary's, read off this curve), the theory's s_T and s_* as
    lines, the measured s_T marked and, if the strip broke, the rupture; ``mark`` adds a dot on
    the curve at each of these stretches (e.g. the snapshots of a figure). The axes run a little
    past the rupture and below s = 0, so the drop to zero shows. ``scale`` multiplies the font
    scale (movies). Returns ``ax``."""
    c, sm = result.curve, result.summary
    lam, stress = np.asarray(c["stretch"]), np.asarray(c["stress"])
    broke = bool(sm.get("ruptured"))
    lam_end = float(lam[-1])
    x_hi = lam_end + (0.04 * (lam_end - 1.0) if broke else 0.0)
    if x_hi <= 1.0:
        x_hi = 1.0 + 1e-3
    if stages:
        for name, (a, b) in sm.get("stages", {}).items():
            b = x_hi if name == "failure" else b  # the broken strip: failure to the edge
            a, b = max(a, 1.0), min(b, x_hi)
            if b <= a:
                continue
            ax.axvspan(a, b, color=STAGE_COLOURS[name], zorder=0, lw=0)
            narrow = (b - a) / (x_hi - 1.0) < 0.12
            ax.text(
                0.5 * (a + b),
                0.03,
                name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                rotation=90 if narrow else 0,
                fontsize=FONT["small"] * scale,
                clip_on=True,
            )
    ax.plot(lam, stress, color="C3", lw=1.2, label=label or "vertex simulation")
    th = sm.get("theory", {})
    if theory and "s_star" in th:
        ax.axhline(th["s_T"], color="0.3", ls=":", lw=0.8, label=f"theory $s_T$ = {th['s_T']:.4f}")
        ax.axhline(th["s_star"], color="0.3", ls="--", lw=0.8, label=f"theory $s_*$ = {th['s_star']:.4f}")
    if np.isfinite(sm.get("s_T", np.nan)):
        ax.plot([sm["lambda_T"]], [sm["s_T"]], "v", color="k", ms=5, label=f"measured $s_T$ = {sm['s_T']:.4f}")
    if broke:
        ax.plot([lam_end, x_hi], [0.0, 0.0], color="C3", lw=1.2)  # a broken strip carries nothing
        ax.plot([lam_end], [0.0], "x", color="k", ms=6, mew=1.2, zorder=6, label=rf"rupture, $\lambda$ = {lam_end:.3f}")
    if mark:
        s_at = np.interp(mark, lam, stress)
        ax.plot(mark, s_at, "o", ms=4, mfc="white", mec="k", mew=0.8, zorder=5, label="snapshots in (a)")
    top = max(float(np.max(stress)), float(th.get("s_T", 0.0)) if theory else 0.0)
    ax.set_xlim(1.0, x_hi)
    ax.set_ylim(min(-0.04 * top, float(np.min(stress)) - 0.04 * top), 1.08 * top if top > 0 else None)
    ax.axhline(0.0, color="0.5", lw=0.5, zorder=1)
    ax.set_xlabel(r"stretch $\lambda$")
    ax.set_ylabel(r"nominal stress $s$ ($K_A A_0$)")
    style_axes(ax, scale)
    ax.legend(fontsize=FONT["small"] * scale, loc="best", framealpha=0.9, edgecolor="none")
    return ax


def _extent(t: Tissue) -> tuple[np.ndarray, np.ndarray]:
    """The (x, y) lower and upper corners of a tissue's drawing."""
    poly = np.concatenate(t.cell_polygons())
    return poly.min(axis=0), poly.max(axis=0)


def _snapshot_columns(heights: Sequence[float], x_span: float, width_in: float, max_in: float) -> int:
    """How many columns of snapshots fit panel (a): the fewest (the largest drawing) whose
    rows, each as tall as its tallest snapshot at the common length scale, stack to at most
    ``max_in`` inches; long strips give one column, square ones several."""
    n = len(heights)
    for cols in range(1, n + 1):
        per_in = width_in / cols / x_span
        rows = [max(heights[r : r + cols]) * per_in for r in range(0, n, cols)]
        if sum(rows) <= max_in:
            return cols
    return max(n, 1)


def fig2(result: StretchResult, path: str | Path | None = None, n_snapshots: int = 6) -> Figure:
    """Fig 2: (a) snapshots coloured by the uniaxial Cauchy stress sigma_xx, on one length
    scale (a scale bar in the first), and (b) the stress-stretch curve with the stages the run
    reached, the snapshots marked on it. A long strip's snapshots stack in one column, a
    squarer strip's fill a grid, so panel (a) stays about as tall as it is wide or less.
    Returns the Figure; also written to ``path`` if given."""
    snaps = result.snapshots[:n_snapshots]
    boxes = [_extent(s["tissue"]) for s in snaps] or [(np.zeros(2), np.ones(2))]
    xmin = min(lo[0] for lo, _ in boxes) - 0.5
    xmax = max(hi[0] for _, hi in boxes) + 0.5
    x_span = xmax - xmin
    # Each row's drawing height (data units): the tissue, a margin, the first one's scale bar.
    width_in = 5.8  # the drawing width of panel (a), inches
    ylims = [(lo[1] - 0.3, hi[1] + 0.3) for lo, hi in boxes]
    cols = _snapshot_columns([b - a for a, b in ylims], x_span, width_in, max_in=6.0)
    ylims[0] = (ylims[0][0] - bar_room(x_span, width_in / cols), ylims[0][1])
    heights = [b - a for a, b in ylims]
    per_in = width_in / cols / x_span
    rows = [max(heights[r : r + cols]) * per_in for r in range(0, len(heights), cols)]
    curve_in = 3.0
    titles = cols > 1  # a grid names each snapshot above it; a column, at its left
    row_in = [h + (0.18 if titles else 0.0) for h in rows]
    fig = figure(figsize=(7.0, sum(row_in) + curve_in + 0.9), layout="constrained")
    gs = fig.add_gridspec(
        len(rows) + 1, cols + 1, width_ratios=[40 / cols] * cols + [1], height_ratios=[*row_in, curve_in]
    )
    sxx = np.concatenate([s["cell_stress"][:, 0, 0] for s in snaps]) if snaps else np.zeros(1)
    # sigma_xx is tension almost everywhere: a sequential map from 0, not a diverging one
    # (which would show the stress-free strip as compression).
    norm = Normalize(vmin=min(0.0, float(np.percentile(sxx, 1))), vmax=float(np.percentile(sxx, 99)) or 1.0)
    pc = None
    for i, s in enumerate(snaps):
        r, k = divmod(i, cols)
        ax = fig.add_subplot(gs[r, k])
        pc = draw_tissue(ax, s["tissue"], s["cell_stress"][:, 0, 0], cmap="viridis", norm=norm, linewidth=0.2)
        # Every row spans the tallest snapshot of the row, centred on its own tissue.
        mid, half = 0.5 * sum(ylims[i]), 0.5 * rows[r] / per_in
        lo_y = ylims[i][0] if i == 0 else mid - half
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(lo_y, lo_y + 2 * half)
        ax.set_axis_off()
        label = rf"$\lambda$ = {s['stretch']:.2f}"
        if titles:
            ax.set_title(label, fontsize=FONT["text"], pad=2)
        else:
            ax.text(-0.01, 0.5, label, transform=ax.transAxes, ha="right", va="center", fontsize=FONT["text"])
        if i == 0:
            panel_letter(ax, "a")
            scale_bar(ax, bar_length(x_span))
    if pc is not None:
        cb = fig.colorbar(pc, cax=fig.add_subplot(gs[: len(rows), cols]))
        style_colorbar(cb, r"$\sigma_{xx}$ ($K_A A_0$)")
    ax = fig.add_subplot(gs[-1, :])
    stress_curve(ax, result, mark=tuple(s["stretch"] for s in snaps))
    panel_letter(ax, "b")
    p = result.config
    fig.suptitle(
        f"Uniaxial stretching: L = {p.length:g}, W = {p.width:g} ($\\sqrt{{A_0}}$), $\\kappa$ = {p.kappa:g}, "
        f"$\\chi$ = {p.chi:g}, $d_T$ = {p.d_t:g}",
        fontsize=FONT["letter"],
    )
    if path is not None:
        save(fig, path)
    return fig


def fig3(result: StretchResult, path: str | Path | None = None) -> Figure:
    """Fig 3: during neck propagation, (a) the cells that changed neighbours, coloured by the
    stretch at which they first did (which shows the slip lines of the front), and (b) the
    shear stress tau = sigma_xy, localised at the front (a diverging map: its sign matters),
    both at the stretch named in their titles, with a scale bar. A long strip's panels stack,
    a squarer one's sit side by side. Returns the Figure; also written to ``path`` if given."""
    snaps = [s for s in result.snapshots if s["rearranged"].any()] or result.snapshots[-1:]
    if not snaps:  # a run saved without snapshots: its final tissue
        t = result.final
        snaps = [
            {
                "tissue": t,
                "cell_stress": t.cell_stress(result.config.model),
                "rearranged": result.rearranged,
                "stretch": float(result.curve["stretch"][-1]),
            }
        ]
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
    lo, hi = _extent(s["tissue"])
    xlim = (lo[0] - 0.5, hi[0] + 0.5)
    stacked = (xlim[1] - xlim[0]) / (hi[1] - lo[1] + 0.6) > 2.5
    width_in = 6.0 if stacked else 2.9  # each drawing's width, inches
    ylim = (lo[1] - 0.3 - bar_room(xlim[1] - xlim[0], width_in), hi[1] + 0.3)
    span = (xlim[1] - xlim[0]) / (ylim[1] - ylim[0])
    if stacked:  # drawings 6 inches wide, a title line each
        fig = figure(figsize=(7.0, 2 * (width_in / span + 0.35) + 0.15), layout="constrained")
        axes = fig.subplots(2, 1)
    else:
        fig = figure(figsize=(7.0, width_in / span + 0.6), layout="constrained")
        axes = fig.subplots(1, 2)
    lam = rf"$\lambda$ = {s['stretch']:.2f}"
    ax = axes[0]
    have = np.isfinite(first)
    plasma = colormaps["plasma"].with_extremes(bad="#eeeeee")  # cells that kept their neighbours: grey
    lo_c, hi_c = (np.nanmin(first), np.nanmax(first)) if have.any() else (1.0, 2.0)
    pc = draw_tissue(ax, s["tissue"], first, cmap=plasma, norm=Normalize(lo_c, hi_c), linewidth=0.2)
    if have.any():
        cb = fig.colorbar(pc, ax=ax, fraction=0.03, pad=0.01)
        style_colorbar(cb, r"$\lambda$ at first T1")
    sep = ", " if stacked else "\n"  # side by side, a title has half the width
    ax.set_title(f"cells that changed neighbours (grey: none){sep}{lam}", fontsize=FONT["text"])
    panel_letter(ax, "a")
    ax = axes[1]
    tau = s["cell_stress"][:, 0, 1]
    lim = float(np.abs(tau).max()) or 1.0
    pc = draw_tissue(ax, s["tissue"], tau, cmap="RdBu_r", norm=TwoSlopeNorm(0.0, -lim, lim), linewidth=0.2)
    cb = fig.colorbar(pc, ax=ax, fraction=0.03, pad=0.01)
    style_colorbar(cb, r"$\tau = \sigma_{xy}$ ($K_A A_0$)")
    ax.set_title(rf"shear stress $\tau${sep}{lam}", fontsize=FONT["text"])
    panel_letter(ax, "b")
    for ax in axes:
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_axis_off()
        scale_bar(ax, bar_length(xlim[1] - xlim[0]))
    if path is not None:
        save(fig, path)
    return fig


def constitutive(
    kappa: float,
    chi: float,
    d_t: float = D_T,
    ax: Axes | None = None,
    branch: str = "derived",
    show_printed: bool = False,
    lam_max: float | None = None,
) -> Axes:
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
    ax.plot(
        x_po, s_po, color="C3", lw=2, label="post-T1 (derived)" if branch == "derived" else "post-T1 (Eq 20 as printed)"
    )
    ax.plot([lam_t, lam_t], [s_el[-1], s_po[0]], color="0.4", lw=1, ls=":")
    if show_printed and branch == "derived":
        ax.plot(
            x_po,
            theory.printed_post_t1_stress(x_po, kappa, chi),
            color="C3",
            lw=1,
            ls="--",
            label="post-T1, Eq 20 as printed",
        )
    if pred is not None:
        s = pred.s_star
        m1 = x_el >= pred.lambda_U
        ax.fill_between(x_el[m1], s_el[m1], s, color="C0", alpha=0.25, lw=0)
        m2 = x_po <= pred.lambda_N
        ax.fill_between(x_po[m2], s_po[m2], s, color="C3", alpha=0.25, lw=0)
        ax.plot(
            [pred.lambda_U, pred.lambda_N], [s, s], color="k", lw=1.2, ls="--", label=f"Maxwell line $s_*$ = {s:.4g}"
        )
        ax.plot([pred.lambda_U, pred.lambda_N], [s, s], "ko", ms=4)
        ax.plot([lam_t], [pred.s_T], "o", color="C0", ms=5)
        marks = ((pred.lambda_U, r"$\lambda_U$", 3), (lam_t, r"$\lambda_T$", -3), (pred.lambda_N, r"$\lambda_N$", 3))
        for x, name, dx in marks:  # lambda_T's label left of its line, clear of the post-T1 curve
            ax.axvline(x, color="0.75", lw=0.8, zorder=0)
            ax.annotate(
                name, (x, 0.0), xytext=(dx, 3), textcoords="offset points", fontsize=9, ha="left" if dx > 0 else "right"
            )
        ax.annotate(r"$s_T$", (lam_t, pred.s_T), xytext=(5, 0), textcoords="offset points", fontsize=9, va="center")
    title = rf"$\kappa$={kappa:g}, $\chi$={chi:g}, $d_T$={d_t:g}"
    if reason is not None:  # first clause of the reason; the full text is in the exception
        title += "\nno necking prediction: " + reason.split(":")[0]
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlim(1.0, lam_max)
    ax.set_xlabel(r"stretch $\lambda$")
    ax.set_ylabel(r"nominal stress $s$ ($K_A A_0$)")
    ax.set_title(title, fontsize=10)
    # Room above the curves for the legend, clear of s_T and its label.
    top = float(max(np.max(s_el), np.max(s_po)))
    if np.isfinite(top) and top > 0:
        ax.set_ylim(top=1.35 * top)
    ax.legend(fontsize=8, loc="upper left")
    return ax


#: The name the theory module had for :func:`constitutive`.
plot_constitutive = constitutive


# --------------------------------------------------------------------------- movies

#: The movie formats :func:`animate` writes: GIF through Pillow (a dependency of matplotlib),
#: MP4 (H.264) through the optional package imageio-ffmpeg (``pip install tissue[movie]``).
MOVIE_FORMATS = (".gif", ".mp4")


def _stage_at(stages: dict, lam: float) -> str:
    for name, (a, b) in stages.items():
        if a <= lam <= b:
            return name
    return ""


def _movie_layout(frames: Sequence[dict]) -> tuple[tuple[float, float], tuple[float, float], bool]:
    """The tissue's fixed view over the whole movie (x range, y range) and whether the curve
    goes beside it (a compact tissue) or under it (a long strip, wider than 2.5 x its height);
    room for the scale bar under the tissue."""
    lo = np.min([fr["tissue"].vertices.min(axis=0) for fr in frames], axis=0) - 0.5
    hi = np.max([fr["tissue"].vertices.max(axis=0) for fr in frames], axis=0) + 0.5
    beside = (hi[0] - lo[0]) <= 2.5 * (hi[1] - lo[1])
    lo[1] -= bar_room(hi[0] - lo[0], 3.6 if beside else 6.0, MOVIE_FONT_SCALE)
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])), beside


def movie_vmax(result: StretchResult, frames: Sequence[dict]) -> float:
    """The top of a movie's sigma_xx scale: the 99th percentile of sigma_xx over the frames up
    to the start of the stiffening stage (all of them if the run never stiffened), so the neck
    stands out while it forms and propagates instead of the stiffened strip's last frames
    setting a scale on which the neck is dark."""
    stiff = result.summary.get("stages", {}).get("stiffening", [np.inf])[0]
    early = [fr for fr in frames if fr["stretch"] <= stiff] or list(frames)
    return float(np.percentile(np.concatenate([fr["cell_stress"][:, 0, 0] for fr in early]), 99))


def movie_frames(
    run: StretchResult | str | os.PathLike,
    frames: Sequence[dict] | None = None,
    *,
    dpi: int = 80,
    every: int = 1,
    vmax: float | None = None,
):
    """The images of :func:`animate`, one (H, W, 3) uint8 array per frame, as a generator.

    Each image shows the tissue coloured by sigma_xx (viridis from 0 to ``vmax``, the same for
    the whole movie: by default the 99th percentile of sigma_xx over the frames before the
    stiffening stage, so the neck stands out while it forms and propagates; the stiffened strip
    runs past it, the colourbar's arrow) and the stress-stretch curve with a marker at the
    frame's stretch; the title gives the stretch, the nominal stress and the stage. The curve
    goes beside the tissue, or under it for a long strip. Text is on the figures' font scale
    times :data:`MOVIE_FONT_SCALE`, so it reads at 80 dpi.
    """
    if isinstance(run, (str, os.PathLike)):
        run_dir = Path(run)
        result = load_run(run_dir)
        frames = load_frames(run_dir) if frames is None else frames
    else:
        result = run
        frames = result.snapshots if frames is None else frames
    positive_int("every", every)
    if isinstance(dpi, bool) or not isinstance(dpi, int) or not 10 <= dpi <= 600:
        raise InvalidParameterError(f"dpi must be an integer in [10, 600], got {dpi!r}")
    frames = list(frames)
    if not frames:
        raise InvalidParameterError(
            "no frames to animate: the run saved neither frames nor snapshots "
            "(run it with tissue stretch --frames-every 0.02, or frames= in Python)"
        )
    frames = frames[::every] + ([frames[-1]] if (len(frames) - 1) % every else [])
    norm = Normalize(vmin=0.0, vmax=movie_vmax(result, frames) if vmax is None else vmax)
    if not (np.isfinite(norm.vmax) and norm.vmax > 0):
        norm.vmax = 1.0
    xlim, ylim, beside = _movie_layout(frames)
    span = (xlim[1] - xlim[0]) / (ylim[1] - ylim[0])
    k = MOVIE_FONT_SCALE
    if beside:
        fig = figure(figsize=(7.5, 3.2), dpi=dpi, layout="constrained")
        ax_t, ax_c = fig.subplots(1, 2, width_ratios=[1.2, 1.0])
    else:
        width = 7.0
        fig = figure(figsize=(width, 2.9 + 0.9 * width / span), dpi=dpi, layout="constrained")
        ax_t, ax_c = fig.subplots(2, 1, height_ratios=[max(0.25, 1.0 / span) * 3.0, 1.0])
    canvas = FigureCanvasAgg(fig)
    cb = fig.colorbar(
        ScalarMappable(norm=norm, cmap="viridis"),
        ax=ax_t,
        fraction=0.04,
        pad=0.01,
        shrink=0.9 if beside else 1.0,
        extend="max",
    )
    style_colorbar(cb, r"$\sigma_{xx}$ ($K_A A_0$)", k)
    stress_curve(ax_c, result, theory=False, scale=k)
    ax_c.get_legend().remove()
    curve = result.curve
    (marker,) = ax_c.plot([], [], "o", color="k", ms=7, zorder=7)
    title = fig.suptitle("", fontsize=FONT["text"] * k)
    stages = result.summary.get("stages", {})
    pc = bar = None
    for fr in frames:
        if pc is not None:
            pc.remove()
        pc = draw_tissue(ax_t, fr["tissue"], fr["cell_stress"][:, 0, 0], cmap="viridis", norm=norm, linewidth=0.2)
        ax_t.set_xlim(*xlim)
        ax_t.set_ylim(*ylim)
        if bar is None:
            bar = scale_bar(ax_t, bar_length(xlim[1] - xlim[0]), scale=k)
        i = int(np.clip(fr["step"], 0, len(curve["stretch"]) - 1))
        lam, s = float(curve["stretch"][i]), float(curve["stress"][i])
        s = 0.0 if abs(s) < 5e-5 else s  # no "-0.0000" after rupture
        marker.set_data([lam], [s])
        stage = _stage_at(stages, lam)
        title.set_text(rf"$\lambda$ = {lam:.3f}   $s$ = {s:.4f} $K_A A_0$" + (f"   ({stage})" if stage else ""))
        canvas.draw()
        fig.set_layout_engine("none")  # laid out once: the axes must not shift from frame to frame
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


def animate(
    run: StretchResult | str | os.PathLike,
    path: str | os.PathLike | None = None,
    *,
    frames: Sequence[dict] | None = None,
    fps: float = 10.0,
    dpi: int = 80,
    every: int = 1,
    vmax: float | None = None,
) -> Path:
    """A movie of a tensile run: the tissue coloured by sigma_xx beside the stress-stretch curve
    with a moving marker (:func:`movie_frames`), one movie frame per saved frame.

    ``run`` is the folder of a run (``tissue stretch --out``; its dense frames from
    ``--frames-every`` if it has them, else its snapshots) or a :class:`StretchResult` (its
    snapshots, or ``frames``: e.g. :func:`tissue.tensile.load_frames`). ``path`` ends in .gif
    (Pillow, 256 colours, looping) or .mp4 (H.264 through imageio-ffmpeg, an optional
    dependency: InvalidParameterError saying how to install it if it is missing); default
    ``<run folder>/necking.gif``. ``every`` keeps every n-th frame (and the last). The file is
    written atomically. Returns its path.
    """
    if path is None:
        if not isinstance(run, (str, os.PathLike)):
            raise InvalidParameterError(
                "path is needed when run is a StretchResult (there is no run folder to write into)"
            )
        path = Path(run) / "necking.gif"
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MOVIE_FORMATS:
        raise InvalidParameterError(
            f"cannot write a movie to {path}: the file must end in {' or '.join(MOVIE_FORMATS)}"
        )
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= 100:
        raise InvalidParameterError(f"fps must be a number of frames per second in (0, 100], got {fps!r}")
    writer = _write_mp4 if suffix == ".mp4" else _write_gif
    encoder = _mp4_encoder() if suffix == ".mp4" else None
    images = movie_frames(run, frames, dpi=dpi, every=every, vmax=vmax)
    return atomic_write(path, lambda tmp: writer(tmp, images, float(fps), encoder))


def _write_gif(tmp: str, images: Any, fps: float, _encoder: Any) -> None:
    # One adaptive palette per image (each differs little from the next); the last frame is
    # held for a second so the loop does not jump straight back to the start.
    pictures = [Image.fromarray(a).quantize(colors=256, method=Image.Quantize.MEDIANCUT) for a in images]
    durations = [round(1000 / fps)] * len(pictures)
    durations[-1] = max(durations[-1], 1000)
    buf = BytesIO()
    pictures[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=pictures[1:],
        duration=durations,
        loop=0,
        optimize=True,
        disposal=1,
    )
    Path(tmp).write_bytes(buf.getvalue())


def _mp4_encoder() -> Any:
    """imageio-ffmpeg's writer, or InvalidParameterError saying how to get it."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise InvalidParameterError(
            "writing .mp4 needs an encoder: install the optional package imageio-ffmpeg "
            "(pip install imageio-ffmpeg, or tissue[movie]), or write a .gif"
        ) from None
    return imageio_ffmpeg


def _write_mp4(tmp: str, images: Any, fps: float, encoder: Any) -> None:
    writer = None
    try:
        for a in images:
            # H.264 in yuv420p wants even sides: pad with white rather than let ffmpeg rescale.
            h, w = a.shape[0] + a.shape[0] % 2, a.shape[1] + a.shape[1] % 2
            if (h, w) != a.shape[:2]:
                a = np.pad(a, ((0, h - a.shape[0]), (0, w - a.shape[1]), (0, 0)), constant_values=255)
            if writer is None:
                writer = encoder.write_frames(
                    tmp,
                    (w, h),
                    fps=fps,
                    codec="libx264",
                    pix_fmt_in="rgb24",
                    output_params=["-f", "mp4"],
                    macro_block_size=1,
                    quality=7,
                )
                writer.send(None)
            writer.send(np.ascontiguousarray(a))
    finally:
        if writer is not None:
            writer.close()
