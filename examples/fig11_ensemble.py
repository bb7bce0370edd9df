"""Fig 11: necking stresses of disordered tissues over an ensemble of samples.

(a) bifurcation stress s_T and (b) propagation stress s_* of every sample (N = 300, L/W = 3,
chi = 3.5, kappa = 0.16), coloured by the number of initial defects (non-hexagonal interior
cells), with the ensemble mean (dashed) against the ordered strip (solid) and the theory
(dotted); open symbols are samples that failed catastrophically. (c) s_T and (d) lambda_T
against chi for ordered and disordered tissues (disordered: mean and standard deviation over
samples). (e) the stretch at complete failure (rupture), by failure mode.

Runs the ensemble through tissue.disorder.ensemble (resumable: the CSVs in --data are reused),
the chi sweep, and the ordered references, then draws the figure and writes the numbers to
fig11_summary.json.

Usage: python examples/fig11_ensemble.py [--quick] [--samples 50] [--chi-samples 8]
       [--workers 2] [--data DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import matplotlib
import numpy as np

from tissue import disorder, plotting, sweep, theory

PAPER = dict(n_cells=300, aspect=3.0, kappa=0.16, chi=3.5, step=0.001, length=30.0, width=10.0)
QUICK = dict(n_cells=80, aspect=2.0, kappa=0.16, chi=3.5, step=0.004, length=12.0, width=6.0)
CHIS = (3.3, 3.4, 3.5, 3.6, 3.7)


def finite(a) -> np.ndarray:
    a = np.asarray(a, float)
    return a[np.isfinite(a)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="80-cell strips, few samples, 0.4 %% steps")
    ap.add_argument("--samples", type=int, default=None, help="ensemble size (default 50; quick 6)")
    ap.add_argument("--chi-samples", type=int, default=None, help="disordered samples per chi (default 8; quick 2)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--data", type=Path, default=None, help="where the CSVs go (default results/disorder[_quick])")
    ap.add_argument("--out", type=Path, default=Path("figures/fig11"))
    args = ap.parse_args()
    cfg = QUICK if args.quick else PAPER
    n_samples = args.samples or (6 if args.quick else 50)
    n_chi = args.chi_samples or (2 if args.quick else 8)
    data = args.data or Path("results/disorder_quick" if args.quick else "results/disorder")
    data.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    common = dict(workers=args.workers, progress=True)

    t0 = time.perf_counter()
    ens = disorder.ensemble(
        n_samples,
        n_cells=cfg["n_cells"],
        aspect=cfg["aspect"],
        chi=cfg["chi"],
        kappa=cfg["kappa"],
        step=cfg["step"],
        out=data / f"ensemble_n{cfg['n_cells']}_a{cfg['aspect']:g}_chi{cfg['chi']:g}.csv",
        curves=data / "curves",
        **common,
    )
    t_ens = time.perf_counter() - t0
    geo = dict(length=cfg["length"], width=cfg["width"], kappa=cfg["kappa"], step=cfg["step"])
    ordered_params = sweep.grid(chi=list(CHIS), max_stretch=3.0, **geo)
    ordered = sweep.run(disorder.ordered_run, ordered_params, out=data / "ordered_chi.csv", **common)
    chi_params = sweep.grid(
        seed=range(n_chi),
        chi=list(CHIS),
        n_cells=cfg["n_cells"],
        aspect=cfg["aspect"],
        kappa=cfg["kappa"],
        step=cfg["step"],
        max_stretch=2.5,
    )
    chi_table = sweep.run(disorder.sample_run, chi_params, out=data / f"chi_sweep_n{cfg['n_cells']}.csv", **common)

    rows = [r for r in ens.ok if not r.get("stopped")]  # a solver or topology error ended loading early
    stopped = [r["seed"] for r in ens.ok if r.get("stopped")]
    s_T, s_star = np.array([r["s_T"] for r in rows], float), np.array([r["s_star"] for r in rows], float)
    n_def = np.array([r["n_defects"] for r in rows], float)
    modes = np.array([r["mode"] for r in rows])
    fail = np.array([r["failure_stretch"] for r in rows], float)
    o = {r["chi"]: r for r in ordered.ok}
    o35 = o[cfg["chi"]]
    th35 = theory.necking(cfg["kappa"], cfg["chi"], 0.1)

    from matplotlib.colors import Normalize

    fig = plotting.figure(figsize=(7.2, 7.4))
    gs = fig.add_gridspec(3, 2, hspace=0.6, wspace=0.5)
    norm = Normalize(n_def.min(), n_def.max() if n_def.max() > n_def.min() else n_def.min() + 1)
    idx = np.arange(len(rows))
    for k, (vals, name, ref_sim, ref_th, letter) in enumerate(
        ((s_T, "s_T", o35["s_T"], th35.s_T, "a"), (s_star, "s_*", o35["s_star"], th35.s_star, "b"))
    ):
        ax = fig.add_subplot(gs[0, k])
        cat = modes == "catastrophic"
        sc = ax.scatter(
            idx[~cat],
            vals[~cat],
            c=n_def[~cat],
            cmap="viridis",
            norm=norm,
            s=16,
            edgecolors="k",
            linewidths=0.3,
            label="propagating",
        )
        ax.scatter(
            idx[cat],
            vals[cat],
            facecolors="none",
            edgecolors=matplotlib.colormaps["viridis"](norm(n_def[cat])),
            s=16,
            linewidths=1.0,
            label="catastrophic",
        )
        m = float(np.nanmean(vals))
        ax.axhline(m, color="C3", ls="--", lw=1.0, label=f"disordered mean {m:.4f}")
        ax.axhline(ref_sim, color="k", ls="-", lw=1.0, label=f"ordered simulation {ref_sim:.4f}")
        ax.axhline(ref_th, color="0.5", ls=":", lw=1.0, label=f"ordered theory {ref_th:.4f}")
        ax.set_xlabel("sample", fontsize=8)
        ax.set_ylabel(f"${name}$ ($K_A A_0$)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_ylim(0, 1.9 * max(np.nanmax(vals), ref_sim, ref_th))
        handles, labels = ax.get_legend_handles_labels()
        order = [2, 3, 4, 0, 1]  # lines first, then the two symbols
        ax.legend(
            [handles[i] for i in order],
            [labels[i] for i in order],
            fontsize=5.5,
            frameon=False,
            loc="upper left",
            ncol=2,
            columnspacing=0.8,
            handlelength=1.4,
            borderaxespad=0.2,
        )
        ax.set_title(f"({letter}) {'bifurcation' if k == 0 else 'propagation'} stress", fontsize=8, loc="left")
        cb = fig.colorbar(sc, ax=ax, fraction=0.05, pad=0.03)
        cb.set_label("initial defects", fontsize=7)
        cb.ax.tick_params(labelsize=6)

    chi_rows = [r for r in chi_table.ok if not r.get("stopped")]
    chis = np.array(CHIS)
    lam_grid = np.linspace(CHIS[0], CHIS[-1], 60)
    th_curve = []
    for c in lam_grid:
        try:
            p = theory.necking(cfg["kappa"], float(c), 0.1)
            th_curve.append((p.s_T, p.lambda_T))
        except theory.TheoryError:
            th_curve.append((math.nan, math.nan))
    th_curve = np.array(th_curve)
    for k, (key, label, letter) in enumerate((("s_T", "$s_T$ ($K_A A_0$)", "c"), ("lambda_T", r"$\lambda_T$", "d"))):
        ax = fig.add_subplot(gs[1, k])
        mean = [np.nanmean([r[key] for r in chi_rows if r["chi"] == c]) for c in chis]
        std = [np.nanstd([r[key] for r in chi_rows if r["chi"] == c]) for c in chis]
        ax.errorbar(
            chis,
            mean,
            yerr=std,
            fmt="o-",
            color="C3",
            ms=4,
            lw=1.0,
            capsize=2,
            label=f"disordered ({n_chi} per $\\chi$)",
        )
        ax.plot(
            chis,
            [o[c][key] if c in o else math.nan for c in chis],
            "s-",
            color="k",
            ms=4,
            lw=1.0,
            label="ordered (simulation)",
        )
        ax.plot(lam_grid, th_curve[:, k], ":", color="0.5", lw=1.0, label="ordered (theory)")
        ax.set_xlabel(r"shape index $\chi$", fontsize=8)
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, frameon=False)
        ax.set_title(f"({letter}) {label.split(' ')[0]} against $\\chi$", fontsize=8, loc="left")

    ax = fig.add_subplot(gs[2, 0])
    bins = np.arange(1.4, 3.05, 0.1)
    ax.hist(
        [finite(fail[modes == "catastrophic"]), finite(fail[modes == "propagating"])],
        bins=bins,
        stacked=True,
        color=["C1", "C0"],
        label=["catastrophic", "propagating"],
        edgecolor="k",
        linewidth=0.3,
    )
    unbroken = int((~np.isfinite(fail)).sum())
    ax.axvline(np.nanmedian(fail), color="k", ls="--", lw=0.8, label=f"median {np.nanmedian(fail):.2f}")
    ax.set_xlabel(r"stretch at complete failure $\lambda_f$", fontsize=8)
    ax.set_ylabel("samples", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, frameon=False)
    ax.set_title(f"(e) failure stretch ({unbroken} unbroken at $\\lambda$ = 3)", fontsize=8, loc="left")

    ax = fig.add_subplot(gs[2, 1])
    life = np.array(
        [(r["lambda_thread"] if math.isfinite(r["lambda_thread"]) else r["lambda_end"]) - r["lambda_T"] for r in rows]
    )
    ax.scatter(
        n_def, life, c=["C1" if m == "catastrophic" else "C0" for m in modes], s=12, edgecolors="k", linewidths=0.3
    )
    ax.axhline(disorder.CATASTROPHIC_STRETCH, color="k", ls="--", lw=0.8, label="mode threshold")
    ax.scatter([], [], c="C0", s=12, edgecolors="k", linewidths=0.3, label="propagating")
    ax.scatter([], [], c="C1", s=12, edgecolors="k", linewidths=0.3, label="catastrophic")
    ax.set_xlabel("initial defects", fontsize=8)
    ax.set_ylabel(r"neck lifetime $\lambda_{thread} - \lambda_T$", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, frameon=False)
    ax.set_title("(f) failure mode rule", fontsize=8, loc="left")

    fig.suptitle(
        f"Fig 11: {len(rows)} disordered samples, N = {cfg['n_cells']}, L/W = {cfg['aspect']:g}, "
        f"$\\kappa$ = {cfg['kappa']:g}, $\\chi$ = {cfg['chi']:g}",
        fontsize=8,
        y=0.96,
    )
    fig.subplots_adjust(top=0.92)
    plotting.save(fig, args.out / "fig11_ensemble.png")

    summary = {
        "samples": len(rows),
        "failed": len(ens.failed),
        "stopped_early": stopped,
        "ensemble_wall_seconds_this_call": t_ens,
        "ensemble_sample_seconds": {
            "sum": float(np.nansum([r["wall_seconds"] for r in rows])),
            "median": float(np.nanmedian([r["wall_seconds"] for r in rows])),
        },
        "s_T": {
            "mean": float(np.nanmean(s_T)),
            "std": float(np.nanstd(s_T)),
            "cv": float(np.nanstd(s_T) / np.nanmean(s_T)),
        },
        "s_star": {
            "mean": float(np.nanmean(s_star)),
            "std": float(np.nanstd(s_star)),
            "n": int(np.isfinite(s_star).sum()),
        },
        "s_star_propagating": float(np.nanmean(s_star[modes == "propagating"]))
        if (modes == "propagating").any()
        else math.nan,
        "ordered": {k: o35[k] for k in ("lambda_T", "s_T", "s_star", "failure_stretch", "mode")},
        "theory": {"s_T": th35.s_T, "s_star": th35.s_star, "lambda_T": th35.lambda_T},
        "modes": {m: int((modes == m).sum()) for m in disorder.MODES},
        "failure_stretch": {
            "median": float(np.nanmedian(fail)),
            "q25": float(np.nanpercentile(fail, 25)),
            "q75": float(np.nanpercentile(fail, 75)),
            "unbroken": unbroken,
            "within_0.3_of_2": int((np.abs(fail - 2.0) <= 0.3).sum()),
        },
        "n_defects": {"mean": float(n_def.mean()), "min": int(n_def.min()), "max": int(n_def.max())},
        "corr_s_T_n_defects": float(np.corrcoef(n_def, s_T)[0, 1]) if len(rows) > 2 else math.nan,
        "n_necks": {int(k): int(v) for k, v in zip(*np.unique([r["n_necks"] for r in rows], return_counts=True))},
        "chi_sweep": {
            str(c): {
                "disordered_s_T": float(np.nanmean([r["s_T"] for r in chi_rows if r["chi"] == c])),
                "disordered_lambda_T": float(np.nanmean([r["lambda_T"] for r in chi_rows if r["chi"] == c])),
                "ordered_s_T": o[c]["s_T"] if c in o else math.nan,
                "ordered_lambda_T": o[c]["lambda_T"] if c in o else math.nan,
            }
            for c in CHIS
        },
    }
    (args.out / "fig11_summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(json.dumps(summary, indent=1, default=float))


if __name__ == "__main__":
    main()
