"""Elastic stability along the loading path: does the stiffness lose positive definiteness before
the T1 threshold of Eq (18)?

    python examples/stability.py [--out docs/figures] [--quick]

1. The periodic box (the homogeneous state of Sec 4.1): the lowest eigenvalue of the Hessian of
   Eq (2) over the vertices, at the box of each step of the elastic branch (T1s off), for chi
   from 3.5 up to near chi* = 3.722, up to the theory's lambda_T, in an 8 x 8 box.
2. The default strip (30 x 10, clamped grips) with ``stability=True``: the lowest eigenvalue, the
   mirror symmetry of its mode (+1 neck, -1 bending / shear band), the lowest neck-like
   eigenvalue, against the stretch of the first T1.

3. ``--sizes``: the Fig 8 sizes (L x W from 10 x 5 to 60 x 20, W up to 30), clamped and sliding grips, steps
   of 0.2 % to stretch 1.55 with ``stability=True``: a markdown table of the first T1 against the
   first zero of the lowest and of the lowest neck-like eigenvalue (about 15 min on 2 cores).

Prints a table and writes ``stability.png`` into ``--out`` (docs/stability.md has the numbers).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import tissue
from tissue import plotting, theory


def periodic_scan(chis: list[float], kappa: float, step: float, quick: bool = False) -> dict[float, dict]:
    out = {}
    for chi in chis:
        lam_t = theory.lambda_T(kappa, chi)
        r = tissue.periodic_uniaxial(
            4 if quick else 8,
            4 if quick else 8,
            kappa=kappa,
            chi=chi,
            step=step,
            max_stretch=lam_t,
            t1=False,
            stability=True,
        )
        ev = r.lowest_eigenvalue
        neg = np.flatnonzero(ev < 0)
        out[chi] = {
            "lambda_T_theory": lam_t,
            "stretch": r.stretch.tolist(),
            "lowest": ev.tolist(),
            "min_lowest": float(ev.min()),
            "crossing": float(r.stretch[neg[0]]) if len(neg) else math.nan,
        }
        print(
            f"periodic chi {chi:.3f}: lambda_T (Eq 18) {lam_t:.4f}; lowest eigenvalue {ev[0]:.3e} at lam 1 -> "
            f"{ev[-1]:.3e} at lambda_T (min {ev.min():.3e}); crossing {out[chi]['crossing']}",
            flush=True,
        )
    return out


def strip(length: float, width: float, step: float, max_stretch: float) -> tissue.StretchResult:
    r = tissue.uniaxial_stretch(
        length=length,
        width=width,
        step=step,
        max_stretch=max_stretch,
        solver="newton",
        stability=True,
        snapshot_stretches=(1.0,),
    )
    st = r.summary["stability"]
    print(f"strip {length:g} x {width:g} clamped:", json.dumps(st), flush=True)
    c = r.curve
    for lam in (1.0, 1.3, st["first_t1_stretch"] - step, st["first_t1_stretch"]):
        if math.isfinite(lam):
            i = int(np.argmin(np.abs(c["stretch"] - lam)))
            print(
                f"  stretch {c['stretch'][i]:.3f}: lowest {c['lowest_eigenvalue'][i]:.3e} (symmetry "
                f"{c['mode_symmetry'][i]:+.2f}), lowest neck-like {c['lowest_neck_eigenvalue'][i]:.3e}, "
                f"T1s {int(c['t1_count'][i])}",
                flush=True,
            )
    return r


SIZES = (
    (10, 5),
    (20, 5),
    (10, 10),
    (20, 10),
    (30, 10),
    (30, 20),
    (60, 20),
    (10, 15),
    (10, 20),
    (10, 30),
    (20, 15),
    (20, 20),
    (20, 30),
)


def size_table() -> str:
    lines = [
        "| strip | cells | grip | first T1 at | lowest eigenvalue crosses 0? | neck mode crosses 0? | "
        "lowest eigenvalue (at stretch) | its mode |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for length, width in SIZES:
        for grip in ("clamp", "slide"):
            r = tissue.uniaxial_stretch(
                length=length,
                width=width,
                grip=grip,
                solver="newton",
                step=0.002,
                max_stretch=1.55,
                stability=True,
                snapshot_stretches=(1.0,),
            )
            st = r.summary["stability"]

            def when(x: float) -> str:
                return "no" if not math.isfinite(x) else f"{x:.3f}"

            lines.append(
                f"| {length} x {width} | {r.summary['n_cells']} | {grip} | {when(st['first_t1_stretch'])} | "
                f"{when(st['crossing_stretch'])} | {when(st['neck_crossing_stretch'])} | "
                f"{st['lowest_eigenvalue']:.2e} ({st['lowest_at_stretch']:.2f}) | {st['mode']} "
                f"({st['mode_symmetry']:+.2f}) |"
            )
            print(lines[-1], flush=True)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    parser.add_argument("--quick", action="store_true", help="fewer shape indices, a shorter strip run")
    parser.add_argument("--sizes", action="store_true", help="the Fig 8 sizes with both grips, as a markdown table")
    args = parser.parse_args()
    if args.sizes:
        print(size_table())
        return
    chis = [3.5, 3.7] if args.quick else [3.5, 3.6, 3.65, 3.7, 3.71, 3.72]
    scan = periodic_scan(chis, 0.16, 0.05 if args.quick else 0.01, quick=args.quick)
    r = strip(12, 5, 0.005, 1.6) if args.quick else strip(30, 10, 0.001, 1.6)

    fig = plotting.figure(figsize=(8.0, 3.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for chi, d in scan.items():
        ax1.plot(d["stretch"], d["lowest"], label=rf"$\chi$ = {chi:g}")
        ax1.axvline(d["lambda_T_theory"], color=ax1.lines[-1].get_color(), lw=0.6, ls=":")
    ax1.set_xlabel(r"stretch $\lambda$")
    ax1.set_ylabel(r"lowest eigenvalue ($K_A A_0$)")
    ax1.set_yscale("symlog", linthresh=1e-4)
    ax1.set_title("(a) periodic box, elastic branch (dotted: Eq 18's $\\lambda_T$)", fontsize=9)
    ax1.legend(fontsize=7, frameon=False)
    c = r.curve
    ax2.plot(c["stretch"], c["lowest_eigenvalue"], label="lowest (bending)")
    ax2.plot(c["stretch"], c["lowest_neck_eigenvalue"], label="lowest neck-like")
    st = r.summary["stability"]
    if math.isfinite(st["first_t1_stretch"]):
        ax2.axvline(st["first_t1_stretch"], color="0.4", ls="--", lw=0.8, label="first T1")
    ax2.set_xlabel(r"stretch $\lambda$")
    ax2.set_yscale("symlog", linthresh=1e-6)
    ax2.set_title(f"(b) strip {r.config.length:g} x {r.config.width:g}, clamped grips", fontsize=9)
    ax2.legend(fontsize=7, frameon=False)
    path = plotting.save(fig, args.out / "stability.png")
    print(f"saved {path}")


if __name__ == "__main__":
    main()
