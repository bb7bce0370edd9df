"""Mechanical disorder (issue #23, docs/heterogeneity.md): every cell's chi drawn about 3.5 with a
relative spread of 0, 1, 3, 10 %, on ordered (hexagonal) and on Voronoi strips, an ensemble per
spread through the sweep runner; s_T and the failure mode against the spread, beside the
geometric disorder of Fig 11.

    .venv/bin/python examples/mechanical_disorder.py            # 21 x 7 strips, N = 150, ~10 min
    .venv/bin/python examples/mechanical_disorder.py --quick    # tiny strips, seconds

Resumable: each ensemble is journalled (results/mechanical_disorder/{ordered,voronoi}.csv), and
running again computes only what is missing. One process (``--workers``). Writes
figures/mechanical_disorder.png and results/mechanical_disorder/summary.json.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import tissue
from tissue import sweep, tensile, theory
from tissue.disorder import ordered_run, sample_run
from tissue.measure import cell_length
from tissue.params import DISORDER_CHI, PAPER_CHI, PAPER_KAPPA

ROOT = Path(__file__).resolve().parents[1]
SPREADS = (0.0, 0.01, 0.03, 0.10)


def plan(quick: bool) -> dict:
    """The ensembles' parameter sets: ordered and Voronoi strips about chi = 3.5, and (full size
    only) ordered strips about the paper's 3.7 at spreads up to 3 %. The ordered strip with no
    spread is deterministic: one run; every other point has ``samples`` draws (cell seeds; for
    Voronoi strips the geometry's seed too, so each sample is a new strip with a new draw)."""
    if quick:
        samples, spreads = 2, (0.0, 0.10)
        ordered = dict(length=6.0, width=3.0, step=0.01, max_stretch=2.0)
        voronoi = dict(n_cells=30, aspect=2.0, step=0.01, max_stretch=2.0, snapshot_every=0.05)
    else:
        samples, spreads = 8, SPREADS
        # The Voronoi strips' size: 150 cells of unit area, L/W = 3, i.e. 21.2 x 7.1.
        ordered = dict(length=21.0, width=7.0, step=0.001, max_stretch=3.0)
        voronoi = dict(n_cells=150, aspect=3.0, step=0.001, max_stretch=3.0)
    common = dict(chi=DISORDER_CHI, kappa=PAPER_KAPPA)
    ordered_params = [
        {**ordered, **common, "chi_spread": s, "cell_seed": k}
        for s in spreads
        for k in (range(1) if s == 0.0 else range(samples))
    ]
    voronoi_params = [
        {**voronoi, **common, "chi_spread": s, "seed": k, "cell_seed": k} for s in spreads for k in range(samples)
    ]
    paper = [{**p, "chi": PAPER_CHI} for p in ordered_params if not quick and p["chi_spread"] <= 0.03]
    return {"spreads": spreads, "ordered": ordered_params, "voronoi": voronoi_params, "ordered_3.7": paper}


def summarise(table: sweep.SweepTable, spreads: tuple[float, ...]) -> list[dict]:
    """One row per spread: the mean and standard deviation of s_T, lambda_T and the gauge's s_T,
    the failure modes, the median failure stretch, where the first T1s were."""
    rows = []
    for s in spreads:
        done = [r for r in table.ok if r["chi_spread"] == s]
        if not done:
            continue
        ok = [r for r in done if not stopped(r)]

        def stat(name: str, rows=ok) -> tuple[float, float]:
            v = np.array([r[name] for r in rows if r.get(name) is not None], float)
            v = v[np.isfinite(v)]
            return (float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else math.nan) if len(v) else (math.nan,) * 2

        modes = [r["mode"] for r in ok]
        fail = np.array([r["failure_stretch"] for r in ok], float)
        in_gauge = [r["first_t1_in_gauge"] for r in ok if r["first_t1_in_gauge"] is not None]
        rows.append(
            {
                "chi_spread": s,
                "samples": len(ok),
                "failed": len([r for r in table.failed if r["chi_spread"] == s]),
                "stopped": [f"{r.get('cell_seed')}: {stopped(r)}" for r in done if stopped(r)],
                "s_T": stat("s_T"),
                "s_T_samples": [r["s_T"] for r in ok],
                "lambda_T": stat("lambda_T"),
                "gauge_s_T": stat("gauge_s_T"),
                "s_star": stat("s_star"),
                "chi_spread_drawn": stat("chi_spread_drawn") if s > 0 else (0.0, 0.0),
                "modes": {m: modes.count(m) for m in sorted(set(modes))},
                "ruptured": int(np.isfinite(fail).sum()),
                "median_failure_stretch": float(np.median(fail[np.isfinite(fail)]))
                if np.isfinite(fail).any()
                else None,
                "first_t1_in_gauge": f"{sum(in_gauge)} of {len(in_gauge)}",
            }
        )
    return rows


def first_t1_and_chi(table: sweep.SweepTable, spreads: tuple[float, ...]) -> list[dict]:
    """Do the cells with the largest chi_i start the ordered strip's neck? For each spread: the
    median distance from the first T1s (their cells' mean relaxed x) to the nearest of the three
    cells with the largest chi_i (the draw is reproducible from cell_seed), against the same
    for three cells picked at random (500 picks a run), and the mean chi of the cells within a
    cell length of the first T1s as a z-score (0: what any place has on average)."""
    rows, rng = [], np.random.default_rng(0)
    first = table.ok[0]
    strip = tissue.hexagonal_strip(first["length"], first["width"])
    strip.relax(tissue.VertexModel(first["kappa"], first["chi"]))
    x, lc = strip.centroids()[:, 0], cell_length(strip)
    for s in spreads:
        if s == 0.0:
            continue
        near_top, near_random, z = [], [], []
        for r in table.ok:
            if r["chi_spread"] != s or stopped(r) or not math.isfinite(r["first_t1_x"]):
                continue
            knob = {"chi_spread": s, "cell_seed": r["cell_seed"]}
            chi = tensile.draw_cells(knob, strip.n_cells, r["kappa"], r["chi"])["chi"]
            x1 = r["first_t1_x"]
            near_top.append(float(np.abs(x[np.argsort(chi)[-3:]] - x1).min()))
            picks = [np.abs(rng.choice(x, 3, replace=False) - x1).min() for _ in range(500)]
            near_random.append(float(np.median(picks)))
            near = np.abs(x - x1) < lc
            z.append(float((chi[near].mean() / r["chi"] - 1.0) / s * math.sqrt(near.sum())))
        if near_top:
            rows.append(
                {
                    "chi_spread": s,
                    "runs": len(near_top),
                    "median_distance_to_largest_chi": float(np.median(near_top)),
                    "median_distance_to_random_cells": float(np.median(near_random)),
                    "local_chi_z": z,
                }
            )
    return rows


def stopped(r: dict) -> str | None:
    """Why a run ended early (a solver or topology error), else None: its ``stopped``, or for a
    row journalled without one, a run that neither ruptured nor reached max_stretch."""
    if r.get("stopped"):
        return str(r["stopped"]).split(":")[0]
    old = r.get("steps") is None and not math.isfinite(r["failure_stretch"])
    if old and r["lambda_end"] < r["max_stretch"] - 1e-9:
        return f"ended at stretch {r['lambda_end']:.4f} (no rupture)"
    return None


def figure(summary: dict, path: Path) -> None:
    fig = Figure(figsize=(7, 4.2))
    ax = fig.subplots()
    labels = {
        "ordered": "hexagonal strip 21 x 7",
        "voronoi": "Voronoi strip (N = 150, L/W = 3)",
        "ordered_3.7": f"hexagonal strip, chi = {PAPER_CHI:g}",
    }
    for name, marker, shift in (("ordered", "s-", 0.97), ("voronoi", "o-", 1.03), ("ordered_3.7", "^-", 1.0)):
        rows = summary.get(name, [])
        if not rows:
            continue
        x = [100 * r["chi_spread"] for r in rows]
        m = [r["s_T"][0] for r in rows]
        (line,) = ax.plot(x, m, marker, label=f"{labels[name]}: mean")
        for xi, r in zip(x, rows):  # every sample, beside its mean
            ax.plot(
                [xi * shift if xi else 3 * (shift - 1)] * len(r["s_T_samples"]),
                r["s_T_samples"],
                marker[0],
                ms=3,
                alpha=0.4,
                color=line.get_color(),
            )
    ax.axhline(summary["theory"]["s_T"], color="k", ls="--", label=f"Eq (18), chi = {DISORDER_CHI:g}")
    if summary.get("ordered_3.7"):
        ax.axhline(summary["theory_3.7"]["s_T"], color="k", ls=":", label=f"Eq (18), chi = {PAPER_CHI:g}")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xticks([100 * s for s in summary["spreads"]], [f"{100 * s:g}" for s in summary["spreads"]])
    ax.set_xlabel("spread of chi_i (relative standard deviation, %)")
    ax.set_ylabel("s_T (K_A A0)")
    ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="tiny strips, two samples per point, seconds")
    p.add_argument("--out", type=Path, default=ROOT, help="folder for figures/ and results/mechanical_disorder/")
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args()
    res = args.out / "results" / ("mechanical_disorder-quick" if args.quick else "mechanical_disorder")
    res.mkdir(parents=True, exist_ok=True)
    todo = plan(args.quick)
    summary: dict = {
        "theory": theory.necking(PAPER_KAPPA, DISORDER_CHI, 0.1).as_dict(),
        "theory_3.7": theory.necking(PAPER_KAPPA, PAPER_CHI, 0.1).as_dict(),
        "spreads": todo["spreads"],
    }
    for name, fn in (("ordered", ordered_run), ("voronoi", sample_run), ("ordered_3.7", ordered_run)):
        if not todo[name]:
            continue
        table = sweep.run(fn, todo[name], workers=args.workers, out=res / f"{name}.csv", progress=not args.quick)
        summary[name] = summarise(table, todo["spreads"])
        if name == "ordered":
            summary["first_t1_and_chi"] = first_t1_and_chi(table, todo["spreads"])
        for row in summary[name]:
            s, lam = row["s_T"], row["lambda_T"]
            print(
                f"{name:8s} spread {100 * row['chi_spread']:4.1f} %: {row['samples']} samples, "
                f"s_T {s[0]:.4f} +- {s[1]:.4f}, lambda_T {lam[0]:.3f}, modes {row['modes']}, "
                f"ruptured {row['ruptured']}, median failure {row['median_failure_stretch']}, stopped {row['stopped']}"
            )
    (res / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    figure(
        summary, args.out / "figures" / ("mechanical_disorder-quick.png" if args.quick else "mechanical_disorder.png")
    )


if __name__ == "__main__":
    main()
