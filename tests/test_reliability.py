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
    old = _raising_alarm(3600.0)

    def arm(rec: dict) -> None:
        # The budget runs out 0.02 s after the first loading step, wherever the run is then
        # (a fixed alarm from the call could fire before the loop on a loaded machine).
        if rec["step"] == 1:
            signal.setitimer(signal.ITIMER_REAL, 0.02)

    try:
        with pytest.raises(TimeoutError):
            uniaxial_stretch(
                length=8, width=4, step=0.001, max_stretch=2.0, checkpoint=ck, checkpoint_every=1e9, progress=arm
            )
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    meta, _, _ = checkpoints.read(ck, "stretch")
    assert meta["step"] >= 1


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_end_a_run_as_ctrl_c_does(tmp_path, sig):
    """Regression: SIGTERM / SIGHUP exited 143 / 129 with no checkpoint and no partial results."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "tissue", "stretch", *ARGS, "--step", "0.002", "--max-stretch", "2.0"]
    proc = subprocess.Popen(
        [*cmd, "--checkpoint-every", "0", "--no-figures", "--quiet", "--out", str(out)],
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
        # The run handles a signal left at its default; under nohup (or a shell that ignores
        # SIGHUP) the child would inherit SIG_IGN and, by design, keep running.
        preexec_fn=lambda: signal.signal(sig, signal.SIG_DFL),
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
    [["--chi", "3.7"], ["--chi", "3.7", "--max-iter", "3"], ["--chi", "4.5", "--solver", "fire"]],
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


# -- class 4: what save writes, load reads --------------------------------------------------------


def _inverted() -> tissue.Tissue:
    """A strip with one vertex moved by hand across its cell: a cell inverts, edges cross."""
    t = tissue.hexagonal_strip(4, 2)
    v = t.vertices.copy()
    v[0] = v[5] + 3.0
    t.vertices = v
    return t


def _collapsed() -> tissue.Tissue:
    """A strip with its first cell shrunk to 1e-9 of its size: its vertices all but coincide."""
    t = tissue.hexagonal_strip(4, 2)
    v = t.vertices.copy()
    c = t.cells[0]
    v[c] = v[c].mean(0) + 1e-9 * (v[c] - v[c].mean(0))
    t.vertices = v
    return t


#: Every writer of tissue files, with the reader of what it writes.
WRITERS = {
    "snapshot npz": (lambda p, t: tissue.io.save(p / "t.npz", t), lambda p: tissue.io.load(p / "t.npz")),
    "snapshot h5": (lambda p, t: tissue.io.save(p / "t.h5", t), lambda p: tissue.io.load(p / "t.h5")),
    "trajectory npz": (
        lambda p, t: tissue.io.write_trajectory(p / "r.npz", [{"stretch": 1.0, "step": 0, "tissue": t}]),
        lambda p: tissue.io.read_trajectory(p / "r.npz")[0]["tissue"],
    ),
    "trajectory h5": (
        lambda p, t: tissue.io.write_trajectory(p / "r.h5", [{"stretch": 1.0, "step": 0, "tissue": t}]),
        lambda p: tissue.io.read_trajectory(p / "r.h5")[0]["tissue"],
    ),
    "state": (
        lambda p, t: (p / "s.bin").write_bytes(t.to_state()),
        lambda p: tissue.Tissue.from_state((p / "s.bin").read_bytes()),
    ),
}


@pytest.mark.parametrize("damage", [_inverted, _collapsed], ids=["inverted", "collapsed"])
@pytest.mark.parametrize("writer", list(WRITERS))
def test_a_writer_refuses_what_its_reader_would_refuse(tmp_path, writer, damage):
    """Regression: save() wrote a tissue with an inverted cell (or vertices all but coinciding)
    that load() then refused. Now each writer either refuses it (naming the reason, writing
    nothing) or its reader reads back the very tissue."""
    write, read = WRITERS[writer]
    t = damage()
    try:
        write(tmp_path, t)
    except tissue.InvalidTissueError as exc:
        assert "cannot be written" in str(exc) and "to_state" in str(exc)
        assert not [f for f in tmp_path.iterdir()], "a refused write left a file"
        return
    back = read(tmp_path)
    assert back.to_state() == t.to_state() if writer == "state" else np.array_equal(back.vertices, t.vertices)


@pytest.mark.parametrize("writer", list(WRITERS))
def test_every_file_a_writer_makes_reads_back_to_the_same_tissue(tmp_path, writer):
    """A periodic tissue with per-cell mechanics, through each writer and its reader."""
    t = tissue.periodic.hexagonal_periodic(4, 4)
    t.vertices = t.vertices + 0.37  # cells across the box's edges
    t.set_cell_parameters(chi=np.linspace(3.6, 3.8, t.n_cells))
    write, read = WRITERS[writer]
    write(tmp_path, t)
    back = read(tmp_path)
    assert np.array_equal(back.vertices, t.vertices)
    assert [list(c) for c in back.cells] == [list(c) for c in t.cells]
    assert np.array_equal(back.areas(), t.areas()) and back.periodic_box() == t.periodic_box()
    assert np.array_equal(back.cell_parameters()["chi"], t.cell_parameters()["chi"])


def test_vtk_of_a_periodic_tissue_draws_each_cell_with_its_own_area(tmp_path):
    """Regression: export_vtk of a periodic tissue drew its cells from the wrapped positions:
    polygons spanning the box, areas down to -3 where the field said 1."""
    import meshio

    t = tissue.periodic.hexagonal_periodic(4, 4)
    t.vertices = t.vertices + 0.37
    tissue.io.export_vtk(tmp_path / "p.pvd", t)
    m = meshio.read(tmp_path / "p_000000.vtu")
    polys = [poly for block in m.cells for poly in block.data]
    x, y = m.points[:, 0], m.points[:, 1]
    drawn = np.array([0.5 * np.sum(x[p] * np.roll(y[p], -1) - np.roll(x[p], -1) * y[p]) for p in polys])
    assert np.allclose(drawn, t.areas(), rtol=0, atol=1e-12)
    field = np.concatenate(m.cell_data["area"])
    assert np.allclose(drawn, field, rtol=0, atol=1e-12)
    # Every point is an image of the tissue's vertex it names.
    vertex = m.point_data["vertex"]
    shift = (m.points[:, :2] - t.vertices[vertex]) / np.array(t.periodic_box())
    assert np.allclose(shift, np.rint(shift), atol=1e-9)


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
    s4, t4 = clone([s, t])  # the scene first: its tissue is copied with it, once
    assert s4.tissue is t4 and t4 is not t and s4.to_state() == s.to_state()
    s5 = clone(s)
    assert s5.tissue is not t and s5.tissue.to_state() == t.to_state() and s5.tissue.provenance == t.provenance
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


#: Calls that take numbers, each given numpy scalars where Python numbers would do.
NUMPY_SCALARS = {
    "hexagonal_strip": lambda: tissue.hexagonal_strip(np.int64(6), np.float32(4)),
    "VertexModel": lambda: tissue.VertexModel(np.float32(0.16), np.float64(3.7)),
    "RelaxOptions": lambda: tissue.RelaxOptions(tol=np.float32(1e-6), max_iter=np.int64(100), dt=np.float64(0.01)),
    "T1Options": lambda: tissue.T1Options(d_t=np.float32(0.1), new_length_factor=np.float64(1.5)),
    "StretchConfig": lambda: tissue.StretchConfig(length=np.int64(8), step=np.float32(0.01), chi=np.float32(3.7)),
    "voronoi_tissue": lambda: tissue.voronoi_tissue(np.int64(30), np.float32(2), seed=np.int64(1), lloyd=np.int32(1)),
    "set_cell_parameters": lambda: tissue.hexagonal_strip(4, 2).set_cell_parameters(chi=np.float32(3.6)),
    "Tissue.t1": lambda: tissue.hexagonal_strip(4, 2).t1(np.int64(3), np.float64(0.2)),
}


@pytest.mark.parametrize("call", list(NUMPY_SCALARS))
def test_numpy_scalars_are_taken_wherever_python_numbers_are(call):
    NUMPY_SCALARS[call]()


def test_a_config_of_numpy_scalars_is_plain_python_numbers():
    """A StretchConfig given numpy scalars holds the Python numbers they stand for once
    validated, so its summary, checkpoint and resume comparison see plain values."""
    cfg = tissue.StretchConfig(length=np.int64(8), step=np.float32(0.01), snapshot_stretches=(np.float64(1.2),))
    cfg = cfg.validate()
    assert type(cfg.length) is int and type(cfg.step) is float and type(cfg.snapshot_stretches[0]) is float
    assert cfg.step == float(np.float32(0.01))


#: Values that are not numbers where a number belongs, which would once have been taken (a
#: bool as 0 or 1, a string parsed) or have ended in a bare TypeError.
NOT_NUMBERS = {
    "hexagonal_strip bool": lambda: tissue.hexagonal_strip(True, 4),
    "VertexModel bool": lambda: tissue.VertexModel(True, 3.7),
    "VertexModel str": lambda: tissue.VertexModel("0.16", 3.7),
    "VertexModel numpy bool": lambda: tissue.VertexModel(np.bool_(True), 3.7),
    "RelaxOptions tol str": lambda: tissue.RelaxOptions(tol="1e-7"),
    "T1Options d_t bool": lambda: tissue.T1Options(d_t=True),
    "StretchConfig kappa bool": lambda: tissue.StretchConfig(kappa=True).validate(),
    "StretchConfig step str": lambda: tissue.StretchConfig(step="0.01").validate(),
    "set_cell_parameters bool": lambda: tissue.hexagonal_strip(4, 2).set_cell_parameters(chi=True),
    "set_cell_parameters str": lambda: tissue.hexagonal_strip(4, 2).set_cell_parameters(kappa="0.2"),
    "voronoi seed float": lambda: tissue.voronoi_tissue(30, 2, seed=1.5),
    "voronoi lloyd bool": lambda: tissue.voronoi_tissue(30, 2, lloyd=True),
    "voronoi_strip n_cells float": lambda: tissue.disorder.voronoi_strip(30.7, 2),
    "move_group str": lambda: _scene_with_group().move_group("g", "1", 0),
}


def _scene_with_group() -> tissue.Scene:
    s = tissue.Scene(tissue.hexagonal_strip(4, 2), KAPPA, CHI)
    s.set_group("g", [0, 1])
    return s


@pytest.mark.parametrize("call", list(NOT_NUMBERS))
def test_what_is_not_a_number_is_refused_by_name(call):
    with pytest.raises(tissue.InvalidParameterError, match="must be"):
        NOT_NUMBERS[call]()


@pytest.mark.parametrize("index", [2**63, 2**64, 2**70])
def test_an_index_past_64_bits_is_out_of_range_not_non_integer(index):
    """Regression: a cell index of 2**63 was called "non-integer" (numpy made the list float)."""
    v = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    with pytest.raises(tissue.InvalidTissueError, match=f"{index} out of range"):
        tissue.Tissue.from_polygons(v, [[0, 1, 2, index]])
    s = tissue.Scene(tissue.hexagonal_strip(4, 2), KAPPA, CHI)
    with pytest.raises(tissue.InvalidParameterError, match=f"{index} out of range"):
        s.set_group("g", [0, index])


# -- class 6: messages that point at the cause; analyses that say when they cannot tell -------


@pytest.mark.parametrize(
    ("change", "cause"),
    [
        ({"chi": 0.0}, "no stress-free hexagon"),
        ({"d_t": 2.0}, "born below the T1 threshold"),
        ({"d_t": 0.7}, "born below the T1 threshold"),
        ({"new_length_factor": 50.0}, "longer than a cell is wide"),
    ],
    ids=["chi 0", "d_t 2", "d_t 0.7", "new_length_factor 50"],
)
def test_a_run_the_parameters_doom_names_the_cause_not_a_smaller_dt(change, cause):
    """Regression: "lower dt" advice where no dt helps (and the CLI had no --dt); chi = 0 ended
    in a ZeroDivisionError. The smallest strip: d_t 0.7 runs 10,000 transitions (the engine's cap
    per solve) before it stops, whatever the size."""
    r = tissue.uniaxial_stretch(length=4, width=2, step=0.01, max_stretch=1.6, progress=False, **change)
    stopped = r.summary["stopped"]
    assert stopped and cause in stopped and "dt" not in stopped.replace("d_t", ""), stopped


def test_the_cli_has_the_dt_its_advice_names(cli, tmp_path):
    rc, err = cli(
        "stretch", *ARGS, "--solver", "fire", "--dt", "0.02", "--out", str(tmp_path / "run"), "--quiet", "--no-figures"
    )
    assert rc == 0, err
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["parameters"]["dt"] == 0.02


def test_a_first_t1_before_any_load_leaves_lambda_t_unresolved():
    """Regression: a first T1 in the first loading step gave lambda_T = 1.0 (the unloaded strip's
    'peak'). Now NaN, with the reason."""
    curve = {
        "stretch": np.array([1.0, 1.1, 1.2, 1.3]),
        "stress": np.array([0.0, 0.02, 0.01, 0.01]),
        "t1_count": np.array([0, 3, 5, 6]),
        "rearranged_fraction": np.array([0.0, 0.1, 0.2, 0.3]),
    }
    a = tissue.tensile.analyse(curve)
    assert np.isnan(a["lambda_T"]) and np.isnan(a["s_T"]) and "not resolved" in a["unresolved"]["lambda_T"]
    curve["t1_count"] = np.array([0, 0, 5, 6])
    assert tissue.tensile.analyse(curve)["lambda_T"] == 1.1


def test_a_strip_that_only_thinned_elastically_has_no_failure_mode():
    """Regression: a strip two cells wide, with no T1 and no rupture, was called "catastrophic"
    (its elastic thinning reached the thread width)."""
    from tissue.disorder.analysis import analyse_curve, failure_mode

    r = tissue.uniaxial_stretch(length=10, width=2, step=0.01, max_stretch=1.3, progress=False)
    assert r.curve["t1_count"][-1] == 0 and not r.summary["ruptured"]
    a = analyse_curve(r)
    assert failure_mode(r) == "none" and a["mode"] == "none" and np.isnan(a["lambda_T"])
    assert "no T1" in a["unresolved"]
