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

from .tessellation import corner_vector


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
def tissue_forces(x, L, tri, sh, nbr, opp, d, area, perim, edge_unit, KA, KP, A0, P0, F):
    """Fill F (N, 2) with −∇E. Needs d, area, perim and edge_unit from
    :func:`spvmpi.geometry.circumcentres` and :func:`spvmpi.geometry.cell_shapes`."""
    F[:] = 0.0
    for t in range(tri.shape[0]):
        gx = 0.0
        gy = 0.0
        for a in range(3):
            i = tri[t, a]
            a1 = (a + 1) % 3
            a2 = (a + 2) % 3
            tn = nbr[t, a1]
            an = (opp[t, a1] + 1) % 3
            tp = nbr[t, a2]
            ap = (opp[t, a2] + 2) % 3
            ca = KA * (area[i] - A0)  # ½ · 2K_A(A − A0)
            cp = 2.0 * KP * (perim[i] - P0)
            gx += ca * (d[tn, an, 1] - d[tp, ap, 1]) + cp * (edge_unit[tp, ap, 0] - edge_unit[t, a, 0])
            gy += ca * (d[tp, ap, 0] - d[tn, an, 0]) + cp * (edge_unit[tp, ap, 1] - edge_unit[t, a, 1])
        # Jacobian of h = r0 + u(b, c), b = r1 − r0, c = r2 − r0
        bx, by = corner_vector(x, L, tri, sh, t, 1)
        cx, cy = corner_vector(x, L, tri, sh, t, 2)
        ux = d[t, 0, 0]
        uy = d[t, 0, 1]
        B = bx * bx + by * by
        C = cx * cx + cy * cy
        inv = 1.0 / (bx * cy - by * cx)  # 2/D
        # ∂u/∂b
        m1xx = cy * (bx - ux) * inv
        m1xy = (2.0 * by * cy - C + 2.0 * ux * cx) * 0.5 * inv
        m1yx = (C - 2.0 * cx * bx - 2.0 * uy * cy) * 0.5 * inv
        m1yy = cx * (uy - by) * inv
        # ∂u/∂c
        m2xx = by * (ux - cx) * inv
        m2xy = (B - 2.0 * by * cy - 2.0 * ux * bx) * 0.5 * inv
        m2yx = (2.0 * bx * cx - B + 2.0 * uy * by) * 0.5 * inv
        m2yy = bx * (cy - uy) * inv
        # F_b −= M_bᵀ g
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
