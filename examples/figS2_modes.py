"""Fig S2: the two necking modes across tissue shapes and sizes (chi = 3.5).

(a) aspect ratios L/W = 1, 2, 3, 4 at N = 150 cells and (b) N = 150, 300, 600 cells at
L/W = 3: for each, how many samples failed catastrophically and how many after neck
propagation (bars), the neck lifetime lambda_thread - lambda_T of every sample against the
mode threshold, and the configuration at the thread of one sample of each mode.

Each condition is a small ensemble through tissue.disorder.ensemble (resumable CSVs in
--data); for N = 300, L/W = 3 the rows of the Fig 11 ensemble are used when that CSV exists.

Usage: python examples/figS2_modes.py [--quick] [--samples 10] [--workers 2] [--data DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from tissue import disorder, plotting, sweep

ASPECTS = (1.0, 2.0, 3.0, 4.0)
SIZES = (150, 300, 600)


def life(r) -> float:
    end = r["lambda_thread"] if math.isfinite(r["lambda_thread"]) else r["lambda_end"]
    return end - r["lambda_T"]


def condition(n: int, aspect: float, k: int, step: float, data: Path, workers, quick: bool) -> list[dict]:
    main = data / f"ensemble_n{n}_a{aspect:g}_chi3.5.csv"
    if main.is_file() and not quick:
        rows = [r for r in sweep.read_csv(main).ok if r["seed"] < k]
        if len(rows) >= k - 2:
            return rows
    table = disorder.ensemble(
        k,
        n_cells=n,
        aspect=aspect,
        step=step,
        out=data / f"S2_n{n}_a{aspect:g}.csv",
        curves=data / "curves",
        workers=workers,
        progress=True,
    )
    return table.ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="N scaled down 4x, 4 samples each, 0.4 %% steps")
    ap.add_argument("--samples", type=int, default=None, help="samples per condition (default 10; quick 4)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=Path("figures/figS2"))
    args = ap.parse_args()
    k = args.samples or (4 if args.quick else 10)
    scale = 4 if args.quick else 1
    step = 0.004 if args.quick else 0.001
    data = args.data or Path("results/disorder_quick" if args.quick else "results/disorder")
    data.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    conds = [("a", 150 // scale, a) for a in ASPECTS] + [("b", n // scale, 3.0) for n in SIZES]
    results = {
        (g, n, a): [r for r in condition(n, a, k, step, data, args.workers, args.quick) if not r.get("stopped")]
        for g, n, a in conds
    }

    fig = plotting.figure(figsize=(7.2, 7.8))
    outer = fig.add_gridspec(2, 1, hspace=0.32)
    summary = {}
    for gi, (group, _label) in enumerate((("a", "L/W"), ("b", "N"))):
        keys = [c for c in conds if c[0] == group]
        sub = outer[gi].subgridspec(2, len(keys), height_ratios=[1.3, 1.0], hspace=0.35, wspace=0.35)
        for j, key in enumerate(keys):
            _, n, a = key
            rows = results[key]
            name = f"L/W = {a:g}" if group == "a" else f"N = {n}"
            ax = fig.add_subplot(sub[0, j])
            lives = np.array([life(r) for r in rows])
            modes = np.array([r["mode"] for r in rows])
            colours = ["C1" if m == "catastrophic" else "C0" if m == "propagating" else "0.6" for m in modes]
            ax.scatter(
                np.random.default_rng(0).uniform(-0.25, 0.25, len(rows)),
                lives,
                c=colours,
                s=12,
                edgecolors="k",
                linewidths=0.3,
            )
            ax.axhline(disorder.CATASTROPHIC_STRETCH, color="k", ls="--", lw=0.7)
            ax.set_xlim(-0.6, 0.6)
            ax.set_xticks([])
            ax.set_ylim(-0.05, max(1.0, float(np.nanmax(lives)) + 0.1) if len(lives) else 1.0)
            n_c, n_p = int((modes == "catastrophic").sum()), int((modes == "propagating").sum())
            ax.set_title(f"({group}) {name}\n{n_c} catastrophic, {n_p} propagating", fontsize=7)
            ax.tick_params(labelsize=6)
            if j == 0:
                ax.set_ylabel(r"neck lifetime $\lambda_{thread} - \lambda_T$", fontsize=7)
            summary[name if group == "a" else f"N={n}"] = {
                "n_cells": n,
                "aspect": a,
                "samples": len(rows),
                "catastrophic": n_c,
                "propagating": n_p,
                "failure_stretch_median": float(np.nanmedian([r["failure_stretch"] for r in rows]))
                if rows
                else math.nan,
                "s_T_mean": float(np.nanmean([r["s_T"] for r in rows])) if rows else math.nan,
            }
            inner = sub[1, j].subgridspec(2, 1, hspace=0.1)
            for m_i, mode in enumerate(("catastrophic", "propagating")):
                axm = fig.add_subplot(inner[m_i])
                axm.set_axis_off()
                pick = [r for r in rows if r["mode"] == mode]
                if not pick:
                    axm.text(
                        0.5, 0.5, f"no {mode} sample", ha="center", va="center", fontsize=6, transform=axm.transAxes
                    )
                    continue
                r = sorted(pick, key=life)[len(pick) // 2]
                f = data / "curves" / f"{disorder.sample_key(r)}.npz"
                snaps = disorder.load_run(f)[2] if f.is_file() else []
                if len(snaps) < 2:
                    axm.text(
                        0.5,
                        0.5,
                        f"{mode}: seed {r['seed']} (no snapshot saved)",
                        ha="center",
                        va="center",
                        fontsize=6,
                        transform=axm.transAxes,
                    )
                    continue
                s = snaps[-1]
                plotting.draw_tissue(
                    axm, s["tissue"], np.where(s["rearranged"], 1.0, 0.0), cmap="coolwarm", linewidth=0.1
                )
                axm.text(
                    0.0,
                    1.0,
                    f"{mode[:4]}., seed {r['seed']}, $\\lambda$ = {s['stretch']:.2f}",
                    transform=axm.transAxes,
                    fontsize=5.5,
                    va="bottom",
                )
    fig.suptitle(
        "Fig S2: necking modes of disordered tissues ($\\chi$ = 3.5); orange: catastrophic, blue: propagating; "
        "thumbnails at the thread, red = cells that changed neighbours",
        fontsize=8,
        y=0.97,
    )
    plotting.save(fig, args.out / "figS2_modes.png")
    summary["wall_seconds"] = time.perf_counter() - t0
    (args.out / "figS2_summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(json.dumps(summary, indent=1, default=float))


if __name__ == "__main__":
    main()
