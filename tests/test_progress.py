"""Progress of long runs: a throttled bar on a terminal, a line every 5 % in a batch job's log."""

from __future__ import annotations

import io
import threading
import time

import numpy as np
import pytest

import tissue
from tissue import _progress
from tissue._progress import LOG_EVERY, Progress, StepWatch


def test_progress_logs_every_five_percent_when_not_a_terminal():
    out = io.StringIO()  # not a tty: a batch job's log
    bar = Progress(200, desc="stretch", unit="step", stream=out)
    for i in range(150):
        bar.update(1, stretch=f"{1 + i / 100:.2f}")
    bar.close()  # stopped early (a rupture): one last line where it stopped
    lines = out.getvalue().splitlines()
    assert len(lines) == round(0.75 / LOG_EVERY) + 1 or len(lines) == round(0.75 / LOG_EVERY)
    assert lines[0].startswith("stretch:   5% (10/200 step) stretch=1.09")
    assert "75% (150/200 step)" in lines[-1]


def test_progress_true_is_honoured_off_a_terminal(capfd):
    tissue.uniaxial_stretch(length=6, width=3, step=0.05, max_stretch=2.0, progress=True)
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("stretch:")]
    assert 5 <= len(lines) <= 21, err  # 20 steps: one line per step at most, 5 % each


def test_a_terminal_gets_a_throttled_bar():
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    bar = Progress(10, desc="sweep", unit="run", stream=Tty())
    assert bar.bar is not None and bar.bar.mininterval >= 0.5
    bar.close()


def _lines_until(out: io.StringIO, text: str, timeout: float = 10.0) -> list[str]:
    """The lines of ``out`` once one contains ``text`` (or at ``timeout``): a watch thread's
    line comes when it comes, so the test waits for it instead of sleeping a fixed time."""
    deadline = time.monotonic() + timeout
    while text not in out.getvalue() and time.monotonic() < deadline:
        time.sleep(0.01)
    return out.getvalue().splitlines()


def test_a_long_step_says_it_is_still_running():
    out = io.StringIO()
    bar = Progress(10, desc="stretch", unit="step", stream=out)
    watch = StepWatch(bar, after=0.05)
    watch.start("step 7 (stretch 1.007)")
    lines = _lines_until(out, "still running")
    assert any(line.startswith("stretch: step 7 (stretch 1.007) still running, ") for line in lines), lines
    watch.stop()
    time.sleep(0.2)  # stopped: no more lines
    quiet = out.getvalue()
    time.sleep(0.2)
    assert out.getvalue() == quiet
    watch.close()
    assert not watch._thread.is_alive()


def test_the_watch_writes_and_changes_nothing(capfd, monkeypatch):
    kwargs = dict(length=6, width=3, step=0.05, max_stretch=1.6)
    quiet = tissue.uniaxial_stretch(**kwargs)
    monkeypatch.setattr(_progress, "STILL_RUNNING_AFTER", 1e-3)
    watched = tissue.uniaxial_stretch(**kwargs, progress=True)
    err = capfd.readouterr().err
    assert "still running" in err, err
    for k, v in quiet.curve.items():
        assert np.array_equal(np.asarray(v), np.asarray(watched.curve[k])), k
    assert not any(t.name == "tissue-step-watch" for t in threading.enumerate())


class _Live:
    transitions = 0


def test_the_watch_line_counts_the_transitions_done_so_far():
    out = io.StringIO()
    bar = Progress(10, desc="stretch", unit="step", stream=out)
    watch = StepWatch(bar, after=0.05)
    live = _Live()
    watch.start("step 7 (stretch 1.007)", live)
    lines = _lines_until(out, "still running")
    assert not any("so far" in line for line in lines), lines  # nothing done yet: no count
    live.transitions = 37
    n = len(lines)
    lines = _lines_until(out, "37 transitions so far")
    assert any(line.endswith(" s, 37 transitions so far") for line in lines[n:]), lines
    watch.close()


def _pulled_strip(**t1: int) -> tissue.Scene:
    """A short strip in clamped grips, relaxed, its right grip then pulled by 60 %: the next
    solve is a cascade of ~10 transitions."""
    t = tissue.hexagonal_strip(12, 5)
    x = t.vertices
    s = tissue.Scene(t, 0.16, 3.7, solver="flow", t1=True, **t1)
    s.set_group("left", np.flatnonzero(x[:, 0] < x[:, 0].min() + 0.5))
    s.set_group("right", np.flatnonzero(x[:, 0] > x[:, 0].max() - 0.5))
    s.fix_group("left")
    s.fix_group("right")
    s.solve()
    return s


def test_a_solve_counts_as_it_goes():
    # A solve stopped by its transition cap returns no report: what the handle read then was
    # counted while the solve ran, not copied from a report at its end.
    s = _pulled_strip(max_per_solve=3)
    s.move_group("right", 0.6 * 12)
    with pytest.raises(tissue.TopologyError, match="more than 3 transitions"):
        s.solve(1, 1.6)
    assert s.progress.transitions > 3 and s.progress.relaxations >= 4, s.progress


def test_a_scene_reports_its_progress_while_it_solves():
    # The cascade in a thread, its counts read from this one while it runs, through the
    # handle and through the scene, which the solve keeps busy.
    s = _pulled_strip()
    live = s.progress
    assert (live.transitions, live.relaxations) == (0, 1)
    s.move_group("right", 0.6 * 12)
    reports: list[dict] = []
    solving = threading.Thread(target=lambda: reports.append(s.solve(1, 1.6)))
    seen = []
    solving.start()
    while solving.is_alive():
        seen.append(live.transitions)
        seen.append(s.progress.transitions)
        time.sleep(0.005)
    solving.join()
    (rep,) = reports
    assert rep["transitions"] >= 3
    assert seen == sorted(seen) and all(n <= rep["transitions"] for n in seen), seen
    assert (live.transitions, live.relaxations, live.iterations) == (
        rep["transitions"],
        rep["relaxations"],
        rep["iterations"],
    )
