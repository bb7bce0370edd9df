"""Exceptions raised by `tissue`.

Every error is a :class:`TissueError`. Bad input is also a :class:`ValueError`, so callers can
tell a malformed tissue or parameter apart from a physics event (a cell inverting, a solver not
converging) that happened during a valid run.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any


class TissueError(Exception):
    """Base class of every error `tissue` raises."""


class InvalidTissueError(TissueError, ValueError):
    """The vertices and cells given do not form a valid tissue; the message names the culprit."""


class InvalidParameterError(TissueError, ValueError):
    """A parameter is out of its domain; the message names it and its value."""


class TopologyError(TissueError):
    """A topology invariant is broken, or a topological operation is impossible here."""


class ConvergenceError(TissueError):
    """The solver reached its iteration limit; ``residual`` and ``iterations`` say where."""

    residual: float = float("nan")
    iterations: int = -1


class NumericalError(TissueError):
    """The state became unphysical during a run (NaN, inverted cell)."""

    iterations: int = -1


class NonFiniteError(NumericalError):
    """A NaN or infinity appeared; ``vertex`` names where."""

    vertex: int = -1


class InvertedCellError(NumericalError):
    """A cell's area became non-positive; ``cell`` and ``area`` name it."""

    cell: int = -1
    area: float = float("nan")


class TheoryError(TissueError, ValueError):
    """No solution of the constitutive model exists for these inputs (or they are out of its
    domain); the message says why."""


class CheckpointError(InvalidParameterError):
    """The file given as a checkpoint is missing, damaged, foreign, or from another run."""


class ThreadPoolError(TissueError, RuntimeError):
    """The engine's thread pool exists already and cannot be resized (:func:`tissue.set_num_threads`)."""


class InternalError(TissueError):
    """A bug inside tissue-core (a caught Rust panic). Please report it with the input."""


class TissueBusyError(TissueError, RuntimeError):
    """The tissue (or scene) is in use by another thread, e.g. a relaxation is running on it."""


class StorageError(TissueError, OSError):
    """A file could not be written (a full disk, no permission); ``errno`` says why. The
    previous version of the file, if any, is kept."""


class TissueFileNotFoundError(TissueError, FileNotFoundError):
    """A tissue file, checkpoint or output named does not exist."""


#: What the binding says when an object is borrowed by a call running in another thread.
_BORROW_MESSAGES = frozenset({"Already borrowed", "Already mutably borrowed"})


def _translate_busy(f: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(f)
    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            return f(*args, **kwargs)
        except RuntimeError as exc:
            if type(exc) is RuntimeError and str(exc) in _BORROW_MESSAGES:
                raise TissueBusyError(
                    "this tissue is in use by another thread (a relaxation or solve is running on it); "
                    "wait for it to finish, or give each thread its own tissue.copy()"
                ) from None
            raise

    return call


def busy_aware(cls: type) -> type:
    """Class decorator: every method and property of ``cls`` raises :class:`TissueBusyError`
    instead of the binding's bare "Already borrowed" RuntimeError when its engine object is in
    use by another thread."""
    for name, attr in list(vars(cls).items()):
        if name.startswith("__") and name not in ("__copy__", "__deepcopy__"):  # copies read the engine too
            continue
        if isinstance(attr, property):
            setattr(
                cls,
                name,
                property(
                    *(None if f is None else _translate_busy(f) for f in (attr.fget, attr.fset, attr.fdel)),
                    doc=attr.__doc__,
                ),
            )
        elif isinstance(attr, (staticmethod, classmethod)):
            setattr(cls, name, type(attr)(_translate_busy(attr.__func__)))
        elif callable(attr):
            setattr(cls, name, _translate_busy(attr))
    return cls


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP stopped a long run (e.g. :func:`tissue.uniaxial_stretch`).
    It is a KeyboardInterrupt, so a loop over runs stops too; ``result`` holds what was
    computed up to the last completed step (its checkpoint, if any, is written) and
    ``signal`` the number of the signal that stopped it (``signal.SIGINT`` for Ctrl-C)."""

    def __init__(self, message: str, result: Any = None, signal: int = 2):
        super().__init__(message)
        self.result = result
        self.signal = signal

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (str(self), self.result, self.signal))


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (what a batch scheduler sends, what a closed terminal sends) arrived
    while a run was going: raised by the handlers :func:`tissue.uniaxial_stretch` and
    ``tissue stretch`` install for the run, so that the run ends as on Ctrl-C (checkpoint,
    partial results, :class:`RunInterrupted`). ``signal`` is its number."""

    def __init__(self, signal: int):
        super().__init__(f"terminated by signal {signal}")
        self.signal = signal

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.signal,))


class TissueWarning(UserWarning):
    """Something went wrong that lost nothing computed, e.g. a checkpoint that could not be
    written (a full disk) while the run itself went on."""
