"""Sliding grips (x held, y free) through the whole tensile test: the grip-face edges that
shorten as an end contracts are merged or transformed on the grip line (docs/topology.md,
"Grip faces"), the grips keep holding exactly the vertices on their lines, their force is the
sum over exactly those vertices, and checkpoints resume bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import tissue
from test_checkpoint import assert_same_result
from tissue.disorder import voronoi_strip
from tissue.errors import RunInterrupted
from tissue.io import checkpoints
from tissue.tensile import StretchConfig, _Run, uniaxial_stretch

GRIP_KINDS = ("grip_merge", "grip_t1")
# A small strip whose ends contract far enough for both kinds of grip transition (stretch 1.49).
SLIDE = dict(length=12.0, width=5.0, step=0.005, max_stretch=3.5, grip="slide")
# A grip holds each vertex at the x it relaxed to free: the hexagonal end face lies on two
# columns, flat to 2e-4 (a face edge tilts by up to 1.5e-5), and a merge or grip T1 puts the
# vertex that stays at the old edge's midpoint. Columns are 0.54 apart and a released vertex
# goes 0.15 inside, so this tolerance tells on-the-line from off it without ambiguity.
LINE_TOL = 1e-3


def check_grips(run: _Run, lines: dict[str, np.ndarray], n_gripped: int) -> None:
    """Every vertex on a grip's lines is in that grip and held in x only, no other vertex is, no
    vertex left a grip without a logged grip transition, and each grip's force is the sum of
    -F over exactly its vertices."""
    x = run.state.tissue.vertices[:, 0]
    forces = run.state.tissue.forces(run.cfg.model)
    shift = {"left": 0.0, "right": run.state.step * run.cfg.step * run.geometry["L0"]}
    for name, xs in lines.items():
        on_line = np.flatnonzero(np.abs(x[:, None] - (xs + shift[name])[None, :]).min(axis=1) < LINE_TOL)
        members = np.sort(run.state.scene.group(name))
        assert np.array_equal(members, on_line), (
            f"step {run.state.step}: the {name} grip is not the vertices on its lines"
        )
        np.testing.assert_allclose(run.state.scene.reaction(name), -forces[members].sum(axis=0), rtol=1e-12, atol=1e-14)
    counts = run.state.scene.event_counts()
    released = sum(counts.get(k, 0) for k in GRIP_KINDS) - counts.get("grip_join", 0)
    assert sum(len(run.state.scene.group(n)) for n in lines) == n_gripped - released, (
        f"step {run.state.step}: a vertex left a grip unlogged"
    )


def test_sliding_grips_hold_every_end_vertex_at_every_step_to_rupture():
    run = _Run.start(StretchConfig(**SLIDE).validate(), None)
    x = run.state.tissue.vertices[:, 0]
    lines = {name: x[run.state.scene.group(name)] for name in ("left", "right")}
    n_gripped = sum(len(run.state.scene.group(n)) for n in lines)
    check_grips(run, lines, n_gripped)
    while not run.finished:
        run._advance()
        check_grips(run, lines, n_gripped)
    counts = run.state.scene.event_counts()
    assert run.state.ruptured, "sliding grips run to rupture"
    assert counts.get("grip_merge", 0) > 0 and counts.get("grip_t1", 0) > 0, counts


def test_sliding_grip_run_to_rupture_balances_its_grips():
    r = uniaxial_stretch(**SLIDE)
    s = r.summary
    assert s["stopped"] is None and s["ruptured"] and s["failure_stretch"] > 2.0
    # The grips' forces balance up to the free vertices' residual forces (each below tol).
    residual_bound = r.config.tol * r.final.n_vertices / s["initial_width"]
    np.testing.assert_allclose(r.curve["stress"], -r.curve["reaction_left"], atol=residual_bound)
    # The grip transitions are logged, and do not count as the tissue's T1s (lambda_T).
    grip = np.isin(r.events["kind"], GRIP_KINDS)
    assert grip.any()
    assert r.curve["t1_count"][-1] == (~grip & (r.events["kind"] != "merge")).sum()


def test_resume_with_sliding_grips_is_bitwise(tmp_path):
    """Interrupted after the grip transitions, resumed from the checkpoint: the same bits."""
    cfg = dict(SLIDE, max_stretch=1.7)
    reference = uniaxial_stretch(**cfg)
    first_grip_step = int(reference.events["step"][np.isin(reference.events["kind"], GRIP_KINDS)].min())
    ck = tmp_path / "slide.ckpt.npz"

    def stop_after_grip_events(rec: dict) -> None:
        if rec["step"] == first_grip_step + 2:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted) as stopped:
        uniaxial_stretch(**cfg, checkpoint=ck, checkpoint_every=1e9, progress=stop_after_grip_events)
    part = stopped.value.result
    assert part.summary["interrupted"]
    assert np.isin(part.events["kind"], GRIP_KINDS).any()
    resumed = uniaxial_stretch(**cfg, checkpoint=ck, resume=True)
    assert_same_result(reference, resumed)


@pytest.mark.parametrize("grip", ["clamp", "slide"])
def test_clamped_grips_never_make_grip_transitions(grip):
    """A clamp holds x and y: its face moves rigidly and no grip transition can occur."""
    r = uniaxial_stretch(**dict(SLIDE, grip=grip, max_stretch=1.6))
    n = int(np.isin(r.events["kind"], GRIP_KINDS).sum())
    assert (n == 0) if grip == "clamp" else (n > 0)


@pytest.mark.slow
@pytest.mark.parametrize("length, width", [(30, 10), (60, 20)])
def test_sliding_grips_run_to_rupture_on_the_paper_strips(length, width):
    """The acceptance runs (docs/tensile.md): the default strip ruptures at 3.07 (23 s), 60 x 20
    at 2.77 (112 s); before the grip transitions both stopped at stretch 1.50."""
    r = uniaxial_stretch(length=length, width=width, grip="slide", max_stretch=3.5, snapshot_stretches=())
    assert r.summary["stopped"] is None and r.summary["ruptured"]
    counts = r.summary["event_counts"]
    assert counts.get("grip_merge", 0) > 0 and counts.get("grip_t1", 0) > 0


def test_a_checkpoint_of_another_width_definition_is_refused(tmp_path):
    """A run is never resumed on another W0: the checkpoint records its definition."""
    cfg = dict(SLIDE, max_stretch=1.02)
    ck = tmp_path / "old.ckpt.npz"
    uniaxial_stretch(**cfg, checkpoint=ck)
    meta, arrays, blobs = checkpoints.read(ck, "stretch")
    del meta["geometry"]["W0_definition"]  # as written before W0 was the area width
    checkpoints.write(ck, "stretch", meta, arrays, blobs)
    with pytest.raises(tissue.CheckpointError, match="written before W0"):
        uniaxial_stretch(**cfg, checkpoint=ck, resume=True)


def test_a_disordered_strip_is_gripped_by_its_end_faces_and_runs_past_its_old_stall():
    """Grips hold the boundary vertices near each end only (an interior vertex held in x pinned
    an edge that could not be transformed: N = 150, L/W = 1, seed 8 stalled at stretch 1.718 with
    that edge at zero length); an edge from the face inwards that shortens joins the face
    (grip_join) with its free end put on the line and gripped. The grips stay exactly the
    vertices on their lines at every step."""
    t = voronoi_strip(150, 1.0, 8, kappa=0.16, chi=3.5)
    left, right = tissue.tensile.grip_vertices(t)
    face = t.boundary_vertices()
    assert face[left].all() and face[right].all()
    run = _Run.start(StretchConfig(kappa=0.16, chi=3.5, step=0.001, max_stretch=1.76).validate(), t)
    x = run.state.tissue.vertices[:, 0]
    lines = {name: x[run.state.scene.group(name)] for name in ("left", "right")}
    n_gripped = sum(len(run.state.scene.group(n)) for n in lines)
    while not run.finished:
        run._advance()
        if run.state.step % 20 == 0 or run.finished:
            check_grips(run, lines, n_gripped)
    assert run.state.step == run.n_steps and not run.state.ruptured
    run.state.tissue.check()
    run.state.tissue.check_planar()


def test_a_given_tissue_is_relaxed_in_its_grips_with_transitions():
    """N = 1000, L/W = 1, seed 1: held by the tensile grips (which differ from the builder's),
    a boundary edge of this strip shrinks to zero; relaxed without transitions the start never
    converged (ConvergenceError after 2e6 iterations). With the run's T1s it starts, valid and
    planar, its grips exactly the scene's groups."""
    t = voronoi_strip(1000, 1.0, 1, kappa=0.16, chi=3.5)
    run = _Run.start(StretchConfig(kappa=0.16, chi=3.5, max_stretch=1.01).validate(), t)
    run.state.tissue.check()
    run.state.tissue.check_planar()
    assert len(run.state.scene.group("left")) > 0 and len(run.state.scene.group("right")) > 0
