"""What a user of a scientific Python package expects: typos answered with the nearest valid
name, short reprs, progress in a log, figures returned (the backend untouched), DataFrames,
xarray, shapely and tyssue conversions, the thread pool's size, the command's help and
version, a Dask scheduler for ensembles."""

from __future__ import annotations

import io
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import tissue
from tissue import sweep
from tissue._progress import LOG_EVERY, Progress
from tissue.errors import InvalidParameterError, InvalidTissueError

ROOT = Path(__file__).resolve().parents[1]
TINY = dict(length=8, width=4, step=0.02, max_stretch=2.0, snapshot_stretches=(1.0, 1.3, 1.6))


@pytest.fixture(scope="module")
def run():
    return tissue.uniaxial_stretch(**TINY)


def python(code: str, timeout: float = 300) -> subprocess.CompletedProcess:
    p = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, cwd=ROOT, timeout=timeout
    )
    assert p.returncode == 0, p.stderr[-3000:]
    return p


# --------------------------------------------------------------------------- typos


@pytest.mark.parametrize(
    "call, nearest",
    [
        (lambda: tissue.uniaxial_stretch(lenght=8), "'length'"),
        (lambda: tissue.uniaxial_stretch(progres=True), "'progress'"),
        (lambda: tissue.Scene(tissue.hexagonal_strip(4, 2), 0.16, 3.7, tole=1e-8), "'tol'"),
        (lambda: tissue.Scene(tissue.hexagonal_strip(4, 2), 0.16, 3.7, d_T=0.1), "'d_t'"),
        (lambda: tissue.hexagonal_strip(4, 2).relax(0.16, 3.7, solvr="fire"), "'solver'"),
        (
            lambda: tissue.RelaxOptions(max_iters=10) if False else tissue.params.relax_options(max_iters=10),
            "'max_iter'",
        ),
        (lambda: tissue.tensile.stretch_run({"lenght": 8}), "'length'"),
        (lambda: tissue.disorder.sample_run({"n_cell": 8}), "'n_cells'"),
        (lambda: tissue.periodic_uniaxial(col=4), "'cols'"),
    ],
)
def test_an_unknown_keyword_names_the_nearest_valid_one(call, nearest):
    with pytest.raises(InvalidParameterError, match=f"unknown .*did you mean {nearest}"):
        call()


def test_an_unknown_keyword_far_from_any_lists_the_valid_ones():
    with pytest.raises(InvalidParameterError, match="the valid ones are .*solver.*tol"):
        tissue.hexagonal_strip(4, 2).relax(0.16, 3.7, zzz=1)


# --------------------------------------------------------------------------- reprs and progress


def test_result_reprs_are_a_few_lines(run):
    text = repr(run)
    assert len(text) < 600 and len(text.splitlines()) <= 6, text
    assert f"{run.summary['n_cells']} cells" in text and "lambda_T" in text
    box = tissue.periodic_uniaxial(4, 4, step=0.02, max_stretch=1.1)
    assert len(repr(box)) < 400 and "4 x 4 lattice" in repr(box)
    table = sweep.SweepTable([{"a": i, "status": "ok"} for i in range(3)])
    assert repr(table) == "SweepTable(3 rows: 3 ok, 0 failed; 2 columns: a, status)"
    modes = tissue.stability.lowest_modes(tissue.hexagonal_patch(3, 3), 0.16, 3.7, k=2)
    assert len(repr(modes)) < 200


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


# --------------------------------------------------------------------------- figures


def test_figures_are_returned_and_saved_on_request(run, tmp_path):
    from matplotlib.figure import Figure

    from tissue import plotting

    fig = plotting.fig2(run)
    assert isinstance(fig, Figure) and not list(tmp_path.iterdir())
    letters = [ax.get_title(loc="left") for ax in fig.axes if ax.get_title(loc="left")]
    assert letters == ["(a)", "(b)"]
    assert isinstance(plotting.fig3(run, tmp_path / "f3.svg"), Figure)
    assert (tmp_path / "f3.svg").read_text().lstrip().startswith("<?xml")
    # Every legend entry of Fig 2b is something drawn.
    ax = fig.axes[-1]
    drawn = {h.get_label() for h in ax.get_lines()}
    assert {t.get_text() for t in ax.get_legend().get_texts()} <= drawn


def test_plotting_never_changes_the_backend():
    p = python("""
        import sys
        import matplotlib
        matplotlib.use("svg")                      # a non-Agg backend, chosen by the user
        import tissue
        from tissue import plotting
        r = tissue.uniaxial_stretch(length=6, width=3, step=0.05, max_stretch=1.6, snapshot_stretches=(1.0, 1.5))
        plotting.fig2(r); plotting.fig3(r); plotting.constitutive(0.16, 3.7)
        t = tissue.hexagonal_strip(6, 3)
        t.plot(); png = t._repr_png_()
        assert png[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
        print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """)
    assert p.stdout.split() == ["svg", "False"]


def test_tissue_plot_colours_cells_by_values_or_one_colour():
    from matplotlib.figure import Figure

    t = tissue.hexagonal_strip(6, 3)
    ax = t.plot(color=t.areas())
    assert isinstance(ax.figure, Figure)
    assert np.allclose(ax.collections[-1].get_array(), t.areas())
    ax = t.plot(color="tab:blue")
    assert ax.collections[-1].get_array() is None
    with pytest.raises(InvalidParameterError, match="color has 2 values"):
        t.plot(color=[1.0, 2.0])


# --------------------------------------------------------------------------- tables


def test_tables_as_dataframes(run):
    pd = pytest.importorskip("pandas")
    curve = run.curve_frame()
    assert list(curve.columns) == list(run.curve) and len(curve) == len(run.curve["step"])
    assert np.array_equal(curve["stress"].to_numpy(), run.curve["stress"])
    ev = run.events_frame()
    assert len(ev) == len(run.events["step"]) and isinstance(ev["kind"].dtype, pd.CategoricalDtype)
    table = sweep.SweepTable([{"chi": 3.6, "s_T": 0.05, "status": "ok"}, {"chi": 3.7, "s_T": None, "status": "failed"}])
    df = table.to_pandas()
    assert list(df.columns) == table.columns and np.isnan(df["s_T"][1])
    box = tissue.periodic_uniaxial(4, 4, step=0.02, max_stretch=1.1).to_frame()
    assert {"stretch", "stress", "sigma_xx", "t1_count"} <= set(box.columns)


def test_cell_fields_as_an_xarray_dataset(run):
    pytest.importorskip("xarray")
    ds = run.cell_dataset()
    assert dict(ds.sizes) == {"stretch": len(run.snapshots), "cell": run.initial.n_cells}
    assert np.allclose(
        ds["sigma_xx"].sel(stretch=run.snapshots[1]["stretch"]), run.snapshots[1]["cell_stress"][:, 0, 0]
    )
    assert ds["sigma_xx"].attrs["units"] == "K_A A0" and list(ds["step"].values) == [s["step"] for s in run.snapshots]


# --------------------------------------------------------------------------- shapely, tyssue


def test_shapely_round_trip_merges_nearby_corners():
    pytest.importorskip("shapely")
    from shapely.geometry import Polygon

    t = tissue.voronoi_tissue(30, 2.0, seed=3)
    rng = np.random.default_rng(0)
    # Each polygon on its own, corners jittered by 1e-10: no two cells share a corner exactly.
    polys = [Polygon(p + rng.uniform(-1e-10, 1e-10, p.shape)) for p in t.cell_polygons()]
    back = tissue.Tissue.from_shapely(polys, merge_tol=1e-8)
    assert (back.n_vertices, back.n_cells, back.n_edges) == (t.n_vertices, t.n_cells, t.n_edges)
    assert np.allclose(back.areas(), t.areas(), atol=1e-8)
    assert np.allclose([p.area for p in back.to_shapely()], back.areas())
    with pytest.raises(InvalidTissueError):  # without merging, the jittered corners overlap or coincide
        tissue.Tissue.from_shapely(polys, merge_tol=0)


def test_shapely_t_junction_is_inserted_and_holes_refused():
    pytest.importorskip("shapely")
    from shapely.geometry import Polygon, box

    # The unit square's corner (1, 1) lies on the side x = 1 of the 1 x 2 rectangle beside it.
    t = tissue.Tissue.from_shapely([box(0, 0, 1, 1), Polygon([(1, 0), (2, 0), (2, 2), (1, 2)][::-1])], merge_tol=1e-9)
    assert t.n_vertices == 7 and np.allclose(t.areas(), [1.0, 2.0]) and t.side_counts().tolist() == [4, 5]
    t.check()
    with pytest.raises(InvalidTissueError, match="hole"):
        tissue.Tissue.from_shapely([box(0, 0, 3, 3).difference(box(1, 1, 2, 2))])


def test_tyssue_tables_round_trip_without_tyssue():
    pytest.importorskip("pandas")
    t = tissue.voronoi_tissue(25, 2.0, seed=5)
    d = t.tyssue_datasets()
    back = tissue.Tissue.from_tyssue(SimpleNamespace(vert_df=d["vert"], edge_df=d["edge"], face_df=d["face"]))
    assert np.array_equal(back.vertices, t.vertices)
    assert [c.tolist() for c in back.cells] == [c.tolist() for c in t.cells]
    # Edges listed clockwise and shuffled: chained and reoriented all the same.
    e = d["edge"].rename(columns={"srce": "trgt", "trgt": "srce"}).sample(frac=1.0, random_state=0)
    back = tissue.Tissue.from_tyssue(SimpleNamespace(vert_df=d["vert"], edge_df=e, face_df=d["face"]))
    assert np.allclose(back.areas(), t.areas())


def test_tyssue_sheet_round_trip():
    pytest.importorskip("tyssue")  # needs CGAL to build: tested where it is installed
    t = tissue.voronoi_tissue(25, 2.0, seed=5)
    sheet = t.to_tyssue()
    assert np.allclose(sheet.face_df["area"].to_numpy(), t.areas())
    back = tissue.Tissue.from_tyssue(sheet)
    assert np.allclose(back.areas(), t.areas()) and back.n_vertices == t.n_vertices


# --------------------------------------------------------------------------- threads, CLI, Dask


def test_set_num_threads_before_the_first_simulation_and_not_after():
    p = python("""
        import tissue
        assert tissue.set_num_threads(1) == 1
        tissue.hexagonal_strip(8, 4).forces(0.16, 3.7)
        assert tissue.set_num_threads(1) == 1          # its size already: a no-op
        try:
            tissue.set_num_threads(2)
        except tissue.errors.ThreadPoolError as exc:
            print(exc)
    """)
    assert "already has 1 threads and cannot be resized to n=2" in p.stdout
    with pytest.raises(InvalidParameterError):
        tissue.set_num_threads(0)


def test_python_m_tissue_prints_help_and_version():
    p = subprocess.run([sys.executable, "-m", "tissue"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and "usage: tissue" in p.stdout and "ensemble" in p.stdout
    p = subprocess.run([sys.executable, "-m", "tissue", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stdout.strip() == f"tissue {tissue.__version__}"


def test_ensemble_on_a_dask_scheduler(tmp_path):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):
        out = tmp_path / "e.csv"
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "tissue",
                "ensemble",
                "--samples",
                "2",
                "--cells",
                "20",
                "--aspect",
                "2",
                "--step",
                "0.02",
                "--max-stretch",
                "1.5",
                "--quiet",
                "--out",
                str(out),
                "--scheduler",
                cluster.scheduler_address,
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
        )
        assert p.returncode == 0, p.stderr[-2000:]
        table = sweep.read_csv(out)
        assert [r["seed"] for r in table.rows] == [0, 1] and not table.failed
        # The worker's engine pool was sized to its one thread by the plugin, before any task.
        assert list(client.run(tissue._core.set_num_threads, 7).values()) == [1]
    p = subprocess.run(
        [sys.executable, "-m", "tissue", "ensemble", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert p.returncode == 2 and "--workers sizes the local process pool" in p.stderr
