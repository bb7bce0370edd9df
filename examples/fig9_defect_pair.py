"""Fig 9: necking of a hexagonal strip with one pentagon-heptagon pair (a dislocation).

(a) the initial strip with the pentagon (green) and heptagon (purple); (b) deformed
configurations coloured by sigma_xx, the pair outlined: the neck starts at the defect; (c) the
stress-stretch curve beside the defect-free strip's and the control with the slip line run
through the strip (its two boundary kinks, no interior defect). With --sites the defect is also put at
other places along the strip and the material x of the first T1s and of the narrowest section
after the bifurcation is tabulated against the defect's (docs/disorder.md).

Usage: python examples/fig9_defect_pair.py [--quick] [--out DIR] [--sites 8,15,22]
(--quick: a 16 x 6 strip with 0.4 % steps, seconds; default: the paper's 30 x 10 strip, 0.1 %.)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tissue import defects, disorder, plotting
from tissue.measure import centroids
from tissue.tensile import uniaxial_stretch

PAPER = dict(length=30.0, width=10.0, step=0.001, kappa=0.16, chi=3.7)
QUICK = dict(length=16.0, width=6.0, step=0.004, kappa=0.16, chi=3.7)
SHOW = (1.3, 1.42, 1.5, 1.65, 1.9)


def run(cfg: dict, site=None, max_stretch: float = 3.0, snaps=(1.0, *SHOW)):
    t, where = defects.defect_pair(cfg["length"], cfg["width"], site=site, kappa=cfg["kappa"], chi=cfg["chi"])
    r = uniaxial_stretch(
        tissue=t,
        kappa=cfg["kappa"],
        chi=cfg["chi"],
        step=cfg["step"],
        max_stretch=max_stretch,
        snapshot_stretches=tuple(snaps),
    )
    x_site = float(centroids(r.initial)[[where.pentagon, where.heptagon], 0].mean())
    return r, where, x_site


def figure(r, where, ordered, control, cfg: dict, path: Path) -> Path:
    from matplotlib.colors import Normalize

    snaps = [
        min(r.snapshots, key=lambda s: abs(s["stretch"] - x)) for x in SHOW if x <= r.snapshots[-1]["stretch"] + 1e-9
    ]
    fig = plotting.figure(figsize=(7.0, 1.05 * (len(snaps) + 1) + 2.6))
    gs = fig.add_gridspec(
        len(snaps) + 2,
        2,
        width_ratios=[40, 1],
        height_ratios=[1.0] * (len(snaps) + 1) + [2.4],
        hspace=0.25,
        wspace=0.03,
    )
    xmin = r.initial.vertices[:, 0].min() - 0.5
    xmax = max(s["tissue"].vertices[:, 0].max() for s in snaps) + 0.5

    def mark(ax, t, filled: bool):
        v = t.vertices
        for cell, colour in ((where.pentagon, "#1b9e77"), (where.heptagon, "#7570b3")):
            poly = v[t.cells[cell]]
            ax.fill(
                *poly.T,
                facecolor=colour if filled else "none",
                edgecolor=colour,
                lw=1.2 if not filled else 0.4,
                zorder=3,
            )

    ax = fig.add_subplot(gs[0, 0])
    sides = r.initial.side_counts()
    face = np.where(sides == 6, 0.92, 0.75)
    plotting.draw_tissue(ax, r.initial, face, cmap="gray", norm=Normalize(0, 1), linewidth=0.25)
    mark(ax, r.initial, True)
    for cell in where.boundary_defects:
        poly = r.initial.vertices[r.initial.cells[cell]]
        ax.fill(*poly.T, facecolor="#d95f02", edgecolor="k", lw=0.3, zorder=3)
    ax.set_xlim(xmin, xmax)
    ax.set_title(
        "(a) initial: pentagon (green), heptagon (purple); boundary pentagon at the slip line's exit (orange)",
        fontsize=7,
        loc="left",
    )

    sxx = np.concatenate([s["cell_stress"][:, 0, 0] for s in snaps])
    norm = Normalize(vmin=min(0.0, float(np.percentile(sxx, 1))), vmax=float(np.percentile(sxx, 99)))
    pc = None
    for i, s in enumerate(snaps):
        ax = fig.add_subplot(gs[i + 1, 0])
        pc = plotting.draw_tissue(
            ax, s["tissue"], s["cell_stress"][:, 0, 0], cmap="coolwarm", norm=norm, linewidth=0.15
        )
        mark(ax, s["tissue"], False)
        ax.set_xlim(xmin, xmax)
        ax.text(
            -0.01, 0.5, rf"$\lambda$ = {s['stretch']:.2f}", transform=ax.transAxes, ha="right", va="center", fontsize=7
        )
        if i == 0:
            ax.set_title(
                "(b) deformed configurations, coloured by $\\sigma_{xx}$; the pair outlined", fontsize=7, loc="left"
            )
    cb = fig.colorbar(pc, cax=fig.add_subplot(gs[1 : len(snaps) + 1, 1]))
    cb.set_label(r"$\sigma_{xx}$ ($K_A A_0$)", fontsize=7)
    cb.ax.tick_params(labelsize=6)

    ax = fig.add_subplot(gs[-1, :])
    a, b, k = disorder.analyse_curve(r), disorder.analyse_curve(ordered), disorder.analyse_curve(control)
    ax.plot(
        control.curve["stretch"],
        disorder.nominal_stress(control),
        color="C0",
        lw=0.8,
        ls="--",
        label=f"control, kinks only: $s_T$ = {k['s_T']:.4f}, $s_*$ = {k['s_star']:.4f}",
    )
    ax.plot(
        ordered.curve["stretch"],
        disorder.nominal_stress(ordered),
        color="0.45",
        lw=1.0,
        label=f"defect-free: $s_T$ = {b['s_T']:.4f}, $s_*$ = {b['s_star']:.4f}",
    )
    ax.plot(
        r.curve["stretch"],
        disorder.nominal_stress(r),
        color="C3",
        lw=1.1,
        label=f"one 5-7 pair: $s_T$ = {a['s_T']:.4f}, $s_*$ = {a['s_star']:.4f}",
    )
    ax.plot([a["lambda_T"]], [a["s_T"]], "v", color="C3", ms=4)
    ax.plot([b["lambda_T"]], [b["s_T"]], "v", color="0.45", ms=4)
    first = r.curve["stretch"][np.flatnonzero(r.curve["t1_count"] > 0)[0]]
    ax.axvline(first, color="C3", lw=0.6, ls=":", label=f"first T1 at the defect, $\\lambda$ = {first:.3f}")
    for s in SHOW:
        ax.axvline(s, color="0.85", lw=0.5, zorder=0)
    ax.set_xlabel(r"stretch $\lambda$")
    ax.set_ylabel(r"nominal stress $s = F / \bar W_0$ ($K_A A_0$)")
    ax.set_title("(c) stress-stretch response", fontsize=7, loc="left")
    ax.legend(fontsize=7, loc="upper right", frameon=False, ncol=2, columnspacing=1.0)
    ax.set_xlim(1.0, max(r.curve["stretch"][-1], ordered.curve["stretch"][-1]))
    top = max(float(np.max(disorder.nominal_stress(x))) for x in (r, ordered, control))
    ax.set_ylim(0, 1.45 * top)
    fig.suptitle(
        f"Fig 9: one pentagon-heptagon pair, L = {cfg['length']:g}, W = {cfg['width']:g}, $\\kappa$ = {cfg['kappa']:g}, "
        f"$\\chi$ = {cfg['chi']:g}, step {100 * cfg['step']:g} %",
        fontsize=8,
        y=0.93,
    )
    return plotting.save(fig, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small strip, coarse steps (seconds)")
    ap.add_argument("--out", type=Path, default=Path("figures/fig9"))
    ap.add_argument(
        "--sites", type=str, default="", help="comma-separated defect x positions for the neck-position table"
    )
    args = ap.parse_args()
    cfg = QUICK if args.quick else PAPER
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    snaps = tuple(np.round(np.arange(1.0, 3.0, 0.025), 3)) + SHOW
    r, where, x_site = run(cfg, snaps=sorted(set(snaps)))
    ordered = uniaxial_stretch(
        length=cfg["length"],
        width=cfg["width"],
        kappa=cfg["kappa"],
        chi=cfg["chi"],
        step=cfg["step"],
        snapshot_stretches=(1.0,),
    )
    t_c, kinks = defects.slip_step(cfg["length"], cfg["width"], kappa=cfg["kappa"], chi=cfg["chi"])
    control = uniaxial_stretch(
        tissue=t_c,
        kappa=cfg["kappa"],
        chi=cfg["chi"],
        step=cfg["step"],
        snapshot_stretches=tuple(np.round(np.arange(1.0, 3.0, 0.025), 3)),
    )
    figure(r, where, ordered, control, cfg, args.out / "fig9_defect_pair.png")
    summary = {
        "first_t1_stretch": {
            "defect": float(r.curve["stretch"][np.flatnonzero(r.curve["t1_count"] > 0)[0]]),
            "ordered": float(ordered.curve["stretch"][np.flatnonzero(ordered.curve["t1_count"] > 0)[0]]),
        },
        "config": cfg,
        "site": where.as_dict(),
        "site_x_initial": x_site,
        "defect": {
            **disorder.analyse_curve(r),
            **disorder.neck_position(r, site=x_site),
            "defects": disorder.defect_statistics(r.initial),
        },
        "ordered": {**disorder.analyse_curve(ordered), **disorder.neck_position(ordered)},
        "control_kinks_only": {
            **disorder.analyse_curve(control),
            **disorder.neck_position(control, site=x_site),
            "kinks": kinks,
            "first_t1_stretch": float(control.curve["stretch"][np.flatnonzero(control.curve["t1_count"] > 0)[0]]),
        },
    }
    table = []
    for xs in [float(x) for x in args.sites.split(",") if x.strip()]:
        y_mid = 0.5 * (centroids(r.initial)[:, 1].min() + centroids(r.initial)[:, 1].max())
        rr, _, xi = run(cfg, site=(xs, y_mid), max_stretch=1.7, snaps=tuple(np.round(np.arange(1.0, 1.7, 0.025), 3)))
        table.append(
            {"site_x": xi, **disorder.neck_position(rr, site=xi), "lambda_T": disorder.analyse_curve(rr)["lambda_T"]}
        )
    summary["sites"] = table
    summary["wall_seconds"] = time.perf_counter() - t0
    (args.out / "fig9_summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(
        json.dumps(
            {k: summary[k] for k in ("defect", "ordered", "control_kinks_only", "sites")}, indent=1, default=float
        )
    )


if __name__ == "__main__":
    main()
