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

This module holds the arrays and the small kernels the others share. The first triangulation
is :func:`spvmpi.engine.delaunay.build`; the pre-filter of edges to test after a move is
:mod:`spvmpi.engine.prefilter`; Lawson flips are :mod:`spvmpi.engine.flips`; topological
sub-steps are :mod:`spvmpi.engine.substeps`; the space-filling-curve renumbering is
:mod:`spvmpi.engine.ordering`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spvmpi.engine.jit import kernel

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
# Numba kernels shared by the pre-filter, the flips and the sub-steps
# --------------------------------------------------------------------------------------


@kernel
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


@kernel
def flat_views(x, tri, sh, nbr, opp):
    """Flat views of the positions and the topology arrays (:data:`FLAT`), made once per
    kernel: the per-element helpers take these."""
    return x.reshape(-1), tri.reshape(-1), sh.reshape(-1), nbr.reshape(-1), opp.reshape(-1)


@kernel(inline="always")
def next_corner(a):
    """The corner after corner a of a triangle, counter-clockwise: (a + 1) mod 3."""
    return a + 1 if a < 2 else 0


@kernel(inline="always")
def prev_corner(a):
    """The corner before corner a of a triangle, counter-clockwise: (a + 2) mod 3."""
    return a + 2 if a < 1 else a - 1


@kernel
def shared_corner(nbr1, opp1, t, a):
    """Flat offsets (6t + 2(a+1), 6t' + 2(b+2)) of the corner that triangle t and its
    neighbour t' = nbr[t, a] (b = opp[t, a]) share: corner a+1 of t is corner b+2 of t'.
    Flat views (:data:`FLAT`)."""
    tn = nbr1[3 * t + a]
    b = opp1[3 * t + a]
    return 6 * t + 2 * next_corner(a), 6 * tn + 2 * prev_corner(b)


@kernel
def next_around(nbr, opp, t, c):
    """The next triangle counter-clockwise around the cell at corner c of triangle t, and
    that cell's corner in it: across the edge opposite corner c+1, where the cell sits at
    corner opp + 1."""
    c1 = c + 1 if c < 2 else 0
    cn = opp[t, c1] + 1
    return nbr[t, c1], (cn if cn < 3 else 0)


@kernel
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


@kernel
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


@kernel
def incircle(x1, L, tri1, sh1, nbr1, opp1, t, a):
    """In-circle margin of edge (t, a): > 0 when the far vertex of the neighbour lies inside
    the circumcircle of t by more than the tolerance (the edge is not locally Delaunay).
    Flat views (:data:`FLAT`)."""
    px, py = _far_vertex(x1, L, tri1, sh1, nbr1, opp1, t, a)
    bx, by, cx, cy = corner_vectors(x1, L, tri1, sh1, t)
    return _incircle_margin(px, py, bx, by, cx, cy)


@kernel
def push_edge(stack, nflag, t, a):
    """Record edge (t, a) in the lower half of ``stack``; −1 when that half is full."""
    if nflag + 2 > stack.shape[0] // 2:
        return -1
    stack[nflag] = t
    stack[nflag + 1] = a
    return nflag + 2


@kernel
def oriented(x1, L, tri1, sh1, t):
    """True when triangle t is counter-clockwise (not inverted) at the positions x (flat
    views, :data:`FLAT`)."""
    bx, by, cx, cy = corner_vectors(x1, L, tri1, sh1, t)
    return bx * cy - by * cx > 0.0


@kernel
def mark_once(k, marked, listed, n):
    """Mark item k and append it to ``listed`` (of length n) unless it is marked already;
    returns the new length."""
    if not marked[k]:
        marked[k] = True
        listed[n] = k
        n += 1
    return n


@kernel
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


@kernel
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
