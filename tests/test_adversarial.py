"""Issue #14, adversarial probing: nothing crashes, hangs or lies. One regression test per
severe item (aborts, hangs, full disks, concurrent runs, false successes, quadratic
validation) and tests for each class of unclear error (docs/robustness.md, "Adversarial")."""

from __future__ import annotations

import errno
import hashlib
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import h5py
import numpy as np
import pytest

import tissue
from tissue import _core
from tissue._validate import available_memory
from tissue.errors import (
    CheckpointError,
    InvalidParameterError,
    InvalidTissueError,
    NumericalError,
    RunInterrupted,
    StorageError,
    TissueBusyError,
    TissueError,
    TissueFileNotFoundError,
    TopologyError,
)
from tissue.io import atomic, folder_lock
from tissue.io import snapshots as snap_io

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _python(code: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout, env=ENV, **kw
    )


# -- 1. large requests: refused before allocating, never an abort --------------------------------


def test_huge_patch_is_refused_not_aborted():
    """hexagonal_patch(100000, 100000) used to abort the interpreter (SIGABRT, 240 GB)."""
    r = _python("""
        import tissue
        try:
            tissue.hexagonal_patch(100000, 100000)
        except tissue.InvalidParameterError as exc:
            print("refused:", exc)
    """)
    assert r.returncode == 0, r.stderr
    assert "refused:" in r.stdout and "100000 x 100000" in r.stdout


@pytest.mark.parametrize(
    "build",
    [
        lambda: tissue.hexagonal_periodic(2**32, 2**32),
        lambda: tissue.hexagonal_periodic_rotated(2**32, 2**32),
        lambda: tissue.hexagonal_patch(2**70, 1),
        lambda: tissue.hexagonal_patch(2**33, 2**33),
        lambda: tissue.hexagonal_strip(2**32 * 1.87, 2**32 * 1.24),
        lambda: tissue.hexagonal_strip(1e300, 1.0),
    ],
)
def test_sizes_that_wrap_are_refused(build):
    with pytest.raises(InvalidParameterError, match="too large|would need"):
        build()


def test_a_request_beyond_available_memory_names_what_it_needs():
    cols = rows = 7000  # 4.9e7 cells, under the cap: ~44 GB
    free = available_memory()
    if free is None or free > cols * rows * _core.BYTES_PER_CELL:
        pytest.skip("this machine has the memory for it")
    with pytest.raises(InvalidParameterError, match=r"would need about .* GiB .* available"):
        tissue.hexagonal_patch(cols, rows)


# -- 2. damaged HDF5 files: refused in bounded time ---------------------------------------------


@pytest.fixture()
def sealed_h5(tmp_path) -> Path:
    t = tissue.hexagonal_patch(3, 2)
    return tissue.io.save(tmp_path / "snap.h5", t, cell_stress=t.cell_stress(0.16, 3.7), meta={"stretch": 1.0})


def test_hdf5_is_sealed_with_its_checksum_and_datasets_carry_fletcher32(sealed_h5):
    data = sealed_h5.read_bytes()
    assert data.startswith(snap_io._SEAL_MAGIC)
    assert data[snap_io._USERBLOCK : snap_io._USERBLOCK + 8] == snap_io._HDF5_SIGNATURE
    digest = data[len(snap_io._SEAL_MAGIC) : len(snap_io._SEAL_MAGIC) + 64].decode()
    assert digest == hashlib.sha256(data[snap_io._SEAL_LEN :]).hexdigest()
    with h5py.File(sealed_h5) as f:
        assert f.userblock_size == snap_io._USERBLOCK
        assert f["vertices"].fletcher32 and f["cell_stress"].fletcher32
    assert tissue.load(sealed_h5).n_cells == 6


def test_the_hanging_mutation_is_refused(sealed_h5, tmp_path):
    """Zeroing 16 bytes just after the format string's heap entry hung h5py at 100 % CPU;
    in a subprocess, so that a regression fails by timeout instead of hanging the suite."""
    data = bytearray(sealed_h5.read_bytes())
    at = data.find(b"tissue-snapshot", snap_io._USERBLOCK)
    assert at > 0
    data[at + 16 : at + 32] = bytes(16)
    bad = tmp_path / "bad.h5"
    bad.write_bytes(bytes(data))
    r = _python(
        f"""
        import tissue
        try:
            tissue.load({str(bad)!r})
        except tissue.InvalidTissueError as exc:
            print("refused:", exc)
    """,
        timeout=60,
    )
    assert r.returncode == 0 and "refused:" in r.stdout and "checksum" in r.stdout, r.stderr


def test_every_single_byte_mutation_of_an_h5_snapshot_is_refused(sealed_h5, tmp_path):
    """Before: ~12 % of single-byte mutations loaded with changed content. Now every byte the
    digest covers (everything but the unused tail of the user block) is checked."""
    data = sealed_h5.read_bytes()
    rng = np.random.default_rng(14)
    positions = sorted({*rng.integers(0, len(data), 150).tolist(), *range(0, snap_io._SEAL_LEN, 7)})
    bad = tmp_path / "m.h5"
    original = tissue.load(sealed_h5)
    for i in positions:
        m = bytearray(data)
        m[i] ^= 0x5A
        bad.write_bytes(bytes(m))
        if i < len(snap_io._SEAL_MAGIC):
            # A damaged magic makes it a file with a foreign user block: read unchecked, and
            # its content (every byte after the seal) is intact.
            assert np.array_equal(tissue.load(bad).vertices, original.vertices)
            continue
        with pytest.raises(InvalidTissueError):
            tissue.load(bad)


def test_unsealed_hdf5_of_older_versions_still_loads(tmp_path):
    t = tissue.hexagonal_patch(2, 2)
    path = tmp_path / "old.h5"
    offsets, flat = t._core.cells_csr()
    with h5py.File(path, "w") as f:  # the layout written before the seal
        f.attrs["format"], f.attrs["version"] = "tissue-snapshot", 1
        f["vertices"], f["cell_offsets"], f["cell_vertices"] = (
            t.vertices,
            offsets.astype(np.int64),
            flat.astype(np.int64),
        )
    assert np.array_equal(tissue.load(path).vertices, t.vertices)


def test_trajectory_hdf5_is_sealed_too(tmp_path):
    t = tissue.hexagonal_patch(2, 2)
    path = tissue.io.write_trajectory(tmp_path / "run.h5", [{"stretch": 1.0, "step": 0, "tissue": t}])
    data = bytearray(path.read_bytes())
    assert data.startswith(snap_io._SEAL_MAGIC)
    assert tissue.io.read_trajectory(path)[0]["tissue"].n_cells == 4
    data[-40] ^= 1
    path.write_bytes(bytes(data))
    with pytest.raises(InvalidTissueError, match="checksum"):
        tissue.io.read_trajectory(path)


# -- 3. a full disk: one clear error, the old file kept, a clean exit -----------------------------


def test_full_disk_keeps_the_old_file_and_raises_one_storage_error(tmp_path, monkeypatch):
    t = tissue.hexagonal_patch(2, 2)
    for name in ("s.h5", "s.npz"):
        path = tissue.io.save(tmp_path / name, t)
        before = path.read_bytes()

        def full(*args, **kwargs):
            raise OSError(errno.ENOSPC, "No space left on device")

        with monkeypatch.context() as m:
            m.setattr(atomic, "write_bytes", full)
            m.setattr(snap_io, "write_bytes", full)
            m.setattr(np, "savez_compressed", full)
            with pytest.raises(StorageError, match="No space left.*previous file is kept") as exc:
                tissue.io.save(path, tissue.hexagonal_patch(3, 3))
        assert exc.value.errno == errno.ENOSPC and isinstance(exc.value, OSError)
        assert path.read_bytes() == before
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no temporary left


def test_full_disk_h5_save_exits_cleanly(tmp_path):
    """It used to segfault at exit after the HDF5 library wrote to a full disk. A real small
    tmpfs when we may mount one, else ENOSPC from the write."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    mounted = (
        os.geteuid() == 0
        and subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True
        ).returncode
        == 0
    )
    try:
        code = f"""
            import errno, tissue
            from tissue.io import snapshots
            if not {mounted}:
                def full(*a, **k):
                    raise OSError(errno.ENOSPC, "No space left on device")
                snapshots.write_bytes = full
            try:
                tissue.io.save({str(mnt / "big.h5")!r}, tissue.hexagonal_patch(60, 60))
            except tissue.StorageError as exc:
                print("refused:", exc)
        """
        r = _python(code, timeout=120)
    finally:
        if mounted:
            subprocess.run(["umount", str(mnt)], check=False)
    assert r.returncode == 0, (r.returncode, r.stderr)
    assert "refused:" in r.stdout and "No space left" in r.stdout


# -- 4. two runs, one --out -------------------------------------------------------------------------


STRETCH = [
    "-m",
    "tissue",
    "stretch",
    "--length",
    "4",
    "--width",
    "2",
    "--step",
    "0.05",
    "--max-stretch",
    "1.2",
    "--snapshots",
    "1.1",
    "--no-figures",
    "--quiet",
]


def test_a_second_run_into_a_folder_in_use_is_refused(tmp_path):
    with folder_lock(tmp_path):
        r = subprocess.run(
            [sys.executable, *STRETCH, "--out", str(tmp_path)], capture_output=True, text=True, timeout=120, env=ENV
        )
    assert r.returncode == 2
    assert f"in use by another run (pid {os.getpid()})" in r.stderr
    assert not (tmp_path / "curve.csv").exists()


def test_the_lock_is_released_and_a_fresh_run_clears_the_files_it_owns(tmp_path):
    (tmp_path / "snapshots").mkdir()
    stale = tmp_path / "snapshots" / "stretch_9.999.npz"
    stale.write_bytes(b"an earlier run's snapshot")
    mine = tmp_path / "notes.txt"
    mine.write_text("not the run's")
    r = subprocess.run(
        [sys.executable, *STRETCH, "--out", str(tmp_path)], capture_output=True, text=True, timeout=120, env=ENV
    )
    assert r.returncode == 0, r.stderr
    assert not stale.exists() and mine.exists()
    assert [p.name for p in (tmp_path / "snapshots").iterdir()] == ["stretch_1.100.npz"]
    with folder_lock(tmp_path):  # released at exit
        pass


def test_concurrent_runs_never_kill_each_other(tmp_path):
    procs = [
        subprocess.Popen(
            [sys.executable, *STRETCH, "--out", str(tmp_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=180) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes in ([0, 0], [0, 2]), outs  # both ran one after the other, or one was refused
    for (_, err), p in zip(outs, procs):
        assert "Traceback" not in err
        if p.returncode == 2:
            assert "in use by another run" in err


# -- 5. success that is not -----------------------------------------------------------------------


@pytest.mark.parametrize("solver", ["fire", "euler", "lbfgs", "newton"])
def test_relax_refuses_a_self_intersecting_equilibrium(solver):
    """hexagonal_patch(3, 3).relax(1.0, 5.0) converged onto a self-intersecting tissue (chi 5-10
    fold it with every solver) and reported success; now it is a NumericalError naming the
    crossing edges, the positions reached kept for inspection."""
    t = tissue.hexagonal_patch(3, 3)
    with pytest.raises(NumericalError, match="folded over itself: edges .* intersect"):
        t.relax(1.0, 5.0, solver=solver, max_iter=200_000, tol=1e-6)
    with pytest.raises(InvalidTissueError):
        t.check_planar()


def test_overflowing_cells_are_refused():
    square = [[0, 1, 2, 3]]
    for scale in (1e155, 1e101):
        v = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float) * scale
        with pytest.raises(InvalidTissueError, match="too large|beyond"):
            tissue.Tissue.from_polygons(v, square)
    v = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float) * 1e40  # large but finite energy
    assert np.isfinite(tissue.Tissue.from_polygons(v, square).energy(0.16, 3.7))


def test_zero_length_edge_gives_finite_stress():
    t = tissue.hexagonal_patch(2, 2)
    e = t.edges()[0]
    x = t.vertices
    x[e[1]] = x[e[0]]
    t.vertices = x
    for s in (t.cell_stress(0.16, 3.7), t.cell_stress_eq5(0.16, 3.7), t.tissue_stress(0.16, 3.7)):
        assert np.isfinite(s).all()
    assert np.isfinite(t.forces(0.16, 3.7)).all() and np.isfinite(t.energy(0.16, 3.7))


def _bulk_edge(t: tissue.Tissue) -> int:
    return next(e for e in range(t.n_edges) if t.classify_edge(e) == "bulk")


def test_t1_that_would_fold_the_tissue_is_refused_and_undone():
    t = tissue.hexagonal_patch(4, 4)
    before = (t.vertices.copy(), [c.copy() for c in t.cells])
    with pytest.raises(TopologyError, match="unchanged"):
        t.t1(_bulk_edge(t), new_length=10)
    assert np.array_equal(t.vertices, before[0]) and all(np.array_equal(a, b) for a, b in zip(t.cells, before[1]))
    with pytest.raises(InvalidParameterError, match="new_length"):
        t.t1(_bulk_edge(t), new_length=1e-12)
    assert t.t1(_bulk_edge(t), new_length=0.15)["kind"] == "bulk"
    t.check_planar()


def test_tensile_test_refuses_tissues_it_cannot_grip():
    a = tissue.hexagonal_patch(3, 2)
    v, cells = a.vertices, a.cells
    two = tissue.Tissue.from_polygons(np.vstack([v, v + [100.0, 0.0]]), [*cells, *[c + len(v) for c in cells]])
    with pytest.raises(InvalidParameterError, match="2 pieces"):
        tissue.uniaxial_stretch(tissue=two)
    with pytest.raises(InvalidParameterError, match="periodic"):
        tissue.uniaxial_stretch(tissue=tissue.hexagonal_periodic(4, 4))


def test_stretch_that_stops_early_exits_1_and_keeps_its_data(tmp_path, monkeypatch, capsys):
    from tissue import cli, tensile

    def fail(self):
        raise NumericalError("cell 3 inverted (area -1e-3) after 10 iterations")

    monkeypatch.setattr(tensile._Run, "_advance", fail)
    rc = cli.main(["stretch", "--length", "4", "--width", "2", "--no-figures", "--quiet", "--out", str(tmp_path)])
    assert rc == 1
    err = capsys.readouterr().err
    assert "stopped early" in err and "step 1" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "curve.csv").exists() and (tmp_path / "summary.json").exists()


# -- 6. validation stays near-linear far from the origin and is interruptible ----------------------


def test_coincident_vertices_are_found_far_from_the_origin():
    t = tissue.hexagonal_patch(3, 3)
    for offset in (1e11, 1e14, -3e12):
        v = t.vertices + offset
        tissue.Tissue.from_polygons(v, t.cells)  # valid, and not quadratic (Rust test: bin sizes)
        v[5] = v[4]  # coincident far from the origin: found (the hash used to saturate)
        with pytest.raises(InvalidTissueError):
            tissue.Tissue.from_polygons(v, t.cells)


def test_far_apart_pieces_are_validated():
    a = tissue.hexagonal_patch(4, 4)
    v, cells = a.vertices, a.cells
    both = tissue.Tissue.from_polygons(np.vstack([v, v + 1e11]), [*cells, *[c + len(v) for c in cells]])
    assert both.topology() == (2, 0)
    w = np.vstack([v, v + 1e11])
    far = next(c for c in cells if 3 not in c)
    w[len(v) + 3] = w[len(v) + far].mean(axis=0)  # a vertex moved into another cell of the far piece
    with pytest.raises(InvalidTissueError):
        tissue.Tissue.from_polygons(w, [*cells, *[c + len(v) for c in cells]])


# -- unclear or missing errors: each a TissueError naming the argument ------------------------------


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda t: t.t1(2**70), "edge"),
        (lambda t: t.t1(-1), "edge"),
        (lambda t: t.t1(10**6), "out of range"),
        (lambda t: t.classify_edge(0, fixed=[10**6]), "fixed entry 1000000 out of range"),
        (lambda t: t.t1(0, fixed=[2**70]), "fixed"),
        (lambda t: t.t1(0, fixed=[-3]), "fixed"),
        (lambda t: t.relax(0.16, 3.7, max_iter=2**70), "max_iter"),
        (lambda t: t.relax(0.16, 3.7, max_iter=1.5), "max_iter"),
        (lambda t: t.relax(0.16, 3.7, max_iter=True), "max_iter"),
        (lambda t: t.relax(0.16, 3.7, max_iter=-1), "max_iter"),
        (
            lambda t: t.relax(0.16, 3.7, fixed=np.ma.masked_array(np.zeros((t.n_vertices, 2), bool), mask=True)),
            "masked",
        ),
        (lambda t: tissue.Scene(t, 0.16, 3.7).solve(step=2**70), "step"),
        (lambda t: tissue.Scene(t, 0.16, 3.7).set_group("g", [t.n_vertices]), "out of range"),
    ],
)
def test_bad_arguments_are_tissue_errors(call, match):
    t = tissue.hexagonal_patch(3, 3)
    with pytest.raises(TissueError, match=match):
        call(t)


@pytest.mark.parametrize(
    "make",
    [
        lambda: tissue.RelaxOptions(max_iter=True),
        lambda: tissue.RelaxOptions(max_iter=2.0),
        lambda: tissue.RelaxOptions(max_iter=2**64),
        lambda: tissue.T1Options(max_per_solve=False),
        lambda: tissue.BoxOptions(max_iter=2**70),
    ],
)
def test_count_options_refuse_bools_floats_and_overflow(make):
    with pytest.raises(InvalidParameterError):
        make()


def test_nan_displacement_is_refused():
    t = tissue.hexagonal_patch(3, 3)
    s = tissue.Scene(t, 0.16, 3.7)
    s.set_group("g", [0, 1])
    for dx, dy in ((np.nan, 0.0), (0.0, np.inf)):
        with pytest.raises(InvalidParameterError, match="finite"):
            s.move_group("g", dx, dy)


def test_masked_vertices_are_refused():
    t = tissue.hexagonal_patch(2, 2)
    v = np.ma.masked_array(t.vertices, mask=np.zeros_like(t.vertices, bool))
    v.mask[0, 0] = True
    with pytest.raises(InvalidTissueError, match="masked"):
        tissue.Tissue.from_polygons(v, t.cells)
    with pytest.raises(InvalidTissueError, match="masked"):
        t.vertices = v


def test_huge_image_shifts_are_refused():
    t = tissue.hexagonal_periodic(2, 2)
    v, cells = t.vertices, t.cells
    images = [np.zeros((len(c), 2), np.int64) for c in cells]
    images[0][0] = (2**40, 0)
    with pytest.raises(InvalidTissueError, match="image"):
        tissue.from_periodic_polygons(v, cells, images, t.periodic_box())


def test_file_errors_say_what_is_wrong(tmp_path, sealed_h5):
    with pytest.raises(InvalidParameterError, match="is a folder"):
        tissue.load(tmp_path)
    with pytest.raises(TissueFileNotFoundError, match="no such tissue file"):
        tissue.load(tmp_path / "missing.npz")
    assert issubclass(TissueFileNotFoundError, FileNotFoundError)
    with pytest.raises(InvalidParameterError, match="frame must be 0 or -1"):
        tissue.load(sealed_h5, frame=3)
    npz = tissue.io.save(tmp_path / "s.npz", tissue.hexagonal_patch(2, 2))
    with pytest.raises(InvalidParameterError, match="frame"):
        tissue.load(npz, frame=1)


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


def test_ensemble_validates_before_running_any_sample(tmp_path):
    from tissue import cli

    out = tmp_path / "e.csv"
    for bad in (
        ["--aspect", "-1"],
        ["--step", "0.5"],
        ["--lloyd", "-2"],
        ["--first-seed", "-1"],
        ["--cells", "1"],
        ["--chi", "nan"],
        ["--kappa", "-1"],
    ):
        assert cli.main(["ensemble", "--samples", "2", "--quiet", "--out", str(out), *bad]) == 2, bad
        assert not out.exists() and not Path(f"{out}.partial").exists()


def test_busy_tissue_from_another_thread_says_so():
    t = tissue.hexagonal_patch(60, 60)
    x = t.vertices
    t.vertices = x * 1.05  # far from equilibrium: a long relaxation
    errors: list[BaseException] = []

    def run():
        try:
            t.relax(0.16, 3.7, tol=1e-13, max_iter=4000)
        except TissueError as exc:  # ConvergenceError is fine: the point is the other thread
            errors.append(exc)

    th = threading.Thread(target=run)
    th.start()
    seen = None
    while th.is_alive() and seen is None:
        try:
            t.areas()
        except TissueBusyError as exc:
            seen = exc
    th.join()
    assert seen is not None, "the relaxation finished before the tissue was seen busy"
    assert "in use by another thread" in str(seen)


def test_hints_name_a_remedy_for_the_solver_in_use():
    t = tissue.hexagonal_patch(3, 3)
    with pytest.raises(NumericalError) as euler:
        t.copy().relax(0.16, 3.7, solver="euler", dt=50.0)
    assert "lower dt" in str(euler.value)
    try:
        t.copy().relax(0.16, 3.7, solver="fire", dt=40.0)
    except NumericalError as fire:
        assert "use FIRE" not in str(fire)
    assert "nan" not in str(euler.value).lower().replace("non-finite", "")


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
    )
    assert p.stdout.readline().strip() == "step"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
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


def test_save_with_its_arguments_swapped_says_so(tmp_path):
    t = tissue.hexagonal_patch(2, 2)
    with pytest.raises(tissue.InvalidParameterError, match="the path comes first"):
        tissue.save(t, tmp_path / "t.npz")
    with pytest.raises(tissue.InvalidParameterError, match="path must be a str or os.PathLike"):
        tissue.save(3, t)
