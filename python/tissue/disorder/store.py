"""One disordered run in one ``.npz``: its curve (and the stress on the area-equivalent width),
events, initial tissue and a few snapshots, for the figures (:func:`save_run`, :func:`load_run`)."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .._tissue import Tissue
from ..errors import InvalidTissueError
from ..io import atomic_write
from .analysis import nominal_stress


def save_run(path: str | os.PathLike, result: Any, snapshots: Iterable[float] = ()) -> Path:
    """The curve (``curve_<column>``, with ``curve_nominal_stress`` the stress on the
    area-equivalent width), events (``event_<column>``), initial tissue and the snapshots
    nearest the given stretches (``snap<i>_...``) of a run, in one .npz; read it back with
    :func:`load_run`."""
    arrays: dict[str, Any] = {f"curve_{k}": np.asarray(v) for k, v in result.curve.items()}
    arrays["curve_nominal_stress"] = nominal_stress(result)
    arrays.update({f"event_{k}": np.asarray(v) for k, v in result.events.items()})

    def put(prefix: str, t: Tissue, stretch: float, rearranged: np.ndarray) -> None:
        offsets, flat = t.cells_csr()
        arrays.update(
            {
                f"{prefix}_vertices": t.vertices,
                f"{prefix}_offsets": np.asarray(offsets),
                f"{prefix}_flat": np.asarray(flat),
                f"{prefix}_stretch": np.float64(stretch),
                f"{prefix}_rearranged": np.asarray(rearranged, bool),
            }
        )

    put("snap0", result.initial, 1.0, np.zeros(result.initial.n_cells, bool))
    wanted = [x for x in snapshots if math.isfinite(x)]
    for i, x in enumerate(wanted, start=1):
        if result.snapshots:
            snap = min(result.snapshots, key=lambda sn: abs(sn["stretch"] - x))
            put(f"snap{i}", snap["tissue"], snap["stretch"], snap["rearranged"])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def load_run(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], list[dict[str, Any]]]:
    """(curve, events, snapshots) saved by :func:`save_run`; each snapshot a dict with
    ``stretch``, ``tissue``, ``rearranged`` and ``invalid`` (the first is the initial tissue).
    A snapshot whose cells overlap (``Tissue.from_polygons`` refuses it; ``invalid`` says why)
    comes back as an object with ``vertices`` and ``cells`` only, enough to draw it."""
    with np.load(path) as z:
        curve = {k[6:]: z[k] for k in z.files if k.startswith("curve_")}
        events = {k[6:]: z[k] for k in z.files if k.startswith("event_")}
        snaps = []
        i = 0
        while f"snap{i}_vertices" in z.files:
            off, flat = z[f"snap{i}_offsets"], z[f"snap{i}_flat"]
            cells = [flat[off[c] : off[c + 1]] for c in range(len(off) - 1)]
            try:
                t: Any = Tissue.from_polygons(z[f"snap{i}_vertices"], cells)
                problem = None
            except InvalidTissueError as exc:
                # A run can fold its thread over itself (edges cross) without any check
                # noticing; keep the geometry for drawing.
                t, problem = SimpleNamespace(vertices=z[f"snap{i}_vertices"], cells=cells), str(exc)
            snaps.append(
                {
                    "stretch": float(z[f"snap{i}_stretch"]),
                    "rearranged": z[f"snap{i}_rearranged"],
                    "tissue": t,
                    "invalid": problem,
                }
            )
            i += 1
    return curve, events, snaps
