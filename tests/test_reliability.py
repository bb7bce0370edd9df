"""Reliability, second round (issue #25): a scene never acts on vertices it no longer has, every
way a run ends is a documented ending, a run folder holds one run, and copies are copies. Each
class is a rule; the tests below are its members (the random call sequences: test_fuzz.py)."""

from __future__ import annotations

import concurrent.futures
import copy
import json
import multiprocessing
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tissue
from conftest import ENV, TINY, python_child
from tissue.cli import main
from tissue.errors import StorageError, TissueError, TissueWarning
from tissue.io import checkpoints
from tissue.io.atomic import file_lock
from tissue.tensile import load_frames, uniaxial_stretch

KAPPA, CHI = 0.16, 3.7
#: A `tissue stretch` of a few seconds.
ARGS = ["--length", "8", "--width", "4", "--step", "0.01", "--max-stretch", "1.4", "--snapshots", "1.2"]


def _merged_scene() -> tuple[tissue.Tissue, tissue.Scene]:
    """A scene whose group "all" holds every vertex, after a Tissue.t1 outside the scene
    merged one of them away."""
    t = tissue.hexagonal_strip(6, 3)
    s = tissue.Scene(t, KAPPA, CHI)
    s.set_group("all", np.arange(t.n_vertices))
    s.set_group("one", [0])
    kinds = [t.classify_edge(e) for e in range(t.n_edges)]
    edge = next(e for e, k in enumerate(kinds) if k == "merge")
    n = t.n_vertices
    t.t1(edge, 0.15)
    assert t.n_vertices < n
    return t, s


# -- class 1: a scene never acts on vertices it no longer has ---------------------------------


@pytest.mark.parametrize(
    "use",
    [
        lambda s: s.group("all"),
        lambda s: s.reaction("all"),
        lambda s: s.connected("all", "one"),
        lambda s: s.move_group("all", 0.1),
        lambda s: s.fix_group("all"),
        lambda s: s.solve(),
    ],
    ids=["group", "reaction", "connected", "move_group", "fix_group", "solve"],
)
def test_a_scene_refuses_a_vertex_merged_away_outside_it(use):
    """Regression: each of these hit a panic in the core (InternalError, text on stderr)."""
    _, s = _merged_scene()
    with pytest.raises(tissue.TopologyError, match="changed under this scene.*set_group"):
        use(s)


def test_naming_the_group_again_recovers_the_scene():
    t, s = _merged_scene()
    s.set_group("all", np.arange(t.n_vertices))
    assert len(s.group("all")) == t.n_vertices
    s.reaction("all")


def test_groups_follow_a_t1_that_keeps_their_vertices():
    t = tissue.hexagonal_strip(6, 3)
    s = tissue.Scene(t, KAPPA, CHI)
    s.set_group("g", [0, 1, 2])
    keys = t.vertices[s.group("g")]
    bulk = next(e for e in range(t.n_edges) if t.classify_edge(e) == "bulk")
    t.t1(bulk, 0.15)
    assert np.array_equal(t.vertices[s.group("g")], keys)


@pytest.mark.parametrize("make", ["scene", "box"])
def test_the_tissue_of_a_scene_cannot_be_swapped(make):
    """Regression: assigning Scene.tissue silently re-labelled the groups onto another tissue."""
    if make == "scene":
        t = tissue.hexagonal_strip(6, 3)
        obj = tissue.Scene(t, KAPPA, CHI)
    else:
        from tissue.uniaxial_box import UniaxialBox

        t = tissue.hexagonal_periodic(4, 4)
        obj = UniaxialBox(t, tissue.VertexModel(KAPPA, CHI), tissue.RelaxOptions(), None, tissue.BoxOptions())
    with pytest.raises(TissueError, match="cannot be swapped"):
        obj.tissue = t.copy()
    assert obj.tissue is t


def test_thread_pool_failure_is_a_tissue_error():
    """Regression: set_num_threads(100) under a memory limit raised a PanicException (a
    BaseException that `except Exception` misses)."""
    p = python_child("""
        import resource, tissue
        size = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (size + 40 * 2**20, resource.RLIM_INFINITY))
        try:
            tissue.set_num_threads(100)
        except tissue.TissueError as exc:
            print(type(exc).__name__, exc)
    """)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("ThreadPoolError") and "threads" in p.stdout
    assert "panicked" not in p.stderr


def _raising_alarm(after: float):
    def budget(signum, frame):
        raise TimeoutError("time budget spent")

    old = signal.signal(signal.SIGALRM, budget)
    signal.setitimer(signal.ITIMER_REAL, after)
    return old


@pytest.mark.parametrize("call", ["relax", "solve"])
def test_a_users_signal_handler_exception_comes_out_unchanged(call):
    """Regression: an exception a handler raised (a time budget via SIGALRM) came out of
    relax as KeyboardInterrupt."""
    t = tissue.hexagonal_patch(40, 40)
    t.vertices = t.vertices * 1.05
    old = _raising_alarm(0.05)
    try:
        with pytest.raises(TimeoutError, match="time budget spent"):
            if call == "relax":
                t.relax(KAPPA, CHI, solver="euler", dt=1e-4, tol=1e-14, max_iter=10**8)
            else:
                tissue.Scene(t, KAPPA, CHI, solver="euler", dt=1e-4, tol=1e-14, max_iter=10**8, t1=False).solve()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# -- class 2: every way a run can end is a documented ending ----------------------------------


def test_a_users_exception_in_a_run_keeps_the_checkpoint(tmp_path):
    ck = tmp_path / "c.npz"
    old = _raising_alarm(0.5)
    try:
        with pytest.raises(TimeoutError):
            uniaxial_stretch(length=8, width=4, step=0.001, max_stretch=2.0, checkpoint=ck, checkpoint_every=1e9)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    meta, _, _ = checkpoints.read(ck, "stretch")
    assert meta["step"] >= 0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_end_a_run_as_ctrl_c_does(tmp_path, sig):
    """Regression: SIGTERM / SIGHUP exited 143 / 129 with no checkpoint and no partial results."""
    out = tmp_path / "run"
    # Long enough (2,000 steps) that a loaded machine cannot finish it before the signal.
    cmd = [sys.executable, "-m", "tissue", "stretch", *ARGS, "--step", "0.0005", "--max-stretch", "2.0"]
    proc = subprocess.Popen(
        [*cmd, "--checkpoint-every", "0", "--no-figures", "--quiet", "--out", str(out)],
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not (out / "checkpoint.npz").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(sig)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 128 + sig, err
    assert signal.Signals(sig).name in err and "Traceback" not in err
    assert (out / "checkpoint.npz").is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["signal"] == sig
    assert (out / "curve.csv").is_file() and not list(out.glob(".*lock"))


def test_an_unwritable_checkpoint_is_refused_before_the_run(tmp_path):
    (tmp_path / "file").write_text("")
    t0 = time.perf_counter()
    with pytest.raises(StorageError, match="cannot be written"):
        uniaxial_stretch(**TINY, checkpoint=tmp_path / "file" / "c.npz")
    with pytest.raises(tissue.InvalidParameterError, match="is a folder"):
        uniaxial_stretch(**TINY, checkpoint=tmp_path)
    assert time.perf_counter() - t0 < 5, "refused before any work"


def test_a_full_disk_at_the_last_checkpoint_keeps_the_results(tmp_path, monkeypatch, tiny_run):
    def full(*args, **kw):
        raise StorageError(28, "could not write c.npz: No space left on device")

    monkeypatch.setattr(checkpoints, "write", full)
    with pytest.warns(TissueWarning, match="No space left"):
        r = uniaxial_stretch(**TINY, checkpoint=tmp_path / "c.npz", checkpoint_every=0)
    assert r.summary["steps"] == tiny_run.summary["steps"] and not r.summary["stopped"]
    assert r.curve["stress"].tobytes() == tiny_run.curve["stress"].tobytes()


# -- class 3: a run folder holds one run ---------------------------------------------------------


@pytest.fixture
def cli(capsys):
    def run(*args: str) -> tuple[int, str]:
        capsys.readouterr()
        rc = main(list(args))
        return rc, capsys.readouterr().err

    return run


def test_a_fresh_run_removes_every_artefact_of_an_earlier_one(tmp_path, cli):
    """Regression: an earlier run's frames/, necking.gif and vtk/ stayed beside a new run."""
    out = tmp_path / "run"
    for name in ("frames/step_000001.npz", "frames/.step_000002.npz.x.npz", "necking.gif", "necking.mp4"):
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(b"old")
    for name in ("vtk/run.pvd", "vtk/run_000000.vtu", "initial.npz", "fig2_necking.pdf", ".curve.csv.abc.csv"):
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(b"old")
    (out / "notes.txt").write_text("mine")
    rc, err = cli("stretch", *ARGS, "--out", str(out), "--quiet", "--no-figures")
    assert rc == 0, err
    left = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert left == ["curve.csv", "events.csv", "final.npz", "initial.npz", "notes.txt", "snapshots/stretch_1.200.npz",
                    "summary.json"]  # fmt: skip
    assert (out / "initial.npz").read_bytes() != b"old"


def test_readers_skip_atomic_write_temporaries(tmp_path):
    """Regression: a kill -9 during a frame write left a temporary that broke export and animate."""
    frames = tmp_path / "frames"
    uniaxial_stretch(**TINY, frames=frames, frame_every=0.2)
    n = len(load_frames(tmp_path, "frames"))
    (frames / ".step_000020.npz.k3j1.npz").write_bytes(b"half a file")
    assert len(load_frames(tmp_path, "frames")) == n
    assert len(load_frames(tmp_path)) == n


def test_a_resume_removes_what_a_killed_write_left(tmp_path):
    frames = tmp_path / "frames"
    ck = tmp_path / "c.npz"
    cfg = dict(TINY, max_stretch=1.2)
    uniaxial_stretch(**cfg, frames=frames, frame_every=0.02, checkpoint=ck)
    (frames / ".step_000004.npz.k3j1.npz").write_bytes(b"half a file")
    uniaxial_stretch(**cfg, frames=frames, frame_every=0.02, checkpoint=ck, resume=True)
    assert not list(frames.glob(".*"))


def test_resume_of_a_finished_run_compares_the_parameters(tmp_path, cli):
    """Regression: --resume of a finished run with other parameters exited 0 with the old results."""
    out = tmp_path / "run"
    assert cli("stretch", *ARGS, "--out", str(out), "--quiet", "--no-figures")[0] == 0
    rc, err = cli("stretch", *ARGS, "--chi", "3.6", "--out", str(out), "--quiet", "--no-figures", "--resume")
    assert rc == 2 and "chi 3.7 (asked 3.6)" in err
    rc, err = cli("stretch", *ARGS, "--out", str(out), "--quiet", "--no-figures", "--resume")
    assert rc == 0 and "nothing to resume" in err


def test_the_python_api_takes_the_same_lock_as_the_cli(tmp_path):
    """Regression: two resumes of one checkpoint from Python both ran, one losing its result."""
    ck = tmp_path / "c.npz"
    with file_lock(ck), pytest.raises(tissue.InvalidParameterError, match="in use by another run"):
        uniaxial_stretch(**TINY, checkpoint=ck)
    uniaxial_stretch(**TINY, checkpoint=ck)
    assert not list(tmp_path.glob(".*lock")), "no lock of a finished process stays"


@pytest.mark.parametrize(
    "argv",
    [["--chi", "3.7"], ["--chi", "3.7", "--max-iter", "3"], ["--chi", "4.5"]],
    ids=["done", "stopped", "chi-4.5"],
)
def test_no_lock_file_stays_after_a_run(tmp_path, cli, argv):
    out = tmp_path / "run"
    rc, err = cli("stretch", *ARGS, *argv, "--out", str(out), "--quiet", "--no-figures")
    assert rc == (0 if argv == ["--chi", "3.7"] else 1), err  # 1: stopped, partial results (README)
    assert not [p for p in out.rglob(".*") if "lock" in p.name]
    if rc == 1:
        assert (out / "summary.json").is_file() and json.loads((out / "summary.json").read_text())["stopped"]


@pytest.mark.parametrize("target", ["final.npz", "summary.json", "snapshots/x.npz"])
def test_export_never_writes_over_the_runs_own_files(tmp_path, cli, target):
    out = tmp_path / "run"
    assert cli("stretch", *ARGS, "--out", str(out), "--quiet", "--no-figures")[0] == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    rc, err = cli("export", str(out), "--trajectory", str(out / target))
    assert rc == 2 and "file of the tensile run" in err or "folder of a tensile run" in err
    assert before == {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}


# -- class 7: copies are copies, and objects travel ---------------------------------------------


def _same_result(a: tissue.StretchResult, b: tissue.StretchResult) -> None:
    assert a.config == b.config
    assert json.dumps(a.summary, sort_keys=True, default=str) == json.dumps(b.summary, sort_keys=True, default=str)
    for name in ("curve", "events"):
        x, y = getattr(a, name), getattr(b, name)
        assert list(x) == list(y) and all(np.asarray(x[k]).tobytes() == np.asarray(y[k]).tobytes() for k in x)
    assert a.initial.to_state() == b.initial.to_state() and a.final.to_state() == b.final.to_state()
    assert [s["tissue"].to_state() for s in a.snapshots] == [s["tissue"].to_state() for s in b.snapshots]
    assert a.rearranged.tobytes() == b.rearranged.tobytes()


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_tissue_scene_and_result_copy_bit_for_bit(tiny_run, how):
    clone = (lambda o: pickle.loads(pickle.dumps(o))) if how == "pickle" else copy.deepcopy
    t = tissue.hexagonal_strip(6, 3)
    t.t1(next(e for e in range(t.n_edges) if t.classify_edge(e) == "bulk"), 0.15)
    t.provenance = {"build": "test"}
    s = tissue.Scene(t, KAPPA, CHI, tol=1e-6)
    s.set_group("g", [0, 1])
    t2 = clone(t)
    assert t2 is not t and t2.to_state() == t.to_state() and t2.provenance == t.provenance
    t3, s3 = clone([t, s])
    assert s3.tissue is t3 and s3.to_state() == s.to_state()
    s3.solve()  # the copy acts on its own tissue only
    assert t.to_state() == t2.to_state() != t3.to_state()
    _same_result(tiny_run, clone(tiny_run))
    assert copy.copy(t).to_state() == t.to_state() and copy.copy(t)._core is not t._core
    assert copy.copy(s).tissue is t


def test_objects_travel_through_a_process_pool(tiny_run):
    t = tissue.hexagonal_strip(6, 3)
    s = tissue.Scene(t, KAPPA, CHI)
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        energy = pool.submit(t.energy, KAPPA, CHI)
        back = pool.submit(copy.copy, t)
        scene_energy = pool.submit(s.energy)
        result = pool.submit(copy.deepcopy, tiny_run)
        assert energy.result() == t.energy(KAPPA, CHI)
        assert back.result().to_state() == t.to_state()
        assert scene_energy.result() == s.energy()
        _same_result(tiny_run, result.result())


def test_run_interrupted_pickles_with_its_result(tiny_run):
    exc = tissue.errors.RunInterrupted("stopped", tiny_run, signal=signal.SIGTERM)
    back = pickle.loads(pickle.dumps(exc))
    assert str(back) == "stopped" and back.signal == signal.SIGTERM
    _same_result(tiny_run, back.result)
    assert isinstance(pickle.loads(pickle.dumps(tissue.errors.Terminated(15))), KeyboardInterrupt)


def test_no_panic_text_reaches_stderr():
    p = python_child("""
        import numpy as np, tissue
        t = tissue.hexagonal_strip(6, 3)
        s = tissue.Scene(t, 0.16, 3.7)
        s.set_group("all", np.arange(t.n_vertices))
        e = next(e for e in range(t.n_edges) if t.classify_edge(e) == "merge")
        t.t1(e, 0.15)
        try:
            s.reaction("all")
        except tissue.TissueError as exc:
            print(type(exc).__name__)
    """)
    assert p.stdout.strip() == "TopologyError" and p.stderr == "", p.stderr


_ = (os, Path)


# -- class 5: numbers at the edges ------------------------------------------------------------


@pytest.mark.parametrize("step", ["1e-300", "1e-320", "1e-7"])
def test_work_that_cannot_finish_is_refused_with_the_estimate(cli, tmp_path, step):
    """Regression: --step 1e-300 ran forever (1 + k 1e-300 == 1), 1e-7 meant 2.5e7 steps with no
    word, 1e-320 ended in an OverflowError traceback."""
    rc, err = cli("stretch", "--step", step, "--out", str(tmp_path / "run"), "--quiet")
    assert rc == 2 and "loading steps" in err and "larger step" in err and len(err.strip().splitlines()) == 1


def test_a_closed_pipe_is_no_traceback():
    """Regression: `tissue theory | true` printed a BrokenPipeError traceback."""
    p = subprocess.run(
        f"{sys.executable} -m tissue theory | true", shell=True, capture_output=True, text=True, env=ENV, timeout=120
    )
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr


@pytest.mark.parametrize("bad", [-1, 0, True, 1.5])
def test_snapshot_every_is_a_count(bad):
    """Regression: snapshot_every=-1 silently kept every step."""
    with pytest.raises(tissue.InvalidParameterError, match="snapshot_every"):
        tissue.periodic_uniaxial(4, 4, snapshot_every=bad)
