"""Fig 8: the effect of tissue length L and width W on the bifurcation stress s_T and the
propagation stress s_*, and the change from a symmetric neck to an antisymmetric shear band
as W grows.

    .venv/bin/python examples/fig8_size.py            # L in {10, 20, 30} x W in {5, 10, 15, 20, 30}
    .venv/bin/python examples/fig8_size.py --quick    # tiny strips
    .venv/bin/python examples/fig8_size.py --lengths 10 20 30 --widths 5 10   # the cheap sizes

Every size with both grips (``--grips clamp slide``, the default): clamped ends, and sliding
ends held in x only (docs/tensile.md), whose results issue #12 expects not to depend on the size.

Mode rule (documented in docs/validation.md): the first 30 bulk/boundary T1s of a run mark
where the instability starts; if their positions lie along an oblique line (|Pearson r| of x
against y above 0.6) the mode is "antisymmetric" (a shear band), else "symmetric" (a neck).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from tissue import sweep, theory

FIRST_EVENTS = 30
SHEAR_R = 0.6


def size_run(params: dict) -> dict:
    """One tensile test: its necking stresses and the mode of its first rearrangements."""
    from tissue import uniaxial_stretch

    r = uniaxial_stretch(**params, snapshot_stretches=())
    ev = r.events
    keep = np.isin(ev["kind"], ("bulk", "boundary_edge", "boundary_end"))
    x, y = ev["x"][keep][:FIRST_EVENTS], ev["y"][keep][:FIRST_EVENTS]
    corr = float(np.corrcoef(x, y)[0, 1]) if len(x) >= 5 and np.ptp(x) > 0 and np.ptp(y) > 0 else math.nan
    mode = "antisymmetric" if math.isfinite(corr) and abs(corr) > SHEAR_R else "symmetric"
    s = r.summary
    return {"s_T": float(s["s_T"]), "lambda_T": float(s["lambda_T"]), "s_star": float(s["s_star"]),
            "event_corr": corr, "mode": mode, "failure_stretch": float(s["failure_stretch"]),
            "wall_seconds": float(s["wall_seconds"])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("results/fig8"))
    ap.add_argument("--figure", type=Path, default=Path("figures/fig8_size.png"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--grips", nargs="+", default=["clamp", "slide"], help="grips to run each size with")
    ap.add_argument("--lengths", nargs="+", type=float, default=[10.0, 20.0, 30.0])
    ap.add_argument("--widths", nargs="+", type=float, default=[5.0, 10.0, 15.0, 20.0, 30.0])
    a = ap.parse_args()
    if a.quick:
        params = sweep.grid(length=[8.0, 12.0], width=[3.0, 6.0], step=[0.005], grip=a.grips)
    else:
        params = sweep.grid(length=a.lengths, width=a.widths, grip=a.grips)
    table = sweep.run(size_run, params, workers=a.workers, out=a.out / "runs.csv")
    pred = theory.necking(0.16, 3.7, 0.1)
    print(f"theory: s_T = {pred.s_T:.4f}, s_* = {pred.s_star:.4f}")
    print("| L | W | grip | lambda_T | s_T | s_* | mode (event corr) | failure stretch | wall |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in table.ok:
        print(f"| {r['length']:g} | {r['width']:g} | {r['grip']} | {r['lambda_T']:.3f} | {r['s_T']:.4f} | {r['s_star']:.4f} | "
              f"{r['mode']} ({r['event_corr']:+.2f}) | {r['failure_stretch']:.3f} | {r['wall_seconds']:.0f} s |")
    for r in table.failed:
        print(f"failed L={r['length']} W={r['width']} grip={r['grip']}: {r['error']}")
    figure(table, pred, a.figure)


def figure(table, pred, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = table.ok
    Ls = sorted({r["length"] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    for ax, key, th, name in ((axes[0], "s_T", pred.s_T, "$s_T$"), (axes[1], "s_star", pred.s_star, "$s_*$")):
        for (i, L), grip in ((iL, g) for iL in enumerate(Ls) for g in sorted({r["grip"] for r in rows})):
            sub = sorted([r for r in rows if r["length"] == L and r["grip"] == grip], key=lambda r: r["width"])
            w = [r["width"] for r in sub]
            ax.plot(w, [r[key] for r in sub], "-" if grip == "clamp" else ":", color=f"C{i}", lw=0.8,
                    label=f"L = {L:g}, {grip}")
            for r in sub:
                ax.plot(r["width"], r[key], "o" if r["mode"] == "symmetric" else "x", color=f"C{i}", ms=5)
        ax.axhline(th, color="k", ls="--", lw=0.8, label="theory")
        ax.set_xlabel("initial width W"), ax.set_ylabel(name), ax.legend(fontsize=7)
    axes[0].set_title("o: symmetric neck, x: antisymmetric (shear band)", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=160)


if __name__ == "__main__":
    main()
