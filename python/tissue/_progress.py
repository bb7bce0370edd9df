"""Progress reports for long loops: a tqdm bar on a terminal or in a notebook, a log line every
few percent anywhere else (a batch job's log, a pipe, CI).

``progress=True`` is honoured wherever the output goes: tqdm alone (``disable=None``) would stay
silent when stderr is not a terminal, which is exactly where a batch job wants to see how far
it got. The bar redraws at most every :data:`MIN_INTERVAL` seconds; the log writes one line per
:data:`LOG_EVERY` of the total (docs/users.md, "Progress").
"""

from __future__ import annotations

import sys
import threading
import time
import warnings
from typing import Any, TextIO

from tqdm import tqdm as terminal_tqdm
from tqdm.auto import tqdm as auto_tqdm

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # in a notebook, tqdm.autonotebook warns that it is experimental
    from tqdm import autonotebook

#: Seconds between two redraws of a bar.
MIN_INTERVAL = 0.5
#: Fraction of the total between two log lines when the output is not a terminal.
LOG_EVERY = 0.05
#: Seconds one unit of work may take before a line says it is still running, and again after
#: each as long (:class:`StepWatch`): the first T1 cascade of a 1e4-cell strip is one loading
#: step of hundreds of transitions, an hour without a line otherwise.
STILL_RUNNING_AFTER = 60.0


def _in_notebook() -> bool:
    """tqdm.auto chose its notebook widget (a Jupyter kernel with ipywidgets)."""
    return autonotebook.tqdm is not terminal_tqdm


class Progress:
    """Count ``total`` units of work (``unit``, labelled ``desc``), starting at ``initial``.

    ``update(n, **postfix)`` advances and sets the numbers shown beside the count; ``write``
    prints a line without breaking the bar; ``close`` ends it. In a notebook it is tqdm.auto's
    widget, on a terminal a bar, otherwise (``stream`` not a tty) a line such as
    ``stretch: 35% (683/1950 step) stretch=1.683 s=0.0220, 12 s`` every 5 % of the total.
    """

    def __init__(
        self, total: int, *, desc: str, unit: str, initial: int = 0, leave: bool = False, stream: TextIO | None = None
    ):
        self.total, self.n, self.desc, self.unit = int(total), int(initial), desc, unit
        self.stream = stream if stream is not None else sys.stderr
        self._postfix: dict[str, Any] = {}
        self._t0 = time.monotonic()
        self._next_log = self._next_mark(self.n)
        self.bar: Any = None
        self._logged = self.n
        if _in_notebook():
            self.bar = auto_tqdm(
                total=total, initial=initial, desc=desc, unit=unit, leave=leave, mininterval=MIN_INTERVAL
            )
        elif _isatty(self.stream):
            self.bar = terminal_tqdm(
                total=total,
                initial=initial,
                desc=desc,
                unit=unit,
                leave=leave,
                file=self.stream,
                dynamic_ncols=True,
                mininterval=MIN_INTERVAL,
            )

    def _next_mark(self, n: int) -> int:
        step = max(1, round(LOG_EVERY * self.total))
        return (n // step + 1) * step

    def update(self, n: int = 1, **postfix: Any) -> None:
        """Advance by ``n`` units and show ``postfix`` (name=value) beside the count."""
        self.n += n
        self._postfix = postfix
        if self.bar is not None:
            if postfix:
                self.bar.set_postfix(postfix, refresh=False)
            self.bar.update(n)
        elif self.n >= self._next_log or self.n >= self.total:
            self._next_log = self._next_mark(self.n)
            self._log()
            self._logged = self.n

    def _log(self) -> None:
        pct = 100.0 * self.n / self.total if self.total else 100.0
        extra = " ".join(f"{k}={v}" for k, v in self._postfix.items())
        print(
            f"{self.desc}: {pct:3.0f}% ({self.n}/{self.total} {self.unit}) {extra}".rstrip()
            + f", {time.monotonic() - self._t0:.0f} s",
            file=self.stream,
            flush=True,
        )

    def write(self, line: str) -> None:
        """Print ``line`` without breaking the bar (e.g. a failed run of a sweep)."""
        if self.bar is not None:
            self.bar.write(line, file=self.stream)
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        """End the bar; in a log, a last line where the work stopped (e.g. a rupture before the
        total), unless that line was just written."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        elif self._logged != self.n:
            self._log()
            self._logged = self.n


class StepWatch:
    """A line through ``progress`` while one unit of work (between :meth:`start` and
    :meth:`stop`) runs longer than ``after`` seconds (default :data:`STILL_RUNNING_AFTER`),
    and again after each ``after`` more:
    ``stretch: step 495 (stretch 1.495) still running, 120 s, 37 transitions so far``. The
    count is read off the ``live`` handle given to :meth:`start` (a scene's
    :attr:`~tissue.Scene.progress`), if any. A daemon thread watches; the engine releases the
    GIL while it solves, so the line comes while the step runs. It only writes: the run's
    results are the same with it or without."""

    def __init__(self, progress: Progress, after: float | None = None):
        self._progress = progress
        self._after = float(STILL_RUNNING_AFTER if after is None else after)
        self._lock = threading.Lock()
        self._label: str | None = None
        self._live: Any = None
        self._since = self._due = 0.0
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="tissue-step-watch", daemon=True)
        self._thread.start()

    def start(self, label: str, live: Any = None) -> None:
        """A unit of work called ``label`` starts now; ``live.transitions``, if given, counts
        what it has done so far."""
        with self._lock:
            self._label, self._live, self._since = label, live, time.monotonic()
            self._due = self._since + self._after

    def stop(self) -> None:
        """The unit of work started last is done."""
        with self._lock:
            self._label = self._live = None

    def close(self) -> None:
        """Stop watching (the thread ends within a poll)."""
        self.stop()
        self._closed.set()
        self._thread.join(timeout=5.0)

    def _watch(self) -> None:
        poll = min(self._after / 4.0, 5.0)
        while not self._closed.wait(poll):
            with self._lock:
                now = time.monotonic()
                if self._label is None or now < self._due:
                    continue
                line = f"{self._progress.desc}: {self._label} still running, {now - self._since:.0f} s"
                done = self._live.transitions if self._live is not None else 0
                if done:
                    line += f", {done} transition{'s' if done != 1 else ''} so far"
                self._due = now + self._after
            self._progress.write(line)


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or stand-in stream
        return False
