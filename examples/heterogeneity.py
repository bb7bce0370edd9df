"""Heterogeneous tissues and shaped specimens (issue #23, docs/heterogeneity.md): the dog-bone's
gauge against Eq (18) beside the plain strip's, and a soft stripe (a band of cells with a larger
chi) across a strip against the stripe's own Eq (18).

    .venv/bin/python examples/heterogeneity.py            # 30 x 10 gauges, ~10 min on 2 cores
    .venv/bin/python examples/heterogeneity.py --quick    # 12 x 5 gauges, one of each, seconds

Also a notched strip of several notch depths (the stress at bifurcation against the depth), a
stiff inclusion, and notched strips (and the inclusion) stretched to rupture (where it starts).

Writes figures/heterogeneity_{dogbone,stripe,notch}.png and
results/heterogeneity/*.json (the numbers docs/heterogeneity.md quotes).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import tissue
from tissue import theory

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT  # figures/ and results/heterogeneity/ go under it (--out)


def run(t: tissue.Tissue | None, step: float, max_stretch: float, **kw) -> tissue.StretchResult:
    return tissue.uniaxial_stretch(tissue=t, step=step, max_stretch=max_stretch, snapshot_stretches=(), **kw)


def gauge_numbers(r: tissue.StretchResult) -> dict:
    g = r.summary["gauge"]
    keys = ("lambda_T", "s_T", "first_t1_x", "first_t1_in_gauge", "x", "width0", "relative_difference")
    return {
        "nominal_lambda_T": r.summary["lambda_T"],
        "nominal_s_T": r.summary["s_T"],
        **{f"gauge_{k}": g[k] for k in keys},
    }


def dogbone_study(quick: bool) -> dict:
    """The plain strip and dog-bones of several fillet lengths and shoulder widths."""
    if quick:
        gl, gw, step, lam = 12.0, 5.0, 0.01, 1.7
        shapes = [dict(shoulder_width=10.0, fillet_length=4.0)]
        strip = dict(length=gl, width=gw)
    else:
        gl, gw, step, lam = 30.0, 10.0, 0.002, 1.62
        shapes = [
            dict(shoulder_width=20.0, fillet_length=5.0),
            dict(shoulder_width=20.0, fillet_length=10.0),
            dict(shoulder_width=15.0, fillet_length=10.0),
        ]
        strip = dict(length=gl, width=gw)
    out: dict = {"theory": theory.necking(0.16, 3.7, 0.1).as_dict(), "runs": []}
    curves = []
    r = run(None, step, lam, **strip)
    out["runs"].append({"specimen": "strip", **strip, **gauge_numbers(r)})
    curves.append(("strip", r))
    for shape in shapes:
        t = tissue.hexagonal_dogbone(gauge_length=gl, gauge_width=gw, shoulder_length=0.3 * gl, **shape)
        r = run(t, step, 1.0 + 0.7 * (lam - 1.0))
        out["runs"].append({"specimen": "dogbone", **shape, **gauge_numbers(r), "n_cells": t.n_cells})
        curves.append((f"dog-bone W_s {shape['shoulder_width']:g}, fillet {shape['fillet_length']:g}", r))
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for label, r in curves:
        g = r.summary["gauge"]
        ax.plot(r.curve["gauge_stretch"], g["curve_stress"], label=label)
    th = out["theory"]
    ax.plot([th["lambda_T"]], [th["s_T"]], "k*", ms=12, label="Eq (18): (lambda_T, s_T)")
    ax.set_xlabel("gauge stretch (between the gauge marks)")
    ax.set_ylabel("stress on the gauge's width, F / W_gauge (K_A A0)")
    ax.legend(fontsize=8)
    _save(fig, "heterogeneity_dogbone.png")
    return out


def stripe_study(quick: bool) -> dict:
    """A band of cells with chi_s > chi across the middle of a strip, of several widths."""
    length, width, step, lam = (12.0, 5.0, 0.01, 1.7) if quick else (30.0, 10.0, 0.002, 1.62)
    # A larger chi is softer (lower line tension); above chi* = 3.722 the lattice has no elastic
    # branch, so the matrix is the stiffer 3.6 and the stripe the paper's 3.7.
    chi, chi_s = 3.6, 3.7
    widths = (3.0,) if quick else (1.0, 2.0, 4.0, 8.0)
    out: dict = {
        "chi": chi,
        "chi_stripe": chi_s,
        "theory_matrix": theory.necking(0.16, chi, 0.1).as_dict(),
        "theory_stripe": theory.necking(0.16, chi_s, 0.1).as_dict(),
        "runs": [],
    }
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for w in widths:
        t = tissue.hexagonal_strip(length, width)
        x = t.centroids()[:, 0]
        stripe = np.abs(x - 0.5 * (x.min() + x.max())) < 0.5 * w * math.sqrt(2 / math.sqrt(3))
        t.set_cell_parameters(chi=np.where(stripe, chi_s, chi))
        r = run(t, step, lam, chi=chi)
        first_cells = tissue.tensile.first_t1_cells(r.events)
        out["runs"].append(
            {
                "stripe_width": w,
                "stripe_cells": int(stripe.sum()),
                "lambda_T": r.summary["lambda_T"],
                "s_T": r.summary["s_T"],
                "first_t1_in_stripe": bool(stripe[first_cells].any()) if len(first_cells) else None,
                "first_t1_x": float(x[first_cells].mean()) if len(first_cells) else math.nan,
                "series_theory": series_prediction(float(stripe.mean()), chi, chi_s),
            }
        )
        ax.plot(r.curve["stretch"], r.curve["stress"], label=f"stripe {w:g} cells wide ({int(stripe.sum())} cells)")
    for key, ls in (("theory_matrix", "k*"), ("theory_stripe", "r*")):
        th = out[key]
        ax.plot([th["lambda_T"]], [th["s_T"]], ls, ms=12, label=f"Eq (18), chi = {th['chi']:g}")
    ax.set_xlabel("stretch")
    ax.set_ylabel("nominal stress s (K_A A0)")
    ax.legend(fontsize=8)
    _save(fig, "heterogeneity_stripe.png")
    return out


def notch_study(quick: bool) -> dict:
    """A V notch in the upper edge of a strip, of several depths: where the first T1 is and the
    stress at bifurcation against the depth (a notch-sensitivity curve)."""
    length, width, step, lam = (12.0, 5.0, 0.01, 1.7) if quick else (20.0, 8.0, 0.003, 1.62)
    depths = (2.0,) if quick else (0.0, 1.0, 2.0, 3.0)
    out: dict = {"theory": theory.necking(0.16, 3.7, 0.1).as_dict(), "runs": []}
    for depth in depths:
        t = tissue.notched_strip(length=length, width=width, depth=depth, notch_width=max(2.0, 1.5 * depth))
        r = run(t, step, lam)
        g = gauge_numbers(r)
        out["runs"].append(
            {
                "depth": depth,
                "n_cells": t.n_cells,
                "notch_x": t.provenance["specimen"]["notch_x"],
                "s_T": r.summary["s_T"],
                "lambda_T": r.summary["lambda_T"],
                "first_t1_x": g["gauge_first_t1_x"],
            }
        )
    fig = Figure(figsize=(5, 3.8))
    ax = fig.subplots()
    d = [row["depth"] / width for row in out["runs"]]
    ax.plot(d, [row["s_T"] for row in out["runs"]], "o-", label="simulation")
    ax.axhline(out["theory"]["s_T"], color="k", ls="--", label="Eq (18)")
    ax.set_xlabel("notch depth / strip width")
    ax.set_ylabel("s_T, nominal (K_A A0)")
    ax.legend(fontsize=8)
    _save(fig, "heterogeneity_notch.png")
    return out


def inclusion_study(quick: bool) -> dict:
    """A stiff disc (k = 5, kappa = 0.5 against 1 and 0.16) at the middle of a strip: where the
    first T1s happen (relative to the disc) and the stress at bifurcation."""
    length, width, step, lam = (12.0, 5.0, 0.01, 1.7) if quick else (30.0, 10.0, 0.002, 1.62)
    radii = (1.5,) if quick else (1.5, 3.0)
    out: dict = {"theory": theory.necking(0.16, 3.7, 0.1).as_dict(), "runs": []}
    for radius in radii:
        t = tissue.hexagonal_strip(length, width)
        c = t.centroids()
        mid = 0.5 * (c.min(axis=0) + c.max(axis=0))
        disc = np.hypot(*(c - mid).T) < radius
        t.set_cell_parameters(area_stiffness=np.where(disc, 5.0, 1.0), kappa=np.where(disc, 0.5, 0.16))
        r = run(t, step, lam)
        cells = tissue.tensile.first_t1_cells(r.events)
        dist = float(np.hypot(*(c[cells] - mid).T).min()) if len(cells) else math.nan
        out["runs"].append(
            {
                "radius": radius,
                "disc_cells": int(disc.sum()),
                "s_T": r.summary["s_T"],
                "lambda_T": r.summary["lambda_T"],
                "first_t1_nearest_distance_to_centre": dist,
                "first_t1_x": r.summary["gauge"]["first_t1_x"],
            }
        )
    return out


def rupture_study(quick: bool, kinds: tuple[str, ...] = ("notch", "inclusion", "strip")) -> dict:
    """Notched strips (to stretch 3.2), the stiff inclusion and the plain strip it is cut
    into (to 4) stretched to rupture:
    where the rupture starts (the material x of the cells of the first and the last junction
    to separate) against the notch and the neck (the narrowest section just after the
    bifurcation), and the failure stretch."""
    if quick:
        step = 0.01
        cases = [dict(kind="notch", length=12.0, width=5.0, depth=2.0, max_stretch=3.0)]
    else:
        step = 0.003
        cases = [dict(kind="notch", length=20.0, width=8.0, depth=d, max_stretch=3.2) for d in (0.0, 2.0, 3.0)]
        cases.append(dict(kind="inclusion", length=30.0, width=10.0, radius=3.0, max_stretch=4.0))
        cases.append(dict(kind="strip", length=30.0, width=10.0, max_stretch=4.0))
    out: dict = {"runs": []}
    for case in (c for c in cases if c["kind"] in kinds):
        lam = case["max_stretch"]
        snaps = tuple(np.round(np.arange(1.0, lam + 1e-9, 0.05), 6))
        if case["kind"] == "notch":
            d = case["depth"]
            t = tissue.notched_strip(length=case["length"], width=case["width"], depth=d, notch_width=max(2.0, 1.5 * d))
            site = t.provenance["specimen"]["notch_x"]
        elif case["kind"] == "strip":
            t = tissue.hexagonal_strip(case["length"], case["width"])
            c = t.centroids()
            site = float(0.5 * (c[:, 0].min() + c[:, 0].max()))
        else:
            t = tissue.hexagonal_strip(case["length"], case["width"])
            c = t.centroids()
            mid = 0.5 * (c.min(axis=0) + c.max(axis=0))
            disc = np.hypot(*(c - mid).T) < case["radius"]
            t.set_cell_parameters(area_stiffness=np.where(disc, 5.0, 1.0), kappa=np.where(disc, 0.5, 0.16))
            site = float(mid[0])
        r = tissue.uniaxial_stretch(tissue=t, step=step, max_stretch=lam, snapshot_stretches=snaps)
        x0 = r.initial.centroids()[:, 0]
        ev = r.events
        rup = np.flatnonzero(np.asarray(ev["kind"]) == "rupture")
        neck = tissue.disorder.neck_position(r, site=site)
        out["runs"].append(
            {
                **case,
                "n_cells": t.n_cells,
                "site_x": site,
                "x_span": [float(x0.min()), float(x0.max())],
                "ruptured": bool(r.summary["ruptured"]),
                "failure_stretch": float(r.summary["failure_stretch"]),
                "s_T": r.summary["s_T"],
                "lambda_T": r.summary["lambda_T"],
                "ruptures": len(rup),
                "first_rupture_stretch": float(ev["stretch"][rup[0]]) if len(rup) else math.nan,
                "first_rupture_x": _junction_x(ev, x0, rup[0]) if len(rup) else math.nan,
                "last_rupture_x": _junction_x(ev, x0, rup[-1]) if len(rup) else math.nan,
                **neck,
            }
        )
    return out


def fillet_study(quick: bool) -> dict:
    """Dog-bones with longer fillets (the staircase hypothesis: the fillet cut from the lattice
    is a staircase of one-row steps, each re-entrant corner a small notch): the gauge's s_T and
    lambda_T, where the first T1s are, and where the shortest edges are in the last snapshot
    before them (a T1 fires when an edge reaches d_T, so the shortest edge shows the trigger).
    Each run is stopped 10 loading steps after its first T1s."""
    if quick:
        gl, gw, ws, step, lam = 12.0, 5.0, 10.0, 0.01, 1.7
        fillets = (8.0,)
    else:
        gl, gw, ws, step, lam = 30.0, 10.0, 20.0, 0.002, 1.6
        fillets = (10.0, 20.0, 30.0)
    out: dict = {"theory": theory.necking(0.16, 3.7, 0.1).as_dict(), "runs": []}
    for fillet in fillets:
        t = tissue.hexagonal_dogbone(
            gauge_length=gl, gauge_width=gw, shoulder_width=ws, shoulder_length=0.3 * gl, fillet_length=fillet
        )
        first: list[int] = []

        def stop_after_first_t1(rec: dict, first=first) -> None:
            if rec["t1_count"] > 0 and not first:
                first.append(int(rec["step"]))
            if first and rec["step"] >= first[0] + 10:
                raise KeyboardInterrupt

        snaps = tuple(np.round(np.arange(1.1, lam + 1e-9, 0.01 if not quick else 0.02), 6))
        try:
            r = tissue.uniaxial_stretch(
                tissue=t, step=step, max_stretch=lam, snapshot_stretches=snaps, progress=stop_after_first_t1
            )
        except tissue.errors.RunInterrupted as exc:
            r = exc.result
        x0 = r.initial.centroids()[:, 0]
        y0 = r.initial.centroids()[:, 1]
        g = r.summary["gauge"]
        row = {"fillet_length": fillet, "shoulder_width": ws, "n_cells": t.n_cells, **gauge_numbers(r)}
        row["first_t1_step"] = first[0] if first else None
        before = [sn for sn in r.snapshots if first and sn["step"] < first[0]]
        if before:
            sn = before[-1]
            lengths = sn["tissue"].edge_lengths()
            ec = sn["tissue"].edge_cells()
            inner = (ec >= 0).all(axis=1)  # edges between two cells (a boundary edge cannot T1 in the bulk)
            ex = np.where(ec >= 0, x0[np.clip(ec, 0, None)], np.nan)
            ey = np.where(ec >= 0, y0[np.clip(ec, 0, None)], np.nan)
            mx, my = np.nanmean(ex, axis=1), np.nanmean(ey, axis=1)
            order = np.argsort(lengths)
            mid = 0.5 * (g["x"][0] + g["x"][1])
            centre = np.abs(mx - mid) < 0.25 * (g["x"][1] - g["x"][0])
            row.update(
                snapshot_stretch=float(sn["stretch"]),
                shortest_edges=[
                    {"length": float(lengths[i]), "x": float(mx[i]), "y": float(my[i]), "inner": bool(inner[i])}
                    for i in order[:8]
                ],
                shortest_in_gauge_centre=float(lengths[centre].min()),
                shortest_inner_in_gauge_centre=float(lengths[centre & inner].min()),
            )
        out["runs"].append(row)
    return out


def _junction_x(ev: dict, x0: np.ndarray, i: int) -> float:
    """The mean material x of the cells of event i."""
    cells = [int(ev[f"cell_{k}"][i]) for k in range(1, 5) if ev[f"cell_{k}"][i] >= 0]
    return float(x0[cells].mean()) if cells else math.nan


def series_prediction(f: float, chi_m: float, chi_s: float, kappa: float = 0.16) -> dict:
    """The homogeneous theory of two phases in series (a fraction f of the cells with chi_s, the
    rest chi_m), each on its own Eq (17) at the same force: the strip bifurcates when the phase
    with the lower peak reaches its s_T (Eq 18); the nominal stretch then is the phases' stretches
    averaged by their initial lengths, the other phase on its elastic branch at that stress."""
    th = {c: theory.necking(kappa, c, 0.1) for c in (chi_m, chi_s)}
    weak = min(th, key=lambda c: th[c].s_T)
    other = chi_m if weak == chi_s else chi_s
    s_t = th[weak].s_T
    lam = np.linspace(1.0, th[other].lambda_T, 4001)
    s_other = theory.elastic_stress(lam, kappa, other)
    lam_other = float(np.interp(s_t, s_other, lam))
    f_weak = f if weak == chi_s else 1.0 - f
    return {
        "s_T": float(s_t),
        "weak_phase_chi": weak,
        "lambda_T_weak": float(th[weak].lambda_T),
        "lambda_other": lam_other,
        "nominal_lambda_T": float(f_weak * th[weak].lambda_T + (1 - f_weak) * lam_other),
    }


def _save(fig: Figure, name: str) -> None:
    (OUT / "figures").mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(OUT / "figures" / name, dpi=120)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small specimens, a minute")
    p.add_argument(
        "--only",
        choices=("dogbone", "stripe", "notch", "inclusion", "rupture", "rupture-inclusion", "rupture-strip", "fillet"),
        default=None,
    )
    p.add_argument("--out", type=Path, default=ROOT, help="folder for figures/ and results/heterogeneity/")
    args = p.parse_args()
    global OUT
    OUT = args.out
    res = OUT / "results" / "heterogeneity"
    res.mkdir(parents=True, exist_ok=True)
    tag = "-quick" if args.quick else ""
    if args.only in (None, "dogbone"):
        (res / f"dogbone{tag}.json").write_text(json.dumps(dogbone_study(args.quick), indent=1, default=float))
    if args.only in (None, "stripe"):
        (res / f"stripe{tag}.json").write_text(json.dumps(stripe_study(args.quick), indent=1, default=float))
    if args.only in (None, "notch"):
        (res / f"notch{tag}.json").write_text(json.dumps(notch_study(args.quick), indent=1, default=float))
    if args.only in (None, "inclusion"):
        (res / f"inclusion{tag}.json").write_text(json.dumps(inclusion_study(args.quick), indent=1, default=float))
    if args.only in (None, "rupture"):
        (res / f"rupture{tag}.json").write_text(json.dumps(rupture_study(args.quick), indent=1, default=float))
    if args.only in ("rupture-inclusion", "rupture-strip"):  # one run of the rupture study alone
        out = rupture_study(args.quick, kinds=(args.only.split("-")[1],))
        (res / f"{args.only}{tag}.json").write_text(json.dumps(out, indent=1, default=float))
    if args.only in (None, "fillet"):
        (res / f"fillet{tag}.json").write_text(json.dumps(fillet_study(args.quick), indent=1, default=float))


if __name__ == "__main__":
    main()
