"""Polygons from other libraries made into one shared-vertex tiling: corners closer than a
tolerance merged, corners lying on a neighbour's side inserted into it, loops of half-edges
chained into cells. Plain numpy and scipy; the Tissue methods that use it do the rest."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .errors import InvalidParameterError, InvalidTissueError


def merge_corners(polygons: list[np.ndarray], merge_tol: float) -> tuple[np.ndarray, list[list[int]]]:
    """(vertices, cells): every polygon's corners ((n, 2) arrays, not closed) as indices into one
    vertex array, corners within ``merge_tol`` of each other (transitively) merged into their
    mean, then corners within ``merge_tol`` of another cell's side inserted into that side (a
    T-junction, where one cell's corner lies on its neighbour's straight side). A cell left with
    fewer than 3 distinct corners raises InvalidTissueError naming it."""
    if not merge_tol >= 0:
        raise InvalidParameterError(f"merge_tol must be >= 0, got {merge_tol!r}")
    sizes = [len(p) for p in polygons]
    pts = np.concatenate(polygons) if polygons else np.zeros((0, 2))
    label = np.arange(len(pts))
    if merge_tol > 0 and len(pts):
        # Union-find over the pairs closer than merge_tol.
        def root(i: int) -> int:
            while label[i] != i:
                label[i] = label[label[i]]
                i = label[i]
            return i

        for i, j in cKDTree(pts).query_pairs(merge_tol):
            ri, rj = root(i), root(j)
            if ri != rj:
                label[max(ri, rj)] = min(ri, rj)
        label = np.array([root(i) for i in range(len(pts))])
    else:
        # Exactly equal corners are one vertex even without a tolerance.
        _, first = np.unique(pts, axis=0, return_inverse=True)
        label = np.asarray(first).reshape(-1)
    uniq, index = np.unique(label, return_inverse=True)
    verts = np.zeros((len(uniq), 2))
    np.add.at(verts, index, pts)
    verts /= np.bincount(index, minlength=len(uniq))[:, None]
    cells, start = [], 0
    for c, n in enumerate(sizes):
        loop = [int(v) for v in index[start : start + n]]
        start += n
        loop = [v for k, v in enumerate(loop) if v != loop[k - 1]] if len(loop) > 1 else loop
        if len(set(loop)) < 3:
            raise InvalidTissueError(
                f"polygon {c} has fewer than 3 distinct corners once corners closer than "
                f"merge_tol={merge_tol} are merged; lower merge_tol or drop it"
            )
        cells.append(loop)
    if merge_tol > 0:
        tree = cKDTree(verts)
        cells = [_insert_on_sides(verts, tree, cell, merge_tol) for cell in cells]
    return verts, cells


def _insert_on_sides(verts: np.ndarray, tree: cKDTree, cell: list[int], tol: float) -> list[int]:
    """``cell`` with every vertex that lies within ``tol`` of the inside of one of its sides
    inserted there, in order along the side."""
    out: list[int] = []
    for k, a in enumerate(cell):
        b = cell[(k + 1) % len(cell)]
        out.append(a)
        pa, pb = verts[a], verts[b]
        d = pb - pa
        length = float(np.hypot(*d))
        if length == 0:
            continue
        near = tree.query_ball_point((pa + pb) / 2, length / 2 + tol)
        hits = []
        for v in near:
            if v in (a, b) or v in cell:
                continue
            t = float(np.dot(verts[v] - pa, d)) / length**2
            w = verts[v] - pa
            dist = abs(float(d[0] * w[1] - d[1] * w[0])) / length
            if 0 < t < 1 and dist <= tol:
                hits.append((t, v))
        out.extend(v for _, v in sorted(hits))
    return out


def chain_loops(srce: np.ndarray, trgt: np.ndarray, face: np.ndarray) -> dict[int, list[int]]:
    """The corners of every face in order, from half-edges (srce -> trgt, belonging to face):
    tyssue's edge table. InvalidTissueError for a face whose half-edges are not one loop."""
    loops: dict[int, list[int]] = {}
    for f in np.unique(face):
        sel = face == f
        nxt = dict(zip(srce[sel].tolist(), trgt[sel].tolist()))
        if len(nxt) != int(sel.sum()):
            raise InvalidTissueError(f"face {f} leaves a vertex by two of its edges")
        v0 = int(srce[sel][0])
        loop, v = [v0], nxt[v0]
        while v != v0:
            if v not in nxt or len(loop) > len(nxt):
                raise InvalidTissueError(f"the edges of face {f} do not close into one loop")
            loop.append(int(v))
            v = nxt[v]
        if len(loop) != len(nxt):
            raise InvalidTissueError(f"the edges of face {f} form more than one loop")
        loops[int(f)] = loop
    return loops


def signed_area(p: np.ndarray) -> float:
    """Shoelace area of a polygon, positive when counterclockwise."""
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
