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

from spvmpi.engine.jit import kernel
from spvmpi.engine.prefilter import (
    circumcentre_offsets,
    circumcentres_inverted,
    corner_cross,
    may_not_be_delaunay,
    voronoi_edge,
)
from spvmpi.engine.tessellation import (
    corner_vectors,
    next_around,
    prev_corner,
    push_edge,
)


@kernel
def circumcentres(x, L, tri, sh, d):
    """Fill ``d[t, a] = h_t − r_{t,a}`` (flat (6T,), :data:`spvmpi.engine.tessellation.FLAT`) for
    every triangle (h_t its circumcentre)."""
    x1 = x.reshape(-1)
    tri1 = tri.reshape(-1)
    sh1 = sh.reshape(-1)
    for t in range(tri.shape[0]):
        bx, by, cx, cy = corner_vectors(x1, L, tri1, sh1, t)
        circumcentre_offsets(bx, by, cx, cy, d, t)


@kernel
def circumcentres_of(x, L, tri, sh, d, touched, nt, dirty):
    """Recompute ``d`` for the ``nt`` triangles listed in ``touched`` and clear their marks."""
    x1 = x.reshape(-1)
    tri1 = tri.reshape(-1)
    sh1 = sh.reshape(-1)
    for j in range(nt):
        t = touched[j]
        bx, by, cx, cy = corner_vectors(x1, L, tri1, sh1, t)
        circumcentre_offsets(bx, by, cx, cy, d, t)
        dirty[t] = False


@kernel
def half_edge(tri1, nbr1, opp1, d, evec, eunit, t, a):
    """The Voronoi edge dual to the Delaunay edge opposite corner a of triangle t, seen from
    the cell j at corner a+2, for which it runs counter-clockwise from h_t to h_t'
    (t' = nbr[t, a]). Stores ``evec[t, a] = h_t' − h_t`` and its unit vector ``eunit[t, a]``
    (zero for a degenerate, zero-length edge); returns (j, |e|, d_j × e): the edge's share of
    j's perimeter, and twice its share of j's shoelace area. Flat arrays and views
    (:data:`spvmpi.engine.tessellation.FLAT`)."""
    a2 = prev_corner(a)
    ex, ey = voronoi_edge(nbr1, opp1, d, t, a)
    length = np.sqrt(ex * ex + ey * ey)
    inv = 1.0 / length if length > 1e-14 else 0.0
    k = 6 * t + 2 * a
    evec[k] = ex
    evec[k + 1] = ey
    eunit[k] = ex * inv
    eunit[k + 1] = ey * inv
    return tri1[3 * t + a2], length, corner_cross(d, 6 * t + 2 * a2, ex, ey)


@kernel
def _shapes_pass(tri, nbr, opp, d, area, perim, evec, eunit, stack, check):
    """Areas, perimeters and the Voronoi edges of all cells from the half-edges in the order
    (t, a) (see :func:`half_edge`; each cell j gets one half-edge per triangle around it).
    With ``check``, also the Delaunay pre-filter (:func:`may_not_be_delaunay`) of each edge
    at its half-edge in the lower-numbered triangle, pushing the edges to test onto
    ``stack``; returns the number of stack entries, −1 when the stack is full."""
    tri1 = tri.reshape(-1)
    nbr1 = nbr.reshape(-1)
    opp1 = opp.reshape(-1)
    area[:] = 0.0
    perim[:] = 0.0
    nflag = 0
    for t in range(tri.shape[0]):
        for a in range(3):
            j, length, cross = half_edge(tri1, nbr1, opp1, d, evec, eunit, t, a)
            perim[j] += length
            area[j] += 0.5 * cross
            if check:
                m = 6 * t + 2 * prev_corner(a)
                if may_not_be_delaunay(cross, d[m], d[m + 1]) and nbr1[3 * t + a] >= t:
                    nflag = push_edge(stack, nflag, t, a)
                    if nflag < 0:
                        return -1
    return nflag


@kernel
def cell_shapes(tri, nbr, opp, d, area, perim, evec, eunit):
    """Areas, perimeters and the Voronoi edges of all cells (:func:`_shapes_pass`)."""
    _shapes_pass(tri, nbr, opp, d, area, perim, evec, eunit, np.empty(0, dtype=np.int64), False)


@kernel
def cell_shapes_of(tri, nbr, opp, d, area, perim, evec, eunit, touched, nt, mark, cells, ring):
    """Update :func:`cell_shapes` after the circumcentres of the ``nt`` triangles in
    ``touched`` changed (by flips): their half-edges and the twins, then the area and
    perimeter of every cell at their corners, summed in the order of the full pass so that
    the result is bit-identical to :func:`cell_shapes`. ``mark`` (N,) bool all False,
    ``cells`` (N, 3) and ``ring`` (T,) int are scratch."""
    tri1 = tri.reshape(-1)
    nbr1 = nbr.reshape(-1)
    opp1 = opp.reshape(-1)
    nc = 0
    for k in range(nt):
        t = touched[k]
        for a in range(3):
            half_edge(tri1, nbr1, opp1, d, evec, eunit, t, a)
            half_edge(tri1, nbr1, opp1, d, evec, eunit, nbr[t, a], opp[t, a])
            i = tri[t, a]
            if not mark[i]:
                mark[i] = True
                cells[nc, 0] = i
                cells[nc, 1] = t
                cells[nc, 2] = a
                nc += 1
    for k in range(nc):
        j = cells[k, 0]
        mark[j] = False
        # walk counter-clockwise around j (next_around), recording the keys 3t + (c+1) of
        # its half-edges
        t = cells[k, 1]
        c = cells[k, 2]
        m = 0
        while True:
            c1 = c + 1 if c < 2 else 0
            key = 3 * t + c1
            # insertion into the sorted ring
            p = m
            while p > 0 and ring[p - 1] > key:
                ring[p] = ring[p - 1]
                p -= 1
            ring[p] = key
            m += 1
            if m >= ring.shape[0]:  # pragma: no cover (a cell's ring never holds all triangles)
                for q in range(k, nc):
                    mark[cells[q, 0]] = False
                cell_shapes(tri, nbr, opp, d, area, perim, evec, eunit)
                return
            t, c = next_around(nbr, opp, t, c)
            if t == cells[k, 1] and c == cells[k, 2]:
                break
        pj = 0.0
        aj = 0.0
        for q in range(m):
            t = ring[q] // 3
            a = ring[q] - 3 * t
            a2 = prev_corner(a)
            ex = evec[6 * t + 2 * a]
            ey = evec[6 * t + 2 * a + 1]
            pj += np.sqrt(ex * ex + ey * ey)
            aj += 0.5 * corner_cross(d, 6 * t + 2 * a2, ex, ey)
        perim[j] = pj
        area[j] = aj


@kernel
def circumcentres_shapes_checked(x, L, tri, sh, nbr, opp, d, stack, area, perim, evec, eunit,
                                 inv):
    """One pass after a move: the circumcentres (as :func:`circumcentres`), the cell shapes
    and the Delaunay pre-filter of :func:`spvmpi.engine.prefilter.circumcentres_checked`
    (:func:`_shapes_pass`). Returns (stack entries of the edges that may not be Delaunay or
    −1 if the stack is full, number of inverted triangles, listed in ``inv``); where
    triangles are inverted, their circumcentres, the shapes of the cells around them and the
    pre-filter of their edges are meaningless until repaired
    (:func:`spvmpi.engine.substeps.local_substeps`)."""
    ninv = circumcentres_inverted(x, L, tri, sh, d, inv, inv.shape[0])
    return _shapes_pass(tri, nbr, opp, d, area, perim, evec, eunit, stack, True), ninv


@kernel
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
