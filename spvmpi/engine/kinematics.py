"""Velocities and polarity updates of one step (paper, Eqs. 2-3); the pieces the schemes of
:mod:`spvmpi.engine.steps` are built from.

    ∂t r_i = v_i = v0 n_i + μ F_i,          n_i = (cos θ_i, sin θ_i),
    ∂t θ_i = −J sin(θ_i − φ_i) + η_i,       ⟨η_i(t) η_j(s)⟩ = 2 D_r δ_ij δ(t − s),

with φ_i the direction of the same-step velocity v_i (as in the public reference code).
Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import numpy as np

from spvmpi.engine.forces import tissue_forces
from spvmpi.engine.geometry import cell_shapes, circumcentres
from spvmpi.engine.jit import kernel

# π/2 in three parts (33 significant bits in the first two, so k·part is exact for |k| < 2^20)
_PIO2_1 = 1.5707963267341256
_PIO2_2 = 6.077100506303966e-11
_PIO2_3 = 2.0222662487959506e-21
#: beyond this |θ| :func:`sincos` falls back to the library functions
_SINCOS_RANGE = 1.0e5


@kernel
def sincos(theta):
    """(sin θ, cos θ) with one shared argument reduction, within 2 ulp of the library
    functions (tests/unit/test_engine_one_step.py): θ = kπ/2 + r with |r| ≤ π/4
    (Cody–Waite, three parts of π/2), then the Taylor series of sin r through r^17 and of
    cos r through r^16 (truncation error < 5e−17) and the quadrant k mod 4. The step loop
    needs n = (cos θ, sin θ) for every cell every step; the libm calls cost twice as much."""
    if not abs(theta) <= _SINCOS_RANGE:
        return np.sin(theta), np.cos(theta)
    k = np.rint(theta * 0.6366197723675814)
    r = ((theta - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    s = r + r * z * (-1.6666666666666666e-01 + z * (8.3333333333333332e-03 + z * (
        -1.9841269841269841e-04 + z * (2.7557319223985893e-06 + z * (-2.5052108385441720e-08 + z * (
            1.6059043836821613e-10 + z * (-7.6471637318198164e-13 + z * 2.8114572543455206e-15)))))))
    c = 1.0 + z * (-0.5 + z * (4.1666666666666664e-02 + z * (-1.3888888888888889e-03 + z * (
        2.4801587301587302e-05 + z * (-2.7557319223985888e-07 + z * (2.0876756987868100e-09 + z * (
            -1.1470745597729725e-11 + z * 4.7794773323873853e-14)))))))
    q = np.int64(k) & 3  # quadrant: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s)
    odd = (q & 1) == 1
    sin_t = c if odd else s
    cos_t = s if odd else c
    if q == 1 or q == 2:
        cos_t = -cos_t
    if q >= 2:
        sin_t = -sin_t
    return sin_t, cos_t


@kernel(inline="always")
def velocities(cells, mesh, w, prm, theta, v, pol, d_valid):
    """Geometry, forces and velocities v = v0 n + μ F at the current positions ``cells.x``
    and the angles ``theta`` (Eq. 2); ``pol`` receives n = (cos θ, sin θ). ``d_valid``: the
    circumcentres and cell shapes in the workspace ``w`` already belong to these positions."""
    # the structs' members are read once, up front: a struct still in use further down is
    # increfed and decrefed member by member (26 for the workspace) on every call
    x, L = cells.x, cells.L
    tri, sh, nbr, opp = mesh.tri, mesh.sh, mesh.nbr, mesh.opp
    d, area, perim, evec, eunit, F, ca, cp = w.d, w.area, w.perim, w.evec, w.eunit, w.F, w.ca, w.cp
    v0, mu, KA, KP, A0, P0 = prm.v0, prm.mu, prm.KA, prm.KP, prm.A0, prm.P0
    if not d_valid:
        circumcentres(x, L, tri, sh, d)
        cell_shapes(tri, nbr, opp, d, area, perim, evec, eunit)
    if KA != 0.0 or KP != 0.0:
        tissue_forces(tri, nbr, opp, d, evec, eunit, area, perim, KA, KP, A0, P0, F, ca, cp)
    else:
        F[:] = 0.0
    for i in range(x.shape[0]):
        s, c = sincos(theta[i])
        pol[i, 0] = c
        pol[i, 1] = s
        v[i, 0] = v0 * c + mu * F[i, 0]
        v[i, 1] = v0 * s + mu * F[i, 1]


@kernel
def sin_misalignment(cos_t, sin_t, vx, vy):
    """sin(θ − φ) from (cos θ, sin θ) and v, φ = arg v, without evaluating φ; 0 when v = 0."""
    s = np.sqrt(vx * vx + vy * vy)
    if s == 0.0:
        return 0.0
    return (sin_t * vx - cos_t * vy) / s


@kernel
def _exact_relaxation(theta_i, vx, vy, decay):
    """θ after exact relaxation of ∂t ψ = −J sin ψ over one step (decay = e^{−J dt})."""
    if vx == 0.0 and vy == 0.0:
        return theta_i
    phi = np.arctan2(vy, vx)
    psi = theta_i - phi
    psi = psi - 2.0 * np.pi * np.floor((psi + np.pi) / (2.0 * np.pi))  # [−π, π)
    new = 2.0 * np.arctan(np.tan(0.5 * psi) * decay)
    return theta_i + (new - psi)


@kernel
def euler_polarity(theta, pol, v, noise, J, Dr, dt):
    """Explicit Euler θ update from the start-of-step velocities (Eq. 3), then the noise:
    θ += −J dt sin(θ − φ) + √(2 D_r dt) ξ."""
    for i in range(theta.shape[0]):
        if J != 0.0:
            theta[i] -= J * dt * sin_misalignment(pol[i, 0], pol[i, 1], v[i, 0], v[i, 1])
        if Dr > 0.0:
            theta[i] += noise[i]


@kernel
def exact_polarity(theta, v, noise, J, Dr, decay):
    """θ update by exact relaxation of ∂t ψ = −J sin ψ at frozen φ (decay = e^{−J dt}), then
    the noise (Lie splitting)."""
    for i in range(theta.shape[0]):
        if J != 0.0:
            theta[i] = _exact_relaxation(theta[i], v[i, 0], v[i, 1], decay)
        if Dr > 0.0:
            theta[i] += noise[i]


@kernel
def polarity_step(theta, pol, v, noise, J, Dr, dt, decay, code):
    """:func:`exact_polarity` for ``code`` 1 (``exact_align``), else :func:`euler_polarity`:
    the polarity update of the schemes by their registry code, for the single-cell reduced
    models of :mod:`spvmpi.studies.accuracy` (the step loop calls the two directly)."""
    if code == 1:
        exact_polarity(theta, v, noise, J, Dr, decay)
    else:
        euler_polarity(theta, pol, v, noise, J, Dr, dt)


@kernel
def step_displacements(x, v, dt, xold, delta):
    """xold = x, delta = dt v; returns the largest squared displacement (nan as soon as one
    is nan, so that a diverged velocity cannot hide behind a finite maximum)."""
    maxd2 = 0.0
    for i in range(x.shape[0]):
        xold[i, 0] = x[i, 0]
        xold[i, 1] = x[i, 1]
        delta[i, 0] = dt * v[i, 0]
        delta[i, 1] = dt * v[i, 1]
        d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
        if d2 != d2:
            return d2
        if d2 > maxd2:
            maxd2 = d2
    return maxd2


@kernel
def move_by(x, xold, delta):
    """x = xold + delta."""
    for i in range(x.shape[0]):
        x[i, 0] = xold[i, 0] + delta[i, 0]
        x[i, 1] = xold[i, 1] + delta[i, 1]


