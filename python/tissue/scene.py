"""`Scene`: one simulation's energy, constraints, grips, T1 settings and event log, applied to
a `Tissue` in place.

The engine composes only what a scene asks for: T1 checks run only when ``t1=True``; stresses
are computed only when asked for.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import _core
from ._tissue import Tissue
from ._validate import check_keywords, finite, index, indices_of
from .errors import InvalidParameterError, busy_aware
from .params import (
    SOLVERS,
    T1_MODES,
    RelaxOptions,
    T1Options,
    VertexModel,
    relax_options,
    settings_of,
    t1_options,
    vertex_model,
)

#: Keywords of Scene that go to T1Options (the rest go to RelaxOptions).
T1_SETTINGS = settings_of(T1Options)

__all__ = ["SOLVERS", "T1_MODES", "Scene"]


@busy_aware
class Scene:
    """Quasi-static mechanics of ``tissue`` under Eq (2): the vertex model (a
    :class:`tissue.VertexModel`, or ``kappa, chi``), how to relax (``relax``, a
    :class:`tissue.RelaxOptions`, or its settings as keywords: ``solver``, ``tol``,
    ``max_iter``, ``dt``) and the T1 transitions (``t1``: True for the defaults, False for
    none, or a :class:`tissue.T1Options`; its settings ``d_t``, ``new_length_factor``,
    ``mode``, ``max_per_solve``, ``collapse_fraction`` may be given as keywords too).

    ``solve()`` relaxes to max |F| < ``tol`` over free degrees of freedom; with transitions it
    then replaces every edge shorter than ``d_t`` (the paper's d_T = 0.1) by a perpendicular one
    of length ``new_length_factor * d_t`` and relaxes again, until no transformable edge is
    short; an edge that shrinks below ``collapse_fraction * d_t`` during a relaxation is
    transformed at once. ``mode`` "sequential" transforms the shortest edge and relaxes before
    the next; "simultaneous" transforms all short edges that share no cell at once
    (docs/topology.md).

    The scene acts on ``self.tissue`` in place, and on no other: the attribute cannot be
    reassigned (build a new Scene for another tissue). Its groups and constraints name that
    tissue's vertices and follow them through every transition; a vertex a transition made
    outside the scene (e.g. :meth:`Tissue.t1`) merged away is a TopologyError naming the group,
    never a silent relabelling. A Scene pickles and copies (``copy.deepcopy`` copies its tissue
    with it, bit for bit; ``copy.copy`` is a second scene on the same tissue).
    """

    def __init__(
        self,
        tissue: Tissue,
        kappa: float | VertexModel,
        chi: float | None = None,
        *,
        relax: RelaxOptions | None = None,
        t1: bool | T1Options | None = True,
        **settings: Any,
    ):
        if not isinstance(tissue, Tissue):
            raise InvalidParameterError(f"tissue must be a tissue.Tissue, got {type(tissue).__name__}")
        self._tissue = tissue
        check_keywords("Scene()", settings, sorted(T1_SETTINGS | settings_of(RelaxOptions)))
        t1_settings = {k: settings.pop(k) for k in list(settings) if k in T1_SETTINGS}
        self._core = _core.Scene(
            tissue._core,
            vertex_model(kappa, chi),
            relax_options(relax, name="relax", **settings),
            t1_options(t1, **t1_settings),
        )
        self._progress = self._core.progress

    @classmethod
    def _on(cls, core: _core.Scene, tissue: Tissue) -> Scene:
        """The wrapper of ``core``, a scene acting on ``tissue`` (whose core it holds)."""
        self = cls.__new__(cls)
        self._core, self._tissue, self._progress = core, tissue, core.progress
        return self

    @property
    def tissue(self) -> Tissue:
        """The tissue this scene acts on (fixed for the scene's life)."""
        return self._tissue

    @tissue.setter
    def tissue(self, value: Any) -> None:
        raise InvalidParameterError(
            "the tissue of a Scene cannot be swapped (its groups and constraints name that tissue's "
            "vertices): build a new Scene(tissue, ...) for another tissue"
        )

    def __reduce__(self) -> tuple[Any, ...]:
        return (_restore_scene, (self.to_state(), self._tissue))

    def __copy__(self) -> Scene:
        return Scene.from_state(self.to_state(), self._tissue)

    def __deepcopy__(self, memo: dict[int, Any]) -> Scene:
        if id(self._tissue) in memo:  # its tissue copied already (e.g. deepcopy([t, scene]))
            return Scene.from_state(self.to_state(), memo[id(self._tissue)])
        # The scene and its tissue cloned in memory, bit for bit (a tensile test's rollback
        # point each step: no serialization, no fingerprint).
        core = self._core.duplicate()
        tissue = Tissue(core.tissue)
        tissue.provenance = copy.deepcopy(self._tissue.provenance, memo)
        memo[id(self._tissue)] = tissue
        return Scene._on(core, tissue)

    @property
    def model(self) -> VertexModel:
        """The vertex model of Eq (2)."""
        return self._core.model

    @property
    def kappa(self) -> float:
        """kappa = K_P / (K_A A0) of Eq (2)."""
        return self._core.model.kappa

    @property
    def chi(self) -> float:
        """chi = P0 / sqrt(A0) of Eq (2)."""
        return self._core.model.chi

    @property
    def relax(self) -> RelaxOptions:
        """The relaxation options."""
        return self._core.relax

    @property
    def t1(self) -> T1Options | None:
        """The T1 options, None when the scene makes no transitions."""
        return self._core.t1

    @property
    def d_t(self) -> float:
        """The T1 threshold edge length d_T (sqrt(A0)); the default one when transitions are off."""
        return (self._core.t1 or T1Options()).d_t

    # -- checkpoints -----------------------------------------------------------------------

    def to_state(self) -> bytes:
        """The exact scene state (constraints, groups, event log, solver and T1 settings, the
        flow's first step and where its kept factorization was made, for the next solve) for
        checkpoints; save it together with ``self.tissue.to_state()``. It carries a
        fingerprint of the tissue in its present state, and :meth:`from_state` refuses any
        other."""
        return self._core.to_state()

    @classmethod
    def from_state(cls, state: bytes, tissue: Tissue) -> Scene:
        """The scene saved by :meth:`to_state`, acting on ``tissue``: the tissue state saved with
        it (a different tissue, or this one moved since, is refused: InvalidTissueError)."""
        if not isinstance(tissue, Tissue):
            raise InvalidParameterError(f"tissue must be a tissue.Tissue, got {type(tissue).__name__}")
        if not isinstance(state, (bytes, bytearray, memoryview)):
            raise InvalidParameterError(f"state must be bytes, got {type(state).__name__}")
        return cls._on(_core.Scene.from_state(bytes(state), tissue._core), tissue)

    # -- grips -----------------------------------------------------------------------------

    def set_group(self, name: str, vertices: Sequence[int] | np.ndarray) -> None:
        """Name a set of vertices (indices into ``tissue.vertices``), e.g. a grip."""
        name = _group_name(name)
        if np.ma.is_masked(vertices):
            raise InvalidParameterError(f"group {name!r} is a masked array with masked entries; give plain indices")
        idx = indices_of(vertices, f"group {name!r}")
        if idx.size and idx.min() < 0:
            raise InvalidParameterError(f"group {name!r} has a negative vertex index {idx.min()}")
        if idx.size and idx.max() >= self.tissue.n_vertices:
            raise InvalidParameterError(
                f"group {name!r} has vertex index {idx.max()} out of range ({self.tissue.n_vertices} vertices)"
            )
        self._core.set_group(name, [int(i) for i in idx])

    def group(self, name: str) -> np.ndarray:
        """Current vertex indices of a group (indices shift when vertices are removed)."""
        return np.asarray(self._core.group(_group_name(name)), dtype=np.int64)

    def fix_group(self, name: str, x: bool = True, y: bool = True) -> None:
        """Hold a group's x and/or y coordinates during relaxation."""
        self._core.fix_group(_group_name(name), bool(x), bool(y))

    def move_group(self, name: str, dx: float, dy: float = 0.0) -> None:
        """Rigidly translate a group (displacement control)."""
        self._core.move_group(_group_name(name), finite("dx", dx), finite("dy", dy))

    def reaction(self, name: str) -> np.ndarray:
        """(2,) force the surroundings exert on a group to hold it: sum of -F over its vertices
        (K_A A0^(3/2)). At equilibrium this is the load the grip carries."""
        return np.array(self._core.reaction(_group_name(name)))

    def connected(self, a: str, b: str) -> bool:
        """Whether groups ``a`` and ``b`` are still joined by tissue (False after rupture)."""
        return self._core.connected(_group_name(a), _group_name(b))

    # -- solving ---------------------------------------------------------------------------

    def solve(self, step: int = 0, load: float = float("nan")) -> dict[str, Any]:
        """Relax with transitions to equilibrium. ``step`` and ``load`` (e.g. the stretch of a
        tensile test) label the events logged. Returns iterations, relaxations, residual,
        transitions, refused, time (a flow's), factorizations and cg_products (the linear algebra
        Newton and the flow spent: numeric factorizations, conjugate-gradient products). Raises
        NumericalError if the equilibrium is not a planar tissue (crossing edges, overlaps: the
        energy does not see them; :meth:`Tissue.check_planar`)."""
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or not -(2**63) <= step < 2**63:
            raise InvalidParameterError(f"step must be a 64-bit integer, got {step!r}")
        return self._core.solve(int(step), float(load))

    @property
    def progress(self) -> _core.SolveProgress:
        """What the running :meth:`solve` has done so far (its ``transitions``, ``relaxations``
        and ``iterations``; the last solve's totals once it returns), readable from another
        thread while a long solve runs (the engine releases the GIL as it solves). The handle
        is the scene's for its life, taken when it was built: reading it never waits for the
        busy scene."""
        return self._progress

    def energy(self) -> float:
        """Total energy of Eq (2), in K_A A0^2."""
        return self._core.energy()

    @property
    def n_events(self) -> int:
        """Number of transitions logged so far."""
        return self._core.n_events

    def events(self, start: int = 0) -> dict[str, np.ndarray]:
        """The transition log from event ``start`` on, as a dict of equal-length arrays: step,
        load, kind, vertex_a, vertex_b, cell_1..cell_4 (C1, C2 lost contact; C3, C4 gained
        it; -1 = outside), x, y (the old edge's midpoint), length (the old edge's length)."""
        ev = self._core.events(index("start", start))
        ev["kind"] = np.asarray(ev["kind"], dtype="U16")
        return ev

    def event_counts(self) -> dict[str, int]:
        """Logged transitions by kind (bulk, boundary_edge, boundary_end, rupture, merge, and the
        grip_merge and grip_t1 of sliding grips: docs/topology.md)."""
        return self._core.event_counts()

    def clear_events(self) -> None:
        """Empty the transition log."""
        self._core.clear_events()

    def short_edges(self, d_t: float | None = None) -> np.ndarray:
        """Indices of edges shorter than ``d_t`` (default: the scene's), shortest first."""
        return self._core.short_edges(self.d_t if d_t is None else finite("d_t", d_t))


def _group_name(name: Any) -> str:
    """A group's name: a string, or InvalidParameterError."""
    if not isinstance(name, str):
        raise InvalidParameterError(f"a group name must be a string, got {name!r}")
    return name


def _restore_scene(state: bytes, tissue: Tissue) -> Scene:
    """A pickled Scene (:meth:`Scene.__reduce__`): its exact state, on its unpickled tissue."""
    return Scene.from_state(state, tissue)
