"""Voronoi geometry of the cells from the periodic Delaunay triangulation.

Each triangle t of the Delaunay triangulation is dual to one Voronoi vertex h_t, its
circumcentre. For corner a (cell i) we store ``d[t, a] = h_t − r_i``, the vector from the cell
centre to that vertex, which does not depend on the periodic image used. Going
counter-clockwise around cell i, the vertex after h_t is the circumcentre of the triangle across
the edge opposite corner a+1, and the vertex before is across the edge opposite corner a+2.

Areas and perimeters follow from the shoelace formula over each cell's Voronoi polygon:
A_i = ½ Σ_v d_v × d_{v+1},  P_i = Σ_v |d_{v+1} − d_v|  (lengths in √A0, areas in A0).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .tessellation import _circumcentre, corner_vector


@njit(cache=True, error_model="numpy")
def circumcentres(x, L, tri, sh, d):
    """Fill ``d[t, a] = h_t − r_{t,a}`` for every triangle (h_t its circumcentre)."""
    for t in range(tri.shape[0]):
        bx, by = corner_vector(x, L, tri, sh, t, 1)
        cx, cy = corner_vector(x, L, tri, sh, t, 2)
        _circumcentre(bx, by, cx, cy, d, t)


@njit(cache=True, error_model="numpy")
def circumcentres_of(x, L, tri, sh, d, touched, nt, dirty):
    """Recompute ``d`` for the ``nt`` triangles listed in ``touched`` and clear their marks."""
    for j in range(nt):
        t = touched[j]
        bx, by = corner_vector(x, L, tri, sh, t, 1)
        cx, cy = corner_vector(x, L, tri, sh, t, 2)
        _circumcentre(bx, by, cx, cy, d, t)
        dirty[t] = False


@njit(cache=True, error_model="numpy")
def cell_shapes(tri, nbr, opp, d, area, perim, evec, eunit):
    """Areas, perimeters and the Voronoi edges, visiting each Delaunay edge once.

    The Voronoi edge dual to the Delaunay edge opposite corner a of triangle t joins h_t to
    h_{t'} (t' = nbr[t, a]); ``evec[t, a] = h_{t'} − h_t`` and ``eunit[t, a]`` is its unit
    vector (zero for a degenerate, zero-length edge), and ``evec[t', b] = −evec[t, a]``. The
    edge is counter-clockwise (h_t → h_t') for the cell at corner a+2 and clockwise for the
    cell at corner a+1, which gives their shoelace contributions ½ d × evec.
    """
    area[:] = 0.0
    perim[:] = 0.0
    for t in range(tri.shape[0]):
        for a in range(3):
            tn = nbr[t, a]
            b = opp[t, a]
            if tn < t or (tn == t and b < a):
                continue
            a1 = a + 1 if a < 2 else 0
            a2 = a + 2 if a < 1 else a - 1
            b2 = b + 2 if b < 1 else b - 1
            i = tri[t, a1]  # clockwise side
            j = tri[t, a2]  # counter-clockwise side
            ex = d[tn, b2, 0] - d[t, a1, 0]
            ey = d[tn, b2, 1] - d[t, a1, 1]
            length = np.sqrt(ex * ex + ey * ey)
            inv = 1.0 / length if length > 1e-14 else 0.0
            evec[t, a, 0] = ex
            evec[t, a, 1] = ey
            evec[tn, b, 0] = -ex
            evec[tn, b, 1] = -ey
            eunit[t, a, 0] = ex * inv
            eunit[t, a, 1] = ey * inv
            eunit[tn, b, 0] = -ex * inv
            eunit[tn, b, 1] = -ey * inv
            perim[i] += length
            perim[j] += length
            area[j] += 0.5 * (d[t, a2, 0] * ey - d[t, a2, 1] * ex)
            area[i] -= 0.5 * (d[t, a1, 0] * ey - d[t, a1, 1] * ex)


@njit(cache=True, error_model="numpy")
def neighbor_counts(tri, n):
    """Number of Voronoi sides of each cell (= Delaunay triangles around it); Σ = 6N."""
    out = np.zeros(n, dtype=np.int64)
    for t in range(tri.shape[0]):
        for a in range(3):
            out[tri[t, a]] += 1
    return out


def regular_polygon_shape_index(n_sides: int) -> float:
    """Shape index P/√A of a regular n-gon, 2√(n tan(π/n)) (hexagon 3.7224)."""
    return float(2.0 * np.sqrt(n_sides * np.tan(np.pi / n_sides)))
