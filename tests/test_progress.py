"""Progress of long runs: a throttled bar on a terminal, a line every 5 % in a batch job's log."""

from __future__ import annotations

import io

import tissue
from tissue._progress import LOG_EVERY, Progress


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
