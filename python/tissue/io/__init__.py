"""Files of tissues and runs: snapshots (``.npz`` or HDF5), trajectories, VTK export for
ParaView, and checkpoints of long runs; every file written atomically (docs/formats.md).

- :mod:`.snapshots`: one tissue with its per-cell fields (:func:`save`, :func:`load`,
  :func:`load_snapshot`), and the checked readers of every tissue file;
- :mod:`.trajectories`: many frames of one run in one file;
- :mod:`.vtk`: ``.vtu`` + ``.pvd`` for ParaView;
- :mod:`.checkpoints`: the exact engine state of an unfinished run, for ``--resume``;
- :mod:`.run_folder`: a tensile run's results (:class:`~tissue.StretchResult`) and its folder
  (curve.csv, events.csv, summary.json, snapshots, frames; :func:`~tissue.load_run`);
- :mod:`.atomic`: the atomic write and the JSON encoder they all use.
"""

from . import checkpoints, run_folder
from .atomic import atomic_write, folder_lock, json_default, remove_stale_temporaries
from .snapshots import (
    FORMAT,
    HDF5_SUFFIXES,
    TRAJECTORY_FORMAT,
    TRAJECTORY_VERSION,
    VERSION,
    load,
    load_snapshot,
    reseal_h5,
    save,
)
from .trajectories import Trajectory, read_trajectory, result_to_trajectory, write_trajectory
from .vtk import export_vtk, vtk_mesh

__all__ = [
    "FORMAT",
    "HDF5_SUFFIXES",
    "TRAJECTORY_FORMAT",
    "TRAJECTORY_VERSION",
    "VERSION",
    "Trajectory",
    "atomic_write",
    "checkpoints",
    "export_vtk",
    "folder_lock",
    "json_default",
    "load",
    "load_snapshot",
    "read_trajectory",
    "remove_stale_temporaries",
    "reseal_h5",
    "result_to_trajectory",
    "run_folder",
    "save",
    "vtk_mesh",
    "write_trajectory",
]
