"""The uniaxial tensile test (Figs 2-3) on a short strip: stages, measurements, outputs, CLI."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tissue
from tissue import sweep, theory
from tissue.cli import main
from tissue.errors import (
    InvalidParameterError,
)
from tissue.tensile import StretchConfig, uniaxial_stretch

# A short strip in clamped grips: on a strip this short the sliding grips' plateau is 27 % above
# Eq (21)'s s_* (W = 5 strips have the highest s_*, docs/validation.md, Fig 8) and the checks
# below need a plateau; the default (sliding) grips run in test_grips.py and the default-run hash.
SMALL = dict(length=12, width=5, step=0.004, grip="clamp", snapshot_stretches=(1.0, 1.2, 1.5, 1.8, 2.1))


@pytest.fixture(scope="module")
def run():
    return uniaxial_stretch(**SMALL)


def test_nominal_stress_equals_sigma_times_lateral_stretch_while_elastic(run):
    """s = sigma lambda' during homogeneous elastic stretching (Section 4.1.2). Across a slab of
    one cell per row (initial length l0, current length lambda l0) the x-force balance gives
    F = sum_c a_c sigma_xx,c / (lambda l0), i.e. s = sigma_xx * (width now / W0)."""
    snap = next(s for s in run.snapshots if abs(s["stretch"] - 1.2) < 1e-6)
    t, sig = snap["tissue"], snap["cell_stress"]
    c0, c = tissue.tensile.centroids(run.initial), tissue.tensile.centroids(t)
    l0 = np.sqrt(3) * np.sqrt(2 / (3 * np.sqrt(3))) * theory.k(0.16, 3.7)  # relaxed cell length
    x_mid = 0.5 * (c0[:, 0].min() + c0[:, 0].max())
    slab = (c0[:, 0] >= x_mid - 0.5 * l0) & (c0[:, 0] < x_mid + 0.5 * l0)
    rows = np.round((c0[:, 1] - c0[:, 1].min()) / (0.5 * np.sqrt(3) * l0)).astype(int)
    assert len(np.unique(rows[slab])) == slab.sum(), "one cell per row"
    lam = np.median(tissue.tensile.local_stretch(c0, c)[slab])
    a = t.areas()[slab]
    sigma_xx = (a * sig[slab, 0, 0]).sum() / a.sum()
    lam_lateral = a.sum() / (lam * l0) / run.summary["initial_width"]
    s = run.curve["stress"][np.argmin(np.abs(run.curve["stretch"] - 1.2))]
    assert sigma_xx * lam_lateral == pytest.approx(s, rel=0.02)


def test_grip_forces_balance(run):
    # up to the free vertices' residual forces, each below tol
    bound = run.config.tol * run.final.n_vertices / run.summary["initial_width"]
    np.testing.assert_allclose(run.curve["stress"], -run.curve["reaction_left"], atol=bound)


def test_four_stages_and_rupture(run):
    sm = run.summary
    assert sm["ruptured"] and np.isfinite(sm["failure_stretch"])
    assert 1.2 < sm["lambda_T"] < 1.7
    # A stress drop at the first T1s, then a plateau well below the peak.
    assert sm["s_star"] < 0.8 * sm["s_T"]
    assert {"elastic", "propagation"} <= set(sm["stages"])
    # Elastic stage: monotone stress, no transitions.
    el = run.curve["stretch"] <= sm["lambda_T"]
    assert (np.diff(run.curve["stress"][el]) > 0).all()
    assert (run.curve["t1_count"][el] == 0).all()
    # After rupture the grip carries no load.
    assert abs(run.curve["stress"][-1]) < 1e-6


def test_necked_cells_changed_neighbours_unnecked_did_not(run):
    """During propagation, the cells inside the neck all changed neighbours, those in the
    un-necked region none (paper Section 3)."""
    snap = next(s for s in run.snapshots if abs(s["stretch"] - 1.8) < 1e-6)
    t = snap["tissue"]
    c = tissue.tensile.centroids(t)
    x0 = tissue.tensile.centroids(run.initial)
    interior = (x0[:, 0] > x0[:, 0].min() + 2) & (x0[:, 0] < x0[:, 0].max() - 2)
    lam = tissue.tensile.local_stretch(x0, c)
    necked = interior & (lam > 0.5 * (run.summary["lambda_U"] + run.summary["lambda_N"]))
    unnecked = interior & (lam < run.summary["lambda_U"] * 1.05)
    assert necked.sum() >= 3 and unnecked.sum() >= 10
    assert snap["rearranged"][necked].all()
    assert not snap["rearranged"][unnecked].any()


def test_summary_has_theory_beside_measurement(run):
    sm = run.summary
    pred = theory.necking(0.16, 3.7, 0.1)
    for key in ("lambda_T", "s_T", "s_star", "lambda_U", "lambda_N"):
        assert sm["theory"][key] == pytest.approx(getattr(pred, key))
        assert sm["relative_difference"][key] == pytest.approx(sm[key] / sm["theory"][key] - 1)
    # The plateau lies between Eq (21)'s Maxwell stress and the bifurcation stress. On the
    # reference path (the flow) each cascade stops in the first stable state it reaches, above
    # the equal-area stress: +34 % on this short clamped strip (the same at path_tol 1e-4 and at
    # half the step), +12 % on the default strip; FIRE's momentum carried it to +3.5 % here
    # (docs/flow.md, "What moved").
    assert pred.s_star < sm["s_star"] < sm["s_T"]


def test_outputs_load_back(run, tmp_path):
    run.write(tmp_path)
    tissue.plotting.stretch_figures(run, tmp_path)
    sm = json.loads((tmp_path / "summary.json").read_text())
    for key in ("lambda_T", "s_T", "s_star", "lambda_U", "lambda_N", "failure_stretch", "wall_seconds", "parameters"):
        assert key in sm
    curve = np.genfromtxt(tmp_path / "curve.csv", delimiter=",", names=True)
    np.testing.assert_allclose(curve["stress"], run.curve["stress"], rtol=1e-9, atol=1e-14)
    snaps = sorted((tmp_path / "snapshots").glob("*.npz"))
    assert len(snaps) == len(run.snapshots)
    t = tissue.load(snaps[-1])
    np.testing.assert_array_equal(t.vertices, run.snapshots[-1]["tissue"].vertices)
    assert [list(c) for c in t.cells] == [list(c) for c in run.snapshots[-1]["tissue"].cells]
    assert (tmp_path / "fig2_necking.png").stat().st_size > 10_000
    assert (tmp_path / "fig3_slip_lines.png").stat().st_size > 10_000


def test_same_input_same_output():
    a = uniaxial_stretch(length=8, width=4, step=0.01, max_stretch=1.8)
    b = uniaxial_stretch(length=8, width=4, step=0.01, max_stretch=1.8)
    np.testing.assert_array_equal(a.curve["stress"], b.curve["stress"])
    np.testing.assert_array_equal(a.final.vertices, b.final.vertices)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(kappa=-1), "kappa"),
        (dict(step=0), "step"),
        (dict(step=0.5), "step"),
        (dict(max_stretch=1.0), "max-stretch"),
        (dict(solver="gauss-seidel"), "solver"),
        (dict(grip="glue"), "grip"),
        (dict(length=float("nan")), "length"),
        (dict(snapshot_stretches=(0.5,)), "snapshot"),
    ],
)
def test_bad_config_is_refused_before_work(kwargs, words):
    with pytest.raises(tissue.InvalidParameterError, match=words):
        StretchConfig(**kwargs).validate()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tissue", *args], capture_output=True, text=True)


@pytest.mark.parametrize(
    "args, words",
    [
        (["stretch", "--kappa", "-1"], "kappa"),
        (["stretch", "--step", "abc"], "--step"),
        (["stretch", "--solver", "gauss-seidel"], "--solver"),
        (["stretch", "--snapshots", "1,x"], "--snapshots"),
        (["stretch", "--out", "/proc/nope/out"], "--out"),
        (["theory", "--chi", "5"], "chi"),
    ],
)
def test_cli_refuses_bad_options_with_one_line(args, words):
    r = _cli(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr
    assert words in lines[-1]


def test_cli_stretch_and_theory(tmp_path):
    r = _cli(
        "stretch",
        "--length",
        "8",
        "--width",
        "4",
        "--step",
        "0.01",
        "--max-stretch",
        "1.6",
        "--out",
        str(tmp_path),
        "--quiet",
        "--no-figures",
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "summary.json").exists() and (tmp_path / "curve.csv").exists()
    r = _cli("theory", "--chi", "3.7", "--kappa", "0.16", "--d-t", "0.1")
    out = json.loads(r.stdout)
    assert out["s_star"] == pytest.approx(theory.necking(0.16, 3.7, 0.1).s_star)


def test_default_run_is_byte_identical_to_the_recorded_one(tmp_path):
    """The default `tissue stretch` (the flow at path_tol 1e-3, 30 x 10 strip in sliding grips to
    rupture) writes exactly the curve.csv and events.csv recorded in
    tests/data/default_run.sha256: a refactoring must not
    change a bit. A deliberate change of the physics or the default solver updates the file
    (and says so in its commit)."""
    assert main(["stretch", "--out", str(tmp_path), "--quiet", "--no-figures", "--snapshots", "1.5"]) == 0
    recorded = dict(
        line.split()[::-1] for line in (Path(__file__).parent / "data" / "default_run.sha256").read_text().splitlines()
    )
    for name, digest in recorded.items():
        assert hashlib.sha256((tmp_path / name).read_bytes()).hexdigest() == digest, (
            f"{name} differs from the recorded run"
        )


# ------------------------------------------------------------------ the mode from the shape


def _deformed_strip(shape: str) -> tissue.Tissue:
    """A 40 x 10 strip whose vertices are moved to a neck (both edges pulled in at x = 20) or a
    shear band (the right half shifted down across an oblique band, the band itself thinned)."""
    t = tissue.hexagonal_strip(40, 10)
    v = t.vertices.copy()
    x, y = v[:, 0], v[:, 1]
    yc = 0.5 * (y.max() + y.min())
    if shape == "neck":
        v[:, 1] = yc + (y - yc) * (1 - 0.5 * np.exp(-(((x - 20) / 3) ** 2)))
    else:
        s = (x - 20) + 0.8 * (y - yc)  # an oblique coordinate across the band
        v[:, 1] = yc + (y - yc) * (1 - 0.45 * np.exp(-((s / 3) ** 2))) - 2.5 * np.tanh(s / 3)
    t.vertices = v
    return t


def test_neck_mode_tells_a_neck_from_a_shear_band_by_the_shape():
    from tissue import measure

    straight = measure.neck_mode(tissue.hexagonal_strip(40, 10))
    assert straight["mode"] == "none" and straight["depth"] < 0.1
    neck = measure.neck_mode(_deformed_strip("neck"))
    assert neck["mode"] == "symmetric" and neck["offset_ratio"] < 0.3
    assert abs(neck["neck_x"] - 20) < 2 and neck["depth"] > 0.4 * neck["width"]
    band = measure.neck_mode(_deformed_strip("band"))
    assert band["mode"] == "antisymmetric" and band["offset_ratio"] > 0.8


def test_localization_symmetry_is_high_for_a_neck_and_low_for_one_oblique_band():
    from tissue import measure

    t0 = tissue.hexagonal_strip(40, 10)
    v0 = t0.vertices
    yc = 0.5 * (v0[:, 1].max() + v0[:, 1].min())
    for across, expected in ((0.0, "neck"), (1.0, "band")):  # band at 45 degrees
        t = t0.copy()
        v = v0.copy()
        s = (v0[:, 0] - 20) + across * (v0[:, 1] - yc)  # the coordinate across the localized zone
        v[:, 0] += 2.0 * np.tanh(s)  # stretch concentrated where s ~ 0
        t.vertices = v
        sym = measure.localization_symmetry(t0, t)
        assert (sym > 0.9) if expected == "neck" else (sym < 0.5), (expected, sym)
    assert np.isnan(measure.localization_symmetry(t0, t0.copy()))


def test_tensile_test_refuses_tissues_it_cannot_grip():
    a = tissue.hexagonal_patch(3, 2)
    v, cells = a.vertices, a.cells
    two = tissue.Tissue.from_polygons(np.vstack([v, v + [100.0, 0.0]]), [*cells, *[c + len(v) for c in cells]])
    with pytest.raises(InvalidParameterError, match="2 pieces"):
        tissue.uniaxial_stretch(tissue=two)
    with pytest.raises(InvalidParameterError, match="periodic"):
        tissue.uniaxial_stretch(tissue=tissue.hexagonal_periodic(4, 4))


# -- the result: a short repr, tables as DataFrames, cell fields as xarray -------------------------


def test_result_reprs_are_a_few_lines(tiny_run):
    text = repr(tiny_run)
    assert len(text) < 600 and len(text.splitlines()) <= 6, text
    assert f"{tiny_run.summary['n_cells']} cells" in text and "lambda_T" in text
    box = tissue.periodic_uniaxial(4, 4, step=0.02, max_stretch=1.1)
    assert len(repr(box)) < 400 and "4 x 4 lattice" in repr(box)
    table = sweep.SweepTable([{"a": i, "status": "ok"} for i in range(3)])
    assert repr(table) == "SweepTable(3 rows: 3 ok, 0 failed; 2 columns: a, status)"
    modes = tissue.stability.lowest_modes(tissue.hexagonal_patch(3, 3), 0.16, 3.7, k=2)
    assert len(repr(modes)) < 200


def test_tables_as_dataframes(tiny_run):
    pd = pytest.importorskip("pandas")
    curve = tiny_run.curve_frame()
    assert list(curve.columns) == list(tiny_run.curve) and len(curve) == len(tiny_run.curve["step"])
    assert np.array_equal(curve["stress"].to_numpy(), tiny_run.curve["stress"])
    ev = tiny_run.events_frame()
    assert len(ev) == len(tiny_run.events["step"]) and isinstance(ev["kind"].dtype, pd.CategoricalDtype)
    table = sweep.SweepTable([{"chi": 3.6, "s_T": 0.05, "status": "ok"}, {"chi": 3.7, "s_T": None, "status": "failed"}])
    df = table.to_pandas()
    assert list(df.columns) == table.columns and np.isnan(df["s_T"][1])
    box = tissue.periodic_uniaxial(4, 4, step=0.02, max_stretch=1.1).to_frame()
    assert {"stretch", "stress", "sigma_xx", "t1_count"} <= set(box.columns)


def test_cell_fields_as_an_xarray_dataset(tiny_run):
    pytest.importorskip("xarray")
    ds = tiny_run.cell_dataset()
    assert dict(ds.sizes) == {"stretch": len(tiny_run.snapshots), "cell": tiny_run.initial.n_cells}
    assert np.allclose(
        ds["sigma_xx"].sel(stretch=tiny_run.snapshots[1]["stretch"]), tiny_run.snapshots[1]["cell_stress"][:, 0, 0]
    )
    assert ds["sigma_xx"].attrs["units"] == "K_A A0" and list(ds["step"].values) == [
        s["step"] for s in tiny_run.snapshots
    ]


def _curve(stress, frac, t1):
    n = len(stress)
    return {
        "stretch": 1.0 + 0.01 * np.arange(n),
        "stress": np.asarray(stress, float),
        "rearranged_fraction": np.asarray(frac, float),
        "t1_count": np.asarray(t1),
    }


# Elastic rise to a peak (index 5), the plateau's sawtooth while the neck spreads (fraction
# 0.1 -> 0.95 -> 1.0 at index 14, the last cascade), then stiffening to a maximum (index 19) and
# the rupture (index 20).
STRESS = [0, 1, 2, 3, 4, 5, 2, 2.4, 2, 2.4, 2, 2.4, 2.2, 2.4, 1.6, 2, 3, 4, 5, 6, 0]
FRAC = [0] * 6 + [0.1, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 0.95] + [1.0] * 7
T1 = [0] * 6 + [2, 4, 8, 12, 16, 18, 19, 19] + [21] * 6 + [25]


def test_stages_follow_the_curve_where_t1s_stop_and_the_stress_leaves_the_plateau():
    """Propagation ends where the neck has spanned the strip (the fraction reaches its top, the
    last cascade), not where it first passes 0.9 (index 11, the sawtooth still going)."""
    st = tissue.tensile.analyse(_curve(STRESS, FRAC, T1), ruptured=True)["stages"]
    assert st == {
        "elastic": [1.0, 1.05],
        "propagation": [1.05, pytest.approx(1.14)],
        "stiffening": [pytest.approx(1.14), pytest.approx(1.19)],
        "failure": [pytest.approx(1.19), pytest.approx(1.20)],
    }


def test_a_run_that_did_not_break_has_no_failure_stage():
    st = tissue.tensile.analyse(_curve(STRESS[:-1], FRAC[:-1], T1[:-1]), ruptured=False)["stages"]
    assert set(st) == {"elastic", "propagation", "stiffening"} and st["stiffening"][1] == pytest.approx(1.19)
    # Stopped while the neck spread: no stiffening either.
    st = tissue.tensile.analyse(_curve(STRESS[:12], FRAC[:12], T1[:12]), ruptured=False)["stages"]
    assert set(st) == {"elastic", "propagation"} and st["propagation"][1] == pytest.approx(1.11)


def test_stages_of_the_summary_and_its_table_agree_for_an_unbroken_run(tmp_path):
    from tissue.cli import format_summary

    r = uniaxial_stretch(length=6, width=3, step=0.02, max_stretch=1.6, snapshot_stretches=())
    assert not r.summary["ruptured"] and "failure" not in r.summary["stages"]
    assert "failure not reached" in format_summary(r.summary)
    ax = tissue.plotting.stress_curve(tissue.plotting.figure().subplots(), r)
    assert "failure" not in {t.get_text() for t in ax.texts}


def test_chi_above_chi_star_names_the_cause():
    """A hexagonal strip at chi >= chi* (3.7224) is no solid. The flow (the default) relaxes it
    to a planar equilibrium that carries no load: the curve stays at zero stress, no stage is
    read off it, and the summary's theory says why. FIRE folds it at step 0 (a stopped run:
    partial results, exit 1 from the CLI), and why says so and points to `tissue theory`, not
    to a smaller loading step."""
    r = uniaxial_stretch(length=6, width=3, chi=4.5, step=0.02, max_stretch=1.2)
    assert r.summary["stopped"] is None and r.summary["stages"] == {}
    assert np.max(np.abs(r.curve["stress"])) < 1e-6 and "chi*" in r.summary["theory"]["error"]
    r = uniaxial_stretch(length=6, width=3, chi=4.5, step=0.02, max_stretch=1.2, solver="fire")
    msg = r.summary["stopped"]
    assert msg.startswith(("NumericalError at step 0", "ConvergenceError at step 0")), msg
    assert "chi = 4.5 >= chi* = 3.7224" in msg and "tissue theory --chi 4.5" in msg
    assert "smaller loading step" not in msg
