"""The width W0 of the nominal stress, decided on the elastic stage (docs/tensile.md, "Nominal
stress"): sliding-grip hexagonal strips stretched up to their first T1 (or 0.95 lambda_T of
Eq 18), the grip force over several widths compared with Eq 17, at the nominal stretch and at
the stretch measured in mid-strip (the affine fit of the cell centroids' x over the middle half
of the strip, an extensometer).

    .venv/bin/python examples/elastic_width.py                 # 15x5 20x10 30x10 60x5 60x10 60x20
    .venv/bin/python examples/elastic_width.py 120x40          # any sizes, L x W
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tissue import theory, uniaxial_stretch
from tissue.measure import centroids

KAPPA, CHI, D_T = 0.16, 3.7, 0.1
STEP = 0.005  # the elastic stage is path-independent: a coarse step suffices
SIZES = ("15x5", "20x10", "30x10", "60x5", "60x10", "60x20")


def widths(t, rows: int, w_i: float) -> dict[str, float]:
    """The candidate widths of the relaxed strip ``t``."""
    x = t.vertices
    return {
        "y-extent": float(np.ptp(x[:, 1])),
        "area / L0": float(t.areas().sum() / np.ptp(x[:, 0])),
        "rows x w_I": rows * w_i,
    }


def elastic_stage(length: float, width: float) -> dict:
    """Mean relative difference from Eq 17 of F / W for each width, at the nominal and at the
    mid-strip stretch, and the ratio of mid-strip to nominal strain."""
    lam_t = theory.lambda_T(KAPPA, CHI, D_T)
    lam_max = 1 + 0.95 * (lam_t - 1)
    snaps = tuple(np.round(1 + STEP * np.arange(1, int((lam_max - 1) / STEP) + 1), 6))
    r = uniaxial_stretch(
        length=length,
        width=width,
        kappa=KAPPA,
        chi=CHI,
        d_t=D_T,
        grip="slide",
        step=STEP,
        max_stretch=lam_max + STEP,
        snapshot_stretches=snaps,
    )
    geo = theory.stress_free_geometry(KAPPA, CHI)
    c0 = centroids(r.initial)
    ys = np.sort(c0[:, 1])
    rows = 1 + int((np.diff(ys) > 0.5 * geo["w_I"]).sum())
    mid = np.abs(c0[:, 0] - 0.5 * (c0[:, 0].min() + c0[:, 0].max())) < 0.25 * np.ptp(r.initial.vertices[:, 0])
    fit = np.column_stack([c0[mid, 0], np.ones(mid.sum())])
    lam, lam_mid, force = [], [], []
    w0 = r.summary["initial_width"]
    for snap in r.snapshots:
        i = int(np.flatnonzero(r.curve["step"] == snap["step"])[0])
        if r.curve["t1_count"][i] > 0:
            break
        lam.append(snap["stretch"])
        lam_mid.append(float(np.linalg.lstsq(fit, centroids(snap["tissue"])[mid, 0], rcond=None)[0][0]))
        force.append(r.curve["stress"][i] * w0)
    lam, lam_mid, force = map(np.asarray, (lam, lam_mid, force))
    out = {"cells": r.initial.n_cells, "strain ratio": float(np.mean((lam_mid - 1) / (lam - 1)))}
    for name, w in {**widths(r.initial, rows, geo["w_I"]), "W0": w0}.items():
        out[name] = float(np.mean(force / w / theory.elastic_stress(lam, KAPPA, CHI) - 1))
        out[name + ", mid-strip"] = float(np.mean(force / w / theory.elastic_stress(lam_mid, KAPPA, CHI) - 1))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sizes", nargs="*", default=list(SIZES), help="strips as LxW (default: %(default)s)")
    args = ap.parse_args()
    for size in args.sizes:
        length, width = map(float, size.split("x"))
        t0 = time.perf_counter()
        res = elastic_stage(length, width)
        cols = ", ".join(
            f"{k} {v:+.2%}" if k not in ("cells", "strain ratio") else f"{k} {v:.4g}" for k, v in res.items()
        )
        print(f"{size}: {cols} ({time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
