"""A plain vectorised numpy implementation of Eq (2) and its forces (Eq 3).

It exists to check the Rust kernel independently and to measure what the Rust core buys
(benchmarks/forces_vs_numpy.py). Same units and conventions as :meth:`Tissue.forces`.
"""

from __future__ import annotations

import numpy as np


class NumpyVertexModel:
    """Forces of Eq (2) for fixed topology: cells given as CSR (offsets, flat vertex indices)."""

    def __init__(self, offsets: np.ndarray, flat: np.ndarray, n_vertices: int):
        offsets = np.asarray(offsets, dtype=np.int64)
        flat = np.asarray(flat, dtype=np.int64)
        n = np.diff(offsets)
        self.cell = np.repeat(np.arange(len(n)), n)  # cell of each corner
        nxt = np.arange(len(flat)) + 1
        nxt[offsets[1:] - 1] = offsets[:-1]
        prv = np.arange(len(flat)) - 1
        prv[offsets[:-1]] = offsets[1:] - 1
        self.v, self.vn, self.vp = flat, flat[nxt], flat[prv]
        self.n_cells, self.n_vertices = len(n), n_vertices

    @classmethod
    def from_tissue(cls, tissue) -> NumpyVertexModel:
        """The model on ``tissue``'s cells (its current topology)."""
        offsets, flat = tissue.cells_csr()
        return cls(offsets, flat, tissue.n_vertices)

    def geometry(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(areas in A0, perimeters in sqrt(A0)) of every cell at positions ``x`` (V, 2)."""
        p, q = x[self.v], x[self.vn]
        o = x[self.v[np.r_[0, np.flatnonzero(np.diff(self.cell)) + 1]]][self.cell]  # first vertex
        a, b = p - o, q - o
        area = np.bincount(self.cell, a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], self.n_cells) / 2
        perim = np.bincount(self.cell, np.linalg.norm(q - p, axis=1), self.n_cells)
        return area, perim

    def energy(self, x: np.ndarray, kappa: float, chi: float) -> float:
        """Total energy of Eq (2), in K_A A0^2."""
        a, p = self.geometry(x)
        return float(0.5 * ((a - 1) ** 2 + kappa * (p - chi) ** 2).sum())

    def forces(self, x: np.ndarray, kappa: float, chi: float) -> np.ndarray:
        """(V, 2) forces -dE/dx of Eq (3), in K_A A0^(3/2)."""
        a, p = self.geometry(x)
        pressure, tension = (a - 1)[self.cell], (kappa * (p - chi))[self.cell]
        r, rp, rn = x[self.v], x[self.vp], x[self.vn]
        da = 0.5 * np.column_stack([rn[:, 1] - rp[:, 1], rp[:, 0] - rn[:, 0]])
        d1, d2 = r - rp, r - rn
        dp = d1 / np.linalg.norm(d1, axis=1)[:, None] + d2 / np.linalg.norm(d2, axis=1)[:, None]
        g = pressure[:, None] * da + tension[:, None] * dp
        return -np.column_stack(
            [
                np.bincount(self.v, g[:, 0], self.n_vertices),
                np.bincount(self.v, g[:, 1], self.n_vertices),
            ]
        )
