"""Argument checks shared by every floor: each returns the clean value or raises an
InvalidParameterError / InvalidTissueError that names the argument and the value it had."""

from __future__ import annotations

import difflib
import functools
import inspect
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

import numpy as np

from .errors import InvalidParameterError, InvalidTissueError


def _real_array(name: str, value: Any) -> np.ndarray:
    try:
        a = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InvalidTissueError(f"{name} could not be read as an array: {exc}") from None
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InvalidTissueError(f"{name} must hold real numbers, got dtype {a.dtype}")
    return a


def as_vertices(vertices: Any) -> np.ndarray:
    """Vertex positions as a C-contiguous float64 (V, 2) array, or InvalidTissueError."""
    a = _real_array("vertices", vertices)
    if a.ndim != 2 or a.shape[1] != 2:
        raise InvalidTissueError(f"vertices must have shape (V, 2), got {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


def as_cells(cells: Any) -> list[list[int]]:
    """Cells as lists of vertex indices, or InvalidTissueError naming the bad cell."""
    if isinstance(cells, np.ndarray) and cells.ndim == 2:
        cells = list(cells)
    if isinstance(cells, (str, bytes)) or not isinstance(cells, (Sequence, np.ndarray)):
        raise InvalidTissueError(f"cells must be a sequence of vertex-index lists, got {type(cells).__name__}")
    out = []
    for c, cell in enumerate(cells):
        try:
            a = np.asarray(cell)
        except Exception:
            raise InvalidTissueError(f"cell {c} is not a list of vertex indices") from None
        if a.ndim != 1:
            raise InvalidTissueError(f"cell {c} must be a flat list of vertex indices, got shape {a.shape}")
        if a.size and (a.dtype == bool or not np.issubdtype(a.dtype, np.integer)):
            raise InvalidTissueError(f"cell {c} has non-integer vertex indices (dtype {a.dtype})")
        out.append([int(i) for i in a])
    return out


def check_parameter(name: str, value: Any, *, positive: bool = False, allow_zero: bool = True) -> float:
    """A finite float parameter, or InvalidParameterError naming it."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InvalidParameterError(f"{name} must be finite, got {v}")
    if (positive and v <= 0 and not (allow_zero and v == 0)) or v < 0:
        raise InvalidParameterError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v}")
    return v


def index(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InvalidParameterError(f"{name} must be a non-negative integer index, got {value!r}")
    return int(value)


def positive_int(name: str, v: object) -> int:
    """A positive integer (not a bool), or InvalidParameterError naming it."""
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise InvalidParameterError(f"{name} must be a positive integer, got {v!r}")
    return int(v)


def even_int(name: str, v: object, minimum: int = 2, even: bool = False) -> int:
    """An integer >= ``minimum`` (even if ``even``), or InvalidParameterError naming it."""
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum or (even and v % 2):
        need = f"an {'even ' if even else ''}integer >= {minimum}"
        raise InvalidParameterError(f"{name} must be {need}, got {v!r}")
    return int(v)


def check_keywords(what: str, given: Iterable[str], valid: Iterable[str], noun: str = "argument") -> None:
    """Raise InvalidParameterError for the first name in ``given`` that is not in ``valid``,
    naming the nearest valid one (a typo such as ``lenght`` for ``length``)."""
    known = list(valid)
    for name in given:
        if name not in known:
            near = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
            hint = f"did you mean {near[0]!r}?" if near else f"the valid ones are {', '.join(sorted(known))}"
            raise InvalidParameterError(f"{what} got an unknown {noun} {name!r}; {hint}")


F = TypeVar("F", bound=Callable[..., Any])


def checked_keywords(fn: F) -> F:
    """Decorate a public function so that an unknown keyword argument raises
    InvalidParameterError naming the nearest valid one, instead of Python's plain TypeError."""
    params = inspect.signature(fn).parameters.values()
    names = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        check_keywords(f"{fn.__name__}()", kwargs, names)
        return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
