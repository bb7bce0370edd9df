"""Fig S1: elastic stress-stretch curves of ordered and disordered tissues (chi = 3.5).

Every disordered sample of the ensemble (thin lines; their mean in red) against the ordered
strip (black) and the homogeneous theory, Eq (17) (dotted), up to the ordered strip's
bifurcation. The lower panel shows the disordered curves relative to the ordered one, and the
cumulative T1 count per cell of the disordered samples (the ordered strip has none before its
bifurcation).

Reads the curves that examples/fig11_ensemble.py saved (``--curves``, default
results/disorder/curves); without them (or with --quick) it runs a few samples itself.

Usage: python examples/figS1_elastic.py [--quick] [--curves DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tissue import disorder, plotting, theory
from tissue.tensile import uniaxial_stretch

PAPER = dict(n_cells=300, aspect=3.0, chi=3.5, kappa=0.16, step=0.001, length=30.0, width=10.0)
QUICK = dict(n_cells=80, aspect=2.0, chi=3.5, kappa=0.16, step=0.004, length=12.0, width=6.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--curves", type=Path, default=Path("results/disorder/curves"))
    ap.add_argument("--samples", type=int, default=6, help="samples to run when no saved curves are found")
    ap.add_argument("--out", type=Path, default=Path("figures/figS1"))
    args = ap.parse_args()
    cfg = QUICK if args.quick else PAPER
    args.out.mkdir(parents=True, exist_ok=True)
    lam_max = 1.5
    ordered = uniaxial_stretch(
        length=cfg["length"],
        width=cfg["width"],
        kappa=cfg["kappa"],
        chi=cfg["chi"],
        step=cfg["step"],
        max_stretch=lam_max,
        snapshot_stretches=(1.0,),
    )
    lam_To = disorder.analyse_curve(ordered)["lambda_T"]
    key = f"n{cfg['n_cells']}_a{cfg['aspect']:g}_chi{cfg['chi']:g}_k{cfg['kappa']:g}_l0_s"
    files = sorted(args.curves.glob(key + "*.npz")) if not args.quick else []
    curves = []
    if files:
        for f in files:
            c, _, snaps = disorder.load_run(f)
            if "nominal_stress" not in c:
                raise SystemExit(f"{f} was saved without the nominal stress; rerun examples/fig11_ensemble.py")
            c["stress"] = c["nominal_stress"]
            curves.append((c, snaps[0]["tissue"].n_cells if snaps else cfg["n_cells"]))
    else:
        for seed in range(args.samples):
            t = disorder.voronoi_strip(cfg["n_cells"], cfg["aspect"], seed, kappa=cfg["kappa"], chi=cfg["chi"])
            r = uniaxial_stretch(
                tissue=t,
                kappa=cfg["kappa"],
                chi=cfg["chi"],
                step=cfg["step"],
                max_stretch=lam_max,
                snapshot_stretches=(1.0,),
            )
            curves.append(({**r.curve, "stress": disorder.nominal_stress(r)}, t.n_cells))

    grid = np.round(np.arange(1.0, lam_To + 1e-9, cfg["step"]), 6)
    s_o = np.interp(grid, ordered.curve["stretch"], disorder.nominal_stress(ordered))
    dis = np.array([np.interp(grid, c["stretch"], c["stress"], right=np.nan) for c, _ in curves])
    t1 = np.array([np.interp(grid, c["stretch"], c["t1_count"], right=np.nan) / n for c, n in curves])
    s_th = theory.elastic_stress(grid, cfg["kappa"], cfg["chi"])

    fig = plotting.figure(figsize=(4.6, 5.4))
    axes = fig.subplots(2, 1, sharex=True, gridspec_kw=dict(height_ratios=[2.2, 1.3], hspace=0.08))
    ax = axes[0]
    for row in dis:
        ax.plot(grid, row, color="C3", lw=0.4, alpha=0.25)
    ax.plot(grid, np.nanmean(dis, axis=0), color="C3", lw=1.4, label=f"disordered, mean of {len(dis)}")
    ax.plot(grid, s_o, color="k", lw=1.2, label="ordered (simulation)")
    ax.plot(grid, s_th, color="0.4", lw=1.0, ls=":", label="ordered (theory, Eq 17)")
    ax.set_ylabel(r"nominal stress $s = F / \bar W_0$ ($K_A A_0$)", fontsize=8)
    ax.legend(fontsize=7, frameon=False, loc="upper left")
    ax.tick_params(labelsize=7)
    ax.set_title(
        f"Fig S1: elastic response, N = {cfg['n_cells']}, L/W = {cfg['aspect']:g}, $\\kappa$ = {cfg['kappa']:g}, "
        f"$\\chi$ = {cfg['chi']:g}",
        fontsize=8,
    )
    ax = axes[1]
    ratio = dis / np.where(s_o > 0, s_o, np.nan)
    ax.plot(grid, np.nanmean(ratio, axis=0), color="C3", lw=1.2, label=r"$s_{disordered} / s_{ordered}$ (mean)")
    ax.fill_between(
        grid,
        np.nanpercentile(ratio, 10, axis=0),
        np.nanpercentile(ratio, 90, axis=0),
        color="C3",
        alpha=0.2,
        lw=0,
        label="10-90 % of samples",
    )
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_ylim(0.0, 1.6)
    ax.set_ylabel("stress ratio", fontsize=8)
    ax.set_xlabel(r"stretch $\lambda$", fontsize=8)
    ax.tick_params(labelsize=7)
    ax2 = ax.twinx()
    ax2.plot(grid, np.nanmean(t1, axis=0), color="C0", ls="--", lw=1.0, label="T1s per cell (disordered mean)")
    ax2.set_ylabel("T1s per cell", fontsize=8, color="C0")
    ax2.tick_params(labelsize=7)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=6, frameon=False, loc="lower left")
    ax.set_xlim(1.0, grid[-1])
    plotting.save(fig, args.out / "figS1_elastic.png")

    at = {}
    for lam in (1.1, 1.2, 1.3, 1.4):
        i = int(np.argmin(np.abs(grid - lam)))
        if abs(grid[i] - lam) < 1e-6:
            at[str(lam)] = {
                "ordered": float(s_o[i]),
                "theory": float(s_th[i]),
                "disordered_mean": float(np.nanmean(dis[:, i])),
                "disordered_std": float(np.nanstd(dis[:, i])),
                "ratio_mean": float(np.nanmean(ratio[:, i])),
                "t1_per_cell": float(np.nanmean(t1[:, i])),
            }
    summary = {"samples": len(dis), "ordered_lambda_T": lam_To, "at": at}
    (args.out / "figS1_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
