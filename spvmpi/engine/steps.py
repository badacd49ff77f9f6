"""One jitted step function per scheme of :data:`spvmpi.engine.schemes.SCHEMES`.

A step function finishes one step of Eqs. 2-3 that the step loop (:mod:`spvmpi.engine.dynamics`)
has begun: the velocities ``w.v`` and directions ``w.pol`` at the start of the step, the
Gaussian increments ``w.noise`` = √(2 D_r dt) ξ, ``w.xold`` = x and ``w.delta`` = dt v are in
the workspace, and ``m`` ≥ 1 is the number of Euler sub-steps the positions need (m > 1: a
stiff moment, see :data:`spvmpi.engine.dynamics.SPLIT_DISPLACEMENT`). Its signature is

    step(m, cells, mesh, w, prm, dt, counts) -> (status, applied, d_valid)

(:mod:`spvmpi.engine.structs`); it moves the cells, updates θ, repairs the triangulation and
returns the status (``STATUS_*``), whether the step was applied (on failure), and whether the
geometry in ``w`` already belongs to the new positions. Adding a scheme is one such function
decorated with ``@step_function(name)`` plus its entry in :data:`spvmpi.engine.schemes.SCHEMES`.
Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

from spvmpi.engine import schemes
from spvmpi.engine.flips import flip_flagged, move_and_repair
from spvmpi.engine.geometry import (
    cell_shapes_of,
    circumcentres_of,
    circumcentres_shapes_checked,
)
from spvmpi.engine.jit import kernel
from spvmpi.engine.kinematics import (
    move_by,
    euler_polarity,
    exact_polarity,
    sin_misalignment,
    velocities,
)
from spvmpi.engine.substeps import local_substeps
from spvmpi.engine.tessellation import STATUS_FLIP_FAILED, STATUS_INVERTED, STATUS_OK

STATUS_NONFINITE = 10
STATUS_TOO_FAST = 11
STATUS_PREDICTOR_FAILED = 12

#: registry code (:attr:`spvmpi.engine.schemes.Scheme.code`) -> jitted step function
STEP_FUNCTIONS: dict = {}


def step_function(name: str):
    """Register the decorated jitted function as the step of scheme ``name`` (which must be
    in :data:`spvmpi.engine.schemes.SCHEMES`)."""
    def register(fn):
        STEP_FUNCTIONS[schemes.SCHEMES[name].code] = fn
        return fn
    return register


def scheme_step(code, m, cells, mesh, w, prm, dt, counts):
    """The step of the scheme with registry ``code`` (a compile-time literal in jitted code)."""
    raise NotImplementedError("scheme_step is only callable from jitted code")


@overload(scheme_step, inline="always")
def _scheme_step_impl(code, m, cells, mesh, w, prm, dt, counts):
    if not isinstance(code, types.IntegerLiteral):
        return None
    fn = STEP_FUNCTIONS[code.literal_value]

    def impl(code, m, cells, mesh, w, prm, dt, counts):
        return fn(m, cells, mesh, w, prm, dt, counts)
    return impl


# ---------------------------------------------------------------------------------- pieces
@kernel
def repair(cells, mesh, w, counts):
    """Move x = xold + delta with a full Lawson sweep (:func:`move_and_repair`)."""
    return move_and_repair(cells.x, w.xold, w.delta, cells.L, mesh.tri, mesh.sh, mesh.nbr,
                           mesh.opp, w.d, w.stack, w.dirty, w.touched, counts)


@kernel
def split_positions(m, cells, mesh, w, prm, dt, counts):
    """Move the positions through m Euler sub-steps of dt/m, θ held at its start value; the
    first uses the velocities ``w.v`` already computed, the others re-evaluate them."""
    counts[2] += 1
    x = cells.x
    w.theta2[:] = cells.theta
    h = dt / m
    for j in range(m):
        vel = w.v
        if j > 0:
            velocities(cells, mesh, w, prm, w.theta2, w.v2, w.pol2, False)
            vel = w.v2
        for i in range(x.shape[0]):
            w.xold[i, 0] = x[i, 0]
            w.xold[i, 1] = x[i, 1]
            w.delta[i, 0] = h * vel[i, 0]
            w.delta[i, 1] = h * vel[i, 1]
        if not np.isfinite(w.delta).all():
            return STATUS_NONFINITE
        status = repair(cells, mesh, w, counts)
        if status != STATUS_OK:
            return status
    return STATUS_OK


@kernel(inline="always")
def move_local(cells, mesh, w, counts):
    """x = xold + delta, then one fused pass computes the next step's circumcentres and cell
    shapes and flags the edges to test; flips and inverted triangles are repaired locally.
    Returns (status, applied, d_valid) as a step function does."""
    x, L, tri, sh, nbr, opp = cells.x, cells.L, mesh.tri, mesh.sh, mesh.nbr, mesh.opp
    xold, delta, d, stack, dirty, touched = w.xold, w.delta, w.d, w.stack, w.dirty, w.touched
    area, perim, evec, eunit, inverted = w.area, w.perim, w.evec, w.eunit, w.inverted
    cell_marks, cell_list, ring = w.cell_marks, w.cell_list, w.ring
    lag_cells, lag_tris, vertex_tri = w.lag_cells, w.lag_tris, w.vertex_tri
    move_by(x, xold, delta)
    nflag, ninv = circumcentres_shapes_checked(x, L, tri, sh, nbr, opp, d, stack, area, perim,
                                               evec, eunit, inverted)
    if nflag < 0:  # the pre-filter's stack is full: back, and move with a full sweep
        x[:] = xold
        return move_and_repair(x, xold, delta, L, tri, sh, nbr, opp, d, stack, dirty, touched,
                               counts), True, False
    flips = 0
    nt = 0
    if ninv > 0:
        # the move inverted triangles: the cells around them catch up in topological
        # sub-steps, the rest of the tissue is done
        flips, nt = local_substeps(x, xold, delta, L, tri, sh, nbr, opp, stack, nflag, inverted,
                                   ninv, dirty, touched, cell_marks, lag_cells, lag_tris,
                                   vertex_tri, counts)
        if flips < 0:
            return (STATUS_INVERTED if flips == -2 else STATUS_FLIP_FAILED), True, False
    elif nflag > 0:
        flips, nt = flip_flagged(x, L, tri, sh, nbr, opp, stack, nflag, dirty, touched, 0)
        if flips < 0:
            for j in range(nt):
                dirty[touched[j]] = False
            return STATUS_FLIP_FAILED, True, False
    if nt > 0:
        counts[0] += flips
        circumcentres_of(x, L, tri, sh, d, touched, nt, dirty)
        cell_shapes_of(tri, nbr, opp, d, area, perim, evec, eunit, touched, nt, cell_marks,
                       cell_list, ring)
    return STATUS_OK, True, True


# ---------------------------------------------------------------------------------- schemes
@step_function("euler")
@kernel(inline="always")
def euler_step(m, cells, mesh, w, prm, dt, counts):
    """The paper's Euler–Maruyama scheme: r += dt v, θ += −J dt sin(θ − φ) + √(2 D_r dt) ξ."""
    if m > 1:
        status = split_positions(m, cells, mesh, w, prm, dt, counts)
        if status == STATUS_NONFINITE:
            return status, False, False
        euler_polarity(cells.theta, w.pol, w.v, w.noise, prm.J, prm.Dr, dt)
        return status, True, False
    euler_polarity(cells.theta, w.pol, w.v, w.noise, prm.J, prm.Dr, dt)
    return move_local(cells, mesh, w, counts)


@step_function("exact_align")
@kernel(inline="always")
def exact_align_step(m, cells, mesh, w, prm, dt, counts):
    """Euler positions; the alignment ∂t ψ = −J sin ψ (ψ = θ − φ, φ frozen over the step)
    relaxed exactly, tan(ψ'/2) = tan(ψ/2) e^{−J dt}, then the noise (Lie splitting). Stable
    for any J·dt (explicit Euler overshoots for J·dt > 2)."""
    decay = np.exp(-prm.J * dt)
    if m > 1:
        status = split_positions(m, cells, mesh, w, prm, dt, counts)
        if status == STATUS_NONFINITE:
            return status, False, False
        exact_polarity(cells.theta, w.v, w.noise, prm.J, prm.Dr, decay)
        return status, True, False
    exact_polarity(cells.theta, w.v, w.noise, prm.J, prm.Dr, decay)
    return move_local(cells, mesh, w, counts)


@step_function("heun")
@kernel(inline="always")
def heun_step(m, cells, mesh, w, prm, dt, counts):
    """Stochastic Heun (predictor–corrector, trapezoidal) for the positions and the alignment
    drift, with the same Gaussian increments in both stages: weak order 2 in the drift for
    additive noise; two force evaluations per step. A split step (m > 1) is an Euler step."""
    if m > 1:
        return euler_step(m, cells, mesh, w, prm, dt, counts)
    x, theta, J = cells.x, cells.theta, prm.J
    # predictor: Euler in r and θ, with the same Gaussian increments as the corrector
    w.theta2[:] = theta
    euler_polarity(w.theta2, w.pol, w.v, w.noise, J, prm.Dr, dt)
    if repair(cells, mesh, w, counts) != STATUS_OK:
        x[:] = w.xold
        return STATUS_PREDICTOR_FAILED, False, False
    velocities(cells, mesh, w, prm, w.theta2, w.v2, w.pol2, False)
    # corrector: trapezoidal drift; move from the predicted to the corrected positions
    v, v2, pol, pol2, xold, delta = w.v, w.v2, w.pol, w.pol2, w.xold, w.delta
    for i in range(x.shape[0]):
        for c in range(2):
            target = xold[i, c] + 0.5 * dt * (v[i, c] + v2[i, c])
            delta[i, c] = target - x[i, c]
            xold[i, c] = x[i, c]
        if J != 0.0:
            theta[i] -= 0.5 * J * dt * (
                sin_misalignment(pol[i, 0], pol[i, 1], v[i, 0], v[i, 1])
                + sin_misalignment(pol2[i, 0], pol2[i, 1], v2[i, 0], v2[i, 1])
            )
        if prm.Dr > 0.0:
            theta[i] += w.noise[i]
    if not np.isfinite(delta).all():
        return STATUS_NONFINITE, True, False
    return repair(cells, mesh, w, counts), True, False
