"""Snapshots: one tissue with its per-cell fields, in ``.npz`` or HDF5, and the readers of
every tissue file (snapshots and trajectories share the field layout and the checks).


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
``cell_<param>``   (C,)       optional: a per-cell parameter (``cell_area_stiffness``,
                              ``cell_area0``, ``cell_kappa``, ``cell_chi``), NaN where the cell
                              takes the model's; written when some cell has its own
                              (docs/heterogeneity.md)
``meta``           ()         optional: JSON text (parameters, stretch, step, ...)
``events/<col>``   (N,)       optional: the transition log, one equal-length array per column
``periodic_box``   (2,)       periodic tissues only: the box (Lx, Ly), sqrt(A0)
``corner_images``  (sum n_c, 2) periodic tissues only: integer image of every cell corner, so
                              corner j of cell c sits at vertices[v] + image * (Lx, Ly)
=================  =========  ===============================================================

In ``.npz`` every field is an array of that name; in HDF5 ``format``, ``version`` and ``meta``
are attributes of the root group and the rest are datasets (``events`` a group).

Every reader checks what it reads and raises :class:`InvalidTissueError` naming the file and
the problem for anything else.
"""

from __future__ import annotations

import hashlib
import io
import itertools
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .._tissue import Tissue
from ..builders import from_periodic_polygons
from ..errors import InvalidParameterError, InvalidTissueError, TissueError, TissueFileNotFoundError
from .atomic import atomic_write, json_default, write_bytes

FORMAT = "tissue-snapshot"
TRAJECTORY_FORMAT = "tissue-trajectory"
VERSION = 1
TRAJECTORY_VERSION = 1
HDF5_SUFFIXES = (".h5", ".hdf5", ".he5")

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_ZIP_SIGNATURES = (b"PK\x03\x04", b"PK\x05\x06")  # a member first, or an empty archive
#: The HDF5 files this package writes start with a 512-byte user block holding this magic and
#: the SHA-256 of every byte after the block. It is checked before the HDF5 library parses
#: anything: a damaged HDF5 file can hang the library (docs/formats.md, docs/robustness.md).
_SEAL_MAGIC = b"tissue-hdf5-sha256 "
_SEAL_LEN = len(_SEAL_MAGIC) + 64 + 1  # magic, hex digest, newline; the digest covers every byte after
_USERBLOCK = 512
_image_names = itertools.count()
_REQUIRED = ("vertices", "cell_offsets", "cell_vertices")
_PER_CELL = ("cell_stress", "rearranged")
#: Per-cell parameter fields: ``cell_<name>`` for each of Tissue.CELL_PARAMETERS.
_PARAM_FIELDS = tuple(f"cell_{name}" for name in Tissue.CELL_PARAMETERS)
_PERIODIC = ("periodic_box", "corner_images")


# -- writing -----------------------------------------------------------------------------------


def _meta_json(meta: Mapping | None) -> str | None:
    if meta is None:
        return None
    if not isinstance(meta, Mapping):
        raise InvalidParameterError(f"meta must be a dict, got {type(meta).__name__}")
    try:
        return json.dumps(dict(meta), default=json_default)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"meta could not be written as JSON: {exc}") from None


def _snapshot_fields(
    tissue: Tissue, cell_stress: Any, rearranged: Any, where: str = "", readable: bool = True
) -> dict[str, np.ndarray]:
    """The array fields of one snapshot, checked against the tissue, and (``readable``) that
    :func:`load` would read them back."""
    if not isinstance(tissue, Tissue):
        raise InvalidParameterError(f"{where}tissue must be a tissue.Tissue, got {type(tissue).__name__}")
    offsets, flat = tissue.cells_csr()
    out = {
        "vertices": np.ascontiguousarray(tissue.vertices, dtype=np.float64),
        "cell_offsets": offsets.astype(np.int64),
        "cell_vertices": flat.astype(np.int64),
    }
    box = tissue.periodic_box()
    if box is not None:
        # Unwrapped corners minus stored positions are whole boxes: the corner images.
        _, corners = tissue.cell_polygons_csr()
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
    for name, values in tissue.own_cell_parameters().items():
        out[f"cell_{name}"] = values
    if readable:
        _check_readable(where, out)
    return out


def _check_readable(where: str, fields: Mapping[str, np.ndarray]) -> None:
    """Refuse to write what :func:`load` would refuse: the reader's own validation
    (:func:`_build`) run on the fields about to be written, so that every file a writer makes
    reads back. A tissue the engine holds can be invalid as a snapshot (vertices moved by hand
    until a cell inverts, cells overlapping); its exact state, valid or not, is
    :meth:`Tissue.to_state` (or pickle)."""
    try:
        _build("the snapshot", fields)
    except InvalidTissueError as exc:
        raise InvalidTissueError(
            f"{where}this tissue cannot be written as a snapshot, because reading it back would fail: "
            f"{str(exc).removeprefix('the snapshot: ')}; Tissue.to_state() or pickle keeps any state, valid or not"
        ) from None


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
            raise InvalidParameterError(
                f"event column {name!r} must hold numbers, bools or strings, got dtype {a.dtype}"
            )
        cols[name] = a
    lengths = {name: len(a) for name, a in cols.items()}
    if len(set(lengths.values())) > 1:
        raise InvalidParameterError(f"event columns must have equal lengths, got {lengths}")
    return cols


def _h5_write_header(f: Any, fmt: str, version: int, meta_text: str | None) -> None:
    """The root attributes every tissue HDF5 file starts with: format, version, meta (JSON)."""
    f.attrs["format"] = fmt
    f.attrs["version"] = version
    if meta_text is not None:
        f.attrs["meta"] = meta_text


def _h5_write_fields(group: Any, fields: Mapping[str, np.ndarray]) -> None:
    for name, a in fields.items():
        # Lossless gzip only where it pays; every dataset checksummed (fletcher32, chunked).
        kw = {"compression": "gzip", "compression_opts": 4, "shuffle": True} if a.size >= 4096 else {}
        group.create_dataset(name, data=a, fletcher32=a.size > 0, **kw)


def write_h5(path: str | os.PathLike, fill: Any) -> Path:
    """Write an HDF5 tissue file atomically: ``fill(f)`` writes the content into an in-memory
    HDF5 file, whose image is sealed with the SHA-256 of its bytes in the user block and
    written with plain Python I/O (so a full disk is one StorageError, and the HDF5 library
    never does I/O on a failing disk)."""
    name = f"tissue-image-{os.getpid()}-{next(_image_names)}.h5"
    with h5py.File(name, "w", driver="core", backing_store=False, userblock_size=_USERBLOCK) as f:
        fill(f)
        f.flush()
        # The image starts at the superblock; the user block it reserves goes in front.
        image = bytearray(_USERBLOCK) + f.id.get_file_image()
    seal = _SEAL_MAGIC + hashlib.sha256(memoryview(image)[_SEAL_LEN:]).hexdigest().encode() + b"\n"
    image[:_SEAL_LEN] = seal
    return atomic_write(path, lambda tmp: write_bytes(tmp, image))


def reseal_h5(path: str | os.PathLike) -> Path:
    """Seal again an HDF5 tissue file that was edited in place with another HDF5 tool (its
    content then no longer matches the checksum, and the readers refuse it as damaged):
    recompute the SHA-256 in its user block, atomically. Only for edits you made on purpose."""
    path = Path(path)
    data = bytearray(path.read_bytes())
    if not data.startswith(_SEAL_MAGIC):
        raise InvalidParameterError(f"{path} is not a sealed tissue HDF5 file")
    data[:_SEAL_LEN] = _SEAL_MAGIC + hashlib.sha256(memoryview(data)[_SEAL_LEN:]).hexdigest().encode() + b"\n"
    return atomic_write(path, lambda tmp: write_bytes(tmp, data))


def _h5_image(path: Path) -> bytes | None:
    """The bytes of a sealed HDF5 file, checked against its SHA-256 (InvalidTissueError if
    any byte differs), or None for an HDF5 file without the seal (older versions of this
    package, other programs, a user block of their own: read unchecked)."""
    with open(path, "rb") as fh:
        data = fh.read()
    if not data.startswith(_SEAL_MAGIC):
        return None
    stored = data[len(_SEAL_MAGIC) : len(_SEAL_MAGIC) + 64]
    if len(data) <= _USERBLOCK or hashlib.sha256(memoryview(data)[_SEAL_LEN:]).hexdigest().encode() != stored:
        raise InvalidTissueError(
            f"{path} is damaged: its content does not match the SHA-256 checksum written with it "
            "(truncated or corrupt file)"
        )
    return data


def _h5_write_events(group: Any, events: Mapping[str, np.ndarray]) -> None:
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
    if isinstance(path, Tissue):
        raise InvalidParameterError("save(path, tissue): the path comes first, got a tissue.Tissue as the path")
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidParameterError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    path = Path(path)
    fields = _snapshot_fields(tissue, cell_stress, rearranged)
    meta_text = _meta_json(meta)
    ev = _event_columns(events)

    if path.suffix.lower() in HDF5_SUFFIXES:

        def fill(f: Any) -> None:
            _h5_write_header(f, FORMAT, VERSION, meta_text)
            _h5_write_fields(f, fields)
            if ev is not None:
                _h5_write_events(f, ev)

        return write_h5(path, fill)

    arrays: dict[str, Any] = {"format": np.array(FORMAT), "version": np.array(VERSION), **fields}
    if meta_text is not None:
        arrays["meta"] = np.array(meta_text)
    for name, a in (ev or {}).items():
        arrays[f"events/{name}"] = a

    def write_npz(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write_npz)


# -- reading -----------------------------------------------------------------------------------


def _sniff(path: Path) -> str:
    """``"hdf5"`` or ``"npz"`` from the file's first bytes (not its suffix)."""
    if path.is_dir():
        raise InvalidParameterError(f"{path} is a folder, not a tissue file")
    if not path.is_file():
        raise TissueFileNotFoundError(f"no such tissue file: {path}")
    with open(path, "rb") as fh:
        head = fh.read(len(_SEAL_MAGIC))
    if head[:8] == _HDF5_SIGNATURE or head == _SEAL_MAGIC:
        return "hdf5"
    head = head[:8]
    if head[:4] in _ZIP_SIGNATURES:
        return "npz"
    if h5py.is_hdf5(path):  # an HDF5 file with a user block before the signature
        return "hdf5"
    what = (
        "an empty file"
        if not head
        else f"{'a text' if _looks_like_text(path) else 'a binary'} file starting with {head!r}"
    )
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
        raise InvalidTissueError(
            f"{where}: vertices must be a (V, 2) float array, got {vertices.dtype} {vertices.shape}"
        )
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
            raise InvalidTissueError(
                f"{where}: cell_stress must be a ({n_cells}, 2, 2) float array, got {s.dtype} {s.shape}"
            )
        extra["cell_stress"] = s
    if "rearranged" in data:
        r = np.asarray(data["rearranged"])
        if r.shape != (n_cells,) or r.dtype != bool:
            raise InvalidTissueError(f"{where}: rearranged must be a ({n_cells},) bool array, got {r.dtype} {r.shape}")
        extra["rearranged"] = r
    own = {}
    for field in _PARAM_FIELDS:
        if field in data:
            a = np.asarray(data[field])
            if a.shape != (n_cells,) or a.dtype.kind != "f":
                raise InvalidTissueError(
                    f"{where}: {field} must be a ({n_cells},) float array, got {a.dtype} {a.shape}"
                )
            own[field.removeprefix("cell_")] = a
    if own:
        try:
            tissue.set_own_cell_parameters(own)
        except TissueError as exc:
            raise InvalidTissueError(f"{where}: {exc}") from None
    return tissue, extra


def _build_periodic(
    where: str, data: Mapping[str, np.ndarray], vertices: np.ndarray, off: np.ndarray, cells: list[np.ndarray]
) -> Tissue:
    if not all(k in data for k in _PERIODIC):
        raise InvalidTissueError(f"a periodic snapshot needs both {' and '.join(_PERIODIC)}")
    box, img = np.asarray(data["periodic_box"]), np.asarray(data["corner_images"])
    if box.shape != (2,) or box.dtype.kind != "f":
        raise InvalidTissueError(f"periodic_box must be a (2,) float array, got {box.dtype} {box.shape}")
    if img.shape != (int(off[-1]), 2) or img.dtype.kind not in "iu":
        raise InvalidTissueError(
            f"corner_images must be a ({int(off[-1])}, 2) integer array, got {img.dtype} {img.shape}"
        )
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
    return {
        k: group[k][()]
        for k in (*_REQUIRED, *_PER_CELL, *_PARAM_FIELDS, *_PERIODIC)
        if k in group and isinstance(group[k], h5py.Dataset)
    }


def _h5_events(f: Any) -> dict[str, np.ndarray] | None:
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
    image = _h5_image(path)
    try:
        with h5py.File(path if image is None else io.BytesIO(image), "r") as f:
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
        raise InvalidTissueError(
            f"{path}: frame groups must be named 000000, 000001, ...; got {[e[0] for e in entries][:5]}..."
        )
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

    def single(what: str) -> None:  # a snapshot is one frame: index 0 or -1
        if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or frame not in (0, -1):
            raise InvalidParameterError(f"frame must be 0 or -1 for {path}, {what} of one tissue; got {frame!r}")

    if _sniff(path) == "npz":
        raw = _read_npz_raw(path)
        if _text(raw["attrs"].get("format")) != TRAJECTORY_FORMAT:
            single("a snapshot")
            return _npz_snapshot(path, raw["fields"])
    else:
        raw = _read_h5_raw(path)
    kind = _h5_kind(path, raw)
    meta, events = _run_info(path, raw)
    if kind == FORMAT:
        single("a snapshot")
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
