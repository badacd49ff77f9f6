"""Periodic Delaunay topology of the cell centres (the dual of the Voronoi tessellation).

The cells live in a square periodic box of side L (units √A0). The triangulation is stored as
plain arrays, with T = 2N triangles:

- ``tri[t, a]``   the cell at corner a of triangle t (corners counter-clockwise);
- ``sh[t, a]``    the integer image shift of that corner: the corner sits at
  ``x[tri[t, a]] + L * sh[t, a]``; shifts are normalised so that ``sh[t, 0] == 0``;
- ``nbr[t, a]``   the triangle across the edge opposite corner a;
- ``opp[t, a]``   the corner of ``nbr[t, a]`` that lies opposite the shared edge.

The first triangulation comes from ``scipy.spatial.Delaunay`` on the points plus ghost images
near the edges of the box, with a checked fallback to a full 3×3 tiling. During a run the
Numba kernels keep it Delaunay step after step: every step they test the empty-circumcircle
condition on every edge and repair with Lawson edge flips. A move that would invert a triangle
is split into smaller topological sub-steps (the positions reached are exactly the same); a
full rebuild is the counted last resort (see :mod:`spvmpi.engine.dynamics`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

#: relative tolerance of the in-circle test: an edge is flipped only when the opposite point
#: lies inside the circumcircle by more than this (relative to the squared edge scale), so
#: co-circular configurations (a square lattice) do not flip back and forth.
INCIRCLE_RTOL = 1e-10

#: steps between re-wrappings of the positions into the box (fixed in absolute step count so
#: that runs cut into pieces stay bit-identical).
WRAP_EVERY = 1024

STATUS_OK = 0
STATUS_INVERTED = 1  # a triangle inverted and sub-stepping could not keep up
STATUS_FLIP_FAILED = 2  # a flip would have produced an invalid triangulation


#: dtype of the cell and triangle indices (``tri``, ``nbr``, ``opp``). Unsigned, so that the
#: compiled kernels index with them directly: Numba adds a negative-index wrap-around test to
#: every gather through a signed index (13–15 % of the geometry and force passes).
INDEX = np.uint32
#: dtype of the image shifts ``sh`` (small integers)
SHIFT = np.int32

#: The per-triangle geometry arrays of the step loop (``d``, ``evec``, ``eunit``: one 2-vector
#: per corner) are stored flat, entry (t, a, k) at ``6t + 2a + k``, and the hot kernels read
#: ``x``, ``tri``, ``sh``, ``nbr``, ``opp`` through flat views (``a.reshape(-1)``, entry (t, a) at
#: ``3t + a``). With constant strides Numba's address arithmetic needs no array shapes in
#: registers (docs/BENCH.md: no gain resolved beyond a few per cent on a whole step).
FLAT = 6


@dataclass
class Topology:
    """Periodic triangulation arrays (see the module docstring); ``tri``, ``nbr`` and ``opp``
    are stored as :data:`INDEX`, ``sh`` as :data:`SHIFT` (converted on construction)."""

    tri: np.ndarray  # (T, 3) INDEX
    sh: np.ndarray  # (T, 3, 2) SHIFT
    nbr: np.ndarray  # (T, 3) INDEX
    opp: np.ndarray  # (T, 3) INDEX

    def __post_init__(self):
        for name, dtype in (("tri", INDEX), ("sh", SHIFT), ("nbr", INDEX), ("opp", INDEX)):
            a = np.asarray(getattr(self, name))
            info = np.iinfo(dtype)
            if a.size and (a.min() < info.min or a.max() > info.max):
                raise ValueError(f"topology array {name!r} has entries outside the range of "
                                 f"{np.dtype(dtype).name}")
            setattr(self, name, np.ascontiguousarray(a, dtype=dtype))

    def copy(self) -> "Topology":
        return Topology(self.tri.copy(), self.sh.copy(), self.nbr.copy(), self.opp.copy())


# --------------------------------------------------------------------------------------
# Numba kernels
# --------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def corner_vectors(x1, L, tri1, sh1, t):
    """Vectors b = r1 − r0 and c = r2 − r0 from corner 0 to corners 1 and 2 of triangle t
    (in t's frame; ``sh[t, 0] == 0``), from the flat views ``x.reshape(-1)``,
    ``tri.reshape(-1)``, ``sh.reshape(-1)`` (see :data:`FLAT`). Returns (b_x, b_y, c_x, c_y)."""
    i0 = 2 * tri1[3 * t]
    i1 = 2 * tri1[3 * t + 1]
    i2 = 2 * tri1[3 * t + 2]
    bx = x1[i1] - x1[i0] + L * sh1[6 * t + 2]
    by = x1[i1 + 1] - x1[i0 + 1] + L * sh1[6 * t + 3]
    cx = x1[i2] - x1[i0] + L * sh1[6 * t + 4]
    cy = x1[i2 + 1] - x1[i0 + 1] + L * sh1[6 * t + 5]
    return bx, by, cx, cy


@njit(cache=True, error_model="numpy")
def flat_views(x, tri, sh, nbr, opp):
    """Flat views of the positions and the topology arrays (:data:`FLAT`), made once per
    kernel: the per-element helpers take these."""
    return x.reshape(-1), tri.reshape(-1), sh.reshape(-1), nbr.reshape(-1), opp.reshape(-1)


@njit(cache=True, error_model="numpy")
def shared_corner(nbr1, opp1, t, a):
    """Flat offsets (6t + 2(a+1), 6t' + 2(b+2)) of the corner that triangle t and its
    neighbour t' = nbr[t, a] (b = opp[t, a]) share: corner a+1 of t is corner b+2 of t'.
    Flat views (:data:`FLAT`)."""
    tn = nbr1[3 * t + a]
    b = opp1[3 * t + a]
    a1 = a + 1 if a < 2 else 0
    b2 = b + 2 if b < 1 else b - 1
    return 6 * t + 2 * a1, 6 * tn + 2 * b2


@njit(cache=True, error_model="numpy")
def next_around(nbr, opp, t, c):
    """The next triangle counter-clockwise around the cell at corner c of triangle t, and
    that cell's corner in it: across the edge opposite corner c+1, where the cell sits at
    corner opp + 1."""
    c1 = c + 1 if c < 2 else 0
    cn = opp[t, c1] + 1
    return nbr[t, c1], (cn if cn < 3 else 0)


@njit(cache=True, error_model="numpy")
def _far_vertex(x1, L, tri1, sh1, nbr1, opp1, t, a):
    """Position of the vertex across edge (t, a), relative to corner 0 of t (t's frame).
    Flat views (:data:`FLAT`)."""
    kt, kn = shared_corner(nbr1, opp1, t, a)
    tn = nbr1[3 * t + a]
    b = opp1[3 * t + a]
    # translation (in box units) from tn's frame to t's frame, via the shared corner
    sq = 6 * tn + 2 * b
    tx = sh1[kt] - sh1[kn] + sh1[sq]
    ty = sh1[kt + 1] - sh1[kn + 1] + sh1[sq + 1]
    i0 = 2 * tri1[3 * t]
    q = 2 * tri1[3 * tn + b]
    return x1[q] - x1[i0] + L * tx, x1[q + 1] - x1[i0 + 1] + L * ty


@njit(cache=True, error_model="numpy")
def _incircle_margin(px, py, bx, by, cx, cy):
    """In-circle determinant of the point p against the counter-clockwise triangle
    (0, b, c), minus the tolerance: > 0 when p lies strictly inside the circumcircle."""
    ax_ = -px
    ay_ = -py
    bx -= px
    by -= py
    cx -= px
    cy -= py
    a2 = ax_ * ax_ + ay_ * ay_
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    det = a2 * (bx * cy - by * cx) + b2 * (cx * ay_ - cy * ax_) + c2 * (ax_ * by - ay_ * bx)
    scale = a2 + b2 + c2
    return det - INCIRCLE_RTOL * scale * scale


@njit(cache=True, error_model="numpy")
def incircle(x1, L, tri1, sh1, nbr1, opp1, t, a):
    """In-circle margin of edge (t, a): > 0 when the far vertex of the neighbour lies inside
    the circumcircle of t by more than the tolerance (the edge is not locally Delaunay).
    Flat views (:data:`FLAT`)."""
    px, py = _far_vertex(x1, L, tri1, sh1, nbr1, opp1, t, a)
    bx, by, cx, cy = corner_vectors(x1, L, tri1, sh1, t)
    return _incircle_margin(px, py, bx, by, cx, cy)


@njit(cache=True, error_model="numpy")
def _flip(tri, sh, nbr, opp, t, a):
    """Flip the edge opposite corner a of triangle t. Returns False if the flip is not
    possible in this periodic configuration (a neighbour is t or its partner)."""
    tn = nbr[t, a]
    b = opp[t, a]
    a1 = a + 1 if a < 2 else 0
    a2 = a + 2 if a < 1 else a - 1
    b1 = b + 1 if b < 2 else 0
    b2 = b + 2 if b < 1 else b - 1
    n_a1 = nbr[t, a1]
    o_a1 = opp[t, a1]
    n_a2 = nbr[t, a2]
    o_a2 = opp[t, a2]
    n_b1 = nbr[tn, b1]
    o_b1 = opp[tn, b1]
    n_b2 = nbr[tn, b2]
    o_b2 = opp[tn, b2]
    if tn == t or n_a1 == t or n_a1 == tn or n_a2 == t or n_a2 == tn:
        return False
    if n_b1 == t or n_b1 == tn or n_b2 == t or n_b2 == tn:
        return False
    P0 = tri[t, a]
    P1 = tri[t, a1]
    P2 = tri[t, a2]
    Q = tri[tn, b]
    # shifts in t's frame
    tx = sh[t, a1, 0] - sh[tn, b2, 0]
    ty = sh[t, a1, 1] - sh[tn, b2, 1]
    s0x = sh[t, a, 0]
    s0y = sh[t, a, 1]
    s1x = sh[t, a1, 0]
    s1y = sh[t, a1, 1]
    s2x = sh[t, a2, 0]
    s2y = sh[t, a2, 1]
    sqx = sh[tn, b, 0] + tx
    sqy = sh[tn, b, 1] + ty
    # new t = (P0, P1, Q), new tn = (P0, Q, P2); corner 0 is P0 so shifts relative to s0
    tri[t, 0] = P0
    tri[t, 1] = P1
    tri[t, 2] = Q
    sh[t, 0, 0] = 0
    sh[t, 0, 1] = 0
    sh[t, 1, 0] = s1x - s0x
    sh[t, 1, 1] = s1y - s0y
    sh[t, 2, 0] = sqx - s0x
    sh[t, 2, 1] = sqy - s0y
    tri[tn, 0] = P0
    tri[tn, 1] = Q
    tri[tn, 2] = P2
    sh[tn, 0, 0] = 0
    sh[tn, 0, 1] = 0
    sh[tn, 1, 0] = sqx - s0x
    sh[tn, 1, 1] = sqy - s0y
    sh[tn, 2, 0] = s2x - s0x
    sh[tn, 2, 1] = s2y - s0y
    # adjacency of the new pair
    nbr[t, 0] = n_b1
    opp[t, 0] = o_b1
    nbr[t, 1] = tn
    opp[t, 1] = 2
    nbr[t, 2] = n_a2
    opp[t, 2] = o_a2
    nbr[tn, 0] = n_b2
    opp[tn, 0] = o_b2
    nbr[tn, 1] = n_a1
    opp[tn, 1] = o_a1
    nbr[tn, 2] = t
    opp[tn, 2] = 1
    # back references of the outer neighbours
    nbr[n_b1, o_b1] = t
    opp[n_b1, o_b1] = 0
    nbr[n_a2, o_a2] = t
    opp[n_a2, o_a2] = 2
    nbr[n_b2, o_b2] = tn
    opp[n_b2, o_b2] = 0
    nbr[n_a1, o_a1] = tn
    opp[n_a1, o_a1] = 1
    return True


@njit(cache=True, error_model="numpy")
def push_edge(stack, nflag, t, a):
    """Record edge (t, a) in the lower half of ``stack``; −1 when that half is full."""
    if nflag + 2 > stack.shape[0] // 2:
        return -1
    stack[nflag] = t
    stack[nflag + 1] = a
    return nflag + 2


@njit(cache=True, error_model="numpy")
def _circumcentre(bx, by, cx, cy, d, t):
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


#: relative margin of the circumcentre pre-filter of the Delaunay test: an edge is handed to
#: the exact in-circle test when the signed area of (r_j, h_t, h_t') is below this × |h_t − r_j|²
PREFILTER_RTOL = 1e-6


@njit(cache=True, error_model="numpy")
def oriented(x1, L, tri1, sh1, t):
    """True when triangle t is counter-clockwise (not inverted) at the positions x (flat
    views, :data:`FLAT`)."""
    bx, by, cx, cy = corner_vectors(x1, L, tri1, sh1, t)
    return bx * cy - by * cx > 0.0


@njit(cache=True, error_model="numpy")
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
        _circumcentre(bx, by, cx, cy, d, t)
    return ninv


@njit(cache=True, error_model="numpy")
def corner_cross(d, m, ex, ey):
    """j × e for the corner vector j = (d[m], d[m+1]) (flat, :data:`FLAT`) and a Voronoi edge
    e: twice the edge's shoelace share of the cell's area, and the pre-filter's signed area.
    One function for every use, so that full and local passes sum identical bits."""
    return d[m] * ey - d[m + 1] * ex


@njit(cache=True, error_model="numpy")
def may_not_be_delaunay(cross, jx, jy):
    """Pre-filter of the Delaunay test of one edge from the circumcentres alone: j = h_t − r_j
    for the cell j on the edge's counter-clockwise side, e = h_t' − h_t its dual Voronoi edge,
    ``cross`` = j × e. The edge is locally Delaunay exactly when the triangle (r_j, h_t, h_t')
    has positive area; True when that signed area is below a small positive margin."""
    return cross < PREFILTER_RTOL * (jx * jx + jy * jy)


@njit(cache=True, error_model="numpy")
def voronoi_edge(nbr1, opp1, d, t, a):
    """The Voronoi edge h_t' − h_t dual to the Delaunay edge opposite corner a of triangle t
    (t' = nbr[t, a]), from the corner vectors ``d`` of the cell at corner a+1 (shared by both
    triangles), so that it does not depend on periodic images. Flat views (:data:`FLAT`)."""
    kt, kn = shared_corner(nbr1, opp1, t, a)
    return d[kn] - d[kt], d[kn + 1] - d[kt + 1]


@njit(cache=True, error_model="numpy")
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
            a2 = a + 2 if a < 1 else a - 1
            ex, ey = voronoi_edge(nbr1, opp1, d, t, a)
            m = 6 * t + 2 * a2
            if may_not_be_delaunay(corner_cross(d, m, ex, ey), d[m], d[m + 1]):
                nflag = push_edge(stack, nflag, t, a)
                if nflag < 0:
                    return -1
    return nflag


@njit(cache=True, error_model="numpy")
def _mark(k, marked, listed, n):
    """Mark item k and append it to ``listed`` (of length n) unless it is marked already;
    returns the new length."""
    if not marked[k]:
        marked[k] = True
        listed[n] = k
        n += 1
    return n


@njit(cache=True, error_model="numpy")
def flip_flagged(x, L, tri, sh, nbr, opp, stack, nflag, dirty, touched, nt):
    """Flip the edges recorded by a sweep that are (still) not locally Delaunay by the exact
    in-circle test, and re-test the triangles the flips create until every edge passes
    (Lawson). The triangulation must be valid (all triangles counter-clockwise).
    Returns (flips or −1 if a flip was impossible, number of triangles changed, listed in
    ``touched`` after the ``nt`` already there and marked in ``dirty``)."""
    T = tri.shape[0]
    x1, tri1, sh1, nbr1, opp1 = flat_views(x, tri, sh, nbr, opp)
    flips = 0
    base = stack.shape[0] // 2  # work stack of triangles to re-test lives above this
    for j in range(0, nflag, 2):
        t = stack[j]
        a = stack[j + 1]
        if incircle(x1, L, tri1, sh1, nbr1, opp1, t, a) <= 0.0:
            continue
        tn = nbr[t, a]
        if not _flip(tri, sh, nbr, opp, t, a):
            return -1, nt
        flips += 1
        nt = _mark(t, dirty, touched, nt)
        nt = _mark(tn, dirty, touched, nt)
        top = base
        stack[top] = t
        stack[top + 1] = tn
        top += 2
        while top > base:
            top -= 1
            u = stack[top]
            for e in range(3):
                if incircle(x1, L, tri1, sh1, nbr1, opp1, u, e) > 0.0:
                    un = nbr[u, e]
                    if not _flip(tri, sh, nbr, opp, u, e):
                        return -1, nt
                    flips += 1
                    nt = _mark(u, dirty, touched, nt)
                    nt = _mark(un, dirty, touched, nt)
                    if top + 2 > stack.shape[0]:
                        return -1, nt
                    stack[top] = u
                    stack[top + 1] = un
                    top += 2
                    break
            if flips > 50 * T:
                return -1, nt
    return flips, nt


@njit(cache=True, error_model="numpy")
def lawson(x, L, tri, sh, nbr, opp, d, stack, dirty, touched):
    """Restore the Delaunay property by Lawson edge flips: one sweep (nothing is changed if
    a triangle is inverted: returns −2, and the caller sub-steps), then the flips. Returns
    the number of flips, or −1 if a flip was impossible. ``d`` (6T,), ``stack`` (≥ 8·T),
    ``dirty`` (T,) bool all False and ``touched`` (T,) int are scratch."""
    nflag = circumcentres_checked(x, L, tri, sh, nbr, opp, d, stack, touched)
    if nflag <= 0:
        return nflag
    flips, nt = flip_flagged(x, L, tri, sh, nbr, opp, stack, nflag, dirty, touched, 0)
    for j in range(nt):
        dirty[touched[j]] = False
    return flips


@njit(cache=True, error_model="numpy")
def move_and_repair(x, xold, delta, L, tri, sh, nbr, opp, d, stack, dirty, touched, counts):
    """Move the cells to ``xold + delta`` and keep the triangulation Delaunay.

    The topology must be Delaunay for ``xold`` (which equals ``x`` on entry). If the full
    move would invert a triangle, the displacement is applied in halves, quarters, …
    (topological sub-steps), flipping in between; the positions reached at the end are
    exactly ``xold + delta``. ``counts[0]`` += flips, ``counts[1]`` += sub-steps.
    Returns a STATUS_* code; on failure x holds the final positions and the caller
    rebuilds the triangulation from scratch.
    """
    n = x.shape[0]
    done = 0.0
    frac = 1.0
    while done < 1.0:
        f = done + frac
        if f >= 1.0:
            f = 1.0
            for i in range(n):
                x[i, 0] = xold[i, 0] + delta[i, 0]
                x[i, 1] = xold[i, 1] + delta[i, 1]
        else:
            for i in range(n):
                x[i, 0] = xold[i, 0] + f * delta[i, 0]
                x[i, 1] = xold[i, 1] + f * delta[i, 1]
        nf = lawson(x, L, tri, sh, nbr, opp, d, stack, dirty, touched)
        if nf != -2:
            if nf < 0:
                for i in range(n):
                    x[i, 0] = xold[i, 0] + delta[i, 0]
                    x[i, 1] = xold[i, 1] + delta[i, 1]
                return STATUS_FLIP_FAILED
            counts[0] += nf
            done = f
        else:
            counts[1] += 1
            frac *= 0.5
            if frac < 1.0 / 4096.0:
                for i in range(n):
                    x[i, 0] = xold[i, 0] + delta[i, 0]
                    x[i, 1] = xold[i, 1] + delta[i, 1]
                return STATUS_INVERTED
            # back to the last position the topology is valid for
            for i in range(n):
                x[i, 0] = xold[i, 0] + done * delta[i, 0]
                x[i, 1] = xold[i, 1] + done * delta[i, 1]
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def _incident(tri, nbr, opp, vt, clist, nc, tlist):
    """List in ``tlist`` the triangles around the ``nc`` cells of ``clist`` (a triangle with
    several of them as corners is listed once for each), walking counter-clockwise around
    each cell i from the triangle ``vt[i]``; returns their number, or −1 if ``tlist`` is
    full."""
    m = 0
    for k in range(nc):
        i = clist[k]
        t0 = vt[i]
        c0 = 0
        while c0 < 3 and tri[t0, c0] != i:
            c0 += 1
        if c0 == 3:  # pragma: no cover (vt is kept valid through the flips)
            return -1
        t = t0
        c = c0
        while True:
            if m >= tlist.shape[0]:
                return -1
            tlist[m] = t
            m += 1
            t, c = next_around(nbr, opp, t, c)
            if t == t0 and c == c0:
                break
    return m


@njit(cache=True, error_model="numpy")
def _point_corners_to(tri, t, vt):
    """The cells at the corners of triangle t point to it (``vt``: a triangle at each cell)."""
    vt[tri[t, 0]] = t
    vt[tri[t, 1]] = t
    vt[tri[t, 2]] = t


@njit(cache=True, error_model="numpy")
def _update_vertex_triangles(tri, touched, nt, vt):
    """After flips: every cell at a corner of a changed triangle points to one of them."""
    for k in range(nt):
        _point_corners_to(tri, touched[k], vt)


@njit(cache=True, error_model="numpy")
def _set_lagging(x, xold, delta, clist, nc, f):
    """Positions of the lagging cells at the fraction f of their move (exactly xold + delta
    for f = 1)."""
    for k in range(nc):
        i = clist[k]
        if f == 1.0:
            x[i, 0] = xold[i, 0] + delta[i, 0]
            x[i, 1] = xold[i, 1] + delta[i, 1]
        else:
            x[i, 0] = xold[i, 0] + f * delta[i, 0]
            x[i, 1] = xold[i, 1] + f * delta[i, 1]


@njit(cache=True, error_model="numpy")
def local_substeps(x, xold, delta, L, tri, sh, nbr, opp, stack, nflag, inv, ninv, dirty, touched,
                   cmark, clist, tlist, vt, counts):
    """Finish a move ``xold → x = xold + delta`` that inverted the ``ninv`` triangles listed
    in ``inv``, by topological sub-steps of the cells near them only.

    The topology is Delaunay for ``xold``; ``stack`` holds the ``nflag`` entries of the
    pre-filter at ``x`` (valid away from the inverted triangles). The corners of the
    inverted triangles lag behind at ``xold`` (with the corners of any triangle that is
    then inverted, until none is); the triangulation of that configuration is repaired by
    Lawson flips, and the lagging cells then move in halves, quarters, … (``counts[1]``
    += one per halving, one to start), re-testing and flipping only the triangles around
    them. The positions reached are exactly ``xold + delta``. Returns (flips, number of
    triangles changed, listed in ``touched`` and marked in ``dirty``), with flips = −1 if a
    flip was impossible and −2 if the sub-steps could not keep the triangles from inverting
    (then the dirty marks are cleared and the caller rebuilds the triangulation).
    Scratch: ``cmark`` (N,) bool all False, ``clist`` and ``vt`` (N,), ``tlist`` (≥ 3T,) int.
    """
    x1, tri1, sh1, _, _ = flat_views(x, tri, sh, nbr, opp)
    for t in range(tri.shape[0]):  # a triangle at every cell, to walk around it
        _point_corners_to(tri, t, vt)
    nc = 0
    for k in range(ninv):
        for a in range(3):
            nc = _mark(tri[inv[k], a], cmark, clist, nc)
    _set_lagging(x, xold, delta, clist, nc, 0.0)
    grown = True
    m = 0
    while grown:
        grown = False
        m = _incident(tri, nbr, opp, vt, clist, nc, tlist)
        if m < 0:
            break
        for k in range(m):
            t = tlist[k]
            if not oriented(x1, L, tri1, sh1, t):
                for a in range(3):
                    i = tri[t, a]
                    if not cmark[i]:
                        nc = _mark(i, cmark, clist, nc)
                        x[i, 0] = xold[i, 0]
                        x[i, 1] = xold[i, 1]
                        grown = True
    counts[1] += 1
    flips = 0
    status = -1 if m < 0 else 0
    nt = 0
    done = 0.0
    frac = 0.5
    f = 0.0
    while status == 0:
        # the triangles around the lagging cells changed: test their edges, flip (Lawson)
        for k in range(m):
            t = tlist[k]
            nt = _mark(t, dirty, touched, nt)
            for a in range(3):
                nflag = push_edge(stack, nflag, t, a)
                if nflag < 0:
                    break
            if nflag < 0:
                break
        if nflag < 0:
            status = -1
            break
        fl, nt = flip_flagged(x, L, tri, sh, nbr, opp, stack, nflag, dirty, touched, nt)
        if fl < 0:
            status = -1
            break
        flips += fl
        _update_vertex_triangles(tri, touched, nt, vt)
        if f >= 1.0:
            break
        # the next fraction of the lagging cells' move that inverts no triangle around them
        done = f
        nflag = 0
        while True:
            f = done + frac
            if f >= 1.0:
                f = 1.0
            _set_lagging(x, xold, delta, clist, nc, f)
            m = _incident(tri, nbr, opp, vt, clist, nc, tlist)
            if m < 0:
                status = -1
                break
            ok = True
            for k in range(m):
                if not oriented(x1, L, tri1, sh1, tlist[k]):
                    ok = False
                    break
            if ok:
                break
            counts[1] += 1
            frac *= 0.5
            if frac < 1.0 / 4096.0:
                status = -2
                break
        if status < 0:
            break
    if status < 0:
        flips = status
        _set_lagging(x, xold, delta, clist, nc, 1.0)
        for k in range(nt):
            dirty[touched[k]] = False
        nt = 0
    for k in range(nc):
        cmark[clist[k]] = False
    return flips, nt


@njit(cache=True, error_model="numpy")
def wrap_into_box(x, img, L, tri, sh):
    """Wrap positions into [0, L)² and carry the image counts into ``img`` (so that
    ``x + L*img`` is unchanged) and the triangle shifts (so that the geometry is unchanged).
    Shifts are re-normalised to ``sh[t, 0] == 0``."""
    n = x.shape[0]
    w = np.zeros((n, 2), dtype=np.int64)
    any_moved = False
    for i in range(n):
        for k in range(2):
            m = np.floor(x[i, k] / L)
            if m != 0.0:
                mi = np.int64(m)
                w[i, k] = mi
                x[i, k] -= mi * L
                if x[i, k] >= L:  # rounding at the upper edge
                    x[i, k] -= L
                    w[i, k] += 1
                elif x[i, k] < 0.0:
                    x[i, k] += L
                    w[i, k] -= 1
                img[i, k] += w[i, k]
                any_moved = True
    if not any_moved:
        return
    for t in range(tri.shape[0]):
        for a in range(3):
            i = tri[t, a]
            sh[t, a, 0] += w[i, 0]
            sh[t, a, 1] += w[i, 1]
        s0x = sh[t, 0, 0]
        s0y = sh[t, 0, 1]
        for a in range(3):
            sh[t, a, 0] -= s0x
            sh[t, a, 1] -= s0y


@njit(cache=True, error_model="numpy")
def count_non_delaunay(x, L, tri, sh, nbr, opp):
    """Number of edges violating the empty-circumcircle test (beyond the tolerance) plus
    the number of clockwise triangles. Zero for a valid Delaunay triangulation."""
    x1, tri1, sh1, nbr1, opp1 = flat_views(x, tri, sh, nbr, opp)
    bad = 0
    for t in range(tri.shape[0]):
        if not oriented(x1, L, tri1, sh1, t):
            bad += 1
        for a in range(3):
            if incircle(x1, L, tri1, sh1, nbr1, opp1, t, a) > 0.0:
                bad += 1
    return bad


# --------------------------------------------------------------------------------------
# Bootstrap with scipy (Python)
# --------------------------------------------------------------------------------------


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


def canonical_triangles(topo: Topology, x: np.ndarray, L: float) -> set:
    """Set of triangles as translation- and rotation-invariant tuples, for comparing two
    triangulations of the same points given in possibly different periodic images ``x``:
    (c0, c1, dx1, dy1, c2, dx2, dy2), shifts relative to corner 0 and to the wrapped
    positions, rotated so that the tuple is smallest."""
    w = np.floor(np.asarray(x) / L).astype(np.int64)
    shw = topo.sh + w[topo.tri]
    out = set()
    for t in range(topo.tri.shape[0]):
        best = None
        for r in range(3):
            order = [(r + k) % 3 for k in range(3)]
            s0 = shw[t, order[0]]
            key = (int(topo.tri[t, order[0]]),)
            for k in order[1:]:
                d = shw[t, k] - s0
                key += (int(topo.tri[t, k]), int(d[0]), int(d[1]))
            if best is None or key < best:
                best = key
        out.add(best)
    return out


def morton_order(x: np.ndarray, L: float) -> np.ndarray:
    """Permutation that sorts points along a Z-order (Morton) curve over the box, so that
    cells close in space are close in memory (cache locality of the kernels)."""
    n = x.shape[0]
    bits = max(1, int(np.ceil(np.log2(max(2.0, np.sqrt(n))))) + 1)
    g = np.clip((np.mod(x, L) / L * (1 << bits)).astype(np.int64), 0, (1 << bits) - 1)
    key = np.zeros(n, dtype=np.int64)
    for b in range(bits):
        key |= ((g[:, 0] >> b) & 1) << (2 * b)
        key |= ((g[:, 1] >> b) & 1) << (2 * b + 1)
    return np.argsort(key, kind="stable")


def reorder(topo: Topology, cell_order: np.ndarray) -> Topology:
    """The same triangulation after renumbering the cells (new cell k = old cell
    ``cell_order[k]``), with the triangles sorted by their smallest new cell index."""
    n = cell_order.shape[0]
    new_of_old = np.empty(n, dtype=np.int64)
    new_of_old[cell_order] = np.arange(n)
    tri = new_of_old[topo.tri]
    t_order = np.argsort(tri.min(axis=1), kind="stable")
    t_new_of_old = np.empty_like(t_order)
    t_new_of_old[t_order] = np.arange(t_order.shape[0])
    return Topology(
        np.ascontiguousarray(tri[t_order]),
        np.ascontiguousarray(topo.sh[t_order]),
        np.ascontiguousarray(t_new_of_old[topo.nbr[t_order]]),
        np.ascontiguousarray(topo.opp[t_order]),
    )
