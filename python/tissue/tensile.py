"""The uniaxial tensile test of the paper (Section 3, Figs 2-3).

A hexagonal strip is relaxed to its stress-free state, its two ends are gripped, and the right
grip is moved by ``step * L0`` per loading step (displacement control, L0 the relaxed length;
the paper uses 0.1 %). After each step the tissue is relaxed to equilibrium with T1
transitions (:meth:`tissue.Scene.solve`). The nominal stress is s = F / W0, with F the x-force
the right grip exerts on the tissue and W0 the relaxed tissue's area-equivalent width between
the grip faces (docs/tensile.md, "Nominal stress").

Grips (docs/tensile.md, :mod:`tissue.grips`): the boundary vertices within 0.75 cell lengths
of each end, i.e. the outer vertical edge of the end cell of every row of a hexagonal strip.
``grip="slide"`` (the default) holds x only, letting the ends contract laterally (the grip-face
edges that shorten are merged or flipped on the grip line, docs/topology.md); ``grip="clamp"``
holds them in x and y. Sliding grips are the default because their results do not depend on
the strip's size (docs/validation.md, Fig 8); clamped ones start the neck at their corners. A
tissue given to the test is gripped as given and relaxed in its grips (:func:`relax_in_grips`),
so that an irregular end is held whole.

Here: the loading loop and its state (:class:`LoopState`, what a checkpoint holds), the numbers
read off a finished curve (:func:`analyse`) and the sweep adapter (:func:`stretch_run`). The
parameters are :class:`StretchConfig` (``tissue.stretch_config``), the grips ``tissue.grips``,
the result and its folder :class:`StretchResult` (``tissue.io.run_folder``).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import datetime
import inspect
import math
import multiprocessing
import os
import platform
import re
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import stability, theory
from ._core import __version__
from ._progress import Progress, StepWatch
from ._tissue import Tissue
from ._validate import check_keywords
from .builders import hexagonal_strip
from .errors import (
    CheckpointError,
    ConvergenceError,
    InvalidParameterError,
    NumericalError,
    RunInterrupted,
    StorageError,
    Terminated,
    TheoryError,
    TissueError,
    TissueWarning,
    TopologyError,
)
from .grips import GRIP_DEPTH, GRIPS, MAX_GRIP_STEPS, grip_coverage, grip_vertices, relax_in_grips
from .io import checkpoints
from .io.atomic import check_writable, file_lock, folder_lock
from .io.run_folder import FRAME_SOURCES, FrameWriter, StretchResult, load_frames, load_run, load_run_config
from .measure import cell_length, centroids, local_stretch, width_profile
from .params import D_T, PAPER_CHI
from .scene import Scene
from .specimens import mechanical_disorder
from .stretch_config import PREDICTORS, T1_KINDS, T1_RULES, StretchConfig

__all__ = [
    "CELL_KNOBS",
    "CURVE_COLUMNS",
    "FRAME_SOURCES",
    "GRIPS",
    "GRIP_DEPTH",
    "MAX_GRIP_STEPS",
    "PREDICTORS",
    "STABILITY_COLUMNS",
    "STABILITY_MODES",
    "STRETCH_COLUMNS",
    "T1_KINDS",
    "T1_RULES",
    "first_t1_cells",
    "W0_DEFINITION",
    "LoopState",
    "StretchConfig",
    "StretchResult",
    "analyse",
    "centroids",
    "draw_cells",
    "drawn_spreads",
    "gauge_columns",
    "grip_coverage",
    "grip_vertices",
    "load_frames",
    "load_run",
    "load_run_config",
    "local_stretch",
    "provenance",
    "relax_in_grips",
    "stretch_run",
    "uniaxial_stretch",
]

#: What W0 is (docs/tensile.md, "Nominal stress"); a checkpoint records it, so that a run is
#: never resumed on another width.
W0_DEFINITION = "area-equivalent width between the grip faces"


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
    "gauge_stretch",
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
    cell_parameters: Mapping[str, Any] | None = None,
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

    ``cell_parameters`` (:meth:`Tissue.set_cell_parameters`' keywords, e.g. the draw of
    :func:`tissue.specimens.mechanical_disorder`) are given to the test's own hexagonal strip as
    it is built, before it is relaxed, so the strip is relaxed and stretched exactly as the
    plain one but for its cells' mechanics (a tissue of your own takes its parameters before
    it is passed: both together are refused). ``summary["cell_parameters"]`` describes the
    per-cell values of any test whose cells have their own (mean, std, min, max of each).
    """
    named = [name for name in inspect.signature(uniaxial_stretch).parameters if name != "overrides"]
    check_keywords("uniaxial_stretch()", overrides, [f.name for f in dataclasses.fields(StretchConfig)] + named)
    cfg = dataclasses.replace(config or StretchConfig(), **overrides).validate()
    if tissue is not None:
        _check_strip(tissue)
    if cell_parameters is not None:
        if tissue is not None:
            raise InvalidParameterError(
                "cell_parameters are for the test's own strip; set them on your tissue (set_cell_parameters) instead"
            )
        if resume:
            raise InvalidParameterError("resume=True takes the cells' parameters from the checkpoint's tissue")
        check_keywords("cell_parameters", cell_parameters, Tissue.CELL_PARAMETERS, noun="cell parameter")
    if not (isinstance(checkpoint_every, (int, float)) and math.isfinite(checkpoint_every) and checkpoint_every >= 0):
        raise InvalidParameterError(f"checkpoint_every must be a number of seconds >= 0, got {checkpoint_every!r}")
    frame_steps = _frame_steps(frame_every, cfg.step) if frames is not None else 0
    if resume:
        if checkpoint is None:
            raise InvalidParameterError("resume=True needs checkpoint=<the file to resume from>")
        if tissue is not None:
            raise InvalidParameterError("resume=True takes the tissue from the checkpoint; do not also pass tissue=")
    with contextlib.ExitStack() as held:
        if checkpoint is not None:
            # Refused before any work: a place the checkpoint cannot be written, or that
            # another run (this process or another, the command line's included) writes.
            checkpoint = Path(checkpoint)
            check_writable(checkpoint, "checkpoint")
            held.enter_context(file_lock(checkpoint))
        if frames is not None:
            held.enter_context(folder_lock(frames))
        if resume:
            run = _Run.load(checkpoint, cfg)
        else:
            try:
                run = _Run.start(cfg, tissue, cell_parameters)
            except (NumericalError, ConvergenceError) as exc:
                raise with_cause(exc, cfg, hexagonal=tissue is None) from exc
        writer = None if frames is None else FrameWriter(Path(frames), frame_steps, cfg, fresh=not resume)
        with signals_as_interrupts():
            result = run.go(progress, checkpoint, float(checkpoint_every), writer)
    if result.summary["interrupted"]:
        sig = result.summary.get("signal", signal.SIGINT)
        how = "" if sig == signal.SIGINT else f" by {signal.Signals(sig).name}"
        raise RunInterrupted(
            f"tensile test interrupted{how} at stretch {result.curve['stretch'][-1]:.4f}", result, signal=sig
        )
    return result


@contextlib.contextmanager
def signals_as_interrupts() -> Iterator[None]:
    """While the block runs in the main thread, SIGTERM and SIGHUP (a batch scheduler's stop, a
    closed terminal) raise :class:`tissue.errors.Terminated`, a KeyboardInterrupt, so that a run
    ends as on Ctrl-C: rolled back to its last completed step, checkpoint and partial results
    kept. In the main process only (a pool's workers keep the default). Only signals left at
    their default are taken over (a handler of the user's, or an
    ignored SIGHUP under nohup, stays); a second signal while the run winds up is held back
    until the block ends."""
    if threading.current_thread() is not threading.main_thread() or multiprocessing.parent_process() is not None:
        # Not in another thread, nor in a pool's worker process: a pool stops its workers
        # with SIGTERM and must see them go.
        yield
        return
    pending: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        pending.append(signum)
        if len(pending) == 1:
            raise Terminated(signum)

    old = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) == signal.SIG_DFL:
            old[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _own_strip(cfg: StretchConfig, cell_parameters: Mapping[str, Any] | None) -> Tissue:
    """The test's own hexagonal strip, its cells given ``cell_parameters`` if any."""
    t = hexagonal_strip(cfg.length, cfg.width)
    if cell_parameters:
        t.set_cell_parameters(**cell_parameters)
    return t


def _cell_parameter_summary(t: Tissue) -> dict[str, dict[str, float]]:
    """Mean, standard deviation, min and max of each parameter the cells have of their own."""
    return {
        name: {
            "mean": float(np.nanmean(a)),
            "std": float(np.nanstd(a)),
            "min": float(np.nanmin(a)),
            "max": float(np.nanmax(a)),
        }
        for name, a in t.own_cell_parameters().items()
    }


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


@dataclass
class LoopState:
    """What the loading loop changes at every step, and so what a rollback restores and a
    checkpoint saves: the tissue and its scene, the curve and snapshots so far, the snapshot
    stretches still to come, the cells that rearranged and the loop's counters."""

    tissue: Tissue
    scene: Scene
    rows: dict[str, list]  # the curve so far, one list per column
    snapshots: list[dict[str, Any]]
    pending: list[float]  # snapshot stretches still to come
    rearranged: np.ndarray  # (C,) bool: cell changed neighbours
    step: int = 0  # last completed loading step
    x_prev: np.ndarray | None = None  # converged positions one step back, while the topology is unchanged
    ruptured: bool = False  # the grips came apart at the last completed step
    n_events: int = 0  # events of the scene's log already counted
    t1_total: int = 0  # T1-kind transitions so far
    ruptures: int = 0  # rupture transitions so far

    def capture(self) -> _Capture:
        """What to roll back to if the next step is interrupted: the engine's exact state, the
        lengths of the curve and snapshots (the loop only appends to them), a copy of the rest."""
        copied = {name: copy.copy(getattr(self, name)) for name in _COPIED}
        # The scene with its tissue cloned in memory (serialized only when a checkpoint is
        # written: to_state each step was ~1/8 of an elastic step's wall time).
        return _Capture(copy.deepcopy(self.scene), len(self.rows["step"]), len(self.snapshots), copied)

    def restore(self, point: _Capture) -> None:
        """Back to ``point`` (:meth:`capture`), in place; ``point`` stays as it was."""
        scene = copy.deepcopy(point.scene)
        self.scene, self.tissue = scene, scene.tissue
        for column in self.rows.values():
            del column[point.n_rows :]
        del self.snapshots[point.n_snapshots :]
        for name, value in point.copied.items():
            setattr(self, name, copy.copy(value))

    def save(self, point: _Capture, frozen: Callable[[Tissue], bytes]) -> tuple[dict, dict, dict]:
        """The state at ``point`` as a checkpoint's (meta, arrays, blobs) (:mod:`tissue.io.checkpoints`);
        ``frozen`` gives the saved state of a tissue that never changes again (a snapshot's). The
        counters are not saved: :meth:`load` reads them off the scene's event log and the curve."""
        kept = point.copied
        snapshots = self.snapshots[: point.n_snapshots]
        meta = {
            "step": kept["step"],
            "pending": kept["pending"],
            "ruptured": kept["ruptured"],
            "snapshots": [{"stretch": sn["stretch"], "step": sn["step"]} for sn in snapshots],
        }
        arrays: dict[str, np.ndarray] = {"rearranged": kept["rearranged"]}
        arrays.update({f"curve:{c}": np.asarray(column[: point.n_rows]) for c, column in self.rows.items()})
        if kept["x_prev"] is not None:
            arrays["x_prev"] = kept["x_prev"]
        blobs = {"tissue": point.scene.tissue.to_state(), "scene": point.scene.to_state()}
        for i, sn in enumerate(snapshots):
            arrays[f"snapshot{i}:cell_stress"] = sn["cell_stress"]
            arrays[f"snapshot{i}:rearranged"] = sn["rearranged"]
            blobs[f"snapshot{i}"] = frozen(sn["tissue"])
        return meta, arrays, blobs

    @classmethod
    def load(cls, meta: dict, arrays: dict, blobs: dict, columns: tuple[str, ...]) -> LoopState:
        """The state a checkpoint saved (:meth:`save`), with the curve's ``columns``. KeyError,
        TypeError, ValueError or TissueError if it is damaged."""
        tissue = Tissue.from_state(blobs["tissue"])
        scene = Scene.from_state(blobs["scene"], tissue)
        rows = {c: arrays[f"curve:{c}"].tolist() for c in columns}
        snapshots = [
            {
                "stretch": sn["stretch"],
                "step": sn["step"],
                "tissue": Tissue.from_state(blobs[f"snapshot{i}"]),
                "cell_stress": arrays[f"snapshot{i}:cell_stress"],
                "rearranged": arrays[f"snapshot{i}:rearranged"],
            }
            for i, sn in enumerate(meta["snapshots"])
        ]
        return cls(
            tissue,
            scene,
            rows,
            snapshots,
            pending=list(meta["pending"]),
            rearranged=arrays["rearranged"].copy(),
            step=int(meta["step"]),
            x_prev=arrays.get("x_prev"),
            ruptured=bool(meta["ruptured"]),
            n_events=scene.n_events,
            t1_total=int(rows["t1_count"][-1]),
            ruptures=scene.event_counts().get("rupture", 0),
        )


#: The fields of LoopState a rollback point copies (the scene and its tissue it clones, the
#: curve and snapshots it keeps as their lengths).
_COPIED = tuple(f.name for f in dataclasses.fields(LoopState) if f.name not in ("tissue", "scene", "rows", "snapshots"))


@dataclass(frozen=True)
class _Capture:
    """A rollback point of a LoopState (:meth:`LoopState.capture`)."""

    #: The scene and its tissue as they were (a copy no step touches).
    scene: Scene
    n_rows: int
    n_snapshots: int
    copied: dict[str, Any]


class _Run:
    """One tensile test between loading steps: what the run fixed at its start (configuration,
    initial tissue, geometry, initial centroids), the loop's state (:class:`LoopState`) and the
    wall time. Everything here is what a checkpoint holds."""

    cfg: StretchConfig
    initial: Tissue
    geometry: dict[str, Any]  # x_min, L0, W0, cell_length, n_bins
    x0: np.ndarray  # (C, 2) initial centroids
    interior: np.ndarray  # (C,) bool: cells away from the grips
    state: LoopState
    elapsed: float  # wall seconds spent before this process took over
    resumed_at: list[int]
    _states: dict[int, bytes]  # id of a tissue that never changes -> its saved state
    hexagonal: bool = False  # the default hexagonal strip (known from the start, not from a checkpoint)

    @classmethod
    def start(cls, cfg: StretchConfig, tissue: Tissue | None, cell_parameters: Mapping[str, Any] | None = None) -> _Run:
        self = cls()
        self.cfg = cfg
        self.hexagonal = tissue is None
        t = _own_strip(cfg, cell_parameters) if tissue is None else tissue.copy()
        wall0 = time.perf_counter()
        relax = cfg.start_options
        self.start_error = None
        if tissue is None:
            # The built strip's unit hexagons relax free to their stress-free size; its ends,
            # two columns of vertices, stay flat (to 2e-4).
            try:
                t.relax(cfg.model, options=relax)
                _check_not_collapsed(t)
            except TissueError as exc:
                # A run that stops before its first loading step is a stopped run like any
                # other (summary["stopped"], exit 1); its tissue is the strip as built. The
                # message leads with the physical cause where there is one (chi >= chi*).
                exc = with_cause(exc, cfg, hexagonal=True)
                self.start_error = f"{type(exc).__name__} at step 0 (relaxing the unloaded strip): {exc}"
                t = _own_strip(cfg, cell_parameters)
            left, right = grip_vertices(t)
        else:
            # Any other tissue is gripped as it is given and relaxed in its grips: relaxed free,
            # an irregular end would round off and a grip hold only part of it (docs/tensile.md).
            # With the run's transitions: holding a given tissue's end vertices can shorten an
            # edge to zero (N = 1000, L/W = 1, seed 1), and a relaxation without T1s never
            # converges then. Grip transitions change who is gripped: the groups come back.
            left, right = grip_vertices(t)
            try:
                held = relax_in_grips(t, cfg.model, left, right, relax, t1=cfg.t1_options)
                left, right = held.group("left"), held.group("right")
                _check_not_collapsed(t)
            except TissueError as exc:
                self.start_error = f"{type(exc).__name__} at step 0 (relaxing the tissue in its grips): {exc}"
                t = tissue.copy()
                left, right = grip_vertices(t)
        self.initial = t.copy()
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
        scene = Scene(t, cfg.model, relax=cfg.relax_options, t1=cfg.t1_options)
        scene.set_group("left", left)
        scene.set_group("right", right)
        hold_y = cfg.grip == "clamp"
        scene.fix_group("left", True, hold_y)
        scene.fix_group("right", True, hold_y)
        self.x0 = centroids(t)
        self.interior = (self.x0[:, 0] > x_min + 2 * lc) & (self.x0[:, 0] < x_max - 2 * lc)
        spec = t.provenance.get("specimen", {}) if tissue is not None else {}
        self.geometry["gauge"] = _gauge_marks(t, self.x0, spec.get("gauge"), x_min, L0, lc)
        self.state = LoopState(
            tissue=t,
            scene=scene,
            rows={c: [] for c in _columns(cfg)},
            snapshots=[],
            pending=sorted(set(cfg.snapshot_stretches)),
            rearranged=np.zeros(t.n_cells, dtype=bool),
        )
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
        return self.state.ruptured or self.state.step >= self.n_steps

    def _advance(self) -> dict:
        """Loading step ``step + 1``: predict, move the grip, solve, record."""
        cfg, s = self.cfg, self.state
        t, scene = s.tissue, s.scene
        step = s.step + 1
        stretch = cfg.stretch_at(step)
        x_now = t.vertices
        predictor = cfg.step_predictor
        if predictor == "secant" and s.x_prev is not None:
            # Linear extrapolation of the last two equilibria (grips included: they move
            # by exactly du per step).
            t.vertices = 2 * x_now - s.x_prev
        else:
            if predictor in ("affine", "secant"):
                _affine_predict(scene, t, self.geometry["x_min"], cfg.stretch_at(step - 1), stretch)
            scene.move_group("right", cfg.step * self.geometry["L0"])
        if step == cfg.perturb_step:
            _perturb(scene, t, cfg.perturb_size, cfg.perturb_seed)
        rep = scene.solve(step, stretch)  # also refuses a folded equilibrium (NumericalError)
        s.x_prev = x_now if rep["transitions"] == 0 else None
        rec = self._record(step, stretch, rep)
        s.step = step
        s.ruptured = bool(rep["transitions"]) and s.ruptures > 0 and not scene.connected("left", "right")
        return rec

    def _record(self, step: int, stretch: float, rep: dict) -> dict:
        s, g = self.state, self.geometry
        t, scene = s.tissue, s.scene
        f_right = scene.reaction("right")
        f_left = scene.reaction("left")
        # Only the events of this step: the bookkeeping stays O(new events) per step (and
        # nothing at all for the elastic steps, most of a test).
        if scene.n_events > s.n_events:
            ev = scene.events(start=s.n_events)
            s.n_events += len(ev["step"])
            kinds = np.isin(ev["kind"], T1_KINDS)
            s.t1_total += int(kinds.sum())
            s.ruptures += int(np.count_nonzero(ev["kind"] == "rupture"))
            involved = np.concatenate([ev[f"cell_{i}"][kinds] for i in range(1, 5)])
            s.rearranged[involved[involved >= 0]] = True
        _, w = width_profile(t, g["x_min"], g["x_min"] + g["L0"] * stretch, g["n_bins"])
        inner = w[1:-1] if len(w) > 2 else w
        interior = self.interior
        rec = {
            "step": step,
            "stretch": stretch,
            "stress": f_right[0] / g["W0"],
            "energy": scene.energy(),
            "t1_count": s.t1_total,
            "rearranged_fraction": float(s.rearranged[interior].mean()) if interior.any() else 0.0,
            "min_width": float(inner.min()),
            "mid_width": float(w[len(w) // 2]),
            "iterations": rep["iterations"],
            "transitions": rep["transitions"],
            "reaction_left": f_left[0] / g["W0"],
            "gauge_stretch": _gauge_stretch(g["gauge"], centroids(t)),
        }
        if self.cfg.stability:
            rec.update(_stability_record(t, scene, self.cfg))
        for c in s.rows:
            s.rows[c].append(rec[c])
        while s.pending and stretch >= s.pending[0] - 1e-9:
            s.pending.pop(0)
            s.snapshots.append(
                {
                    "stretch": stretch,
                    "step": step,
                    "tissue": t.copy(),
                    "cell_stress": t.cell_stress(self.cfg.model),
                    "rearranged": s.rearranged.copy(),
                }
            )
        return rec

    def go(
        self,
        progress: bool | Callable[[dict], None],
        checkpoint: Path | None,
        every: float,
        frames: FrameWriter | None = None,
    ) -> StretchResult:
        """Load step by step to rupture or max_stretch; Ctrl-C or a solver error stops early
        with everything computed so far, rolled back to the last completed step."""
        wall0 = time.perf_counter()
        if getattr(self, "start_error", None):  # stopped before the first loading step
            return self._result(False, self.start_error, self.elapsed + time.perf_counter() - wall0)
        bar, watch = None, None
        if progress is True and not self.finished:
            bar = Progress(self.n_steps, initial=self.state.step, unit="step", desc="stretch")
            watch = StepWatch(bar)
        clean = self.state.capture()
        last_save = time.monotonic()
        interrupted, stopped, signum = False, None, signal.SIGINT
        try:
            if frames is not None:
                self._write_frame(frames)  # step 0, or the step a resumed run starts from
            while not self.finished:
                if watch is not None:
                    step = self.state.step + 1
                    label = f"step {step} (stretch {self.cfg.stretch_at(step):.3f})"
                    watch.start(label, self.state.scene.progress)
                rec = self._advance()
                if watch is not None:
                    watch.stop()
                clean = self.state.capture()
                if frames is not None:
                    self._write_frame(frames)
                if bar is not None:
                    bar.update(1, stretch=f"{rec['stretch']:.3f}", s=f"{rec['stress']:.4f}", T1=rec["t1_count"])
                elif callable(progress):
                    progress(rec)
                if checkpoint is not None and time.monotonic() - last_save >= every:
                    self._save_or_warn(checkpoint, clean, wall0)
                    last_save = time.monotonic()
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (signals_as_interrupts)
            interrupted, signum = True, getattr(exc, "signal", signal.SIGINT)
        except TissueError as exc:
            # Keep everything computed so far; the caller sees why the run stopped.
            step = self.state.step + 1
            stretch = self.cfg.stretch_at(step)
            exc = with_cause(exc, self.cfg, self.hexagonal)
            stopped = f"{type(exc).__name__} at step {step} (stretch {stretch:.4f}): {exc}"
        except BaseException:
            # Not ours (e.g. a time budget a user's signal handler raises): the run's state up to
            # its last completed step goes into the checkpoint, the exception on unchanged.
            self.state.restore(clean)
            if checkpoint is not None:
                self._save_or_warn(checkpoint, clean, wall0)
            raise
        finally:
            if watch is not None:
                watch.close()
            if bar is not None:
                bar.close()
        if interrupted or stopped:
            self.state.restore(clean)  # the interrupted step left the tissue half-solved
        if frames is not None and not interrupted:
            self._write_frame(frames, last=True)  # the run ends here: its last step is a frame
        if checkpoint is not None:
            self._save_or_warn(checkpoint, clean, wall0)  # a full disk here loses no result
        result = self._result(interrupted, stopped, self.elapsed + time.perf_counter() - wall0)
        if interrupted:
            result.summary["signal"] = int(signum)
        return result

    def _write_frame(self, frames: FrameWriter, last: bool = False) -> None:
        """The frame of the last completed step, if one falls on it (or ``last``)."""
        s = self.state
        frames.write(s.step, s.rows["stretch"][-1], s.rows["stress"][-1], s.tissue, s.rearranged, last=last)

    # -- checkpoints -----------------------------------------------------------------------

    def _save_or_warn(self, path: Path, clean: _Capture, wall0: float) -> None:
        """:meth:`_save`; a file system that refuses it (a full disk) is a TissueWarning, not
        the end of a run whose results are in memory (the next checkpoint tries again)."""
        try:
            self._save(path, clean, wall0)
        except StorageError as exc:
            warnings.warn(
                f"checkpoint not written ({exc}); the run goes on, its results are kept", TissueWarning, stacklevel=2
            )

    def _save(self, path: Path, clean: _Capture, wall0: float) -> None:
        meta, arrays, blobs = self.state.save(clean, self._frozen_state)
        meta.update(
            config=dataclasses.asdict(self.cfg),
            geometry=self.geometry,
            resumed_at=self.resumed_at,
            elapsed=self.elapsed + time.perf_counter() - wall0,
        )
        arrays.update(x0=self.x0, interior=self.interior)
        blobs["initial"] = self._frozen_state(self.initial)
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
            self.state = LoopState.load(meta, arrays, blobs, _columns(cfg))
            self.initial = Tissue.from_state(blobs["initial"])
            self.geometry = meta["geometry"]
            self.x0, self.interior = arrays["x0"], arrays["interior"]
            self.elapsed, self.resumed_at = float(meta["elapsed"]), [*meta["resumed_at"], int(meta["step"])]
        except (KeyError, TypeError, ValueError, TissueError) as exc:
            raise CheckpointError(f"{path}: damaged run state ({type(exc).__name__}: {exc})") from None
        s = self.state
        if len(s.rows["step"]) != s.step + 1 or len(s.rearranged) != s.tissue.n_cells:
            raise CheckpointError(f"{path}: damaged run state (curve and step disagree)")
        return self

    # -- the result ------------------------------------------------------------------------

    def _result(self, interrupted: bool, stopped: str | None, wall: float) -> StretchResult:
        cfg, g, s = self.cfg, self.geometry, self.state
        curve = {c: np.asarray(v) for c, v in s.rows.items()}
        summary = analyse(curve, ruptured=s.ruptured)
        summary.update(
            failure_stretch=cfg.stretch_at(s.step) if s.ruptured else float("nan"),
            ruptured=s.ruptured,
            interrupted=interrupted,
            stopped=stopped,
            wall_seconds=wall,
            steps=int(curve["step"][-1]),
            n_cells=s.tissue.n_cells,
            initial_length=float(g["L0"]),
            initial_width=float(g["W0"]),
            event_counts=s.scene.event_counts(),
            # The path after the first cascade depends on these (docs/flow.md).
            solver=cfg.solver,
            path_tol=cfg.relax_options.path_tol,
            rate=cfg.rate,
            t1_rule=cfg.t1_rule,
            parameters=dataclasses.asdict(cfg),
        )
        if self.resumed_at:
            summary["resumed_at_steps"] = list(self.resumed_at)
        summary["provenance"] = provenance()
        own = _cell_parameter_summary(self.initial)
        if own:
            summary["cell_parameters"] = own
        _add_region_stretches(summary, s.snapshots, self.x0, self.interior, curve)
        if cfg.stability:
            summary["stability"] = _stability_summary(curve)
        _add_theory(summary, cfg)
        # The scene's load is the stretch.
        events = {("stretch" if k == "load" else k): v for k, v in s.scene.events().items()}
        summary["gauge"] = _gauge_summary(curve, g, events, self.x0, summary.get("theory", {}))
        return StretchResult(cfg, curve, events, s.snapshots, summary, self.initial, s.tissue, s.rearranged)


#: The engine's general advice on a fold, which a known physical cause replaces.
_FOLD_ADVICE = "; a smaller loading step or a more regular tissue may avoid it"


def physical_cause(cfg: StretchConfig) -> str | None:
    """Why a tensile test of the hexagonal strip with these parameters cannot stretch as a
    solid, where the theory says (else None), checked in this order:

    - no stress-free hexagon (Eqs 8-9 have no positive root: at chi = 0 the line tension
      collapses every cell to a point);
    - chi >= chi*, the perimeter of the unit-area regular hexagon (Eq 8): no elastic branch;
    - d_t at least the stress-free hexagon's edge d_I (Eq 9): every edge is born below the T1
      threshold, so transitions run before any load;
    - a T1's new edge (new_length_factor d_t) at least two such edges long: it cannot fit."""
    try:
        geometry = theory.stress_free_geometry(cfg.kappa, cfg.chi)
    except TheoryError:
        return (
            f"kappa = {cfg.kappa:g}, chi = {cfg.chi:g} have no stress-free hexagon (Eqs 8-9): the cells' line "
            "tension outweighs their area stiffness and collapses them, so there is no solid to stretch; "
            f"the paper's strips take chi = {PAPER_CHI:g}"
        )
    if cfg.chi >= theory.CHI_STAR:
        return (
            f"chi = {cfg.chi:g} >= chi* = {theory.CHI_STAR:.4f}: the hexagons' preferred perimeter is at least "
            "that of the regular hexagon of unit area, so the stress-free lattice has zero or negative uniaxial "
            "modulus and the strip has no elastic branch to stretch along (`tissue theory --chi "
            f"{cfg.chi:g}` says the same); the paper's ordered strips take chi = {PAPER_CHI:g} < chi*"
        )
    if cfg.d_t >= geometry["d_I"]:
        return (
            f"d_t = {cfg.d_t:g} is at least the edge of the stress-free hexagon, d_I = {geometry['d_I']:.4f} "
            f"(Eq 9, at chi = {cfg.chi:g}): every edge of the lattice is born below the T1 threshold, so "
            f"transitions run before any load; the paper's d_T is {D_T:g}"
        )
    return _long_new_edge(cfg, geometry["d_I"])


#: A relaxed cell this much smaller than A0 has collapsed: no solid is left to load.
COLLAPSED_AREA = 1e-6


def _check_not_collapsed(t: Tissue) -> None:
    """NumericalError if the relaxed, unloaded tissue has a collapsed cell (area below
    :data:`COLLAPSED_AREA`): a state the energy allows (zero area and perimeter, when the
    line tension wins) but in which no strip is left to stretch."""
    areas = t.areas()
    small = int(np.argmin(areas))
    if areas[small] < COLLAPSED_AREA:
        raise NumericalError(
            f"the unloaded tissue relaxed to collapsed cells ({int((areas < COLLAPSED_AREA).sum())} of {t.n_cells} "
            f"below {COLLAPSED_AREA:g} A0; cell {small} has area {areas[small]:.3g})"
        )


#: A T1's new edge (new_length_factor d_t) longer than a cell is wide cannot fit in the lattice.
_LONG_NEW_EDGE = (
    "new_length_factor x d_t = {new:g} is longer than a cell is wide ({width:.3f}, two stress-free hexagon edges): "
    "the edge a T1 creates does not fit between its cells, which fold over it (new_length_factor "
    "{cfg.new_length_factor:g}, d_t {cfg.d_t:g}; the default new edge is 1.5 d_t = 0.15, docs/topology.md)"
)


def _long_new_edge(cfg: StretchConfig, edge: float) -> str | None:
    """The cause, if a T1's new edge (new_length_factor d_t) is at least two cell edges of
    length ``edge`` long (wider than a cell), else None."""
    new = cfg.new_length_factor * cfg.d_t
    return _LONG_NEW_EDGE.format(cfg=cfg, new=new, width=2.0 * edge) if new >= 2.0 * edge else None


#: The engine's remedies (rust/tissue-core/src/solvers/run.rs, check_state), which a known
#: physical cause replaces: no step or dt cures one.
_ENGINE_REMEDY = re.compile(r"; the (step|state) may be [^;]*?, or the load too abrupt")


def with_cause(exc: TissueError, cfg: StretchConfig, hexagonal: bool = True) -> TissueError:
    """``exc`` (a solver, numerical or topology error of a tensile test), its message led by
    the physical cause when there is one (:func:`physical_cause` for the hexagonal strip; a
    too long new T1 edge for any tissue) and the engine's remedies (a smaller step, dt) left
    out; the same exception type, with the same attributes."""
    if not isinstance(exc, (NumericalError, ConvergenceError, TopologyError)):
        return exc
    cause = physical_cause(cfg) if hexagonal else _long_new_edge(cfg, _MEAN_HEXAGON_EDGE)
    if cause is None:
        return exc
    new = copy.copy(exc)
    engine = _ENGINE_REMEDY.sub("", str(exc).replace(_FOLD_ADVICE, ""))
    new.args = (f"{cause}. The engine: {engine}",)
    return new


#: The edge of the regular hexagon of unit area (sqrt(A0)): a tissue's typical edge whatever its mechanics.
_MEAN_HEXAGON_EDGE = math.sqrt(2.0 / (3.0 * math.sqrt(3.0)))


# --------------------------------------------------------------------------- the gauge


def _gauge_marks(t: Tissue, x0: np.ndarray, gauge: Any, x_min: float, L0: float, lc: float) -> dict[str, Any]:
    """The gauge of a test, like an extensometer's two knife edges: the cells whose relaxed
    centroids lie within half a cell length of each of the two cross-sections x_a, x_b (a
    specimen's ``provenance["specimen"]["gauge"]``, else the middle half of the tissue), and
    the gauge section's relaxed length (between the marks' mean x) and area-equivalent width
    (the area of the cells between the marks over that length)."""
    if gauge is None:
        xa, xb = x_min + 0.25 * L0, x_min + 0.75 * L0
    else:
        xa, xb = (float(v) for v in gauge)
    cx = x0[:, 0]
    if not xb > xa:
        raise InvalidParameterError(f"the gauge [{xa:.3f}, {xb:.3f}] must have x_b > x_a")
    # Half a cell length either side (or, where no cell is that close, the nearest ones).
    marks = []
    for x in (xa, xb):
        d = np.abs(cx - x)
        near = d < 0.5 * lc
        marks.append(np.flatnonzero(near if near.any() else d < d.min() + 0.25 * lc))
    a, b = (float(cx[m].mean()) for m in marks)
    between = (cx >= a) & (cx <= b)
    return {
        "x": [xa, xb],
        "marks_a": marks[0].tolist(),
        "marks_b": marks[1].tolist(),
        "length0": b - a,
        "width0": float(t.areas()[between].sum()) / (b - a),
    }


def _perturb(scene: Scene, t: Tissue, size: float, seed: int) -> None:
    """Move every vertex outside the grips by a uniform random vector in [-size, size]^2
    (StretchConfig.perturb_at): the probe of what a cascade amplifies."""
    held = np.union1d(scene.group("left"), scene.group("right"))
    d = np.random.default_rng(seed).uniform(-size, size, size=(t.n_vertices, 2))
    d[held] = 0.0
    t.vertices = t.vertices + d


def _gauge_stretch(gauge: dict[str, Any], c: np.ndarray) -> float:
    """The distance between the gauge marks' mean x over its relaxed value."""
    a, b = (float(c[gauge[k], 0].mean()) for k in ("marks_a", "marks_b"))
    return (b - a) / gauge["length0"]


def first_t1_cells(events: Mapping[str, np.ndarray]) -> np.ndarray:
    """The cells (indices, as logged: a cell of two transitions appears twice) of the T1s of
    the first loading step that had any: where the neck starts. Empty without a T1."""
    kinds = np.isin(events["kind"], T1_KINDS)
    if not kinds.any():
        return np.zeros(0, dtype=np.int64)
    at = kinds & (events["step"] == events["step"][kinds].min())
    cells = np.concatenate([events[f"cell_{i}"][at] for i in range(1, 5)])
    return cells[cells >= 0].astype(np.int64)


def _gauge_summary(
    curve: dict[str, np.ndarray], g: dict[str, Any], events: dict[str, np.ndarray], x0: np.ndarray, th: dict
) -> dict[str, Any]:
    """What the gauge saw: :func:`analyse` of its own curve (the gauge stretch, and the stress
    on the gauge's relaxed width, s_gauge = F / W_gauge), where the first T1s happened (the
    relaxed x of the cells of the first loading step's T1s, and whether they lie in the gauge),
    and the gauge's s_T, lambda_T against the constitutive theory (Eq 18)."""
    gauge = g["gauge"]
    stress = curve["stress"] * (g["W0"] / gauge["width0"])
    out = analyse(
        {
            "stretch": curve["gauge_stretch"],
            "stress": stress,
            "t1_count": curve["t1_count"],
            "rearranged_fraction": curve["rearranged_fraction"],
        }
    )
    out.update(x=gauge["x"], length0=gauge["length0"], width0=gauge["width0"], curve_stress=stress.tolist())
    first_x = math.nan
    in_gauge = None
    cells = first_t1_cells(events)
    if len(cells):
        xs = x0[cells, 0]
        first_x = float(xs.mean())
        in_gauge = bool(((xs >= gauge["x"][0]) & (xs <= gauge["x"][1])).all())
    out["first_t1_x"] = first_x
    out["first_t1_in_gauge"] = in_gauge
    out["relative_difference"] = {
        k: (out[k] / th[k] - 1.0) if k in th and math.isfinite(out.get(k, math.nan)) else math.nan
        for k in ("lambda_T", "s_T", "s_star")
    }
    return out


def provenance() -> dict[str, Any]:
    """Where a result comes from: the package version, the command line, the date (UTC, ISO
    8601), the threads of the engine's pool (RAYON_NUM_THREADS, else the cores this process may
    use) and the machine. Results do not depend on the thread count; it is there to read timings."""
    env = os.environ.get("RAYON_NUM_THREADS", "")
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "tissue_version": __version__,
        "command": list(sys.argv),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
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


def analyse(curve: dict[str, np.ndarray], ruptured: bool = False) -> dict[str, Any]:
    """Necking numbers from a stress-stretch curve (docs/tensile.md):

    - lambda_T, s_T: the peak before the first T1 (the bifurcation);
    - s_star: mean stress over the middle half (in stretch) of [lambda_T, the first stretch with
      rearranged fraction >= 0.9]; the mean over a window fixed in stretch, rather than a window
      picked by cell counts, is insensitive to the sawtooth of individual T1s (docs/tensile.md);
    - stages, only those the run reached: elastic [1, lambda_T]; propagation [lambda_T, the
      stretch at which the neck has spanned the strip: the rearranged fraction, once past 0.9,
      reaches the largest value it takes before the stress maximum (the T1 sawtooth stops and the
      stress leaves the plateau)]; stiffening [that, the stress maximum after it, or the end of a
      run that did not break]; failure [that maximum, rupture], only if ``ruptured``.
    """
    lam, s, n_t1, frac = curve["stretch"], curve["stress"], curve["t1_count"], curve["rearranged_fraction"]
    out: dict[str, Any] = {}
    first = np.flatnonzero(n_t1 > 0)
    if len(first) == 0:
        out.update(lambda_T=float("nan"), s_T=float("nan"), s_star=float("nan"), stages={})
        return out
    i_t = int(first[0])
    i_peak = int(np.argmax(s[:i_t])) if i_t > 0 else 0
    if i_peak == 0:
        # The first T1s came in the initial relaxation or the first loading step: the peak
        # before them is the unloaded strip, which says nothing of the bifurcation.
        out.update(lambda_T=float("nan"), s_T=float("nan"), s_star=float("nan"), stages={})
        out["unresolved"] = {
            "lambda_T": f"the first T1s came by stretch {float(lam[i_t]):.4g} (loading step {i_t}), before any "
            "loaded state: the bifurcation is not resolved; take a smaller step (or a larger d_t is the cause)"
        }
        return out
    out["lambda_T"], out["s_T"] = float(lam[i_peak]), float(s[i_peak])
    stages = {"elastic": [1.0, float(lam[i_peak])]}
    spans = np.flatnonzero(frac >= 0.9)
    lam_end = float(lam[int(spans[0])]) if len(spans) else float(lam[-1])
    a, b = lam[i_peak] + 0.25 * (lam_end - lam[i_peak]), lam[i_peak] + 0.75 * (lam_end - lam[i_peak])
    plateau = (lam >= a) & (lam <= b) & (np.arange(len(lam)) > i_t)
    out["s_star"] = float(np.mean(s[plateau])) if plateau.sum() >= 3 else float("nan")
    last = len(lam) - 1
    if len(spans):
        i90 = int(spans[0])
        # A broken strip: the stress maximum after the neck spans starts the failure; a strip
        # that did not break (max_stretch, a stopped run) is still stiffening at its end.
        i_max = i90 + int(np.argmax(s[i90:last])) if ruptured and last > i90 else last
        i_span = i90 + int(np.argmax(frac[i90 : i_max + 1] >= frac[i90 : i_max + 1].max()))
        stages["propagation"] = [float(lam[i_peak]), float(lam[i_span])]
        if i_max > i_span:
            stages["stiffening"] = [float(lam[i_span]), float(lam[i_max])]
        if ruptured:
            stages["failure"] = [float(lam[i_max]), float(lam[last])]
    else:
        stages["propagation"] = [float(lam[i_peak]), float(lam[last])]
        if ruptured:  # broke while the neck propagated
            stages["failure"] = [float(lam[last]), float(lam[last])]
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
    "gauge_lambda_T",
    "gauge_s_T",
    "gauge_s_star",
    "first_t1_x",
    "first_t1_in_gauge",
)
_THEORY_KEYS = ("lambda_T", "s_T", "s_star", "lambda_U", "lambda_N")

#: The per-cell knob of the sweep runners (:func:`stretch_run`, and
#: :func:`tissue.disorder.sample_run`, :func:`tissue.disorder.ordered_run`), with its defaults:
#: the relative spreads of the cells' chi, kappa and area stiffness about the model's, and the
#: seed of their draw (:func:`tissue.specimens.mechanical_disorder`).
CELL_KNOBS: dict[str, Any] = {"chi_spread": 0.0, "kappa_spread": 0.0, "area_stiffness_spread": 0.0, "cell_seed": 0}


def draw_cells(knobs: Mapping[str, Any], n_cells: int, kappa: float, chi: float) -> dict[str, np.ndarray]:
    """The per-cell parameters of :data:`CELL_KNOBS` (any subset given, the rest default) for
    ``n_cells`` cells about the model (``kappa``, ``chi``): :func:`mechanical_disorder`'s draw,
    empty when every spread is zero (the scalar model, bit for bit)."""
    check_keywords("the cell knob", knobs, CELL_KNOBS, noun="cell-knob parameter")
    k = {**CELL_KNOBS, **knobs}
    return mechanical_disorder(
        n_cells,
        kappa=kappa,
        chi=chi,
        chi_spread=k["chi_spread"],
        kappa_spread=k["kappa_spread"],
        area_stiffness_spread=k["area_stiffness_spread"],
        seed=k["cell_seed"],
    )


def drawn_spreads(drawn: Mapping[str, np.ndarray]) -> dict[str, float]:
    """The spreads a draw realised: ``<name>_spread_drawn``, std / mean of each drawn parameter."""
    return {f"{name}_spread_drawn": float(a.std() / a.mean()) for name, a in drawn.items()}


def gauge_columns(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The gauge's numbers of a tensile test's summary as flat columns: gauge_lambda_T,
    gauge_s_T, gauge_s_star, first_t1_x (NaN where absent) and first_t1_in_gauge (None: no T1)."""
    g = summary.get("gauge", {})
    return {
        "gauge_lambda_T": float(g.get("lambda_T", math.nan)),
        "gauge_s_T": float(g.get("s_T", math.nan)),
        "gauge_s_star": float(g.get("s_star", math.nan)),
        "first_t1_x": float(g.get("first_t1_x", math.nan)),
        "first_t1_in_gauge": g.get("first_t1_in_gauge"),
    }


def stretch_run(params: Mapping[str, Any]) -> dict[str, Any]:
    """One tensile test (:func:`tissue.uniaxial_stretch`) with ``params`` as StretchConfig
    fields and, optionally, the per-cell knob :data:`CELL_KNOBS` (``chi_spread``,
    ``kappa_spread``, ``area_stiffness_spread``, ``cell_seed``: the strip's cells get
    :func:`draw_cells`' parameters before it is relaxed); its scalar summary as a flat dict.

    Returns :data:`STRETCH_COLUMNS` (``n_transitions`` is the total of every kind of event,
    ``stopped`` the reason a solver or topology error ended loading, else None; the gauge's
    numbers from ``summary["gauge"]``), ``n_cells``, the constitutive theory's predictions
    ``theory_lambda_T``, ``theory_s_T``, ``theory_s_star``, ``theory_lambda_U``,
    ``theory_lambda_N`` (NaN where it has none; for the model's kappa and chi, the cells' mean),
    and with a spread the spread each drawn parameter has (``chi_spread_drawn``, ...).
    Unknown keys are an error (a ``seed``, for instance: the hexagonal strip has no randomness
    but its cells' draw, ``cell_seed``). An interrupted test raises KeyboardInterrupt rather
    than passing as a finished row.
    """
    check_keywords(
        "stretch_run",
        params,
        [f.name for f in dataclasses.fields(StretchConfig)] + list(CELL_KNOBS),
        noun="tensile-test parameter",
    )
    knobs = {k: v for k, v in params.items() if k in CELL_KNOBS}
    fields = {k: v for k, v in params.items() if k not in CELL_KNOBS}
    drawn: dict[str, np.ndarray] = {}
    if knobs:
        cfg = StretchConfig(**fields).validate()
        drawn = draw_cells(knobs, hexagonal_strip(cfg.length, cfg.width).n_cells, cfg.kappa, cfg.chi)
    s = uniaxial_stretch(cell_parameters=drawn or None, **fields).summary
    if s["interrupted"]:
        raise KeyboardInterrupt("tensile test interrupted")
    row = {k: s[k] for k in STRETCH_COLUMNS[: STRETCH_COLUMNS.index("stopped") + 1] if k != "n_transitions"}
    row["n_transitions"] = int(sum(s["event_counts"].values()))
    row.update(gauge_columns(s))
    row.update(drawn_spreads(drawn))
    row["n_cells"] = int(s["n_cells"])
    th = s.get("theory", {})
    for k in _THEORY_KEYS:
        row[f"theory_{k}"] = float(th.get(k, math.nan))
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in row.items()}
