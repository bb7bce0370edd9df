"""Atomic writes and the one JSON encoder every file of a run goes through.

A file is written to a temporary file in the same folder and renamed onto its name, so a run
killed mid-write leaves either the old file or the new one, never a mix (docs/robustness.md).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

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


def remove_stale_temporaries(path: str | os.PathLike) -> None:
    """Delete what a write of ``path`` killed half-way left behind (the temporary files of
    :func:`atomic_write`, named ``.NAME.*``); the file itself is never touched."""
    path = Path(path)
    for tmp in path.parent.glob(f".{path.name}.*"):
        tmp.unlink(missing_ok=True)


def json_default(o: Any) -> Any:
    """``default=`` for :func:`json.dumps`: numpy scalars and arrays as Python numbers and
    lists, paths as strings, sets as sorted lists, and anything else ``float()`` takes as a float."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, (set, frozenset)):
        return sorted(o)
    try:
        return float(o)
    except (TypeError, ValueError):
        raise TypeError(f"Object of type {type(o).__name__} is not JSON serializable") from None
