"""tissue: fast, accurate vertex-model simulations of epithelial tissue mechanics.

Reproduces and extends He & Xue, "Necking of epithelial tissues with cellular topological
transition". Units: A0 = 1 (areas), sqrt(A0) (lengths), K_A A0^2 (energies), K_A A0 (stresses,
tension positive).
"""

import importlib
from typing import Any

from . import (
    defects,
    disorder,
    errors,
    io,
    measure,
    params,
    periodic,
    specimens,
    stability,
    sweep,
    tensile,
    theory,
    threads,
)
from ._core import __version__
from ._tissue import Relaxation, Tissue
from .builders import (
    from_periodic_polygons,
    hexagonal_patch,
    hexagonal_periodic,
    hexagonal_periodic_rotated,
    hexagonal_strip,
    voronoi_tissue,
)
from .errors import (
    CheckpointError,
    ConvergenceError,
    InvalidParameterError,
    InvalidTissueError,
    InvertedCellError,
    NonFiniteError,
    NumericalError,
    StorageError,
    TheoryError,
    ThreadPoolError,
    TissueBusyError,
    TissueError,
    TissueFileNotFoundError,
    TopologyError,
)
from .io import export_vtk, load, read_trajectory, save, write_trajectory
from .params import BoxOptions, RelaxOptions, T1Options, VertexModel
from .periodic import PeriodicResult, periodic_uniaxial
from .scene import Scene
from .specimens import cut_from_lattice, hexagonal_dogbone, notched_strip
from .tensile import StretchConfig, StretchResult, load_frames, load_run, uniaxial_stretch
from .threads import set_num_threads

__all__ = [
    "__version__",
    "errors",
    "defects",
    "disorder",
    "io",
    "measure",
    "params",
    "stability",
    "plotting",
    "sweep",
    "tensile",
    "theory",
    "threads",
    "set_num_threads",
    "Tissue",
    "Relaxation",
    "Scene",
    "VertexModel",
    "RelaxOptions",
    "T1Options",
    "BoxOptions",
    "load",
    "read_trajectory",
    "write_trajectory",
    "export_vtk",
    "save",
    "StretchConfig",
    "StretchResult",
    "uniaxial_stretch",
    "load_run",
    "load_frames",
    "hexagonal_patch",
    "hexagonal_strip",
    "voronoi_tissue",
    "specimens",
    "hexagonal_dogbone",
    "notched_strip",
    "cut_from_lattice",
    "from_periodic_polygons",
    "periodic",
    "PeriodicResult",
    "hexagonal_periodic",
    "hexagonal_periodic_rotated",
    "periodic_uniaxial",
    "StorageError",
    "TissueBusyError",
    "TissueError",
    "TissueFileNotFoundError",
    "InvalidTissueError",
    "InvalidParameterError",
    "TopologyError",
    "ConvergenceError",
    "NumericalError",
    "NonFiniteError",
    "InvertedCellError",
    "TheoryError",
    "CheckpointError",
    "ThreadPoolError",
]

#: Submodules imported on first use (SPEC 1 lazy loading): plotting pulls in matplotlib, which
#: `import tissue` alone should not pay for.
_LAZY = ("plotting", "cli")


def __getattr__(name: str) -> Any:
    """``tissue.plotting`` and ``tissue.cli`` on first access."""
    if name in _LAZY:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'tissue' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public names, the lazy submodules included."""
    return sorted([*globals(), *_LAZY])
