"""The overdamped flow as a tensile test's solver (docs/flow.md): its path through a T1 cascade
converges as path_tol shrinks, the energy never rises along it, a flow run resumes bit for
bit, the summary names the solver and tolerance, a finite loading rate approaches the
quasi-static test as the rate falls, and the immediate T1 rule transforms edges as they reach
d_T."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tissue
from tissue.errors import InvalidParameterError, RunInterrupted
from tissue.tensile import uniaxial_stretch

# A short clamped strip that rearranges from stretch ~1.45 on (its first cascade by 1.6).
CASCADE = dict(length=12.0, width=4.0, step=0.002, max_stretch=1.62, grip="clamp", snapshot_stretches=())


def events_of(r: tissue.StretchResult) -> list[tuple]:
    ev = r.events
    return [
        (str(ev["kind"][i]), int(ev["step"][i]), *sorted(int(ev[f"cell_{k}"][i]) for k in range(1, 5)))
        for i in range(len(ev["kind"]))
    ]


def asymmetric_strip() -> tissue.Tissue:
    """The strip of CASCADE with its vertices moved by up to 0.01: a mirror-symmetric strip
    leaves the choice between mirror-image edges to round-off, which no tolerance decides."""
    t = tissue.hexagonal_strip(length=CASCADE["length"], width=CASCADE["width"])
    t.relax(0.16, 3.7)
    t.vertices = t.vertices + 0.01 * np.random.default_rng(11).uniform(-1, 1, t.vertices.shape)
    return t


@pytest.fixture(scope="module")
def by_path_tol() -> dict[float, tissue.StretchResult]:
    t = asymmetric_strip()
    return {p: uniaxial_stretch(**CASCADE, tissue=t, solver="flow", path_tol=p) for p in (1e-2, 1e-3, 1e-4)}


def test_the_path_through_a_cascade_converges_as_path_tol_shrinks(by_path_tol):
    """Measured: the 12 transitions of this strip's first cascade come in the same order, at
    the same steps, between the same cells from path_tol 1e-2 to 1e-5, and the curves differ
    by ~5e-7, the equilibrium tolerance's share (tol 1e-7 on the forces), not the path's."""
    runs = [by_path_tol[p] for p in (1e-2, 1e-3, 1e-4)]
    fine = runs[-1]
    assert len(events_of(fine)) >= 5, "the strip made no cascade to test"
    for r in runs[:-1]:
        assert events_of(r) == events_of(fine)
        assert np.max(np.abs(r.curve["stress"] - fine.curve["stress"])) < 1e-5
        assert r.final.n_vertices == fine.final.n_vertices
        # (a soft mode along y leaves ~1e-4 of play at tol 1e-7)
        assert np.max(np.abs(r.final.vertices - fine.final.vertices)) < 1e-3


def test_the_summary_names_the_solver_and_path_tol(by_path_tol):
    s = by_path_tol[1e-3].summary
    assert (s["solver"], s["path_tol"], s["rate"]) == ("flow", 1e-3, None)
    # The default is the reference path at its default path_tol; a minimiser has none.
    s = uniaxial_stretch(length=4.0, width=2.0, step=0.05, max_stretch=1.1).summary
    assert (s["solver"], s["path_tol"]) == ("flow", 1e-3)
    s = uniaxial_stretch(length=4.0, width=2.0, step=0.05, max_stretch=1.1, solver="fire").summary
    assert (s["solver"], s["path_tol"]) == ("fire", None)


def test_the_energy_never_rises_along_a_timed_flow():
    t = tissue.hexagonal_strip(length=8, width=4)
    v = t.vertices
    t.vertices = v + 0.05 * np.random.default_rng(3).standard_normal(v.shape)
    energies = [t.energy(0.16, 3.7)]
    for _ in range(30):
        t.relax(0.16, 3.7, options=tissue.RelaxOptions(solver="flow", duration=0.2))
        energies.append(t.energy(0.16, 3.7))
    e = np.array(energies)
    assert np.all(np.diff(e) <= 1e-12 * e[:-1]), np.diff(e).max()
    assert e[-1] < 0.5 * e[0]


def test_a_flow_run_resumes_bit_for_bit(tmp_path):
    small = {**CASCADE, "solver": "flow", "max_stretch": 1.5}
    whole = uniaxial_stretch(**small)
    ck = tmp_path / "run.ckpt.npz"

    def stop(rec: dict) -> None:
        if rec["step"] == 150:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted):
        uniaxial_stretch(**small, checkpoint=ck, checkpoint_every=1e9, progress=stop)
    resumed = uniaxial_stretch(**small, checkpoint=ck, resume=True)
    for c in whole.curve:
        assert whole.curve[c].tobytes() == resumed.curve[c].tobytes(), c
    assert whole.final.vertices.tobytes() == resumed.final.vertices.tobytes()


def test_a_slow_rate_approaches_the_quasi_static_test():
    """The elastic curve at a finite rate carries a viscous overstress that falls with the
    rate; at a slow rate it is the quasi-static curve."""
    base = dict(length=6.0, width=3.0, step=0.005, max_stretch=1.2, snapshot_stretches=(), solver="flow")
    quasi = uniaxial_stretch(**base).curve["stress"]
    over = []
    for rate in (1e-1, 1e-2, 1e-3):
        r = uniaxial_stretch(**base, rate=rate)
        assert r.summary["rate"] == rate
        over.append(float(np.max(np.abs(r.curve["stress"] - quasi))))
    assert over[0] > over[1] > over[2], over
    # Measured 0.58, 0.15, 0.031 (K_A A0): the overstress falls 4-5x per decade of rate here.
    assert over[2] < 0.1 * over[0], over


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"rate": 0.01, "solver": "fire"}, "needs the flow"),
        ({"rate": -1.0, "solver": "flow"}, "rate must be"),
        ({"rate": 0.01, "solver": "flow", "predictor": "secant"}, "grip moves alone"),
        ({"path_tol": 1e-3, "solver": "newton"}, "belong to the flow"),
        ({"path_tol": math.nan, "solver": "flow"}, "path-tol must be"),
    ],
)
def test_rate_and_path_tol_are_checked(settings, match):
    with pytest.raises(InvalidParameterError, match=match):
        uniaxial_stretch(length=4.0, width=2.0, step=0.05, max_stretch=1.1, **settings)


def test_a_perturbation_at_a_stretch_leaves_the_path_before_it_and_repeats_with_its_seed():
    """StretchConfig.perturb_at (docs/flow.md, "The spread"): the curve before the perturbed step
    is the unperturbed run's bit for bit, the same seed gives the same run, another seed moves
    the step's equilibrium (and the grips do not move)."""
    base = dict(length=8, width=4, step=0.01, max_stretch=1.6)
    plain = uniaxial_stretch(**base)
    runs = [uniaxial_stretch(**base, perturb_at=1.3, perturb_size=1e-4, perturb_seed=k) for k in (1, 1, 2)]
    before = plain.curve["stretch"] < 1.3 - 1e-9
    for r in runs:
        assert r.curve["stress"][before].tobytes() == plain.curve["stress"][before].tobytes()
        assert r.summary["parameters"]["perturb_at"] == 1.3
        # The first step that differs is the perturbed one, not the next.
        first = int(np.flatnonzero(r.curve["stress"] != plain.curve["stress"])[0])
        assert r.curve["stretch"][first] == pytest.approx(1.3)
    assert runs[0].curve["stress"].tobytes() == runs[1].curve["stress"].tobytes()
    assert runs[0].final.vertices.tobytes() != runs[2].final.vertices.tobytes()


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"perturb_at": 1.0}, "perturb-at must be"),
        ({"perturb_at": 1.05, "perturb_size": -1.0}, "perturb-size must be"),
        ({"perturb_at": 1.05, "perturb_seed": 1.5}, "perturb-seed must be"),
    ],
)
def test_perturbations_are_checked(settings, match):
    with pytest.raises(InvalidParameterError, match=match):
        uniaxial_stretch(length=4.0, width=2.0, step=0.05, max_stretch=1.1, **settings)


#: A short strip through its first cascade under either T1 rule (docs/flow.md, "When a T1
#: happens").
RULE_RUN = dict(length=12.0, width=5.0, max_stretch=1.8, snapshot_stretches=())


@pytest.fixture(scope="module")
def by_t1_rule() -> dict[str, tissue.tensile.StretchResult]:
    return {rule: uniaxial_stretch(**RULE_RUN, t1_rule=rule) for rule in ("equilibrium", "immediate")}


def test_the_immediate_rule_transforms_an_edge_as_it_reaches_d_t(by_t1_rule):
    eq, now = by_t1_rule["equilibrium"], by_t1_rule["immediate"]
    assert (eq.summary["t1_rule"], now.summary["t1_rule"]) == ("equilibrium", "immediate")
    assert eq.config.t1_options.collapse_fraction == 0.5 and now.config.t1_options.collapse_fraction == 1.0
    # No edge is short before the first transition: until then the two runs are one.
    first = int(np.argmax(eq.curve["transitions"] > 0))
    assert first > 0 and int(np.argmax(now.curve["transitions"] > 0)) == first
    for c in ("stress", "energy", "min_width"):
        assert eq.curve[c][:first].tobytes() == now.curve[c][:first].tobytes(), c
    assert now.summary["s_T"] == eq.summary["s_T"]

    def lengths(r):
        ev = r.events
        return ev["length"][np.isin(ev["kind"], ["bulk", "boundary_edge", "boundary_end"])]

    # Along the flow an edge is transformed on its way through d_T (0.1): none had to collapse
    # to d_T / 2 first, as most do while a relaxation runs on to its equilibrium.
    d_t = now.config.d_t
    along, at_rest = lengths(now), lengths(eq)
    assert len(along) >= 10 and along.min() > 0.5 * d_t and np.median(along) > 0.9 * d_t, along
    assert np.all(at_rest < d_t) and np.median(at_rest) < 0.6 * d_t, at_rest
    # It stops the relaxations that follow a transition sooner: fewer flow steps in all.
    assert now.curve["iterations"].sum() < eq.curve["iterations"].sum()


def test_the_t1_rule_is_checked():
    with pytest.raises(InvalidParameterError, match="t1-rule must be one of equilibrium, immediate"):
        uniaxial_stretch(length=4.0, width=2.0, t1_rule="at once")
