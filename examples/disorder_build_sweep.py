"""Every disordered strip builds and runs (issue #27): a sweep of `voronoi_strip` builds on
seeds the project never tuned to (3000 ...), and tensile tests of some of them, counting the
failures by kind.

- builds: N in {150, 300, 600, 1000} x L/W in {1, 2, 3, 4} x chi in {3.4, 3.5, 3.6, 3.7}
  (kappa = 0.16, lloyd = 0), 96, 64, 20 and 8 seeds per condition at N = 150, 300, 600, 1000
  (3,008 builds; ``--scale`` multiplies the counts), seeds from ``--first-seed``, the
  smallest (fastest) size first and seed by seed across its conditions;
- stretches (``--stretch K``): the first K seeds of every N = 150 condition (``--stretch-n``),
  0.1 % steps to rupture or stretch 3 (``--max-stretch``), sliding grips; a stretch that
  stops (summary["stopped"]) is a failure of its error's kind.

One process, one build or stretch at a time (nice it on a shared machine). Each finished
build or stretch is appended to its CSV at once and skipped when the script is run again, so
an interrupted sweep resumes. Prints the failures by kind and writes them as JSON.

Usage: python examples/disorder_build_sweep.py [--scale 1] [--sizes 150,300,600,1000]
       [--first-seed 3000] [--stretch 0] [--stretch-n 150] [--max-stretch 3] [--no-builds] [--data DIR]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from collections import Counter
from pathlib import Path
from typing import Any

from tissue.disorder import voronoi_strip
from tissue.disorder.runs import sample_run

SIZES = (150, 300, 600, 1000)
#: Seeds per (N, L/W, chi) condition: builds get slower with N.
SEEDS = {150: 96, 300: 64, 600: 20, 1000: 8}
ASPECTS = (1.0, 2.0, 3.0, 4.0)
CHIS = (3.4, 3.5, 3.6, 3.7)
KEY = ("n_cells", "aspect", "chi", "seed")
BUILD_COLUMNS = KEY + (
    "status",
    "error",
    "seconds",
    "n_cells_built",
    "n_vertices",
    "method",
    "plain_error",
    "cells_removed",
    "edges_removed",
)
STRETCH_COLUMNS = KEY + ("status", "error", "seconds", "s_T", "lambda_T", "mode", "failure_stretch", "steps")


def conditions(scale: float, first_seed: int, sizes: tuple[int, ...] = SIZES) -> list[dict[str, Any]]:
    """The builds: every (N, L/W, chi) with ``scale * SEEDS[N]`` seeds (at least 1), size by
    size, seed by seed."""
    counts = {n: max(1, round(scale * k)) for n, k in SEEDS.items()}
    return [
        {"n_cells": n, "aspect": a, "chi": chi, "seed": first_seed + i}
        for n in SIZES
        if n in sizes
        for i in range(counts[n])
        for a in ASPECTS
        for chi in CHIS
    ]


def key(p: dict[str, Any]) -> tuple:
    return (int(p["n_cells"]), float(p["aspect"]), float(p["chi"]), int(p["seed"]))


def error_kind(exc: BaseException | str) -> str:
    """The error's class name ("TopologyError", ...) from an exception or a stopped message."""
    return type(exc).__name__ if isinstance(exc, BaseException) else str(exc).split(" ", 1)[0]


def build_one(p: dict[str, Any]) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        t = voronoi_strip(p["n_cells"], p["aspect"], p["seed"], chi=p["chi"])
    except Exception as exc:  # a failure is what this sweep counts
        return {"status": error_kind(exc), "error": str(exc)[:300], "seconds": time.perf_counter() - t0}
    build = (getattr(t, "provenance", None) or {}).get("build", {})
    return {
        "status": "ok",
        "error": "",
        "seconds": time.perf_counter() - t0,
        "n_cells_built": t.n_cells,
        "n_vertices": t.n_vertices,
        "method": build.get("method", ""),
        "plain_error": build.get("plain_error", "")[:300],
        "cells_removed": build.get("cells_removed", ""),
        "edges_removed": build.get("edges_removed", ""),
    }


def stretch_one(p: dict[str, Any], max_stretch: float) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        row = sample_run({**p, "max_stretch": max_stretch, "snapshot_every": 0.05})
    except Exception as exc:
        return {"status": error_kind(exc), "error": str(exc)[:300], "seconds": time.perf_counter() - t0}
    stopped = row.get("stopped")
    return {
        "status": error_kind(stopped) if stopped else "ok",
        "error": str(stopped or "")[:300],
        "seconds": time.perf_counter() - t0,
        **{k: row.get(k) for k in ("s_T", "lambda_T", "mode", "failure_stretch", "steps")},
    }


def journal(
    path: Path, columns: tuple[str, ...], todo: list[dict[str, Any]], fn: Any, label: str
) -> list[dict[str, Any]]:
    """Run ``fn`` on every parameter set of ``todo`` not yet in the CSV ``path``, appending each
    row as it finishes; returns all rows of ``todo``."""
    done: dict[tuple, dict[str, Any]] = {}
    if path.exists():
        with path.open(newline="") as f:
            for r in csv.DictReader(f):
                done[key(r)] = r
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        if new:
            w.writeheader()
        left = [p for p in todo if key(p) not in done]
        for i, p in enumerate(left):
            row = {**p, **fn(p)}
            w.writerow(row)
            f.flush()
            done[key(p)] = {k: str(v) for k, v in row.items()}
            if row["status"] != "ok":
                print(f"{label} {key(p)}: {row['status']}: {row['error']}", flush=True)
            if (i + 1) % 100 == 0:
                print(f"{label}: {i + 1} of {len(left)} new", flush=True)
    return [done[key(p)] for p in todo]


def failures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    kinds = Counter(r["status"] for r in rows if r["status"] != "ok")
    return {
        "runs": len(rows),
        "failed": sum(kinds.values()),
        "by_kind": dict(sorted(kinds.items())),
        "failed_runs": [
            {k: r[k] for k in KEY} | {"status": r["status"], "error": r["error"]} for r in rows if r["status"] != "ok"
        ],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--scale", type=float, default=1.0, help="multiplies the seeds per condition (default 1: 3,008 builds)"
    )
    ap.add_argument("--first-seed", type=int, default=3000)
    ap.add_argument(
        "--sizes", type=str, default="150,300,600,1000", help="comma-separated sizes to build (default all)"
    )
    ap.add_argument("--stretch", type=int, default=0, help="stretch this many seeds per condition of --stretch-n")
    ap.add_argument("--stretch-n", type=str, default="150", help="comma-separated sizes to stretch (default 150)")
    ap.add_argument("--max-stretch", type=float, default=3.0)
    ap.add_argument("--no-builds", action="store_true", help="only the stretches")
    ap.add_argument("--data", type=Path, default=Path("results/disorder_build"))
    args = ap.parse_args()
    args.data.mkdir(parents=True, exist_ok=True)
    todo = conditions(args.scale, args.first_seed, tuple(int(x) for x in args.sizes.split(",") if x))
    t0 = time.perf_counter()
    summary: dict[str, Any] = {}
    if not args.no_builds:
        rows = journal(args.data / "builds.csv", BUILD_COLUMNS, todo, build_one, "build")
        summary["builds"] = failures(rows)
        summary["builds"]["methods"] = dict(Counter(r.get("method") or "?" for r in rows if r["status"] == "ok"))
        summary["builds"]["cells_removed"] = sum(int(r.get("cells_removed") or 0) for r in rows if r["status"] == "ok")
    if args.stretch:
        sizes = tuple(int(x) for x in args.stretch_n.split(",") if x)
        todo_s = [p for p in todo if p["n_cells"] in sizes and p["seed"] < args.first_seed + args.stretch]
        rows_s = journal(
            args.data / f"stretches_to{args.max_stretch:g}.csv",
            STRETCH_COLUMNS,
            todo_s,
            lambda p: stretch_one(p, args.max_stretch),
            "stretch",
        )
        summary["stretches"] = failures(rows_s)
        summary["stretches"]["max_stretch"] = args.max_stretch
    summary["wall_seconds"] = time.perf_counter() - t0
    (args.data / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    for what in ("builds", "stretches"):
        if what in summary:
            s = summary[what]
            print(
                f"{what}: {s['failed']} of {s['runs']} failed {s['by_kind']}"
                + (f" methods {s['methods']}" if "methods" in s else "")
            )
    if math.isfinite(summary["wall_seconds"]):
        print(f"{summary['wall_seconds']:.0f} s")


if __name__ == "__main__":
    main()
