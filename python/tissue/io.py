"""Reading and writing tissues and runs.

Snapshot schema (``.npz``, version 1):

=================  =========  ===============================================================
key                shape      meaning
=================  =========  ===============================================================
``format``         ()         the string ``"tissue-snapshot"``
``version``        ()         schema version (int)
``vertices``       (V, 2)     vertex positions, sqrt(A0)
``cell_offsets``   (C + 1,)   cell c is ``cell_vertices[cell_offsets[c]:cell_offsets[c+1]]``
``cell_vertices``  (sum n_c,) counterclockwise vertex indices of every cell
``cell_stress``    (C, 2, 2)  optional: Eq (6) stress, K_A A0
``meta``           ()         optional: JSON text (parameters, stretch, step, ...)
=================  =========  ===============================================================

Files are written atomically: to a temporary file in the same folder, then renamed, so a run
killed mid-write never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ._tissue import Tissue
from .errors import InvalidTissueError

FORMAT = "tissue-snapshot"
VERSION = 1


def atomic_write(path: str | os.PathLike, write: Any, suffix: str = "") -> Path:
    """Call ``write(tmp_path)`` then rename the temporary file onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix or path.suffix)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def save(path: str | os.PathLike, tissue: Tissue, *, cell_stress: np.ndarray | None = None, meta: dict | None = None) -> Path:
    """Save a tissue snapshot as ``.npz`` (schema in this module's docstring)."""
    offsets, flat = tissue._core.cells_csr()
    arrays: dict[str, Any] = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "vertices": tissue.vertices,
        "cell_offsets": offsets.astype(np.int64),
        "cell_vertices": flat.astype(np.int64),
    }
    if cell_stress is not None:
        arrays["cell_stress"] = np.asarray(cell_stress, dtype=float)
    if meta is not None:
        arrays["meta"] = np.array(json.dumps(meta, default=float))

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def load(path: str | os.PathLike) -> Tissue:
    """Load a snapshot written by :func:`save` into a :class:`Tissue` (validated on the way)."""
    tissue, _ = load_snapshot(path)
    return tissue


def load_snapshot(path: str | os.PathLike) -> tuple[Tissue, dict[str, Any]]:
    """A snapshot's tissue and its other fields (``cell_stress``, ``meta`` as a dict)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such snapshot: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise InvalidTissueError(f"{path} is not a readable tissue snapshot (.npz): {exc}") from None
    if str(data.get("format", "")) != FORMAT:
        raise InvalidTissueError(f"{path} is not a tissue snapshot (no format={FORMAT!r} field)")
    if int(data["version"]) > VERSION:
        raise InvalidTissueError(f"{path} has snapshot version {int(data['version'])}; this tissue reads up to {VERSION}")
    for key in ("vertices", "cell_offsets", "cell_vertices"):
        if key not in data:
            raise InvalidTissueError(f"{path} lacks the field {key!r}")
    off, flat = data["cell_offsets"], data["cell_vertices"]
    if off.ndim != 1 or len(off) < 2 or off[0] != 0 or np.any(np.diff(off) < 0) or off[-1] != len(flat):
        raise InvalidTissueError(f"{path}: cell_offsets is inconsistent with cell_vertices")
    cells = [flat[off[c] : off[c + 1]] for c in range(len(off) - 1)]
    tissue = Tissue.from_polygons(data["vertices"], cells)
    extra: dict[str, Any] = {}
    if "cell_stress" in data:
        extra["cell_stress"] = data["cell_stress"]
    if "meta" in data:
        extra["meta"] = json.loads(str(data["meta"]))
    return tissue, extra
