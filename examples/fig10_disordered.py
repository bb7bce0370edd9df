"""Fig 10: the two necking modes of disordered tissues (chi = 3.5).

For one sample of each mode ((a) catastrophic failure without propagation, (b) failure after the
neck has propagated): the initial configuration coloured by side number, deformed
configurations (the neck, then the thread it collapses into), and the nominal stress s (red)
with the cumulative number of T1 transitions (blue, dotted) against the stretch.

The two samples are picked from an ensemble table (``--table``, as written by
examples/fig11_ensemble.py; default results/disorder/ensemble_n300_a3_chi3.5.csv): the
catastrophic sample nearest the median failure stretch among those that necked in the middle
half of the strip, and the propagating sample whose neck lived longest; a sample from which a
piece (a corner of a grip) tore off before the thread is passed over. ``--seeds A,B`` chooses
them instead. Without a table, a few samples are run first.

Usage: python examples/fig10_disordered.py [--quick] [--table CSV] [--seeds A,B] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from tissue import disorder, plotting, sweep
from tissue.tensile import uniaxial_stretch

PAPER = dict(n_cells=300, aspect=3.0, chi=3.5, kappa=0.16, step=0.001)
QUICK = dict(n_cells=80, aspect=2.0, chi=3.5, kappa=0.16, step=0.004)
SIDE_COLOURS = {3: "#e7298a", 4: "#66a61e", 5: "#1b9e77", 6: "#eeeeee", 7: "#7570b3", 8: "#d95f02", 9: "#a6761d"}


def side_colours(t) -> list[str]:
    return [SIDE_COLOURS.get(int(n), "#666666") for n in t.side_counts()]


def candidates(table: sweep.SweepTable, length: float = 30.0) -> tuple[list[int], list[int]]:
    """Seeds to show, best first: catastrophic samples whose neck formed in the middle half of
    the strip (away from the grips), by closeness to the median failure stretch of those; and
    propagating samples, longest neck lifetime first."""

    def life(r):
        end = (
            r["lambda_thread"]
            if r["lambda_thread"] is not None and math.isfinite(r["lambda_thread"])
            else r["lambda_end"]
        )
        return end - r["lambda_T"]

    rows = [r for r in table.ok if not r.get("stopped")]
    cat = [
        r
        for r in rows
        if r.get("mode") == "catastrophic"
        and r["x_min_width"] is not None
        and 0.25 * length <= r["x_min_width"] <= 0.75 * length
        and r["failure_stretch"] is not None
        and math.isfinite(r["failure_stretch"])
    ]
    prop = sorted((r for r in rows if r.get("mode") == "propagating"), key=life, reverse=True)
    if not cat or not prop:
        raise SystemExit(
            f"the table has {len(cat)} catastrophic and {len(prop)} propagating samples; need one of each (or --seeds)"
        )
    med = float(np.median([r["failure_stretch"] for r in cat]))
    cat.sort(key=lambda r: abs(r["failure_stretch"] - med))
    return [int(r["seed"]) for r in cat], [int(r["seed"]) for r in prop]


def in_one_piece(r) -> bool:
    """No part of the strip (e.g. a corner of a grip) tore off before the thread formed."""
    a = disorder.analyse_curve(r)
    end = a["lambda_thread"] if math.isfinite(a["lambda_thread"]) else a["lambda_end"]
    return all(s["tissue"].topology()[0] == 1 for s in r.snapshots if s["stretch"] <= end + 1e-9)


def run(cfg: dict, seed: int):
    t = disorder.voronoi_strip(cfg["n_cells"], cfg["aspect"], seed, kappa=cfg["kappa"], chi=cfg["chi"])
    snaps = tuple(np.round(np.arange(1.0, 3.0001, 0.01), 3))
    return uniaxial_stretch(tissue=t, kappa=cfg["kappa"], chi=cfg["chi"], step=cfg["step"], snapshot_stretches=snaps)


def panel(fig, gs_col, r, seed: int, title: str, letter: str, xlim: tuple[float, float]):
    a = disorder.analyse(r)
    lam_T, end = a["lambda_T"], a["lambda_thread"] if math.isfinite(a["lambda_thread"]) else a["lambda_end"]
    show = sorted({round(x, 3) for x in (lam_T, 0.5 * (lam_T + end), end)})
    sub = gs_col.subgridspec(len(show) + 2, 1, height_ratios=[1.0] * (len(show) + 1) + [2.2], hspace=0.35)
    xmin, xmax = xlim
    ax = fig.add_subplot(sub[0])
    from matplotlib.collections import PolyCollection

    def draw(ax, t, faces):
        v = t.vertices
        ax.add_collection(PolyCollection([v[c] for c in t.cells], facecolors=faces, edgecolors="k", linewidths=0.15))
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_axis_off()
        ax.set_xlim(xmin, xmax)

    draw(ax, r.initial, side_colours(r.initial))
    ax.set_title(f"({letter}) {title}: seed {seed}, {a['n_defects']} initial defects", fontsize=7, loc="left")
    for i, x in enumerate(show):
        s = min(r.snapshots, key=lambda s: abs(s["stretch"] - x))
        ax = fig.add_subplot(sub[i + 1])
        faces = np.where(s["rearranged"], "#f4a582", "#d1e5f0")
        draw(ax, s["tissue"], list(faces))
        ax.text(
            0.0, 1.0, rf"$\lambda$ = {s['stretch']:.2f}", transform=ax.transAxes, ha="left", va="bottom", fontsize=6
        )
    ax = fig.add_subplot(sub[-1])
    c = r.curve
    ax.plot(c["stretch"], disorder.nominal_stress(r), color="C3", lw=1.0)
    ax.set_xlabel(r"stretch $\lambda$", fontsize=8)
    ax.set_ylabel(r"nominal stress $s = F / \bar W_0$", fontsize=8, color="C3")
    ax.tick_params(labelsize=7)
    ax.set_ylim(bottom=0)
    ax.axvline(lam_T, color="0.3", lw=0.6, ls="--")
    ax.text(lam_T, 0.99, r"$\lambda_T$ ", transform=ax.get_xaxis_transform(), fontsize=7, va="top", ha="right")
    if math.isfinite(a["lambda_thread"]):
        ax.axvline(a["lambda_thread"], color="0.3", lw=0.6, ls=":")
        right = a["lambda_thread"] < 1.0 + 0.85 * (c["stretch"][-1] - 1.0)
        ax.text(
            a["lambda_thread"],
            0.12,
            " thread" if right else "thread ",
            transform=ax.get_xaxis_transform(),
            fontsize=7,
            va="bottom",
            ha="left" if right else "right",
        )
    ax2 = ax.twinx()
    ax2.plot(c["stretch"], c["t1_count"], color="C0", ls=":", lw=1.2)
    ax2.set_ylabel("cumulative T1 count", fontsize=8, color="C0")
    ax2.tick_params(labelsize=7)
    ax.set_xlim(1.0, c["stretch"][-1])
    return a


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="80-cell strips with 0.4 %% steps")
    ap.add_argument("--table", type=Path, default=Path("results/disorder/ensemble_n300_a3_chi3.5.csv"))
    ap.add_argument("--seeds", type=str, default="", help="catastrophic,propagating seeds")
    ap.add_argument("--out", type=Path, default=Path("figures/fig10"))
    args = ap.parse_args()
    cfg = QUICK if args.quick else PAPER
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    length = math.sqrt(cfg["n_cells"] * cfg["aspect"])
    if args.seeds:
        lists = [[int(x)] for x in args.seeds.split(",")]
    else:
        if not args.quick and args.table.is_file():
            table = sweep.read_csv(args.table)
        else:
            table = disorder.ensemble(
                12,
                n_cells=cfg["n_cells"],
                aspect=cfg["aspect"],
                chi=cfg["chi"],
                kappa=cfg["kappa"],
                step=cfg["step"],
                out=args.out / "fig10_candidates.csv",
                progress=False,
            )
        lists = list(candidates(table, length))
    runs, seeds = [], []
    for options in lists:
        for k, seed in enumerate(options):
            r = run(cfg, seed)
            if in_one_piece(r) or k == len(options) - 1 or k >= 4:
                runs.append(r)
                seeds.append(seed)
                break
    fig = plotting.figure(figsize=(7.2, 6.2))
    gs = fig.add_gridspec(1, 2, wspace=0.45)
    out = {}
    xlim = (
        min(r.initial.vertices[:, 0].min() for r in runs) - 0.5,
        max(s["tissue"].vertices[:, 0].max() for r in runs for s in r.snapshots) + 0.5,
    )
    for col, (r, seed, title, letter) in enumerate(
        zip(runs, seeds, ("catastrophic failure", "necking propagation"), "ab")
    ):
        out[title] = panel(fig, gs[0, col], r, seed, title, letter, xlim)
    from matplotlib.patches import Patch

    fig.legend(
        handles=[
            Patch(facecolor=c, edgecolor="k", lw=0.3, label=f"{n} sides")
            for n, c in SIDE_COLOURS.items()
            if 4 <= n <= 8
        ],
        loc="upper center",
        ncol=5,
        fontsize=6,
        frameon=False,
        bbox_to_anchor=(0.5, 0.955),
    )
    fig.suptitle(
        f"Fig 10: disordered tissues, N = {cfg['n_cells']}, L/W = {cfg['aspect']:g}, $\\chi$ = {cfg['chi']:g}, "
        f"$\\kappa$ = {cfg['kappa']:g}; cells that changed neighbours in orange",
        fontsize=8,
    )
    plotting.save(fig, args.out / "fig10_disordered.png")
    out["seeds"] = list(seeds)
    out["wall_seconds"] = time.perf_counter() - t0
    (args.out / "fig10_summary.json").write_text(json.dumps(out, indent=2, default=float) + "\n")
    print(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
