"""Topological sub-steps: finish a move that inverted triangles, locally.

The cells at the corners of inverted triangles lag behind while the rest of the tissue has
moved; they catch up in halves, quarters, …, with Lawson flips in between, so that no
triangle inverts and the positions reached are exactly the planned ones. Length √A0.
"""
from __future__ import annotations

from spvmpi.engine.flips import flip_flagged
from spvmpi.engine.jit import kernel
from spvmpi.engine.tessellation import (
    mark_once,
    flat_views,
    next_around,
    oriented,
    push_edge,
)


@kernel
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


@kernel
def _point_corners_to(tri, t, vt):
    """The cells at the corners of triangle t point to it (``vt``: a triangle at each cell)."""
    vt[tri[t, 0]] = t
    vt[tri[t, 1]] = t
    vt[tri[t, 2]] = t


@kernel
def _update_vertex_triangles(tri, touched, nt, vt):
    """After flips: every cell at a corner of a changed triangle points to one of them."""
    for k in range(nt):
        _point_corners_to(tri, touched[k], vt)


@kernel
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


@kernel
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
            nc = mark_once(tri[inv[k], a], cmark, clist, nc)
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
                        nc = mark_once(i, cmark, clist, nc)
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
            nt = mark_once(t, dirty, touched, nt)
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
