"""File formats (docs/formats.md): snapshots as .npz and HDF5, HDF5 trajectories, VTK/PVD export.

Round trips are bit-exact for positions and polygons; every kind of bad file is refused with an
InvalidTissueError whose message names the problem; a tensile run exported to VTK reads back with
meshio with its per-cell fields.
"""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import json
import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import meshio
import numpy as np
import pytest
from hypothesis import given, settings

import tissue
from conftest import CHI, KAPPA, python_child, random_tissues
from tissue import io
from tissue.errors import (
    InvalidParameterError,
    InvalidTissueError,
    StorageError,
    TissueFileNotFoundError,
)
from tissue.io import atomic
from tissue.io import snapshots as snap_io

SNAPSHOT_SUFFIXES = (".npz", ".h5", ".hdf5")


@pytest.fixture(scope="module")
def run() -> tissue.StretchResult:
    # About 0.1 s: 28 cells, three snapshots, a few T1s after stretch 1.36 (clamped grips:
    # in the default sliding ones this strip has none before 1.4).
    return tissue.uniaxial_stretch(
        length=8, width=4, step=0.01, max_stretch=1.6, grip="clamp", snapshot_stretches=(1.0, 1.2, 1.4)
    )


def sample_events(n: int = 3) -> dict[str, np.ndarray]:
    return {
        "step": np.arange(n, dtype=np.int64),
        "kind": np.array(["bulk", "rupture", "merge"][:n] + ["bulk"] * max(0, n - 3)),
        "x": np.linspace(0.0, 1.0, n),
        "ok": np.ones(n, dtype=bool),
    }


def same_tissue(a: tissue.Tissue, b: tissue.Tissue) -> None:
    np.testing.assert_array_equal(a.vertices, b.vertices)  # bit-exact
    assert a.vertices.dtype == b.vertices.dtype == np.float64
    assert [c.tolist() for c in a.cells] == [c.tolist() for c in b.cells]


def same_events(a: dict, b: dict) -> None:
    assert list(a) == list(b)  # column order kept
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        assert a[k].dtype.kind == np.asarray(b[k]).dtype.kind


def topology_changing_frames() -> list[dict]:
    """Three frames of one tissue: as built, after a boundary merge (one vertex fewer), then
    after a bulk T1 (cells change side counts)."""
    t = tissue.hexagonal_patch(3, 3)
    frames = [{"stretch": 1.0, "step": 0, "tissue": t.copy(), "cell_stress": t.cell_stress(KAPPA, CHI)}]
    merge = next(e for e in range(t.n_edges) if t.classify_edge(e) == "merge")
    t.t1(merge)
    frames.append({"stretch": 1.1, "step": 5, "tissue": t.copy(), "rearranged": np.arange(t.n_cells) % 2 == 0})
    bulk = next(e for e in range(t.n_edges) if t.classify_edge(e) == "bulk")
    t.t1(bulk)
    frames.append(
        {
            "stretch": 1.25,
            "step": 9,
            "tissue": t.copy(),
            "cell_stress": t.cell_stress(KAPPA, CHI),
            "rearranged": np.ones(t.n_cells, dtype=bool),
        }
    )
    assert frames[0]["tissue"].n_vertices != frames[1]["tissue"].n_vertices
    assert not np.array_equal(frames[1]["tissue"].side_counts(), frames[2]["tissue"].side_counts())
    return frames


# -- snapshots ---------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", SNAPSHOT_SUFFIXES)
def test_snapshot_round_trip_with_every_field(tmp_path, run, suffix):
    snap = run.snapshots[-1]
    meta = {
        "stretch": snap["stretch"],
        "step": snap["step"],
        "kappa": np.float64(0.16),
        "n": np.int64(3),
        "grid": np.arange(3),
        "note": "ü",
    }
    path = io.save(
        tmp_path / f"snap{suffix}",
        snap["tissue"],
        cell_stress=snap["cell_stress"],
        meta=meta,
        events=run.events,
        rearranged=snap["rearranged"],
    )
    t, extra = io.load_snapshot(path)
    same_tissue(t, snap["tissue"])
    np.testing.assert_array_equal(extra["cell_stress"], snap["cell_stress"])
    np.testing.assert_array_equal(extra["rearranged"], snap["rearranged"])
    assert extra["meta"] == {
        "stretch": snap["stretch"],
        "step": snap["step"],
        "kappa": 0.16,
        "n": 3,
        "grid": [0, 1, 2],
        "note": "ü",
    }
    same_events(extra["events"], run.events)
    same_tissue(tissue.load(path), snap["tissue"])


@pytest.mark.parametrize("suffix", SNAPSHOT_SUFFIXES)
def test_minimal_snapshot_has_only_the_tissue(tmp_path, strip, suffix):
    path = io.save(tmp_path / f"s{suffix}", strip)
    t, extra = io.load_snapshot(path)
    same_tissue(t, strip)
    assert extra == {}


@settings(max_examples=15)
@given(random_tissues(max_side=5, max_cells=40))
def test_random_tissues_round_trip_bit_exact_in_both_formats(t):
    stress = t.cell_stress(KAPPA, CHI)
    with tempfile.TemporaryDirectory() as d:
        for suffix in (".npz", ".h5"):
            u, extra = io.load_snapshot(io.save(Path(d) / f"t{suffix}", t, cell_stress=stress))
            same_tissue(u, t)
            np.testing.assert_array_equal(extra["cell_stress"], stress)


def test_hdf5_snapshot_layout(tmp_path, strip):
    """The documented layout, read with plain h5py."""
    path = io.save(
        tmp_path / "s.h5", strip, cell_stress=strip.cell_stress(KAPPA, CHI), meta={"a": 1}, events=sample_events()
    )
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "tissue-snapshot" and f.attrs["version"] == io.VERSION
        assert json.loads(f.attrs["meta"]) == {"a": 1}
        assert f["vertices"].shape == (strip.n_vertices, 2) and f["vertices"].dtype == np.float64
        assert f["cell_offsets"].shape == (strip.n_cells + 1,) and f["cell_offsets"].dtype == np.int64
        assert f["cell_stress"].shape == (strip.n_cells, 2, 2)
        assert list(f["events"]) == ["step", "kind", "x", "ok"]
        assert h5py.check_string_dtype(f["events/kind"].dtype).encoding == "utf-8"


def test_format_is_read_from_content_not_suffix(tmp_path, strip):
    h5 = io.save(tmp_path / "a.h5", strip)
    npz = io.save(tmp_path / "b.npz", strip)
    same_tissue(tissue.load(h5.rename(tmp_path / "a.npz")), strip)
    same_tissue(tissue.load(npz.rename(tmp_path / "b.h5")), strip)
    same_tissue(tissue.load(io.save(tmp_path / "c.snapshot", strip)), strip)  # other suffixes: .npz


def test_hdf5_with_a_user_block_is_recognised(tmp_path, strip):
    path = tmp_path / "ub.h5"
    with h5py.File(path, "w", userblock_size=512) as f:
        f.attrs["format"] = io.FORMAT
        f.attrs["version"] = 1
        for k, v in zip(("cell_offsets", "cell_vertices"), strip._core.cells_csr()):
            f[k] = v.astype(np.int64)
        f["vertices"] = strip.vertices
    same_tissue(tissue.load(path), strip)


def test_bad_fields_are_refused_when_writing(tmp_path, strip):
    with pytest.raises(InvalidParameterError, match=r"cell_stress must have shape \(\d+, 2, 2\)"):
        io.save(tmp_path / "s.h5", strip, cell_stress=np.zeros((2, 2, 2)))
    with pytest.raises(InvalidParameterError, match="rearranged must be"):
        io.save(tmp_path / "s.npz", strip, rearranged=np.zeros(3, dtype=bool))
    with pytest.raises(InvalidParameterError, match="equal lengths"):
        io.save(tmp_path / "s.h5", strip, events={"a": [1, 2], "b": [1]})
    with pytest.raises(InvalidParameterError, match="meta could not be written as JSON"):
        io.save(tmp_path / "s.npz", strip, meta={"f": object()})
    with pytest.raises(InvalidParameterError, match="tissue must be a tissue.Tissue"):
        io.save(tmp_path / "s.npz", strip.vertices)
    assert list(tmp_path.iterdir()) == []


# -- bad files ---------------------------------------------------------------------------------


def _truncate(path: Path, keep: float = 0.5) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    return path


def _rewrite_npz(path: Path, **changes) -> Path:
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    data.update(changes)
    data = {k: v for k, v in data.items() if v is not None}
    np.savez(path, **data)
    return path


def _bad_h5_no_format(tmp, strip):
    p = tmp / "foreign.h5"
    with h5py.File(p, "w") as f:
        f["vertices"] = strip.vertices
    return p


def _bad_h5_attr(tmp, strip, **attrs):
    p = io.save(tmp / "s.h5", strip)
    with h5py.File(p, "a") as f:
        for k, v in attrs.items():
            f.attrs[k] = v
    return io.reseal_h5(p)  # an intact file with bad content: past the checksum, to the checks


def _bad_h5_offsets(tmp, strip):
    p = io.save(tmp / "s.h5", strip)
    with h5py.File(p, "a") as f:
        off = f["cell_offsets"][()]
        off[3] = off[4] + 1
        f["cell_offsets"][...] = off
    return io.reseal_h5(p)


def _bad_h5_attr_traj(tmp, t, **attrs):
    p = io.write_trajectory(
        tmp / "t.h5", [{"stretch": 1.0, "step": 0, "tissue": t}, {"stretch": 1.1, "step": 1, "tissue": t}]
    )
    with h5py.File(p, "a") as f:
        for k, v in attrs.items():
            f.attrs[k] = v
    return io.reseal_h5(p)


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _clockwise_cell(tmp, strip):
    cells = strip.cells
    cells[2] = cells[2][::-1]
    off = np.r_[0, np.cumsum([len(c) for c in cells])]
    return _rewrite_npz(io.save(tmp / "s.npz", strip), cell_offsets=off, cell_vertices=np.concatenate(cells))


BAD_FILES = {
    "truncated npz": (
        lambda tmp, t: _truncate(io.save(tmp / "s.npz", t)),
        r"not a readable tissue (file|snapshot) \(\.npz; truncated or corrupt\?\)",
    ),
    "truncated h5": (
        lambda tmp, t: _truncate(io.save(tmp / "s.h5", t, cell_stress=t.cell_stress(KAPPA, CHI))),
        r"does not match the SHA-256 checksum written with it \(truncated or corrupt file\)",
    ),
    "truncated trajectory": (
        lambda tmp, t: _truncate(
            io.write_trajectory(tmp / "t.h5", [{"stretch": 1.0, "step": 0, "tissue": t}] * 3), 0.8
        ),
        r"does not match the SHA-256 checksum written with it \(truncated or corrupt file\)",
    ),
    "random bytes": (
        lambda tmp, t: _write(tmp / "r.npz", np.random.default_rng(0).bytes(4096)),
        r"neither \.npz \(zip\) nor HDF5 \(a binary file starting with b'",
    ),
    "text file": (
        lambda tmp, t: _write(tmp / "t.h5", b"vertices,cells\n0,1\n"),
        r"neither \.npz \(zip\) nor HDF5 \(a text file starting with b'vertices",
    ),
    "empty file": (lambda tmp, t: _write(tmp / "e.npz", b""), r"neither \.npz \(zip\) nor HDF5 \(an empty file\)"),
    "h5 without format": (_bad_h5_no_format, r"is an HDF5 file but not a tissue file \(no 'format' attribute\)"),
    "h5 foreign format": (
        lambda tmp, t: _bad_h5_attr(tmp, t, format="mesh"),
        r"has format 'mesh'; expected 'tissue-snapshot'",
    ),
    "h5 newer version": (
        lambda tmp, t: _bad_h5_attr(tmp, t, version=io.VERSION + 1),
        rf"snapshot version {io.VERSION + 1}; this tissue reads up to {io.VERSION}",
    ),
    "npz newer version": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), version=np.array(io.VERSION + 1)),
        rf"snapshot version {io.VERSION + 1}; this tissue reads up to {io.VERSION}",
    ),
    "npz version not an integer": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), version=np.array("one")),
        r"snapshot version must be an integer, got 'one'",
    ),
    "trajectory newer version": (
        lambda tmp, t: _bad_h5_attr_traj(tmp, t, version=io.TRAJECTORY_VERSION + 1),
        rf"trajectory version {io.TRAJECTORY_VERSION + 1}; this tissue reads up to",
    ),
    "npz without format": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), format=None),
        r"not a tissue snapshot \(no format='tissue-snapshot' field\)",
    ),
    "npz missing field": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), cell_vertices=None),
        r"lacks the field 'cell_vertices'",
    ),
    "npz inconsistent offsets": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), cell_offsets=np.array([0, 3, 2, 9])),
        r"cell_offsets is inconsistent with cell_vertices: it decreases at cell 1 \(cell_offsets\[1\] = 3 > cell_offsets\[2\] = 2\)",
    ),
    "npz offsets past the end": (
        lambda tmp, t: _rewrite_npz(
            io.save(tmp / "s.npz", t), cell_offsets=t._core.cells_csr()[0].astype(np.int64) + 1
        ),
        r"cell_offsets is inconsistent with cell_vertices: it starts at 1, not 0",
    ),
    "h5 inconsistent offsets": (
        _bad_h5_offsets,
        r"cell_offsets is inconsistent with cell_vertices: it decreases at cell 3",
    ),
    "npz offsets short of the end": (
        lambda tmp, t: _rewrite_npz(
            io.save(tmp / "s.npz", t), cell_offsets=t._core.cells_csr()[0][:-1].astype(np.int64)
        ),
        r"cell_offsets is inconsistent with cell_vertices: it ends at \d+ but cell_vertices has \d+ entries",
    ),
    "npz float indices": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), cell_vertices=np.zeros(5)),
        r"cell_vertices must be a 1-D integer array",
    ),
    "npz stress shape": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), cell_stress=np.zeros((1, 2, 2))),
        r"cell_stress must be a \(\d+, 2, 2\) float array",
    ),
    "npz bad meta": (
        lambda tmp, t: _rewrite_npz(io.save(tmp / "s.npz", t), meta=np.array("{not json")),
        r"meta is not valid JSON",
    ),
    "npz clockwise cell": (_clockwise_cell, r"s\.npz: .*cell 2"),
    "trajectory frame count": (
        lambda tmp, t: _bad_h5_attr_traj(tmp, t, n_frames=5),
        r"n_frames = 5 but the file holds 2 frames \(incomplete write\?\)",
    ),
}


@pytest.mark.parametrize("kind", list(BAD_FILES))
def test_bad_files_are_refused_with_a_message_naming_the_problem(tmp_path, strip, kind):
    make, message = BAD_FILES[kind]
    path = make(tmp_path, strip)
    for reader in (tissue.load, io.load_snapshot, io.read_trajectory):
        with pytest.raises(InvalidTissueError, match=message) as info:
            reader(path)
        assert str(path) in str(info.value)


def test_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such tissue file"):
        tissue.load(tmp_path / "nope.npz")


# -- trajectories ------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".h5", ".npz"])
def test_trajectory_round_trip_with_changing_topology(tmp_path, suffix):
    frames = topology_changing_frames()
    events = sample_events()
    path = io.write_trajectory(tmp_path / f"run{suffix}", (f for f in frames), events=events, meta={"kappa": KAPPA})
    back = io.read_trajectory(path)
    assert isinstance(back, io.Trajectory) and isinstance(back, list) and len(back) == len(frames)
    for a, b in zip(back, frames):
        assert (a["stretch"], a["step"]) == (b["stretch"], b["step"])
        same_tissue(a["tissue"], b["tissue"])
        assert set(a) == {k for k in b if b[k] is not None}
        for k in ("cell_stress", "rearranged"):
            if k in b:
                np.testing.assert_array_equal(a[k], b[k])
    same_events(back.events, events)
    assert back.meta == {"kappa": KAPPA}
    last = io.load_snapshot(path)  # one frame, the last by default
    same_tissue(last[0], frames[-1]["tissue"])
    if suffix == ".npz":
        return
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "tissue-trajectory" and f.attrs["n_frames"] == 3
        assert list(f["frames"]) == ["000000", "000001", "000002"]


def test_load_reads_one_frame_of_a_trajectory(tmp_path):
    frames = topology_changing_frames()
    path = io.write_trajectory(tmp_path / "run.h5", frames, meta={"a": 1})
    same_tissue(tissue.load(path), frames[-1]["tissue"])
    t, extra = io.load_snapshot(path, frame=1)
    same_tissue(t, frames[1]["tissue"])
    assert extra["stretch"] == 1.1 and extra["step"] == 5 and extra["meta"] == {"a": 1} and "events" not in extra
    with pytest.raises(InvalidParameterError, match="frame must be an integer index into the 3 frames"):
        tissue.load(path, frame=3)


def test_a_snapshot_reads_as_a_one_frame_trajectory(tmp_path, strip):
    path = io.save(tmp_path / "s.npz", strip, meta={"stretch": 1.5, "step": 50})
    (frame,) = io.read_trajectory(path)
    assert frame["stretch"] == 1.5 and frame["step"] == 50
    same_tissue(frame["tissue"], strip)


def test_empty_trajectory(tmp_path):
    back = io.read_trajectory(io.write_trajectory(tmp_path / "e.h5", []))
    assert back == [] and back.events == {} and back.meta == {}


def test_bad_frames_are_refused_and_leave_no_file(tmp_path, strip):
    target = tmp_path / "run.h5"
    io.write_trajectory(target, [{"stretch": 1.0, "step": 0, "tissue": strip}])
    before = target.read_bytes()

    def frames():
        yield {"stretch": 1.0, "step": 0, "tissue": strip}
        yield {"stretch": 1.1, "tissue": strip}

    with pytest.raises(InvalidParameterError, match="frame 1 lacks 'step'"):
        io.write_trajectory(target, frames())
    with pytest.raises(InvalidParameterError, match=r"frame 0: cell_stress must have shape"):
        io.write_trajectory(target, [{"stretch": 1.0, "step": 0, "tissue": strip, "cell_stress": np.zeros((1, 2, 2))}])
    with pytest.raises(InvalidParameterError, match="frame 0: stretch must be a finite number"):
        io.write_trajectory(target, [{"stretch": float("nan"), "step": 0, "tissue": strip}])
    # The failed writes left the old file as it was and no temporary files behind.
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run.h5"]


def test_result_to_trajectory(tmp_path, run):
    path = io.result_to_trajectory(run, tmp_path / "run.h5")
    back = io.read_trajectory(path)
    assert [f["stretch"] for f in back] == [s["stretch"] for s in run.snapshots]
    for a, b in zip(back, run.snapshots):
        same_tissue(a["tissue"], b["tissue"])
        np.testing.assert_array_equal(a["cell_stress"], b["cell_stress"])
        np.testing.assert_array_equal(a["rearranged"], b["rearranged"])
    same_events(back.events, run.events)
    assert len(back.events["step"]) > 0
    params = dataclasses.asdict(run.config)
    params["snapshot_stretches"] = list(params["snapshot_stretches"])
    assert back.meta["parameters"] == params
    assert back.meta["summary"]["event_counts"] == run.summary["event_counts"]
    assert set(back.meta["summary"]) == set(run.summary)


# -- VTK ---------------------------------------------------------------------------------------


def check_vtu(path: Path, frame: dict) -> None:
    t = frame["tissue"]
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points[:, :2], t.vertices)
    np.testing.assert_array_equal(m.points[:, 2], 0.0)
    assert all(b.type == "polygon" for b in m.cells)
    assert sum(len(b.data) for b in m.cells) == t.n_cells
    # Blocks are runs of equal side count in cell order, so the cells come back in order.
    assert [row.tolist() for b in m.cells for row in b.data] == [c.tolist() for c in t.cells]
    field = {name: np.concatenate(blocks) for name, blocks in m.cell_data.items()}
    np.testing.assert_array_equal(field["area"], t.areas())
    np.testing.assert_array_equal(field["perimeter"], t.perimeters())
    np.testing.assert_array_equal(field["side_count"], t.side_counts())
    if frame.get("cell_stress") is not None:
        s = frame["cell_stress"]
        for name, (i, j) in {"sigma_xx": (0, 0), "sigma_xy": (0, 1), "sigma_yy": (1, 1)}.items():
            np.testing.assert_allclose(field[name], s[:, i, j], rtol=0, atol=1e-12)
    else:
        assert "sigma_xx" not in field
    if frame.get("rearranged") is not None:
        np.testing.assert_array_equal(field["rearranged"].astype(bool), frame["rearranged"])
    else:
        assert "rearranged" not in field


def parse_pvd(path: Path) -> list[tuple[float, Path]]:
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(d.get("timestep")), path.parent / d.get("file")) for d in root.find("Collection").iter("DataSet")]


def test_tensile_run_exported_to_vtk_reads_back_with_its_fields(tmp_path, run):
    """Acceptance: a run exported to VTK opens with meshio with its per-cell fields."""
    pvd = io.export_vtk(tmp_path / "vtk" / "run.pvd", run)
    entries = parse_pvd(pvd)
    assert [ts for ts, _ in entries] == [s["stretch"] for s in run.snapshots] == [1.0, 1.2, 1.4]
    assert len({ts for ts, _ in entries}) == len(entries)
    for (_, vtu), snap in zip(entries, run.snapshots):
        assert vtu.is_file() and vtu.suffix == ".vtu"
        check_vtu(vtu, snap)
    assert any(s["rearranged"].any() for s in run.snapshots)
    assert sorted(p.name for p in pvd.parent.iterdir()) == [
        "run.pvd",
        "run_000000.vtu",
        "run_000001.vtu",
        "run_000002.vtu",
    ]


def test_vtk_export_of_a_trajectory_file_with_changing_topology(tmp_path):
    frames = topology_changing_frames()
    traj = io.write_trajectory(tmp_path / "run.h5", frames)
    pvd = io.export_vtk(tmp_path / "out", traj)  # a folder: out/tissue.pvd
    assert pvd == tmp_path / "out" / "tissue.pvd"
    entries = parse_pvd(pvd)
    assert [ts for ts, _ in entries] == [1.0, 1.1, 1.25]
    for (_, vtu), frame in zip(entries, frames):
        check_vtu(vtu, frame)


def test_vtk_export_of_one_tissue(tmp_path):
    t = tissue.voronoi_tissue(30, 2.0, seed=3)  # mixed side counts
    ((ts, vtu),) = parse_pvd(io.export_vtk(tmp_path / "one.pvd", t))
    assert ts == 1.0
    check_vtu(vtu, {"tissue": t})
    assert len(meshio.read(vtu).cells) > 1


def test_nothing_half_written_is_left_in_the_folder(tmp_path, run):
    io.export_vtk(tmp_path, run)
    io.result_to_trajectory(run, tmp_path / "run.h5")
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]


def _sheared_periodic() -> tissue.Tissue:
    """A periodic lattice stretched past its first T1s, so images and topology are non-trivial."""
    from tissue import periodic

    t = periodic.hexagonal_periodic(4, 4)
    rng = np.random.default_rng(3)
    t.vertices = t.vertices + rng.uniform(-0.05, 0.05, t.vertices.shape)
    t.vertices = t.vertices + np.array([[7.5, -3.0]])  # stored positions outside the box
    return t


@pytest.mark.parametrize("suffix", [".npz", ".h5"])
def test_periodic_snapshots_keep_the_box_and_images(tmp_path, suffix):
    from tissue import periodic

    t = _sheared_periodic()
    back = io.load(io.save(tmp_path / f"p{suffix}", t, cell_stress=t.cell_stress(KAPPA, CHI)))
    assert periodic.periodic_box(back) == periodic.periodic_box(t)
    np.testing.assert_array_equal(back.vertices, t.vertices)
    np.testing.assert_array_equal(periodic.edge_vectors(back), periodic.edge_vectors(t))
    assert back.energy(KAPPA, CHI) == t.energy(KAPPA, CHI)
    np.testing.assert_array_equal(back.forces(KAPPA, CHI), t.forces(KAPPA, CHI))
    traj = io.read_trajectory(io.write_trajectory(tmp_path / "p_traj.h5", [{"stretch": 1.0, "step": 0, "tissue": t}]))
    assert periodic.periodic_box(traj[0]["tissue"]) == periodic.periodic_box(t)


@pytest.mark.parametrize(
    "damage, message",
    [
        ("no images", "needs both"),
        ("images shape", "corner_images must be"),
        ("box shape", "periodic_box must be"),
        ("wrong image", "twin|tile|area|shift|cover"),
    ],
)
def test_bad_periodic_fields_are_refused(tmp_path, damage, message):
    t = _sheared_periodic()
    path = io.save(tmp_path / "p.npz", t)
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    if damage == "no images":
        del data["corner_images"]
    elif damage == "images shape":
        data["corner_images"] = data["corner_images"][:-1]
    elif damage == "box shape":
        data["periodic_box"] = np.array([1.0, 2.0, 3.0])
    else:
        data["corner_images"][0] += 1
    np.savez(path, **data)
    with pytest.raises(InvalidTissueError, match=message):
        io.load(path)


@pytest.mark.parametrize(
    "damage, message",
    [
        ("drop a frame", "n_frames = 3 but the file holds 2"),
        ("drop stretch", "lacks the 'stretch' attribute"),
        ("newer version", "version"),
        ("frame not a tissue", "cell_offsets"),
    ],
)
def test_bad_npz_trajectories_are_refused(tmp_path, damage, message):
    t = tissue.hexagonal_patch(3, 3)
    path = io.write_trajectory(
        tmp_path / "t.npz", [{"stretch": 1.0 + i / 10, "step": i, "tissue": t} for i in range(3)]
    )
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    if damage == "drop a frame":
        data = {k: v for k, v in data.items() if not k.startswith("frames/000002/")}
    elif damage == "drop stretch":
        del data["frames/000001/stretch"]
    elif damage == "newer version":
        data["version"] = np.array(99)
    else:
        data["frames/000000/cell_offsets"] = data["frames/000000/cell_offsets"][::-1]
    np.savez(path, **data)
    with pytest.raises(InvalidTissueError, match=message):
        io.read_trajectory(path)


# -- damaged HDF5 files: refused in bounded time ---------------------------------------------------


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
    r = python_child(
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


# -- a full disk: one clear error, the old file kept, a clean exit ---------------------------------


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
        r = python_child(code, timeout=120)
    finally:
        if mounted:
            subprocess.run(["umount", str(mnt)], check=False)
    assert r.returncode == 0, (r.returncode, r.stderr)
    assert "refused:" in r.stdout and "No space left" in r.stdout


def test_save_with_its_arguments_swapped_says_so(tmp_path):
    t = tissue.hexagonal_patch(2, 2)
    with pytest.raises(tissue.InvalidParameterError, match="the path comes first"):
        tissue.save(t, tmp_path / "t.npz")
    with pytest.raises(tissue.InvalidParameterError, match="path must be a str or os.PathLike"):
        tissue.save(3, t)
