"""Disordered tissues and how they neck (Section 5, Figs 10, 11, S1, S2).

- :mod:`.build`: :func:`voronoi_strip`, a disordered strip (Voronoi tessellation, length along
  the load axis x) relaxed with T1s to its stress-free state;
- :mod:`.analysis`: the numbers of a :class:`tissue.StretchResult`: :func:`bifurcation` (the
  load maximum), :func:`thread_stretch` (the necked region has collapsed to a thread),
  :func:`propagation_stress`, :func:`neck_position`, :func:`count_necks`,
  :func:`failure_mode` ("catastrophic" or "propagating") and :func:`analyse`, which gathers
  them into one flat dict of scalars;
- :mod:`.runs`: :func:`ensemble` runs many samples through :func:`tissue.sweep.run`, one
  :func:`sample_run` each; :func:`ordered_run` is the hexagonal reference;
- :mod:`.store`: one run's curve and snapshots in one file (:func:`save_run`, :func:`load_run`).

Rules and thresholds, and the numbers that chose them, are in docs/disorder.md. Units: lengths
in sqrt(A0), stresses in K_A A0 (tension positive).
"""

from ..grips import grip_coverage
from ..measure import cell_length, cell_width, defect_statistics, mean_width
from .analysis import (
    BIFURCATION_DROP,
    CATASTROPHIC_STRETCH,
    MODES,
    NECK_MIN_BINS,
    NECK_WIDTH_FRACTION,
    PROPAGATION_SKIP,
    THREAD_CELLS,
    analyse,
    analyse_curve,
    bifurcation,
    classify_failure,
    count_necks,
    failure_mode,
    neck_position,
    necked_regions,
    nominal_stress,
    propagation_stress,
    thread_stretch,
    width_profile,
)
from .build import voronoi_strip
from .runs import SAMPLE_DEFAULTS, ensemble, ordered_run, sample_key, sample_run
from .store import load_run, save_run

__all__ = [
    "BIFURCATION_DROP",
    "CATASTROPHIC_STRETCH",
    "MODES",
    "NECK_MIN_BINS",
    "NECK_WIDTH_FRACTION",
    "PROPAGATION_SKIP",
    "SAMPLE_DEFAULTS",
    "THREAD_CELLS",
    "analyse",
    "analyse_curve",
    "bifurcation",
    "cell_length",
    "cell_width",
    "classify_failure",
    "count_necks",
    "defect_statistics",
    "ensemble",
    "failure_mode",
    "grip_coverage",
    "load_run",
    "mean_width",
    "neck_position",
    "necked_regions",
    "nominal_stress",
    "ordered_run",
    "propagation_stress",
    "sample_key",
    "sample_run",
    "save_run",
    "thread_stretch",
    "voronoi_strip",
    "width_profile",
]
