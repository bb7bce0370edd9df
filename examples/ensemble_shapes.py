"""The 200-sample ensemble of disordered strips over sizes and shapes (issue #14): N in
{150, 300, 600, 1000} x L/W in {1, 2, 3, 4}, 13 seeds per condition at N <= 300 and 12 above
(seeds 0 ...), chi = 3.5, kappa = 0.16, 0.1 % steps to rupture or stretch 3. Counts the
samples that stopped early (a solver or topology error, in the build or the stretch), and per
condition the failure modes, median failure stretch, mean s_T and median wall time; writes
the table (Markdown, for docs/disorder.md) and a JSON summary. Resumable: finished samples are
journaled in the CSV and skipped when run again.

Usage: python examples/ensemble_shapes.py [--quick] [--workers 2] [--data DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from tissue import sweep
from tissue.disorder.runs import sample_run

SIZES = (150, 300, 600, 1000)
ASPECTS = (1.0, 2.0, 3.0, 4.0)


def samples(quick: bool) -> list[dict]:
    """The ensemble's parameter sets: 200 (quick: one per condition, N / 4, to stretch 1.6)."""
    out = []
    for n in SIZES:
        k = 1 if quick else (13 if n <= 300 else 12)
        for a in ASPECTS:
            for seed in range(k):
                p = dict(seed=seed, n_cells=n // 4 if quick else n, aspect=a)
                if quick:
                    p.update(step=0.004, max_stretch=1.6)
                out.append(p)
    return out


def stopped(row: dict) -> str | None:
    """Why a sample did not run to its end: the error that ended its build, or its stretch."""
    if row.get("status") != "ok":
        return str(row.get("error"))
    return row.get("stopped") or None


def table(rows: list[dict]) -> tuple[str, dict]:
    lines = [
        "| N | L/W | samples | stopped | catastrophic | propagating | unresolved | median failure stretch | mean s_T | median wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    summary: dict = {"samples": len(rows), "stopped": sum(stopped(r) is not None for r in rows), "conditions": {}}
    keys = sorted({(r["n_cells"], r["aspect"]) for r in rows})
    for n, a in keys:
        group = [r for r in rows if (r["n_cells"], r["aspect"]) == (n, a)]
        ok = [r for r in group if stopped(r) is None]
        modes = [r.get("mode") for r in ok]
        fail = [r["failure_stretch"] for r in ok if math.isfinite(r.get("failure_stretch", math.nan))]
        s_T = [r["s_T"] for r in ok if math.isfinite(r.get("s_T", math.nan))]
        wall = [r.get("wall_seconds") or r.get("seconds") or math.nan for r in group]
        c = {
            "samples": len(group),
            "stopped": len(group) - len(ok),
            "catastrophic": modes.count("catastrophic"),
            "propagating": modes.count("propagating"),
            "unresolved": modes.count("unresolved"),
            "failure_stretch_median": float(np.median(fail)) if fail else math.nan,
            "s_T_mean": float(np.mean(s_T)) if s_T else math.nan,
            "wall_median": float(np.nanmedian(wall)),
        }
        summary["conditions"][f"n{n}_a{a:g}"] = c
        lines.append(
            f"| {n} | {a:g} | {c['samples']} | {c['stopped']} | {c['catastrophic']} | {c['propagating']} | "
            f"{c['unresolved']} | {c['failure_stretch_median']:.2f} ({len(fail)} ruptured) | {c['s_T_mean']:.4f} | "
            f"{c['wall_median']:.1f} |"
        )
    summary["stopped_samples"] = [
        {k: r.get(k) for k in ("n_cells", "aspect", "seed")} | {"why": stopped(r)}
        for r in rows
        if stopped(r) is not None
    ]
    return "\n".join(lines) + "\n", summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--quick", action="store_true", help="one sample per condition, N / 4, to stretch 1.6, 0.4 %% steps"
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=Path("figures/ensemble_shapes"))
    args = ap.parse_args()
    data = args.data or Path("results/disorder_quick" if args.quick else "results/disorder")
    data.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    result = sweep.run(
        sample_run,
        samples(args.quick),
        workers=args.workers,
        progress=True,
        out=data / f"ensemble_shapes{'_quick' if args.quick else ''}.csv",
        resume=True,
    )
    md, summary = table(list(result.rows))
    summary["wall_seconds"] = time.perf_counter() - t0
    (args.out / "ensemble_shapes.md").write_text(md)
    (args.out / "ensemble_shapes_summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(md)
    print(f"{summary['stopped']} of {summary['samples']} samples stopped early")


if __name__ == "__main__":
    main()
