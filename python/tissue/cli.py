"""The `tissue` command line: ``tissue stretch`` (the paper's tensile test), ``tissue theory``
(the constitutive model's predictions), ``tissue ensemble`` (many disordered strips, on a
local pool or a Dask cluster), and ``tissue animate`` / ``tissue export`` (a run's movie; its
files for ParaView or as one trajectory). ``tissue`` alone, or ``python -m tissue``, prints the
help."""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import disorder, io, plotting, specimens, theory
from ._core import __version__
from ._tissue import Tissue
from .builders import hexagonal_strip
from .errors import InvalidParameterError, RunInterrupted, TissueError
from .params import D_T, DISORDER_CHI, PAPER_CHI, PAPER_KAPPA
from .scene import SOLVERS, T1_MODES
from .tensile import FRAME_SOURCES, GRIPS, PREDICTORS, T1_RULES, StretchConfig, load_frames, load_run, uniaxial_stretch


def _stretch_parser(sub) -> None:
    d = StretchConfig()
    p = sub.add_parser(
        "stretch",
        help="uniaxial tensile test of a hexagonal strip (Figs 2-3)",
        description="Stretch a hexagonal strip under displacement control until it breaks; "
        "write curve.csv, events.csv, summary.json, snapshots/ and figures into --out.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--length", type=float, default=d.length, help="strip length L along the load axis, sqrt(A0)")
    p.add_argument("--width", type=float, default=d.width, help="strip width W, sqrt(A0)")
    p.add_argument("--kappa", type=float, default=d.kappa, help="rigidity ratio K_P/(K_A A0), Eq (2)")
    p.add_argument("--chi", type=float, default=d.chi, help="shape index P0/sqrt(A0), Eq (2)")
    p.add_argument("--d-t", type=float, default=d.d_t, help="T1 threshold edge length d_T, sqrt(A0)")
    p.add_argument("--step", type=float, default=d.step, help="grip displacement per loading step, fraction of L")
    p.add_argument(
        "--max-stretch", type=float, default=d.max_stretch, help="stop at this stretch if the strip has not broken"
    )
    p.add_argument(
        "--solver",
        choices=SOLVERS,
        default=d.solver,
        help="relaxation solver (flow: the overdamped flow itself, the reference path, docs/flow.md)",
    )
    p.add_argument(
        "--path-tol", type=float, default=d.path_tol, help="the flow's local error per step, sqrt(A0) (default 1e-3)"
    )
    p.add_argument(
        "--rate",
        type=float,
        default=d.rate,
        help="stretch rate d(lambda)/dt in K_A A0/gamma with --solver flow (default: quasi-static)",
    )
    p.add_argument("--tol", type=float, default=d.tol, help="convergence: max |F| over free vertices")
    p.add_argument("--max-iter", type=int, default=d.max_iter, help="solver iteration limit per relaxation")
    p.add_argument(
        "--dt", type=float, default=d.dt, help="FIRE's (and forward Euler's) time step (default: the solver's own)"
    )
    p.add_argument(
        "--grip",
        choices=GRIPS,
        default=d.grip,
        help="clamp: grips hold x and y; slide: x only, the ends free to "
        "contract (grip-face edges merge or flip on the grip lines, docs/tensile.md)",
    )
    p.add_argument(
        "--t1-mode", choices=T1_MODES, default=d.t1_mode, help="transform short edges one at a time or all at once"
    )
    p.add_argument(
        "--t1-rule",
        choices=tuple(T1_RULES),
        default=d.t1_rule,
        help="transform a short edge at equilibrium (the quasi-static protocol) or as soon as it "
        "reaches d_T along the relaxation (immediate: a measured alternative, docs/flow.md)",
    )
    p.add_argument("--new-length-factor", type=float, default=d.new_length_factor, help="new T1 edge length / d_T")
    p.add_argument(
        "--predictor",
        choices=PREDICTORS,
        default=d.predictor,
        help="initial guess for each step (default: secant; none at a finite --rate)",
    )
    p.add_argument(
        "--stability",
        action="store_true",
        help="record the lowest eigenvalue of the stiffness and the symmetry of its mode after every step "
        "(curve.csv columns lowest_eigenvalue, mode_symmetry; summary.json 'stability')",
    )
    p.add_argument(
        "--snapshots",
        type=str,
        default=",".join(f"{s:g}" for s in d.snapshot_stretches),
        help="comma-separated stretches at which to save snapshots",
    )
    p.add_argument(
        "--frames-every",
        type=float,
        default=None,
        metavar="DSTRETCH",
        help="also save a frame (tissue, cell stress, rearranged cells) every DSTRETCH of stretch into "
        "OUT/frames/, each as soon as its step is solved: the frames of `tissue animate` and "
        "`tissue export` (e.g. 0.02: about 100 frames, 2 MB, for the default run)",
    )
    p.add_argument(
        "--figure-format", default=None, choices=("png", "pdf", "svg"), help="format of the figures (default png)"
    )
    p.add_argument(
        "--specimen",
        default="strip",
        choices=("strip", "dogbone", "notch"),
        help="the specimen: the plain strip (--length, --width), a dog-bone (--gauge-*, --shoulder-*, "
        "--fillet-length) or a strip with a notch in its upper edge (--length, --width, --notch-*)",
    )
    p.add_argument("--gauge-length", type=float, default=30.0, help="dog-bone: gauge length, sqrt(A0)")
    p.add_argument("--gauge-width", type=float, default=10.0, help="dog-bone: gauge width, sqrt(A0)")
    p.add_argument("--shoulder-width", type=float, default=20.0, help="dog-bone: shoulder width, sqrt(A0)")
    p.add_argument("--shoulder-length", type=float, default=8.0, help="dog-bone: shoulder length, sqrt(A0)")
    p.add_argument("--fillet-length", type=float, default=10.0, help="dog-bone: fillet length, sqrt(A0)")
    p.add_argument("--notch-depth", type=float, default=2.0, help="notch: depth, sqrt(A0)")
    p.add_argument("--notch-width", type=float, default=3.0, help="notch: width at the edge, sqrt(A0)")
    p.add_argument("--notch-shape", default="v", choices=("v", "u", "slit"), help="notch: shape")
    p.add_argument("--notch-position", type=float, default=0.5, help="notch: position along the strip (0-1)")
    p.add_argument(
        "--cell-parameters",
        type=Path,
        default=None,
        metavar="FILE.csv",
        help="per-cell mechanics: a CSV with one row per cell of the specimen (in cell order) and any of "
        "the columns area_stiffness, area0, kappa, chi (docs/heterogeneity.md)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--out", type=Path, default=Path("results/stretch"), help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=60.0,
        metavar="SECONDS",
        help="write the run's exact state to OUT/checkpoint.npz this often (0: every step), on Ctrl-C "
        "and on errors; removed once the results are written",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its checkpoint (same parameters; bit for bit the results "
        "of an uninterrupted run); starts afresh if there is no checkpoint",
    )


def _theory_parser(sub) -> None:
    p = sub.add_parser(
        "theory",
        help="predictions of the multiscale constitutive model (Eqs 8-21), as JSON",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--kappa", type=float, default=PAPER_KAPPA, help="rigidity ratio K_P/(K_A A0)")
    p.add_argument("--chi", type=float, default=PAPER_CHI, help="shape index P0/sqrt(A0)")
    p.add_argument("--d-t", type=float, default=D_T, help="T1 threshold d_T")
    p.add_argument(
        "--branch", choices=("derived", "printed"), default="derived", help="post-T1 branch of Eq (20) (docs/theory.md)"
    )
    p.add_argument(
        "--plot", type=Path, default=None, help="also draw the Fig 5b/6b curve with the Maxwell lobes to this file"
    )


def _ensemble_parser(sub) -> None:
    p = sub.add_parser(
        "ensemble",
        help="tensile tests of many disordered (Voronoi) strips, one row per sample (Figs 10-11)",
        description="Stretch many disordered strips (one seed each) to failure through the sweep runner; "
        "one tidy CSV of per-sample results. Re-running the same command resumes where it stopped.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--samples", type=int, default=50, help="number of samples (seeds first-seed, first-seed + 1, ...)")
    p.add_argument("--first-seed", type=int, default=0, help="seed of the first sample")
    p.add_argument("--cells", type=int, default=300, help="cells per sample, N")
    p.add_argument("--aspect", type=float, default=3.0, help="aspect ratio L/W of each sample")
    p.add_argument("--lloyd", type=int, default=0, help="Lloyd iterations (more regular tissues)")
    p.add_argument("--kappa", type=float, default=PAPER_KAPPA, help="rigidity ratio")
    p.add_argument(
        "--chi", type=float, default=DISORDER_CHI, help="shape index (the paper uses 3.5 for disordered tissues)"
    )
    p.add_argument("--step", type=float, default=0.001, help="grip displacement per loading step, fraction of L")
    p.add_argument("--max-stretch", type=float, default=3.0, help="stop a sample at this stretch")
    p.add_argument(
        "--solver",
        choices=SOLVERS,
        default=StretchConfig.solver,
        help="relaxation of every loading step (docs/flow.md)",
    )
    p.add_argument("--path-tol", type=float, default=None, help="the flow's local error per step (default 1e-3)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the samples on the Dask cluster of this scheduler (e.g. tcp://host:8786) instead of local "
        "processes; needs tissue[dask]. Each worker's engine threads = its own thread count",
    )
    p.add_argument("--curves", type=Path, default=None, help="also keep every sample's curve in this folder")
    p.add_argument("--out", type=Path, default=Path("results/ensemble.csv"), help="the per-sample table (CSV)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the samples already in --out or its journal (--out.partial) and run the rest (the default)",
    )
    p.add_argument("--no-resume", action="store_true", help="recompute samples already in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _animate_parser(sub) -> None:
    p = sub.add_parser(
        "animate",
        help="a movie of a tensile run: cells coloured by sigma_xx beside the stress-stretch curve",
        description="Turn the frames a `tissue stretch` run saved (OUT/frames/ from --frames-every, else "
        "its snapshots) into a movie: .gif (Pillow) or .mp4 (needs the optional package "
        "imageio-ffmpeg).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("run", type=Path, metavar="DIR", help="the --out folder of a tensile run")
    p.add_argument("--out", type=Path, default=None, help="the movie, .gif or .mp4 (default DIR/necking.gif)")
    p.add_argument(
        "--source",
        choices=FRAME_SOURCES,
        default="auto",
        help="which tissues: DIR/frames, DIR/snapshots, or the frames if there are any",
    )
    p.add_argument("--fps", type=float, default=10.0, help="frames per second")
    p.add_argument("--dpi", type=int, default=80, help="resolution: dots per inch of the 8-9 inch wide picture")
    p.add_argument("--every", type=int, default=1, help="keep every n-th frame (and the last): a smaller file")


def _export_parser(sub) -> None:
    p = sub.add_parser(
        "export",
        help="a tensile run's frames for ParaView (.pvd + .vtu) or as one trajectory (HDF5/.npz)",
        description="Export the tissues a `tissue stretch` run saved (OUT/frames/ from --frames-every, "
        "else its snapshots). --vtk writes a ParaView collection, the stretch as time "
        "(open it with File > Open > run.pvd); --trajectory one file with every frame, the "
        "event log and the parameters and summary (docs/formats.md).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("run", type=Path, metavar="DIR", help="the --out folder of a tensile run")
    p.add_argument(
        "--vtk",
        type=Path,
        nargs="?",
        const=True,
        default=None,
        metavar="OUT",
        help="write OUT.pvd and a .vtu per frame beside it (OUT a .pvd file or a folder; default DIR/vtk/run.pvd)",
    )
    p.add_argument(
        "--trajectory",
        type=Path,
        default=None,
        metavar="FILE",
        help="write every frame into one trajectory file: HDF5 for .h5/.hdf5, .npz otherwise",
    )
    p.add_argument(
        "--source",
        choices=FRAME_SOURCES,
        default="auto",
        help="which tissues: DIR/frames, DIR/snapshots, or the frames if there are any",
    )


def run_animate(args: argparse.Namespace) -> int:
    """`tissue animate`: returns the exit code (0 ok, 2 bad input)."""
    try:
        if args.out is not None:
            io.run_folder.refuse_run_file(args.out, "--out")
        frames = load_frames(args.run, args.source)
        path = plotting.animate(args.run, args.out, frames=frames, fps=args.fps, dpi=args.dpi, every=args.every)
    except TissueError as exc:
        return _fail(str(exc))
    kept = len(frames[:: args.every]) + (1 if (len(frames) - 1) % args.every else 0)
    print(f"{path} ({kept} frames, {path.stat().st_size / 1e6:.2f} MB)")
    return 0


def run_export(args: argparse.Namespace) -> int:
    """`tissue export`: returns the exit code (0 ok, 2 bad input)."""
    if args.vtk is None and args.trajectory is None:
        return _fail("nothing to export: give --vtk [OUT] and/or --trajectory FILE")
    try:
        if args.trajectory is not None:
            io.run_folder.refuse_run_file(args.trajectory, "--trajectory")
        if args.vtk not in (None, True):
            io.run_folder.refuse_run_file(args.vtk, "--vtk")
        result = load_run(args.run)
        frames = load_frames(args.run, args.source)
        if not frames:
            return _fail(f"{args.run} holds no frames or snapshots to export")
        written = []
        if args.vtk is not None:
            vtk = args.run / "vtk" / "run.pvd" if args.vtk is True else args.vtk
            written.append(io.export_vtk(vtk, frames))
        if args.trajectory is not None:
            meta = {"parameters": result.summary.get("parameters", {}), "summary": result.summary}
            written.append(io.write_trajectory(args.trajectory, frames, events=result.events, meta=meta))
    except TissueError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"cannot write {exc.filename or ''}: {exc.strerror or exc}")
    for path in written:
        print(f"{path} ({len(frames)} frames)")
    return 0


def run_ensemble(args: argparse.Namespace) -> int:
    """`tissue ensemble`: returns the exit code (0 ok, 1 some samples failed, 2 bad input)."""
    for name in ("samples", "cells"):
        if getattr(args, name) < 1:
            return _fail(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    if args.resume and args.no_resume:
        return _fail("--resume and --no-resume contradict each other")
    if args.out.suffix != ".csv":
        return _fail(f"--out must name a .csv file, got {args.out}")
    if (msg := _check_out(args.out.parent)) is not None:
        return _fail(msg)
    client = None
    if args.scheduler is not None:
        if args.workers is not None:
            return _fail(
                "--workers sizes the local process pool; with --scheduler the cluster's workers run the samples"
            )
        try:
            client = _dask_client(args.scheduler)
        except (ImportError, OSError) as exc:
            return _fail(str(exc))
    try:
        table = disorder.ensemble(
            args.samples,
            args.cells,
            args.aspect,
            args.chi,
            args.kappa,
            lloyd=args.lloyd,
            step=args.step,
            max_stretch=args.max_stretch,
            solver=args.solver,
            path_tol=args.path_tol,
            first_seed=args.first_seed,
            curves=args.curves,
            out=args.out,
            resume=not args.no_resume,
            workers=args.workers,
            executor=client,
            progress=not args.quiet,
        )
    except TissueError as exc:
        return _fail(str(exc))
    finally:
        if client is not None:
            client.close()
    if not args.quiet:
        print(f"{len(table.ok)} samples ok, {len(table.failed)} failed; table in {args.out}")
        for r in table.failed:
            print(f"  failed seed {r.get('seed')}: {r.get('error')}", file=sys.stderr)
    return 0 if not table.failed else 1


def _dask_client(address: str):
    """A ``distributed.Client`` connected to the scheduler at ``address``; ImportError without
    dask.distributed, OSError naming the address if it does not answer within 10 s."""
    try:
        from distributed import Client
    except ImportError:
        raise ImportError("--scheduler needs dask.distributed: pip install 'tissue[dask]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise OSError(
            f"--scheduler {address}: no Dask scheduler answered there ({type(exc).__name__}: {exc})"
        ) from None


def _fail(msg: str) -> int:
    print(f"tissue: error: {msg}", file=sys.stderr)
    return 2


def _check_out(out: Path) -> str | None:
    """Create the output folder now, so an unwritable path fails before any work."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".tissue-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        return f"--out {out} is not a writable folder ({exc.strerror or exc})"
    return None


#: Exit codes of `tissue stretch`: how a run ended (README, docs/robustness.md). A signal ends
#: it with 128 + its number, as a shell reports it: 130 Ctrl-C (SIGINT), 143 SIGTERM, 129 SIGHUP;
#: each after writing the checkpoint and the partial results.
EXIT_DONE, EXIT_STOPPED, EXIT_BAD_INPUT = 0, 1, 2


def run_stretch(args: argparse.Namespace) -> int:
    """`tissue stretch`: returns the exit code (0 ok, 1 stopped early by a solver or topology
    error, partial results written; 2 bad input or --out in use by another run; 128 + the
    signal's number when Ctrl-C, SIGTERM or SIGHUP stopped it: 130, 143, 129)."""
    try:
        snaps = tuple(float(s) for s in args.snapshots.split(",") if s.strip())
    except ValueError:
        return _fail(f"--snapshots must be comma-separated numbers, got {args.snapshots!r}")
    try:
        cfg = StretchConfig(
            length=args.length,
            width=args.width,
            kappa=args.kappa,
            chi=args.chi,
            d_t=args.d_t,
            step=args.step,
            max_stretch=args.max_stretch,
            solver=args.solver,
            tol=args.tol,
            path_tol=args.path_tol,
            rate=args.rate,
            max_iter=args.max_iter,
            dt=args.dt,
            grip=args.grip,
            t1_mode=args.t1_mode,
            t1_rule=args.t1_rule,
            new_length_factor=args.new_length_factor,
            predictor=args.predictor,
            snapshot_stretches=snaps,
            stability=args.stability,
        ).validate()
    except TissueError as exc:
        return _fail(str(exc))
    if args.no_figures and args.figure_format is not None:
        return _fail("--figure-format and --no-figures contradict each other: drop one")
    if not (math.isfinite(args.checkpoint_every) and args.checkpoint_every >= 0):
        return _fail(f"--checkpoint-every must be a number of seconds >= 0, got {args.checkpoint_every}")
    if args.frames_every is not None and not (math.isfinite(args.frames_every) and args.frames_every > 0):
        return _fail(f"--frames-every must be a stretch increment > 0, got {args.frames_every}")
    if (msg := _check_out(args.out)) is not None:
        return _fail(msg)
    try:
        specimen = _specimen(args, cfg)
    except (TissueError, OSError) as exc:
        return _fail(str(exc))
    try:
        with io.folder_lock(args.out):
            return _stretch_in(args, cfg, specimen)
    except TissueError as exc:  # the folder in use, a full disk
        return _fail(str(exc))


def read_cell_parameters(path: Path, n_cells: int) -> dict[str, Any]:
    """The per-cell parameters of a CSV file (a header naming any of area_stiffness, area0,
    kappa, chi, and optionally a ``cell`` column, which must then be 0, 1, ... in order), one
    row per cell. InvalidParameterError names the file and what is wrong."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    names = Tissue.CELL_PARAMETERS
    header = list(rows[0]) if rows else []
    unknown = [h for h in header if h not in (*names, "cell")]
    if unknown or not any(h in names for h in header):
        raise InvalidParameterError(
            f"{path}: the columns must be some of {', '.join(names)} (and cell); got {', '.join(header) or 'none'}"
        )
    if len(rows) != n_cells:
        raise InvalidParameterError(f"{path} has {len(rows)} rows but the specimen has {n_cells} cells")
    if "cell" in header and [r["cell"].strip() for r in rows] != [str(i) for i in range(n_cells)]:
        raise InvalidParameterError(f"{path}: the cell column must be 0, 1, ..., {n_cells - 1} in order")
    out = {}
    for name in (h for h in header if h in names):
        try:
            out[name] = np.array([float(r[name]) for r in rows])
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError(f"{path}: column {name}: {exc}") from None
    return out


def _specimen(args: argparse.Namespace, cfg: StretchConfig) -> Tissue | None:
    """The tissue `tissue stretch` tests: None for the plain strip without per-cell
    parameters (the test builds it), else the specimen with its cells' parameters."""
    if args.specimen == "strip" and args.cell_parameters is None:
        return None
    if args.resume and (args.out / "checkpoint.npz").exists():
        return None  # the checkpoint holds the tissue
    if args.specimen == "dogbone":
        t = specimens.hexagonal_dogbone(
            gauge_length=args.gauge_length,
            gauge_width=args.gauge_width,
            shoulder_width=args.shoulder_width,
            shoulder_length=args.shoulder_length,
            fillet_length=args.fillet_length,
        )
    elif args.specimen == "notch":
        t = specimens.notched_strip(
            length=cfg.length,
            width=cfg.width,
            depth=args.notch_depth,
            notch_width=args.notch_width,
            shape=args.notch_shape,
            position=args.notch_position,
        )
    else:
        t = hexagonal_strip(cfg.length, cfg.width)
    if args.cell_parameters is not None:
        t.set_cell_parameters(**read_cell_parameters(args.cell_parameters, t.n_cells))
    return t


def _stretch_in(args: argparse.Namespace, cfg: StretchConfig, specimen: Tissue | None = None) -> int:
    """`tissue stretch` holding the lock of --out."""
    ckpt = args.out / "checkpoint.npz"
    resume = args.resume and ckpt.exists()
    if args.resume and not resume:
        if (args.out / "summary.json").exists():
            try:
                differ = io.run_folder.config_differences(io.run_folder.load_run_config(args.out), cfg)
            except TissueError as exc:
                return _fail(f"--resume: {exc}")
            if differ:
                return _fail(
                    f"--resume: the run in {args.out} has finished with other parameters: {differ}; "
                    "resume with the same parameters, or drop --resume to start afresh"
                )
            print(
                f"tissue: the run in {args.out} has finished (summary.json, no checkpoint): nothing to resume",
                file=sys.stderr,
            )
            return 0
        print(f"tissue: no checkpoint in {args.out}; starting afresh", file=sys.stderr)
    elif not args.resume and ckpt.exists():
        return _fail(f"{ckpt} holds an unfinished run: add --resume to continue it, or delete the file to start afresh")
    if resume:
        io.run_folder.remove_temporaries(args.out)  # what a kill -9 left half-written
    else:
        io.run_folder.clear_run(args.out)  # one run per folder: nothing of an earlier one stays
    try:
        frames = None if args.frames_every is None else args.out / "frames"
        result = uniaxial_stretch(
            cfg,
            tissue=specimen,
            progress=not args.quiet,
            checkpoint=ckpt,
            checkpoint_every=args.checkpoint_every,
            resume=resume,
            frames=frames,
            frame_every=args.frames_every or 0.02,
        )
    except RunInterrupted as exc:
        result = exc.result
        result.write(args.out)
        name = signal.Signals(exc.signal).name if exc.signal in signal.Signals.__members__.values() else exc.signal
        print(
            f"tissue: interrupted ({name}) at stretch {result.curve['stretch'][-1]:.4f}; partial results in "
            f"{args.out}/, continue with the same command and --resume",
            file=sys.stderr,
        )
        return 128 + int(exc.signal)
    except TissueError as exc:
        return _fail(f"the run stopped: {exc}")
    result.write(args.out)
    # The results are written and final (a stopped run would stop again): nothing to resume,
    # whatever happens to the figures.
    ckpt.unlink(missing_ok=True)
    if not args.no_figures:
        plotting.stretch_figures(result, args.out, args.figure_format or "png")
    if not args.quiet:
        print(format_summary(result.summary))
        print(f"results in {args.out}/")
    if result.summary.get("stopped"):
        # A solver or topology error ended the loading: the partial results are written, but
        # the run did not succeed (exit 1, as for an ensemble with failed samples).
        print(
            f"tissue: error: the run stopped early: {result.summary['stopped']}; partial results in {args.out}/",
            file=sys.stderr,
        )
        return 1
    return 0


#: What the summary table prints for a value the run never reached (a stage it stopped before).
NOT_REACHED = "not reached"


def _cell(value: float, fmt: str, width: int) -> str:
    """``value`` in ``fmt``, or "not reached" for NaN (or a missing value), right-aligned."""
    return f"{value:{fmt}}" if isinstance(value, (int, float)) and math.isfinite(value) else f"{NOT_REACHED:>{width}}"


def format_summary(sm: dict) -> str:
    """The terminal table of a run's summary: simulation, theory and relative difference; a
    value the run never reached (NaN: no T1 yet, no neck, no rupture) reads "not reached"."""
    th, rel = sm.get("theory", {}), sm.get("relative_difference", {})
    lines = [f"{'':>10}  {'simulation':>11}  {'theory':>11}  {'rel. diff':>11}"]
    for key in ("lambda_T", "s_T", "s_star", "lambda_U", "lambda_N"):
        v, t, r = sm.get(key, math.nan), th.get(key, math.nan), rel.get(key, math.nan)
        rel_text = _cell(r, "+11.1%", 11) if math.isfinite(v) else ""
        lines.append(f"{key:>10}  {_cell(v, '11.5f', 11)}  {_cell(t, '11.5f', 11)}  {rel_text}".rstrip())
    lines.append(f"{'failure':>10}  {_cell(sm.get('failure_stretch', math.nan), '11.3f', 11)}   (stretch at rupture)")
    stages = sm.get("stages", {})
    names = ("elastic", "propagation", "stiffening", "failure")
    shown = [f"{k} {stages[k][0]:.3f}-{stages[k][1]:.3f}" if k in stages else f"{k} {NOT_REACHED}" for k in names]
    if not stages:  # no T1 yet: the whole run is the elastic stage
        shown[0] = "elastic throughout (no T1 transition)"
    lines.append("stages: " + ", ".join(shown))
    lines.append(
        f"{sm.get('steps')} steps, {sum(sm.get('event_counts', {}).values())} transitions, {sm.get('wall_seconds', 0):.1f} s wall"
    )
    return "\n".join(lines)


def run_theory(args: argparse.Namespace) -> int:
    """`tissue theory`: print the predictions as JSON; returns the exit code."""
    try:
        pred = theory.necking(args.kappa, args.chi, args.d_t, branch=args.branch)
        if args.plot is not None:  # before printing anything: a bad file name is bad input
            plotting.figure_format(args.plot)
    except ValueError as exc:
        return _fail(str(exc))
    if args.plot is not None and (msg := _check_out(args.plot.parent)) is not None:
        return _fail(msg.replace("--out", "--plot"))
    out = {"kappa": args.kappa, "chi": args.chi, "d_t": args.d_t, "branch": args.branch, **pred.as_dict()}
    print(json.dumps(out, indent=2))
    if args.plot is not None:
        fig = plotting.figure(figsize=(4.5, 3.2))
        plotting.constitutive(args.kappa, args.chi, args.d_t, ax=fig.subplots(), branch=args.branch)
        plotting.save(fig, args.plot)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The `tissue` argument parser with its subcommands."""
    parser = argparse.ArgumentParser(
        prog="tissue",
        description="Vertex-model simulations of epithelial tissue mechanics "
        "(He & Xue, necking of epithelial tissues).",
    )
    parser.add_argument("--version", action="version", version=f"tissue {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, title="commands")
    _stretch_parser(sub)
    _theory_parser(sub)
    _ensemble_parser(sub)
    _animate_parser(sub)
    _export_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `tissue` command; ``argv`` defaults to sys.argv[1:]. No arguments at
    all print the help (exit 0)."""
    parser = build_parser()
    if not (sys.argv[1:] if argv is None else argv):
        parser.print_help()
        return 0
    args = parser.parse_args(argv)
    commands = {
        "stretch": run_stretch,
        "theory": run_theory,
        "ensemble": run_ensemble,
        "animate": run_animate,
        "export": run_export,
    }
    try:
        rc = commands[args.command](args)
        sys.stdout.flush()  # here, where a closed pipe is handled, not at interpreter exit
        return rc
    except BrokenPipeError:
        # The reader went away (`tissue theory | head`): nothing more to say, and nobody to say
        # it to; stdout is pointed at /dev/null so that Python's own flush at exit is quiet too.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except KeyboardInterrupt:  # Ctrl-C outside a run's own handling (imports, set-up)
        print("tissue: interrupted", file=sys.stderr)
        return 130
    except TissueError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"{exc.filename or ''}: {exc.strerror or exc}" if exc.filename else str(exc))
    except Exception as exc:  # a bug: one line, not a traceback (TISSUE_DEBUG=1 shows it)
        if os.environ.get("TISSUE_DEBUG"):
            raise
        return _fail(f"unexpected {type(exc).__name__}: {exc} (a bug in tissue: please report it with the command)")


if __name__ == "__main__":
    sys.exit(main())
