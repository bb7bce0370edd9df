"""Trajectories: one file holding a run's frames (each its own tissue: the topology changes
between frames), its event log and its meta, in HDF5 or ``.npz`` (``format =
"tissue-trajectory"``).

A trajectory holds one snapshot per frame in ``frames/000000``, ``frames/000001``, ... (each
with its own polygons; ``stretch`` and ``step`` as attributes in HDF5, as 0-d members in
``.npz``), plus ``events`` and ``meta``. docs/formats.md has the schema.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidParameterError
from .atomic import atomic_write
from .snapshots import (
    HDF5_SUFFIXES,
    TRAJECTORY_FORMAT,
    TRAJECTORY_VERSION,
    _event_columns,
    _frames_from_raw,
    _h5_kind,
    _h5_write_events,
    _h5_write_fields,
    _h5_write_header,
    _meta_json,
    _read_h5_raw,
    _read_npz_raw,
    _run_info,
    _snapshot_fields,
    _sniff,
    _text,
    load_snapshot,
    write_h5,
)


class Trajectory(list):
    """What :func:`read_trajectory` returns: a list of frame dicts (``stretch``, ``step``,
    ``tissue`` and, when stored, ``cell_stress``, ``rearranged``) with the run's ``events``
    (dict of arrays, empty if none) and ``meta`` (dict, empty if none) as attributes."""

    def __init__(self, frames: Iterable[dict] = (), events: dict | None = None, meta: dict | None = None):
        super().__init__(frames)
        self.events: dict[str, np.ndarray] = events or {}
        self.meta: dict[str, Any] = meta or {}


def _frame_dict(i: int, frame: Any) -> dict[str, Any]:
    if not isinstance(frame, Mapping):
        raise InvalidParameterError(
            f"frame {i} must be a dict with 'stretch', 'step', 'tissue', got {type(frame).__name__}"
        )
    for key in ("stretch", "step", "tissue"):
        if key not in frame:
            raise InvalidParameterError(f"frame {i} lacks {key!r}")
    stretch, step = frame["stretch"], frame["step"]
    if (
        isinstance(stretch, bool)
        or not isinstance(stretch, (int, float, np.integer, np.floating))
        or not math.isfinite(stretch)
    ):
        raise InvalidParameterError(f"frame {i}: stretch must be a finite number, got {stretch!r}")
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)):
        raise InvalidParameterError(f"frame {i}: step must be an integer, got {step!r}")
    return {
        "stretch": float(stretch),
        "step": int(step),
        "tissue": frame["tissue"],
        "cell_stress": frame.get("cell_stress"),
        "rearranged": frame.get("rearranged"),
    }


def _frame_records(frames: Iterable[Mapping[str, Any]]) -> Iterable[tuple[str, float, int, dict[str, np.ndarray]]]:
    """(name, stretch, step, snapshot fields) of each frame, checked, as the frames come."""
    for i, frame in enumerate(frames):
        fr = _frame_dict(i, frame)
        fields = _snapshot_fields(fr["tissue"], fr["cell_stress"], fr["rearranged"], where=f"frame {i}: ")
        yield f"{i:06d}", fr["stretch"], fr["step"], fields


def write_trajectory(
    path: str | os.PathLike,
    frames: Iterable[Mapping[str, Any]],
    events: dict | None = None,
    meta: dict | None = None,
) -> Path:
    """Write frames (dicts with ``stretch``, ``step``, ``tissue`` and optionally
    ``cell_stress``, ``rearranged``) to one trajectory file, atomically: HDF5 for ``.h5``,
    ``.hdf5``, ``.he5`` (frames written as they come, so ``frames`` may be a generator), ``.npz``
    otherwise (the same layout as zip members). See docs/formats.md."""
    path = Path(path)
    meta_text = _meta_json(meta)
    ev = _event_columns(events)
    if path.suffix.lower() not in HDF5_SUFFIXES:
        return _write_npz_trajectory(path, frames, ev, meta_text)

    def fill(f: Any) -> None:
        _h5_write_header(f, TRAJECTORY_FORMAT, TRAJECTORY_VERSION, meta_text)
        group = f.create_group("frames")
        n = 0
        for name, stretch, step, fields in _frame_records(frames):
            g = group.create_group(name)
            g.attrs["stretch"] = stretch
            g.attrs["step"] = step
            _h5_write_fields(g, fields)
            n += 1
        f.attrs["n_frames"] = n
        if ev is not None:
            _h5_write_events(f, ev)

    return write_h5(path, fill)


def _write_npz_trajectory(
    path: Path, frames: Iterable[Mapping[str, Any]], ev: dict | None, meta_text: str | None
) -> Path:
    arrays: dict[str, np.ndarray] = {"format": np.array(TRAJECTORY_FORMAT), "version": np.array(TRAJECTORY_VERSION)}
    if meta_text is not None:
        arrays["meta"] = np.array(meta_text)
    n = 0
    for name, stretch, step, fields in _frame_records(frames):
        prefix = f"frames/{name}/"
        arrays[prefix + "stretch"] = np.array(stretch, dtype=np.float64)
        arrays[prefix + "step"] = np.array(step, dtype=np.int64)
        arrays.update({prefix + k: a for k, a in fields.items()})
        n += 1
    arrays["n_frames"] = np.array(n)
    if ev is not None:
        arrays.update({f"events/{k}": a for k, a in ev.items()})
    return atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays))


def _result_parts(result: Any) -> tuple[list, dict | None, dict]:
    if not all(hasattr(result, a) for a in ("snapshots", "events", "summary", "config")):
        raise InvalidParameterError(f"expected a tissue.StretchResult, got {type(result).__name__}")
    cfg = result.config
    params = dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type) else dict(cfg)
    return list(result.snapshots), result.events, {"parameters": params, "summary": result.summary}


def result_to_trajectory(result: Any, path: str | os.PathLike) -> Path:
    """Write a :class:`StretchResult` as a trajectory (HDF5 or ``.npz`` by suffix): its
    snapshots as frames, its event log as ``events``, and ``meta = {"parameters": ...,
    "summary": ...}``."""
    frames, events, meta = _result_parts(result)
    return write_trajectory(path, frames, events=events, meta=meta)


def read_trajectory(path: str | os.PathLike) -> Trajectory:
    """All frames of a trajectory written by :func:`write_trajectory` (a :class:`Trajectory`:
    list of frame dicts with ``.events`` and ``.meta``). A snapshot file reads as one frame
    (stretch and step from its meta if there, else 1.0 and 0)."""
    path = Path(path)
    raw = _read_h5_raw(path) if _sniff(path) == "hdf5" else _read_npz_raw(path)
    if _text(raw["attrs"].get("format")) == TRAJECTORY_FORMAT or "frames" in raw:
        _h5_kind(path, raw)
        meta, events = _run_info(path, raw)
        return Trajectory(_frames_from_raw(path, raw, slice(None)), events, meta)
    tissue, extra = load_snapshot(path)
    meta = extra.pop("meta", None) or {}
    events = extra.pop("events", None)
    frame = {"stretch": float(meta.get("stretch", 1.0)), "step": int(meta.get("step", 0)), "tissue": tissue, **extra}
    return Trajectory([frame], events, meta)
