"""`UniaxialBox`: the engine's uniaxial loading of a periodic box (docs/periodic.md), acting
on a periodic `Tissue` in place: Lx imposed, Ly relaxed to zero transverse stress, with T1s.

A thin wrapper, as :class:`tissue.Scene` is for the scene: it holds the one tissue it acts on; the experiment built on it is :func:`tissue.periodic_uniaxial`.
"""

from __future__ import annotations

from typing import Any

from . import _core
from ._tissue import Tissue
from .errors import InvalidParameterError, busy_aware
from .params import BoxOptions, RelaxOptions, T1Options, VertexModel


@busy_aware
class UniaxialBox:
    """Uniaxial loading of the periodic ``tissue`` and its box under the vertex model
    ``model``, each solve relaxed with ``relax``, T1 transitions ``t1`` (None: off) and the box
    settings ``box``. Building it relaxes the tissue and its box in place to the stress-free
    reference (:attr:`box0`)."""

    def __init__(self, tissue: Tissue, model: VertexModel, relax: RelaxOptions, t1: T1Options | None, box: BoxOptions):
        if not isinstance(tissue, Tissue):
            raise InvalidParameterError(f"tissue must be a tissue.Tissue, got {type(tissue).__name__}")
        self._tissue = tissue
        self._core = _core.PeriodicUniaxial(tissue._core, model, relax, t1, box)

    @property
    def tissue(self) -> Tissue:
        """The periodic tissue the test acts on (fixed for its life)."""
        return self._tissue

    @tissue.setter
    def tissue(self, value: Any) -> None:
        raise InvalidParameterError("the tissue of a UniaxialBox cannot be swapped: build a new one for another tissue")

    @property
    def box0(self) -> tuple[float, float]:
        """(Lx0, Ly0) of the relaxed reference box (sqrt(A0))."""
        return self._core.box0

    def stretch_to(self, lam: float, step: int) -> dict[str, Any]:
        """Impose Lx = ``lam`` Lx0 and relax Ly to zero transverse stress, with T1s: a dict of
        ``box`` (Lx, Ly), ``stress_sum`` (2 x 2, sum_i a_i sigma_i), ``energy``,
        ``transitions``, ``solves``, ``iterations``. ``step`` labels the step's events."""
        return self._core.stretch_to(float(lam), int(step))

    def events(self) -> dict[str, Any]:
        """The transitions so far, as columns (the scene's event log; ``load`` is the stretch)."""
        return self._core.events()
