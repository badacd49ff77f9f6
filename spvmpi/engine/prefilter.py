"""The Delaunay pre-filter: which edges may have stopped being Delaunay after a move.

One pass over the triangles after a move computes each circumcentre and tests every edge
cheaply against its two Voronoi vertices; only the edges it flags (and the triangles that a
move inverted) go on to the exact in-circle test of :mod:`spvmpi.engine.flips`. Length √A0.
"""
from __future__ import annotations

from spvmpi.engine.jit import kernel
from spvmpi.engine.tessellation import (
    corner_vectors,
    prev_corner,
    push_edge,
    shared_corner,
)

#: relative margin of the circumcentre pre-filter of the Delaunay test: an edge is handed to
#: the exact in-circle test when the signed area of (r_j, h_t, h_t') is below this × |h_t − r_j|²
PREFILTER_RTOL = 1e-6


@kernel
def circumcentre_offsets(bx, by, cx, cy, d, t):
    """Write ``d[t, a] = h_t − r_a`` (flat, :data:`FLAT`) from b = r1 − r0 and c = r2 − r0:
    h − r0 = (c_y|b|² − b_y|c|², b_x|c|² − c_x|b|²) / D, D = 2 (b × c)."""
    B = bx * bx + by * by
    C = cx * cx + cy * cy
    inv = 0.5 / (bx * cy - by * cx)
    ux = (cy * B - by * C) * inv
    uy = (bx * C - cx * B) * inv
    k = 6 * t
    d[k] = ux
    d[k + 1] = uy
    d[k + 2] = ux - bx
    d[k + 3] = uy - by
    d[k + 4] = ux - cx
    d[k + 5] = uy - cy


@kernel
def circumcentres_inverted(x, L, tri, sh, d, inv, max_listed):
    """Fill ``d`` with the circumcentres of all triangles and list the triangles that are not
    counter-clockwise (inverted by a move) in ``inv``; returns their number, stopping (with
    ``d`` incomplete) when it reaches ``max_listed``. The circumcentre of an inverted triangle
    is meaningless (infinite for a flat one) until the triangle is flipped away."""
    x1 = x.reshape(-1)
    tri1 = tri.reshape(-1)
    sh1 = sh.reshape(-1)
    ninv = 0
    for t in range(tri.shape[0]):
        bx, by, cx, cy = corner_vectors(x1, L, tri1, sh1, t)
        if bx * cy - by * cx <= 0.0:
            inv[ninv] = t
            ninv += 1
            if ninv >= max_listed:
                return ninv
        circumcentre_offsets(bx, by, cx, cy, d, t)
    return ninv


@kernel
def corner_cross(d, m, ex, ey):
    """j × e for the corner vector j = (d[m], d[m+1]) (flat, :data:`FLAT`) and a Voronoi edge
    e: twice the edge's shoelace share of the cell's area, and the pre-filter's signed area.
    One function for every use, so that full and local passes sum identical bits."""
    return d[m] * ey - d[m + 1] * ex


@kernel
def may_not_be_delaunay(cross, jx, jy):
    """Pre-filter of the Delaunay test of one edge from the circumcentres alone: j = h_t − r_j
    for the cell j on the edge's counter-clockwise side, e = h_t' − h_t its dual Voronoi edge,
    ``cross`` = j × e. The edge is locally Delaunay exactly when the triangle (r_j, h_t, h_t')
    has positive area; True when that signed area is below a small positive margin."""
    return cross < PREFILTER_RTOL * (jx * jx + jy * jy)


@kernel
def voronoi_edge(nbr1, opp1, d, t, a):
    """The Voronoi edge h_t' − h_t dual to the Delaunay edge opposite corner a of triangle t
    (t' = nbr[t, a]), from the corner vectors ``d`` of the cell at corner a+1 (shared by both
    triangles), so that it does not depend on periodic images. Flat views (:data:`FLAT`)."""
    kt, kn = shared_corner(nbr1, opp1, t, a)
    return d[kn] - d[kt], d[kn + 1] - d[kt + 1]


@kernel
def circumcentres_checked(x, L, tri, sh, nbr, opp, d, stack, scratch):
    """Circumcentres of all triangles (as :func:`circumcentres`), then the Delaunay
    pre-filter (:func:`may_not_be_delaunay`) on each edge: returns −2 if a triangle is
    inverted, else the number of stack entries (2 per edge) recording the edges that may not
    be Delaunay; those go to the exact in-circle test. ``scratch``: an int array (≥ 1).
    """
    if circumcentres_inverted(x, L, tri, sh, d, scratch, 1) > 0:
        return -2
    nbr1 = nbr.reshape(-1)
    opp1 = opp.reshape(-1)
    nflag = 0
    for t in range(tri.shape[0]):
        for a in range(3):
            if nbr1[3 * t + a] < t:
                continue
            a2 = prev_corner(a)
            ex, ey = voronoi_edge(nbr1, opp1, d, t, a)
            m = 6 * t + 2 * a2
            if may_not_be_delaunay(corner_cross(d, m, ex, ey), d[m], d[m + 1]):
                nflag = push_edge(stack, nflag, t, a)
                if nflag < 0:
                    return -1
    return nflag
