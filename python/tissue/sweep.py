"""Many independent simulations: parameter grids and seeds, run in parallel, gathered into one table.

>>> from tissue import sweep
>>> from tissue.tensile import stretch_run
>>> params = sweep.grid(chi=[3.6, 3.7], kappa=[0.16], length=6, width=3)   # doctest: +SKIP
>>> table = sweep.run(stretch_run, params, out="chi.csv")                   # doctest: +SKIP
>>> table.column("s_T"), table.failed                                       # doctest: +SKIP

``run`` sends every parameter set to ``fn`` on a local process pool (default), on any
:class:`concurrent.futures.Executor`, or on a ``dask.distributed.Client``. It returns a
:class:`SweepTable`, one row per parameter set in the order given, whatever order the runs
finish in. A run that raises is a ``status="failed"`` row holding its parameters and the error;
the other runs go on. With ``out=`` every finished row is journalled as it arrives, so a crash or
Ctrl-C loses nothing finished, and running the same sweep again computes only what is missing.
docs/sweeps.md has the details and measured numbers.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import itertools
import json
import math
import multiprocessing
import os
import pickle
import re
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._progress import Progress
from ._validate import positive_int
from .errors import InvalidParameterError
from .io import atomic_write, json_default
from .threads import dask_worker_plugin

STATUS_COLUMNS = ("status", "error", "seconds")

Row = dict[str, Any]


# --------------------------------------------------------------------------- grids


def grid(**axes: Any) -> list[dict[str, Any]]:
    """The cartesian product of the axes, as a list of parameter dicts.

    Each keyword is an axis: a list, tuple, range, numpy array or other iterable of values. A
    string or any other non-iterable is a fixed value (an axis of one). The order is that of
    nested loops in argument order: the first axis varies slowest, the last fastest::

        grid(chi=[3.5, 3.6], seed=range(2))
        # [{'chi': 3.5, 'seed': 0}, {'chi': 3.5, 'seed': 1},
        #  {'chi': 3.6, 'seed': 0}, {'chi': 3.6, 'seed': 1}]

    numpy scalars become Python numbers (so the rows serialise as plain JSON/CSV values).
    """
    names, values = [], []
    for name, axis in axes.items():
        if isinstance(axis, (str, bytes)) or not isinstance(axis, Iterable):
            vals = [axis]
        else:
            vals = list(axis)
        if not vals:
            raise InvalidParameterError(f"grid axis {name!r} is empty")
        names.append(name)
        values.append([_plain(v) for v in vals])
    return [dict(zip(names, combo)) for combo in itertools.product(*values)]


# --------------------------------------------------------------------------- the table


@dataclass
class SweepTable:
    """The rows of a sweep, one per parameter set, in the order the parameters were given.

    Every row has every column (``None`` where a value is missing, e.g. the results of a failed
    run). Columns: the parameter keys (in order of first appearance), then the result keys
    (sorted), then ``status`` ("ok"/"failed"), ``error`` ("ExcType: message" for a failed run)
    and ``seconds`` (wall time of the call, in the worker).
    """

    rows: list[Row]
    columns: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        cols = list(self.columns)
        seen = set(cols)
        for r in self.rows:
            for c in r:
                if c not in seen:
                    seen.add(c)
                    cols.append(c)
        if not self.columns:  # derived: keep the status columns last
            cols = [c for c in cols if c not in STATUS_COLUMNS] + [c for c in STATUS_COLUMNS if c in seen]
        self.columns = cols
        self.rows = [{c: r.get(c) for c in cols} for r in self.rows]

    def __len__(self) -> int:
        return len(self.rows)

    def __repr__(self) -> str:
        cols = self.columns if len(self.columns) <= 12 else [*self.columns[:10], "...", *self.columns[-2:]]
        return (
            f"SweepTable({len(self.rows)} rows: {len(self.ok)} ok, {len(self.failed)} failed; "
            f"{len(self.columns)} columns: {', '.join(cols)})"
        )

    def to_pandas(self) -> Any:
        """The table as a ``pandas.DataFrame``, one row per parameter set, columns in order
        (pandas is optional); each column typed as :meth:`column` types it."""
        import pandas as pd

        return pd.DataFrame({c: self.column(c) for c in self.columns}, columns=self.columns)

    @property
    def ok(self) -> list[Row]:
        """The rows whose run finished (``status == "ok"``)."""
        return [r for r in self.rows if r.get("status") == "ok"]

    @property
    def failed(self) -> list[Row]:
        """The rows whose run raised (``status == "failed"``), with ``error`` saying what."""
        return [r for r in self.rows if r.get("status") == "failed"]

    def column(self, name: str) -> np.ndarray:
        """One column as an array: float (NaN where missing) for numbers, bool for flags with
        no gaps, int for integers with no gaps, object otherwise (strings, mixed, gaps in flags)."""
        if name not in self.columns:
            raise KeyError(f"no column {name!r}; the columns are {', '.join(self.columns)}")
        vals = [r[name] for r in self.rows]
        present = [v for v in vals if v is not None]
        complete = len(present) == len(vals)
        if present and all(isinstance(v, bool) for v in present):
            return np.array(vals, dtype=bool if complete else object)
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            if present and complete and all(isinstance(v, int) for v in present):
                try:
                    return np.array(vals, dtype=np.int64)
                except OverflowError:
                    return np.array(vals, dtype=object)
            return np.array([math.nan if v is None else v for v in vals], dtype=float)
        return np.array(vals, dtype=object)

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write the table as CSV, atomically. Floats are written with ``repr`` (exact round
        trip, ``nan``/``inf`` included), bools as ``True``/``False``, ``None`` as an empty cell."""

        def write(tmp: str) -> None:
            with open(tmp, "w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(self.columns)
                for r in self.rows:
                    w.writerow([_format_cell(r[c]) for c in self.columns])

        return atomic_write(path, write)

    @classmethod
    def read_csv(cls, path: str | os.PathLike) -> SweepTable:
        """Read a table written by :meth:`to_csv` (cells typed back: int, float, bool, str,
        ``None`` for empty). A string that looks like a number comes back as that number."""
        path = Path(path)
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            try:
                header = next(reader)
            except StopIteration:
                raise InvalidParameterError(f"{path} is empty, not a sweep table") from None
            rows = []
            for n, cells in enumerate(reader, start=2):
                if len(cells) != len(header):
                    raise InvalidParameterError(
                        f"{path}, line {n}: {len(cells)} cells under a {len(header)}-column header"
                    )
                rows.append({c: _parse_cell(v) for c, v in zip(header, cells)})
        return cls(rows, header)


def read_csv(path: str | os.PathLike) -> SweepTable:
    """:meth:`SweepTable.read_csv`."""
    return SweepTable.read_csv(path)


_INT = re.compile(r"[+-]?\d+")
_FLOAT = re.compile(r"[+-]?(\d+\.\d*|\.\d+|\d+)([eE][+-]?\d+)?|[+-]?(nan|inf)")


def _format_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _parse_cell(s: str) -> Any:
    if s == "":
        return None
    if s in ("True", "False"):
        return s == "True"
    if _INT.fullmatch(s):
        return int(s)
    if _FLOAT.fullmatch(s):
        return float(s)
    return s


# --------------------------------------------------------------------------- running


def default_key(params: Mapping[str, Any]) -> str:
    """The canonical key of a parameter set: ``json.dumps(params, sort_keys=True)``."""
    return json.dumps(params, sort_keys=True, default=json_default)


def run(
    fn: Callable[[dict[str, Any]], Mapping[str, Any]],
    params: Iterable[Mapping[str, Any]],
    *,
    executor: Any = None,
    workers: int | None = None,
    progress: bool = True,
    out: str | os.PathLike | None = None,
    resume: bool = True,
    key: Callable[[Mapping[str, Any]], str] | None = None,
) -> SweepTable:
    """Call ``fn(p)`` for every parameter dict ``p`` in ``params``, in parallel; gather the rows.

    ``fn`` takes one parameter dict and returns a flat dict of scalars (numbers, strings,
    bools, None); each row is the parameters merged with that dict. For a process pool or a Dask
    cluster ``fn`` must be picklable: a function defined at the top level of an importable module
    (not a lambda, a closure, or a function typed into an interactive session).

    - ``executor=None``: a local process pool of ``workers`` processes (default
      ``os.cpu_count()``), started with ``spawn``. Any :class:`concurrent.futures.Executor`
      (e.g. a ``ThreadPoolExecutor``) or a ``dask.distributed.Client`` may be passed instead;
      it is used as is and left running.
    - ``progress``: a progress bar with ok/failed counts (tqdm.auto; when stderr is not a
      terminal, a log line every 5 % of the runs); each failure is also printed as one line.
    - ``out``: the CSV to write at the end (atomically). Meanwhile every finished row is appended
      to ``<out>.partial`` (one JSON line, flushed), deleted once the CSV is written.
    - ``resume``: with ``out``, first read ``<out>`` and ``<out>.partial`` if present and skip
      every parameter set that already has an ``ok`` row there; failed rows are run again.
      ``resume=False`` starts afresh (and overwrites ``out``).
    - ``key``: the canonical identity of a parameter set for resuming (a callable returning a
      string); default :func:`default_key`. Two parameter sets with the same key are refused.

    A run that raises an ``Exception`` becomes a failed row (``error`` = "ExcType: message")
    and the others go on. Ctrl-C (KeyboardInterrupt, also one raised inside ``fn``) cancels the
    runs not yet started, keeps the finished ones (journalled with ``out``; also attached to the
    exception as ``.table``) and re-raises. Rows are the same whatever the executor or the
    number of workers, apart from ``seconds`` (and any timing ``fn`` itself returns).
    """
    params = _check_params(params)
    keyf = key or default_key
    keys = _keys(params, keyf)
    param_cols = _param_columns(params)

    journal_path = None
    stored: dict[str, Row] = {}
    if out is not None:
        out = Path(out)
        if out.is_dir():
            raise InvalidParameterError(f"out must be a CSV file path, got the folder {out}")
        journal_path = _journal_path(out)
        if resume:
            stored = _load_done(out, journal_path, params, keys, keyf)
        else:
            journal_path.unlink(missing_ok=True)
    rows: list[Row | None] = [None] * len(params)
    for i, k in enumerate(keys):
        if k in stored:
            rows[i] = _restore(params[i], stored[k])
    todo = [i for i in range(len(params)) if rows[i] is None]

    if todo:
        _run_todo(
            fn,
            params,
            keys,
            todo,
            rows,
            executor=executor,
            workers=workers,
            progress=progress,
            journal_path=journal_path,
            n_done=len(params) - len(todo),
        )
    elif workers is not None:
        _check_workers(workers, executor)
    table = _table(rows, param_cols)
    if out is not None and journal_path is not None:
        table.to_csv(out)
        journal_path.unlink(missing_ok=True)
    return table


def _run_todo(fn, params, keys, todo, rows, *, executor, workers, progress, journal_path, n_done) -> None:
    own_pool = executor is None
    if own_pool:
        _check_workers(workers, None)
        _check_picklable(fn)
        n = min(workers or os.cpu_count() or 1, len(todo))
        # spawn, not fork: rayon's thread pool does not survive fork. fork copies only the
        # calling thread, so a child of a process that has used the pool (any tissue at all)
        # inherits the pool's bookkeeping without its threads, and its first parallel loop big
        # enough to split waits forever (measured in docs/sweeps.md). spawn starts a fresh
        # interpreter that builds its own pool.
        executor = cf.ProcessPoolExecutor(
            max_workers=n,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(max(1, (os.cpu_count() or 1) // n),),
        )
    else:
        _check_workers(workers, executor)
    submit, as_completed = _backend(executor)

    journal = None
    bar = None
    futures: dict[Any, int] = {}
    n_ok = sum(1 for r in rows if r is not None)
    n_failed = 0
    try:
        if journal_path is not None:
            journal_path.parent.mkdir(parents=True, exist_ok=True)
            journal = open(journal_path, "a", encoding="utf-8")  # noqa: SIM115 (open for the whole sweep; closed in finally)
        if progress:
            bar = Progress(len(rows), initial=n_done, unit="run", desc="sweep")
        for i in todo:
            futures[submit(_run_one, fn, params[i])] = i
        for fut in as_completed(list(futures)):
            i = futures.pop(fut)
            row = _collect(fut, params[i])
            rows[i] = row
            if journal is not None:
                journal.write(json.dumps({"key": keys[i], "row": row}, default=json_default) + "\n")
                journal.flush()
            if row["status"] == "ok":
                n_ok += 1
            else:
                n_failed += 1
                if bar is not None:
                    bar.write(f"sweep: failed {_short(params[i])}: {row['error']}")
            if bar is not None:
                bar.update(1, ok=n_ok, failed=n_failed)
    except BaseException as exc:
        for fut in futures:
            fut.cancel()
        if own_pool:
            executor.shutdown(wait=False, cancel_futures=True)
            own_pool = False
        if isinstance(exc, KeyboardInterrupt):
            # The rows finished so far, for a caller without out= (journalled rows are on disk).
            finished = _table([r for r in rows if r is not None], _param_columns(params))
            exc.table = finished  # type: ignore[attr-defined]
        raise
    finally:
        if bar is not None:
            bar.close()
        if journal is not None:
            journal.close()
        if own_pool:
            executor.shutdown(wait=True)


def _run_one(fn: Callable, params: Mapping[str, Any]) -> tuple[str, Any, float]:
    """The task sent to a worker: call ``fn`` and check its result there, so the error of a bad
    result is reported with its own parameters. KeyboardInterrupt is not caught."""
    t0 = time.perf_counter()
    try:
        result = _check_result(fn(dict(params)), params)
    except Exception as exc:
        return "failed", _error_text(exc), time.perf_counter() - t0
    return "ok", result, time.perf_counter() - t0


def _collect(fut: Any, params: Mapping[str, Any]) -> Row:
    base = {k: _plain(v) for k, v in params.items()}
    try:
        status, payload, seconds = fut.result()
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # the executor's own failure: a dead worker, unpicklable params, ...
        return {**base, "status": "failed", "error": _error_text(exc), "seconds": None}
    if status == "ok":
        return {**base, **payload, "status": "ok", "error": None, "seconds": seconds}
    return {**base, "status": "failed", "error": payload, "seconds": seconds}


def _init_worker(rayon_threads: int) -> None:
    # Share the cores among the workers instead of every worker's rayon pool taking them all.
    # The global pool is built lazily, at the first parallel loop, so this is still in time.
    # Results do not depend on it: force assembly is a gather, bitwise equal on any thread count.
    os.environ.setdefault("RAYON_NUM_THREADS", str(rayon_threads))


def _backend(executor: Any) -> tuple[Callable, Callable]:
    if isinstance(executor, cf.Executor):
        ctx = getattr(executor, "_mp_context", None)  # a ProcessPoolExecutor's start method
        if isinstance(executor, cf.ProcessPoolExecutor) and ctx is not None and ctx.get_start_method() == "fork":
            raise InvalidParameterError(
                "this ProcessPoolExecutor forks its workers, which hang once this process has used rayon's "
                "thread pool (docs/sweeps.md); create it with mp_context=multiprocessing.get_context('spawn') "
                "or leave executor=None"
            )
        return executor.submit, cf.as_completed
    if callable(getattr(executor, "submit", None)) and callable(getattr(executor, "gather", None)):
        try:
            from distributed import as_completed
        except ImportError:
            raise InvalidParameterError(
                f"executor {type(executor).__name__} looks like a Dask client but "
                "dask.distributed is not installed (pip install 'tissue[dask]')"
            ) from None

        # Each worker's engine threads = its own thread count, not one per core of the node.
        register = getattr(executor, "register_plugin", None) or executor.register_worker_plugin
        register(dask_worker_plugin())

        def submit(f: Callable, *args: Any) -> Any:
            # pure=False: every call is a new task, never a result cached under the same hash.
            return executor.submit(f, *args, pure=False)

        return submit, as_completed
    raise InvalidParameterError(
        f"executor must be a concurrent.futures.Executor or a dask.distributed.Client, got {type(executor).__name__}"
    )


# --------------------------------------------------------------------------- resuming


def _journal_path(out: Path) -> Path:
    return out.with_name(out.name + ".partial")


def _load_done(out: Path, journal_path: Path, params: list[dict], keys: list[str], keyf: Callable) -> dict[str, Row]:
    """The ``ok`` rows already in ``out`` and its journal, by key (the journal wins)."""
    wanted = set(keys)
    done: dict[str, Row] = {}
    if out.is_file():
        keysets = list(dict.fromkeys(tuple(p) for p in params))
        for row in SweepTable.read_csv(out).rows:
            if row.get("status") != "ok":
                continue
            for ks in keysets:
                if not all(k in row for k in ks):
                    continue
                try:
                    k = keyf({c: row[c] for c in ks})
                except Exception:  # a custom key that cannot digest this row: recompute it
                    continue
                if k in wanted:
                    done[k] = row
    if journal_path.is_file():
        latest: dict[str, Row] = {}
        with open(journal_path, encoding="utf-8") as fh:
            for line in fh:
                try:
                    rec = json.loads(line)
                    k, row = rec["key"], rec["row"]
                except (ValueError, KeyError, TypeError):
                    continue  # e.g. the last line of a run killed mid-write
                if isinstance(k, str) and isinstance(row, dict):
                    latest[k] = row
        for k, row in latest.items():
            if k in wanted and row.get("status") == "ok":
                done[k] = row
    return done


def _restore(params: Mapping[str, Any], stored: Row) -> Row:
    """A stored row under the current parameters (which stay as given: the CSV loses types)."""
    row = {k: _plain(v) for k, v in params.items()}
    for k, v in stored.items():
        if k not in row and k not in STATUS_COLUMNS:
            row[k] = v
    row.update(status="ok", error=None, seconds=stored.get("seconds"))
    return row


# --------------------------------------------------------------------------- checks and helpers


def _check_params(params: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    if isinstance(params, Mapping):
        raise InvalidParameterError("params must be a list of parameter dicts (e.g. sweep.grid(...)), got one dict")
    out = []
    for n, p in enumerate(params):
        if not isinstance(p, Mapping):
            raise InvalidParameterError(f"params[{n}] must be a dict of parameters, got {type(p).__name__}")
        bad = [k for k in p if not isinstance(k, str)]
        if bad:
            raise InvalidParameterError(f"params[{n}] has non-string keys {bad!r}")
        clash = [k for k in p if k in STATUS_COLUMNS]
        if clash:
            raise InvalidParameterError(f"params[{n}] uses the reserved column name(s) {', '.join(clash)}")
        out.append(dict(p))
    return out


def _keys(params: list[dict], keyf: Callable) -> list[str]:
    keys: list[str] = []
    first: dict[str, int] = {}
    for n, p in enumerate(params):
        try:
            k = keyf(p)
        except TypeError as exc:
            raise InvalidParameterError(f"params[{n}] = {_short(p)} has no canonical key ({exc}); pass key=") from None
        if not isinstance(k, str):
            raise InvalidParameterError(f"key must return a string, got {type(k).__name__} for params[{n}]")
        if k in first:
            raise InvalidParameterError(
                f"params[{first[k]}] and params[{n}] are the same parameter set ({k}); "
                "each set runs once (add e.g. a seed to tell repeats apart)"
            )
        first[k] = n
        keys.append(k)
    return keys


def _check_workers(workers: int | None, executor: Any) -> None:
    if workers is None:
        return
    if executor is not None:
        raise InvalidParameterError("workers sizes the default process pool; with executor=, size the executor instead")
    positive_int("workers", workers)


def _check_picklable(fn: Callable) -> None:
    """Refuse, before starting any process, a function the spawned workers could not load."""
    name = getattr(fn, "__qualname__", type(fn).__name__)
    if getattr(fn, "__module__", None) == "__main__" and not hasattr(sys.modules.get("__main__"), "__file__"):
        raise InvalidParameterError(
            f"fn {name} is defined in an interactive session, which spawned worker processes cannot import; "
            "move it into a module, or pass executor=concurrent.futures.ThreadPoolExecutor()"
        )
    try:
        pickle.dumps(fn)
    except Exception as exc:
        raise InvalidParameterError(
            f"fn {name} cannot be sent to worker processes ({type(exc).__name__}: {exc}); use a function defined at "
            "the top level of a module, or pass executor=concurrent.futures.ThreadPoolExecutor()"
        ) from None


def _check_result(result: Any, params: Mapping[str, Any]) -> Row:
    if not isinstance(result, Mapping):
        raise TypeError(f"fn returned {type(result).__name__}; it must return a dict of scalars")
    row = {}
    for k, v in result.items():
        if not isinstance(k, str):
            raise TypeError(f"fn returned the non-string key {k!r}")
        if k in STATUS_COLUMNS:
            raise ValueError(f"fn returned the reserved key {k!r} (status, error, seconds are the sweep's)")
        v = _plain(v)
        if v is not None and not isinstance(v, (bool, int, float, str)):
            raise TypeError(
                f"fn returned {type(v).__name__} for {k!r}; a sweep row holds scalars (numbers, strings, bools)"
            )
        if k in params:
            if not _same(v, _plain(params[k])):
                raise ValueError(f"fn returned {k}={v!r}, which clashes with the parameter {k}={params[k]!r}")
            continue
        row[k] = v
    return row


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _plain(v: Any) -> Any:
    """numpy scalars (and 0-d arrays) to the Python number they hold."""
    if isinstance(v, np.generic) or (isinstance(v, np.ndarray) and v.ndim == 0):
        return v.item()
    return v


def _error_text(exc: BaseException) -> str:
    msg = str(exc)
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _short(p: Mapping[str, Any], limit: int = 200) -> str:
    s = ", ".join(f"{k}={v!r}" for k, v in p.items())
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _param_columns(params: list[dict]) -> list[str]:
    return list(dict.fromkeys(k for p in params for k in p))


def _table(rows: list[Row | None], param_cols: list[str]) -> SweepTable:
    done = [r for r in rows if r is not None]
    result_cols = sorted({k for r in done for k in r if k not in param_cols and k not in STATUS_COLUMNS})
    return SweepTable(done, [*param_cols, *result_cols, *STATUS_COLUMNS])
