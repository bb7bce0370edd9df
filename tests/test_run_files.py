"""A `tissue stretch` run's folder is complete and loadable (issue 15 A): snapshots and frames
with step numbers and rearranged cells, load_run, export to ParaView and trajectories, movies,
provenance, and the CLI bugs of the issue as regression tests."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
from PIL import Image

import tissue
from conftest import ENV
from tissue import plotting
from tissue.cli import format_summary, main
from tissue.io import folder_lock
from tissue.tensile import load_frames, load_run, uniaxial_stretch

#: A strip small enough for seconds, long enough to neck (T1s from stretch ~1.3).
ARGS = ["--length", "8", "--width", "4", "--step", "0.01", "--max-stretch", "1.6", "--snapshots", "1.0,1.3,1.5"]


@dataclasses.dataclass
class Ran:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(capsys):
    """`tissue ARGS` in this process (a subprocess costs seconds of imports): a traceback would
    be an exception here, so a test that gets a return code got no traceback."""

    def run(*args: str) -> Ran:
        capsys.readouterr()
        rc = main(list(args))
        out = capsys.readouterr()
        return Ran(rc, out.out, out.err)

    return run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["stretch", *ARGS, "--frames-every", "0.05", "--out", str(out), "--quiet", "--no-figures"]) == 0
    return out


# -- snapshots and frames ------------------------------------------------------------------------


def test_snapshot_meta_has_the_step_number_and_the_parameters_apart(run_dir):
    """Regression: meta["step"] was the loading increment 0.001 (the config's `step` overwrote it)."""
    for path in sorted((run_dir / "snapshots").glob("*.npz")):
        _, extra = tissue.io.load_snapshot(path)
        meta = extra["meta"]
        assert isinstance(meta["step"], int)
        assert meta["stretch"] == pytest.approx(1.0 + meta["step"] * 0.01)
        assert meta["parameters"]["step"] == 0.01 and meta["parameters"]["length"] == 8
        assert extra["rearranged"].dtype == bool and extra["cell_stress"].shape == (extra["rearranged"].size, 2, 2)
    _, last = tissue.io.load_snapshot(sorted((run_dir / "snapshots").glob("*.npz"))[-1])
    assert last["rearranged"].any(), "the last snapshot is past the first T1s: some cells have changed neighbours"


def test_vtk_from_a_cli_runs_snapshots(run_dir, tmp_path):
    """Regression: building VTK frames from the snapshot files failed ("step must be an integer,
    got 0.001"); every field of the figures is in the .vtu files."""
    frames = []
    for path in sorted((run_dir / "snapshots").glob("*.npz")):
        t, extra = tissue.io.load_snapshot(path)
        frames.append(
            {
                "stretch": extra["meta"]["stretch"],
                "step": extra["meta"]["step"],
                "tissue": t,
                "cell_stress": extra["cell_stress"],
                "rearranged": extra["rearranged"],
            }
        )
    pvd = tissue.export_vtk(tmp_path / "run.pvd", frames)
    m = meshio.read(tmp_path / "run_000002.vtu")
    rearranged = np.concatenate(m.cell_data["rearranged"])
    np.testing.assert_array_equal(rearranged.astype(bool), frames[2]["rearranged"])
    np.testing.assert_allclose(np.concatenate(m.cell_data["sigma_xx"]), frames[2]["cell_stress"][:, 0, 0])
    assert len(ET.parse(pvd).getroot().findall(".//DataSet")) == 3


def test_frames_every_writes_frames_as_the_run_goes_without_changing_the_run(run_dir):
    plain = uniaxial_stretch(length=8, width=4, step=0.01, max_stretch=1.6, snapshot_stretches=(1.0, 1.3, 1.5))
    curve = np.genfromtxt(run_dir / "curve.csv", delimiter=",", names=True)
    np.testing.assert_allclose(curve["stress"], plain.curve["stress"], rtol=1e-9, atol=1e-14)
    steps = [int(p.stem.split("_")[1]) for p in sorted((run_dir / "frames").glob("*.npz"))]
    assert steps == list(range(0, 61, 5)), "a frame every 0.05 of stretch = 5 steps, from step 0 to the last"
    frames = load_frames(run_dir)
    assert [f["step"] for f in frames] == steps
    last = frames[-1]
    assert last["tissue"].vertices.tobytes() == plain.final.vertices.tobytes()
    np.testing.assert_array_equal(last["rearranged"], plain.rearranged)
    assert last["stress"] == pytest.approx(plain.curve["stress"][-1], rel=1e-12)


def test_frames_survive_an_interruption_and_a_resume_rewrites_them_identically(tmp_path):
    kw = dict(length=8, width=4, step=0.01, max_stretch=1.5, snapshot_stretches=())
    whole = tmp_path / "whole"
    uniaxial_stretch(**kw, frames=whole, frame_every=0.04)

    def stop_at_step_30(rec):
        if rec["step"] == 30:
            raise KeyboardInterrupt

    parts = tmp_path / "parts"
    ckpt = tmp_path / "ckpt.npz"
    with pytest.raises(tissue.errors.RunInterrupted) as stopped:
        uniaxial_stretch(**kw, frames=parts, frame_every=0.04, progress=stop_at_step_30, checkpoint=ckpt)
    assert stopped.value.result.summary["interrupted"]
    kept = sorted(p.name for p in parts.glob("*.npz"))
    assert kept == [f"step_{s:06d}.npz" for s in range(0, 30, 4)], "the frames computed before Ctrl-C stay on disk"
    uniaxial_stretch(**kw, frames=parts, frame_every=0.04, checkpoint=ckpt, resume=True)
    a, b = sorted(whole.glob("*.npz")), sorted(parts.glob("*.npz"))
    assert [p.name for p in a] == [p.name for p in b]
    assert all(x.read_bytes() == y.read_bytes() for x, y in zip(a, b))


def test_frame_every_is_checked(cli):
    with pytest.raises(tissue.InvalidParameterError, match="frame-every"):
        uniaxial_stretch(length=8, width=4, frames="unused", frame_every=-1)
    r = cli("stretch", "--frames-every", "0", "--out", "unused")
    assert r.returncode == 2 and "--frames-every" in r.stderr and "Traceback" not in r.stderr


# -- load_run ------------------------------------------------------------------------------------


def test_load_run_gives_back_the_result_and_its_figures(run_dir, tmp_path):
    r = load_run(run_dir)
    plain = uniaxial_stretch(length=8, width=4, step=0.01, max_stretch=1.6, snapshot_stretches=(1.0, 1.3, 1.5))
    assert r.config == plain.config
    np.testing.assert_allclose(r.curve["stress"], plain.curve["stress"], rtol=1e-9, atol=1e-14)
    assert r.curve["step"].dtype == np.int64 and r.curve["t1_count"].tolist() == plain.curve["t1_count"].tolist()
    assert r.events.keys() == plain.events.keys()
    for k in plain.events:
        if plain.events[k].dtype.kind == "f":
            np.testing.assert_allclose(r.events[k], plain.events[k], rtol=1e-12)
        else:
            np.testing.assert_array_equal(r.events[k], plain.events[k])
    assert len(r.events["step"]) > 0, "the small run must rearrange, or the events prove little"
    assert [s["step"] for s in r.snapshots] == [s["step"] for s in plain.snapshots]
    for a, b in zip(r.snapshots, plain.snapshots):
        assert a["tissue"].vertices.tobytes() == b["tissue"].vertices.tobytes()
        np.testing.assert_array_equal(a["rearranged"], b["rearranged"])
        np.testing.assert_array_equal(a["cell_stress"], b["cell_stress"])
    assert r.initial.vertices.tobytes() == plain.initial.vertices.tobytes()
    assert r.final.vertices.tobytes() == plain.final.vertices.tobytes()
    np.testing.assert_array_equal(r.rearranged, plain.rearranged)
    paths = plotting.stretch_figures(r, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_snapshots_of_the_old_layout_still_load(run_dir, tmp_path):
    """Snapshots written before this change (flat meta whose "step" is the loading increment,
    no rearranged field): the step and the rearranged cells come back from summary.json and
    events.csv."""
    old = tmp_path / "old"
    (old / "snapshots").mkdir(parents=True)
    for name in ("summary.json", "curve.csv", "events.csv"):
        (old / name).write_bytes((run_dir / name).read_bytes())
    params = json.loads((run_dir / "summary.json").read_text())["parameters"]
    for fr in load_frames(run_dir, "snapshots"):
        tissue.save(
            old / "snapshots" / f"stretch_{fr['stretch']:.3f}.npz",
            fr["tissue"],
            cell_stress=fr["cell_stress"],
            meta={"stretch": fr["stretch"], "step": fr["step"], **params},
        )
    new, back = load_frames(run_dir, "snapshots"), load_frames(old, "snapshots")
    assert [f["step"] for f in back] == [f["step"] for f in new] == [0, 30, 50]
    for a, b in zip(new, back):
        np.testing.assert_array_equal(a["rearranged"], b["rearranged"])
    assert load_run(old).final.vertices.tobytes() == new[-1]["tissue"].vertices.tobytes()


def test_load_run_refuses_a_folder_that_is_not_a_run(tmp_path):
    with pytest.raises(tissue.InvalidParameterError, match="summary.json"):
        load_run(tmp_path)
    with pytest.raises(tissue.InvalidParameterError, match="source"):
        load_frames(tmp_path, "movies")


# -- export --------------------------------------------------------------------------------------


def test_cli_export_vtk_and_trajectory(run_dir, tmp_path, cli):
    r = cli("export", str(run_dir), "--vtk", "--trajectory", str(tmp_path / "run.h5"))
    assert r.returncode == 0, r.stderr
    pvd = run_dir / "vtk" / "run.pvd"
    entries = ET.parse(pvd).getroot().findall(".//DataSet")
    assert len(entries) == 13 and float(entries[-1].get("timestep")) == pytest.approx(1.6)
    m = meshio.read(pvd.parent / entries[-1].get("file"))
    assert {"sigma_xx", "sigma_xy", "sigma_yy", "rearranged", "area"} <= set(m.cell_data)
    traj = tissue.read_trajectory(tmp_path / "run.h5")
    assert [f["step"] for f in traj] == list(range(0, 61, 5))
    assert traj.meta["parameters"]["length"] == 8 and "provenance" in traj.meta["summary"]
    assert len(traj.events["kind"]) == len(load_run(run_dir).events["kind"])
    r = cli("export", str(run_dir), "--source", "snapshots", "--trajectory", str(tmp_path / "snaps.npz"))
    assert r.returncode == 0, r.stderr
    assert [f["step"] for f in tissue.read_trajectory(tmp_path / "snaps.npz")] == [0, 30, 50]


def test_cli_export_refuses_with_one_line(run_dir, tmp_path, cli):
    for args, words in (
        (["export", str(run_dir)], "nothing to export"),
        (["export", str(tmp_path), "--vtk"], "summary.json"),
    ):
        r = cli(*args)
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert words in r.stderr.strip().splitlines()[-1]


# -- movies --------------------------------------------------------------------------------------


def test_cli_animate_writes_a_gif_of_the_frames(run_dir, cli):
    r = cli("animate", str(run_dir), "--dpi", "40", "--every", "4")
    assert r.returncode == 0, r.stderr
    gif = run_dir / "necking.gif"
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 4  # frames 0, 4, 8, 12 of 13
        im.seek(0)
        first = np.asarray(im.convert("RGB"), dtype=int)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"), dtype=int)
    assert first.shape == last.shape and np.abs(first - last).sum() > 0, "the frames must differ"
    assert gif.stat().st_size < 2_000_000


def test_movie_frames_colour_the_stress_on_one_fixed_scale(run_dir):
    """The stress-free strip of step 0 is the bottom of viridis (dark purple) on the movie's
    scale; the stretched strip later is brighter. The marker moves along the curve."""
    images = list(plotting.movie_frames(run_dir, dpi=40, every=6))
    assert len(images) == 3 and len({im.shape for im in images}) == 1, "every image the same size"

    def share_of(im, rgb):
        return np.mean(np.all(np.abs(im.astype(int) - rgb) < 30, axis=-1))

    dark = (68, 1, 84)  # viridis(0)
    assert share_of(images[0], dark) > 0.05
    assert share_of(images[1], dark) < share_of(images[0], dark) / 2


def test_animate_from_python_and_its_refusals(run_dir, tmp_path, monkeypatch):
    r = load_run(run_dir)
    path = plotting.animate(r, tmp_path / "snaps.gif", dpi=30, every=2)
    with Image.open(path) as im:
        assert im.n_frames == 2  # snapshots 0 and 2 of 3, the last kept
    with pytest.raises(tissue.InvalidParameterError, match=r"\.gif or \.mp4"):
        plotting.animate(run_dir, tmp_path / "movie.avi")
    with pytest.raises(tissue.InvalidParameterError, match="path"):
        plotting.animate(r)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as if it were not installed
    with pytest.raises(tissue.InvalidParameterError, match="imageio-ffmpeg"):
        plotting.animate(run_dir, tmp_path / "movie.mp4")
    assert not (tmp_path / "movie.mp4").exists()


def test_animate_mp4(run_dir, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    path = plotting.animate(run_dir, tmp_path / "movie.mp4", dpi=40, every=6)
    head = path.read_bytes()[:12]
    assert head[4:8] == b"ftyp" and path.stat().st_size > 5_000


# -- summary and the CLI bugs -------------------------------------------------------------------


def test_summary_records_provenance(run_dir):
    sm = json.loads((run_dir / "summary.json").read_text())
    prov = sm["provenance"]
    assert prov["tissue_version"] == tissue.__version__
    assert isinstance(prov["command"], list) and prov["command"]
    assert prov["date"][:2] == "20" and "T" in prov["date"]
    assert isinstance(prov["threads"], int) and prov["threads"] >= 1
    assert prov["platform"] and prov["python"].count(".") == 2


def test_summary_table_says_not_reached_instead_of_nan():
    sm = {
        "lambda_T": 1.45,
        "s_T": 0.048,
        "s_star": float("nan"),
        "lambda_U": float("nan"),
        "lambda_N": float("nan"),
        "failure_stretch": float("nan"),
        "stages": {"elastic": [1.0, 1.45], "propagation": [1.45, 1.6]},
        "theory": {"lambda_T": 1.53, "s_T": 0.052, "s_star": 0.02, "lambda_U": 1.35, "lambda_N": 1.81},
        "relative_difference": {
            "lambda_T": -0.05,
            "s_T": -0.08,
            "s_star": float("nan"),
            "lambda_U": float("nan"),
            "lambda_N": float("nan"),
        },
        "steps": 60,
        "event_counts": {},
        "wall_seconds": 1.0,
    }
    text = format_summary(sm)
    assert "nan" not in text.lower()
    assert text.count("not reached") == 6  # s_star, lambda_U, lambda_N, failure, stiffening, failure stage
    assert "-5.0%" in text
    text = format_summary({**sm, "lambda_T": float("nan"), "s_T": float("nan"), "stages": {}})
    assert "elastic throughout" in text and "nan" not in text.lower()


def test_cli_stretch_without_snapshots_finishes_and_leaves_no_checkpoint(tmp_path, cli):
    """Regression: `--snapshots ""` ended in "argmin of an empty sequence" (Fig 3) and left
    checkpoint.npz, so the same command was then refused as an unfinished run."""
    cmd = [
        "stretch",
        "--length",
        "6",
        "--width",
        "3",
        "--step",
        "0.01",
        "--max-stretch",
        "1.2",
        "--snapshots",
        "",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    for _ in range(2):  # the same command again runs again
        r = cli(*cmd)
        assert r.returncode == 0, r.stderr
        assert not (tmp_path / "checkpoint.npz").exists()
        assert (tmp_path / "fig2_necking.png").exists() and (tmp_path / "fig3_slip_lines.png").exists()
    assert not list((tmp_path / "snapshots").glob("*.npz")) if (tmp_path / "snapshots").exists() else True
    assert load_run(tmp_path).final.n_cells == load_run(tmp_path).initial.n_cells


def test_cli_theory_plot_with_an_unknown_format_is_one_line(tmp_path, cli):
    """Regression: `tissue theory --plot th.xyz` printed its JSON, then a matplotlib traceback."""
    r = cli("theory", "--plot", str(tmp_path / "th.xyz"))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and r.stdout == ""
    last = r.stderr.strip().splitlines()[-1]
    assert "th.xyz" in last and ".png" in last
    r = cli("theory", "--plot", str(tmp_path / "th.svg"))
    assert r.returncode == 0 and (tmp_path / "th.svg").stat().st_size > 1000
    assert json.loads(r.stdout)["chi"] == 3.7


def test_run_config_round_trips_through_the_frames(run_dir):
    (fr,) = [f for f in load_frames(run_dir, "frames") if f["step"] == 0]
    _, extra = tissue.io.load_snapshot(run_dir / "frames" / "step_000000.npz")
    assert extra["meta"]["parameters"] == dataclasses.asdict(load_run(run_dir).config) | {
        "snapshot_stretches": [1.0, 1.3, 1.5]
    }
    assert fr["stretch"] == 1.0 and not fr["rearranged"].any()


def test_a_new_run_in_the_same_folder_replaces_the_old_frames_and_snapshots(tmp_path):
    kw = dict(length=6, width=3, step=0.01, max_stretch=1.1)
    uniaxial_stretch(**kw, snapshot_stretches=(1.0, 1.05), frames=tmp_path / "frames", frame_every=0.02).write(tmp_path)
    uniaxial_stretch(**kw, snapshot_stretches=(1.08,), frames=tmp_path / "frames", frame_every=0.05).write(tmp_path)
    assert [f["step"] for f in load_frames(tmp_path, "frames")] == [0, 5, 10]
    assert [s["step"] for s in load_run(tmp_path).snapshots] == [8]


# -- two runs, one --out: the folder's lock --------------------------------------------------------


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
