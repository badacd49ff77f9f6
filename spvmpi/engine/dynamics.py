"""Time stepping of the polar SPV model: one fused Numba loop over many steps.

Equations (paper, Eqs. 2–3), units length √A0 and time 1/(μ K_A A0):

    ∂t r_i = v_i = v0 n_i + μ F_i,          n_i = (cos θ_i, sin θ_i),
    ∂t θ_i = −J sin(θ_i − φ_i) + η_i,       ⟨η_i(t) η_j(s)⟩ = 2 D_r δ_ij δ(t − s),

with φ_i the direction of the same-step velocity v_i (as in the public reference code).

Schemes, chosen by name (:data:`SCHEMES`):

``euler``
    The paper's Euler–Maruyama scheme: r += dt v, θ += −J dt sin(θ − φ) + √(2 D_r dt) ξ.
``exact_align``
    Positions as ``euler``; the alignment relaxation ∂t ψ = −J sin ψ (ψ = θ − φ, φ frozen
    over the step) is integrated exactly, tan(ψ'/2) = tan(ψ/2) e^{−J dt}, then the noise is
    added (Lie splitting). Stable for any J·dt; explicit Euler overshoots for J·dt > 2.
``heun``
    Stochastic Heun (predictor–corrector, trapezoidal) for the positions and the alignment
    drift, with the same Gaussian increments in both stages: weak order 2 in the drift
    for additive noise. Two force evaluations per step.

Quantities recorded at step s describe the state x(s) and the velocities v(s) that carry it to
x(s+1); a call covering steps s0 … s0+n−1 records every s in that range that is due.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from spvmpi.engine.forces import energy, tissue_forces
from spvmpi.engine.geometry import (
    cell_shapes,
    cell_shapes_of,
    circumcentres,
    circumcentres_of,
    circumcentres_shapes_checked,
)
from spvmpi.engine.tessellation import (
    STATUS_FLIP_FAILED,
    STATUS_INVERTED,
    STATUS_OK,
    WRAP_EVERY,
    flip_flagged,
    local_substeps,
    move_and_repair,
    wrap_into_box,
)

from spvmpi.engine import schemes as _schemes, series as _series  # noqa: E402

SCHEMES = {name: s.code for name, s in _schemes.SCHEMES.items()}
SERIES = _series.names()

STATUS_NONFINITE = 10
STATUS_TOO_FAST = 11
STATUS_PREDICTOR_FAILED = 12
#: default largest displacement of a cell in one step (units √A0): a step that would move
#: some cell further has its positions integrated as 2^k shorter Euler sub-steps (counted
#: as ``split_steps``); needing more than 1024 sub-steps refuses the run. Such stiff moments
#: happen when two cell centres come very close (forces grow like 1/distance).
SPLIT_DISPLACEMENT = 0.5
MAX_SPLIT = 1024


def make_workspace(n: int, n_triangles: int):
    """Scratch arrays of the step loop, as one tuple (see :func:`run_steps`)."""
    T = n_triangles
    return (
        np.empty(6 * T),  # d: vertex − cell-centre vectors (flat, tessellation.FLAT)
        np.empty(n),  # area
        np.empty(n),  # perimeter
        np.empty(6 * T),  # evec: Voronoi edge vectors (flat)
        np.zeros((n, 2)),  # F
        np.zeros((n, 2)),  # v
        np.zeros((n, 2)),  # v2 (second stage)
        np.empty((n, 2)),  # xold
        np.empty((n, 2)),  # delta
        np.empty(8 * T, dtype=np.int64),  # Lawson stack
        np.zeros(n),  # theta2 (second stage / start of step)
        np.zeros(n),  # noise
        np.empty(n),  # ca
        np.empty(n),  # cp
        np.empty((n, 2)),  # pol = (cos θ, sin θ)
        np.empty((n, 2)),  # pol2
        np.empty(6 * T),  # eunit: Voronoi edge unit vectors (flat)
        np.zeros(T, dtype=np.bool_),  # dirty: triangles changed by flips
        np.empty(T, dtype=np.int64),  # touched: their list
        np.zeros(n, dtype=np.bool_),  # cell marks (cells whose shapes are updated)
        np.empty((n, 3), dtype=np.int64),  # their list: cell, a triangle and corner of it
        np.empty(T, dtype=np.int64),  # ring of half-edges around one cell
        np.empty(T, dtype=np.int64),  # inverted triangles of a move
        np.empty(3 * T, dtype=np.int64),  # triangles around the lagging cells
        np.empty(n, dtype=np.int64),  # the lagging cells
        np.empty(n, dtype=np.int64),  # a triangle at each cell
    )


# π/2 in three parts (33 significant bits in the first two, so k·part is exact for |k| < 2^20)
_PIO2_1 = 1.5707963267341256
_PIO2_2 = 6.077100506303966e-11
_PIO2_3 = 2.0222662487959506e-21
#: beyond this |θ| :func:`sincos` falls back to the library functions
_SINCOS_RANGE = 1.0e5


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _velocities(x, theta, L, tri, sh, nbr, opp, w, prm, v, pol, d_valid):
    """Geometry, forces and velocities v = v0 n + μ F at the current positions (Eq. 2);
    ``pol`` receives n = (cos θ, sin θ). ``d_valid``: the circumcentres and cell shapes in
    the workspace already belong to these positions."""
    d, area, perim, evec, F = w[0], w[1], w[2], w[3], w[4]
    ca, cp, eunit = w[12], w[13], w[16]
    v0, mu, KA, KP, A0, P0 = prm[0], prm[1], prm[4], prm[5], prm[6], prm[7]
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


@njit(cache=True, error_model="numpy")
def _sin_misalignment(cos_t, sin_t, vx, vy):
    """sin(θ − φ) from (cos θ, sin θ) and v, φ = arg v, without evaluating φ; 0 when v = 0."""
    s = np.sqrt(vx * vx + vy * vy)
    if s == 0.0:
        return 0.0
    return (sin_t * vx - cos_t * vy) / s


@njit(cache=True, error_model="numpy")
def _exact_relaxation(theta_i, vx, vy, decay):
    """θ after exact relaxation of ∂t ψ = −J sin ψ over one step (decay = e^{−J dt})."""
    if vx == 0.0 and vy == 0.0:
        return theta_i
    phi = np.arctan2(vy, vx)
    psi = theta_i - phi
    psi = psi - 2.0 * np.pi * np.floor((psi + np.pi) / (2.0 * np.pi))  # [−π, π)
    new = 2.0 * np.arctan(np.tan(0.5 * psi) * decay)
    return theta_i + (new - psi)


@njit(cache=True, error_model="numpy")
def _polarity_step(theta, pol, v, noise, J, Dr, dt, decay, scheme):
    """θ update of one step from the start-of-step velocities (Eq. 3): explicit Euler
    (``euler``) or exact relaxation at frozen φ (``exact_align``), then the noise."""
    for i in range(theta.shape[0]):
        if J != 0.0:
            if scheme == 1:
                theta[i] = _exact_relaxation(theta[i], v[i, 0], v[i, 1], decay)
            else:
                theta[i] -= J * dt * _sin_misalignment(pol[i, 0], pol[i, 1], v[i, 0], v[i, 1])
        if Dr > 0.0:
            theta[i] += noise[i]


@njit(cache=True, error_model="numpy")
def _displacements(x, v, dt, xold, delta):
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


@njit(cache=True, error_model="numpy")
def _move(x, xold, delta):
    """x = xold + delta."""
    for i in range(x.shape[0]):
        x[i, 0] = xold[i, 0] + delta[i, 0]
        x[i, 1] = xold[i, 1] + delta[i, 1]


@njit(cache=True, error_model="numpy")
def _split_positions(x, theta0, L, tri, sh, nbr, opp, w, prm, counts, dt, m):
    """Move the positions through m Euler sub-steps of dt/m; the first uses the velocities
    ``w.v`` already computed, the others re-evaluate them at the fixed polarity ``theta0``."""
    v, v2, xold, delta, stack, pol2 = w[5], w[6], w[7], w[8], w[9], w[15]
    dirty, touched = w[17], w[18]
    n = x.shape[0]
    h = dt / m
    for j in range(m):
        vel = v
        if j > 0:
            _velocities(x, theta0, L, tri, sh, nbr, opp, w, prm, v2, pol2, False)
            vel = v2
        for i in range(n):
            xold[i, 0] = x[i, 0]
            xold[i, 1] = x[i, 1]
            delta[i, 0] = h * vel[i, 0]
            delta[i, 1] = h * vel[i, 1]
        if not np.isfinite(delta).all():
            return STATUS_NONFINITE
        status = move_and_repair(x, xold, delta, L, tri, sh, nbr, opp, w[0], stack, dirty, touched, counts)
        if status != STATUS_OK:
            return status
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def _record_series(s_idx, series_out, rec, area, perim, v, prm):
    n = area.shape[0]
    if rec[0]:
        sx = 0.0
        sy = 0.0
        for i in range(n):
            sp = np.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
            if sp > 0.0:
                sx += v[i, 0] / sp
                sy += v[i, 1] / sp
        series_out[s_idx, 0] = np.sqrt(sx * sx + sy * sy) / n
    if rec[1]:
        qs = 0.0
        for i in range(n):
            qs += perim[i] / np.sqrt(area[i])
        series_out[s_idx, 1] = qs / n
    if rec[2]:
        series_out[s_idx, 2] = energy(area, perim, prm[4], prm[5], prm[6], prm[7])
    if rec[3]:
        ss = 0.0
        for i in range(n):
            ss += np.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
        series_out[s_idx, 3] = ss / n


@njit(cache=True, error_model="numpy")
def run_steps(x, img, theta, L, tri, sh, nbr, opp, prm, dt, scheme, step0, nsteps, rng,
              series_every, rec, series_steps, series_out, frame_steps, frame_pos, frame_theta,
              counts, w, reuse_noise, split_disp):
    """Integrate ``nsteps`` steps in place. Returns (status, steps_done, n_series, n_frames).

    ``prm`` = (v0, μ, J, D_r, K_A, K_P, A0, P0); ``w`` from :func:`make_workspace`;
    ``counts`` accumulates (flips, topological sub-steps, split steps). On a topology
    failure the step has been applied but the caller must rebuild the triangulation
    before continuing; for STATUS_NONFINITE, STATUS_TOO_FAST and STATUS_PREDICTOR_FAILED
    nothing of the step was applied (its records are dropped).
    """
    area, perim = w[1], w[2]
    d, v, v2, xold, delta, stack = w[0], w[5], w[6], w[7], w[8], w[9]
    theta2, noise, pol, pol2, dirty, touched = w[10], w[11], w[14], w[15], w[17], w[18]
    n = x.shape[0]
    d_valid = False
    J = prm[2]
    Dr = prm[3]
    noise_amp = np.sqrt(2.0 * Dr * dt)
    decay = np.exp(-J * dt)
    ns = 0
    nf = 0
    fptr = 0  # skip frames scheduled before this call
    while fptr < frame_steps.shape[0] and frame_steps[fptr] < step0:
        fptr += 1
    for k in range(nsteps):
        s = step0 + k
        if s % WRAP_EVERY == 0:
            wrap_into_box(x, img, L, tri, sh)
            d_valid = False
        _velocities(x, theta, L, tri, sh, nbr, opp, w, prm, v, pol, d_valid)
        d_valid = False
        ns_k = ns  # records of this step are dropped if the step is not applied
        nf_k = nf
        if series_every > 0 and s % series_every == 0:
            series_steps[ns] = s
            _record_series(ns, series_out, rec, area, perim, v, prm)
            ns += 1
        if fptr < frame_steps.shape[0] and frame_steps[fptr] == s:
            for i in range(n):
                frame_pos[nf, i, 0] = x[i, 0] + L * img[i, 0]
                frame_pos[nf, i, 1] = x[i, 1] + L * img[i, 1]
                frame_theta[nf, i] = theta[i]
            nf += 1
            fptr += 1
        # Gaussian increments of this step, drawn in cell order (none when D_r = 0)
        if Dr > 0.0 and not (k == 0 and reuse_noise):
            for i in range(n):
                noise[i] = noise_amp * rng.standard_normal()
        maxd2 = _displacements(x, v, dt, xold, delta)
        if not np.isfinite(maxd2):
            return STATUS_NONFINITE, k, ns_k, nf_k
        m = 1
        if maxd2 > split_disp * split_disp:
            # a stiff moment (two centres very close): integrate this step's positions as m
            # Euler sub-steps of dt/m with re-evaluated forces, θ held at its start value
            ratio = np.sqrt(maxd2) / split_disp
            while m < ratio:
                m *= 2
            if m > MAX_SPLIT:
                return STATUS_TOO_FAST, k, ns_k, nf_k
        if m > 1:
            counts[2] += 1
            theta2[:] = theta
            status = _split_positions(x, theta2, L, tri, sh, nbr, opp, w, prm, counts, dt, m)
            if status == STATUS_NONFINITE:
                return status, k, ns_k, nf_k
            _polarity_step(theta, pol, v, noise, J, Dr, dt, decay, scheme if scheme < 2 else 0)
            if status != STATUS_OK:  # topology lost mid-split: rebuild, skip the rest
                return status, k + 1, ns, nf
            continue
        if scheme == 2:
            # predictor: Euler in r and θ, with the same Gaussian increments as the corrector
            theta2[:] = theta
            _polarity_step(theta2, pol, v, noise, J, Dr, dt, decay, 0)
            status = move_and_repair(x, xold, delta, L, tri, sh, nbr, opp, w[0], stack, dirty, touched, counts)
            if status != STATUS_OK:
                x[:] = xold
                return STATUS_PREDICTOR_FAILED, k, ns_k, nf_k
            _velocities(x, theta2, L, tri, sh, nbr, opp, w, prm, v2, pol2, False)
            # corrector: trapezoidal drift; move from the predicted to the corrected positions
            for i in range(n):
                for c in range(2):
                    target = xold[i, c] + 0.5 * dt * (v[i, c] + v2[i, c])
                    delta[i, c] = target - x[i, c]
                    xold[i, c] = x[i, c]
                if J != 0.0:
                    theta[i] -= 0.5 * J * dt * (
                        _sin_misalignment(pol[i, 0], pol[i, 1], v[i, 0], v[i, 1])
                        + _sin_misalignment(pol2[i, 0], pol2[i, 1], v2[i, 0], v2[i, 1])
                    )
                if Dr > 0.0:
                    theta[i] += noise[i]
            if not np.isfinite(delta).all():
                return STATUS_NONFINITE, k + 1, ns, nf
            status = move_and_repair(x, xold, delta, L, tri, sh, nbr, opp, w[0], stack, dirty,
                                     touched, counts)
        else:
            _polarity_step(theta, pol, v, noise, J, Dr, dt, decay, scheme)
            # fast path: move, then one fused pass computes the next step's circumcentres and
            # cell shapes and flags the edges to test; flips are repaired locally
            _move(x, xold, delta)
            nflag, ninv = circumcentres_shapes_checked(x, L, tri, sh, nbr, opp, d, stack, area,
                                                       perim, w[3], w[16], w[22])
            if nflag >= 0:
                if ninv > 0:
                    # the move inverted triangles: the cells around them catch up in
                    # topological sub-steps, the rest of the tissue is done
                    flips, nt = local_substeps(x, xold, delta, L, tri, sh, nbr, opp, stack, nflag,
                                               w[22], ninv, dirty, touched, w[19], w[24], w[23],
                                               w[25], counts)
                    if flips < 0:
                        return STATUS_INVERTED if flips == -2 else STATUS_FLIP_FAILED, k + 1, ns, nf
                elif nflag > 0:
                    flips, nt = flip_flagged(x, L, tri, sh, nbr, opp, stack, nflag, dirty, touched, 0)
                    if flips < 0:
                        for j in range(nt):
                            dirty[touched[j]] = False
                        return STATUS_FLIP_FAILED, k + 1, ns, nf
                else:
                    flips = 0
                    nt = 0
                if nt > 0:
                    counts[0] += flips
                    circumcentres_of(x, L, tri, sh, d, touched, nt, dirty)
                    cell_shapes_of(tri, nbr, opp, d, area, perim, w[3], w[16], touched, nt,
                                   w[19], w[20], w[21])
                d_valid = True
                continue
            x[:] = xold  # the pre-filter's stack is full: back, and move with a full sweep
            status = move_and_repair(x, xold, delta, L, tri, sh, nbr, opp, w[0], stack, dirty,
                                     touched, counts)
        if status != STATUS_OK:
            return status, k + 1, ns, nf
    return STATUS_OK, nsteps, ns, nf
