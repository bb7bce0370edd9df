"""Reading and writing tissues and runs: snapshots (``.npz`` or HDF5), trajectories (HDF5) and
VTK export for ParaView. The full schema, units and version policy are in docs/formats.md.

Snapshot (``.npz`` or ``.h5``/``.hdf5``, ``format = "tissue-snapshot"``, version 1):

=================  =========  ===============================================================
field              shape      meaning
=================  =========  ===============================================================
``format``         ()         the string ``"tissue-snapshot"``
``version``        ()         schema version (int)
``vertices``       (V, 2)     vertex positions, sqrt(A0)
``cell_offsets``   (C + 1,)   cell c is ``cell_vertices[cell_offsets[c]:cell_offsets[c+1]]``
``cell_vertices``  (sum n_c,) counterclockwise vertex indices of every cell
``cell_stress``    (C, 2, 2)  optional: Eq (6) stress, K_A A0 (tension positive)
``rearranged``     (C,)       optional: bool, the cell has changed neighbours
``meta``           ()         optional: JSON text (parameters, stretch, step, ...)
``events/<col>``   (N,)       optional: the transition log, one equal-length array per column
``periodic_box``   (2,)       periodic tissues only: the box (Lx, Ly), sqrt(A0)
``corner_images``  (sum n_c, 2) periodic tissues only: integer image of every cell corner, so
                              corner j of cell c sits at vertices[v] + image * (Lx, Ly)
=================  =========  ===============================================================

In ``.npz`` every field is an array of that name; in HDF5 ``format``, ``version`` and ``meta``
are attributes of the root group and the rest are datasets (``events`` a group).

A trajectory (HDF5 or ``.npz``, ``format = "tissue-trajectory"``) holds one snapshot per frame
in ``frames/000000``, ``frames/000001``, ... (each with its own polygons: topology changes
between frames; ``stretch`` and ``step`` as attributes in HDF5, as 0-d members in ``.npz``),
plus ``events`` and ``meta``.

Every file is written atomically: to a temporary file in the same folder, then renamed, so a run
killed mid-write never leaves a half-written file. Every reader checks what it reads and raises
:class:`InvalidTissueError` naming the file and the problem for anything else.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ._tissue import Tissue
from .errors import InvalidParameterError, InvalidTissueError

FORMAT = "tissue-snapshot"
TRAJECTORY_FORMAT = "tissue-trajectory"
VERSION = 1
TRAJECTORY_VERSION = 1
HDF5_SUFFIXES = (".h5", ".hdf5", ".he5")

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_ZIP_SIGNATURES = (b"PK\x03\x04", b"PK\x05\x06")  # a member first, or an empty archive
_REQUIRED = ("vertices", "cell_offsets", "cell_vertices")
_PER_CELL = ("cell_stress", "rearranged")
_PERIODIC = ("periodic_box", "corner_images")


_UMASK = os.umask(0)  # read once (os.umask can only be read by setting it)
os.umask(_UMASK)


def atomic_write(path: str | os.PathLike, write: Any, suffix: str = "") -> Path:
    """Call ``write(tmp_path)`` then rename the temporary file onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix or path.suffix)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


class Trajectory(list):
    """What :func:`read_trajectory` returns: a list of frame dicts (``stretch``, ``step``,
    ``tissue`` and, when stored, ``cell_stress``, ``rearranged``) with the run's ``events``
    (dict of arrays, empty if none) and ``meta`` (dict, empty if none) as attributes."""

    def __init__(self, frames: Iterable[dict] = (), events: dict | None = None, meta: dict | None = None):
        super().__init__(frames)
        self.events: dict[str, np.ndarray] = events or {}
        self.meta: dict[str, Any] = meta or {}


# -- writing -----------------------------------------------------------------------------------


def _json_default(o: Any) -> Any:
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    return float(o)  # as before: anything float() takes; otherwise TypeError


def _meta_json(meta: Mapping | None) -> str | None:
    if meta is None:
        return None
    if not isinstance(meta, Mapping):
        raise InvalidParameterError(f"meta must be a dict, got {type(meta).__name__}")
    try:
        return json.dumps(dict(meta), default=_json_default)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"meta could not be written as JSON: {exc}") from None


def _snapshot_fields(tissue: Tissue, cell_stress: Any, rearranged: Any, where: str = "") -> dict[str, np.ndarray]:
    """The array fields of one snapshot, checked against the tissue."""
    if not isinstance(tissue, Tissue):
        raise InvalidParameterError(f"{where}tissue must be a tissue.Tissue, got {type(tissue).__name__}")
    offsets, flat = tissue._core.cells_csr()
    out = {
        "vertices": np.ascontiguousarray(tissue.vertices, dtype=np.float64),
        "cell_offsets": offsets.astype(np.int64),
        "cell_vertices": flat.astype(np.int64),
    }
    box = tissue._core.periodic_box()
    if box is not None:
        # Unwrapped corners minus stored positions are whole boxes: the corner images.
        _, corners = tissue._core.cell_polygons()
        out["periodic_box"] = np.array(box, dtype=np.float64)
        out["corner_images"] = np.rint((corners - out["vertices"][flat]) / out["periodic_box"]).astype(np.int64)
    n = tissue.n_cells
    if cell_stress is not None:
        s = np.asarray(cell_stress, dtype=np.float64)
        if s.shape != (n, 2, 2):
            raise InvalidParameterError(f"{where}cell_stress must have shape ({n}, 2, 2), got {s.shape}")
        out["cell_stress"] = s
    if rearranged is not None:
        r = np.asarray(rearranged)
        if r.shape != (n,) or not (r.dtype == bool or np.issubdtype(r.dtype, np.integer)):
            raise InvalidParameterError(f"{where}rearranged must be a ({n},) bool array, got {r.dtype} {r.shape}")
        out["rearranged"] = r.astype(bool)
    return out


def _event_columns(events: Mapping | None) -> dict[str, np.ndarray] | None:
    """The event log as equal-length 1-D arrays (strings as numpy unicode)."""
    if events is None:
        return None
    if not isinstance(events, Mapping):
        raise InvalidParameterError(f"events must be a dict of equal-length arrays, got {type(events).__name__}")
    cols: dict[str, np.ndarray] = {}
    for name, value in events.items():
        if not isinstance(name, str) or not name or "/" in name:
            raise InvalidParameterError(f"event column names must be non-empty strings without '/', got {name!r}")
        a = np.asarray(value)
        if a.ndim != 1:
            raise InvalidParameterError(f"event column {name!r} must be 1-D, got shape {a.shape}")
        if a.dtype == object:
            if not all(isinstance(x, str) for x in a):
                raise InvalidParameterError(f"event column {name!r} holds objects that are not strings")
            a = a.astype(str)
        elif a.dtype.kind == "S":
            a = np.char.decode(a, "utf-8")
        elif a.dtype.kind not in "biufU":
            raise InvalidParameterError(f"event column {name!r} must hold numbers, bools or strings, got dtype {a.dtype}")
        cols[name] = a
    lengths = {name: len(a) for name, a in cols.items()}
    if len(set(lengths.values())) > 1:
        raise InvalidParameterError(f"event columns must have equal lengths, got {lengths}")
    return cols


def _h5_write_fields(group: Any, fields: Mapping[str, np.ndarray]) -> None:
    for name, a in fields.items():
        # Lossless gzip only where it pays; tiny datasets stay contiguous.
        kw = {"compression": "gzip", "compression_opts": 4, "shuffle": True} if a.size >= 4096 else {}
        group.create_dataset(name, data=a, **kw)


def _h5_write_events(group: Any, events: Mapping[str, np.ndarray]) -> None:
    import h5py

    g = group.create_group("events", track_order=True)  # keep the column order
    for name, a in events.items():
        if a.dtype.kind == "U":
            g.create_dataset(name, data=a.astype(object), dtype=h5py.string_dtype("utf-8"))
        else:
            g.create_dataset(name, data=a)


def save(
    path: str | os.PathLike,
    tissue: Tissue,
    *,
    cell_stress: np.ndarray | None = None,
    meta: dict | None = None,
    events: dict | None = None,
    rearranged: np.ndarray | None = None,
) -> Path:
    """Save a tissue snapshot, atomically. ``.h5``, ``.hdf5`` or ``.he5`` give HDF5; any other
    suffix gives ``.npz`` (schema in this module's docstring and docs/formats.md).

    ``cell_stress`` is (C, 2, 2) in K_A A0; ``rearranged`` (C,) bool; ``meta`` a JSON-able dict;
    ``events`` a dict of equal-length 1-D arrays (numbers, bools or strings), e.g.
    :meth:`Scene.events`. Raises InvalidParameterError for fields that do not fit the tissue.
    """
    path = Path(path)
    fields = _snapshot_fields(tissue, cell_stress, rearranged)
    meta_text = _meta_json(meta)
    ev = _event_columns(events)

    if path.suffix.lower() in HDF5_SUFFIXES:
        import h5py

        def write(tmp: str) -> None:
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = FORMAT
                f.attrs["version"] = VERSION
                if meta_text is not None:
                    f.attrs["meta"] = meta_text
                _h5_write_fields(f, fields)
                if ev is not None:
                    _h5_write_events(f, ev)

        return atomic_write(path, write)

    arrays: dict[str, Any] = {"format": np.array(FORMAT), "version": np.array(VERSION), **fields}
    if meta_text is not None:
        arrays["meta"] = np.array(meta_text)
    for name, a in (ev or {}).items():
        arrays[f"events/{name}"] = a

    def write_npz(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write_npz)


def _frame_dict(i: int, frame: Any) -> dict[str, Any]:
    if not isinstance(frame, Mapping):
        raise InvalidParameterError(f"frame {i} must be a dict with 'stretch', 'step', 'tissue', got {type(frame).__name__}")
    for key in ("stretch", "step", "tissue"):
        if key not in frame:
            raise InvalidParameterError(f"frame {i} lacks {key!r}")
    stretch, step = frame["stretch"], frame["step"]
    if isinstance(stretch, bool) or not isinstance(stretch, (int, float, np.integer, np.floating)) or not math.isfinite(stretch):
        raise InvalidParameterError(f"frame {i}: stretch must be a finite number, got {stretch!r}")
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)):
        raise InvalidParameterError(f"frame {i}: step must be an integer, got {step!r}")
    return {"stretch": float(stretch), "step": int(step), "tissue": frame["tissue"],
            "cell_stress": frame.get("cell_stress"), "rearranged": frame.get("rearranged")}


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
    import h5py

    def write(tmp: str) -> None:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = TRAJECTORY_FORMAT
            f.attrs["version"] = TRAJECTORY_VERSION
            if meta_text is not None:
                f.attrs["meta"] = meta_text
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

    return atomic_write(path, write)


def _write_npz_trajectory(path: Path, frames: Iterable[Mapping[str, Any]], ev: dict | None, meta_text: str | None) -> Path:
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


# -- reading -----------------------------------------------------------------------------------


def _sniff(path: Path) -> str:
    """``"hdf5"`` or ``"npz"`` from the file's first bytes (not its suffix)."""
    if not path.is_file():
        raise FileNotFoundError(f"no such tissue file: {path}")
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head == _HDF5_SIGNATURE:
        return "hdf5"
    if head[:4] in _ZIP_SIGNATURES:
        return "npz"
    import h5py

    if h5py.is_hdf5(path):  # an HDF5 file with a user block before the signature
        return "hdf5"
    what = "an empty file" if not head else f"{'a text' if _looks_like_text(path) else 'a binary'} file starting with {head!r}"
    raise InvalidTissueError(f"{path} is not a tissue file: it is neither .npz (zip) nor HDF5 ({what})")


def _looks_like_text(path: Path) -> bool:
    with open(path, "rb") as fh:
        chunk = fh.read(512)
    try:
        chunk.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\x00" not in chunk


def _text(value: Any) -> str | None:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "US":
        return _text(value.item())
    return value if isinstance(value, str) else None


def _version(where: str, value: Any, supported: int, what: str) -> int:
    try:
        v = np.asarray(value)
        if v.shape != () or v.dtype.kind not in "iu":
            raise ValueError
        version = int(v)
    except (TypeError, ValueError):
        shown = value.tolist() if isinstance(value, np.ndarray) else value
        raise InvalidTissueError(f"{where}: {what} version must be an integer, got {shown!r}") from None
    if version < 1:
        raise InvalidTissueError(f"{where}: {what} version {version} is not valid (versions start at 1)")
    if version > supported:
        raise InvalidTissueError(
            f"{where} has {what} version {version}; this tissue reads up to {supported} (upgrade tissue to read it)"
        )
    return version


def _meta(where: str, value: Any) -> dict[str, Any]:
    text = _text(value)
    if text is None:
        raise InvalidTissueError(f"{where}: meta must be JSON text, got {type(value).__name__}")
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidTissueError(f"{where}: meta is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise InvalidTissueError(f"{where}: meta must be a JSON object, got {type(meta).__name__}")
    return meta


def _build(where: str, data: Mapping[str, np.ndarray]) -> tuple[Tissue, dict[str, Any]]:
    """A validated tissue and its per-cell fields from a snapshot's raw arrays."""
    for key in _REQUIRED:
        if key not in data:
            raise InvalidTissueError(f"{where} lacks the field {key!r}")
    vertices, off, flat = (np.asarray(data[k]) for k in _REQUIRED)
    if vertices.ndim != 2 or vertices.shape[1:] != (2,) or vertices.dtype.kind != "f":
        raise InvalidTissueError(f"{where}: vertices must be a (V, 2) float array, got {vertices.dtype} {vertices.shape}")
    for name, a in (("cell_offsets", off), ("cell_vertices", flat)):
        if a.ndim != 1 or (a.size and a.dtype.kind not in "iu"):
            raise InvalidTissueError(f"{where}: {name} must be a 1-D integer array, got {a.dtype} {a.shape}")
    off = off.astype(np.int64)  # unsigned differences would wrap
    problem = _offsets_problem(off, len(flat))
    if problem:
        raise InvalidTissueError(f"{where}: cell_offsets is inconsistent with cell_vertices: {problem}")
    n_cells = len(off) - 1
    cells = [flat[off[c] : off[c + 1]] for c in range(n_cells)]
    try:
        if "periodic_box" in data or "corner_images" in data:
            tissue = _build_periodic(where, data, vertices, off, cells)
        else:
            tissue = Tissue.from_polygons(vertices, cells)
    except InvalidTissueError as exc:
        raise InvalidTissueError(f"{where}: {exc}") from None
    extra: dict[str, Any] = {}
    if "cell_stress" in data:
        s = np.asarray(data["cell_stress"])
        if s.shape != (n_cells, 2, 2) or s.dtype.kind != "f":
            raise InvalidTissueError(f"{where}: cell_stress must be a ({n_cells}, 2, 2) float array, got {s.dtype} {s.shape}")
        extra["cell_stress"] = s
    if "rearranged" in data:
        r = np.asarray(data["rearranged"])
        if r.shape != (n_cells,) or r.dtype != bool:
            raise InvalidTissueError(f"{where}: rearranged must be a ({n_cells},) bool array, got {r.dtype} {r.shape}")
        extra["rearranged"] = r
    return tissue, extra


def _build_periodic(where: str, data: Mapping[str, np.ndarray], vertices: np.ndarray, off: np.ndarray,
                    cells: list[np.ndarray]) -> Tissue:
    from .periodic import from_periodic_polygons

    if not all(k in data for k in _PERIODIC):
        raise InvalidTissueError(f"a periodic snapshot needs both {' and '.join(_PERIODIC)}")
    box, img = np.asarray(data["periodic_box"]), np.asarray(data["corner_images"])
    if box.shape != (2,) or box.dtype.kind != "f":
        raise InvalidTissueError(f"periodic_box must be a (2,) float array, got {box.dtype} {box.shape}")
    if img.shape != (int(off[-1]), 2) or img.dtype.kind not in "iu":
        raise InvalidTissueError(f"corner_images must be a ({int(off[-1])}, 2) integer array, got {img.dtype} {img.shape}")
    images = [img[off[c] : off[c + 1]] for c in range(len(cells))]
    return from_periodic_polygons(vertices, cells, images, (float(box[0]), float(box[1])))


def _offsets_problem(off: np.ndarray, n_flat: int) -> str | None:
    if len(off) < 2:
        return f"it has {len(off)} entries, a tissue needs at least 2 (one cell)"
    if off[0] != 0:
        return f"it starts at {off[0]}, not 0"
    down = np.flatnonzero(np.diff(off) < 0)
    if len(down):
        i = int(down[0])
        return f"it decreases at cell {i} (cell_offsets[{i}] = {off[i]} > cell_offsets[{i + 1}] = {off[i + 1]})"
    if off[-1] != n_flat:
        return f"it ends at {off[-1]} but cell_vertices has {n_flat} entries"
    return None


def _check_events(where: str, cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    lengths = {k: len(v) for k, v in cols.items()}
    if any(v.ndim != 1 for v in cols.values()) or len(set(lengths.values())) > 1:
        raise InvalidTissueError(f"{where}: event columns must be 1-D with equal lengths, got {lengths}")
    return cols


def _npz_members(path: Path) -> dict[str, np.ndarray]:
    """Every member of an ``.npz`` file, or InvalidTissueError if it cannot be read."""
    try:
        # Our own handle: np.load(path) leaks its file when the zip is corrupt.
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # corrupt archives fail in many ways (zlib, struct, unsupported method, ...)
        raise InvalidTissueError(f"{path} is not a readable tissue file (.npz; truncated or corrupt?): {exc}") from None


def _npz_snapshot(path: Path, data: Mapping[str, np.ndarray]) -> tuple[Tissue, dict[str, Any]]:
    if _text(data.get("format")) != FORMAT:
        raise InvalidTissueError(f"{path} is not a tissue snapshot (no format={FORMAT!r} field)")
    if "version" not in data:
        raise InvalidTissueError(f"{path} lacks the field 'version'")
    _version(str(path), data["version"], VERSION, "snapshot")
    tissue, extra = _build(str(path), data)
    if "meta" in data:
        extra["meta"] = _meta(str(path), data["meta"])
    events = {k.split("/", 1)[1]: v for k, v in data.items() if k.startswith("events/")}
    if events:
        extra["events"] = _check_events(str(path), events)
    return tissue, extra


def _h5_attrs(obj: Any) -> dict[str, Any]:
    return {k: obj.attrs[k] for k in obj.attrs}


def _h5_fields(group: Any) -> dict[str, np.ndarray]:
    import h5py

    return {k: group[k][()] for k in (*_REQUIRED, *_PER_CELL, *_PERIODIC) if k in group and isinstance(group[k], h5py.Dataset)}


def _h5_events(f: Any) -> dict[str, np.ndarray] | None:
    import h5py

    if "events" not in f:
        return None
    g = f["events"]
    if not isinstance(g, h5py.Group):
        raise InvalidTissueError(f"{f.filename}: 'events' must be a group of columns, got a {type(g).__name__}")
    cols: dict[str, np.ndarray] = {}
    for name, ds in g.items():
        if not isinstance(ds, h5py.Dataset):
            continue
        if h5py.check_string_dtype(ds.dtype) is not None:
            cols[name] = np.array(ds.asstr()[()].tolist(), dtype=str)
        else:
            cols[name] = ds[()]
    return cols


def _read_h5_raw(path: Path) -> dict[str, Any]:
    """Everything in a tissue HDF5 file as plain Python/numpy objects (no validation yet)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            raw: dict[str, Any] = {"attrs": _h5_attrs(f), "events": _h5_events(f)}
            if "frames" in f:
                frames = f["frames"]
                raw["frames"] = [(name, _h5_attrs(frames[name]), _h5_fields(frames[name])) for name in sorted(frames)]
            else:
                raw["fields"] = _h5_fields(f)
    except InvalidTissueError:
        raise
    except Exception as exc:  # h5py raises many types on corrupt files
        raise InvalidTissueError(f"{path} is not a readable HDF5 file (truncated or corrupt?): {exc}") from None
    return raw


def _read_npz_raw(path: Path) -> dict[str, Any]:
    """An ``.npz`` tissue file in the layout of :func:`_read_h5_raw` (frames from the
    ``frames/NNNNNN/<field>`` members, their ``stretch`` and ``step`` as attributes)."""
    data = _npz_members(path)
    attrs = {k: data[k][()] for k in ("format", "version", "meta", "n_frames") if k in data}
    events = {k.split("/", 1)[1]: v for k, v in data.items() if k.startswith("events/")} or None
    raw: dict[str, Any] = {"attrs": attrs, "events": events, "fields": data}
    frames: dict[str, tuple[dict, dict]] = {}  # name -> (attributes, fields)
    for key, value in data.items():
        parts = key.split("/")
        if parts[0] == "frames" and len(parts) == 3:
            frame_attrs, fields = frames.setdefault(parts[1], ({}, {}))
            if parts[2] in ("stretch", "step"):
                frame_attrs[parts[2]] = value[()]
            else:
                fields[parts[2]] = value
    if frames:
        raw["frames"] = [(name, *frames[name]) for name in sorted(frames)]
    return raw


def _h5_kind(path: Path, raw: dict[str, Any]) -> str:
    fmt = _text(raw["attrs"].get("format"))
    if fmt is None:
        raise InvalidTissueError(f"{path} is an HDF5 file but not a tissue file (no 'format' attribute)")
    if fmt not in (FORMAT, TRAJECTORY_FORMAT):
        raise InvalidTissueError(f"{path} has format {fmt!r}; expected {FORMAT!r} or {TRAJECTORY_FORMAT!r}")
    if "version" not in raw["attrs"]:
        raise InvalidTissueError(f"{path} lacks the 'version' attribute")
    if fmt == FORMAT:
        _version(str(path), raw["attrs"]["version"], VERSION, "snapshot")
    else:
        _version(str(path), raw["attrs"]["version"], TRAJECTORY_VERSION, "trajectory")
        if "frames" not in raw:
            raise InvalidTissueError(f"{path} is a trajectory without a 'frames' group")
    return fmt


def _frames_from_raw(path: Path, raw: dict[str, Any], which: slice | int) -> list[dict[str, Any]]:
    entries = raw["frames"]
    n = raw["attrs"].get("n_frames")
    if n is None or int(n) != len(entries):
        raise InvalidTissueError(f"{path}: n_frames = {n} but the file holds {len(entries)} frames (incomplete write?)")
    expected = [f"{i:06d}" for i in range(len(entries))]
    if [name for name, _, _ in entries] != expected:
        raise InvalidTissueError(f"{path}: frame groups must be named 000000, 000001, ...; got {[e[0] for e in entries][:5]}...")
    chosen = entries[which] if isinstance(which, slice) else [entries[which]]
    out = []
    for name, attrs, fields in chosen:
        where = f"{path} frame {name}"
        for key in ("stretch", "step"):
            if key not in attrs:
                raise InvalidTissueError(f"{where} lacks the {key!r} attribute")
        tissue, extra = _build(where, fields)
        out.append({"stretch": float(attrs["stretch"]), "step": int(attrs["step"]), "tissue": tissue, **extra})
    return out


def _run_info(path: Path, raw: dict[str, Any]) -> tuple[dict | None, dict | None]:
    meta = _meta(str(path), raw["attrs"]["meta"]) if "meta" in raw["attrs"] else None
    events = _check_events(str(path), raw["events"]) if raw["events"] is not None else None
    return meta, events


def load(path: str | os.PathLike, frame: int = -1) -> Tissue:
    """Load the tissue of a snapshot (``.npz`` or HDF5) or of one frame of a trajectory (default
    the last), validated on the way. The format is read from the file's content, not its
    name; anything that is not an intact tissue file raises :class:`InvalidTissueError`."""
    tissue, _ = load_snapshot(path, frame=frame)
    return tissue


def load_snapshot(path: str | os.PathLike, frame: int = -1) -> tuple[Tissue, dict[str, Any]]:
    """A snapshot's tissue and its other fields: ``cell_stress``, ``rearranged``, ``meta`` (a
    dict), ``events`` (a dict of arrays), each only if stored. For a trajectory, the frame
    ``frame`` (default the last) with its ``stretch`` and ``step`` and the run's meta/events."""
    path = Path(path)
    if _sniff(path) == "npz":
        raw = _read_npz_raw(path)
        if _text(raw["attrs"].get("format")) != TRAJECTORY_FORMAT:
            return _npz_snapshot(path, raw["fields"])
    else:
        raw = _read_h5_raw(path)
    kind = _h5_kind(path, raw)
    meta, events = _run_info(path, raw)
    if kind == FORMAT:
        tissue, extra = _build(str(path), raw["fields"])
    else:
        n = len(raw["frames"])
        if not isinstance(frame, (int, np.integer)) or isinstance(frame, bool) or not -n <= frame < n:
            raise InvalidParameterError(f"frame must be an integer index into the {n} frames of {path}, got {frame!r}")
        (fr,) = _frames_from_raw(path, raw, int(frame))
        tissue = fr.pop("tissue")
        extra = fr
    if meta is not None:
        extra["meta"] = meta
    if events is not None:
        extra["events"] = events
    return tissue, extra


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


# -- VTK export --------------------------------------------------------------------------------


def _frames_of(source: Any) -> list[dict[str, Any]]:
    if isinstance(source, Tissue):
        return [{"stretch": 1.0, "step": 0, "tissue": source}]
    if isinstance(source, (str, os.PathLike)):
        return list(read_trajectory(source))
    if hasattr(source, "snapshots") and hasattr(source, "summary"):
        return _result_parts(source)[0]
    if isinstance(source, Mapping):
        return [dict(source)]
    return list(source)


def vtk_mesh(tissue: Tissue, cell_stress: np.ndarray | None = None, rearranged: np.ndarray | None = None) -> Any:
    """One tissue as a ``meshio.Mesh``: points (V, 3) with z = 0; cells as ``"polygon"``
    blocks, one per run of consecutive cells with the same side count, so the VTK cell order is
    the tissue's cell order; cell_data ``area``, ``perimeter``, ``side_count`` and, if given,
    ``sigma_xx``, ``sigma_xy``, ``sigma_yy`` and ``rearranged`` (uint8)."""
    import meshio

    fields = _snapshot_fields(tissue, cell_stress, rearranged)
    v, off, flat = fields["vertices"], fields["cell_offsets"], fields["cell_vertices"]
    points = np.column_stack([v, np.zeros(len(v))])
    sides = np.diff(off)
    # Runs of equal side count: meshio wants equal-size blocks and reads runs back the same way.
    starts = np.flatnonzero(np.r_[True, sides[1:] != sides[:-1]])
    ends = np.r_[starts[1:], len(sides)]
    blocks = []
    for a, b in zip(starts, ends):
        n = int(sides[a])
        blocks.append(("polygon", flat[off[a] : off[b]].reshape(b - a, n)))
    per_cell: dict[str, np.ndarray] = {
        "area": tissue.areas(),
        "perimeter": tissue.perimeters(),
        "side_count": sides.astype(np.int64),
    }
    if "cell_stress" in fields:
        s = fields["cell_stress"]
        per_cell.update(sigma_xx=s[:, 0, 0], sigma_xy=s[:, 0, 1], sigma_yy=s[:, 1, 1])
    if "rearranged" in fields:
        per_cell["rearranged"] = fields["rearranged"].astype(np.uint8)
    cell_data = {name: [np.ascontiguousarray(arr[a:b]) for a, b in zip(starts, ends)] for name, arr in per_cell.items()}
    return meshio.Mesh(points, blocks, cell_data=cell_data)


def export_vtk(path: str | os.PathLike, frames: Any) -> Path:
    """Export frames to VTK for ParaView: one ``.vtu`` per frame (see :func:`vtk_mesh`) and a
    ``.pvd`` collection listing them with ``timestep = stretch``; returns the ``.pvd`` path.

    ``path`` is either a ``.pvd`` file (the ``.vtu`` files go beside it as
    ``<stem>_000000.vtu``, ...) or a folder (``<folder>/tissue.pvd`` and
    ``<folder>/tissue_000000.vtu``, ...). ``frames`` is a :class:`StretchResult`, a list of frame
    dicts (``stretch``, ``step``, ``tissue``, optional ``cell_stress``, ``rearranged``), a
    :class:`Tissue`, or the path of a trajectory or snapshot file. Every file is written
    atomically; the ``.pvd`` last, so it only ever lists complete ``.vtu`` files.
    """
    import meshio

    path = Path(path)
    pvd = path if path.suffix.lower() == ".pvd" else path / "tissue.pvd"
    stem = pvd.stem
    entries = []
    for i, frame in enumerate(_frames_of(frames)):
        fr = _frame_dict(i, frame)
        mesh = vtk_mesh(fr["tissue"], fr["cell_stress"], fr["rearranged"])
        name = f"{stem}_{i:06d}.vtu"
        atomic_write(pvd.parent / name, lambda tmp, m=mesh: meshio.write(tmp, m, file_format="vtu"))
        entries.append((fr["stretch"], fr["step"], name))
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for stretch, step, name in entries:
        lines.append(f'    <DataSet timestep="{stretch!r}" group="" part="0" file={quoteattr(name)}/>  <!-- step {step} -->')
    lines += ["  </Collection>", "</VTKFile>", ""]
    return atomic_write(pvd, lambda tmp: Path(tmp).write_text("\n".join(lines), encoding="utf-8"))
