"""Atomic writes and the one JSON encoder every file of a run goes through.

A file is written to a temporary file in the same folder and renamed onto its name, so a run
killed mid-write leaves either the old file or the new one, never a mix (docs/robustness.md).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidParameterError, StorageError, TissueError

_UMASK = os.umask(0)  # read once (os.umask can only be read by setting it)
os.umask(_UMASK)


def atomic_write(path: str | os.PathLike, write: Any, suffix: str = "") -> Path:
    """Call ``write(tmp_path)`` then rename the temporary file onto ``path``. A failure of the
    file system (a full disk, no permission) is one :class:`StorageError` naming the file; the
    previous file, if any, is kept and the temporary file removed."""
    path = Path(path)
    tmp: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix or path.suffix)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
        write(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, TissueError):
            kept = " (the previous file is kept)" if path.exists() else ""
            raise StorageError(exc.errno, f"could not write {path}: {exc.strerror or exc}{kept}") from None
        raise
    return path


def write_bytes(path: str | os.PathLike, data: bytes | bytearray | memoryview) -> None:
    """Write ``data`` to ``path`` and fsync it (plain Python I/O: an error is an OSError)."""
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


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


#: The lock file a command holds in its output folder for as long as it runs.
LOCK_NAME = ".tissue.lock"


def check_writable(path: str | os.PathLike, what: str) -> None:
    """Refuse, before any work, a file that could not be written later: ``path`` a folder, or
    in a folder that cannot be created or written (InvalidParameterError, StorageError)."""
    path = Path(path)
    if path.is_dir():
        raise InvalidParameterError(f"{what} {path} is a folder; give a file name (e.g. {path / 'checkpoint.npz'})")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise StorageError(exc.errno, f"{what} {path} cannot be written: {exc.strerror or exc}") from None


@contextlib.contextmanager
def _locked(path: Path, busy: str) -> Iterator[Path]:
    """Hold ``fcntl.flock`` on the lock file ``path`` (which holds the owner's pid) for the
    ``with`` block; InvalidParameterError ``busy`` (with the owner's pid) if another holds it.
    The file is removed on the way out, so no lock naming a finished process stays behind (a
    kill -9 leaves it, unlocked: the next run takes it over)."""
    while True:
        try:
            fh = open(path, "a+")  # noqa: SIM115 (held, locked, for the caller's with block; closed below)
        except OSError as exc:
            raise StorageError(exc.errno, f"cannot create the lock {path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            owner = fh.read().strip() or "?"
            fh.close()
            raise InvalidParameterError(busy.format(pid=owner)) from None
        try:
            same = os.fstat(fh.fileno()).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        fh.close()  # the holder before us removed the file as we opened it: take the new one
    try:
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        yield path
    finally:
        with contextlib.suppress(OSError):
            path.unlink()  # while still locked: nobody can be holding the file we remove
        fh.close()  # closing releases the lock


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` (``fcntl.flock`` of ``folder/.tissue.lock``, which
    holds the owner's pid) for the ``with`` block: a second run into the same folder gets an
    InvalidParameterError naming the pid that holds it, instead of the two runs deleting each
    other's temporary files. The lock dies with the process (kill -9 included), and the file
    is removed when the block ends."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StorageError(exc.errno, f"cannot create the folder {folder}: {exc.strerror or exc}") from None
    with _locked(
        folder / LOCK_NAME, f"{folder} is in use by another run (pid {{pid}}): wait for it or choose another --out"
    ) as path:
        yield path


@contextlib.contextmanager
def file_lock(path: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive lock on the file ``path`` (a checkpoint) for the ``with`` block, in the
    lock file ``.NAME-lock`` beside it: two runs resuming one checkpoint, from Python or from
    ``tissue stretch`` (which takes it too), cannot both write it; the second gets an
    InvalidParameterError naming the first's pid."""
    path = Path(path)
    with _locked(
        path.parent / f".{path.name}-lock",
        f"{path} is in use by another run (pid {{pid}}): wait for it, or give this run another checkpoint",
    ) as lock:
        yield lock
