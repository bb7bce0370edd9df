"""Which path does a tensile test follow after its first T1 cascade? (docs/flow.md)

Runs tensile tests of the default strip and of disordered Voronoi strips with the overdamped
flow (``solver="flow"``) at falling ``path_tol`` and halved loading steps, and with FIRE,
Newton, L-BFGS and forward Euler beside it, and reports for each run the failure stretch, the
failure mode, s_T, lambda_T, s_*, lambda_N and the first 100 transitions (kind, cells). Runs
are journalled one JSON line each in ``--out`` (default results/flow_study.jsonl): re-running
the same command skips what is done.

    python examples/flow_study.py                       # the study (hours on 2 cores)
    python examples/flow_study.py --quick               # two small strips, a few settings
    python examples/flow_study.py --report              # the tables from the journal
    python examples/flow_study.py --spread              # perturbed starts (relaxed away: see --spread-at-t1)
    python examples/flow_study.py --spread-at-t1 10     # what is chaotic: perturbed at the first cascade
    python examples/flow_study.py --ensemble 100        # the default's mode against the reference's
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

import tissue
from tissue.disorder import voronoi_strip
from tissue.disorder.analysis import analyse_curve

#: The transitions compared between runs.
N_EVENTS = 100

#: Samples: the paper's default strip and disordered strips (N, L/W, seed at chi 3.5) on seeds
#: no other study uses.
DEFAULT = {"name": "default"}
DISORDERED = [
    {"name": f"N{n}_a{a:g}_s{s}", "n_cells": n, "aspect": a, "seed": s}
    for n, a in ((150, 3.0), (150, 1.0), (300, 2.0), (300, 4.0))
    for s in range(9000, 9005)
]

#: Settings: (label, uniaxial_stretch keywords).
FLOW_TOLS = (1e-2, 1e-3, 1e-4, 1e-5)
#: In the order they are run: every sample gets a setting before the next setting starts, so
#: an interrupted study has whole columns (the finest flow, the slowest, last).
SETTINGS: list[tuple[str, dict[str, Any]]] = [
    ("flow 0.01", {"solver": "flow", "path_tol": 1e-2}),
    ("flow 0.001", {"solver": "flow", "path_tol": 1e-3}),
    ("fire", {"solver": "fire", "tol": 1e-7}),
    ("newton", {"solver": "newton", "tol": 1e-7}),
    ("lbfgs", {"solver": "lbfgs", "tol": 1e-7}),
    ("flow 1e-3 half step", {"solver": "flow", "path_tol": 1e-3, "half_step": True}),
    ("flow 0.0001", {"solver": "flow", "path_tol": 1e-4}),
    ("flow 1e-05", {"solver": "flow", "path_tol": 1e-5}),
]
#: A quarter step where halving it moved the failure (docs/flow.md, "The loading step halved"):
#: (label, keywords, the samples it runs on).
QUARTER_STEP = ("flow 1e-3 quarter step", {"solver": "flow", "path_tol": 1e-3, "step_factor": 0.25}, ("N300_a4_s9002",))


#: What is chaotic: every vertex of the built strip moved by a uniform random vector of this
#: size (sqrt(A0)), :data:`N_PERTURBED` times each, on the reference path.
PERTURBATIONS = (1e-9, 1e-6)
#: At the first cascade, perturbations at the scale of the path's own error (path_tol 1e-3):
#: 1e-6 moves nothing there (docs/flow.md, "The spread").
CASCADE_PERTURBATIONS = (1e-6, 1e-4, 1e-3)
N_PERTURBED = 20
#: The samples whose failure stretch moved between path_tol 1e-3 and 1e-4 first (is that
#: chaos?), then the default strip and two whose answers converged.
SPREAD_SAMPLES = [DISORDERED[19], DISORDERED[17], DEFAULT, DISORDERED[0], DISORDERED[5]]
#: The spread is measured on the reference path (session 7's first pass ran flow 0.01; its rows
#: stay in the journal under their own label).
SPREAD_SETTING = ("flow 0.001", {"solver": "flow", "path_tol": 1e-3})


#: The mode ensemble: does the default (flow 1e-3) fail in the reference's (flow 1e-4) mode?
#: Disordered strips N 150, L/W 3 on seeds no other study uses, with FIRE and the immediate
#: T1 rule (docs/flow.md, "When a T1 happens") beside them.
ENSEMBLE_SEEDS = range(9100, 9200)
ENSEMBLE_SETTINGS = [
    ("flow 0.001", {"solver": "flow", "path_tol": 1e-3}),
    ("flow 0.0001", {"solver": "flow", "path_tol": 1e-4}),
    ("fire", {"solver": "fire", "tol": 1e-7}),
    # The measured alternative T1 rule: an edge transformed as it reaches d_T along the flow.
    ("flow 0.001, T1 on the path", {"solver": "flow", "path_tol": 1e-3, "t1_rule": "immediate"}),
    # Looser than the default (session 15): is there a cheaper setting with the reference's
    # answers? (No: s_T moves by more than 1 % on 2 strips at 2e-3, docs/flow.md.)
    ("flow 0.002", {"solver": "flow", "path_tol": 2e-3}),
    ("flow 0.003", {"solver": "flow", "path_tol": 3e-3}),
]


def ensemble_samples(n: int) -> list[dict[str, Any]]:
    return [{"name": f"N150_a3_s{s}", "n_cells": 150, "aspect": 3.0, "seed": s} for s in ENSEMBLE_SEEDS[:n]]


def ensemble_report(path: Path) -> str:
    """Markdown: each setting's failure mode and stretch against the reference's, per sample."""
    rows = journal(path)
    names = sorted({s for s, _ in rows})
    ref_label = "flow 0.0001"
    lines = [
        "| setting | samples | mode equal | failure equal (+-0.005) | s_T within 1 % | stopped early |",
        "|---|---|---|---|---|---|",
    ]
    for label, _ in ENSEMBLE_SETTINGS:
        if label == ref_label:
            continue
        pairs = [
            (rows[(n, label)], rows[(n, ref_label)])
            for n in names
            if (n, label) in rows
            and (n, ref_label) in rows
            and "error" not in rows[(n, label)]
            and "error" not in rows[(n, ref_label)]
        ]
        if not pairs:
            continue
        mode = sum(a["mode"] == b["mode"] for a, b in pairs)
        fail = sum(
            (math.isnan(a["failure_stretch"]) and math.isnan(b["failure_stretch"]))
            or abs(a["failure_stretch"] - b["failure_stretch"]) <= 0.005
            for a, b in pairs
        )
        s_t = sum(abs(a["s_T"] / b["s_T"] - 1) <= 0.01 for a, b in pairs)
        stopped = sum(bool(a.get("stopped")) for a, _ in pairs)
        n = len(pairs)
        lines.append(f"| {label} | {n} | {mode}/{n} | {fail}/{n} | {s_t}/{n} | {stopped}/{n} |")
    return "\n".join(lines)


def build(sample: dict[str, Any]) -> tuple[tissue.Tissue | None, dict[str, Any]]:
    """The sample's tissue (None: the default strip, unless perturbed) and its stretch
    parameters; ``sample["perturb"] = (size, seed)`` moves every vertex by up to ``size``."""
    if sample["name"].startswith("default"):
        t, params = (tissue.hexagonal_strip(30.0, 10.0) if "perturb" in sample else None), {}
    else:
        t = voronoi_strip(sample["n_cells"], sample["aspect"], sample["seed"], 0, kappa=0.16, chi=3.5)
        params = {"chi": 3.5, "max_stretch": 3.0}
    if "perturb" in sample and t is not None:
        size, seed = sample["perturb"]
        rng = np.random.default_rng(seed)
        t.vertices = t.vertices + rng.uniform(-size, size, size=t.vertices.shape)
    return t, params


def run_one(sample: dict[str, Any], setting: dict[str, Any]) -> dict[str, Any]:
    """One tensile test of ``sample`` with ``setting``; the numbers the study compares."""
    t, params = build(sample)
    kw = dict(setting)
    if "perturb_at" in sample:  # a perturbation at the bifurcation (StretchConfig.perturb_at)
        kw.update(perturb_at=sample["perturb_at"], perturb_size=sample["perturb_size"], perturb_seed=sample["seed_k"])
    step = 0.001 * kw.pop("step_factor", 0.5 if kw.pop("half_step", False) else 1.0)
    t0 = time.perf_counter()
    r = tissue.uniaxial_stretch(tissue=t, step=step, **params, **kw)
    wall = time.perf_counter() - t0
    s, a = r.summary, analyse_curve(r)
    ev = r.events
    n = min(N_EVENTS, len(ev["kind"]))
    cells = np.stack([ev[f"cell_{i}"][:n] for i in range(1, 5)], axis=1) if n else np.zeros((0, 4), int)
    events = [[str(ev["kind"][i]), *sorted(int(c) for c in cells[i])] for i in range(n)]
    return {
        "failure_stretch": float(s.get("failure_stretch", math.nan)) if s.get("ruptured") else math.nan,
        "mode": a["mode"],
        # The bifurcation as the disorder analysis finds it (the load drop, docs/disorder.md):
        # the tensile summary's lambda_T is the first T1, which a disordered strip makes early.
        "lambda_T": float(a["lambda_T"]),
        "s_T": float(a["s_T"]),
        "s_star": float(a["s_star"]),
        "lambda_T_first_t1": float(s["lambda_T"]),
        "lambda_N": float(s["lambda_N"]),
        "lambda_end": a["lambda_end"],
        "stopped": s.get("stopped"),
        "events": events,
        "n_events": int(len(ev["kind"])),
        "wall_seconds": wall,
        "steps": int(s["steps"]),
        # Solver iterations over the run (flow steps for the flow): the cost without the load.
        "iterations": int(np.sum(r.curve["iterations"])),
    }


def journal(path: Path) -> dict[tuple[str, str], dict[str, Any]]:
    done: dict[tuple[str, str], dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            row = json.loads(line)
            done[(row["sample"], row["setting"])] = row
    return done


def study(
    samples: Iterable[dict[str, Any]],
    settings: list[tuple[str, dict[str, Any]]],
    out: Path,
    by_sample: bool = False,
) -> None:
    """Each sample under each setting, journaled to ``out`` (resumable). Setting by setting, or
    ``by_sample`` (an ensemble: every finished sample is a complete comparison)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    done = journal(out)
    samples = list(samples)
    if by_sample:
        order = [(label, setting, sample) for sample in samples for label, setting in settings]
    else:
        order = [(label, setting, sample) for label, setting in settings for sample in samples]
    for label, setting, sample in order:
        if (sample["name"], label) in done:
            continue
        try:
            row = run_one(sample, setting)
        except tissue.TissueError as e:  # a build or run that cannot finish is a finding too
            row = {"error": f"{type(e).__name__}: {e}"}
        row.update(sample=sample["name"], setting=label)
        with out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(
            f"{sample['name']:>16} {label:>20}: failure {row.get('failure_stretch', math.nan):.3f} "
            f"{row.get('mode', '-'):>12} s_T {row.get('s_T', math.nan):.4f} "
            f"({row.get('wall_seconds', math.nan):.0f} s)",
            flush=True,
        )


def same_events(a: list, b: list) -> int:
    """How many of the first transitions two runs share, in order."""
    k = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        k += 1
    return k


def report(path: Path) -> str:
    """Markdown tables: each run against the finest flow of its sample (its reference)."""
    rows = journal(path)
    samples = sorted({s for s, _ in rows}, key=lambda s: (s != "default", s))
    labels = [label for label, *_ in [*SETTINGS, QUARTER_STEP] if any(k[1] == label for k in rows)]
    lines = [
        "| sample | setting | failure | mode | s_T | s_* | lambda_N | same events | wall s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in samples:
        ref = next((rows[(s, f"flow {p:g}")] for p in sorted(FLOW_TOLS) if (s, f"flow {p:g}") in rows), None)
        for label in labels:
            r = rows.get((s, label))
            if r is None:
                continue
            if "error" in r:
                lines.append(f"| {s} | {label} | {r['error'][:60]} | | | | | | |")
                continue
            same = same_events(r["events"], ref["events"]) if ref and "events" in ref else -1
            lines.append(
                f"| {s} | {label} | {r['failure_stretch']:.3f} | {r['mode']} | {r['s_T']:.4f} | "
                f"{r['s_star']:.4f} | {r['lambda_N']:.3f} | {same}/{min(N_EVENTS, r['n_events'])} | "
                f"{r['wall_seconds']:.0f} |"
            )
    return "\n".join(lines)


def spread_report(path: Path) -> str:
    """Markdown: per sample and perturbation size, the distribution of each answer."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for (name, setting), row in journal(path).items():
        base, rest = name.split("+")
        groups.setdefault((base, setting, rest.split("#")[0]), []).append(row)
    lines = [
        "| sample | setting | perturbation | runs | failure: median [min, max] (sd) | modes | s_T [min, max] | "
        "lambda_T [min, max] | s_* [min, max] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def span(rows: list[dict[str, Any]], key: str, fmt: str = ".4f") -> str:
        v = np.array([r[key] for r in rows if key in r], float)
        v = v[np.isfinite(v)]
        return f"[{v.min():{fmt}}, {v.max():{fmt}}]" if len(v) else "-"

    for (base, setting, size), rows in sorted(groups.items()):
        ok = [r for r in rows if "error" not in r]
        fail = np.array([r["failure_stretch"] for r in ok], float)
        fail = fail[np.isfinite(fail)]
        modes: dict[str, int] = {}
        for r in ok:
            modes[r["mode"]] = modes.get(r["mode"], 0) + 1
        f = (
            f"{np.median(fail):.3f} [{fail.min():.3f}, {fail.max():.3f}] ({fail.std():.3f})"
            if len(fail)
            else "not reached"
        )
        lines.append(
            f"| {base} | {setting} | {size} | {len(ok)}/{len(rows)} | {f} | "
            f"{', '.join(f'{k} {v}' for k, v in sorted(modes.items()))} | {span(ok, 's_T')} | "
            f"{span(ok, 'lambda_T', '.3f')} | {span(ok, 's_star')} |"
        )
    return "\n".join(lines)


def spread_at(where: str, n: int, out: Path, n_samples: int | None) -> None:
    """``n`` perturbations per size of :data:`CASCADE_PERTURBATIONS` at one loading step of each
    spread sample, on the reference path. A perturbation of the unloaded strip is relaxed away by
    its first equilibrium; the cascades' own amplification is probed where they run: "T1" and
    "drop" one step past the reference's last step before its first T1 or its load maximum (the
    step whose solve runs the cascade), "late" half-way from the load drop to its failure (in
    the thinning thread); all from the study's journal."""
    done = journal(out)

    def stretch(name: str) -> float:
        ref = done[(name, SPREAD_SETTING[0])]
        if where == "late":
            return round(0.5 * (ref["lambda_T"] + ref["failure_stretch"]), 3)
        return ref["lambda_T_first_t1" if where == "T1" else "lambda_T"] + 0.001

    perturbed = [
        {
            **base,
            "name": f"{base['name']}@{where}+{size:g}#{k}",
            "perturb_at": stretch(base["name"]),
            "perturb_size": size,
            "seed_k": k,
        }
        for size in CASCADE_PERTURBATIONS
        for base in SPREAD_SAMPLES[:n_samples]
        for k in range(n)
    ]
    study(perturbed, [SPREAD_SETTING], out.with_name("flow_spread.jsonl"))
    print(spread_report(out.with_name("flow_spread.jsonl")))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("results/flow_study.jsonl"))
    ap.add_argument("--quick", action="store_true", help="two small strips, flow at two tolerances and FIRE")
    ap.add_argument("--report", action="store_true", help="print the tables from the journal and stop")
    ap.add_argument("--samples", default="all", help="'default', 'disordered' or 'all'")
    ap.add_argument("--spread", action="store_true", help="perturbed starts on the reference path (flow_spread.jsonl)")
    ap.add_argument(
        "--spread-at-t1",
        type=int,
        default=0,
        help="N perturbations per size at the reference's first T1 (what the cascade amplifies)",
    )
    ap.add_argument(
        "--spread-at-drop", type=int, default=0, help="N perturbations per size at the reference's load drop"
    )
    ap.add_argument(
        "--spread-late", type=int, default=0, help="N perturbations per size half-way from the load drop to failure"
    )
    ap.add_argument("--spread-samples", type=int, default=None, help="only the first N spread samples")
    ap.add_argument(
        "--ensemble", type=int, default=0, help="N disordered strips: the default's mode against the reference's"
    )
    args = ap.parse_args()
    if args.report:
        print(report(args.out))
        spread = args.out.with_name("flow_spread.jsonl")
        if spread.exists():
            print("\n" + spread_report(spread))
        ensemble = args.out.with_name("flow_ensemble.jsonl")
        if ensemble.exists():
            print("\n" + ensemble_report(ensemble))
        return
    if args.quick:
        samples = [{"name": "N60_a2_s9000", "n_cells": 60, "aspect": 2.0, "seed": 9000}]
        settings = [s for s in SETTINGS if s[0] in ("flow 0.01", "flow 0.001", "fire")]
        study(samples, settings, args.out)
        print(report(args.out))
        return
    if args.ensemble:
        out = args.out.with_name("flow_ensemble.jsonl")
        study(ensemble_samples(args.ensemble), ENSEMBLE_SETTINGS, out, by_sample=True)
        print(ensemble_report(out))
        return
    where = next(((w, n) for w, n in (("late", args.spread_late), ("T1", args.spread_at_t1),
                                      ("drop", args.spread_at_drop)) if n), None)  # fmt: skip
    if where is not None:
        spread_at(*where, args.out, args.spread_samples)
        return
    if args.spread:
        perturbed = [
            {**base, "name": f"{base['name']}+{size:g}#{k}", "perturb": (size, k)}
            for size in sorted(PERTURBATIONS, reverse=True)
            for base in SPREAD_SAMPLES
            for k in range(N_PERTURBED)
        ]
        study(perturbed, [SPREAD_SETTING], args.out.with_name("flow_spread.jsonl"))
        print(spread_report(args.out.with_name("flow_spread.jsonl")))
        return
    samples = {"default": [DEFAULT], "disordered": DISORDERED, "all": [DEFAULT, *DISORDERED]}[args.samples]
    study(samples, SETTINGS, args.out)
    label, setting, names = QUARTER_STEP
    study([s for s in samples if s["name"] in names], [(label, setting)], args.out)
    print(report(args.out))


if __name__ == "__main__":
    main()
