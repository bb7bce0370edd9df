"""Fig 8 as a size study: the bifurcation stress s_T and the propagation stress s_* of strips of
length L and width W with both grips, the periodic box as the infinite-size limit, and the mode
(symmetric neck or antisymmetric shear band) read from the deformed shape.

    .venv/bin/python examples/fig8_size.py            # L in {10, 20, 30, 60, 120} x W in {5, 10, 20, 40}
    .venv/bin/python examples/fig8_size.py --quick    # tiny strips, a small box
    .venv/bin/python examples/fig8_size.py --lengths 10 20 --widths 5 10 --grips slide

Every size runs with clamped ends and with sliding ends (held in x only, docs/tensile.md).
Strips of more than ``--big`` cells stop at ``--big-stretch`` (1.9: past the plateau's start)
instead of running to rupture, for time. The run table is journalled (``--out``/runs.csv),
and each run checkpoints itself every minute (``--out``/checkpoints, deleted once its row is
written): an interrupted study resumes where it stopped, inside a run too, and a resumed run
is bit for bit the uninterrupted one.

Mode (docs/validation.md): from snapshots every 0.02 of stretch, the first one past lambda_T
whose neck is formed (:func:`tissue.measure.neck_mode`: depth >= 25 % of the unnecked width)
is classified by its centre line's lateral offset against the neck's depth. The old rule (do
the first 30 T1s lie on an oblique line?) is kept as ``event_corr`` for comparison.
"""

from __future__ import annotations

import argparse
import functools
import math
from pathlib import Path

import numpy as np
from matplotlib.colors import Normalize

from tissue import measure, plotting, sweep, theory
from tissue.params import D_T, PAPER_CHI, PAPER_KAPPA

FIRST_EVENTS = 30
LENGTHS = [10.0, 20.0, 30.0, 60.0, 120.0]
WIDTHS = [5.0, 10.0, 20.0, 40.0]
BOXES = [(4, 4), (8, 12), (16, 24)]
SNAPSHOT_EVERY = 0.02


def snapshot_grid(top: float) -> tuple[float, ...]:
    """The stretches a size run keeps a snapshot at (its mode is read off them)."""
    return tuple(np.round(np.arange(1.0 + SNAPSHOT_EVERY, top, SNAPSHOT_EVERY), 3))


def checkpoint_file(folder: str | Path, params: dict) -> Path:
    """Where the run of ``params`` keeps its checkpoint in ``folder`` (one file per run)."""
    name = "_".join(f"{k}{params[k]:g}" if isinstance(params[k], float) else f"{k}{params[k]}" for k in sorted(params))
    return Path(folder) / f"{name}.npz"


def size_run(params: dict, checkpoints: str | None = None) -> dict:
    """One tensile test: its necking stresses and stretches, and its mode from the shape.
    With a ``checkpoints`` folder the run saves its state there every minute and continues
    from it if it is there (an interrupted study); the file is removed when the run ends."""
    from tissue import uniaxial_stretch

    params = dict(params)
    stretches = snapshot_grid(params.get("max_stretch", 3.0))
    saved = None if checkpoints is None else checkpoint_file(checkpoints, params)
    if saved is not None:
        saved.parent.mkdir(parents=True, exist_ok=True)
    r = uniaxial_stretch(
        **params,
        snapshot_stretches=stretches,
        checkpoint=saved,
        resume=saved is not None and saved.exists(),
    )
    if saved is not None:
        saved.unlink(missing_ok=True)
    s = r.summary
    shape = {"mode": "none", "offset_ratio": math.nan, "at": math.nan, "neck_x": math.nan}
    for snap in r.snapshots:
        if snap["stretch"] > s["lambda_T"]:
            m = measure.neck_mode(snap["tissue"])
            if m["mode"] != "none":
                shape = {**m, "at": snap["stretch"]}
                break
    ev = r.events
    keep = np.isin(ev["kind"], ("bulk", "boundary_edge", "boundary_end"))
    x, y = ev["x"][keep][:FIRST_EVENTS], ev["y"][keep][:FIRST_EVENTS]
    corr = float(np.corrcoef(x, y)[0, 1]) if len(x) >= 5 and np.ptp(x) > 0 and np.ptp(y) > 0 else math.nan
    return {
        "cells": r.initial.n_cells,
        "s_T": float(s["s_T"]),
        "lambda_T": float(s["lambda_T"]),
        "s_star": float(s["s_star"]),
        "lambda_U": float(s["lambda_U"]),
        "lambda_N": float(s["lambda_N"]),
        "mode": shape["mode"],
        "offset_ratio": float(shape["offset_ratio"]),
        "mode_at": float(shape["at"]),
        "neck_x": float(shape["neck_x"]),
        "event_corr": corr,
        "ruptured": bool(s["ruptured"]),
        "failure_stretch": float(s["failure_stretch"]),
        "last_stretch": float(r.curve["stretch"][-1]),
        "steps": int(len(r.curve["stretch"])),
        "wall_seconds": float(s["wall_seconds"]),
    }


def periodic_run(params: dict) -> dict:
    """The periodic box (docs/periodic.md): lambda_T where the shortest edge reaches d_T and
    s_T there (both linear in the last two steps before the first T1), and s_* as the strip's
    is defined, the median stress while 20-80 % of the cells have changed neighbours."""
    from tissue import periodic_uniaxial

    r = periodic_uniaxial(params["cols"], params["rows"], max_stretch=params["max_stretch"])
    i = int(np.flatnonzero(r.transitions > 0)[0]) - 1  # the last step without a T1
    d, lam, s = r.shortest_edge[i - 1 : i + 1], r.stretch[i - 1 : i + 1], r.stress[i - 1 : i + 1]
    u = (D_T - d[0]) / (d[1] - d[0])
    plateau = (r.changed >= 0.2) & (r.changed <= 0.8)
    return {
        "cells": params["cols"] * params["rows"],
        "lambda_T": float(lam[0] + u * (lam[1] - lam[0])),
        "s_T": float(s[0] + u * (s[1] - s[0])),
        "s_star": float(np.median(r.stress[plateau])) if plateau.any() else math.nan,
        "changed_at_lambda_T": float(r.changed[i + 1]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("results/fig8"))
    ap.add_argument("--figure", type=Path, default=Path("figures/fig8_size.png"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--grips", nargs="+", default=["clamp", "slide"], help="grips to run each size with")
    ap.add_argument("--lengths", nargs="+", type=float, default=LENGTHS)
    ap.add_argument("--widths", nargs="+", type=float, default=WIDTHS)
    ap.add_argument("--big", type=int, default=2000, help="strips of more cells stop at --big-stretch")
    ap.add_argument("--big-stretch", type=float, default=1.9)
    ap.add_argument(
        "--modes-figure",
        type=Path,
        default=Path("figures/fig8a_modes.png"),
        help="Fig 8a: snapshots of L = 10 strips of every width, both grips",
    )
    a = ap.parse_args()
    if a.quick:
        lengths, widths, boxes, step = [8.0, 12.0], [3.0, 6.0], [(4, 4)], 0.005
    else:
        lengths, widths, boxes, step = a.lengths, a.widths, BOXES, 0.001
    params = []
    # Largest first, so that the long runs start at once and the small ones fill the gaps.
    for L, W in sorted(((L, W) for L in lengths for W in widths), key=lambda lw: -lw[0] * lw[1]):
        top = a.big_stretch if a.big < 1.03 * L * W else 3.0
        params += [{"length": L, "width": W, "grip": g, "step": step, "max_stretch": top} for g in a.grips]
    run = functools.partial(size_run, checkpoints=str(a.out / "checkpoints"))
    table = sweep.run(run, params, workers=a.workers, out=a.out / "runs.csv")
    box_table = sweep.run(
        periodic_run,
        [{"cols": c, "rows": r, "max_stretch": 2.4} for c, r in boxes],
        workers=a.workers,
        out=a.out / "periodic.csv",
    )
    pred = theory.necking(PAPER_KAPPA, PAPER_CHI, D_T)
    print(report(table, box_table, pred))
    fig = figure(table, box_table, pred)
    plotting.save(fig, a.figure, dpi=160)
    print(f"figure: {a.figure}")
    if a.quick:
        fig, lines = mode_figure(6.0, [3.0, 6.0], a.grips, (1.3, 1.6), step)
    else:
        fig, lines = mode_figure(10.0, widths, a.grips, MODE_STRETCHES, step)
    print("\n".join(lines))
    plotting.save(fig, a.modes_figure, dpi=130)
    print(f"figure: {a.modes_figure}")


#: The paper's Fig 8a shows L = 10 strips at these stretches.
MODE_STRETCHES = (1.4, 2.1)


def mode_figure(length: float, widths: list[float], grips: list[str], stretches: tuple[float, ...], step: float):
    """Fig 8a: strips of one length and every width, both grips, at ``stretches`` (or their last
    state before rupture), cells coloured by whether they changed neighbours. Each panel gives
    the outline's mode (:func:`tissue.measure.neck_mode`) and the mirror symmetry of the strain
    localized since lambda_T (:func:`tissue.measure.localization_symmetry`: +1 a neck or an X of
    two bands, below 0.5 one oblique band). Returns the figure and a line per panel."""
    from tissue import uniaxial_stretch

    grid = snapshot_grid(max(stretches) + 1e-9)
    fig = plotting.figure(figsize=(2.2 * len(widths), 2.3 * len(grips) * len(stretches)), layout="constrained")
    axes = fig.subplots(len(grips) * len(stretches), len(widths), squeeze=False)
    lines = [
        "| grip | W | stretch | outline mode (offset/depth) | localization symmetry since lambda_T |",
        "|---|---|---|---|---|",
    ]
    for j, width in enumerate(widths):
        for g, grip in enumerate(grips):
            r = uniaxial_stretch(
                length=length,
                width=width,
                grip=grip,
                step=step,
                max_stretch=max(stretches) + 0.01,
                snapshot_stretches=grid,
            )
            lam_t = r.summary["lambda_T"]
            before = [sn for sn in r.snapshots if sn["stretch"] <= lam_t]
            ref = before[-1]["tissue"] if before else r.initial
            for k, lam in enumerate(stretches):
                snap = min(r.snapshots, key=lambda sn: abs(sn["stretch"] - lam))
                t = snap["tissue"]
                m = measure.neck_mode(t)
                sym = measure.localization_symmetry(ref, t) if t.n_cells == ref.n_cells else math.nan
                ax = axes[g * len(stretches) + k, j]
                plotting.draw_tissue(
                    ax, t, snap["rearranged"].astype(float), cmap="coolwarm", norm=Normalize(0, 1), linewidth=0.2
                )
                ax.set_aspect("equal")
                ax.autoscale_view()
                ax.set_axis_off()
                ax.set_title(
                    f"W = {width:g}, {grip}, $\\lambda$ = {snap['stretch']:.2f}\n{m['mode']} ({m['offset_ratio']:.2f}), "
                    f"sym {sym:+.2f}",
                    fontsize=7,
                )
                lines.append(
                    f"| {grip} | {width:g} | {snap['stretch']:.2f} | {m['mode']} ({m['offset_ratio']:.2f}) | {sym:+.2f} |"
                )
    fig.suptitle(f"Fig 8a: L = {length:g}; red: cells that changed neighbours", fontsize=9)
    return fig, lines


def report(table, box_table, pred) -> str:
    """The study's tables in Markdown (docs/validation.md)."""
    lines = [
        f"theory (Eq 18, 21): lambda_T = {pred.lambda_T:.3f}, s_T = {pred.s_T:.4f}, s_* = {pred.s_star:.4f}",
        "",
        "| L x W | cells | grip | lambda_T | s_T | vs Eq 18 | s_* | lambda_U | lambda_N | mode (offset/depth at stretch) "
        "| event corr | failure | wall |",
        "|" + "---|" * 13,
    ]
    rows = sorted(table.ok, key=lambda r: (r["grip"], r["length"], r["width"]))
    for r in rows:
        fail = f"{r['failure_stretch']:.3f}" if r["ruptured"] else f"(not by {r['last_stretch']:.2f})"
        mode = r["mode"] if r["mode"] == "none" else f"{r['mode']} ({r['offset_ratio']:.2f} at {r['mode_at']:.2f})"
        lines.append(
            f"| {r['length']:g} x {r['width']:g} | {r['cells']} | {r['grip']} | {r['lambda_T']:.3f} | {r['s_T']:.4f} "
            f"| {100 * (r['s_T'] / pred.s_T - 1):+.0f} % | {r['s_star']:.4f} | {r['lambda_U']:.3f} | {r['lambda_N']:.2f} "
            f"| {mode} | {r['event_corr']:+.2f} | {fail} | {r['wall_seconds']:.0f} s |"
        )
    for r in table.failed:
        lines.append(f"failed: L = {r['length']:g}, W = {r['width']:g}, {r['grip']}: {r['error']}")
    lines += [
        "",
        "| periodic box | cells | lambda_T | s_T | vs Eq 18 | s_* (changed 20-80 %) | changed at lambda_T |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in box_table.ok:
        lines.append(
            f"| {r['cols']} x {r['rows']} | {r['cells']} | {r['lambda_T']:.3f} | {r['s_T']:.4f} | "
            f"{100 * (r['s_T'] / pred.s_T - 1):+.1f} % | {r['s_star']:.4f} | {100 * r['changed_at_lambda_T']:.0f} % |"
        )
    return "\n".join(lines)


def figure(table, box_table, pred):
    """s_T and s_* against W (one line per L) and against L (one line per W), for each grip,
    with the theory's lines and the periodic box's limit; o symmetric neck, x shear band."""
    rows = table.ok
    fig = plotting.figure(figsize=(13, 5.6), layout="constrained")
    axes = fig.subplots(2, 4, sharey="row")
    grips = [g for g in ("clamp", "slide") if any(r["grip"] == g for r in rows)]
    box = max(box_table.ok, key=lambda r: r["cells"], default=None)
    marker = {"symmetric": "o", "antisymmetric": "x", "none": "."}
    for i, (key, th, name) in enumerate((("s_T", pred.s_T, "$s_T$"), ("s_star", pred.s_star, "$s_*$"))):
        for j, (grip, across, along) in enumerate(
            (g, a, b) for a, b in (("width", "length"), ("length", "width")) for g in grips
        ):
            ax = axes[i, j]
            groups = sorted({r[along] for r in rows})
            for k, value in enumerate(groups):
                sub = sorted((r for r in rows if r["grip"] == grip and r[along] == value), key=lambda r: r[across])
                if not sub:
                    continue
                ax.plot(
                    [r[across] for r in sub],
                    [r[key] for r in sub],
                    "-",
                    color=f"C{k}",
                    lw=0.8,
                    label=f"{along[0].upper()} = {value:g}",
                )
                for r in sub:
                    ax.plot(r[across], r[key], marker[r["mode"]], color=f"C{k}", ms=5, mfc="none")
            ax.axhline(th, color="k", ls="--", lw=0.8, label="theory (Eq 18)" if key == "s_T" else "theory (Eq 21)")
            if box is not None and math.isfinite(box[key]):
                ax.axhline(box[key], color="0.5", ls=":", lw=1.0, label=f"periodic {box['cols']} x {box['rows']}")
            ax.set_xscale("log", base=2)
            ticks = sorted({r[across] for r in rows})
            ax.set_xticks(ticks, [f"{v:g}" for v in ticks])
            ax.minorticks_off()
            ax.set_xlabel(f"initial {across} {across[0].upper()} ($\\sqrt{{A_0}}$)")
            if j == 0:
                ax.set_ylabel(f"{name} ($K_A A_0$)")
            ax.set_title(f"({'abcdefgh'[4 * i + j]}) {grip} grips", fontsize=9, loc="left")
            ax.legend(fontsize=6)
    fig.suptitle("Fig 8: o symmetric neck, x antisymmetric shear band (from the deformed shape)", fontsize=9)
    return fig


if __name__ == "__main__":
    main()
