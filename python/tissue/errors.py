"""Exceptions raised by `tissue`.

Every error is a :class:`TissueError`. Bad input is also a :class:`ValueError`, so callers can
tell a malformed tissue or parameter apart from a physics event (a cell inverting, a solver not
converging) that happened during a valid run.
"""

from __future__ import annotations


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
