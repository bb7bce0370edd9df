"""Topological defects (Section 5): the pentagon-heptagon pair of Fig 9, disordered Voronoi strips,
defect statistics, and the necking analysis of disordered runs (failure mode, necks, positions)."""

from __future__ import annotations

import concurrent.futures as cf
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import tissue
from tissue import defects, disorder
from tissue.disorder.build import BUILD_METHODS
from tissue.measure import centroids
from tissue.tensile import uniaxial_stretch


@pytest.fixture(autouse=True)
def _slow_only_when_asked(request):
    """Full-size runs only with ``-m slow`` (as in test_topology.py)."""
    if request.node.get_closest_marker("slow") and "slow" not in (request.config.getoption("markexpr") or ""):
        pytest.skip("full-size run: select with -m slow")


# --------------------------------------------------------------------------- the defect pair


@pytest.mark.parametrize("orientation", defects.ORIENTATIONS)
def test_defect_pair_is_one_pentagon_and_one_heptagon(orientation):
    """Inside the strip (cells with no vertex on the free boundary): exactly one 5-sided and
    one 7-sided cell, adjacent, every other cell a hexagon. On the free boundary: the kink
    where the slip line left the lattice, one 5-sided boundary cell; every other boundary cell
    is a hexagon as in the ordered strip."""
    t, site = defects.defect_pair(30, 10, orientation=orientation)
    t.check()
    sides = t.side_counts()
    inner = defects.interior_cells(t)
    assert sorted(sides[inner & (sides != 6)].tolist()) == [5, 7]
    assert sides[site.pentagon] == 5 and sides[site.heptagon] == 7
    assert inner[site.pentagon] and inner[site.heptagon]
    assert defects.edge_between(t, site.pentagon, site.heptagon) is not None  # a bound pair
    assert site.boundary_defects == {int(i): 5 for i in np.flatnonzero(~inner & (sides != 6))}
    assert list(site.boundary_defects.values()) == [5]
    assert t.n_cells == tissue.hexagonal_strip(30, 10).n_cells  # T1s add and remove nothing


def test_slip_step_control_has_no_interior_defect():
    """The same slip line run through the whole strip: a perfect interior, one kink on each free
    edge (the control of Fig 9 for the effect of the kink)."""
    t, kinks = defects.slip_step(30, 10)
    t.check()
    sides, inner = t.side_counts(), defects.interior_cells(t)
    assert (sides[inner] == 6).all()
    assert sorted(kinks.values()) == [5, 5]
    _, site = defects.defect_pair(30, 10)
    assert set(site.boundary_defects) <= set(kinks)  # the defect pair's kink is one of them


@pytest.mark.parametrize("where", [None, (8.0, 4.6), (22.0, 6.0), (15.0, 2.0)])
def test_defect_pair_sits_at_the_requested_site(where):
    ref = tissue.hexagonal_strip(30, 10)
    v = ref.vertices
    want = (
        (0.5 * (v[:, 0].min() + v[:, 0].max()), 0.5 * (centroids(ref)[:, 1].min() + centroids(ref)[:, 1].max()))
        if where is None
        else where
    )
    t, site = defects.defect_pair(30, 10, site=where, relax=False)
    c = centroids(t)
    assert site.x == pytest.approx(0.5 * (c[site.pentagon, 0] + c[site.heptagon, 0]))
    # within one cell length along x and one row across
    assert abs(site.x - want[0]) < 1.1
    assert abs(site.y - want[1]) < 1.0


def test_defect_pair_relaxes_to_equilibrium_and_keeps_its_topology():
    t, site = defects.defect_pair(16, 6, chi=3.7, tol=1e-9)
    f = t.forces(0.16, 3.7)
    assert np.abs(f).max() < 1e-8
    assert t.edge_lengths().min() > 0.1  # nothing left for a T1 to act on at rest
    assert sorted(t.side_counts()[defects.interior_cells(t) & (t.side_counts() != 6)].tolist()) == [5, 7]


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(orientation=45), "orientation"),
        (dict(site=(0.5, 4.0)), "grip"),
        (dict(site=(100.0, 4.0)), "off the strip"),
        (dict(site="middle"), "site"),
        (dict(width=1.5), "rows"),
    ],
)
def test_defect_pair_refuses_what_it_cannot_build(kwargs, words):
    with pytest.raises(tissue.InvalidParameterError, match=words):
        defects.defect_pair(**{"length": 30, "width": 10, **kwargs})


def test_defect_sets_where_the_first_transitions_happen():
    """On a short strip the first T1s of the tensile test start at the defect (the slip line
    from its heptagon), and much earlier in stretch than in the ordered strip."""
    t, site = defects.defect_pair(20, 6, site=(7.0, 2.8))
    x_site = centroids(t)[[site.pentagon, site.heptagon], 0].mean()
    r = uniaxial_stretch(tissue=t, step=0.004, max_stretch=1.42, snapshot_stretches=(1.0,))
    pos = disorder.neck_position(r, site=x_site)
    assert abs(pos["x_first_t1_offset"]) < 2.5
    ordered = uniaxial_stretch(length=20, width=6, step=0.004, max_stretch=1.6, snapshot_stretches=(1.0,))
    first = lambda res: res.curve["stretch"][np.flatnonzero(res.curve["t1_count"] > 0)[0]]  # noqa: E731
    assert first(r) < first(ordered) - 0.05


# --------------------------------------------------------------------------- Voronoi strips


GRID = [(n, a) for n in (150, 300, 600) for a in (1, 2, 3, 4)]


@pytest.mark.parametrize("n, aspect", GRID)
def test_voronoi_strip_raw_is_valid_reproducible_with_unit_mean_area(n, aspect):
    t = disorder.voronoi_strip(n, aspect, seed=7, relax=False)
    t.check()
    assert t.n_cells == n
    assert t.areas().mean() == pytest.approx(1.0, abs=1e-12)
    v = t.vertices
    assert np.ptp(v[:, 0]) / np.ptp(v[:, 1]) == pytest.approx(aspect, rel=1e-9)  # length along x
    again = disorder.voronoi_strip(n, aspect, seed=7, relax=False)
    np.testing.assert_array_equal(t.vertices, again.vertices)
    assert [list(c) for c in t.cells] == [list(c) for c in again.cells]


def _check_relaxed(n, aspect):
    a = disorder.voronoi_strip(n, aspect, seed=3)
    b = disorder.voronoi_strip(n, aspect, seed=3)
    a.check()
    assert a.n_cells == n
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert [list(c) for c in a.cells] == [list(c) for c in b.cells]
    # Stress-free in its grips: every force converged except the x-forces holding the end
    # vertices on their lines, which sum to zero at each end (uniaxial_stretch's relax is a no-op).
    f, x = a.forces(0.16, 3.5), a.vertices[:, 0]
    ends = [np.abs(x - x.min()) < 1e-9, np.abs(x - x.max()) < 1e-9]
    held = ends[0] | ends[1]
    assert np.abs(f[~held]).max() < 1e-7 and np.abs(f[held, 1]).max() < 1e-7
    for end in ends:
        assert abs(f[end, 0].sum()) < 1e-8 * a.n_vertices
    # relaxed from 1 towards the ordered k^2 = 0.957 (chi = 3.5); irregular cells end a little lower
    assert 0.9 < a.areas().mean() < 1.0


@pytest.mark.parametrize("n, aspect", [(150, 1), (150, 2), (150, 3), (150, 4), (300, 3)])
def test_voronoi_strip_relaxed_is_valid_and_bitwise_reproducible(n, aspect):
    _check_relaxed(n, aspect)


@pytest.mark.slow
@pytest.mark.parametrize("n, aspect", [g for g in GRID if g[0] != 150 and g != (300, 3)])
def test_voronoi_strip_relaxed_is_valid_and_bitwise_reproducible_large(n, aspect):
    _check_relaxed(n, aspect)


def test_mean_width_of_strips():
    """The area-equivalent width the stresses are taken over: for the hexagonal strip 5 % below
    its y-extent (the zigzag free edges), for a relaxed Voronoi strip a quarter below (wavy
    free edges, docs/disorder.md)."""
    h = tissue.hexagonal_strip(30, 10)
    assert np.ptp(h.vertices[:, 1]) / disorder.mean_width(h) == pytest.approx(1.05, abs=0.01)
    v = disorder.voronoi_strip(300, 3, seed=1)
    assert 1.15 < np.ptp(v.vertices[:, 1]) / disorder.mean_width(v) < 1.45


def test_grip_coverage_of_a_hexagonal_strip_is_complete():
    # the grips hold the end cell of every row; the span near the end also counts the corner
    # vertex of the end cells on the free edges, which sticks out by half an edge
    assert min(disorder.grip_coverage(tissue.hexagonal_strip(30, 10))) > 0.9


def test_voronoi_strip_ends_relaxed_in_grips_are_held_whole():
    """Relaxed in grips (docs/disorder.md, "Straight ends"), a disordered strip keeps straight
    ends: every vertex of each end lies on its line and the tensile test's grips hold it, and
    the grip coverage is that of the hexagonal strip (0.94) rather than of a strip relaxed free
    (median 0.83, worst 0.30 over 20 seeds; measured with grips 0.93, worst 0.81)."""
    cover = []
    for s in range(5):
        t = disorder.voronoi_strip(300, 3, seed=s)
        x = t.vertices[:, 0]
        for end, grip in zip((x - x.min(), x.max() - x), tissue.tensile.grip_vertices(t)):
            on_line = np.flatnonzero(end < 1e-9)
            assert len(on_line) >= 3 and np.isin(on_line, grip).all()
        cover += disorder.grip_coverage(t)
    assert min(cover) > 0.8 and np.median(cover) > 0.88


# --------------------------------------------------------------------------- defect statistics


def test_defect_statistics_of_a_perfect_patch_is_zero():
    d = disorder.defect_statistics(tissue.hexagonal_patch(9, 7))
    assert d["n_defects"] == 0 and d["defect_fraction"] == 0.0 and d["defect_fraction_all"] == 0.0
    assert d["sides_interior"] == {6: d["n_interior"]} and d["n_interior"] > 0
    assert d["mean_sides"] == 6.0


def test_defect_statistics_of_a_voronoi_strip():
    t = disorder.voronoi_strip(300, 3, seed=1)
    d = disorder.defect_statistics(t)
    sides, inner = t.side_counts(), defects.interior_cells(t)
    assert d["n_cells"] == 300 and d["n_interior"] == int(inner.sum())
    assert d["n_defects"] == int((sides[inner] != 6).sum())
    assert sum(d["sides_interior"].values()) == d["n_interior"]
    assert sum(d["sides_all"].values()) == 300
    assert 0.2 < d["defect_fraction"] < 0.8
    # Euler: the mean side number of cells deep inside a tiling of degree-3 vertices is ~6.
    assert d["mean_sides"] == pytest.approx(6.0, abs=0.15)


def test_defect_statistics_of_the_defect_pair():
    t, _ = defects.defect_pair(30, 10)
    d = disorder.defect_statistics(t)
    assert d["n_defects"] == 2 and d["sides_interior"][5] == 1 and d["sides_interior"][7] == 1


# --------------------------------------------------------------------------- the analysis rules


def _fake(lam, s, width, ruptured=True):
    """A result-like object: a curve, no events, no snapshots, a hexagonal patch as 'initial'
    (cell width 0.93)."""
    lam = np.asarray(lam, float)
    curve = {
        "stretch": lam,
        "stress": np.asarray(s, float),
        "min_width": np.asarray(width, float),
        "t1_count": np.zeros(len(lam), int),
        "rearranged_fraction": np.zeros(len(lam)),
    }
    initial = tissue.hexagonal_patch(4, 4)
    summary = {
        "ruptured": ruptured,
        "failure_stretch": float(lam[-1]) if ruptured else math.nan,
        "initial_width": disorder.mean_width(initial),
    }
    return SimpleNamespace(curve=curve, summary=summary, initial=initial, events={}, snapshots=[])


LAM = np.round(np.arange(1.0, 2.6005, 0.001), 6)


def _catastrophic():
    s = np.where(LAM <= 1.5, 0.05 * (LAM - 1) / 0.5, 0.02)
    w = np.where(LAM <= 1.52, 8.0, 0.4)
    keep = LAM <= 1.56
    return _fake(LAM[keep], s[keep], w[keep])


def _propagating():
    s = np.where(LAM <= 1.45, 0.047 * (LAM - 1) / 0.45, 0.021)
    s = s + 0.0005 * np.sin(40 * LAM) * (LAM > 1.45)  # plateau wiggles below the 25 % drop
    w = np.where(LAM <= 2.45, 5.0, 0.4)
    return _fake(LAM, s, w)


def test_failure_mode_on_constructed_curves():
    cat, prop = _catastrophic(), _propagating()
    assert disorder.failure_mode(cat) == "catastrophic"
    assert disorder.failure_mode(prop) == "propagating"
    a = disorder.analyse_curve(prop)
    assert a["lambda_T"] == pytest.approx(1.45, abs=2e-3) and a["s_T"] == pytest.approx(0.047, rel=1e-3)
    assert a["lambda_thread"] == pytest.approx(2.451, abs=2e-3)
    assert a["s_star"] == pytest.approx(0.021, abs=1e-3)
    c = disorder.analyse_curve(cat)
    assert c["lambda_T"] == pytest.approx(1.5, abs=2e-3) and c["lambda_thread"] == pytest.approx(1.521, abs=2e-3)
    # the threshold is what decides: a neck living 0.021 is catastrophic up to a threshold of 0.021
    assert disorder.classify_failure(1.5, 1.521, 1.56, True, threshold=0.02) == "propagating"


def test_failure_mode_unresolved_and_none():
    lam = LAM[LAM <= 1.55]
    s = np.where(lam <= 1.5, 0.05 * (lam - 1) / 0.5, 0.02)
    assert disorder.failure_mode(_fake(lam, s, np.full(len(lam), 8.0), ruptured=False)) == "unresolved"
    assert disorder.classify_failure(math.nan, math.nan, 2.0) == "none"


def test_bifurcation_skips_small_drops_and_round_off():
    lam = np.linspace(1, 2, 1001)
    s = 0.04 * (lam - 1)
    s[100] = 0.5 * s[99]  # a 50 % drop, but at a tenth of the final load: not a bifurcation
    s[500:] -= 0.002  # a 10 % drop at lambda 1.5: a T1 before the bifurcation
    s[800:] = 0.01  # the bifurcation: a 70 % drop after lambda 1.799
    i, lam_T, s_T = disorder.bifurcation({"stretch": lam, "stress": s})
    assert lam_T == pytest.approx(lam[799]) and s_T == pytest.approx(s[799])
    assert disorder.bifurcation({"stretch": lam, "stress": s}, until=1.7)[1] == pytest.approx(lam[700])


@pytest.mark.parametrize(
    "dips, expected",
    [([], 0), ([10], 1), ([6, 18], 2), ([5, 12, 19], 3), ([10, 12], 1)],
)
def test_necked_regions_counts_separate_dips(dips, expected):
    xc = np.arange(26.0)
    w = np.full(26, 6.0) + 0.2 * np.sin(np.arange(26))  # a wavy, un-necked profile
    for d in dips:
        w[d - 1 : d + 2] = 3.5  # a neck three slices long
    assert len(disorder.necked_regions(xc, w)) == expected


# --------------------------------------------------------------------------- real runs, small


@pytest.fixture(scope="module")
def tiny_run():
    t = disorder.voronoi_strip(80, 2, seed=2)
    # Gripped whole at its straight ends, this strip ruptures at 3.24 (2.5 with the free ends).
    snaps = tuple(np.round(np.arange(1.0, 3.4, 0.05), 3))
    return uniaxial_stretch(tissue=t, chi=3.5, step=0.004, max_stretch=3.4, snapshot_stretches=snaps)


def test_analysis_of_a_real_tiny_run(tiny_run):
    a = disorder.analyse(tiny_run)
    assert a["mode"] in ("catastrophic", "propagating")
    assert tiny_run.summary["ruptured"]
    assert 1.05 < a["lambda_T"] < a["lambda_end"]
    s = disorder.nominal_stress(tiny_run)
    assert a["s_T"] == pytest.approx(float(np.interp(a["lambda_T"], tiny_run.curve["stretch"], s)))
    # W0 is the area width between the grip faces: the straight ends make it area / L0 (to 0.5 %)
    assert tiny_run.summary["initial_width"] == pytest.approx(disorder.mean_width(tiny_run.initial), rel=0.005)
    # before rupture the neck has collapsed into a thread of at most 1.5 cell widths
    assert math.isfinite(a["lambda_thread"]) and a["lambda_thread"] <= a["lambda_end"]
    assert a["mode"] == disorder.classify_failure(a["lambda_T"], a["lambda_thread"], a["lambda_end"], True)
    assert a["n_necks"] >= 0 and a["n_defects"] == disorder.defect_statistics(tiny_run.initial)["n_defects"]
    x0 = centroids(tiny_run.initial)[:, 0]
    assert x0.min() <= a["x_min_width"] <= x0.max()


def test_sample_run_and_ensemble_resume(tmp_path):
    out = tmp_path / "ens.csv"
    kw = dict(
        n_cells=40,
        aspect=2,
        max_stretch=1.25,
        step=0.005,
        out=out,
        curves=tmp_path / "curves",
        executor=cf.ThreadPoolExecutor(2),
        progress=False,
    )
    table = disorder.ensemble(2, **kw)
    assert len(table.ok) == 2, table.failed
    for col in ("seed", "n_defects", "lambda_T", "s_T", "s_star", "failure_stretch", "mode", "n_necks", "wall_seconds"):
        assert col in table.columns
    assert sorted(table.column("seed").tolist()) == [0, 1]
    curve, events, snaps = disorder.load_run(
        tmp_path / "curves" / f"{disorder.sample_key(dict(n_cells=40, aspect=2, seed=0))}.npz"
    )
    assert curve["stretch"][-1] == pytest.approx(1.25) and "kind" in events
    assert snaps[0]["stretch"] == 1.0 and snaps[0]["tissue"].n_cells == 40
    snaps[-1]["tissue"].check()
    again = disorder.ensemble(2, **kw)  # resumed: nothing recomputed
    assert again.column("wall_seconds").tolist() == table.column("wall_seconds").tolist()
    with pytest.raises(tissue.InvalidParameterError, match="unknown"):
        disorder.sample_run({"seed": 0, "colour": 1})


# --------------------------------------------------------------------------- full size (slow)


@pytest.mark.slow
def test_full_size_defect_pair_sets_the_neck_position():
    """Fig 9 at the paper's size: for a defect at L/4, L/2 and 3L/4 the first T1s and the
    narrowest section shortly after the bifurcation are within two cell lengths of it."""
    for x in (8.0, 15.0, 22.0):
        t, site = defects.defect_pair(30, 10, site=(x, 4.65))
        x_site = centroids(t)[[site.pentagon, site.heptagon], 0].mean()
        r = uniaxial_stretch(
            tissue=t, max_stretch=1.6, snapshot_stretches=tuple(np.round(np.arange(1.0, 1.6, 0.025), 3))
        )
        pos = disorder.neck_position(r, site=x_site)
        assert abs(pos["x_first_t1_offset"]) < 2.2, pos


@pytest.mark.slow
def test_full_size_disordered_bifurcation_below_ordered():
    """Section 5: disordered strips (N = 300, L/W = 3, chi = 3.5) bifurcate below the ordered
    strip's s_T; their propagation stress is within 40 % of the ordered s_*."""
    ordered = disorder.analyse_curve(uniaxial_stretch(chi=3.5, max_stretch=2.0, snapshot_stretches=(1.0,)))
    table = disorder.ensemble(4, executor=cf.ThreadPoolExecutor(1), progress=False)
    s_T = table.column("s_T")
    assert (s_T < ordered["s_T"]).all()
    assert np.nanmedian(table.column("s_star")) == pytest.approx(ordered["s_star"], rel=0.4)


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


# --------------------------------------------------------------------------- every strip builds (issue #27)


def _assert_built(t, n):
    t.check()
    t.check_planar()
    b = t.provenance["build"]
    assert b["method"] in [m for m, _, _ in BUILD_METHODS]
    assert b["n_cells"] == t.n_cells == n - b["cells_removed"]
    assert (b["cells_removed"] > 0) == (b["method"] == "regularised")
    assert (b["method"] == "plain") == (b["plain_error"] == "")
    return b


def test_an_inverted_cell_at_the_grip_builds_gently():
    """N = 150, L/W = 3, seed 3103: a cluster of small cells (areas 0.06-0.1) at the right
    grip; in the plain relaxation one (cell 67) is squeezed past the grip line and inverts
    (InvertedCellError). Relaxed with simultaneous T1s from the same tessellation it builds,
    says so in its provenance, and gives the same tissue every time."""
    a = disorder.voronoi_strip(150, 3, 3103)
    b = _assert_built(a, 150)
    assert b["method"] == "simultaneous" and b["plain_error"].startswith("plain: InvertedCellError")
    again = disorder.voronoi_strip(150, 3, 3103)
    np.testing.assert_array_equal(a.vertices, again.vertices)
    assert [list(c) for c in a.cells] == [list(c) for c in again.cells]
    assert again.provenance == a.provenance
    assert a.copy().provenance == a.provenance


@pytest.mark.parametrize("chi, method", [(3.5, "simultaneous"), (3.6, "regularised")])
def test_tiny_cells_at_a_grip_face_are_merged_where_they_stop_the_build(chi, method):
    """N = 150, L/W = 3, seed 3086: two cells of area 0.017 and 0.008 side by side on the left
    grip face; one inverts in the plain relaxation, and at chi = 3.6 in the simultaneous one
    too. The regularised build merges both (into one neighbour: 148 cells, 4 edges fewer) and
    relaxes."""
    t = disorder.voronoi_strip(150, 3, 3086, chi=chi)
    b = _assert_built(t, 150)
    assert b["method"] == method and b["plain_error"].startswith("plain: InvertedCellError")
    if method == "regularised":
        assert (b["cells_removed"], b["edges_removed"], t.n_cells) == (2, 4, 148)


def test_strips_on_untuned_seeds_build():
    """32 builds on seeds the project never tuned to (N = 150, every L/W 1-4 and chi 3.4-3.7,
    seeds 3000-3001): each builds, valid, with its provenance; the landed ensembles' strips are
    built as before (the plain relaxation, bit for bit: docs/disorder.md)."""
    for a in (1, 2, 3, 4):
        for chi in (3.4, 3.5, 3.6, 3.7):
            for s in (3000, 3001):
                _assert_built(disorder.voronoi_strip(150, a, s, chi=chi), 150)
    assert disorder.voronoi_strip(300, 3, 1).provenance["build"]["method"] == "plain"


@pytest.mark.slow
@pytest.mark.parametrize(
    "n, aspect, seed, error", [(300, 1, 3012, "TopologyError"), (300, 4, 3043, "ConvergenceError")]
)
def test_a_stopped_plain_relaxation_builds_gently(n, aspect, seed, error):
    """N = 300, L/W = 1, seed 3012: a boundary flip-flop at the tip of a notch next to the right
    grip (a cell squeezed out of the boundary and back, 20,000 transitions); N = 300, L/W = 4,
    seed 3043: an edge from a gripped corner (degree 2) to a free vertex past the left grip
    line shrinks to zero, which no rule transforms (ConvergenceError). Both build with
    simultaneous T1s and are stretched to rupture or stretch 3 without a stop."""
    t = disorder.voronoi_strip(n, aspect, seed)
    b = _assert_built(t, n)
    assert b["method"] == "simultaneous" and b["plain_error"].startswith(f"plain: {error}")
    r = uniaxial_stretch(tissue=t, kappa=0.16, chi=3.5, step=0.001, max_stretch=3.0)
    assert not r.summary["stopped"]
