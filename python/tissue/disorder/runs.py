"""Ensembles of disordered samples through :func:`tissue.sweep.run`: one sample start to
finish (:func:`sample_run`), the ordered reference (:func:`ordered_run`), and
:func:`ensemble`."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .. import sweep, theory
from .._validate import check_keywords, check_parameter, checked_keywords, int_at_least, positive_int
from ..builders import hexagonal_strip
from ..errors import TheoryError
from ..params import DISORDER_CHI, PAPER_KAPPA
from ..tensile import CELL_KNOBS, StretchConfig, draw_cells, drawn_spreads, gauge_columns, uniaxial_stretch
from .analysis import analyse, analyse_curve
from .build import voronoi_strip
from .store import save_run

#: Parameters :func:`sample_run` understands, with their defaults.
SAMPLE_DEFAULTS: dict[str, Any] = {
    "seed": 0,
    "n_cells": 300,
    "aspect": 3.0,
    "chi": DISORDER_CHI,
    "kappa": PAPER_KAPPA,
    "lloyd": 0,
    "step": 0.001,
    "max_stretch": 3.0,
    "snapshot_every": 0.025,
    "curves": None,
    # The relaxation of every loading step (StretchConfig.solver; path_tol None: the flow's
    # default). A journal written before the solver was a parameter (FIRE then) has no solver
    # column, so its rows are not taken for a flow run's.
    "solver": StretchConfig.solver,
    "path_tol": None,
    **CELL_KNOBS,
}


def sample_run(params: Mapping[str, Any]) -> dict[str, Any]:
    """One disordered sample, start to finish, for :func:`tissue.sweep.run`: build
    :func:`voronoi_strip` from ``seed``, ``n_cells``, ``aspect``, ``lloyd`` (relaxed at
    ``kappa``, ``chi``), stretch it (:func:`tissue.uniaxial_stretch`, ``step``, up to
    ``max_stretch``, a snapshot every ``snapshot_every``), and return :func:`analyse` plus
    ``wall_seconds`` and the ordered strip's theory values ``theory_s_T``, ``theory_s_star``,
    ``theory_lambda_T``. With ``curves`` (a folder), the run's curve, events, initial tissue and
    snapshots at lambda_T, half-way to the thread and at the thread are also saved there as
    ``<key>.npz`` (:func:`save_run`) for the figures. Unknown parameters are an error.

    Mechanical disorder: ``chi_spread``, ``kappa_spread``, ``area_stiffness_spread`` and
    ``cell_seed`` (:data:`tissue.tensile.CELL_KNOBS`) give the built strip's cells their own
    parameters (:func:`tissue.tensile.draw_cells`, about ``kappa``, ``chi``) before it is
    stretched; the strip's geometry (built at the uniform ``kappa``, ``chi``) is the same for
    every draw. The row then also has ``chi_spread_drawn`` etc. Every row has the gauge's
    numbers (:func:`tissue.tensile.gauge_columns`)."""
    check_keywords("sample_run", params, SAMPLE_DEFAULTS, noun="sample parameter")
    p = {**SAMPLE_DEFAULTS, **params}
    t0 = time.perf_counter()
    t = voronoi_strip(
        int(p["n_cells"]),
        float(p["aspect"]),
        int(p["seed"]),
        int(p["lloyd"]),
        kappa=float(p["kappa"]),
        chi=float(p["chi"]),
    )
    drawn = draw_cells({k: p[k] for k in CELL_KNOBS}, t.n_cells, float(p["kappa"]), float(p["chi"]))
    if drawn:
        t.set_cell_parameters(**drawn)
    every = float(p["snapshot_every"])
    snaps = tuple(np.round(np.arange(1.0, float(p["max_stretch"]) + 1e-9, every), 6))
    r = uniaxial_stretch(
        tissue=t,
        kappa=float(p["kappa"]),
        chi=float(p["chi"]),
        step=float(p["step"]),
        max_stretch=float(p["max_stretch"]),
        snapshot_stretches=snaps,
        solver=p["solver"],
        path_tol=None if p["path_tol"] is None else float(p["path_tol"]),
    )
    if r.summary.get("interrupted"):
        raise KeyboardInterrupt("tensile test interrupted")
    row = analyse(r)
    row["wall_seconds"] = time.perf_counter() - t0
    row["steps"] = int(r.summary["steps"])
    row.update(gauge_columns(r.summary))
    row.update(drawn_spreads(drawn))
    try:
        th = theory.necking(float(p["kappa"]), float(p["chi"]))
        row.update(theory_s_T=th.s_T, theory_s_star=th.s_star, theory_lambda_T=th.lambda_T)
    except TheoryError:
        row.update(theory_s_T=math.nan, theory_s_star=math.nan, theory_lambda_T=math.nan)
    if p["curves"]:
        lam_T, thread = row["lambda_T"], row["lambda_thread"]
        end = thread if math.isfinite(thread) else row["lambda_end"]
        save_run(Path(p["curves"]) / f"{sample_key(p)}.npz", r, snapshots=(lam_T, 0.5 * (lam_T + end), end))
    return {k: v for k, v in row.items() if k not in params}


def ordered_run(params: Mapping[str, Any]) -> dict[str, Any]:
    """The ordered reference for :func:`tissue.sweep.run`: a hexagonal strip (``length``,
    ``width``, default 30 x 10) stretched with ``chi``, ``kappa``, ``step``, ``max_stretch`` and
    analysed by the same rules as the disordered samples (:func:`analyse_curve`; also
    ``steps``, and ``stopped``: why a solver or topology error ended the run, else None), so
    that ordered and disordered numbers compare like with like. The per-cell knob
    (:data:`tissue.tensile.CELL_KNOBS`) gives the strip's cells their own parameters before it
    is relaxed, as :func:`tissue.tensile.stretch_run` does."""
    known = {
        "length": 30.0,
        "width": 10.0,
        "chi": DISORDER_CHI,
        "kappa": PAPER_KAPPA,
        "step": 0.001,
        "max_stretch": 3.0,
        **CELL_KNOBS,
    }
    check_keywords("ordered_run", params, known, noun="ordered-run parameter")
    p = {**known, **params}
    t0 = time.perf_counter()
    StretchConfig(length=float(p["length"]), width=float(p["width"]), kappa=float(p["kappa"])).validate()
    n_cells = hexagonal_strip(float(p["length"]), float(p["width"])).n_cells
    drawn = draw_cells({k: p[k] for k in CELL_KNOBS}, n_cells, float(p["kappa"]), float(p["chi"]))
    r = uniaxial_stretch(
        cell_parameters=drawn or None,
        length=float(p["length"]),
        width=float(p["width"]),
        chi=float(p["chi"]),
        kappa=float(p["kappa"]),
        step=float(p["step"]),
        max_stretch=float(p["max_stretch"]),
        snapshot_stretches=(1.0,),
    )
    row: dict[str, Any] = analyse_curve(r)
    row["wall_seconds"] = time.perf_counter() - t0
    row["steps"] = int(r.summary["steps"])
    row["stopped"] = r.summary.get("stopped")
    row.update(gauge_columns(r.summary))
    row.update(drawn_spreads(drawn))
    return {k: v for k, v in row.items() if k not in params}


def sample_key(p: Mapping[str, Any]) -> str:
    """File stem for a sample's saved curve: n<N>_a<aspect>_chi<chi>_s<seed>."""
    p = {**SAMPLE_DEFAULTS, **p}
    return f"n{int(p['n_cells'])}_a{float(p['aspect']):g}_chi{float(p['chi']):g}_k{float(p['kappa']):g}_l{int(p['lloyd'])}_s{int(p['seed'])}"


@checked_keywords
def ensemble(
    n_samples: int,
    n_cells: int = 300,
    aspect: float = 3.0,
    chi: float = DISORDER_CHI,
    kappa: float = PAPER_KAPPA,
    *,
    lloyd: int = 0,
    step: float = 0.001,
    max_stretch: float = 3.0,
    solver: str = StretchConfig.solver,
    path_tol: float | None = None,
    first_seed: int = 0,
    seeds: Iterable[int] | None = None,
    curves: str | os.PathLike | None = None,
    out: str | os.PathLike | None = None,
    resume: bool = True,
    workers: int | None = None,
    executor: Any = None,
    progress: bool = True,
) -> Any:
    """Stretch ``n_samples`` disordered strips (seeds ``first_seed`` ... or ``seeds``) through
    :func:`tissue.sweep.run` with :func:`sample_run`; returns its :class:`~tissue.sweep.SweepTable`
    (one row per sample: the parameters, n_defects, lambda_T, s_T, s_star, lambda_thread,
    failure_stretch, mode, n_necks, neck positions, wall_seconds, ...), each stretched with
    ``solver`` (default the flow, the reference path; docs/flow.md). ``out`` (a CSV) journals
    finished samples, and ``resume`` skips them when run again; ``curves`` keeps every sample's
    curve for the figures."""
    if seeds is None:
        positive_int("n_samples", n_samples)
        int_at_least("first_seed", first_seed, 0)
        seeds = range(int(first_seed), int(first_seed) + int(n_samples))
    seeds = [int_at_least("seed", s, 0) for s in seeds]
    # Every argument checked before any sample runs: a bad one would fail every sample alike.
    int_at_least("n_cells", n_cells, 2)
    int_at_least("lloyd", lloyd, 0)
    check_parameter("aspect", aspect, positive=True, allow_zero=False)
    StretchConfig(kappa=kappa, chi=chi, step=step, max_stretch=max_stretch, solver=solver, path_tol=path_tol).validate()
    # The solver is part of every sample's identity (and of the journal's key); path_tol only
    # when given, so that a default run's key does not change with the core's default.
    solving = {"solver": solver} if path_tol is None else {"solver": solver, "path_tol": float(path_tol)}
    params = sweep.grid(
        **solving,
        seed=list(seeds),
        n_cells=int(n_cells),
        aspect=float(aspect),
        chi=float(chi),
        kappa=float(kappa),
        lloyd=int(lloyd),
        step=float(step),
        max_stretch=float(max_stretch),
    )
    if curves is not None:
        for p in params:
            p["curves"] = str(curves)
    return sweep.run(
        sample_run,
        params,
        executor=executor,
        workers=workers,
        progress=progress,
        out=out,
        resume=resume,
        key=_key_without_curves,
    )


def _key_without_curves(p: Mapping[str, Any]) -> str:
    return sweep.default_key({k: v for k, v in p.items() if k != "curves"})
