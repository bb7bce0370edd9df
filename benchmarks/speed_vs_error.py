"""Speed against error for the default tensile test (Fig 2, to rupture).

One command regenerates the table and the Pareto plot of docs/performance.md:

    .venv/bin/python benchmarks/speed_vs_error.py            # full size, ~30-40 min on 2 cores
    .venv/bin/python benchmarks/speed_vs_error.py --quick    # 12 x 5 strip, ~2 min

Every run is the same protocol with one setting changed (solver, tolerance, Euler step,
loading step). Errors are relative to the reference path (docs/flow.md): the overdamped flow at
path_tol 1e-4, a decade below the default's 1e-3, at the paper's loading step (0.1 % of L per
step); the loading-step runs are compared with the default flow at half that step. "curve" is
the RMS difference of s(lambda) on a common grid up to the earlier failure stretch, divided by
the reference s_T; "failure" is the difference of the failure stretches (absolute: a stretch).
Runs execute one after the other so their wall times are comparable.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tissue import plotting
from tissue.errors import TissueError
from tissue.tensile import uniaxial_stretch

RUNS = [
    # label, overrides
    ("flow path_tol 1e-2", dict(solver="flow", path_tol=1e-2)),
    ("flow path_tol 1e-3 (default)", dict(solver="flow", path_tol=1e-3)),
    ("FIRE tol 1e-6", dict(solver="fire", tol=1e-6)),
    ("FIRE tol 1e-7", dict(solver="fire", tol=1e-7)),
    ("FIRE tol 1e-8", dict(solver="fire", tol=1e-8)),
    ("FIRE tol 1e-10", dict(solver="fire", tol=1e-10)),
    ("L-BFGS tol 1e-7", dict(solver="lbfgs", tol=1e-7)),
    ("L-BFGS tol 1e-8", dict(solver="lbfgs", tol=1e-8)),
    ("FIRE tol 1e-7, affine predictor", dict(solver="fire", tol=1e-7, predictor="affine")),
    ("Newton tol 1e-7", dict(solver="newton", tol=1e-7)),
    ("Newton tol 1e-10", dict(solver="newton", tol=1e-10)),
    ("Euler dt 0.2 tol 1e-6", dict(solver="euler", dt=0.2, tol=1e-6)),
]
#: The reference path and the loading-step comparison's reference (the default at half the step).
REFERENCE = ("reference: flow path_tol 1e-4", dict(solver="flow", path_tol=1e-4))
DEFAULT = dict(solver="flow", path_tol=1e-3)
#: Loading steps as multiples of the run's own (0.1 % of L; --quick 0.4 %).
STEP_RUNS = [2.0, 1.0]


def measure(label: str, base: dict, over: dict) -> dict:
    t0 = time.perf_counter()
    try:
        r = uniaxial_stretch(**{**base, **over})
    except TissueError as exc:  # e.g. forward Euler not converging in the stress-free relaxation
        wall = time.perf_counter() - t0
        print(f"{label:34s} {wall:8.2f} s  failed: {exc}", flush=True)
        nan = float("nan")
        return {
            "label": label,
            "wall": wall,
            "iterations": 0,
            "stopped": f"{type(exc).__name__}: {exc}",
            "lambda_T": nan,
            "s_T": nan,
            "s_star": nan,
            "lambda_N": nan,
            "failure_stretch": nan,
            "curve": ([1.0], [0.0]),
        }
    wall = time.perf_counter() - t0
    sm = r.summary
    out = {"label": label, "wall": wall, "iterations": int(r.curve["iterations"].sum()), "stopped": sm["stopped"]}
    for k in ("lambda_T", "s_T", "s_star", "lambda_N", "failure_stretch"):
        value = sm.get(k)
        out[k] = float("nan") if value is None else float(value)
    out["curve"] = (r.curve["stretch"].tolist(), r.curve["stress"].tolist())
    print(
        f"{label:34s} {wall:8.2f} s  s_T={out['s_T']:.6f} s*={out['s_star']:.6f} lamN={out['lambda_N']:.4f} "
        f"fail={out['failure_stretch']}  {sm['stopped'] or ''}",
        flush=True,
    )
    return out


def errors(run: dict, ref: dict) -> dict:
    rel = {
        k: abs(run[k] / ref[k] - 1) if np.isfinite(run[k]) and np.isfinite(ref[k]) else float("nan")
        for k in ("s_T", "s_star", "lambda_N")
    }
    a, b = run["failure_stretch"], ref["failure_stretch"]
    rel["failure"] = a - b if np.isfinite(a) and np.isfinite(b) else float("nan")
    lam_r, s_r = map(np.asarray, ref["curve"])
    lam, s = map(np.asarray, run["curve"])
    top = min(lam_r[-1], lam[-1])
    if top <= 1.0:
        rel["curve"] = float("nan")
        return rel
    grid = np.linspace(1.0, top, 2000)
    rel["curve"] = float(np.sqrt(np.mean((np.interp(grid, lam, s) - np.interp(grid, lam_r, s_r)) ** 2)) / ref["s_T"])
    return rel


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="a 12 x 5 strip at 0.4 %% per step instead of the default test")
    p.add_argument("--out", type=Path, default=Path("docs/performance-data"))
    p.add_argument("--skip-euler", action="store_true")
    a = p.parse_args()
    base = dict(snapshot_stretches=(1.9,), max_iter=400_000)  # one snapshot for lambda_N
    if a.quick:
        base.update(length=12, width=5, step=0.004)
    step = base.get("step", 0.001)
    ref = measure(REFERENCE[0], base, REFERENCE[1])
    rows = []
    for label, over in RUNS:
        if a.skip_euler and over["solver"] == "euler":
            continue
        rows.append({**measure(label, base, over), "ref": "reference"})
    ref_fine = measure("reference: step/2, flow path_tol 1e-3", base, dict(DEFAULT, step=step / 2))
    for factor in STEP_RUNS:
        label = f"step {100 * step * factor:g} %" + (" (the default)" if factor == 1.0 else "")
        rows.append({**measure(label, base, dict(DEFAULT, step=step * factor)), "ref": "default at step/2"})
    for r in rows:
        r["errors"] = errors(r, ref_fine if r["ref"] == "default at step/2" else ref)
    a.out.mkdir(parents=True, exist_ok=True)
    data = {
        "quick": a.quick,
        "reference": {k: v for k, v in ref.items() if k != "curve"},
        "reference_fine": {k: v for k, v in ref_fine.items() if k != "curve"},
        "runs": [{k: v for k, v in r.items() if k != "curve"} for r in rows],
    }
    name = "speed_vs_error_quick" if a.quick else "speed_vs_error"
    (a.out / f"{name}.json").write_text(json.dumps(data, indent=1, default=float))
    pareto(rows, ref, a.out / f"{name}.png")
    print(table(rows, ref))


def table(rows: list, ref: dict) -> str:
    lines = [
        f"{ref['label']}: {ref['wall']:.1f} s, s_T = {ref['s_T']:.6f}, s_* = {ref['s_star']:.6f}, "
        f"lambda_N = {ref['lambda_N']:.4f}, failure {ref['failure_stretch']:.3f}",
        "",
        "| run | wall (s) | iterations | err s_T | err s_* | err lambda_N | err curve | failure (difference) | compared with |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        e = r["errors"]
        note = f" (stopped: {r['stopped'].split(':')[0]})" if r["stopped"] else ""
        lines.append(
            f"| {r['label']}{note} | {r['wall']:.1f} | {r['iterations']} | {e['s_T']:.1e} | {e['s_star']:.1e} | "
            f"{e['lambda_N']:.1e} | {e['curve']:.1e} | {r['failure_stretch']:.3f} ({e['failure']:+.3f}) | {r['ref']} |"
        )
    return "\n".join(lines)


def pareto(rows: list, ref: dict, path: Path) -> None:
    fig = plotting.figure(figsize=(9, 3.6), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True)
    for ax, key, name in ((axes[0], "s_T", "$s_T$"), (axes[1], "s_star", "$s_*$")):
        for r in rows:
            err = r["errors"][key]
            if not np.isfinite(err):  # a run that never got there: no point, so no legend entry
                continue
            marker = {"f": "P", "F": "o", "L": "s", "E": "^", "N": "*", "s": "D"}.get(r["label"][0], "x")
            ax.loglog(r["wall"], max(err, 1e-12), marker, label=r["label"])
        ax.axhline(1e-3, color="0.5", ls="--", lw=0.8)
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel(f"relative error in {name}")
    axes[1].legend(fontsize=6, loc="best")
    fig.suptitle("Tensile test: speed against error (dashed: the 1e-3 target)", fontsize=9)
    plotting.save(fig, path, dpi=160)


if __name__ == "__main__":
    main()
