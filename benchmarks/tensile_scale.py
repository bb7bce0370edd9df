"""Cost of a tensile test against the strip's size: elastic steps and cascade steps apart.

    .venv/bin/python benchmarks/tensile_scale.py                  # 308 to ~1e4 cells, to stretch 1.6
    .venv/bin/python benchmarks/tensile_scale.py --quick          # two small strips (the tests run it)
    .venv/bin/python benchmarks/tensile_scale.py --solver fire --solver flow --max-stretch 3.5
    .venv/bin/python benchmarks/tensile_scale.py --size 120x40 --size 170x58 --max-stretch 1.3

Each (size, solver) runs in its own subprocess (its peak memory is its own), one after another
so their times compare. A loading step before the first transition is "elastic", a later
one without transitions "quiet", and one with transitions a "cascade" step, costed per
transition. The exponent of the cost per elastic step against the number of cells is a
least-squares fit on log-log axes over the sizes run.
Prints a markdown table (with the machine's load before and after) and writes
docs/performance-data/tensile_scale[_quick].json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: (L, W) in sqrt(A0): 308, 1,176, 4,816 and 9,796 cells (the sizes docs/performance.md quotes).
SIZES = [(30, 10), (60, 20), (120, 40), (170, 58)]
QUICK_SIZES = [(12, 5), (24, 10)]

CHILD = r"""
import json, resource, sys, time
import tissue
length, width, solver, max_stretch, step = sys.argv[1:6]
times = []
last = [time.perf_counter()]
def tick(rec):
    now = time.perf_counter()
    times.append((now - last[0], int(rec["transitions"])))
    last[0] = now
t0 = time.perf_counter()
r = tissue.uniaxial_stretch(length=float(length), width=float(width), solver=solver,
                            max_stretch=float(max_stretch), step=float(step), progress=tick,
                            snapshot_stretches=())
wall = time.perf_counter() - t0
print(json.dumps({"cells": r.initial.n_cells, "wall": wall, "steps": times,
                  "failure": r.summary.get("failure_stretch"), "stopped": r.summary.get("stopped"),
                  "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def mean_ms(times: np.ndarray) -> float:
    """Mean of step times in ms; NaN for no steps."""
    return 1e3 * float(times.mean()) if len(times) else float("nan")


def run(length: float, width: float, solver: str, max_stretch: float, step: float) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(length), str(width), solver, str(max_stretch), str(step)],
        capture_output=True,
        text=True,
        check=True,
    )
    row = json.loads(out.stdout.strip().splitlines()[-1])
    steps = np.array([s for s, _ in row["steps"]])
    n_t1 = np.array([n for _, n in row["steps"]])
    # Elastic: before the first transition (from the secant predictor); quiet: without
    # transitions after it (the propagation's steps between cascades, some without the
    # predictor); cascade: with transitions.
    first = int(np.argmax(n_t1 > 0)) if (n_t1 > 0).any() else len(n_t1)
    elastic, cascade = steps[:first], steps[n_t1 > 0]
    quiet = steps[first:][n_t1[first:] == 0]
    row.update(
        solver=solver,
        size=f"{length:g} x {width:g}",
        elastic_steps=len(elastic),
        elastic_ms=mean_ms(elastic),
        quiet_steps=len(quiet),
        quiet_ms=mean_ms(quiet),
        cascade_steps=len(cascade),
        transitions=int(n_t1.sum()),
        cascade_ms_per_t1=1e3 * float(cascade.sum() / n_t1.sum()) if n_t1.sum() else float("nan"),
    )
    del row["steps"]
    return row


def exponent(rows: list[dict], key: str) -> float:
    """d log(cost) / d log(cells), least squares; NaN with fewer than two finite points."""
    pts = [(r["cells"], r[key]) for r in rows if np.isfinite(r[key]) and r[key] > 0]
    if len(pts) < 2:
        return float("nan")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def table(rows: list[dict]) -> str:
    lines = [
        "| solver | L x W | cells | elastic steps | ms / elastic step | quiet steps | ms / quiet step "
        "| cascade steps | transitions | ms / transition | wall (s) | failure | peak memory (MB) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fail = "-" if r["failure"] is None or not np.isfinite(r["failure"]) else f"{r['failure']:.3f}"
        lines.append(
            f"| {r['solver']} | {r['size']} | {r['cells']} | {r['elastic_steps']} | {r['elastic_ms']:.2f} | "
            f"{r['quiet_steps']} | {r['quiet_ms']:.2f} | {r['cascade_steps']} | {r['transitions']} | {r['cascade_ms_per_t1']:.1f} | {r['wall']:.1f} | {fail} | "
            f"{r['max_rss_mb']:.0f} |"
        )
    for solver in dict.fromkeys(r["solver"] for r in rows):
        mine = [r for r in rows if r["solver"] == solver]
        lines.append(
            f"\n{solver}: cost per elastic step ~ N^{exponent(mine, 'elastic_ms'):.2f}, "
            f"per transition ~ N^{exponent(mine, 'cascade_ms_per_t1'):.2f}"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="two small strips, 1 %% steps")
    ap.add_argument("--solver", action="append", help="solvers to run side by side (default: flow)")
    ap.add_argument("--max-stretch", type=float, default=None, help="default 1.6 (through the first cascade)")
    ap.add_argument("--step", type=float, default=None, help="loading step (default 0.001; quick 0.01)")
    ap.add_argument(
        "--size", action="append", help="L x W to run instead of the default sizes, e.g. --size 120x40 (repeatable)"
    )
    ap.add_argument("--out", type=Path, default=Path("docs/performance-data"))
    a = ap.parse_args()
    sizes = QUICK_SIZES if a.quick else SIZES
    if a.size:
        try:
            sizes = [tuple(float(v) for v in s.lower().split("x")) for s in a.size]
        except ValueError:
            ap.error(f"--size takes L x W, e.g. 120x40; got {a.size}")
        if any(len(s) != 2 or min(s) <= 0 for s in sizes):
            ap.error(f"--size takes two positive lengths, e.g. 120x40; got {a.size}")
    max_stretch = a.max_stretch or 1.6
    step = a.step or (0.01 if a.quick else 0.001)
    before = os.getloadavg()
    rows = []
    for solver in a.solver or ["flow"]:
        for length, width in sizes:
            row = run(length, width, solver, max_stretch, step)
            print(
                f"{solver:>6} {length:g} x {width:g}: {row['cells']} cells, {row['wall']:.1f} s, "
                f"{row['elastic_ms']:.2f} ms per elastic step, {row['transitions']} transitions",
                flush=True,
            )
            rows.append(row)
    after = os.getloadavg()
    text = table(rows)
    header = (
        f"{time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {os.cpu_count()} cores; load average "
        f"{before[0]:.2f} before, {after[0]:.2f} after; to stretch {max_stretch}, step {step}"
    )
    print(header + "\n\n" + text)
    a.out.mkdir(parents=True, exist_ok=True)
    name = "tensile_scale_quick.json" if a.quick else "tensile_scale.json"
    if a.size:
        name = "tensile_scale_" + "_".join(s.lower() for s in a.size) + ".json"
    (a.out / name).write_text(json.dumps({"header": header, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
