"""The uniaxial tensile test of the paper (Section 3, Figs 2-3).

A hexagonal strip is relaxed to its stress-free state, its two ends are gripped, and the right
grip is moved by ``step * L0`` per loading step (displacement control, L0 the relaxed length;
the paper uses 0.1 %). After each step the tissue is relaxed to equilibrium with T1
transitions (:meth:`tissue.Scene.solve`). The nominal stress is s = F / W0, with F the x-force
the right grip exerts on the tissue and W0 the relaxed tissue's area-equivalent width between
the grip faces (docs/tensile.md, "Nominal stress").

Grips (docs/tensile.md, :func:`grip_vertices`): the boundary vertices within 0.75 cell lengths
of each end, i.e. the outer vertical edge of the end cell of every row of a hexagonal strip.
``grip="slide"`` (the default) holds x only, letting the ends contract laterally (the grip-face
edges that shorten are merged or flipped on the grip line, docs/topology.md); ``grip="clamp"``
holds them in x and y. Sliding grips are the default because their results do not depend on
the strip's size (docs/validation.md, Fig 8); clamped ones start the neck at their corners. A tissue given to the test is gripped as given and relaxed in its grips
(:func:`relax_in_grips`), so that an irregular end is held whole.
"""

from __future__ import annotations

import dataclasses
import datetime
import inspect
import json
import math
import os
import platform
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import io, stability, theory
from ._core import __version__
from ._progress import Progress
from ._tissue import Tissue
from ._validate import check_keywords
from .builders import hexagonal_strip
from .errors import (
    CheckpointError,
    ConvergenceError,
    InvalidParameterError,
    InvalidTissueError,
    RunInterrupted,
    TheoryError,
    TissueError,
)
from .io import checkpoints
from .measure import cell_length, centroids, local_stretch, width_profile
from .params import (
    D_T,
    DEFAULT_RELAX,
    DEFAULT_T1,
    PAPER_CHI,
    PAPER_KAPPA,
    SOLVERS,
    T1_MODES,
    RelaxOptions,
    T1Options,
    VertexModel,
)
from .scene import Scene

#: The transitions counted in t1_count and `rearranged`: grip transitions and four-fold
#: vertices (four_fold, resolve; docs/topology.md) are logged but not counted.
T1_KINDS = ("bulk", "boundary_edge", "boundary_end", "rupture")
GRIPS = ("clamp", "slide")
PREDICTORS = ("secant", "affine", "none")
#: The grips hold the boundary vertices within this many cell lengths of each end (docs/tensile.md).
GRIP_DEPTH = 0.75
#: What W0 is (docs/tensile.md, "Nominal stress"); a checkpoint records it, so that a run is
#: never resumed on another width.
W0_DEFINITION = "area-equivalent width between the grip faces"


@dataclass(frozen=True)
class StretchConfig:
    """Parameters of a tensile test (paper defaults). Lengths in sqrt(A0)."""

    length: float = 30.0
    width: float = 10.0
    kappa: float = PAPER_KAPPA
    chi: float = PAPER_CHI
    d_t: float = D_T
    step: float = 0.001
    max_stretch: float = 3.5
    solver: str = DEFAULT_RELAX.solver
    tol: float = 1e-7
    dt: float | None = None
    max_iter: int = 2_000_000
    grip: str = "slide"
    t1_mode: str = DEFAULT_T1.mode
    new_length_factor: float = DEFAULT_T1.new_length_factor
    predictor: str = "secant"
    snapshot_stretches: tuple[float, ...] = (1.0, 1.3, 1.5, 1.7, 1.9, 2.1)
    #: Record the lowest eigenvalue of the stiffness (the Hessian over the free degrees of
    #: freedom) and the mirror symmetry of its mode after every step (tissue.stability).
    stability: bool = False

    @property
    def model(self) -> VertexModel:
        """The vertex model of Eq (2) with this test's kappa and chi."""
        return VertexModel(self.kappa, self.chi)

    @property
    def relax_options(self) -> RelaxOptions:
        """How every loading step is relaxed."""
        return RelaxOptions(solver=self.solver, tol=self.tol, max_iter=self.max_iter, dt=self.dt)

    @property
    def t1_options(self) -> T1Options:
        """The T1 transitions of the loading steps."""
        return T1Options(d_t=self.d_t, new_length_factor=self.new_length_factor, mode=self.t1_mode)

    def validate(self) -> StretchConfig:
        """Raise InvalidParameterError (one line, naming the option) before any work starts.
        The vertex model, relaxation and T1 settings are checked by the engine, where their
        objects are built; the rest here."""

        def positive(name: str) -> None:
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
                raise InvalidParameterError(f"{name.replace('_', '-')} must be a finite number > 0, got {v!r}")

        for name in ("length", "width", "step"):
            positive(name)
        if self.step >= 0.2:
            raise InvalidParameterError(f"step is the displacement per step as a fraction of L; {self.step} is >= 0.2")
        if not (
            isinstance(self.max_stretch, (int, float))
            and math.isfinite(self.max_stretch)
            and self.max_stretch > 1 + self.step
        ):
            raise InvalidParameterError(f"max-stretch must exceed 1 + step = {1 + self.step}, got {self.max_stretch!r}")
        for name, allowed in (("solver", SOLVERS), ("grip", GRIPS), ("t1_mode", T1_MODES), ("predictor", PREDICTORS)):
            if getattr(self, name) not in allowed:
                raise InvalidParameterError(
                    f"{name.replace('_', '-')} must be one of {', '.join(allowed)}; got {getattr(self, name)!r}"
                )
        if not isinstance(self.max_iter, int) or isinstance(self.max_iter, bool) or self.max_iter < 1:
            raise InvalidParameterError(f"max-iter must be a positive integer, got {self.max_iter!r}")
        if self.length < 2 or self.width < 1:
            raise InvalidParameterError(
                f"the strip must be at least 2 x 1 (sqrt(A0)), got {self.length} x {self.width}"
            )
        if not isinstance(self.stability, bool):
            raise InvalidParameterError(f"stability must be True or False, got {self.stability!r}")
        if any(not math.isfinite(s) or s < 1 for s in self.snapshot_stretches):
            raise InvalidParameterError(f"snapshot stretches must be >= 1, got {self.snapshot_stretches}")
        for build in (lambda: self.model, lambda: self.relax_options, lambda: self.t1_options):
            try:
                build()
            except TypeError as exc:  # a value of the wrong type, e.g. a string for kappa
                raise InvalidParameterError(str(exc)) from None
        return self


#: Columns added to the curve by ``stability=True``: the lowest eigenvalue of the stiffness
#: (K_A A0), the mirror symmetry of its mode about the strip's axis (+1 neck, -1 shear band or
#: bending), and the lowest eigenvalue among the modes that are necks (symmetry > 0.5; NaN if
#: none of the lowest STABILITY_MODES is).
STABILITY_COLUMNS = ("lowest_eigenvalue", "mode_symmetry", "lowest_neck_eigenvalue")
STABILITY_MODES = 6

CURVE_COLUMNS = (
    "step",
    "stretch",
    "stress",
    "energy",
    "t1_count",
    "rearranged_fraction",
    "min_width",
    "mid_width",
    "iterations",
    "transitions",
    "reaction_left",
)


@dataclass
class StretchResult:
    """A finished (or interrupted) tensile test: the curve, the events, snapshots, summary."""

    config: StretchConfig
    curve: dict[str, np.ndarray]
    events: dict[str, np.ndarray]
    snapshots: list[dict[str, Any]]
    summary: dict[str, Any]
    initial: Tissue
    final: Tissue
    rearranged: np.ndarray = field(repr=False)  # (C,) bool: cell changed neighbours

    def __repr__(self) -> str:
        sm, c = self.summary, self.curve
        end = (
            "ruptured"
            if sm.get("ruptured")
            else "interrupted"
            if sm.get("interrupted")
            else "stopped"
            if sm.get("stopped")
            else "not ruptured"
        )
        stages = ", ".join(f"{k} {a:.3f}-{b:.3f}" for k, (a, b) in sm.get("stages", {}).items()) or "none"
        return (
            f"StretchResult({sm.get('n_cells', self.final.n_cells)} cells, {len(c['step']) - 1} steps to stretch "
            f"{c['stretch'][-1]:.3f}, {end};\n"
            f"  lambda_T {sm.get('lambda_T', math.nan):.4f}, s_T {sm.get('s_T', math.nan):.4f}, "
            f"s_star {sm.get('s_star', math.nan):.4f} (K_A A0);\n"
            f"  stages: {stages};\n"
            f"  {len(self.events['step'])} transitions, {len(self.snapshots)} snapshots, "
            f"{sm.get('wall_seconds', math.nan):.1f} s wall)"
        )

    def curve_frame(self) -> Any:
        """The curve as a ``pandas.DataFrame``, one row per loading step (pandas is optional)."""
        import pandas as pd

        return pd.DataFrame({k: np.asarray(v) for k, v in self.curve.items()})

    def events_frame(self) -> Any:
        """The transitions as a ``pandas.DataFrame``, one row per event, ``kind`` categorical."""
        import pandas as pd

        df = pd.DataFrame({k: np.asarray(v) for k, v in self.events.items()})
        df["kind"] = pd.Categorical(
            df["kind"].astype(str), categories=[*T1_KINDS, *sorted(set(df["kind"].astype(str)) - set(T1_KINDS))]
        )
        return df

    def cell_dataset(self) -> Any:
        """The per-cell fields of the snapshots as an ``xarray.Dataset`` over (stretch, cell):
        ``sigma_xx``, ``sigma_xy``, ``sigma_yy`` (K_A A0), ``area`` (A0), ``perimeter``,
        ``x``, ``y`` (centroid, sqrt(A0)) and ``rearranged`` (changed neighbours by then), with
        the ``step`` of each snapshot as a coordinate. xarray is optional. Raises
        InvalidParameterError if the cell count changed between snapshots (cells merged)."""
        import xarray as xr

        if not self.snapshots:
            raise InvalidParameterError("this run has no snapshots (snapshot_stretches=()): no cell fields to gather")
        counts = {s["tissue"].n_cells for s in self.snapshots}
        if len(counts) != 1:
            raise InvalidParameterError(
                f"the snapshots have different cell counts {sorted(counts)}: one cell axis cannot hold them"
            )
        sig = np.stack([s["cell_stress"] for s in self.snapshots])
        cen = np.stack([s["tissue"].centroids() for s in self.snapshots])
        dims = ("stretch", "cell")
        data = {
            "sigma_xx": (dims, sig[:, :, 0, 0]),
            "sigma_xy": (dims, sig[:, :, 0, 1]),
            "sigma_yy": (dims, sig[:, :, 1, 1]),
            "area": (dims, np.stack([s["tissue"].areas() for s in self.snapshots])),
            "perimeter": (dims, np.stack([s["tissue"].perimeters() for s in self.snapshots])),
            "x": (dims, cen[:, :, 0]),
            "y": (dims, cen[:, :, 1]),
            "rearranged": (dims, np.stack([s["rearranged"] for s in self.snapshots])),
        }
        coords = {
            "stretch": [float(s["stretch"]) for s in self.snapshots],
            "cell": np.arange(counts.pop()),
            "step": ("stretch", [int(s["step"]) for s in self.snapshots]),
        }
        units = {
            "sigma_xx": "K_A A0",
            "sigma_xy": "K_A A0",
            "sigma_yy": "K_A A0",
            "area": "A0",
            "perimeter": "sqrt(A0)",
            "x": "sqrt(A0)",
            "y": "sqrt(A0)",
        }
        ds = xr.Dataset(
            data,
            coords=coords,
            attrs={k: v for k, v in dataclasses.asdict(self.config).items() if isinstance(v, (int, float, str))},
        )
        for k, u in units.items():
            ds[k].attrs["units"] = u
        return ds

    def write(self, out: str | Path) -> Path:
        """Write curve.csv, events.csv, summary.json, snapshots/*.npz and the initial and final
        tissues (initial.npz, final.npz) into ``out``, every file atomically; :func:`load_run`
        reads the folder back (the figures: :func:`tissue.plotting.stretch_figures`)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        columns = list(self.curve)
        header = ",".join(columns)
        rows = np.column_stack([self.curve[c] for c in columns])
        io.atomic_write(
            out / "curve.csv", lambda p: np.savetxt(p, rows, delimiter=",", header=header, comments="", fmt="%.10g")
        )
        ev_cols = list(self.events)
        ev_rows = [",".join(str(self.events[c][i]) for c in ev_cols) for i in range(len(self.events["step"]))]
        io.atomic_write(
            out / "events.csv", lambda p: Path(p).write_text("\n".join([",".join(ev_cols), *ev_rows]) + "\n")
        )
        io.atomic_write(
            out / "summary.json",
            lambda p: Path(p).write_text(json.dumps(self.summary, indent=2, default=io.json_default) + "\n"),
        )
        params = dataclasses.asdict(self.config)
        stress_at = dict(zip(self.curve["step"].tolist(), self.curve["stress"].tolist()))
        written = set()
        for snap in self.snapshots:
            path = _save_frame(
                out / "snapshots" / f"stretch_{snap['stretch']:.3f}.npz", snap, stress_at.get(snap["step"]), params
            )
            written.add(path.name)
        for old in (out / "snapshots").glob("stretch_*.npz"):  # an earlier run's, which load_run would mix in
            if old.name not in written:
                old.unlink()
        model = self.config.model
        for name, t, row, rearranged in (
            ("initial", self.initial, 0, np.zeros(self.initial.n_cells, dtype=bool)),
            ("final", self.final, -1, self.rearranged),
        ):
            step = int(self.curve["step"][row])
            frame = {
                "stretch": float(self.curve["stretch"][row]),
                "step": step,
                "tissue": t,
                "cell_stress": t.cell_stress(model),
                "rearranged": rearranged,
            }
            _save_frame(out / f"{name}.npz", frame, stress_at.get(step), params)
        return out


def _save_frame(path: Path, frame: Mapping[str, Any], stress: float | None, params: dict[str, Any]) -> Path:
    """One tissue of a run as a snapshot file: the tissue, its cell stress and rearranged
    cells, and meta ``{"stretch", "step", "stress", "parameters"}`` (docs/formats.md, "A run's
    folder"): the step number and the nominal stress s there, the run's StretchConfig apart."""
    meta = {
        "stretch": float(frame["stretch"]),
        "step": int(frame["step"]),
        "stress": math.nan if stress is None else float(stress),
        "parameters": params,
    }
    return io.save(path, frame["tissue"], cell_stress=frame["cell_stress"], rearranged=frame["rearranged"], meta=meta)


#: Where a run's folder keeps tissues (:func:`load_frames`): the dense frames of ``frames=``
#: (``tissue stretch --frames-every``) and the snapshots at the chosen stretches.
FRAME_SOURCES = ("auto", "frames", "snapshots")
#: Columns of curve.csv and events.csv that hold whole numbers or text (CSV does not say).
_INT_COLUMNS = frozenset(
    {"step", "t1_count", "iterations", "transitions", "vertex_a", "vertex_b", "cell_1", "cell_2", "cell_3", "cell_4"}
)
_TEXT_COLUMNS = frozenset({"kind"})


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    """A CSV file of :meth:`StretchResult.write` as columns: integers, text (``kind``) or floats."""
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines or not lines[0]:
        raise InvalidTissueError(f"{path}: empty, expected a header line")
    names = lines[0].split(",")
    cells = [line.split(",") for line in lines[1:] if line]
    bad = [i + 2 for i, row in enumerate(cells) if len(row) != len(names)]
    if bad:
        raise InvalidTissueError(f"{path}: line {bad[0]} has another number of fields than the header ({len(names)})")
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(names):
        col = [row[j] for row in cells]
        try:
            if name in _TEXT_COLUMNS:
                out[name] = np.array(col, dtype=str) if col else np.array([], dtype=str)
            elif name in _INT_COLUMNS:
                out[name] = np.array([int(float(v)) for v in col], dtype=np.int64)
            else:
                out[name] = np.array([float(v) for v in col], dtype=np.float64)
        except ValueError as exc:
            raise InvalidTissueError(f"{path}: column {name!r} holds a value that is not a number ({exc})") from None
    return out


def _config_of(params: Mapping[str, Any]) -> StretchConfig:
    """The StretchConfig a run recorded (summary.json "parameters" or a frame's meta); fields
    added since the file was written take their defaults, unknown ones are ignored."""
    known = {f.name for f in dataclasses.fields(StretchConfig)}
    kw = {k: v for k, v in params.items() if k in known}
    if "snapshot_stretches" in kw:
        kw["snapshot_stretches"] = tuple(kw["snapshot_stretches"])
    return StretchConfig(**kw)


def _rearranged_until(events: Mapping[str, np.ndarray], step: int, n_cells: int) -> np.ndarray:
    """The cells a T1-kind transition involved up to ``step`` (how the run marks them)."""
    out = np.zeros(n_cells, dtype=bool)
    if not len(events.get("step", ())):
        return out
    sel = (events["step"] <= step) & np.isin(events["kind"], T1_KINDS)
    cells = np.concatenate([events[f"cell_{i}"][sel] for i in range(1, 5)])
    out[cells[(cells >= 0) & (cells < n_cells)]] = True
    return out


def _read_frame(path: Path, run_dir: Path, cache: dict[str, Any]) -> dict[str, Any]:
    """One frame or snapshot file as a frame dict. Snapshots written before the step number,
    the rearranged cells and the parameters were stored apart (meta["step"] was the loading
    increment) get them from the run's summary.json and events.csv."""
    t, extra = io.load_snapshot(path)
    meta = extra.get("meta", {})
    if "stretch" not in meta:
        raise InvalidTissueError(f"{path}: not a frame of a tensile run (its meta has no 'stretch')")
    stretch = float(meta["stretch"])
    step = meta.get("step")
    if isinstance(meta.get("parameters"), Mapping):
        cfg = _config_of(meta["parameters"])
    else:  # the old flat layout, whose "step" was the loading increment
        if "config" not in cache:
            cache["config"] = load_run_config(run_dir)
        cfg = cache["config"]
        step = round((stretch - 1.0) / cfg.step)
    if isinstance(step, bool) or not isinstance(step, int):
        raise InvalidTissueError(f"{path}: meta step must be an integer step number, got {step!r}")
    rearranged = extra.get("rearranged")
    if rearranged is None:
        if "events" not in cache:
            cache["events"] = _read_csv(run_dir / "events.csv")
        rearranged = _rearranged_until(cache["events"], step, t.n_cells)
    cell_stress = extra.get("cell_stress")
    if cell_stress is None:
        cell_stress = t.cell_stress(cfg.model)
    return {
        "stretch": stretch,
        "step": step,
        "tissue": t,
        "cell_stress": cell_stress,
        "rearranged": rearranged,
        "stress": float(meta.get("stress", math.nan)),
    }


def load_run_config(run_dir: str | Path) -> StretchConfig:
    """The StretchConfig of the run in ``run_dir`` (its summary.json)."""
    path = Path(run_dir) / "summary.json"
    if not path.is_file():
        raise InvalidParameterError(f"{run_dir} is not the folder of a finished tensile run: it has no summary.json")
    try:
        return _config_of(json.loads(path.read_text(encoding="utf-8"))["parameters"])
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidTissueError(f"{path}: no readable 'parameters' ({type(exc).__name__}: {exc})") from None


def load_frames(run_dir: str | Path, source: str = "auto") -> list[dict[str, Any]]:
    """The tissues a tensile run saved, as frame dicts (``stretch``, ``step``, ``tissue``,
    ``cell_stress``, ``rearranged``, ``stress`` = the nominal stress s there, NaN if not
    recorded), in step order: ``source="frames"`` the dense frames in ``run_dir/frames``
    (``frames=`` of :func:`uniaxial_stretch`, ``tissue stretch --frames-every``; also while the
    run is still going), ``"snapshots"`` those in ``run_dir/snapshots``, ``"auto"`` the frames if
    there are any, else the snapshots. A list of frames for :func:`tissue.io.export_vtk`,
    :func:`tissue.io.write_trajectory` and :func:`tissue.plotting.animate`."""
    run_dir = Path(run_dir)
    if source not in FRAME_SOURCES:
        raise InvalidParameterError(f"source must be one of {', '.join(FRAME_SOURCES)}; got {source!r}")
    if not run_dir.is_dir():
        raise InvalidParameterError(f"{run_dir} is not a folder (expected the --out folder of a tensile run)")
    if source == "auto":
        source = "frames" if any((run_dir / "frames").glob("*.npz")) else "snapshots"
    files = sorted((run_dir / source).glob("*.npz"))
    cache: dict[str, Any] = {}
    frames = [_read_frame(f, run_dir, cache) for f in files]
    return sorted(frames, key=lambda fr: (fr["step"], fr["stretch"]))


def load_run(run_dir: str | Path) -> StretchResult:
    """The :class:`StretchResult` of a run written by :meth:`StretchResult.write` (``tissue
    stretch --out run_dir``): curve (to the 10 significant digits of curve.csv), events,
    summary, configuration, snapshots with their stress and rearranged cells, and the initial
    and final tissues. Folders written before initial.npz and final.npz existed take them from
    the first and last snapshot. The figures of the run follow from it
    (:func:`tissue.plotting.stretch_figures`)."""
    run_dir = Path(run_dir)
    cfg = load_run_config(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    for name in ("curve.csv", "events.csv"):
        if not (run_dir / name).is_file():
            raise InvalidParameterError(f"{run_dir} is not the folder of a finished tensile run: it has no {name}")
    curve, events = _read_csv(run_dir / "curve.csv"), _read_csv(run_dir / "events.csv")
    snapshots = load_frames(run_dir, "snapshots")
    ends = []
    for name, fallback in (("initial", 0), ("final", -1)):
        path = run_dir / f"{name}.npz"
        if path.is_file():
            ends.append(_read_frame(path, run_dir, {}))
        elif snapshots:
            ends.append(snapshots[fallback])
        else:
            raise InvalidParameterError(f"{run_dir} has neither {name}.npz nor snapshots: no tissue to load")
    initial, final = ends
    return StretchResult(
        cfg,
        curve,
        events,
        snapshots,
        summary,
        initial["tissue"],
        final["tissue"],
        _rearranged_until(events, int(curve["step"][-1]), final["tissue"].n_cells),
    )


def uniaxial_stretch(
    config: StretchConfig | None = None,
    *,
    tissue: Tissue | None = None,
    progress: bool | Callable[[dict], None] = False,
    checkpoint: str | Path | None = None,
    checkpoint_every: float = 60.0,
    resume: bool = False,
    frames: str | Path | None = None,
    frame_every: float = 0.02,
    **overrides: Any,
) -> StretchResult:
    """Run the tensile test. Keyword overrides replace fields of ``config`` (paper defaults).

    ``tissue`` replaces the default hexagonal strip (e.g. a strip with a defect pair, or a
    Voronoi tissue); it is copied, gripped as given (:func:`grip_vertices`) and relaxed in its
    grips (:func:`relax_in_grips`: ends held in x, the right grip unloaded), so that its ends
    stay as they were built. ``length`` and ``width`` are then ignored.

    ``progress=True`` shows a progress bar (tqdm.auto: a widget in a notebook, a bar on a
    terminal) or, when stderr is not a terminal (a batch job's log), one line every 5 % of the
    steps; a callable is called with each step's record instead. Ctrl-C stops the run early
    with :class:`tissue.errors.RunInterrupted` (a KeyboardInterrupt, so a loop over runs stops
    too) whose ``result`` is what was computed so far (``summary["interrupted"]`` is True). A
    solver or topology error during loading stops the run and returns what was computed
    (``summary["stopped"]`` says which, at what step).

    ``checkpoint`` names a file (``.npz``) that receives the run's exact state at least every
    ``checkpoint_every`` seconds of wall time (0: after every step), on Ctrl-C and at the end.
    With ``resume=True`` the run continues from that file and gives bit for bit the results
    of an uninterrupted run (docs/robustness.md); the configuration must be the one the
    checkpoint was written with.

    ``frames`` names a folder that receives a frame (a snapshot file, :func:`load_frames`) every
    ``frame_every`` of stretch (rounded to a whole number of loading steps), at the start and
    at the last step, each written as soon as its step is solved: the frames of a movie
    (:func:`tissue.plotting.animate`) or of a ParaView time series, kept on disk if the run is
    interrupted. Frames are named by step (``step_000040.npz``), so a resumed run rewrites the
    same files with the same bytes. They do not change what the run computes.
    """
    named = [name for name in inspect.signature(uniaxial_stretch).parameters if name != "overrides"]
    check_keywords("uniaxial_stretch()", overrides, [f.name for f in dataclasses.fields(StretchConfig)] + named)
    cfg = dataclasses.replace(config or StretchConfig(), **overrides).validate()
    if tissue is not None:
        _check_strip(tissue)
    if not (isinstance(checkpoint_every, (int, float)) and math.isfinite(checkpoint_every) and checkpoint_every >= 0):
        raise InvalidParameterError(f"checkpoint_every must be a number of seconds >= 0, got {checkpoint_every!r}")
    frame_steps = _frame_steps(frame_every, cfg.step) if frames is not None else 0
    if resume:
        if checkpoint is None:
            raise InvalidParameterError("resume=True needs checkpoint=<the file to resume from>")
        if tissue is not None:
            raise InvalidParameterError("resume=True takes the tissue from the checkpoint; do not also pass tissue=")
        run = _Run.load(checkpoint, cfg)
    else:
        run = _Run.start(cfg, tissue)
    writer = None if frames is None else _FrameWriter(Path(frames), frame_steps, cfg, fresh=not resume)
    result = run.go(progress, None if checkpoint is None else Path(checkpoint), float(checkpoint_every), writer)
    if result.summary["interrupted"]:
        raise RunInterrupted(f"tensile test interrupted at stretch {result.curve['stretch'][-1]:.4f}", result)
    return result


def _check_strip(tissue: Any) -> None:
    """Refuse a tissue the tensile test cannot grip: not a Tissue, periodic (no ends), or in
    several pieces (the grips would not be joined, and no rupture could ever be seen)."""
    if not isinstance(tissue, Tissue):
        raise InvalidParameterError(f"tissue must be a tissue.Tissue, got {type(tissue).__name__}")
    if tissue.periodic_box() is not None:
        raise InvalidParameterError(
            "tissue is periodic: the strip test needs free ends to grip "
            "(use tissue.periodic_uniaxial for a periodic box)"
        )
    pieces, _ = tissue.topology()
    if pieces != 1:
        raise InvalidParameterError(f"tissue is in {pieces} pieces: the tensile test needs one piece joining its grips")


def _frame_steps(frame_every: Any, step: float) -> int:
    """Loading steps between two frames: ``frame_every`` (a stretch) in whole steps, at least 1."""
    if (
        isinstance(frame_every, bool)
        or not isinstance(frame_every, (int, float))
        or not math.isfinite(frame_every)
        or frame_every <= 0
    ):
        raise InvalidParameterError(f"frame-every must be a stretch increment > 0, got {frame_every!r}")
    return max(1, round(frame_every / step))


class _FrameWriter:
    """Writes a run's frames into a folder as the run goes (:func:`uniaxial_stretch`, ``frames=``)."""

    def __init__(self, folder: Path, every: int, cfg: StretchConfig, fresh: bool):
        self.folder, self.every, self.cfg = folder, every, cfg
        self.params = dataclasses.asdict(cfg)
        self.written = -1  # the step of the last frame written
        folder.mkdir(parents=True, exist_ok=True)
        if fresh:  # an earlier run's frames would mix with this one's
            for old in folder.glob("step_*.npz"):
                old.unlink()

    def write(self, run: _Run, last: bool = False) -> None:
        """The frame of the run's last completed step, if a frame falls on it (or ``last``)."""
        if (run.step % self.every and not last) or run.step == self.written:
            return
        self.written = run.step
        t = run.t
        frame = {
            "stretch": run.rows["stretch"][-1],
            "step": run.step,
            "tissue": t,
            "cell_stress": t.cell_stress(self.cfg.model),
            "rearranged": run.rearranged,
        }
        _save_frame(self.folder / f"step_{run.step:06d}.npz", frame, run.rows["stress"][-1], self.params)


def grip_vertices(t: Tissue) -> tuple[np.ndarray, np.ndarray]:
    """(left, right): the vertices the grips of :func:`uniaxial_stretch` hold, the boundary
    vertices within :data:`GRIP_DEPTH` cell lengths (:func:`tissue.measure.cell_length`) of each
    end. On a hexagonal strip, the outer vertical edge of the end cell of every row. A grip
    holds the end face: an interior vertex near the end, held, would pin an edge that cannot
    be transformed when it shortens (docs/tensile.md, "Grips for any end")."""
    x = t.vertices[:, 0]
    depth = GRIP_DEPTH * cell_length(t)
    boundary = t.boundary_vertices()
    return (np.flatnonzero(boundary & (x < x.min() + depth)), np.flatnonzero(boundary & (x > x.max() - depth)))


#: Secant steps :func:`relax_in_grips` may take to unload the right grip.
MAX_GRIP_STEPS = 30


def relax_in_grips(
    t: Tissue,
    model: VertexModel,
    left: np.ndarray,
    right: np.ndarray,
    options: RelaxOptions,
    t1: T1Options | None = None,
) -> Scene:
    """Relax ``t`` in place in its grips: the vertices ``left`` and ``right`` held in x (free in
    y, as sliding grips) and the right grip moved rigidly until it carries no x-force. This is
    the stress-free state of a tissue whose ends stay where they are: straight ends stay
    straight, where relaxing free would round an irregular end off and leave a grip holding part
    of it (docs/tensile.md, "Grips"). With ``t1`` the relaxation makes transitions (grip-face
    edges merge or flip on the grip lines, docs/topology.md). Returns the scene, its groups
    "left" and "right" held in x.

    The right grip's x-force is brought below ``options.tol`` times the vertex count (the
    accuracy of a grip force: each free vertex keeps up to ``tol``) by secant steps on the grip's
    displacement; ConvergenceError after :data:`MAX_GRIP_STEPS`."""
    scene = Scene(t, model, relax=options, t1=t1 if t1 is not None else False)
    for name, group in (("left", left), ("right", right)):
        scene.set_group(name, group)
        scene.fix_group(name, True, False)
    scene.solve()
    bound = options.tol * t.n_vertices
    f0 = float(scene.reaction("right")[0])
    # A first step of 1e-3 L0 against the force, then secant steps on (u, F(u)).
    u0, u1 = 0.0, -math.copysign(1e-3 * float(np.ptp(t.vertices[:, 0])), f0)
    f1 = f0
    for _ in range(MAX_GRIP_STEPS):
        if abs(f1) < bound:
            return scene
        _stretch_to_grip(scene, t, u1 - u0)
        scene.solve()
        f1 = float(scene.reaction("right")[0])
        if f1 == f0:
            break
        u0, u1, f0 = u1, u1 - f1 * (u1 - u0) / (f1 - f0), f1
    if abs(f1) < bound:
        return scene
    raise ConvergenceError(
        f"relaxing in the grips: the right grip still carries an x-force of {f1:.3g} "
        f"(bound {bound:.3g}) after {MAX_GRIP_STEPS} secant steps"
    )


def _stretch_to_grip(scene: Scene, t: Tissue, du: float) -> None:
    """Move the right grip by ``du`` in x and the free vertices affinely with it (about the
    left end), so that no thin cell next to the grip is inverted by the move."""
    x = t.vertices
    left, right = scene.group("left"), scene.group("right")  # current indices: merges renumber
    x_left, x_right = float(x[left, 0].mean()), float(x[right, 0].mean())
    free = np.ones(len(x), dtype=bool)
    free[left] = free[right] = False
    x[free, 0] = x_left + (x[free, 0] - x_left) * (1.0 + du / (x_right - x_left))
    t.vertices = x
    scene.move_group("right", du)


def grip_coverage(t: Tissue) -> tuple[float, float]:
    """(left, right): the fraction of each end's width that the grips of
    :func:`uniaxial_stretch` (vertices within GRIP_DEPTH cell lengths of the end) hold: the
    y-span of the gripped vertices over the y-span of the tissue within two cell lengths of that
    end. Over 0.9 for a hexagonal strip (1 and 0.94 for L = 30, W = 10)."""
    v = t.vertices
    lc = cell_length(t)
    out = []
    for x, grip in zip((v[:, 0], -v[:, 0]), grip_vertices(t)):
        near = x < x.min() + 2 * lc
        span = float(np.ptp(v[near, 1]))
        out.append(float(np.ptp(v[grip, 1])) / span if span > 0 else math.nan)
    return out[0], out[1]


class _Run:
    """One tensile test between loading steps: the tissue and scene, the measurements so far,
    and the loop's own state. Everything here is what a checkpoint holds."""

    cfg: StretchConfig
    t: Tissue
    scene: Scene
    initial: Tissue
    geometry: dict[str, Any]  # x_min, L0, W0, cell_length, n_bins
    x0: np.ndarray  # (C, 2) initial centroids
    interior: np.ndarray  # (C,) bool: cells away from the grips
    rearranged: np.ndarray  # (C,) bool: cell changed neighbours
    n_events: int  # events of the scene's log already counted
    t1_total: int  # T1-kind transitions so far
    ruptures: int  # rupture transitions so far
    rows: dict[str, list]
    snapshots: list[dict[str, Any]]
    pending: list[float]  # snapshot stretches still to come
    step: int  # last completed loading step
    x_prev: np.ndarray | None  # converged positions one step back, while the topology is unchanged
    ruptured: bool  # the grips came apart at the last completed step
    elapsed: float  # wall seconds spent before this process took over
    resumed_at: list[int]
    _states: dict[int, bytes]  # id of a tissue that never changes -> its saved state

    @classmethod
    def start(cls, cfg: StretchConfig, tissue: Tissue | None) -> _Run:
        self = cls()
        self.cfg = cfg
        t = hexagonal_strip(cfg.length, cfg.width) if tissue is None else tissue.copy()
        wall0 = time.perf_counter()
        relax = RelaxOptions(solver=cfg.solver, tol=cfg.tol, max_iter=cfg.max_iter)
        if tissue is None:
            # The built strip's unit hexagons relax free to their stress-free size; its ends,
            # two columns of vertices, stay flat (to 2e-4).
            t.relax(cfg.model, options=relax)
            left, right = grip_vertices(t)
        else:
            # Any other tissue is gripped as it is given and relaxed in its grips: relaxed free,
            # an irregular end would round off and a grip hold only part of it (docs/tensile.md).
            # With the run's transitions: holding a given tissue's end vertices can shorten an
            # edge to zero (N = 1000, L/W = 1, seed 1), and a relaxation without T1s never
            # converges then. Grip transitions change who is gripped: the groups come back.
            left, right = grip_vertices(t)
            held = relax_in_grips(t, cfg.model, left, right, relax, t1=cfg.t1_options)
            left, right = held.group("left"), held.group("right")
        self.t, self.initial = t, t.copy()
        x = t.vertices
        x_min, x_max = float(x[:, 0].min()), float(x[:, 0].max())
        # W0 of the nominal stress: the area-equivalent width between the grip faces (each the
        # mean x of its grip's boundary vertices), rows x row spacing to 0.1 % on a hexagonal
        # strip, area / L0 to 0.4 % on a straight-ended disordered one; Eq 17's width (measured:
        # docs/tensile.md, "Nominal stress").
        on_boundary = t.boundary_vertices()
        face = [float(x[g[on_boundary[g]], 0].mean()) for g in (left, right)]
        L0, W0 = x_max - x_min, float(t.areas().sum()) / (face[1] - face[0])
        lc = cell_length(t)
        self.geometry = {
            "x_min": x_min,
            "L0": L0,
            "W0": W0,
            "W0_definition": W0_DEFINITION,
            "cell_length": lc,
            "n_bins": max(4, round(L0 / lc)),
        }
        self.scene = Scene(t, cfg.model, relax=cfg.relax_options, t1=cfg.t1_options)
        self.scene.set_group("left", left)
        self.scene.set_group("right", right)
        hold_y = cfg.grip == "clamp"
        self.scene.fix_group("left", True, hold_y)
        self.scene.fix_group("right", True, hold_y)
        self.x0 = centroids(t)
        self.interior = (self.x0[:, 0] > x_min + 2 * lc) & (self.x0[:, 0] < x_max - 2 * lc)
        self.rearranged = np.zeros(t.n_cells, dtype=bool)
        self.n_events, self.t1_total, self.ruptures = 0, 0, 0
        self.rows = {c: [] for c in _columns(cfg)}
        self.snapshots, self.pending = [], sorted(set(cfg.snapshot_stretches))
        self.step, self.x_prev = 0, None
        self.ruptured = False
        self.resumed_at = []
        self._states = {}
        self._record(0, 1.0, {"iterations": 0, "transitions": 0})
        self.elapsed = time.perf_counter() - wall0
        return self

    # -- the loading loop ------------------------------------------------------------------

    @property
    def n_steps(self) -> int:
        return int(math.ceil((self.cfg.max_stretch - 1) / self.cfg.step - 1e-9))

    @property
    def finished(self) -> bool:
        return self.ruptured or self.step >= self.n_steps

    def _advance(self) -> dict:
        """Loading step ``self.step + 1``: predict, move the grip, solve, record."""
        cfg, t, scene = self.cfg, self.t, self.scene
        step = self.step + 1
        stretch = 1.0 + step * cfg.step
        x_now = t.vertices
        if cfg.predictor == "secant" and self.x_prev is not None:
            # Linear extrapolation of the last two equilibria (grips included: they move
            # by exactly du per step).
            t.vertices = 2 * x_now - self.x_prev
        else:
            if cfg.predictor in ("affine", "secant"):
                _affine_predict(scene, t, self.geometry["x_min"], 1.0 + (step - 1) * cfg.step, stretch)
            scene.move_group("right", cfg.step * self.geometry["L0"])
        rep = scene.solve(step, stretch)  # also refuses a folded equilibrium (NumericalError)
        self.x_prev = x_now if rep["transitions"] == 0 else None
        rec = self._record(step, stretch, rep)
        self.step = step
        self.ruptured = bool(rep["transitions"]) and self.ruptures > 0 and not scene.connected("left", "right")
        return rec

    def _record(self, step: int, stretch: float, rep: dict) -> dict:
        t, scene, g = self.t, self.scene, self.geometry
        f_right = scene.reaction("right")
        f_left = scene.reaction("left")
        # Only the events of this step: the bookkeeping stays O(new events) per step.
        ev = scene.events(start=self.n_events)
        self.n_events += len(ev["step"])
        kinds = np.isin(ev["kind"], T1_KINDS)
        self.t1_total += int(kinds.sum())
        self.ruptures += int(np.count_nonzero(ev["kind"] == "rupture"))
        involved = np.concatenate([ev[f"cell_{i}"][kinds] for i in range(1, 5)])
        self.rearranged[involved[involved >= 0]] = True
        _, w = width_profile(t, g["x_min"], g["x_min"] + g["L0"] * stretch, g["n_bins"])
        inner = w[1:-1] if len(w) > 2 else w
        interior = self.interior
        rec = {
            "step": step,
            "stretch": stretch,
            "stress": f_right[0] / g["W0"],
            "energy": scene.energy(),
            "t1_count": self.t1_total,
            "rearranged_fraction": float(self.rearranged[interior].mean()) if interior.any() else 0.0,
            "min_width": float(inner.min()),
            "mid_width": float(w[len(w) // 2]),
            "iterations": rep["iterations"],
            "transitions": rep["transitions"],
            "reaction_left": f_left[0] / g["W0"],
        }
        if self.cfg.stability:
            rec.update(_stability_record(t, scene, self.cfg))
        for c in self.rows:
            self.rows[c].append(rec[c])
        while self.pending and stretch >= self.pending[0] - 1e-9:
            self.pending.pop(0)
            self.snapshots.append(
                {
                    "stretch": stretch,
                    "step": step,
                    "tissue": t.copy(),
                    "cell_stress": t.cell_stress(self.cfg.model),
                    "rearranged": self.rearranged.copy(),
                }
            )
        return rec

    def go(
        self,
        progress: bool | Callable[[dict], None],
        checkpoint: Path | None,
        every: float,
        frames: _FrameWriter | None = None,
    ) -> StretchResult:
        """Load step by step to rupture or max_stretch; Ctrl-C or a solver error stops early
        with everything computed so far, rolled back to the last completed step."""
        wall0 = time.perf_counter()
        bar = None
        if progress is True and not self.finished:
            bar = Progress(self.n_steps, initial=self.step, unit="step", desc="stretch")
        clean = self._clean_state()
        last_save = time.monotonic()
        interrupted, stopped = False, None
        try:
            if frames is not None:
                frames.write(self)  # step 0, or the step a resumed run starts from
            while not self.finished:
                rec = self._advance()
                clean = self._clean_state()
                if frames is not None:
                    frames.write(self)
                if bar is not None:
                    bar.update(1, stretch=f"{rec['stretch']:.3f}", s=f"{rec['stress']:.4f}", T1=rec["t1_count"])
                elif callable(progress):
                    progress(rec)
                if checkpoint is not None and time.monotonic() - last_save >= every:
                    self._save(checkpoint, clean, wall0)
                    last_save = time.monotonic()
        except KeyboardInterrupt:
            interrupted = True
        except TissueError as exc:
            # Keep everything computed so far; the caller sees why the run stopped.
            step, stretch = self.step + 1, 1.0 + (self.step + 1) * self.cfg.step
            stopped = f"{type(exc).__name__} at step {step} (stretch {stretch:.4f}): {exc}"
        finally:
            if bar is not None:
                bar.close()
        if interrupted or stopped:
            self._restore(clean)  # the interrupted step left the tissue half-solved
        if frames is not None and not interrupted:
            frames.write(self, last=True)  # the run ends here: its last step is a frame
        if checkpoint is not None:
            self._save(checkpoint, clean, wall0)
        return self._result(interrupted, stopped, self.elapsed + time.perf_counter() - wall0)

    # -- checkpoints -----------------------------------------------------------------------

    def _clean_state(self) -> dict[str, Any]:
        """What to roll back to if the next step is interrupted: the engine's exact state and
        the lengths of everything the loop appends to."""
        return {
            "tissue": self.t.to_state(),
            "scene": self.scene.to_state(),
            "n_rows": len(self.rows["step"]),
            "n_snapshots": len(self.snapshots),
            "pending": list(self.pending),
            "rearranged": self.rearranged.copy(),
            "step": self.step,
            "x_prev": self.x_prev,
            "ruptured": self.ruptured,
            "n_events": self.n_events,
            "t1_total": self.t1_total,
            "ruptures": self.ruptures,
        }

    def _restore(self, clean: dict[str, Any]) -> None:
        self.t = Tissue.from_state(clean["tissue"])
        self.scene = Scene.from_state(clean["scene"], self.t)
        for c in self.rows:
            del self.rows[c][clean["n_rows"] :]
        del self.snapshots[clean["n_snapshots"] :]
        self.pending, self.rearranged = list(clean["pending"]), clean["rearranged"].copy()
        self.step, self.x_prev, self.ruptured = clean["step"], clean["x_prev"], clean["ruptured"]
        self.n_events, self.t1_total, self.ruptures = clean["n_events"], clean["t1_total"], clean["ruptures"]

    def _save(self, path: Path, clean: dict[str, Any], wall0: float) -> None:
        n, k = clean["n_rows"], clean["n_snapshots"]
        meta = {
            "config": dataclasses.asdict(self.cfg),
            "geometry": self.geometry,
            "step": clean["step"],
            "pending": clean["pending"],
            "ruptured": clean["ruptured"],
            "resumed_at": self.resumed_at,
            "elapsed": self.elapsed + time.perf_counter() - wall0,
            "snapshots": [{"stretch": sn["stretch"], "step": sn["step"]} for sn in self.snapshots[:k]],
        }
        arrays: dict[str, np.ndarray] = {"x0": self.x0, "interior": self.interior, "rearranged": clean["rearranged"]}
        arrays.update({f"curve:{c}": np.asarray(self.rows[c][:n]) for c in self.rows})
        if clean["x_prev"] is not None:
            arrays["x_prev"] = clean["x_prev"]
        blobs = {"tissue": clean["tissue"], "scene": clean["scene"], "initial": self._frozen_state(self.initial)}
        for i, sn in enumerate(self.snapshots[:k]):
            arrays[f"snapshot{i}:cell_stress"] = sn["cell_stress"]
            arrays[f"snapshot{i}:rearranged"] = sn["rearranged"]
            blobs[f"snapshot{i}"] = self._frozen_state(sn["tissue"])
        checkpoints.write(path, "stretch", meta, arrays, blobs)

    def _frozen_state(self, t: Tissue) -> bytes:
        """The saved state of a tissue that never changes again (the initial one, snapshots):
        serialized once, not at every checkpoint."""
        if id(t) not in self._states:
            self._states[id(t)] = t.to_state()
        return self._states[id(t)]

    @classmethod
    def load(cls, path: str | Path, cfg: StretchConfig) -> _Run:
        meta, arrays, blobs = checkpoints.read(path, "stretch")
        # Fields added to StretchConfig since a checkpoint was written take their defaults.
        defaults = dataclasses.asdict(StretchConfig())
        saved = {**defaults, **meta["config"], "snapshot_stretches": tuple(meta["config"]["snapshot_stretches"])}
        asked = dataclasses.asdict(cfg)
        differ = [
            f"{k.replace('_', '-')} {saved.get(k)!r} (asked {v!r})" for k, v in asked.items() if saved.get(k) != v
        ]
        if differ:
            raise CheckpointError(
                f"{path} was written by a run with other parameters: {'; '.join(differ)}; "
                "resume with the same parameters or start afresh"
            )
        if meta.get("geometry", {}).get("W0_definition") != W0_DEFINITION:
            raise CheckpointError(
                f"{path} was written before W0 became the {W0_DEFINITION} (its stresses are "
                "on the y-extent); start afresh"
            )
        self = cls()
        self.cfg = cfg
        self._states = {}
        try:
            self.t = Tissue.from_state(blobs["tissue"])
            self.scene = Scene.from_state(blobs["scene"], self.t)
            self.initial = Tissue.from_state(blobs["initial"])
            self.geometry = meta["geometry"]
            self.x0, self.interior, self.rearranged = arrays["x0"], arrays["interior"], arrays["rearranged"].copy()
            self.rows = {c: arrays[f"curve:{c}"].tolist() for c in _columns(cfg)}
            self.snapshots = [
                {
                    "stretch": sn["stretch"],
                    "step": sn["step"],
                    "tissue": Tissue.from_state(blobs[f"snapshot{i}"]),
                    "cell_stress": arrays[f"snapshot{i}:cell_stress"],
                    "rearranged": arrays[f"snapshot{i}:rearranged"],
                }
                for i, sn in enumerate(meta["snapshots"])
            ]
            self.pending, self.step, self.ruptured = list(meta["pending"]), int(meta["step"]), bool(meta["ruptured"])
            self.x_prev = arrays.get("x_prev")
            self.n_events, self.t1_total = self.scene.n_events, int(self.rows["t1_count"][-1])
            self.ruptures = self.scene.event_counts().get("rupture", 0)
            self.elapsed, self.resumed_at = float(meta["elapsed"]), [*meta["resumed_at"], int(meta["step"])]
        except (KeyError, TypeError, ValueError, TissueError) as exc:
            raise CheckpointError(f"{path}: damaged run state ({type(exc).__name__}: {exc})") from None
        if len(self.rows["step"]) != self.step + 1 or len(self.rearranged) != self.t.n_cells:
            raise CheckpointError(f"{path}: damaged run state (curve and step disagree)")
        return self

    # -- the result ------------------------------------------------------------------------

    def _result(self, interrupted: bool, stopped: str | None, wall: float) -> StretchResult:
        cfg, g = self.cfg, self.geometry
        curve = {c: np.asarray(v) for c, v in self.rows.items()}
        summary = analyse(curve)
        summary.update(
            failure_stretch=1.0 + self.step * cfg.step if self.ruptured else float("nan"),
            ruptured=self.ruptured,
            interrupted=interrupted,
            stopped=stopped,
            wall_seconds=wall,
            steps=int(curve["step"][-1]),
            n_cells=self.t.n_cells,
            initial_length=float(g["L0"]),
            initial_width=float(g["W0"]),
            event_counts=self.scene.event_counts(),
            parameters=dataclasses.asdict(cfg),
        )
        if self.resumed_at:
            summary["resumed_at_steps"] = list(self.resumed_at)
        summary["provenance"] = provenance()
        _add_region_stretches(summary, self.snapshots, self.x0, self.interior, curve)
        if cfg.stability:
            summary["stability"] = _stability_summary(curve)
        _add_theory(summary, cfg)
        events = {
            ("stretch" if k == "load" else k): v for k, v in self.scene.events().items()
        }  # the load is the stretch
        return StretchResult(cfg, curve, events, self.snapshots, summary, self.initial, self.t, self.rearranged)


def provenance() -> dict[str, Any]:
    """Where a result comes from: the package version, the command line, the date (UTC, ISO
    8601), the threads of the engine's pool (RAYON_NUM_THREADS, else the cores this process may
    use) and the machine. Results do not depend on the thread count; it is there to read timings."""
    env = os.environ.get("RAYON_NUM_THREADS", "")
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "tissue_version": __version__,
        "command": list(sys.argv),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "threads": int(env) if env.isdigit() and int(env) > 0 else usable,
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def _columns(cfg: StretchConfig) -> tuple[str, ...]:
    """The curve's columns for this configuration."""
    return CURVE_COLUMNS + (STABILITY_COLUMNS if cfg.stability else ())


def _stability_record(t: Tissue, scene: Scene, cfg: StretchConfig) -> dict[str, float]:
    """The lowest eigenvalue of the stiffness over the free degrees of freedom (the grips' held
    components left out) and the mirror symmetry of its mode."""
    fixed = np.zeros((t.n_vertices, 2), dtype=bool)
    for grip in ("left", "right"):
        idx = scene.group(grip)
        fixed[idx, 0] = True
        fixed[idx, 1] = cfg.grip == "clamp"
    try:
        modes = stability.lowest_modes(t, cfg.model, fixed=fixed, k=STABILITY_MODES)
    except ConvergenceError:  # a diagnostic: its failure must not stop the test
        return dict.fromkeys(STABILITY_COLUMNS, math.nan)
    partners = stability.mirror_partners(t)
    sym = [stability.mirror_symmetry(t, u, partners=partners) for u in modes.vectors]
    neck = [w for w, m in zip(modes.values, sym) if stability.mode_kind(m) == "symmetric"]
    return {
        "lowest_eigenvalue": modes.lowest,
        "mode_symmetry": sym[0],
        "lowest_neck_eigenvalue": float(neck[0]) if neck else math.nan,
    }


def _first_crossing(lam: np.ndarray, ev: np.ndarray) -> float:
    """The stretch where ``ev`` first turns negative, interpolated linearly between the two steps
    around it; lam[0] if it is negative from the start; NaN if never."""
    neg = np.flatnonzero(ev < 0)
    if not len(neg):
        return math.nan
    i = int(neg[0])
    if i == 0:
        return float(lam[0])
    f = ev[i - 1] / (ev[i - 1] - ev[i])
    return float(lam[i - 1] + f * (lam[i] - lam[i - 1]))


def _stability_summary(curve: dict[str, np.ndarray]) -> dict[str, Any]:
    """Where the stiffness loses positive definiteness along the loading path (the lowest
    eigenvalue's first zero, and that of the lowest neck-like mode), the kind of the lowest mode
    there (or, without a crossing, where the lowest eigenvalue was smallest), and the stretch of
    the first T1 beside them."""
    lam, ev, sym = curve["stretch"], curve["lowest_eigenvalue"], curve["mode_symmetry"]
    t1 = np.flatnonzero(curve["t1_count"] > 0)
    crossing = _first_crossing(lam, ev)
    finite = np.isfinite(ev)
    if math.isfinite(crossing):
        i = int(np.flatnonzero(ev < 0)[0])
    elif finite.any():
        i = int(np.flatnonzero(finite)[np.argmin(ev[finite])])
    else:
        i = 0
    return {
        "first_t1_stretch": float(lam[t1[0]]) if len(t1) else math.nan,
        "crossing_stretch": crossing,
        "unstable_at_start": bool(ev[0] < 0),
        "neck_crossing_stretch": _first_crossing(lam, curve["lowest_neck_eigenvalue"]),
        "lowest_eigenvalue": float(ev[i]),
        "lowest_at_stretch": float(lam[i]),
        "mode_symmetry": float(sym[i]),
        "mode": stability.mode_kind(float(sym[i])),
    }


def _affine_predict(scene: Scene, t: Tissue, x_left: float, lam_old: float, lam_new: float) -> None:
    """Initial guess for the next step: stretch the free vertices affinely about the left grip."""
    x = t.vertices
    free = np.ones(len(x), dtype=bool)
    free[scene.group("left")] = False
    free[scene.group("right")] = False
    x[free, 0] = x_left + (x[free, 0] - x_left) * (lam_new / lam_old)
    t.vertices = x


def analyse(curve: dict[str, np.ndarray]) -> dict[str, Any]:
    """Necking numbers from a stress-stretch curve (docs/tensile.md):

    - lambda_T, s_T: the peak before the first T1 (the bifurcation);
    - s_star: mean stress over the middle half (in stretch) of the propagation stage; the mean
      over a window fixed in stretch, rather than a window picked by cell counts, is insensitive
      to the sawtooth of individual T1s (docs/tensile.md);
    - stages: elastic [1, lambda_T], propagation [lambda_T, first stretch with rearranged
      fraction >= 0.9], stiffening [that, stretch of the stress maximum after it], failure
      [that maximum, end].
    """
    lam, s, n_t1, frac = curve["stretch"], curve["stress"], curve["t1_count"], curve["rearranged_fraction"]
    out: dict[str, Any] = {}
    first = np.flatnonzero(n_t1 > 0)
    if len(first) == 0:
        out.update(lambda_T=float("nan"), s_T=float("nan"), s_star=float("nan"), stages={})
        return out
    i_t = int(first[0])
    i_peak = int(np.argmax(s[:i_t])) if i_t > 0 else 0
    out["lambda_T"], out["s_T"] = float(lam[i_peak]), float(s[i_peak])
    stages = {"elastic": [1.0, float(lam[i_peak])]}
    spans = np.flatnonzero(frac >= 0.9)
    lam_end = float(lam[int(spans[0])]) if len(spans) else float(lam[-1])
    a, b = lam[i_peak] + 0.25 * (lam_end - lam[i_peak]), lam[i_peak] + 0.75 * (lam_end - lam[i_peak])
    plateau = (lam >= a) & (lam <= b) & (np.arange(len(lam)) > i_t)
    out["s_star"] = float(np.mean(s[plateau])) if plateau.sum() >= 3 else float("nan")
    if len(spans):
        i_span = int(spans[0])
        stages["propagation"] = [float(lam[i_peak]), float(lam[i_span])]
        i_max = i_span + int(np.argmax(s[i_span:]))
        stages["stiffening"] = [float(lam[i_span]), float(lam[i_max])]
        stages["failure"] = [float(lam[i_max]), float(lam[-1])]
    else:
        stages["propagation"] = [float(lam[i_peak]), float(lam[-1])]
    out["stages"] = stages
    return out


def _add_region_stretches(summary: dict, snapshots: list, x0: np.ndarray, interior: np.ndarray, curve: dict) -> None:
    """lambda_U, lambda_N from the cells themselves, in the snapshot nearest to the middle of
    neck propagation: the median local stretch F_xx of interior cells that kept their neighbours
    (un-necked) and of those that changed them (necked)."""
    summary["lambda_U"] = summary["lambda_N"] = float("nan")
    frac_at = {int(st): f for st, f in zip(curve["step"], curve["rearranged_fraction"])}
    best = None
    for snap in snapshots:
        f = frac_at.get(int(snap["step"]), 0.0)
        if 0.2 <= f <= 0.8 and (best is None or abs(f - 0.5) < abs(frac_at[int(best["step"])] - 0.5)):
            best = snap
    if best is None:
        return
    lam_local = local_stretch(x0, centroids(best["tissue"]))
    necked = best["rearranged"] & interior
    unnecked = ~best["rearranged"] & interior
    if necked.any() and unnecked.any():
        summary["lambda_U"] = float(np.median(lam_local[unnecked]))
        summary["lambda_N"] = float(np.median(lam_local[necked]))
        summary["region_stretch_at"] = float(best["stretch"])


def _add_theory(summary: dict, cfg: StretchConfig) -> None:
    """The constitutive theory's predictions beside the measured values, with relative
    differences (measured / theory - 1)."""
    try:
        pred = theory.necking(cfg.kappa, cfg.chi, cfg.d_t).as_dict()
    except TheoryError as exc:
        summary["theory"] = {"error": str(exc)}
        return
    th = {key: pred[key] for key in ("lambda_T", "s_T", "s_star", "lambda_U", "lambda_N")}
    summary["theory"] = th
    summary["relative_difference"] = {
        key: (summary[key] / th[key] - 1.0) if math.isfinite(summary.get(key, float("nan"))) else float("nan")
        for key in th
    }


# --------------------------------------------------------------------------- sweeps

#: The scalar summary values :func:`stretch_run` returns (beside ``n_cells`` and ``theory_*``).
STRETCH_COLUMNS = (
    "lambda_T",
    "s_T",
    "s_star",
    "lambda_U",
    "lambda_N",
    "failure_stretch",
    "ruptured",
    "wall_seconds",
    "steps",
    "n_transitions",
    "stopped",
)
_THEORY_KEYS = ("lambda_T", "s_T", "s_star", "lambda_U", "lambda_N")


def stretch_run(params: Mapping[str, Any]) -> dict[str, Any]:
    """One tensile test (:func:`tissue.uniaxial_stretch`) with ``params`` as StretchConfig
    fields; its scalar summary as a flat dict.

    Returns :data:`STRETCH_COLUMNS` (``n_transitions`` is the total of every kind of event,
    ``stopped`` the reason a solver or topology error ended loading, else None), ``n_cells``,
    and the constitutive theory's predictions ``theory_lambda_T``, ``theory_s_T``,
    ``theory_s_star``, ``theory_lambda_U``, ``theory_lambda_N`` (NaN where it has none).
    Unknown keys are an error (a seed, for instance: the hexagonal strip has no randomness).
    An interrupted test raises KeyboardInterrupt rather than passing as a finished row.
    """
    check_keywords(
        "stretch_run", params, [f.name for f in dataclasses.fields(StretchConfig)], noun="tensile-test parameter"
    )
    s = uniaxial_stretch(**params).summary
    if s["interrupted"]:
        raise KeyboardInterrupt("tensile test interrupted")
    row = {k: s[k] for k in STRETCH_COLUMNS if k not in ("n_transitions",)}
    row["n_transitions"] = int(sum(s["event_counts"].values()))
    row["n_cells"] = int(s["n_cells"])
    th = s.get("theory", {})
    for k in _THEORY_KEYS:
        row[f"theory_{k}"] = float(th.get(k, math.nan))
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in row.items()}
