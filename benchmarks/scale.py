"""Scale: build, relax and compute the stress of a hexagonal tissue of ~1e6 cells; report time
and memory per cell.

    .venv/bin/python benchmarks/scale.py               # 1000 x 1000 cells
    .venv/bin/python benchmarks/scale.py --side 300    # smaller

Memory is the process's peak resident set (ru_maxrss) minus the resident set before building,
so it counts the graph, the flat mesh, the solver's work arrays and the stress output.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

import tissue


def rss_mib() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 2**20


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--side", type=int, default=1000)
    p.add_argument("--tol", type=float, default=1e-6)
    a = p.parse_args()
    base = rss_mib()
    t0 = time.perf_counter()
    t = tissue.hexagonal_patch(a.side, a.side)
    t_build = time.perf_counter() - t0
    n = t.n_cells
    t0 = time.perf_counter()
    it, res = t.relax(0.16, 3.7, tol=a.tol, max_iter=200_000)
    t_relax = time.perf_counter() - t0
    t0 = time.perf_counter()
    sigma = t.cell_stress(0.16, 3.7)
    t_stress = time.perf_counter() - t0
    t0 = time.perf_counter()
    t.forces(0.16, 3.7)
    t_force = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB -> MiB on Linux
    used = peak - base
    k = tissue.theory.k(0.16, 3.7)
    print(
        f"| cells | vertices | build (s) | relax to max|F| < {a.tol:g} (s, iterations) | stress (s) | one force pass (s) | peak memory (MiB) | bytes per cell | max |a - k^2| |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print(
        f"| {n} | {t.n_vertices} | {t_build:.2f} | {t_relax:.1f} ({it}) | {t_stress:.2f} | {t_force:.3f} | {used:.0f} | "
        f"{used * 2**20 / n:.0f} | {np.abs(t.areas() - k * k).max():.1e} |"
    )
    assert np.isfinite(sigma).all()


if __name__ == "__main__":
    main()
