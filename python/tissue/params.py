"""The parameters of a simulation as small validated objects, each default written once, in the
core: the vertex model of Eq (2), the relaxation options, the T1 options and the periodic box's
options.

They are the engine's own types (``tissue._core``), so a value is checked once, where it is
built, and the same object goes to every call. Each takes keywords only for its settings, with
``None`` meaning the core's default:

>>> tissue.VertexModel(kappa=0.16, chi=3.7)                         # doctest: +SKIP
>>> tissue.RelaxOptions(solver="lbfgs", tol=1e-10)                  # doctest: +SKIP
>>> tissue.T1Options(d_t=0.1, mode="simultaneous")                  # doctest: +SKIP

Every function that takes a vertex model also takes the plain ``kappa, chi`` pair.
"""

from __future__ import annotations

from typing import Any

from ._core import SOLVER_NAMES, BoxOptions, RelaxOptions, T1Options, VertexModel
from ._validate import check_keywords
from .errors import InvalidParameterError

__all__ = [
    "BoxOptions",
    "DEFAULT_RELAX",
    "DEFAULT_T1",
    "D_T",
    "PAPER_KAPPA",
    "PAPER_CHI",
    "DISORDER_CHI",
    "RelaxOptions",
    "T1Options",
    "VertexModel",
    "SOLVERS",
    "T1_MODES",
    "vertex_model",
    "relax_options",
    "t1_options",
]

#: The core's defaults, for every layer that needs one (a default is written once, in the core).
DEFAULT_RELAX: RelaxOptions = RelaxOptions()
DEFAULT_T1: T1Options = T1Options()
#: The paper's T1 threshold edge length d_T (sqrt(A0)).
D_T: float = DEFAULT_T1.d_t
#: The paper's vertex model (Sec 3): rigidity ratio kappa and the shape index of its ordered
#: strips, and the shape index of its disordered ones (Sec 5). The experiments' defaults.
PAPER_KAPPA: float = 0.16
PAPER_CHI: float = 3.7
DISORDER_CHI: float = 3.5
#: Relaxation solvers (docs/performance.md has the measurements that chose the default).
SOLVERS: tuple[str, ...] = tuple(SOLVER_NAMES)

#: How the short edges found after one relaxation are transformed (docs/topology.md).
T1_MODES: tuple[str, ...] = ("sequential", "simultaneous")


def _build(cls: type, what: str, settings: dict[str, Any]) -> Any:
    check_keywords(what, settings, settings_of(cls))
    try:
        return cls(**settings)
    except (TypeError, OverflowError) as exc:  # an unknown keyword, a value of the wrong type or size
        raise InvalidParameterError(f"{what}: {exc}") from None


def vertex_model(model: Any, chi: Any = None) -> VertexModel:
    """A :class:`VertexModel` from one (returned as is) or from ``kappa, chi`` numbers."""
    if isinstance(model, VertexModel):
        if chi is not None:
            raise InvalidParameterError("give either a VertexModel or kappa and chi, not a VertexModel and chi")
        return model
    if chi is None:
        raise InvalidParameterError(
            f"a vertex model needs kappa and chi (or a tissue.VertexModel), got kappa={model!r} alone"
        )
    return _build(VertexModel, "vertex model", {"kappa": model, "chi": chi})


def relax_options(options: RelaxOptions | None = None, *, name: str = "options", **settings: Any) -> RelaxOptions:
    """``options``, or :class:`RelaxOptions` built from ``settings`` (solver, tol, max_iter,
    dt); not both. ``name`` is the caller's name for ``options``, for the error message."""
    if options is None:
        return _build(RelaxOptions, "relaxation options", settings)
    if not isinstance(options, RelaxOptions):
        raise InvalidParameterError(f"{name} must be a tissue.RelaxOptions, got {type(options).__name__}")
    if settings:
        raise InvalidParameterError(f"give {name}=RelaxOptions(...) or its settings ({', '.join(settings)}), not both")
    return options


def t1_options(t1: bool | T1Options | None, **settings: Any) -> T1Options | None:
    """The T1 options of a scene: ``True`` the defaults (or :class:`T1Options` built from
    ``settings``: d_t, new_length_factor, mode, max_per_solve, collapse_fraction), ``False`` or
    ``None`` no transitions, or a :class:`T1Options`."""
    if t1 is True:
        return _build(T1Options, "T1 options", settings)
    if settings:
        given = ", ".join(settings)
        if isinstance(t1, T1Options):
            raise InvalidParameterError(f"give t1=T1Options(...) or its settings ({given}), not both")
        raise InvalidParameterError(f"T1 settings ({given}) given with t1={t1!r}: transitions are off")
    if t1 is False or t1 is None:
        return None
    if not isinstance(t1, T1Options):
        raise InvalidParameterError(f"t1 must be True, False or a tissue.T1Options, got {t1!r}")
    return t1


def settings_of(cls: type) -> frozenset[str]:
    """The setting names an options class takes (its public attributes, read from the class
    itself, so they are written nowhere else)."""
    return frozenset(name for name in dir(cls) if not name.startswith("_"))
