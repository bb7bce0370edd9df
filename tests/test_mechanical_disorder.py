"""Mechanical disorder through the sweep runner (issue #23, docs/heterogeneity.md): the per-cell
draw (:func:`tissue.specimens.mechanical_disorder`) is reproducible bit for bit and refuses what
it cannot draw; the sweep runners' knob (``chi_spread``, ``cell_seed``, ...) gives the strip's
cells their values before it is relaxed, no spread is the plain run bit for bit; the gauge's
numbers are columns of every sweep row."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import tissue
from tissue import sweep, tensile
from tissue.disorder import ordered_run, sample_run
from tissue.errors import InvalidParameterError
from tissue.specimens import SPREAD_PARAMETERS, mechanical_disorder
from tissue.tensile import stretch_run

SMALL = dict(length=8.0, width=4.0, step=0.01, max_stretch=1.8, chi=3.5, snapshot_stretches=())
TIMING = ("wall_seconds",)


def without(row: dict, drop=TIMING) -> dict:
    return {k: v for k, v in row.items() if k not in drop}


def same(a: dict, b: dict) -> bool:
    """Rows equal value for value, NaN equal to NaN."""
    if a.keys() != b.keys():
        return False
    return all(a[k] == b[k] or (isinstance(a[k], float) and np.isnan(a[k]) and np.isnan(b[k])) for k in a)


# --------------------------------------------------------------------------- the draw


def test_the_same_seed_draws_the_same_parameters_bit_for_bit():
    kw = dict(kappa=0.16, chi=3.5, chi_spread=0.03, kappa_spread=0.1, area_stiffness_spread=0.05, seed=7)
    a, b = mechanical_disorder(500, **kw), mechanical_disorder(500, **kw)
    assert list(a) == list(SPREAD_PARAMETERS)
    for name in a:
        assert a[name].tobytes() == b[name].tobytes()
    other = mechanical_disorder(500, **{**kw, "seed": 8})
    assert all(not np.array_equal(a[n], other[n]) for n in a)
    # Each parameter has its own stream: spreading kappa too leaves the chi drawn as it was.
    alone = mechanical_disorder(500, kappa=0.16, chi=3.5, chi_spread=0.03, seed=7)
    assert list(alone) == ["chi"] and alone["chi"].tobytes() == a["chi"].tobytes()
    assert mechanical_disorder(500, kappa=0.16, chi=3.5) == {}


@pytest.mark.parametrize("spread", [0.01, 0.03, 0.10])
def test_the_draw_has_the_mean_and_spread_asked_for(spread):
    chi = mechanical_disorder(20_000, kappa=0.16, chi=3.5, chi_spread=spread, seed=1)["chi"]
    # 20,000 normal values: the mean to 4 standard errors, the spread to 3 %.
    assert abs(chi.mean() / 3.5 - 1) < 4 * spread / np.sqrt(len(chi))
    assert chi.std() / chi.mean() == pytest.approx(spread, rel=0.03)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(chi_spread=-0.01), "chi_spread must be >= 0"),
        (dict(kappa_spread=float("nan")), "kappa_spread must be finite"),
        (dict(area_stiffness_spread="wide"), "area_stiffness_spread"),
        (dict(seed=-1), "seed must be a whole number >= 0"),
        (dict(seed=1.5), "seed must be a whole number >= 0"),
        (dict(seed=True), "seed must be a whole number >= 0"),
        (dict(chi_spread=0.6), r"chi_spread 0.6 \(seed 0\) draws chi = -?[0-9.e-]+ <= 0 for cell \d+"),
    ],
)
def test_bad_spreads_and_draws_are_refused(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        mechanical_disorder(1000, kappa=0.16, chi=3.5, **kw)


@pytest.mark.parametrize("n", [0, 2.5, "10", True])
def test_a_bad_cell_count_is_refused(n):
    with pytest.raises(InvalidParameterError, match="n_cells must be a whole number >= 1"):
        mechanical_disorder(n, kappa=0.16, chi=3.5, chi_spread=0.01)


def test_bad_knob_values_are_refused_before_the_run():
    with pytest.raises(InvalidParameterError, match="chi_spread must be >= 0"):
        stretch_run({**SMALL, "chi_spread": -0.1})
    with pytest.raises(InvalidParameterError, match="cell_spread"):
        stretch_run({**SMALL, "cell_spread": 0.1})
    with pytest.raises(InvalidParameterError, match="unknown sample parameter"):
        sample_run({"n_cells": 30, "chi_sprd": 0.1})
    with pytest.raises(InvalidParameterError, match="set them on your tissue"):
        tissue.uniaxial_stretch(tissue=tissue.hexagonal_strip(8, 4), cell_parameters={"chi": 3.5})
    with pytest.raises(InvalidParameterError, match="cell parameter"):
        tissue.uniaxial_stretch(cell_parameters={"perimeter": 3.5}, **SMALL)


# --------------------------------------------------------------------------- the sweep runners


def test_no_spread_is_the_plain_run_bit_for_bit_and_a_seed_is_reproducible():
    plain = stretch_run(SMALL)
    assert same(without(stretch_run({**SMALL, "chi_spread": 0.0, "cell_seed": 3})), without(plain))
    a = stretch_run({**SMALL, "chi_spread": 0.05, "cell_seed": 3})
    b = stretch_run({**SMALL, "chi_spread": 0.05, "cell_seed": 3})
    assert same(without(a), without(b))
    assert a["s_T"] != plain["s_T"]
    assert a["chi_spread_drawn"] == pytest.approx(0.05, rel=0.5)
    both = stretch_run({**SMALL, "kappa_spread": 0.1, "area_stiffness_spread": 0.1, "max_stretch": 1.05})
    assert "chi_spread_drawn" not in both
    assert both["kappa_spread_drawn"] > 0 and both["area_stiffness_spread_drawn"] > 0


def test_the_draw_is_given_before_the_strip_is_relaxed():
    """Physics: a cell whose preferred perimeter is larger relaxes to a larger perimeter, so the
    relaxed strip's perimeters follow the drawn chi; the values stay on their cells."""
    drawn = tensile.draw_cells({"chi_spread": 0.05, "cell_seed": 2}, tissue.hexagonal_strip(8, 4).n_cells, 0.16, 3.5)
    r = tissue.uniaxial_stretch(cell_parameters=drawn, **{**SMALL, "max_stretch": 1.05})
    chi = r.initial.own_cell_parameters()["chi"]
    assert chi.tobytes() == drawn["chi"].tobytes()
    assert np.corrcoef(chi, r.initial.perimeters())[0, 1] > 0.8
    stats = r.summary["cell_parameters"]["chi"]
    assert stats["mean"] == pytest.approx(chi.mean()) and stats["std"] == pytest.approx(chi.std())
    assert "cell_parameters" not in tissue.uniaxial_stretch(**{**SMALL, "max_stretch": 1.05}).summary


def test_the_gauge_is_in_every_sweep_row_and_the_knob_in_its_parameters():
    params = [{**SMALL, "chi_spread": s, "cell_seed": 1} for s in (0.0, 0.05)]
    with ThreadPoolExecutor(max_workers=1) as pool:
        table = sweep.run(stretch_run, params, executor=pool, progress=False)
    assert [r["status"] for r in table.rows] == ["ok", "ok"]
    assert set(tensile.STRETCH_COLUMNS) <= set(table.columns)
    assert {"chi_spread", "cell_seed", "chi_spread_drawn"} <= set(table.columns)
    for r in table.rows:
        assert 0 < r["gauge_s_T"] < 0.1 and r["gauge_lambda_T"] > 1
        assert isinstance(r["first_t1_in_gauge"], bool) and np.isfinite(r["first_t1_x"])
    # The gauge measures between its own marks: its stress is on its own width, close to the
    # nominal one for a plain strip.
    assert table.rows[0]["gauge_s_T"] == pytest.approx(table.rows[0]["s_T"], rel=0.05)
    # No T1 at all: the gauge's numbers are NaN, first_t1_in_gauge None (an empty CSV cell).
    row = stretch_run({**SMALL, "max_stretch": 1.05})
    assert np.isnan(row["gauge_s_T"]) and np.isnan(row["first_t1_x"]) and row["first_t1_in_gauge"] is None


def test_the_knob_on_voronoi_and_ordered_strips():
    base = dict(n_cells=30, aspect=2.0, step=0.01, max_stretch=1.6, snapshot_every=0.1, seed=1)
    plain = sample_run(base)
    assert same(without(sample_run({**base, "chi_spread": 0.0})), without(plain))
    a = sample_run({**base, "chi_spread": 0.1, "cell_seed": 4})
    assert same(without(a), without(sample_run({**base, "chi_spread": 0.1, "cell_seed": 4})))
    assert a["s_T"] != plain["s_T"] and a["n_defects"] == plain["n_defects"]  # same geometry
    assert {"gauge_s_T", "first_t1_in_gauge", "chi_spread_drawn"} <= set(a)
    o = dict(length=6.0, width=3.0, step=0.01, max_stretch=1.6)
    b = ordered_run({**o, "chi_spread": 0.1, "cell_seed": 4})
    assert b["chi_spread_drawn"] > 0 and b["s_T"] != ordered_run(o)["s_T"]
