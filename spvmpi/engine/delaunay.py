"""The first periodic Delaunay triangulation, from ``scipy.spatial.Delaunay`` (Python).

The points plus ghost images within a margin of the box edges are triangulated and the
periodic triangles and their adjacency read off; the margin grows up to a full 3×3 tiling
until the result is valid, and degenerate inputs are retried with a deterministic tie-break.
Length √A0.
"""
from __future__ import annotations

import numpy as np

from spvmpi.engine.tessellation import Topology, count_non_delaunay


def _adjacency(tri: np.ndarray, sh: np.ndarray):
    """Neighbour and opposite-corner arrays from an edge hash. Returns None if an edge
    is not shared by exactly two triangles with matching periodic images."""
    T = tri.shape[0]
    nbr = -np.ones((T, 3), dtype=np.int64)
    opp = -np.ones((T, 3), dtype=np.int64)
    table: dict = {}
    for t in range(T):
        for a in range(3):
            u, v = (a + 1) % 3, (a + 2) % 3
            d = tuple(sh[t, v] - sh[t, u])
            key = (int(tri[t, u]), int(tri[t, v]), int(d[0]), int(d[1]))
            if key in table:
                return None
            table[key] = (t, a)
    for (u, v, dx, dy), (t, a) in table.items():
        partner = table.get((v, u, -dx, -dy))
        if partner is None:
            return None
        nbr[t, a], opp[t, a] = partner
    return nbr, opp


def _periodic_candidates(x: np.ndarray, L: float, margin: float, xtopo: np.ndarray):
    """Triangles of the Delaunay triangulation of the points and their ghost images within
    ``margin`` of the box, one representative per periodic class. Returns (tri, sh)."""
    from scipy.spatial import Delaunay

    pts, idx, shifts = [], [], []
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            p = xtopo + L * np.array([sx, sy], dtype=float)
            keep = np.all((p >= -margin) & (p < L + margin), axis=1)
            pts.append(p[keep])
            idx.append(np.nonzero(keep)[0])
            shifts.append(np.tile([sx, sy], (int(keep.sum()), 1)))
    pts = np.concatenate(pts)
    idx = np.concatenate(idx)
    shifts = np.concatenate(shifts).astype(np.int64)
    simp = Delaunay(pts).simplices
    ci = idx[simp]  # (M, 3) cell indices
    cs = shifts[simp]  # (M, 3, 2)
    # representative: the corner with the smallest (cell, shift) sits in the primary box
    keys = ci * 9 + (cs[..., 0] + 1) * 3 + (cs[..., 1] + 1)
    first = np.argmin(keys, axis=1)
    rows = np.arange(len(simp))
    keep = np.all(cs[rows, first] == 0, axis=1)
    ci, cs = ci[keep], cs[keep]
    # orient counter-clockwise (with the actual positions' orientation of the topology points)
    p = xtopo[ci] + L * cs
    cross = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (
        p[:, 2, 0] - p[:, 0, 0]
    )
    cw = cross < 0
    ci[cw] = ci[cw][:, ::-1]
    cs[cw] = cs[cw][:, ::-1]
    cs = cs - cs[:, :1, :]
    return np.ascontiguousarray(ci, dtype=np.int64), np.ascontiguousarray(cs, dtype=np.int64)


def _tie_breaking_offsets(n: int, scale: float) -> np.ndarray:
    """Deterministic tiny per-cell offsets, the same for every periodic image of a cell.

    Used only to choose the topology of degenerate (co-circular) configurations, such as
    a square lattice; geometry and forces always use the exact positions.
    """
    rng = np.random.default_rng(20180101)
    return scale * rng.uniform(-1.0, 1.0, size=(n, 2))


def build(x: np.ndarray, L: float) -> Topology:
    """Periodic Delaunay triangulation of the points ``x`` (wrapped into [0, L)²).

    Ghost images within a margin of the box edges are added and the margin is grown up to a
    full 3×3 tiling until the result is a valid periodic triangulation (2N triangles, every
    edge shared by two, all counter-clockwise, every edge locally Delaunay). Degenerate
    inputs are retried with a deterministic symbolic tie-break. Raises ValueError when no
    valid periodic triangulation exists (too few cells for the box).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = x.shape[0]
    spacing = L / np.sqrt(n)
    margins = []
    m = 4.0 * spacing
    while m < L:
        margins.append(m)
        m *= 2.0
    margins.append(L)
    for tie_break in (0.0, 1e-9 * spacing):
        xtopo = x if tie_break == 0.0 else x + _tie_breaking_offsets(n, tie_break)
        for margin in margins:
            tri, sh = _periodic_candidates(x, L, margin, xtopo)
            if tri.shape[0] != 2 * n:
                continue
            adj = _adjacency(tri, sh)
            if adj is None:
                continue
            topo = Topology(tri, sh, *adj)
            if count_non_delaunay(x, L, topo.tri, topo.sh, topo.nbr, topo.opp) == 0:
                return topo
    raise ValueError(
        f"no valid periodic Delaunay triangulation of these {n} cells in a box of side {L:g}; "
        "use more cells (N >= 16 at unit density) or check for coincident positions"
    )
