"""Checkpoints: the exact state of a long run, written atomically, read back bit for bit.

A checkpoint is one ``.npz`` file (``allow_pickle`` off) holding

- ``format`` = "tissue-checkpoint", ``version``, ``kind`` (what run wrote it, e.g. "stretch");
- ``meta``: a JSON text of scalars and small lists (Python floats round-trip through JSON
  exactly: ``repr`` is the shortest string that reads back to the same double);
- arrays under their own names, stored with their dtype;
- byte blobs (``Tissue.to_state``, ``Scene.to_state``) as ``uint8`` arrays named ``blob:NAME``.

It is written to a temporary file in the same folder, flushed to disk and renamed over the old
one, so a run killed at any instant leaves either the previous checkpoint or the new one, never
a mix (docs/robustness.md).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CheckpointError
from .atomic import atomic_write, remove_stale_temporaries

FORMAT = "tissue-checkpoint"
VERSION = 1
_BLOB = "blob:"


def write(
    path: str | os.PathLike, kind: str, meta: dict[str, Any], arrays: dict[str, np.ndarray], blobs: dict[str, bytes]
) -> Path:
    """Write a checkpoint atomically (temporary file, fsync, rename)."""
    payload: dict[str, np.ndarray] = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "kind": np.array(kind),
        "meta": np.array(json.dumps(meta, allow_nan=True)),
    }
    for name, a in arrays.items():
        payload[name] = np.asarray(a)
    for name, b in blobs.items():
        payload[_BLOB + name] = np.frombuffer(b, dtype=np.uint8)

    def save(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **payload)
            f.flush()
            os.fsync(f.fileno())

    path = Path(path)
    remove_stale_temporaries(path)
    return atomic_write(path, save, suffix=".npz")


def read(path: str | os.PathLike, kind: str) -> tuple[dict[str, Any], dict[str, np.ndarray], dict[str, bytes]]:
    """(meta, arrays, blobs) of the checkpoint at ``path``; CheckpointError if it is not an
    intact checkpoint of ``kind`` in this format version."""
    path = Path(path)
    if path.is_dir():
        raise CheckpointError(f"{path} is a folder, not a checkpoint")
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        with open(path, "rb") as f, np.load(f, allow_pickle=False) as z:  # our handle: closed on errors too
            data = {name: z[name] for name in z.files}
    except Exception as exc:  # a damaged archive fails in many ways (zlib, tokenize, NotImplementedError, ...)
        raise CheckpointError(f"{path} is not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    if str(data.get("format", "")) != FORMAT:
        raise CheckpointError(f"{path} is not a tissue checkpoint")
    try:
        version = int(data.get("version", -1))
    except (TypeError, ValueError):
        raise CheckpointError(f"{path}: its version is not an integer") from None
    if version != VERSION:
        raise CheckpointError(f"{path} is checkpoint version {version}; this tissue reads {VERSION}")
    if str(data.get("kind", "")) != kind:
        raise CheckpointError(f"{path} is a checkpoint of a {str(data.get('kind'))!r} run, not of a {kind!r} run")
    try:
        meta = json.loads(str(data.pop("meta")))
    except (KeyError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: damaged run state ({exc})") from None
    for key in ("format", "version", "kind"):
        data.pop(key)
    blobs = {name[len(_BLOB) :]: a.tobytes() for name, a in data.items() if name.startswith(_BLOB)}
    arrays = {name: a for name, a in data.items() if not name.startswith(_BLOB)}
    return meta, arrays, blobs
