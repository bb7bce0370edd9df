"""Force pass from Python: ``Tissue.forces`` against plain numpy and, when installed, tyssue.

One command measures every implementation on the same meshes and regenerates
docs/benchmarks-python.md:

    .venv/bin/python benchmarks/forces_vs_numpy.py            # full run, ~1-2 min on 2 cores
    .venv/bin/python benchmarks/forces_vs_numpy.py --quick    # 1e3 and 1e4 cells, prints only

Meshes: hexagonal patches of 32 x 32, 100 x 100 and 316 x 316 unit-area cells (~1e3, 1e4, 1e5)
whose vertices are moved by up to 5 % of the hexagon edge in each coordinate (numpy
``default_rng(seed)``, uniform), and a Voronoi tissue of 1e4 cells (``voronoi_tissue(10000,
seed=seed)``). Energy Eq (2), e = 1/2 [(a - 1)^2 + kappa (p - chi)^2] per cell, with the paper's
kappa = 0.16, chi = 3.7.

What is timed, per call (each computes the geometry from the current positions and returns F):

* tissue: ``Tissue.forces(kappa, chi)`` (Rust core through PyO3, returns a new (V, 2) array),
  with RAYON_NUM_THREADS = 1 and 2, each in its own subprocess because rayon's global pool is
  sized once, at first use;
* numpy: ``NumpyVertexModel.forces(x, kappa, chi)`` (python/tissue/reference.py, vectorised);
* tyssue (https://github.com/DamCB/tyssue, not a project dependency, skipped when it does not
  import): ``PlanarGeometry.update_all(sheet)`` then ``model.compute_gradient(sheet)`` for
  ``model_factory([FaceAreaElasticity, PerimeterElasticity])`` with area_elasticity = 1,
  prefered_area = 1, perimeter_elasticity = kappa, prefered_perimeter = chi, nrj_norm_factor = 1,
  on a ``Sheet`` built from our vertices and cells (one half-edge per cell side). tyssue returns
  grad E, so F = -grad.

Before timing, numpy must agree with tissue to 1e-12 relative to max |F| (else the script stops),
and tyssue's energy and forces are compared with ours and printed. Timings are the best of N
samples (``time.perf_counter``; each sample a batch of calls lasting >= ~20 ms; N chosen so a
case takes ~``--target`` seconds, at least 3), reported in ns per vertex per call.
"""

from __future__ import annotations

import argparse
import datetime
import gc
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import tissue
from tissue.reference import NumpyVertexModel

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks-python.md"
THREADS = (1, 2)
HEX_SHAPES = [(32, 32), (100, 100), (316, 316)]  # 1024, 10_000, 99_856 cells
TARGET_CELLS = 10_000  # project target: tissue >= 7x numpy at 1e4 cells
TARGET_RATIO = 7.0
CHECK_RTOL = 1e-12


# -- meshes ------------------------------------------------------------------------------------


def unit_hexagon_edge() -> float:
    return math.sqrt(2.0 / (3.0 * math.sqrt(3.0)))


def build_meshes(args) -> list[dict]:
    """The benchmark meshes as plain arrays (vertices, CSR offsets, flat vertex indices)."""
    shapes = HEX_SHAPES[:2] if args.quick else HEX_SHAPES
    meshes = []
    for cols, rows in shapes:
        t = tissue.hexagonal_patch(cols, rows)
        rng = np.random.default_rng(args.seed)
        amp = 0.05 * unit_hexagon_edge()
        t.vertices = t.vertices + rng.uniform(-amp, amp, (t.n_vertices, 2))
        t.check(geometry=True)
        meshes.append(_mesh(f"hex {cols}x{rows}", t))
    if args.voronoi:
        t = tissue.voronoi_tissue(10_000, seed=args.seed)
        t.check(geometry=True)
        meshes.append(_mesh("Voronoi 1e4", t))
    return meshes


def _mesh(name: str, t: tissue.Tissue) -> dict:
    offsets, flat = t._core.cells_csr()
    return {
        "name": name,
        "tissue": t,
        "vertices": t.vertices,
        "offsets": np.asarray(offsets, np.int64),
        "flat": np.asarray(flat, np.int64),
        "cells": t.n_cells,
        "n_vertices": t.n_vertices,
    }


def tissue_from_arrays(vertices, offsets, flat) -> tissue.Tissue:
    cells = [flat[offsets[c] : offsets[c + 1]] for c in range(len(offsets) - 1)]
    return tissue.Tissue.from_polygons(vertices, cells)


# -- timing ------------------------------------------------------------------------------------


def best_time(fn, target: float) -> tuple[float, int, int]:
    """(best seconds per call, samples, calls per sample)."""
    fn()  # warm-up
    t0 = time.perf_counter()
    fn()
    est = max(time.perf_counter() - t0, 1e-9)
    number = max(1, int(0.02 / est))
    samples = int(min(max(round(target / (number * est)), 3), 500))
    best = math.inf
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(samples):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            best = min(best, (time.perf_counter() - t0) / number)
    finally:
        if gc_was:
            gc.enable()
    return best, samples, number


# -- tyssue ------------------------------------------------------------------------------------


def import_tyssue():
    """(modules, version) or (None, reason)."""
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import tyssue
            from tyssue import PlanarGeometry, Sheet
            from tyssue.dynamics import effectors, model_factory
    except Exception as exc:  # not installed, or a missing import-time dependency
        return None, f"{type(exc).__name__}: {exc}"
    model = model_factory([effectors.FaceAreaElasticity, effectors.PerimeterElasticity], effectors.FaceAreaElasticity)
    try:
        from importlib.metadata import version

        ty_version = version("tyssue")
    except Exception:
        ty_version = getattr(tyssue, "__version__", "?")
    return {"Sheet": Sheet, "geom": PlanarGeometry, "model": model}, ty_version


def tyssue_sheet(ty: dict, mesh: dict, kappa: float, chi: float):
    """A tyssue Sheet with our vertices and cells: one half-edge (srce -> trgt, face) per cell side."""
    import pandas as pd

    offsets, flat = mesh["offsets"], mesh["flat"]
    n = np.diff(offsets)
    nxt = np.arange(len(flat)) + 1
    nxt[offsets[1:] - 1] = offsets[:-1]
    edge = pd.DataFrame({"srce": flat, "trgt": flat[nxt], "face": np.repeat(np.arange(len(n)), n)})
    vert = pd.DataFrame(mesh["vertices"], columns=["x", "y"])
    face = pd.DataFrame({"x": np.zeros(len(n)), "y": np.zeros(len(n))})
    sheet = ty["Sheet"]("bench", {"vert": vert, "edge": edge, "face": face}, coords=["x", "y"])
    sheet.update_specs(ty["model"].specs, reset=False)
    sheet.update_specs(
        {
            "face": {
                "is_alive": 1,
                "area_elasticity": 1.0,
                "prefered_area": 1.0,
                "perimeter_elasticity": kappa,
                "prefered_perimeter": chi,
            },
            "settings": {"nrj_norm_factor": 1.0},
        },
        reset=True,
    )
    # tyssue 1.1.0's update_all sets the unit edge vectors (ux, uy) from the *previous* edge
    # lengths (update_ucoords runs before update_length): the first call after building (or
    # after moving vertices) gives a wrong perimeter gradient. A second call at fixed positions
    # is exact, and so is every timed call (positions do not change between calls).
    ty["geom"].update_all(sheet)
    first = tyssue_forces(ty, sheet, len(mesh["vertices"]))
    ty["geom"].update_all(sheet)
    return sheet, first


def tyssue_forces(ty: dict, sheet, n_vertices: int) -> np.ndarray:
    g = ty["model"].compute_gradient(sheet)
    return -g.reindex(np.arange(n_vertices)).to_numpy(dtype=np.float64)


# -- worker: tissue with a fixed rayon pool ----------------------------------------------------


def worker(path: str, kappa: float, chi: float, target: float) -> None:
    data = np.load(path)
    out = []
    for i in range(int(data["count"])):
        t = tissue_from_arrays(data[f"v{i}"], data[f"o{i}"], data[f"f{i}"])
        f = t.forces(kappa, chi)
        best, samples, number = best_time(lambda t=t: t.forces(kappa, chi), target)
        out.append({"best": best, "samples": samples, "number": number, "forces": f.tolist()})
    json.dump(out, sys.stdout)


def run_workers(meshes, args) -> dict[int, list[dict]]:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "meshes.npz"
        arrays = {"count": np.array(len(meshes))}
        for i, m in enumerate(meshes):
            arrays[f"v{i}"], arrays[f"o{i}"], arrays[f"f{i}"] = m["vertices"], m["offsets"], m["flat"]
        np.savez(path, **arrays)
        for nt in THREADS:
            env = {**os.environ, "RAYON_NUM_THREADS": str(nt)}
            cmd = [
                sys.executable,
                __file__,
                "--worker",
                str(path),
                "--kappa",
                repr(args.kappa),
                "--chi",
                repr(args.chi),
                "--target",
                repr(args.target),
            ]
            print(f"tissue, RAYON_NUM_THREADS={nt} (subprocess) ...", flush=True)
            p = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
            if p.returncode != 0:
                sys.exit(f"worker with {nt} thread(s) failed:\n{p.stderr}")
            results[nt] = json.loads(p.stdout)
    return results


# -- reporting ---------------------------------------------------------------------------------


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except Exception:
        la = os.getloadavg()
        return f"load average: {la[0]:.2f}, {la[1]:.2f}, {la[2]:.2f}"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def fmt_ns(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else (f"{x:.1f}" if x < 100 else f"{x:.0f}")


def fmt_ratio(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else (f"{x:.1f}" if x < 100 else f"{x:.0f}")


def timing_table(rows: list[dict], have_tyssue: bool) -> str:
    head = ["mesh", "cells", "vertices", "tissue 1T", "tissue 2T", "numpy"]
    if have_tyssue:
        head.append("tyssue")
    head += ["numpy / tissue 1T", "numpy / tissue 2T"]
    if have_tyssue:
        head += ["tyssue / tissue 1T", "tyssue / tissue 2T"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
    for r in rows:
        cols = [
            r["name"],
            f"{r['cells']:,}",
            f"{r['n_vertices']:,}",
            fmt_ns(r["ns"]["tissue1"]),
            fmt_ns(r["ns"]["tissue2"]),
            fmt_ns(r["ns"]["numpy"]),
        ]
        if have_tyssue:
            cols.append(fmt_ns(r["ns"].get("tyssue")))
        cols += [fmt_ratio(r["ns"]["numpy"] / r["ns"]["tissue1"]), fmt_ratio(r["ns"]["numpy"] / r["ns"]["tissue2"])]
        if have_tyssue:
            ty = r["ns"].get("tyssue", math.nan)
            cols += [fmt_ratio(ty / r["ns"]["tissue1"]), fmt_ratio(ty / r["ns"]["tissue2"])]
        lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines)


def check_table(rows: list[dict], have_tyssue: bool) -> str:
    head = ["mesh", "max abs F", "max abs(F_numpy - F_tissue)", "relative"]
    if have_tyssue:
        head += [
            "E tissue",
            "E tyssue",
            "relative",
            "max abs(F_tyssue - F_tissue) / max abs F",
            "same, first update_all after building",
        ]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
    for r in rows:
        c = r["check"]
        cols = [r["name"], f"{c['fmax']:.4g}", f"{c['np_diff']:.2e}", f"{c['np_rel']:.2e}"]
        if have_tyssue:
            cols += [
                f"{c['E']:.12g}",
                f"{c['E_ty']:.12g}",
                f"{c['E_rel']:.1e}",
                f"{c['ty_rel']:.1e}",
                f"{c['ty_first']:.1e}",
            ]
        lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines)


def sampling_table(rows: list[dict], have_tyssue: bool) -> str:
    keys = [("tissue1", "tissue 1T"), ("tissue2", "tissue 2T"), ("numpy", "numpy")]
    if have_tyssue:
        keys += [("tyssue", "tyssue"), ("tyssue_grad", "tyssue gradient only")]
    head = ["mesh"] + [k[1] for k in keys]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
    for r in rows:
        cols = [r["name"]]
        for k, _ in keys:
            s = r["sampling"].get(k)
            cols.append("-" if s is None else f"{r['best'][k] * 1e3:.3g} ms; {s[0]} x {s[1]}")
        lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines)


def target_line(rows: list[dict]) -> str:
    hits = [r for r in rows if r["cells"] == TARGET_CELLS and r["name"].startswith("hex")]
    if not hits:
        return "Target (tissue >= 7x numpy at 1e4 cells): not measured in this run."
    r = hits[0]
    r1, r2 = r["ns"]["numpy"] / r["ns"]["tissue1"], r["ns"]["numpy"] / r["ns"]["tissue2"]
    ok = "met" if min(r1, r2) >= TARGET_RATIO else ("met with 2 threads only" if r2 >= TARGET_RATIO else "NOT met")
    return (
        f"Target (tissue at least {TARGET_RATIO:g}x faster than the numpy implementation at 1e4 cells, "
        f"{r['name']}): numpy / tissue = {r1:.1f} with 1 thread, {r2:.1f} with 2 threads: **{ok}**."
    )


# -- main --------------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="1e3 and 1e4 cells only, no Voronoi, shorter timing, no doc")
    ap.add_argument("--no-voronoi", dest="voronoi", action="store_false", help="skip the 1e4-cell Voronoi tissue")
    ap.add_argument("--no-tyssue", dest="tyssue", action="store_false", help="do not time tyssue even if installed")
    ap.add_argument("--kappa", type=float, default=0.16)
    ap.add_argument("--chi", type=float, default=3.7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--target", type=float, default=None, help="seconds per timed case (default 0.75, --quick 0.25)")
    ap.add_argument(
        "--out",
        default=None,
        help=f"markdown report to write (default {DOC.relative_to(ROOT)}; none with --quick unless given; '-' for none)",
    )
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.target is None:
        args.target = 0.25 if args.quick else 0.75
    if args.worker:
        worker(args.worker, args.kappa, args.chi, args.target)
        return
    if args.quick:
        args.voronoi = False
    out = args.out if args.out is not None else (None if args.quick else str(DOC))
    if out == "-":
        out = None

    load_before, la_before = uptime(), os.getloadavg()[0]
    print(f"before: {load_before}", flush=True)
    started = time.perf_counter()
    kappa, chi = args.kappa, args.chi

    if args.tyssue:
        ty, ty_version = import_tyssue()
    else:
        ty, ty_version = None, "disabled with --no-tyssue"
    if ty is None:
        print(f"tyssue: not timed ({ty_version})", flush=True)

    meshes = build_meshes(args)
    rows = []
    for m in meshes:
        t, x = m["tissue"], m["vertices"]
        f = t.forces(kappa, chi)
        fmax = float(np.abs(f).max())
        ref = NumpyVertexModel.from_tissue(t)
        fn = ref.forces(x, kappa, chi)
        np_diff = float(np.abs(fn - f).max())
        check = {"fmax": fmax, "np_diff": np_diff, "np_rel": np_diff / fmax, "E": t.energy(kappa, chi)}
        print(
            f"{m['name']:>12}: {m['cells']} cells, {m['n_vertices']} vertices; max|F| = {fmax:.4g}, "
            f"max|F_numpy - F_tissue| = {np_diff:.3e} ({np_diff / fmax:.2e} of max|F|)",
            flush=True,
        )
        if not np_diff <= CHECK_RTOL * fmax:
            sys.exit(
                f"numpy and tissue forces disagree on {m['name']}: {np_diff / fmax:.3e} > {CHECK_RTOL:g} of max|F|"
            )
        row = {k: m[k] for k in ("name", "cells", "n_vertices")}
        row.update(check=check, best={}, sampling={}, forces=f)
        best, s, n = best_time(lambda ref=ref, x=x: ref.forces(x, kappa, chi), args.target)
        row["best"]["numpy"], row["sampling"]["numpy"] = best, (s, n)
        if ty is not None:
            sheet, f_first = tyssue_sheet(ty, m, kappa, chi)
            e_ty = float(ty["model"].compute_energy(sheet))
            f_ty = tyssue_forces(ty, sheet, m["n_vertices"])
            check.update(
                E_ty=e_ty,
                E_rel=abs(e_ty - check["E"]) / abs(check["E"]),
                ty_rel=float(np.abs(f_ty - f).max()) / fmax,
                ty_first=float(np.abs(f_first - f).max()) / fmax,
            )
            print(
                f"{'':>12}  tyssue: E = {e_ty:.12g} vs ours {check['E']:.12g} (relative {check['E_rel']:.1e}); "
                f"max|F_tyssue - F_tissue| = {check['ty_rel']:.1e} of max|F| "
                f"({check['ty_first']:.1e} after the first update_all)",
                flush=True,
            )
            if check["E_rel"] > 1e-9 or check["ty_rel"] > 1e-9:
                print(f"{'':>12}  NOTE: tyssue does not reproduce our energy/forces here; timed anyway", flush=True)

            def ty_call(sheet=sheet):
                ty["geom"].update_all(sheet)
                ty["model"].compute_gradient(sheet)

            best, s, n = best_time(ty_call, args.target)
            row["best"]["tyssue"], row["sampling"]["tyssue"] = best, (s, n)
            best, s, n = best_time(lambda sheet=sheet: ty["model"].compute_gradient(sheet), args.target)
            row["best"]["tyssue_grad"], row["sampling"]["tyssue_grad"] = best, (s, n)
            f_after = tyssue_forces(ty, sheet, m["n_vertices"])  # still exact after the timed calls
            if float(np.abs(f_after - f).max()) > max(1e-9 * fmax, 10 * check["ty_rel"] * fmax):
                print(f"{'':>12}  NOTE: tyssue forces changed during timing", flush=True)
            del sheet
        rows.append(row)

    for nt, res in run_workers(meshes, args).items():
        for row, r in zip(rows, res):
            d = float(np.abs(np.asarray(r["forces"]) - row["forces"]).max())
            if not d <= CHECK_RTOL * row["check"]["fmax"]:
                sys.exit(f"tissue with {nt} thread(s) gives different forces on {row['name']}: {d:.3e}")
            row["best"][f"tissue{nt}"], row["sampling"][f"tissue{nt}"] = r["best"], (r["samples"], r["number"])

    for row in rows:
        row["ns"] = {k: v / row["n_vertices"] * 1e9 for k, v in row["best"].items()}
    load_after = uptime()
    args.busy = max(la_before, os.getloadavg()[0]) >= (os.cpu_count() or 1)
    wall = time.perf_counter() - started
    have_ty = ty is not None

    table = timing_table(rows, have_ty)
    print()
    print("ns per vertex per force pass (best of N); ratios are time / time of tissue")
    print(table)
    print()
    print(target_line(rows))
    print(f"after: {load_after}")
    print(f"wall {wall:.0f} s")

    if out:
        write_doc(Path(out), args, rows, have_ty, ty_version, table, load_before, load_after, wall)
        print(f"wrote {out}")


def write_doc(path: Path, args, rows, have_ty, ty_version, table, load_before, load_after, wall) -> None:
    import pandas

    argv = " ".join(sys.argv[1:])
    cmd = ".venv/bin/python benchmarks/forces_vs_numpy.py" + (f" {argv}" if argv else "")
    versions = (
        f"Python {platform.python_version()}, numpy {np.__version__}, pandas {pandas.__version__}, "
        f"tissue {tissue.__version__}, tyssue {ty_version if have_ty else 'not timed (' + ty_version + ')'}"
    )
    lines = [
        "# Force pass from Python: tissue against numpy and tyssue",
        "",
        "Regenerate this page (the numbers below are from one such run):",
        "",
        "```bash",
        cmd,
        "```",
        "",
        f"Run {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')}, {wall:.0f} s wall. Machine: {os.cpu_count()} cores "
        f"({cpu_model()}), {platform.system()} {platform.release()}; {versions}. Other jobs may have been "
        f"running on the machine; `uptime` before and after the run:",
        "",
        "```text",
        f"before: {load_before}",
        f"after:  {load_after}",
        "```",
        "",
    ]
    if args.busy:
        lines += [
            "The 1-minute load average reached the number of cores, so other processes were competing "
            "for the CPU: the 2-thread column is not a clean measure of parallel scaling (the second "
            "thread had no idle core to run on), and all times are upper bounds of what an idle "
            "machine gives.",
            "",
        ]
    lines += [
        f"Energy Eq (2), e = 1/2 [(a - 1)^2 + kappa (p - chi)^2] per cell, kappa = {args.kappa:g}, chi = {args.chi:g}. "
        f"Meshes: hexagonal patches (`hexagonal_patch(cols, rows)`) with every vertex moved by up to 5 % of "
        f"the hexagon edge in each coordinate (uniform, `numpy.random.default_rng({args.seed})`)"
        + (f", and `voronoi_tissue(10000, seed={args.seed})`." if args.voronoi else "."),
        "",
        "## Time per force pass, ns per vertex",
        "",
        "Best of N (`time.perf_counter`); the ratios are the other implementation's time over tissue's, "
        "so larger means tissue is faster. 1T / 2T: tissue with RAYON_NUM_THREADS = 1 / 2, each in its "
        "own subprocess (rayon sizes its global pool once). numpy and tyssue run in one thread.",
        "",
        table,
        "",
        target_line(rows),
        "",
        "What each column times, per call, from the current vertex positions to the (V, 2) forces:",
        "",
        "* tissue: `Tissue.forces(kappa, chi)`: the Rust core through PyO3, including the Python "
        "wrapper's parameter checks and the new output array.",
        "* numpy: `NumpyVertexModel.forces(x, kappa, chi)` (python/tissue/reference.py), the same "
        "geometry and gradient vectorised over cell corners with fancy indexing and `np.bincount`.",
    ]
    if have_ty:
        lines += [
            "* tyssue: `PlanarGeometry.update_all(sheet)` then `model.compute_gradient(sheet)`, with "
            "`model = model_factory([FaceAreaElasticity, PerimeterElasticity], FaceAreaElasticity)` "
            "and face specs area_elasticity = 1, prefered_area = 1, perimeter_elasticity = kappa, "
            "prefered_perimeter = chi, `nrj_norm_factor` = 1, on a `Sheet` whose edge table holds one "
            "half-edge (srce, trgt, face) per cell side of our mesh. tyssue keeps everything in pandas "
            "DataFrames; the geometry update is part of the pass, as it is in the other two. The gradient "
            "alone (`compute_gradient` on an up-to-date sheet) is in the sampling table below.",
        ]
    else:
        lines += [f"* tyssue: not timed in this run ({ty_version})."]
    lines += [
        "",
        "## Agreement, checked before timing",
        "",
        f"numpy must match tissue to {CHECK_RTOL:g} of max |F| or the script stops; tissue with 1 and 2 "
        "threads must match the in-process result to the same tolerance."
        + (" tyssue's energy (`model.compute_energy`) and forces are compared with ours." if have_ty else ""),
        "",
        check_table(rows, have_ty),
        "",
    ]
    if have_ty:
        lines += [
            "tyssue note: in tyssue 1.1.0 `PlanarGeometry.update_all` computes the unit edge vectors "
            "(`ux`, `uy`) before it updates the edge lengths, so the first gradient after the sheet is "
            "built or its vertices move uses the previous lengths in the perimeter term (last column "
            "above). The script calls `update_all` twice before comparing; the timed "
            "calls are at fixed positions, where every call is exact (the comparison is repeated after "
            "timing). A simulation with tyssue would need the extra length update; it is not counted here.",
            "",
        ]
    lines += [
        "## Sampling",
        "",
        "Best time per call and N x calls per sample (samples of >= ~20 ms, N chosen so each case "
        f"takes ~{args.target:g} s, at least 3).",
        "",
        sampling_table(rows, have_ty),
        "",
    ]
    path.write_text("\n".join(lines))


if __name__ == "__main__":
    main()
