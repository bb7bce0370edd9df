"""The parameters of a tensile test (:class:`StretchConfig`, paper defaults) and the
transitions it counts as rearrangements (:data:`T1_KINDS`).

Below the experiment itself (``tissue.tensile``) so that the files of a run (``tissue.io``)
can read a run's parameters back.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ._validate import int_at_least, is_real, positive_int
from .errors import InvalidParameterError
from .grips import GRIPS
from .params import (
    D_T,
    DEFAULT_T1,
    PAPER_CHI,
    PAPER_KAPPA,
    SOLVERS,
    T1_MODES,
    RelaxOptions,
    T1Options,
    VertexModel,
)

#: The transitions counted in t1_count and `rearranged`: grip transitions and four-fold
#: vertices (four_fold, resolve; docs/topology.md) are logged but not counted.
T1_KINDS = ("bulk", "boundary_edge", "boundary_end", "rupture")
#: The initial guess of each loading step (docs/tensile.md): the secant through the last two
#: equilibria, the affine stretch of the last one, or the last one as it is (the grip moved
#: alone). A finite loading rate moves the grip alone: its dynamics starts from where the
#: last window ended.
PREDICTORS = ("secant", "affine", "none")
#: When a short edge is transformed (docs/flow.md, "When a T1 happens"), as the threshold of
#: the collapse watch (T1Options.collapse_fraction, in d_T): at the equilibrium of each
#: relaxation, the quasi-static protocol and the default (an edge collapsing below d_T / 2 on
#: the way is transformed at once), or "immediate"ly, as it shrinks below d_T along the
#: relaxation's path (measured on the flow; with a minimiser the path is its iterates). The
#: rule holds for every relaxation of the test, the stress-free one in the grips included.
T1_RULES = {"equilibrium": DEFAULT_T1.collapse_fraction, "immediate": 1.0}


#: The most loading steps a tensile test is allowed (500 times the paper's 2,000): a step so
#: small that more are needed is refused with the estimate (docs/robustness.md).
MAX_STEPS = 1_000_000


@dataclass(frozen=True)
class StretchConfig:
    """Parameters of a tensile test (paper defaults). Lengths in sqrt(A0)."""

    length: float = 30.0
    width: float = 10.0
    kappa: float = PAPER_KAPPA
    chi: float = PAPER_CHI
    d_t: float = D_T
    step: float = 0.001
    max_stretch: float = 3.5
    #: The overdamped flow, the reference path (docs/flow.md, "The default"): after the first
    #: T1 cascade the minimisers' answers are their own paths'; FIRE, Newton, L-BFGS and forward
    #: Euler stay a choice.
    solver: str = "flow"
    tol: float = 1e-7
    dt: float | None = None
    #: The flow's local error per step (solver="flow", sqrt(A0)); None: the core's 1e-3.
    path_tol: float | None = None
    #: The stretch rate d(lambda)/dt in K_A A0 / gamma (solver="flow"): between loading steps
    #: the overdamped flow runs for step / rate instead of to equilibrium. None: quasi-static.
    rate: float | None = None
    max_iter: int = 2_000_000
    grip: str = "slide"
    t1_mode: str = DEFAULT_T1.mode
    #: At equilibrium (the default) or "immediate" along the path: :data:`T1_RULES`.
    t1_rule: str = "equilibrium"
    new_length_factor: float = DEFAULT_T1.new_length_factor
    #: None: "secant" for quasi-static steps, "none" at a finite rate.
    predictor: str | None = None
    snapshot_stretches: tuple[float, ...] = (1.0, 1.3, 1.5, 1.7, 1.9, 2.1)
    #: Record the lowest eigenvalue of the stiffness (the Hessian over the free degrees of
    #: freedom) and the mirror symmetry of its mode after every step (tissue.stability).
    stability: bool = False
    #: What is chaotic past the bifurcation (docs/flow.md, "The spread"): at the first loading
    #: step at or past the stretch ``perturb_at``, after the grip moves and before the step is
    #: relaxed, every vertex outside the grips moves by a uniform random vector in
    #: [-perturb_size, perturb_size]^2 (numpy's default_rng(perturb_seed)). None: no perturbation.
    #: A perturbation of the unloaded strip is relaxed away by its first equilibrium; one at the
    #: first cascade is what the cascade amplifies, if anything does.
    perturb_at: float | None = None
    perturb_size: float = 0.0
    perturb_seed: int = 0

    @property
    def model(self) -> VertexModel:
        """The vertex model of Eq (2) with this test's kappa and chi."""
        return VertexModel(self.kappa, self.chi)

    @property
    def relax_options(self) -> RelaxOptions:
        """How every loading step is relaxed (at a finite rate: for step / rate)."""
        duration = None if self.rate is None else self.step / self.rate
        return RelaxOptions(
            solver=self.solver,
            tol=self.tol,
            max_iter=self.max_iter,
            dt=self.dt,
            path_tol=self.path_tol,
            duration=duration,
        )

    @property
    def start_options(self) -> RelaxOptions:
        """How the strip is relaxed before loading: to equilibrium, with the run's solver."""
        return RelaxOptions(solver=self.solver, tol=self.tol, max_iter=self.max_iter, path_tol=self.path_tol)

    def stretch_at(self, step: int) -> float:
        """The grip's stretch after loading step ``step`` (each moves it by ``step`` of L0)."""
        return 1.0 + step * self.step

    @property
    def perturb_step(self) -> int | None:
        """The loading step ``perturb_at`` falls on (the first at or past it), None without one."""
        if self.perturb_at is None:
            return None
        return max(1, math.ceil((self.perturb_at - 1.0) / self.step - 1e-9))

    @property
    def step_predictor(self) -> str:
        """The predictor in effect (see :data:`PREDICTORS`)."""
        if self.predictor is not None:
            return self.predictor
        return "secant" if self.rate is None else "none"

    @property
    def t1_options(self) -> T1Options:
        """The T1 transitions of the test's relaxations (the stress-free one and the loading
        steps)."""
        return T1Options(
            d_t=self.d_t,
            new_length_factor=self.new_length_factor,
            mode=self.t1_mode,
            collapse_fraction=T1_RULES[self.t1_rule],
        )

    def validate(self) -> StretchConfig:
        """Raise InvalidParameterError (one line, naming the option) before any work starts.
        The vertex model, relaxation and T1 settings are checked by the engine, where their
        objects are built; the rest here."""

        def positive(name: str) -> None:
            v = getattr(self, name)
            if not is_real(v) or not math.isfinite(v) or v <= 0:
                raise InvalidParameterError(f"{name.replace('_', '-')} must be a finite number > 0, got {v!r}")

        for name in ("length", "width", "step"):
            positive(name)
        if self.step >= 0.2:
            raise InvalidParameterError(f"step is the displacement per step as a fraction of L; {self.step} is >= 0.2")
        if not (is_real(self.max_stretch) and math.isfinite(self.max_stretch) and self.max_stretch > 1 + self.step):
            raise InvalidParameterError(f"max-stretch must exceed 1 + step = {1 + self.step}, got {self.max_stretch!r}")
        steps = (self.max_stretch - 1.0) / self.step
        if 1.0 + self.step == 1.0 or not math.isfinite(steps) or steps > MAX_STEPS:
            # Work that cannot finish (1 + k step == 1 in doubles), or would take far longer
            # than anyone means, refused with the estimate before it starts.
            estimate = (
                f"{steps:.3g} loading steps" if math.isfinite(steps) else "more loading steps than can be counted"
            )
            raise InvalidParameterError(
                f"step {self.step!r} to max-stretch {self.max_stretch} means {estimate} (at most {MAX_STEPS:.0e}: "
                f"~{MAX_STEPS * 0.05 / 3600:.0f} h at 50 ms a step); choose a larger step"
            )
        if self.rate is not None:
            positive("rate")
            if self.solver != "flow":
                raise InvalidParameterError(
                    f"a loading rate needs the flow's physical time (solver='flow'), got solver={self.solver!r}"
                )
            if self.predictor not in (None, "none"):
                raise InvalidParameterError(
                    f"at a finite rate the grip moves alone (predictor 'none'), got predictor={self.predictor!r}"
                )
        if self.path_tol is not None:
            positive("path_tol")
        for name, allowed in (
            ("solver", SOLVERS),
            ("grip", GRIPS),
            ("t1_mode", T1_MODES),
            ("t1_rule", tuple(T1_RULES)),
            ("predictor", PREDICTORS),
        ):
            if name == "predictor" and self.predictor is None:
                continue
            if getattr(self, name) not in allowed:
                raise InvalidParameterError(
                    f"{name.replace('_', '-')} must be one of {', '.join(allowed)}; got {getattr(self, name)!r}"
                )
        positive_int("max-iter", self.max_iter)
        if self.length < 2 or self.width < 1:
            raise InvalidParameterError(
                f"the strip must be at least 2 x 1 (sqrt(A0)), got {self.length} x {self.width}"
            )
        if not isinstance(self.stability, bool):
            raise InvalidParameterError(f"stability must be True or False, got {self.stability!r}")
        if not (is_real(self.perturb_size) and math.isfinite(self.perturb_size) and self.perturb_size >= 0):
            raise InvalidParameterError(f"perturb-size must be a finite number >= 0, got {self.perturb_size!r}")
        int_at_least("perturb-seed", self.perturb_seed, 0)
        if self.perturb_at is not None:
            if not (is_real(self.perturb_at) and 1 < self.perturb_at <= self.max_stretch):
                raise InvalidParameterError(
                    f"perturb-at must be a stretch in (1, max-stretch = {self.max_stretch}], got {self.perturb_at!r}"
                )
            if self.perturb_size == 0:
                raise InvalidParameterError("perturb-at needs a perturb-size > 0 (0 would perturb nothing)")
        if any(not math.isfinite(s) or s < 1 for s in self.snapshot_stretches):
            raise InvalidParameterError(f"snapshot stretches must be >= 1, got {self.snapshot_stretches}")
        for name in ("kappa", "chi", "d_t", "tol", "new_length_factor", "dt"):
            v = getattr(self, name)
            if not (v is None and name == "dt") and not is_real(v):
                # The engine would take a bool as 0 or 1 and a numpy array of one value as it.
                raise InvalidParameterError(f"{name.replace('_', '-')} must be a number, got {v!r}")
        for build in (lambda: self.model, lambda: self.relax_options, lambda: self.t1_options):
            try:
                build()
            except TypeError as exc:  # a value of the wrong type, e.g. a string for kappa
                raise InvalidParameterError(str(exc)) from None
        return self._plain()

    def _plain(self) -> StretchConfig:
        """This config with numpy scalars (np.float32(0.16), np.int64(30), ...) as the Python
        numbers they stand for, so that summaries, checkpoints and resume comparisons see plain
        values; ``self`` when there are none."""
        plain = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (np.integer, np.floating)):
                plain[f.name] = v.item()
            elif isinstance(v, tuple) and any(isinstance(x, (np.integer, np.floating)) for x in v):
                plain[f.name] = tuple(float(x) for x in v)
        return dataclasses.replace(self, **plain) if plain else self
