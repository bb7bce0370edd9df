"""Every figure script runs: a small version here on every submission, the full-size
reproduction behind the `slow` marker (`bash scripts/test.sh -m slow`)."""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tissue import sweep

ROOT = Path(__file__).resolve().parents[1]


def _example(name: str):
    """The example script ``examples/<name>.py`` as a module (to call its functions)."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.pop(0)


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args], cwd=ROOT, capture_output=True, text=True, timeout=1800
    )
    assert p.returncode == 0, p.stderr[-2000:]
    return p


def test_validation_quick(tmp_path):
    run(
        "validation.py",
        "--quick",
        "--workers",
        "2",
        "--out",
        str(tmp_path / "v"),
        "--figures",
        str(tmp_path / "fig"),
        "--doc",
        str(tmp_path / "validation.md"),
    )
    doc = (tmp_path / "validation.md").read_text()
    assert doc.count("\n| 3.") == 3 and "Differences above 3 %" in doc
    assert (tmp_path / "fig" / "fig7_chi_sweep.png").stat().st_size > 20_000
    assert (tmp_path / "fig" / "fig4_elastic.png").stat().st_size > 10_000


def test_fig8_quick(tmp_path):
    p = run(
        "fig8_size.py", "--quick", "--workers", "2", "--out", str(tmp_path / "r"), "--figure", str(tmp_path / "f.png")
    )
    assert p.stdout.count("symmetric") >= 4
    # The periodic box, the infinite-size limit, bifurcates at Eq 18's lambda_T and s_T.
    assert re.search(r"\| 4 x 4 \| 16 \| 1\.532 \| 0\.0521 \| [+-]0\.0 % \|", p.stdout)
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_fig8_mode_figure_of_one_width():
    """Fig 8a for a study of one width (`--lengths 60 --widths 40`): a column of panels, one per
    grip and stretch (it indexed a row of them and failed after the study's runs)."""
    fig8_size = _example("fig8_size")
    fig, lines = fig8_size.mode_figure(6.0, [3.0], ["clamp", "slide"], (1.2,), 0.01)
    assert len(fig.axes) == 2 and len(lines) == 2 + 2


def test_fig8_size_run_resumes_inside_a_run(tmp_path, monkeypatch):
    """A size run stopped part-way (a study killed, a session ended) continues from its
    checkpoint when the study is run again, and its row is the uninterrupted run's."""
    import tissue
    from tissue import uniaxial_stretch
    from tissue.errors import RunInterrupted

    fig8_size = _example("fig8_size")
    params = {"length": 10.0, "width": 5.0, "grip": "clamp", "step": 0.005, "max_stretch": 1.8}
    whole = fig8_size.size_run(dict(params))
    saved = fig8_size.checkpoint_file(tmp_path, params)

    def stop(rec: dict) -> None:  # past the first transitions
        if rec["stretch"] >= 1.45:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted):
        uniaxial_stretch(**params, snapshot_stretches=fig8_size.snapshot_grid(1.8), checkpoint=saved, progress=stop)
    assert saved.exists()
    resumed_at = []

    def spy(**kw):
        r = uniaxial_stretch(**kw)
        resumed_at.append(r.summary["resumed_at_steps"])
        return r

    monkeypatch.setattr(tissue, "uniaxial_stretch", spy)
    resumed = fig8_size.size_run(dict(params), checkpoints=str(tmp_path))
    assert len(resumed_at) == 1 and len(resumed_at[0]) == 1, resumed_at
    assert not saved.exists(), "a finished run removes its checkpoint"
    assert whole["s_T"] > 0 and whole["mode"] != "none"
    for k, v in whole.items():
        if k != "wall_seconds":
            assert resumed[k] == v or (v != v and resumed[k] != resumed[k]), k


def test_heterogeneity_quick(tmp_path):
    """Issue #23's studies, one small specimen of each: the dog-bone's gauge, a soft stripe
    (whose strip bifurcates near the stripe's own Eq 18 stress), a notch, an inclusion, a notch
    to rupture, a dog-bone stopped after its first T1s."""
    run("heterogeneity.py", "--quick", "--out", str(tmp_path))
    res = tmp_path / "results" / "heterogeneity"
    dog = json.loads((res / "dogbone-quick.json").read_text())
    assert [r["specimen"] for r in dog["runs"]] == ["strip", "dogbone"]
    stripe = json.loads((res / "stripe-quick.json").read_text())
    (row,) = stripe["runs"]
    assert row["first_t1_in_stripe"] is True
    assert abs(row["s_T"] / stripe["theory_stripe"]["s_T"] - 1) < 0.1
    assert json.loads((res / "notch-quick.json").read_text())["runs"][0]["s_T"] > 0
    assert json.loads((res / "inclusion-quick.json").read_text())["runs"][0]["disc_cells"] > 0
    (rup,) = json.loads((res / "rupture-quick.json").read_text())["runs"]
    assert rup["ruptured"] and rup["ruptures"] >= 1 and rup["x_span"][0] <= rup["last_rupture_x"] <= rup["x_span"][1]
    (fil,) = json.loads((res / "fillet-quick.json").read_text())["runs"]
    # Before the first T1 no edge is below d_T; the run was stopped 10 steps after it.
    assert fil["first_t1_step"] > 0 and 0.1 <= fil["shortest_edges"][0]["length"] <= fil["shortest_in_gauge_centre"]
    for name in ("dogbone", "stripe", "notch"):
        assert (tmp_path / "figures" / f"heterogeneity_{name}.png").stat().st_size > 10_000


def test_mechanical_disorder_quick(tmp_path):
    """Issue #23's mechanical-disorder ensembles, two tiny draws per point, through the sweep
    runner: journalled, and run again nothing is computed twice (resumed from the journal)."""
    run("mechanical_disorder.py", "--quick", "--out", str(tmp_path))
    res = tmp_path / "results" / "mechanical_disorder-quick"
    summary = json.loads((res / "summary.json").read_text())
    for name in ("ordered", "voronoi"):
        rows = summary[name]
        assert [r["chi_spread"] for r in rows] == [0.0, 0.1]
        assert all(r["failed"] == 0 and r["s_T"][0] > 0 for r in rows)
        assert rows[1]["chi_spread_drawn"][0] == pytest.approx(0.1, rel=0.5)
    (near,) = summary["first_t1_and_chi"]
    assert near["chi_spread"] == 0.1 and near["median_distance_to_largest_chi"] >= 0
    table = sweep.read_csv(res / "voronoi.csv")
    assert {"gauge_s_T", "first_t1_in_gauge", "cell_seed"} <= set(table.columns)
    before = (res / "voronoi.csv").read_bytes()
    run("mechanical_disorder.py", "--quick", "--out", str(tmp_path))
    assert (res / "voronoi.csv").read_bytes() == before
    assert (tmp_path / "figures" / "mechanical_disorder-quick.png").stat().st_size > 10_000


@pytest.mark.slow
def test_heterogeneity_full(tmp_path):
    run("heterogeneity.py", "--out", str(tmp_path))
    stripe = json.loads((tmp_path / "results" / "heterogeneity" / "stripe.json").read_text())
    wide = [r for r in stripe["runs"] if r["stripe_width"] >= 2]
    assert all(abs(r["s_T"] / stripe["theory_stripe"]["s_T"] - 1) < 0.03 for r in wide)


def test_fig6_theory(tmp_path):
    run("fig5_fig6_theory.py", "--out", str(tmp_path / "fig6.png"))
    assert (tmp_path / "fig6.png").stat().st_size > 10_000


def test_fig2_quick(tmp_path):
    run(
        "fig2_necking.py",
        "--length",
        "8",
        "--width",
        "4",
        "--step",
        "0.01",
        "--max-stretch",
        "2",
        "--quiet",
        "--out",
        str(tmp_path),
    )
    assert (tmp_path / "fig2_necking.png").stat().st_size > 20_000


def test_stability_quick(tmp_path):
    p = run("stability.py", "--quick", "--out", str(tmp_path))
    assert "crossing nan" in p.stdout  # the elastic branch of the box stays stable
    assert (tmp_path / "stability.png").stat().st_size > 20_000


@pytest.mark.slow
def test_stability_full(tmp_path):
    run("stability.py", "--out", str(tmp_path))


@pytest.mark.slow
def test_validation_full(tmp_path):
    run(
        "validation.py",
        "--out",
        str(tmp_path / "v"),
        "--figures",
        str(tmp_path / "fig"),
        "--doc",
        str(tmp_path / "validation.md"),
    )


@pytest.mark.slow
def test_fig8_full(tmp_path):
    run("fig8_size.py", "--out", str(tmp_path / "r"), "--figure", str(tmp_path / "f.png"))


@pytest.mark.parametrize("script", ["fig9_defect_pair.py", "fig10_disordered.py", "figS1_elastic.py"])
def test_defect_and_disorder_figures_quick(tmp_path, script):
    run(script, "--quick", "--out", str(tmp_path))
    assert any(p.suffix == ".png" and p.stat().st_size > 10_000 for p in tmp_path.rglob("*"))


def test_fig11_ensemble_quick(tmp_path):
    run(
        "fig11_ensemble.py",
        "--quick",
        "--samples",
        "3",
        "--chi-samples",
        "1",
        "--data",
        str(tmp_path / "d"),
        "--out",
        str(tmp_path / "f"),
    )
    assert any(p.suffix == ".png" for p in (tmp_path / "f").rglob("*"))


def test_ensemble_shapes_quick_stops_no_sample(tmp_path):
    """Issue #14's ensemble in small: one strip per size and shape (N / 4), none stopped."""
    p = run("ensemble_shapes.py", "--quick", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "f"))
    assert "0 of 16 samples stopped early" in p.stdout
    summary = json.loads((tmp_path / "f" / "ensemble_shapes_summary.json").read_text())
    assert summary["samples"] == 16 and summary["stopped"] == 0 and len(summary["conditions"]) == 16


def test_disorder_build_sweep_quick_fails_nothing_and_resumes(tmp_path):
    """Issue #27's sweep in small: 16 builds (N = 150, every L/W and chi, seed 3000) and their
    stretches to 1.05, none failed; run again, it reads its CSVs and computes nothing new."""
    args = (
        "disorder_build_sweep.py",
        "--sizes",
        "150",
        "--scale",
        "0.01",
        "--stretch",
        "1",
        "--max-stretch",
        "1.05",
        "--data",
        str(tmp_path),
    )
    p = run(*args)
    assert "builds: 0 of 16 failed" in p.stdout and "stretches: 0 of 16 failed" in p.stdout
    first = (tmp_path / "builds.csv").read_text()
    assert len(first.strip().splitlines()) == 17
    run(*args)
    assert (tmp_path / "builds.csv").read_text() == first


def test_flow_study_quick_converges_and_resumes(tmp_path):
    """Issue #21's study in small: a disordered 60-cell strip stretched on the flow at path_tol
    1e-2 and 1e-3 makes the same transitions between the same cells in the same order (the
    reference converged), FIRE's row is there beside them, and a rerun computes nothing new."""
    out = tmp_path / "flow.jsonl"
    p = run("flow_study.py", "--quick", "--out", str(out))
    rows = {r.split("|")[2].strip(): r for r in p.stdout.splitlines() if r.startswith("| N60")}
    assert set(rows) == {"flow 0.01", "flow 0.001", "fire"}, p.stdout
    same = rows["flow 0.01"].split("|")[8].strip()
    shared, n = (int(k) for k in same.split("/"))
    assert n > 10 and shared == n, rows["flow 0.01"]
    first = out.read_text()
    run("flow_study.py", "--quick", "--out", str(out))
    assert out.read_text() == first


def test_tensile_scale_quick_costs_elastic_and_cascade_steps_apart(tmp_path):
    """Issue #22's benchmark in small: two strips on the flow and FIRE through their first
    cascade, each size in its own process; every row has elastic steps, quiet ones (after the
    first transition) and transitions costed apart, its memory, and the fitted exponents are
    printed."""
    p = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "tensile_scale.py"), "--quick", "--solver", "flow",
         "--solver", "fire", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    rows = json.loads((tmp_path / "tensile_scale_quick.json").read_text())["rows"]
    assert [(r["solver"], r["size"]) for r in rows] == [
        ("flow", "12 x 5"), ("flow", "24 x 10"), ("fire", "12 x 5"), ("fire", "24 x 10")
    ]  # fmt: skip
    for r in rows:
        assert r["elastic_steps"] > 0 and r["elastic_ms"] > 0 and r["max_rss_mb"] > 0
        assert r["transitions"] > 0 and r["cascade_ms_per_t1"] > 0, r
        assert r["elastic_steps"] + r["quiet_steps"] + r["cascade_steps"] == 60  # 1 % steps to stretch 1.6
        assert r["quiet_steps"] == 0 or r["quiet_ms"] > 0
    assert "flow: cost per elastic step ~ N^" in p.stdout and "fire: cost per elastic step" in p.stdout


def test_rate_study_quick_approaches_the_quasi_static_test(tmp_path):
    """Issue #21's loading rate in small: on a 12 x 6 strip the bifurcation stress carries a
    viscous overstress that falls with the rate towards the quasi-static test's (measured 1.36,
    0.31, 0.070 at R = 1e-1, 1e-2, 1e-3 against 0.048), and the figure is drawn."""
    out = tmp_path / "rate.csv"
    run("rate_study.py", "--quick", "--out", str(out))
    from tissue import sweep

    rows = {r["rate"]: r for r in sweep.read_csv(out).ok}
    assert set(rows) == {None, 1e-1, 1e-2, 1e-3}
    s_t = [rows[r]["s_T"] for r in (1e-1, 1e-2, 1e-3, None)]
    assert all(a > b for a, b in zip(s_t, s_t[1:], strict=False)), s_t
    assert (tmp_path / "rate.png").stat().st_size > 10_000


@pytest.mark.slow
def test_disorder_build_sweep_256_builds_fail_none(tmp_path):
    """256 builds on untuned seeds (N = 150: 10 seeds, N = 300: 6 seeds, each L/W and chi)."""
    p = run("disorder_build_sweep.py", "--sizes", "150,300", "--scale", "0.1", "--data", str(tmp_path))
    assert "builds: 0 of 256 failed" in p.stdout


def test_ensemble_cli_resumes(tmp_path):
    """`tissue ensemble` writes one row per sample and a second call computes nothing new."""
    out = tmp_path / "e.csv"
    args = [
        sys.executable,
        "-m",
        "tissue",
        "ensemble",
        "--samples",
        "2",
        "--cells",
        "40",
        "--aspect",
        "2",
        "--step",
        "0.01",
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(out),
    ]
    subprocess.run(args, check=True, timeout=600, cwd=ROOT)
    first = out.read_text()
    assert len(first.strip().splitlines()) == 3
    subprocess.run(args, check=True, timeout=600, cwd=ROOT)
    assert out.read_text() == first


@pytest.mark.slow
@pytest.mark.parametrize(
    "script", ["fig9_defect_pair.py", "fig10_disordered.py", "fig11_ensemble.py", "figS1_elastic.py", "figS2_modes.py"]
)
def test_defect_and_disorder_figures_full(tmp_path, script):
    run(script, "--out", str(tmp_path))
