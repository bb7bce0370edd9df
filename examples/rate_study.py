"""The tensile test at a finite loading rate (docs/flow.md, "A finite loading rate"): s_T,
lambda_T, s_* and the failure stretch against the stretch rate R = d(lambda)/dt, in
K_A A0 / gamma, over several decades, beside the quasi-static test (R -> 0) on the same strip.

Between loading steps the overdamped flow runs for step / R instead of to equilibrium, so a
fast pull carries a viscous overstress and the strip has less time to rearrange. The runs go
through the sweep runner (tissue.sweep, a process pool) into ``--out`` (default
results/rate_study.csv): re-running the same command computes only what is missing; the
figure is drawn from the table.

    python examples/rate_study.py                 # the default strip, R = 1e-1 ... 1e-5
    python examples/rate_study.py --quick         # a 12 x 6 strip, three rates
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import tissue
from tissue import sweep
from tissue.disorder.analysis import analyse_curve

#: The flow's path tolerance for every run (the quasi-static reference's too).
PATH_TOL = 1e-2


def run_one(p: dict[str, Any]) -> dict[str, Any]:
    """One tensile test on the flow at ``p["rate"]`` (None: quasi-static) of the strip
    ``p["length"]`` x ``p["width"]``; the numbers compared."""
    r = tissue.uniaxial_stretch(solver="flow", path_tol=PATH_TOL, **p)
    s, a = r.summary, analyse_curve(r)
    return {
        "lambda_T": float(s["lambda_T"]),
        "s_T": float(s["s_T"]),
        "s_star": float(a["s_star"]),
        "s_max": float(max(r.curve["stress"])),
        "failure_stretch": float(s["failure_stretch"]) if s.get("ruptured") else math.nan,
        "mode": a["mode"],
        "n_events": len(r.events["kind"]),
    }


def figure(rows: list[dict[str, Any]], path: Path, title: str) -> None:
    """Three panels against R (log axis), the quasi-static values as dashed lines."""
    qs = next((r for r in rows if r["rate"] is None), None)
    timed = sorted((r for r in rows if r["rate"] is not None), key=lambda r: r["rate"])
    rates = [r["rate"] for r in timed]
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.3), constrained_layout=True)
    panels = [
        ("s_T", "bifurcation stress $s_T$ ($K_A A_0$)"),
        ("s_star", "propagation stress $s_*$ ($K_A A_0$)"),
        ("failure_stretch", "failure stretch"),
    ]
    for ax, (key, label) in zip(axes, panels, strict=True):
        ax.plot(rates, [r[key] for r in timed], "o-", color="C0", label="finite rate")
        if qs is not None and math.isfinite(qs[key]):
            ax.axhline(qs[key], color="k", ls="--", lw=1, label="quasi-static")
        elif qs is not None:
            ax.text(0.03, 0.95, "quasi-static: not reached", transform=ax.transAxes, va="top", fontsize=9)
        ax.set_xscale("log")
        if key != "failure_stretch":
            ax.set_yscale("log")  # the overstress spans decades
        ax.set_xlabel(r"stretch rate $R$ ($K_A A_0/\gamma$)")
        ax.set_ylabel(label)
    axes[0].legend(frameon=False)
    fig.suptitle(title)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("results/rate_study.csv"))
    ap.add_argument("--quick", action="store_true", help="a 12 x 6 strip at three rates")
    ap.add_argument("--rates", type=float, nargs="+", default=None)
    ap.add_argument("--workers", type=int, default=None, help="processes (default: the cores)")
    args = ap.parse_args()
    if args.quick:
        length, width, rates, max_stretch = 12.0, 6.0, [1e-1, 1e-2, 1e-3], 3.0
    else:
        length, width, rates, max_stretch = 30.0, 10.0, [1e-1, 1e-2, 1e-3, 1e-4, 1e-5], 3.5
    params = [
        {"length": length, "width": width, "max_stretch": max_stretch, "rate": rate}
        for rate in [None, *(args.rates or rates)]
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table = sweep.run(run_one, params, out=args.out, workers=args.workers)
    for row in table.rows:
        rate = row["rate"] if row["rate"] is not None else "quasi-static"
        if row["status"] != "ok":
            print(f"R {rate:>12}: {row['error']}")
            continue
        print(
            f"R {rate:>12}: s_T {row['s_T']:.4f} lambda_T {row['lambda_T']:.3f} s_* {row['s_star']:.4f} "
            f"failure {row['failure_stretch']:.3f} {row['mode']} ({row['seconds']:.0f} s)"
        )
    png = args.out.with_suffix(".png")
    figure(table.ok, png, f"strip L = {length:g}, W = {width:g}: the tensile test against the loading rate")
    print(f"figure: {png}")


if __name__ == "__main__":
    main()
