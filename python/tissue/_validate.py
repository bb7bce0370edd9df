"""Argument checks shared by every floor: each returns the clean value or raises an
InvalidParameterError / InvalidTissueError that names the argument and the value it had."""

from __future__ import annotations

import difflib
import functools
import inspect
import math
import numbers
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

import numpy as np

from . import _core
from .errors import InvalidParameterError, InvalidTissueError


def _real_array(name: str, value: Any) -> np.ndarray:
    if np.ma.is_masked(value):  # np.asarray would drop the mask and keep the hidden values
        raise InvalidTissueError(f"{name} is a masked array with masked entries; fill or drop them first")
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


_INT64_MAX = np.iinfo(np.int64).max


def indices_of(values: Any, describe: str, error: type[Exception] = InvalidParameterError) -> np.ndarray:
    """A 1-d int64 array of the integer indices ``values``, or ``error`` naming the real
    problem: not integers (floats, booleans), or an integer too large for any index (a Python
    int past 2**63 makes numpy's array float or object, which is not a "non-integer")."""
    try:
        a = np.asarray(values)
    except Exception:
        raise error(f"{describe} is not a list of integer indices") from None
    if a.ndim != 1:
        raise error(f"{describe} must be a flat list of integer indices, got shape {a.shape}")
    if a.size == 0:
        return a.astype(np.int64)
    if a.dtype.kind == "u" and int(a.max()) > _INT64_MAX:
        raise error(f"{describe} has index {int(a.max())} out of range")
    if a.dtype.kind in "iu":
        return a.astype(np.int64)
    items = values if isinstance(values, (list, tuple)) else a.tolist()
    if all(isinstance(i, (int, np.integer)) and not isinstance(i, (bool, np.bool_)) for i in items):
        big = next(int(i) for i in items if not -_INT64_MAX <= int(i) <= _INT64_MAX)
        raise error(f"{describe} has index {big} out of range")
    kind = "booleans" if a.dtype == bool else f"non-integer indices (dtype {a.dtype})"
    raise error(f"{describe} has {kind}")


def as_cells(cells: Any) -> list[list[int]]:
    """Cells as lists of vertex indices, or InvalidTissueError naming the bad cell."""
    if isinstance(cells, np.ndarray) and cells.ndim == 2:
        cells = list(cells)
    if isinstance(cells, (str, bytes)) or not isinstance(cells, (Sequence, np.ndarray)):
        raise InvalidTissueError(f"cells must be a sequence of vertex-index lists, got {type(cells).__name__}")
    return [indices_of(cell, f"cell {c}", InvalidTissueError).tolist() for c, cell in enumerate(cells)]


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number: a Python or numpy int or float (or a 0-d numeric
    array), not a bool, a string or a container that float() would also take."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    return isinstance(value, (numbers.Real, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def finite(name: str, value: Any) -> float:
    """A finite float of any sign (a displacement), or InvalidParameterError naming it."""
    if not is_real(value):
        raise InvalidParameterError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InvalidParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InvalidParameterError(f"{name} must be finite, got {v}")
    return v


def check_parameter(name: str, value: Any, *, positive: bool = False, allow_zero: bool = True) -> float:
    """A finite float parameter, or InvalidParameterError naming it."""
    v = finite(name, value)
    if (positive and v <= 0 and not (allow_zero and v == 0)) or v < 0:
        raise InvalidParameterError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v}")
    return v


def index(name: str, value: Any, size: int | None = None, what: str = "") -> int:
    """A non-negative integer index (below ``size`` if given: ``what`` names the range)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InvalidParameterError(f"{name} must be a non-negative integer index, got {value!r}")
    if size is not None and value >= size:
        raise InvalidParameterError(f"{name} {value} out of range ({size} {what})")
    return int(value)


def index_list(name: str, values: Any, size: int, what: str) -> list[int]:
    """A list of indices below ``size`` (e.g. vertices), or InvalidParameterError naming the bad one."""
    if isinstance(values, (str, bytes)) or np.ma.is_masked(values):
        raise InvalidParameterError(f"{name} must be a list of integer indices, got {values!r}")
    try:
        items = list(values)
    except TypeError:
        raise InvalidParameterError(f"{name} must be a list of integer indices, got {values!r}") from None
    return [index(f"{name} entry", v, size, what) for v in items]


def is_int(value: Any) -> bool:
    """Whether ``value`` is an integer (Python or numpy, or a 0-d integer array), not a bool."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    return isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, (bool, np.bool_))


def positive_int(name: str, v: object) -> int:
    """A positive integer (not a bool), or InvalidParameterError naming it."""
    if not is_int(v) or v < 1:
        raise InvalidParameterError(f"{name} must be a positive integer, got {v!r}")
    return int(v)


def int_at_least(name: str, v: object, minimum: int, even: bool = False) -> int:
    """An integer (not a bool) >= ``minimum``, and even if ``even``; or InvalidParameterError naming it."""
    if not is_int(v) or v < minimum or (even and v % 2):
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


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux: MemAvailable of /proc/meminfo),
    or None where that cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_lattice_memory(what: str, cols: int, rows: int) -> None:
    """Refuse a ``cols`` x ``rows`` lattice that exceeds the core's cell cap or would need more
    memory than is available (the core's estimate per cell of a built, relaxed tissue), before
    anything is allocated: an allocation failure would abort the interpreter."""
    cells = cols * rows
    need = cells * _core.BYTES_PER_CELL
    if cells > _core.MAX_CELLS:
        raise InvalidParameterError(
            f"a {cols} x {rows} {what} ({cells} cells) is too large: at most {_core.MAX_CELLS} cells are supported"
        )
    free = available_memory()
    if free is not None and need > free:
        raise InvalidParameterError(
            f"a {cols} x {rows} {what} ({cells} cells) would need about {need / 2**30:.1f} GiB "
            f"({_core.BYTES_PER_CELL} B per cell), more than the {free / 2**30:.1f} GiB available"
        )
