"""Shaped specimens (tissue.specimens, issue #23): the dog-bone, the notched strip and shapes
cut from the lattice; the tensile test's gauge (the gauge_stretch column, summary["gauge"]);
`tissue stretch --specimen` and `--cell-parameters`."""

from __future__ import annotations

import json

import numpy as np
import pytest

import tissue
from tissue import cli
from tissue.measure import width_profile


def test_the_dogbone_has_its_gauge_shoulders_and_fillets():
    t = tissue.hexagonal_dogbone()
    t.check()
    assert t.topology() == (1, 0)
    spec = t.provenance["specimen"]
    xa, xb = spec["gauge"]
    assert xb - xa == pytest.approx(30.0)
    x, w = width_profile(t, 0.0, float(t.vertices[:, 0].max()), 40)
    gauge = (x > xa + 2) & (x < xb - 2)
    ends = (x < 6) | (x > x.max() - 4)
    assert np.all(np.abs(w[gauge] - 10.0) < 1.2), w[gauge]
    assert np.all(np.abs(w[ends] - 20.0) < 1.6), w[ends]
    # A fillet, not a step: several intermediate widths between the gauge and a shoulder, and
    # no jump of more than a third of the shoulder's excess between neighbouring slices.
    fillet = (x > xa - 10) & (x < xa)
    assert ((w[fillet] > 11.5) & (w[fillet] < 18.5)).sum() >= 3, w[fillet]
    assert np.abs(np.diff(w)).max() < 10.0 / 3 + 0.5


def test_dogbone_refuses_a_shoulder_narrower_than_the_gauge():
    with pytest.raises(tissue.InvalidParameterError, match="shoulder_width"):
        tissue.hexagonal_dogbone(gauge_width=10, shoulder_width=8)


@pytest.mark.parametrize("shape", tissue.specimens.NOTCH_SHAPES)
def test_the_notch_removes_cells_from_one_edge(shape):
    plain = tissue.notched_strip(depth=0.0)
    t = tissue.notched_strip(depth=3.0, notch_width=4.0, shape=shape)
    t.check()
    assert t.topology() == (1, 0)
    assert 2 <= plain.n_cells - t.n_cells <= 12
    # The lowest point of the upper edge near the notch is about its depth down.
    v = t.vertices
    xn = t.provenance["specimen"]["notch_x"]
    near = np.abs(v[:, 0] - xn) < 0.6
    top = v[:, 1].max()
    lowest_top = min(v[near & t.boundary_vertices() & (v[:, 1] > 0.5 * top), 1])
    assert 1.5 < top - lowest_top < 4.5
    assert v[:, 1].min() == pytest.approx(plain.vertices[:, 1].min())  # the lower edge untouched


def test_a_shapely_polygon_cut_from_the_lattice():
    shapely = pytest.importorskip("shapely")
    disk = shapely.Point(6, 6).buffer(5.0)
    t = tissue.cut_from_lattice(disk, length=12, width=12)
    t.check()
    assert t.areas().sum() == pytest.approx(np.pi * 25, rel=0.1)
    c = t.centroids()
    assert (np.hypot(c[:, 0] - 6, c[:, 1] - 6) < 5.0).all()
    # Two blobs: only the larger piece is kept.
    two = shapely.Point(3, 3).buffer(2.5).union(shapely.Point(12, 3).buffer(1.5))
    u = tissue.cut_from_lattice(two, length=14, width=6)
    assert u.topology()[0] == 1 and (u.centroids()[:, 0] < 6).all()
    with pytest.raises(tissue.InvalidParameterError, match="keeps no cell"):
        tissue.cut_from_lattice(lambda x, y: x < -1, length=5, width=5)


def test_every_tensile_test_reports_its_gauge(tiny_run):
    c = tiny_run.curve
    assert "gauge_stretch" in c
    assert c["gauge_stretch"][0] == 1.0
    # Before the first T1 the gauge strains in proportion to the grips, and more than the
    # whole strip: its ends, by the grips, strain less (docs/heterogeneity.md).
    elastic = (c["t1_count"] == 0) & (c["step"] > 0)
    ratio = (c["gauge_stretch"][elastic] - 1) / (c["stretch"][elastic] - 1)
    assert np.ptp(ratio) < 0.05 * ratio.mean()
    assert ratio.mean() > 1.0
    g = tiny_run.summary["gauge"]
    assert {"lambda_T", "s_T", "s_star", "x", "width0", "first_t1_x", "relative_difference"} <= set(g)
    assert g["width0"] == pytest.approx(tiny_run.summary["initial_width"], rel=0.05)


def test_a_dogbone_tensile_test_measures_the_gauge():
    t = tissue.hexagonal_dogbone(gauge_length=8, gauge_width=4, shoulder_width=8, shoulder_length=3, fillet_length=3)
    r = tissue.uniaxial_stretch(tissue=t, step=0.01, max_stretch=1.04, snapshot_stretches=())
    g = r.summary["gauge"]
    assert g["x"] == t.provenance["specimen"]["gauge"]
    assert g["width0"] == pytest.approx(4.0, rel=0.15)
    # The narrow gauge stretches more than the whole specimen, and its stress is higher than nominal.
    assert r.curve["gauge_stretch"][-1] > r.curve["stretch"][-1]
    assert g["curve_stress"][-1] > r.curve["stress"][-1]


def test_cli_stretch_a_specimen_with_cell_parameters(tmp_path):
    t = tissue.notched_strip(length=8, width=4, depth=1.5, notch_width=2.0)
    csv = tmp_path / "cells.csv"
    chi = np.full(t.n_cells, 3.7)
    chi[:3] = 3.9
    csv.write_text("cell,chi\n" + "".join(f"{i},{v}\n" for i, v in enumerate(chi)))
    out = tmp_path / "run"
    argv = ["stretch", "--specimen", "notch", "--length", "8", "--width", "4", "--notch-depth", "1.5"]
    argv += ["--notch-width", "2", "--cell-parameters", str(csv), "--max-stretch", "1.02", "--step", "0.01"]
    argv += ["--no-figures", "--quiet", "--out", str(out)]
    assert cli.main(argv) == 0
    header = (out / "curve.csv").read_text().splitlines()[0].split(",")
    assert "gauge_stretch" in header
    summary = json.loads((out / "summary.json").read_text())
    assert "gauge" in summary
    final = tissue.load(out / "final.npz")
    np.testing.assert_array_equal(final.own_cell_parameters()["chi"], chi)
    # A file of the wrong length is refused, naming it.
    csv.write_text("chi\n3.7\n")
    assert cli.main([*argv[:-1], str(tmp_path / "run2")]) == 2
