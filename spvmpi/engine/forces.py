"""Tissue energy and its analytic forces (Eq. 1 of the paper).

E = Σ_i K_A (A_i − A0)² + K_P (P_i − P0)²  (no factor ½), F_i = −∇_{r_i} E.

The energy depends on the cell centres only through the Voronoi vertices h_t (circumcentres).
By the chain rule F_j = −Σ_t (∂h_t/∂r_j)ᵀ ∂E/∂h_t, with

∂E/∂h_t = Σ_{cells i at t} 2K_A(A_i − A0) ∂A_i/∂h_t + 2K_P(P_i − P0) ∂P_i/∂h_t,
∂A_i/∂h_v = ½ ẑ × (h_{v−1} − h_{v+1}) … written out as ½ (y_{v+1} − y_{v−1}, x_{v−1} − x_{v+1}),
∂P_i/∂h_v = ê(v−1 → v) − ê(v → v+1)  (unit vectors of the two Voronoi edges at v),

and the 2×2 Jacobians of the circumcentre with respect to its three corners, each of rank one
(:func:`_jacobian_t_apply`). Units: energy
K_A A0², force K_A A0^{3/2}.
"""
from __future__ import annotations

from spvmpi.engine.jit import kernel
from spvmpi.engine.tessellation import next_corner, prev_corner


@kernel
def energy(area, perim, KA, KP, A0, P0):
    """E = Σ K_A (A − A0)² + K_P (P − P0)²."""
    e = 0.0
    for i in range(area.shape[0]):
        da = area[i] - A0
        dp = perim[i] - P0
        e += KA * da * da + KP * dp * dp
    return e


@kernel
def _vertex_terms(c_a, c_p, evec, eunit, t, nxt, prv):
    """One cell's term of ∂E/∂h_t, for the cell with ½∂E/∂A = c_a and ∂E/∂P = c_p whose
    polygon runs h_t + evec[t, prv] → h_t → h_t + evec[t, nxt]:
    G = c_a ẑ-rotation of (h_next − h_prev) (½∂A/∂h) + c_p (ê(prev→h) − ê(h→next)) (∂P/∂h);
    also the part α of G that the incoming edge alone carries (used where two copies of the
    vertex coincide, :func:`_symmetrise_degenerate`). ``evec``, ``eunit`` flat
    (:data:`spvmpi.engine.tessellation.FLAT`). Returns (G_x, G_y, α_x, α_y)."""
    n = 6 * t + 2 * nxt
    p = 6 * t + 2 * prv
    gx = c_a * (evec[n + 1] - evec[p + 1]) + c_p * (-eunit[p] - eunit[n])
    gy = c_a * (evec[p] - evec[n]) + c_p * (-eunit[p + 1] - eunit[n + 1])
    alx = c_a * (-evec[p + 1]) - c_p * eunit[p]
    aly = c_a * (evec[p]) - c_p * eunit[p + 1]
    return gx, gy, alx, aly


@kernel
def tissue_forces(tri, nbr, opp, d, evec, eunit, area, perim, KA, KP, A0, P0, F, ca, cp):
    """Fill F (N, 2) with −∇E. Needs d from :func:`spvmpi.engine.geometry.circumcentres` and area,
    perim, evec, eunit from :func:`spvmpi.engine.geometry.cell_shapes` (flat, (6T,)); ``ca``,
    ``cp`` (N,) are scratch for ½∂E/∂A_i = K_A(A_i − A0) and ∂E/∂P_i = 2K_P(P_i − P0).

    For the cell at corner c of triangle t the next Voronoi vertex is h_t + evec[t, c+1]
    and the previous one h_t + evec[t, c+2], so every term is local to the triangle.
    """
    F1 = F.reshape(-1)
    tri1 = tri.reshape(-1)
    for i in range(F.shape[0]):
        ca[i] = KA * (area[i] - A0)
        cp[i] = 2.0 * KP * (perim[i] - P0)
        F1[2 * i] = 0.0
        F1[2 * i + 1] = 0.0
    n_degenerate = 0
    for t in range(tri.shape[0]):
        # g = ∂E/∂h_t = Σ_c G_c over the three cells (see _vertex_terms), regrouped by edge:
        # e_j = evec[t, j] enters the area terms of the cells at corners j−1 and j+1 and
        # ê_j their perimeter terms, so g = Σ_j (c_a[j−1] − c_a[j+1]) (e_jy, −e_jx)
        # − Σ_j (c_p[j−1] + c_p[j+1]) ê_j
        k = 6 * t
        i0 = tri1[3 * t]
        i1 = tri1[3 * t + 1]
        i2 = tri1[3 * t + 2]
        a0 = ca[i0]
        a1 = ca[i1]
        a2 = ca[i2]
        p0 = cp[i0]
        p1 = cp[i1]
        p2 = cp[i2]
        w0 = a2 - a1
        w1 = a0 - a2
        w2 = a1 - a0
        q0 = p2 + p1
        q1 = p0 + p2
        q2 = p1 + p0
        u0x = eunit[k]
        u0y = eunit[k + 1]
        u1x = eunit[k + 2]
        u1y = eunit[k + 3]
        u2x = eunit[k + 4]
        u2y = eunit[k + 5]
        gx = (w0 * evec[k + 1] + w1 * evec[k + 3] + w2 * evec[k + 5]) \
            - (q0 * u0x + q1 * u1x + q2 * u2x)
        gy = -(w0 * evec[k] + w1 * evec[k + 2] + w2 * evec[k + 4]) \
            - (q0 * u0y + q1 * u1y + q2 * u2y)
        if u0x == 0.0 and u0y == 0.0:
            n_degenerate += 1
        if u1x == 0.0 and u1y == 0.0:
            n_degenerate += 1
        if u2x == 0.0 and u2y == 0.0:
            n_degenerate += 1
        ux = d[k]
        uy = d[k + 1]
        f1x, f1y, f2x, f2y = _jacobian_t_apply(ux, uy, ux - d[k + 2], uy - d[k + 3],
                                               ux - d[k + 4], uy - d[k + 5], gx, gy)
        F1[2 * i1] -= f1x
        F1[2 * i1 + 1] -= f1y
        F1[2 * i2] -= f2x
        F1[2 * i2 + 1] -= f2y
        F1[2 * i0] -= gx - f1x - f2x
        F1[2 * i0 + 1] -= gy - f1y - f2y
    if n_degenerate > 0:
        _symmetrise_degenerate(tri, nbr, opp, d, evec, eunit, ca, cp, F)


@kernel
def _jacobian_t_apply(ux, uy, bx, by, cx, cy, gx, gy):
    """(∂h/∂r1)ᵀ g and (∂h/∂r2)ᵀ g for the circumcentre h = r0 + u of the triangle with
    b = r1 − r0, c = r2 − r0 (u = h − r0); (∂h/∂r0)ᵀ g = g − both.

    h is equidistant from the corners: moving r1 alone, |h − r0|² = |h − r1|² and
    |h − r0|² = |h − r2|² give b·dh = −(h − r1)·dr1 and c·dh = 0, so
    ∂h/∂r1 = −m1 (h − r1)ᵀ with m1 the first column of [b c]ᵀ⁻¹, m1 = (c_y, −c_x)/(b × c),
    and likewise ∂h/∂r2 = −m2 (h − r2)ᵀ, m2 = (−b_y, b_x)/(b × c): each Jacobian has rank
    one and (∂h/∂r_k)ᵀ g = −(m_k·g)(h − r_k)."""
    inv = 1.0 / (bx * cy - by * cx)
    s1 = (cy * gx - cx * gy) * inv
    s2 = (bx * gy - by * gx) * inv
    return (-s1 * (ux - bx), -s1 * (uy - by), -s2 * (ux - cx), -s2 * (uy - cy))


@kernel
def _scatter(F, ia, ib, ic, ux, uy, bx, by, cx, cy, gx, gy, w):
    """F += −w (∂h/∂r)ᵀ g for the triangle (ia, ib, ic) (see :func:`_jacobian_t_apply`)."""
    f1x, f1y, f2x, f2y = _jacobian_t_apply(ux, uy, bx, by, cx, cy, gx, gy)
    F[ib, 0] -= w * f1x
    F[ib, 1] -= w * f1y
    F[ic, 0] -= w * f2x
    F[ic, 1] -= w * f2y
    F[ia, 0] -= w * (gx - f1x - f2x)
    F[ia, 1] -= w * (gy - f1y - f2y)


@kernel
def _symmetrise_degenerate(tri, nbr, opp, d, evec, eunit, ca, cp, F):
    """Co-circular quadrilaterals (a zero-length Voronoi edge: four cells meet at one vertex,
    as on a square lattice). E is not differentiable there: the two diagonals give two
    one-sided gradients. Replace the contribution of the diagonal in use (A) by the mean of
    both (A and the flipped B), the symmetric force that a central difference of E sees.

    Each of the four cells i contributes G_i = K_A(A_i − A0) perp(h_next − h_prev) +
    2K_P(P_i − P0)(u_in − u_out) at the shared vertex (perp(v) = (v_y, −v_x)); a cell that
    owns two coincident vertices splits it into α (the copy its incoming edge reaches) and β.
    """
    T = tri.shape[0]
    d3 = d.reshape((T, 3, 2))
    e3 = evec.reshape((T, 3, 2))
    u3 = eunit.reshape((T, 3, 2))
    for t in range(T):
        for a in range(3):
            tn = nbr[t, a]
            b = opp[t, a]
            if tn < t or u3[t, a, 0] != 0.0 or u3[t, a, 1] != 0.0:
                continue
            if e3[t, a, 0] * e3[t, a, 0] + e3[t, a, 1] * e3[t, a, 1] > 1e-28:
                continue
            a1 = next_corner(a)
            a2 = prev_corner(a)
            b1 = next_corner(b)
            b2 = prev_corner(b)
            P0 = tri[t, a]
            P1 = tri[t, a1]
            P2 = tri[t, a2]
            Q = tri[tn, b]
            # outside neighbours of the shared vertex h for each cell: (h_prev − h, h_next − h,
            # u_in, u_out)
            # P0: corner a of t, one copy
            # (and its α/β split, for B, where it owns two copies): prev = evec[t,a2], next = evec[t,a1]
            g0x, g0y, al0x, al0y = _vertex_terms(ca[P0], cp[P0], evec, eunit, t, a1, a2)
            be0x = g0x - al0x
            be0y = g0y - al0y
            # Q: corner b of tn, one copy: prev = evec[tn,b2], next = evec[tn,b1]
            gqx, gqy, alqx, alqy = _vertex_terms(ca[Q], cp[Q], evec, eunit, tn, b1, b2)
            beqx = gqx - alqx
            beqy = gqy - alqy
            # P1: two copies in A (in-edge at tn via evec[tn,b1], out-edge at t via evec[t,a2])
            al1x = ca[P1] * (-e3[tn, b1, 1]) - cp[P1] * u3[tn, b1, 0]
            al1y = ca[P1] * (e3[tn, b1, 0]) - cp[P1] * u3[tn, b1, 1]
            be1x = ca[P1] * e3[t, a2, 1] - cp[P1] * u3[t, a2, 0]
            be1y = -ca[P1] * e3[t, a2, 0] - cp[P1] * u3[t, a2, 1]
            # P2: two copies in A (in-edge at t via evec[t,a1], out-edge at tn via evec[tn,b2])
            al2x = ca[P2] * (-e3[t, a1, 1]) - cp[P2] * u3[t, a1, 0]
            al2y = ca[P2] * (e3[t, a1, 0]) - cp[P2] * u3[t, a1, 1]
            be2x = ca[P2] * e3[tn, b2, 1] - cp[P2] * u3[tn, b2, 0]
            be2y = -ca[P2] * e3[tn, b2, 0] - cp[P2] * u3[tn, b2, 1]
            # A: t = (P0, P1, P2) gets G_P0 + β_P1 + α_P2; tn = (Q, P2, P1) gets α_P1 + β_P2 + G_Q
            gtx = g0x + be1x + al2x
            gty = g0y + be1y + al2y
            gnx = al1x + be2x + gqx
            gny = al1y + be2y + gqy
            # B: T3 = (P0, P1, Q) gets α_P0 + G_P1 + β_Q; T4 = (P0, Q, P2) gets β_P0 + α_Q + G_P2
            g3x = al0x + al1x + be1x + beqx
            g3y = al0y + al1y + be1y + beqy
            g4x = be0x + alqx + al2x + be2x
            g4y = be0y + alqy + al2y + be2y
            # corner vectors relative to P0 (u = h − r_P0 = d3[t, a])
            ux = d3[t, a, 0]
            uy = d3[t, a, 1]
            r1x = ux - d3[t, a1, 0]
            r1y = uy - d3[t, a1, 1]
            r2x = ux - d3[t, a2, 0]
            r2y = uy - d3[t, a2, 1]
            rqx = ux - d3[tn, b, 0]
            rqy = uy - d3[tn, b, 1]
            # remove half of A, add half of B
            _scatter(F, P0, P1, P2, ux, uy, r1x, r1y, r2x, r2y, gtx, gty, -0.5)
            _scatter(F, Q, P2, P1, d3[tn, b, 0], d3[tn, b, 1], d3[tn, b, 0] - d3[tn, b1, 0],
                     d3[tn, b, 1] - d3[tn, b1, 1], d3[tn, b, 0] - d3[tn, b2, 0],
                     d3[tn, b, 1] - d3[tn, b2, 1], gnx, gny, -0.5)
            _scatter(F, P0, P1, Q, ux, uy, r1x, r1y, rqx, rqy, g3x, g3y, 0.5)
            _scatter(F, P0, Q, P2, ux, uy, rqx, rqy, r2x, r2y, g4x, g4y, 0.5)
