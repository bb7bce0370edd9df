"""Random call sequences over the public Tissue / Scene / io API (issue #25, class 1): whatever
a user calls, in whatever order, with whatever arguments, only a TissueError ever comes out,
never a Rust panic (InternalError, PanicException) or a raw Python exception, and the tissue's
topology stays valid. A short run in CI; ``-m slow`` runs >= 1e5 operations
(docs/robustness.md records the count)."""

from __future__ import annotations

import copy
import pickle
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

import tissue
from tissue.errors import InternalError, TissueError

KAPPA, CHI = 0.16, 3.7
#: Operations run by every machine of this module (the slow test reports it).
OPERATIONS = {"count": 0}

#: Indices that go past any array: negative, huge, just out of range.
indices = st.one_of(st.integers(0, 60), st.integers(-3, -1), st.just(2**63), st.just(2**70))
lengths = st.one_of(st.floats(0.01, 0.5), st.sampled_from([0.0, -1.0, float("nan"), float("inf"), 1e-12, 10.0]))
displacements = st.one_of(st.floats(-0.3, 0.3), st.sampled_from([float("nan"), float("inf"), 1e300]))
names = st.sampled_from(["left", "right", "g", "missing"])


class TissueMachine(RuleBasedStateMachine):
    """One small strip, a scene on it (or none), and every public operation on either."""

    def __init__(self) -> None:
        super().__init__()
        self.tmp = Path(tempfile.mkdtemp(prefix="tissue-fuzz-"))
        self.scene: tissue.Scene | None = None

    def call(self, f, *args, **kw):
        """``f(*args, **kw)``: its result, or None if it raised a TissueError (anything else,
        an InternalError included, fails the test)."""
        OPERATIONS["count"] += 1
        try:
            return f(*args, **kw)
        except InternalError:
            raise
        except TissueError:
            return None

    @initialize(cols=st.integers(4, 7), rows=st.integers(2, 3), periodic=st.booleans())
    def build(self, cols: int, rows: int, periodic: bool) -> None:
        if periodic:
            self.t = tissue.hexagonal_periodic(cols, 2 * rows)
        else:
            self.t = tissue.hexagonal_strip(cols, rows)

    # -- the tissue ------------------------------------------------------------------------

    @rule(edge=indices, new_length=lengths)
    def t1(self, edge, new_length):
        self.call(self.t.t1, edge, new_length)

    @rule(edge=indices, fixed=st.lists(indices, max_size=3))
    def classify(self, edge, fixed):
        self.call(self.t.classify_edge, edge, fixed)

    @rule(scale=st.floats(0.0, 0.05), seed=st.integers(0, 2**16), bad=st.sampled_from([None, "nan", "rows"]))
    def move_vertices(self, scale, seed, bad):
        v = self.t.vertices + scale * np.random.default_rng(seed).standard_normal((self.t.n_vertices, 2))
        if bad == "nan":
            v[0, 0] = np.nan
        elif bad == "rows":
            v = v[:-1]
        self.call(setattr, self.t, "vertices", v)

    @rule()
    def mechanics(self):
        for f in (self.t.energy, self.t.forces, self.t.cell_stress, self.t.stress_sum):
            self.call(f, KAPPA, CHI)
        self.call(self.t.check)
        self.call(self.t.check_planar)
        self.call(self.t.areas)
        self.call(self.t.edge_lengths)

    @rule(max_iter=st.integers(1, 60), solver=st.sampled_from(["fire", "euler", "lbfgs"]))
    def relax(self, max_iter, solver):
        self.call(self.t.relax, KAPPA, CHI, solver=solver, max_iter=max_iter)

    @rule()
    def state_round_trip(self):
        state = self.t.to_state()
        back = tissue.Tissue.from_state(state)
        assert back.to_state() == state
        assert pickle.loads(pickle.dumps(self.t)).to_state() == state
        assert copy.deepcopy(self.t).to_state() == state

    @rule(cut=st.integers(0, 400))
    def damaged_state(self, cut):
        state = bytearray(self.t.to_state())
        if cut < len(state):
            state[cut] ^= 0xFF
        self.call(tissue.Tissue.from_state, bytes(state[: max(cut, 1)]))

    @rule(fmt=st.sampled_from(["npz", "h5"]))
    def save_load(self, fmt):
        path = self.tmp / f"t.{fmt}"
        if self.call(tissue.save, path, self.t) is not None or path.exists():
            self.call(tissue.load, path)

    # -- a scene on it ---------------------------------------------------------------------

    @rule(t1=st.booleans(), max_iter=st.integers(5, 80))
    def new_scene(self, t1, max_iter):
        self.scene = self.call(tissue.Scene, self.t, KAPPA, CHI, t1=t1, max_iter=max_iter, solver="fire")

    @precondition(lambda self: self.scene is not None)
    @rule(name=names, vertices=st.lists(indices, max_size=4))
    def set_group(self, name, vertices):
        self.call(self.scene.set_group, name, vertices)

    @precondition(lambda self: self.scene is not None)
    @rule(name=names, other=names, dx=displacements)
    def use_group(self, name, other, dx):
        self.call(self.scene.group, name)
        self.call(self.scene.reaction, name)
        self.call(self.scene.connected, name, other)
        self.call(self.scene.fix_group, name, True, False)
        self.call(self.scene.move_group, name, dx)

    @precondition(lambda self: self.scene is not None)
    @rule(step=st.integers(0, 5))
    def solve(self, step):
        self.call(self.scene.solve, step, 1.0)
        self.call(self.scene.energy)
        self.call(self.scene.short_edges)
        self.call(self.scene.events)

    @precondition(lambda self: self.scene is not None)
    @rule()
    def scene_round_trip(self):
        state = self.scene.to_state()
        back = pickle.loads(pickle.dumps(self.scene))
        assert back.to_state() == state and back.tissue.to_state() == self.t.to_state()
        self.call(tissue.Scene.from_state, state, self.t)

    @precondition(lambda self: self.scene is not None)
    @rule()
    def swap_tissue(self):
        with pytest.raises(TissueError):
            self.scene.tissue = self.t.copy()
        assert self.scene.tissue is self.t

    @invariant()
    def topology_valid(self):
        if hasattr(self, "t"):
            self.t.check(geometry=False)

    def teardown(self):
        for p in self.tmp.iterdir():
            p.unlink()
        self.tmp.rmdir()


CI = settings(max_examples=12, stateful_step_count=25, deadline=None, suppress_health_check=list(HealthCheck))
SLOW = settings(max_examples=2500, stateful_step_count=50, deadline=None, suppress_health_check=list(HealthCheck))


def test_random_call_sequences_raise_only_tissue_errors():
    TissueMachine.TestCase.settings = CI
    TissueMachine.TestCase().runTest()


@pytest.mark.slow
def test_random_call_sequences_long():
    OPERATIONS["count"] = 0
    TissueMachine.TestCase.settings = SLOW
    TissueMachine.TestCase().runTest()
    print(f"{OPERATIONS['count']} operations")
    assert OPERATIONS["count"] >= 100_000
