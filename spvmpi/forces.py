"""Tissue energy and its analytic forces (Eq. 1 of the paper).

E = Σ_i K_A (A_i − A0)² + K_P (P_i − P0)²  (no factor ½), F_i = −∇_{r_i} E.

The energy depends on the cell centres only through the Voronoi vertices h_t (circumcentres).
By the chain rule F_j = −Σ_t (∂h_t/∂r_j)ᵀ ∂E/∂h_t, with

∂E/∂h_t = Σ_{cells i at t} 2K_A(A_i − A0) ∂A_i/∂h_t + 2K_P(P_i − P0) ∂P_i/∂h_t,
∂A_i/∂h_v = ½ ẑ × (h_{v−1} − h_{v+1}) … written out as ½ (y_{v+1} − y_{v−1}, x_{v−1} − x_{v+1}),
∂P_i/∂h_v = ê(v−1 → v) − ê(v → v+1)  (unit vectors of the two Voronoi edges at v),

and the 2×2 Jacobians of the circumcentre with respect to its three corners. Units: energy
K_A A0², force K_A A0^{3/2}.
"""
from __future__ import annotations

import numpy as np
from numba import njit



@njit(cache=True, error_model="numpy")
def energy(area, perim, KA, KP, A0, P0):
    """E = Σ K_A (A − A0)² + K_P (P − P0)²."""
    e = 0.0
    for i in range(area.shape[0]):
        da = area[i] - A0
        dp = perim[i] - P0
        e += KA * da * da + KP * dp * dp
    return e


@njit(cache=True, error_model="numpy")
def tissue_forces(tri, d, evec, eunit, area, perim, KA, KP, A0, P0, F, ca, cp):
    """Fill F (N, 2) with −∇E. Needs d from :func:`spvmpi.geometry.circumcentres` and area,
    perim, evec, eunit from :func:`spvmpi.geometry.cell_shapes`; ``ca``, ``cp`` (N,) are
    scratch for ½∂E/∂A_i = K_A(A_i − A0) and ∂E/∂P_i = 2K_P(P_i − P0).

    For the cell at corner c of triangle t the next Voronoi vertex is h_t + evec[t, c+1]
    and the previous one h_t + evec[t, c+2], so every term is local to the triangle.
    """
    for i in range(F.shape[0]):
        ca[i] = KA * (area[i] - A0)
        cp[i] = 2.0 * KP * (perim[i] - P0)
        F[i, 0] = 0.0
        F[i, 1] = 0.0
    for t in range(tri.shape[0]):
        # g = ∂E/∂h_t, summed over the three cells that share the vertex
        gx = 0.0
        gy = 0.0
        for c in range(3):
            c1 = c + 1 if c < 2 else 0
            c2 = c + 2 if c < 1 else c - 1
            i = tri[t, c]
            c_a = ca[i]
            c_p = cp[i]
            # ∂A/∂h = ½ ẑ-rotation of (h_next − h_prev); ∂P/∂h = ê(prev→h) − ê(h→next)
            gx += c_a * (evec[t, c1, 1] - evec[t, c2, 1]) - c_p * (eunit[t, c2, 0] + eunit[t, c1, 0])
            gy += c_a * (evec[t, c2, 0] - evec[t, c1, 0]) - c_p * (eunit[t, c2, 1] + eunit[t, c1, 1])
        # Jacobian of h = r0 + u(b, c), with u = d[t, 0], b = r1 − r0 = u − d[t, 1], c = u − d[t, 2]
        ux = d[t, 0, 0]
        uy = d[t, 0, 1]
        bx = ux - d[t, 1, 0]
        by = uy - d[t, 1, 1]
        cx = ux - d[t, 2, 0]
        cy = uy - d[t, 2, 1]
        B = bx * bx + by * by
        C = cx * cx + cy * cy
        inv = 1.0 / (bx * cy - by * cx)  # 2/D, D = 2 b × c
        hinv = 0.5 * inv
        # ∂u/∂b
        m1xx = cy * (bx - ux) * inv
        m1xy = (2.0 * by * cy - C + 2.0 * ux * cx) * hinv
        m1yx = (C - 2.0 * cx * bx - 2.0 * uy * cy) * hinv
        m1yy = cx * (uy - by) * inv
        # ∂u/∂c
        m2xx = by * (ux - cx) * inv
        m2xy = (B - 2.0 * by * cy - 2.0 * ux * bx) * hinv
        m2yx = (2.0 * bx * cx - B + 2.0 * uy * by) * hinv
        m2yy = bx * (cy - uy) * inv
        # F_b −= M_bᵀ g, with M_0 = I − M_1 − M_2
        f1x = m1xx * gx + m1yx * gy
        f1y = m1xy * gx + m1yy * gy
        f2x = m2xx * gx + m2yx * gy
        f2y = m2xy * gx + m2yy * gy
        i0 = tri[t, 0]
        i1 = tri[t, 1]
        i2 = tri[t, 2]
        F[i1, 0] -= f1x
        F[i1, 1] -= f1y
        F[i2, 0] -= f2x
        F[i2, 1] -= f2y
        F[i0, 0] -= gx - f1x - f2x
        F[i0, 1] -= gy - f1y - f2y
