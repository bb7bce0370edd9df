"""Checkpoints: a stretch run interrupted (Ctrl-C mid-solve, or SIGKILL of the process) and
resumed gives bit for bit the results of the uninterrupted run; damaged or foreign checkpoints
and contradictory options are refused with a clear error."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import tissue
from conftest import ENV
from tissue.errors import (
    CheckpointError,
    InvalidParameterError,
    RunInterrupted,
)
from tissue.io import checkpoints as checkpoint
from tissue.tensile import CURVE_COLUMNS, uniaxial_stretch

# A short strip that rearranges from stretch ~1.39 on (the flow, the default): a few seconds per
# run. Clamped grips: this narrow strip then necks and propagates past step 400 (16 T1s by
# then); sliding grips resume in test_grips.py.
SMALL = dict(length=12.0, width=4.0, step=0.002, max_stretch=1.9, grip="clamp", snapshot_stretches=(1.3, 1.6, 1.8))
NOT_RESULTS = {"wall_seconds", "resumed_at_steps", "provenance"}  # timing and provenance, not results


def assert_same_result(a: tissue.StretchResult, b: tissue.StretchResult) -> None:
    for c in CURVE_COLUMNS:
        assert a.curve[c].dtype == b.curve[c].dtype and a.curve[c].tobytes() == b.curve[c].tobytes(), c
    assert a.events.keys() == b.events.keys()
    for k in a.events:
        assert np.array_equal(a.events[k], b.events[k]), k
    assert len(a.snapshots) == len(b.snapshots)
    for sa, sb in zip(a.snapshots, b.snapshots):
        assert sa["step"] == sb["step"]
        assert sa["tissue"].vertices.tobytes() == sb["tissue"].vertices.tobytes()
        assert sa["cell_stress"].tobytes() == sb["cell_stress"].tobytes()
    assert a.final.vertices.tobytes() == b.final.vertices.tobytes()
    sa = {k: v for k, v in a.summary.items() if k not in NOT_RESULTS}
    sb = {k: v for k, v in b.summary.items() if k not in NOT_RESULTS}
    assert json.dumps(sa, sort_keys=True, default=str) == json.dumps(sb, sort_keys=True, default=str)


@pytest.fixture(scope="module")
def reference() -> tissue.StretchResult:
    r = uniaxial_stretch(**SMALL)
    assert r.summary["event_counts"], "the small strip must rearrange, or the test proves little"
    return r


def test_interrupt_between_steps_then_resume_is_bitwise(reference, tmp_path):
    ck = tmp_path / "run.ckpt.npz"
    calls = {"n": 0}

    def stop_at_step_400(rec: dict) -> None:  # after the first transitions (stretch 1.8)
        calls["n"] += 1
        if rec["step"] == 400:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted) as stopped:
        uniaxial_stretch(**SMALL, checkpoint=ck, checkpoint_every=1e9, progress=stop_at_step_400)
    part = stopped.value.result
    assert part.summary["interrupted"] and part.summary["steps"] == 400
    assert checkpoint.read(ck, "stretch")[0]["step"] == 400
    resumed = uniaxial_stretch(**SMALL, checkpoint=ck, resume=True)
    assert resumed.summary["resumed_at_steps"] == [400]
    assert not resumed.summary["interrupted"]
    assert_same_result(reference, resumed)


@pytest.fixture
def ctrl_c():
    """Ctrl-C as Python's default: a KeyboardInterrupt. A test process started in the background
    of a shell without job control inherits SIGINT ignored (and Python keeps it so)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def _sigint_default() -> None:
    """A child's SIGINT at its default, so that its Python installs the KeyboardInterrupt
    handler (an inherited SIG_IGN it would keep)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigint_mid_solve_rolls_back_to_the_last_step(reference, tmp_path, ctrl_c):
    """SIGINT lands wherever it lands (usually inside a Rust solve); the run rolls back to the
    last completed step, checkpoints it, and resumes to the same bits."""
    ck = tmp_path / "run.ckpt.npz"
    timers = []

    def arm(rec: dict) -> None:  # from step 300 on, a signal 2 ms later: inside the next solve
        if rec["step"] == 300:
            timers.append(threading.Timer(0.002, lambda: os.kill(os.getpid(), signal.SIGINT)))
            timers[0].start()

    with pytest.raises(RunInterrupted) as stopped:
        uniaxial_stretch(**SMALL, checkpoint=ck, checkpoint_every=1e9, progress=arm)
    for t in timers:
        t.join()
    part = stopped.value.result
    assert part.summary["interrupted"]
    n = part.summary["steps"]
    assert len(part.curve["step"]) == n + 1 and part.curve["step"][-1] == n
    for c in CURVE_COLUMNS:  # the partial curve is the reference's first n steps, no half-step row
        assert part.curve[c].tobytes() == reference.curve[c][: n + 1].tobytes(), c
    resumed = uniaxial_stretch(**SMALL, checkpoint=ck, resume=True)
    assert_same_result(reference, resumed)


def _cli(out: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "tissue",
        "stretch",
        "--length",
        "12",
        "--width",
        "4",
        "--step",
        "0.002",
        "--max-stretch",
        "1.9",
        "--grip",
        "clamp",
        "--snapshots",
        "1.3,1.6,1.8",
        "--no-figures",
        "--quiet",
        "--out",
        str(out),
        *extra,
    ]


def _outputs(out: Path) -> dict[str, bytes]:
    files = {
        p.relative_to(out).as_posix(): p.read_bytes()
        for p in sorted(out.rglob("*"))
        if p.is_file() and p.name != tissue.io.atomic.LOCK_NAME
    }  # the lock holds the pid: not a result
    summary = json.loads(files.pop("summary.json"))
    for k in NOT_RESULTS:
        summary.pop(k, None)
    files["summary.json"] = json.dumps(summary, sort_keys=True).encode()
    return files


def test_sigkill_then_resume_is_bitwise(tmp_path):
    """The acceptance test of issue 8: kill -9 a stretch run mid-way, resume it with --resume,
    and compare every output file with an uninterrupted run's, byte for byte."""
    ref, killed = tmp_path / "ref", tmp_path / "killed"
    subprocess.run(_cli(ref), check=True, timeout=600)
    proc = subprocess.Popen(_cli(killed, "--checkpoint-every", "0"))
    ck, step = killed / "checkpoint.npz", 0
    deadline = time.monotonic() + 300
    try:
        while step < 380 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            with contextlib.suppress(tissue.CheckpointError):  # not written yet
                step = checkpoint.read(ck, "stretch")[0]["step"]
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert step >= 380, "the run ended before it could be killed"
    assert not (killed / "summary.json").exists()
    # The same command without --resume refuses to overwrite the unfinished run.
    refused = subprocess.run(_cli(killed), capture_output=True, text=True)
    assert refused.returncode == 2 and "--resume" in refused.stderr
    subprocess.run(_cli(killed, "--resume"), check=True, timeout=600)
    assert not ck.exists()
    resumed_summary = json.loads((killed / "summary.json").read_text())
    assert resumed_summary["resumed_at_steps"][0] >= 380
    assert _outputs(ref) == _outputs(killed)
    # Resuming a finished run is a no-op.
    done = subprocess.run(_cli(killed, "--resume"), capture_output=True, text=True)
    assert done.returncode == 0 and "nothing to resume" in done.stderr


def test_resume_refuses_other_parameters(tmp_path):
    ck = tmp_path / "c.npz"
    uniaxial_stretch(length=6.0, width=3.0, step=0.01, max_stretch=1.1, checkpoint=ck)
    with pytest.raises(tissue.CheckpointError, match=r"chi 3.7 \(asked 3.6\)"):
        uniaxial_stretch(length=6.0, width=3.0, step=0.01, max_stretch=1.1, chi=3.6, checkpoint=ck, resume=True)
    # A finished checkpoint resumes to the finished result without computing.
    done = uniaxial_stretch(length=6.0, width=3.0, step=0.01, max_stretch=1.1, checkpoint=ck, resume=True)
    assert done.summary["steps"] == 10


@pytest.mark.parametrize("damage", ["missing", "empty", "truncated", "foreign npz", "text", "wrong kind", "bad blob"])
def test_damaged_checkpoints_are_refused(tmp_path, damage):
    ck = tmp_path / "c.npz"
    kw = dict(length=6.0, width=3.0, step=0.01, max_stretch=1.05)
    uniaxial_stretch(**kw, checkpoint=ck)
    raw = ck.read_bytes()
    if damage == "missing":
        ck.unlink()
    elif damage == "empty":
        ck.write_bytes(b"")
    elif damage == "truncated":
        ck.write_bytes(raw[: len(raw) // 2])
    elif damage == "foreign npz":
        np.savez(ck, a=np.arange(3))
    elif damage == "text":
        ck.write_text("step,stretch\n1,1.0\n")
    elif damage == "wrong kind":
        checkpoint.write(ck, "sweep", {}, {}, {})
    elif damage == "bad blob":
        meta, arrays, blobs = checkpoint.read(ck, "stretch")
        blobs["tissue"] = blobs["tissue"][:-40]
        checkpoint.write(ck, "stretch", meta, arrays, blobs)
    with pytest.raises(tissue.CheckpointError):
        uniaxial_stretch(**kw, checkpoint=ck, resume=True)


def test_contradictory_checkpoint_options():
    with pytest.raises(InvalidParameterError, match="resume=True needs checkpoint"):
        uniaxial_stretch(length=6.0, width=3.0, resume=True)
    with pytest.raises(InvalidParameterError, match="do not also pass tissue"):
        uniaxial_stretch(tissue=tissue.hexagonal_strip(6, 3), checkpoint="x.npz", resume=True)
    with pytest.raises(InvalidParameterError, match="checkpoint_every"):
        uniaxial_stretch(length=6.0, width=3.0, checkpoint="x.npz", checkpoint_every=-1)


def test_cli_checkpoint_options_are_checked(tmp_path):
    from tissue.cli import main

    assert main(["stretch", "--out", str(tmp_path), "--checkpoint-every", "-5", "--quiet"]) == 2
    assert main(["stretch", "--out", str(tmp_path), "--checkpoint-every", "nan", "--quiet"]) == 2


def test_other_contradictory_options(tmp_path):
    from tissue.cli import main

    with pytest.raises(InvalidParameterError, match="L-BFGS takes no dt"):
        uniaxial_stretch(length=6.0, width=3.0, solver="lbfgs", dt=0.05)
    assert main(["stretch", "--out", str(tmp_path), "--no-figures", "--figure-format", "pdf", "--quiet"]) == 2


def test_sigkill_of_an_ensemble_then_resume_gives_the_same_table(tmp_path):
    """The whole process group (parent and pool workers) is killed once two samples are in
    the journal; `--resume` computes the rest and the table equals an uninterrupted one."""
    from tissue import sweep

    def cmd(out: Path, *extra: str) -> list[str]:
        return [
            sys.executable,
            "-m",
            "tissue",
            "ensemble",
            "--samples",
            "6",
            "--cells",
            "60",
            "--aspect",
            "2",
            "--step",
            "0.005",
            "--workers",
            "1",
            "--quiet",
            "--out",
            str(out),
            *extra,
        ]

    ref, killed = tmp_path / "ref.csv", tmp_path / "killed.csv"
    subprocess.run(cmd(ref), check=True, timeout=600)
    proc = subprocess.Popen(cmd(killed), start_new_session=True)
    journal = Path(str(killed) + ".partial")
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            if journal.exists() and journal.read_text().count("\n") >= 2:
                break
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not killed.exists(), "the ensemble finished before it could be killed"
    subprocess.run(cmd(killed, "--resume"), check=True, timeout=600)

    def results(path: Path) -> list[dict]:
        return [
            {k: repr(v) for k, v in r.items() if k not in ("seconds", "wall_seconds")}  # repr: nan == nan
            for r in sweep.read_csv(path).rows
        ]

    assert results(killed) == results(ref)


def test_newton_with_stability_resumes_bit_for_bit(tmp_path):
    """The Newton solver (its symbolic factorization is cached per thread, never saved) and the
    stability columns (Lanczos from a fixed start) give the bits of an uninterrupted run. Stopped
    after the first T1 (step 99 of 125: the resumed run factorizes a topology the start never
    had) and before the next two."""
    small = {**SMALL, "step": 0.004, "solver": "newton", "stability": True, "max_stretch": 1.5}
    whole = uniaxial_stretch(**small)
    assert np.count_nonzero(whole.curve["transitions"][100:]) >= 2, "no T1 after the resume point"
    ck = tmp_path / "run.ckpt.npz"

    def stop(rec: dict) -> None:
        if rec["step"] == 105:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted) as stopped:
        uniaxial_stretch(**small, checkpoint=ck, checkpoint_every=1e9, progress=stop)
    part = stopped.value.result
    assert part.summary["interrupted"]
    resumed = uniaxial_stretch(**small, checkpoint=ck, resume=True)
    for c in whole.curve:
        assert whole.curve[c].tobytes() == resumed.curve[c].tobytes(), c
    assert whole.final.vertices.tobytes() == resumed.final.vertices.tobytes()


# -- interrupts and damaged state ------------------------------------------------------------------


def test_damaged_checkpoint_headers_are_checkpoint_errors(tmp_path):
    ck = tmp_path / "ck.npz"
    tissue.uniaxial_stretch(length=4.0, width=2.0, step=0.05, max_stretch=1.1, checkpoint=ck)
    data = ck.read_bytes()
    for where in (b"{'descr'", b"'shape'"):  # the .npy header's dict: tokenize / syntax errors
        at = data.find(where)
        if at < 0:
            continue
        bad = bytearray(data)
        bad[at : at + 3] = b'("\x00'
        ck.write_bytes(bytes(bad))
        with pytest.raises(CheckpointError):
            tissue.io.checkpoints.read(ck, "stretch")
    with pytest.raises(CheckpointError, match="folder"):
        tissue.io.checkpoints.read(tmp_path, "stretch")


def test_ctrl_c_stops_a_loop_of_tensile_tests():
    """Ctrl-C used to return an interrupted result and let the loop go on; now the run raises
    RunInterrupted (a KeyboardInterrupt) with the partial result attached."""
    p = subprocess.Popen(
        [
            sys.executable,
            "-c",
            textwrap.dedent("""
        import tissue
        n = 0
        try:
            for i in range(1000):
                tissue.uniaxial_stretch(length=6.0, width=3.0, step=0.002, max_stretch=1.6,
                                        progress=lambda rec: print("step", flush=True) if rec["step"] == 1 else None)
                n += 1
        except tissue.errors.RunInterrupted as exc:
            print("stopped after", n, "runs; partial steps", exc.result.summary["steps"], flush=True)
    """),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        preexec_fn=_sigint_default,
    )
    assert p.stdout.readline().strip() == "step"
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()  # not left running into the next tests
        p.communicate()
        raise
    assert p.returncode == 0, err
    assert "stopped after 0 runs" in out


def test_run_interrupted_is_a_keyboard_interrupt():
    assert issubclass(RunInterrupted, KeyboardInterrupt)


def test_a_scene_state_is_refused_for_another_tissue_with_the_same_keys():
    """Two builds of one strip have the same vertex keys, so a key check alone accepted the
    state of either for the other; the state now carries the tissue's fingerprint."""
    a, b = tissue.hexagonal_strip(6.0, 3.0), tissue.hexagonal_strip(6.0, 3.0)
    b.vertices = b.vertices * 1.01
    scene = tissue.Scene(a, tissue.params.vertex_model(0.16, 3.7))
    state = scene.to_state()
    tissue.Scene.from_state(state, a)
    with pytest.raises(tissue.InvalidTissueError, match="saved with another tissue"):
        tissue.Scene.from_state(state, b)
