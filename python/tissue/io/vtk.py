"""VTK export for ParaView: one ``.vtu`` per frame and a ``.pvd`` collection with the
stretch as time (docs/formats.md)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from .._tissue import Tissue
from .atomic import atomic_write
from .snapshots import _snapshot_fields
from .trajectories import _frame_dict, _result_parts, read_trajectory


def _frames_of(source: Any) -> list[dict[str, Any]]:
    if isinstance(source, Tissue):
        return [{"stretch": 1.0, "step": 0, "tissue": source}]
    if isinstance(source, (str, os.PathLike)):
        return list(read_trajectory(source))
    if hasattr(source, "snapshots") and hasattr(source, "summary"):
        return _result_parts(source)[0]
    if isinstance(source, Mapping):
        return [dict(source)]
    return list(source)


def vtk_mesh(tissue: Tissue, cell_stress: np.ndarray | None = None, rearranged: np.ndarray | None = None) -> Any:
    """One tissue as a ``meshio.Mesh``: points (V, 3) with z = 0; cells as ``"polygon"``
    blocks, one per run of consecutive cells with the same side count, so the VTK cell order is
    the tissue's cell order; cell_data ``area``, ``perimeter``, ``side_count`` and, if given,
    ``sigma_xx``, ``sigma_xy``, ``sigma_yy`` and ``rearranged`` (uint8); and, for a tissue
    whose cells have their own mechanics, ``area_stiffness``, ``area0``, ``kappa`` and ``chi``
    (the first two 1 where a cell takes the model's, the last two NaN there). A periodic
    tissue's cells are drawn unwrapped, one point per vertex image they use (point_data
    ``vertex``: the tissue's vertex of each point), so each polygon has the cell's own area."""
    fields = _snapshot_fields(tissue, cell_stress, rearranged, readable=False)
    v, off, flat = fields["vertices"], fields["cell_offsets"], fields["cell_vertices"]
    point_data = {}
    if "corner_images" in fields:
        # A periodic tissue: a cell drawn from the stored (wrapped) positions would span the box.
        # Each cell is drawn from its unwrapped corners instead; one point per (vertex, image)
        # pair, so cells that meet in one image share their points. point_data["vertex"] names
        # the tissue's vertex of each point.
        pairs = np.column_stack([flat, fields["corner_images"]])
        unique, flat = np.unique(pairs, axis=0, return_inverse=True)
        flat = flat.reshape(-1)
        v = v[unique[:, 0]] + unique[:, 1:] * fields["periodic_box"]
        point_data["vertex"] = unique[:, 0].astype(np.int64)
    points = np.column_stack([v, np.zeros(len(v))])
    sides = np.diff(off)
    # Runs of equal side count: meshio wants equal-size blocks and reads runs back the same way.
    starts = np.flatnonzero(np.r_[True, sides[1:] != sides[:-1]])
    ends = np.r_[starts[1:], len(sides)]
    blocks = []
    for a, b in zip(starts, ends):
        n = int(sides[a])
        blocks.append(("polygon", flat[off[a] : off[b]].reshape(b - a, n)))
    per_cell: dict[str, np.ndarray] = {
        "area": tissue.areas(),
        "perimeter": tissue.perimeters(),
        "side_count": sides.astype(np.int64),
    }
    if "cell_stress" in fields:
        s = fields["cell_stress"]
        per_cell.update(sigma_xx=s[:, 0, 0], sigma_xy=s[:, 0, 1], sigma_yy=s[:, 1, 1])
    if "rearranged" in fields:
        per_cell["rearranged"] = fields["rearranged"].astype(np.uint8)
    if tissue.own_cell_parameters():
        per_cell.update(tissue.cell_parameters())
    cell_data = {name: [np.ascontiguousarray(arr[a:b]) for a, b in zip(starts, ends)] for name, arr in per_cell.items()}
    return meshio.Mesh(points, blocks, point_data=point_data, cell_data=cell_data)


def export_vtk(path: str | os.PathLike, frames: Any) -> Path:
    """Export frames to VTK for ParaView: one ``.vtu`` per frame (see :func:`vtk_mesh`) and a
    ``.pvd`` collection listing them with ``timestep = stretch``; returns the ``.pvd`` path.

    ``path`` is either a ``.pvd`` file (the ``.vtu`` files go beside it as
    ``<stem>_000000.vtu``, ...) or a folder (``<folder>/tissue.pvd`` and
    ``<folder>/tissue_000000.vtu``, ...). ``frames`` is a :class:`StretchResult`, a list of frame
    dicts (``stretch``, ``step``, ``tissue``, optional ``cell_stress``, ``rearranged``), a
    :class:`Tissue`, or the path of a trajectory or snapshot file. Every file is written
    atomically; the ``.pvd`` last, so it only ever lists complete ``.vtu`` files.
    """
    path = Path(path)
    pvd = path if path.suffix.lower() == ".pvd" else path / "tissue.pvd"
    stem = pvd.stem
    entries = []
    for i, frame in enumerate(_frames_of(frames)):
        fr = _frame_dict(i, frame)
        mesh = vtk_mesh(fr["tissue"], fr["cell_stress"], fr["rearranged"])
        name = f"{stem}_{i:06d}.vtu"
        atomic_write(pvd.parent / name, lambda tmp, m=mesh: meshio.write(tmp, m, file_format="vtu"))
        entries.append((fr["stretch"], fr["step"], name))
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for stretch, step, name in entries:
        lines.append(
            f'    <DataSet timestep="{stretch!r}" group="" part="0" file={quoteattr(name)}/>  <!-- step {step} -->'
        )
    lines += ["  </Collection>", "</VTKFile>", ""]
    return atomic_write(pvd, lambda tmp: Path(tmp).write_text("\n".join(lines), encoding="utf-8"))
