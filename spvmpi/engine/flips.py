"""Lawson edge flips: repair the periodic Delaunay triangulation after the cells moved.

A flagged edge whose opposite vertex lies inside the circumcircle (:func:`incircle`) is
flipped; the four outer edges of the flipped pair are then tested in turn, until none is
left. :func:`move_and_repair` is the slow but sure path (a full sweep with sub-steps).
Length √A0.
"""
from __future__ import annotations

from spvmpi.engine.jit import kernel
from spvmpi.engine.prefilter import circumcentres_checked
from spvmpi.engine.tessellation import (
    STATUS_FLIP_FAILED,
    STATUS_INVERTED,
    STATUS_OK,
    mark_once,
    flat_views,
    incircle,
    next_corner,
    prev_corner,
)


@kernel(inline="always")
def _set_triangle(tri, sh, t, c0, c1, c2, s1x, s1y, s2x, s2y):
    """Triangle t := (c0, c1, c2) with corner 0 in the home image and the image shifts of
    corners 1 and 2 relative to it."""
    tri[t, 0] = c0
    tri[t, 1] = c1
    tri[t, 2] = c2
    sh[t, 0, 0] = 0
    sh[t, 0, 1] = 0
    sh[t, 1, 0] = s1x
    sh[t, 1, 1] = s1y
    sh[t, 2, 0] = s2x
    sh[t, 2, 1] = s2y


@kernel
def _flip(tri, sh, nbr, opp, t, a):
    """Flip the edge opposite corner a of triangle t. Returns False if the flip is not
    possible in this periodic configuration (a neighbour is t or its partner)."""
    tn = nbr[t, a]
    b = opp[t, a]
    a1 = next_corner(a)
    a2 = prev_corner(a)
    b1 = next_corner(b)
    b2 = prev_corner(b)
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
    _set_triangle(tri, sh, t, P0, P1, Q, s1x - s0x, s1y - s0y, sqx - s0x, sqy - s0y)
    _set_triangle(tri, sh, tn, P0, Q, P2, sqx - s0x, sqy - s0y, s2x - s0x, s2y - s0y)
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


@kernel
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
        nt = mark_once(t, dirty, touched, nt)
        nt = mark_once(tn, dirty, touched, nt)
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
                    nt = mark_once(u, dirty, touched, nt)
                    nt = mark_once(un, dirty, touched, nt)
                    if top + 2 > stack.shape[0]:
                        return -1, nt
                    stack[top] = u
                    stack[top + 1] = un
                    top += 2
                    break
            if flips > 50 * T:
                return -1, nt
    return flips, nt


@kernel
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


@kernel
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
