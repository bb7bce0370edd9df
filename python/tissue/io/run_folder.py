"""A tensile run's results (:class:`StretchResult`) and their folder (docs/formats.md, "A run's
folder"): curve.csv, events.csv, summary.json, the snapshots, the initial and final tissues, and
the dense frames a run writes as it goes (:class:`FrameWriter`); :func:`load_run` and
:func:`load_frames` read them back.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._tissue import Tissue
from ..errors import InvalidParameterError, InvalidTissueError
from ..stretch_config import T1_KINDS, StretchConfig
from .atomic import atomic_write, json_default
from .snapshots import load_snapshot
from .snapshots import save as save_snapshot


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
        atomic_write(
            out / "curve.csv", lambda p: np.savetxt(p, rows, delimiter=",", header=header, comments="", fmt="%.10g")
        )
        ev_cols = list(self.events)
        ev_rows = [",".join(str(self.events[c][i]) for c in ev_cols) for i in range(len(self.events["step"]))]
        atomic_write(out / "events.csv", lambda p: Path(p).write_text("\n".join([",".join(ev_cols), *ev_rows]) + "\n"))
        atomic_write(
            out / "summary.json",
            lambda p: Path(p).write_text(json.dumps(self.summary, indent=2, default=json_default) + "\n"),
        )
        params = dataclasses.asdict(self.config)
        stress_at = dict(zip(self.curve["step"].tolist(), self.curve["stress"].tolist()))
        written = set()
        for snap in self.snapshots:
            path = save_frame(
                out / "snapshots" / f"stretch_{snap['stretch']:.3f}.npz", snap, stress_at.get(snap["step"]), params
            )
            written.add(path.name)
        for old in run_files(out / "snapshots", "stretch_*.npz"):  # an earlier run's, which load_run would mix in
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
            save_frame(out / f"{name}.npz", frame, stress_at.get(step), params)
        return out


def save_frame(path: Path, frame: Mapping[str, Any], stress: float | None, params: dict[str, Any]) -> Path:
    """One tissue of a run as a snapshot file: the tissue, its cell stress and rearranged
    cells, and meta ``{"stretch", "step", "stress", "parameters"}`` (docs/formats.md, "A run's
    folder"): the step number and the nominal stress s there, the run's StretchConfig apart."""
    meta = {
        "stretch": float(frame["stretch"]),
        "step": int(frame["step"]),
        "stress": math.nan if stress is None else float(stress),
        "parameters": params,
    }
    return save_snapshot(
        path, frame["tissue"], cell_stress=frame["cell_stress"], rearranged=frame["rearranged"], meta=meta
    )


class FrameWriter:
    """Writes a run's frames into a folder as the run goes (:func:`tissue.uniaxial_stretch`, ``frames=``)."""

    def __init__(self, folder: Path, every: int, cfg: StretchConfig, fresh: bool):
        self.folder, self.every, self.cfg = folder, every, cfg
        self.params = dataclasses.asdict(cfg)
        self.written = -1  # the step of the last frame written
        folder.mkdir(parents=True, exist_ok=True)
        for tmp in folder.glob(".step_*"):  # what a write killed half-way left behind
            tmp.unlink(missing_ok=True)
        if fresh:  # an earlier run's frames would mix with this one's
            for old in folder.glob("step_*.npz"):
                old.unlink()

    def write(
        self, step: int, stretch: float, stress: float, t: Tissue, rearranged: np.ndarray, last: bool = False
    ) -> None:
        """The frame of completed step ``step``, if a frame falls on it (or ``last``: the run ends there)."""
        if (step % self.every and not last) or step == self.written:
            return
        self.written = step
        frame = {
            "stretch": stretch,
            "step": step,
            "tissue": t,
            "cell_stress": t.cell_stress(self.cfg.model),
            "rearranged": rearranged,
        }
        save_frame(self.folder / f"step_{step:06d}.npz", frame, stress, self.params)


#: What a tensile run's folder holds (docs/formats.md, "A run's folder"), as glob patterns
#: relative to it: the results, the tissues, the frames, the figures, the checkpoint, and what
#: `tissue animate` and `tissue export` write there by default. One folder holds one run: a fresh
#: run removes every one of these (:func:`clear_run`) before it writes anything, and no command
#: writes its own output over one of the run's files (:func:`refuse_run_file`).
RUN_FILES = (
    "curve.csv",
    "events.csv",
    "summary.json",
    "initial.npz",
    "final.npz",
    "checkpoint.npz",
    "snapshots/stretch_*.npz",
    "frames/step_*.npz",
    "fig2_necking.*",
    "fig3_slip_lines.*",
    "necking.gif",
    "necking.mp4",
    "vtk/run.pvd",
    "vtk/run_*.vtu",
)
#: The run's own data: what the results are read from, never a command's output.
_RUN_DATA = ("curve.csv", "events.csv", "summary.json", "initial.npz", "final.npz", "checkpoint.npz")
_RUN_DATA_DIRS = ("snapshots", "frames")


def is_temporary(path: Path) -> bool:
    """Whether ``path`` is a hidden file: an atomic write's temporary (``.NAME.XXXX``, which a
    kill -9 can leave behind) or a lock, never a frame or snapshot of the run."""
    return path.name.startswith(".")


def run_files(folder: Path, pattern: str) -> list[Path]:
    """The files of ``folder`` matching ``pattern``, hidden temporaries left out, sorted."""
    return sorted(p for p in folder.glob(pattern) if not is_temporary(p) and p.is_file())


def remove_temporaries(folder: str | Path) -> None:
    """Delete the atomic-write temporaries a killed run left in a run folder (``.NAME.*`` beside
    each kind of file, in the folder and in snapshots/, frames/, vtk/); locks are kept."""
    folder = Path(folder)
    for sub in (folder, *(folder / d for d in (*_RUN_DATA_DIRS, "vtk"))):
        if sub.is_dir():
            for p in sub.glob(".*"):
                if p.is_file() and not p.name.endswith("lock"):
                    p.unlink(missing_ok=True)


def clear_run(folder: str | Path) -> None:
    """Remove every file an earlier run left in its folder (:data:`RUN_FILES`, their
    temporaries, and snapshots/, frames/, vtk/ once empty); files of the user's own stay."""
    folder = Path(folder)
    remove_temporaries(folder)
    for pattern in RUN_FILES:
        for p in folder.glob(pattern):
            if p.is_file():
                p.unlink(missing_ok=True)
    for sub in (*_RUN_DATA_DIRS, "vtk"):
        d = folder / sub
        if d.is_dir() and not any(d.iterdir()):
            d.rmdir()


def refuse_run_file(path: str | os.PathLike, what: str) -> None:
    """InvalidParameterError if ``path`` (an output about to be written) is one of the files a
    tensile run's folder reads its results from: curve, events, summary, the initial and final
    tissues, the checkpoint, a snapshot or frame."""
    p = Path(path).resolve()
    parent = p.parent
    is_run = (parent / "summary.json").is_file() or (parent / "checkpoint.npz").is_file()
    if is_run and p.name in _RUN_DATA:
        raise InvalidParameterError(f"{what} {path} is a file of the tensile run in {parent}: choose another name")
    if parent.name in _RUN_DATA_DIRS and p.suffix == ".npz":
        raise InvalidParameterError(
            f"{what} {path} is in the {parent.name}/ folder of a tensile run: choose another name"
        )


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
    t, extra = load_snapshot(path)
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


def config_differences(saved: StretchConfig, asked: StretchConfig) -> str:
    """The parameters in which ``asked`` differs from ``saved`` (a run's recorded
    configuration), as "name saved (asked value)" joined by "; "; empty when they agree."""
    have, want = dataclasses.asdict(saved), dataclasses.asdict(asked)
    return "; ".join(
        f"{k.replace('_', '-')} {have.get(k)!r} (asked {v!r})" for k, v in want.items() if have.get(k) != v
    )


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
    (``frames=`` of :func:`tissue.uniaxial_stretch`, ``tissue stretch --frames-every``; also while the
    run is still going), ``"snapshots"`` those in ``run_dir/snapshots``, ``"auto"`` the frames if
    there are any, else the snapshots. A list of frames for :func:`tissue.io.export_vtk`,
    :func:`tissue.io.write_trajectory` and :func:`tissue.plotting.animate`."""
    run_dir = Path(run_dir)
    if source not in FRAME_SOURCES:
        raise InvalidParameterError(f"source must be one of {', '.join(FRAME_SOURCES)}; got {source!r}")
    if not run_dir.is_dir():
        raise InvalidParameterError(f"{run_dir} is not a folder (expected the --out folder of a tensile run)")
    if source == "auto":
        source = "frames" if run_files(run_dir / "frames", "*.npz") else "snapshots"
    files = run_files(run_dir / source, "*.npz")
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
