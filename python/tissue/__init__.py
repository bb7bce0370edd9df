"""tissue: fast, accurate vertex-model simulations of epithelial tissue mechanics.

Reproduces and extends He & Xue, "Necking of epithelial tissues with cellular topological
transition". Units: A0 = 1 (areas), sqrt(A0) (lengths), K_A A0^2 (energies), K_A A0 (stresses,
tension positive).
"""

from . import errors, io, plotting, sweep, theory
from ._core import __version__
from ._tissue import Tissue
from .scene import Scene
from .io import export_vtk, load, read_trajectory, save, write_trajectory
from .tensile import StretchConfig, StretchResult, uniaxial_stretch
from .builders import hexagonal_patch, hexagonal_strip, voronoi_tissue
from .periodic import PeriodicResult, hexagonal_periodic, hexagonal_periodic_rotated, periodic_uniaxial
from .errors import (
    ConvergenceError,
    InvalidParameterError,
    InvalidTissueError,
    InvertedCellError,
    NonFiniteError,
    NumericalError,
    TissueError,
    TopologyError,
)

__all__ = [
    "__version__",
    "errors",
    "Tissue",
    "Scene",
    "load",
    "read_trajectory",
    "write_trajectory",
    "export_vtk",
    "save",
    "StretchConfig",
    "StretchResult",
    "uniaxial_stretch",
    "hexagonal_patch",
    "hexagonal_strip",
    "voronoi_tissue",
    "periodic",
    "PeriodicResult",
    "hexagonal_periodic",
    "hexagonal_periodic_rotated",
    "periodic_uniaxial",
    "TissueError",
    "InvalidTissueError",
    "InvalidParameterError",
    "TopologyError",
    "ConvergenceError",
    "NumericalError",
    "NonFiniteError",
    "InvertedCellError",
]
