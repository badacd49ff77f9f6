"""Time stepping of the polar SPV model: one fused Numba loop over many steps.

Each step (paper, Eqs. 2-3; :mod:`spvmpi.engine.kinematics`) evaluates the geometry, forces and
velocities at the current state, records what is due (:mod:`spvmpi.engine.recorder`), draws the
Gaussian increments in cell order, and hands over to the step function of the chosen scheme
(:mod:`spvmpi.engine.steps`, one per entry of :data:`spvmpi.engine.schemes.SCHEMES`). The loop
is compiled once per scheme: the scheme's registry code is a compile-time literal, so no branch
on the scheme is taken inside it. Units: length √A0, time 1/(μ K_A A0).

Quantities recorded at step s describe the state x(s) and the velocities v(s) that carry it to
x(s+1); a call covering steps s0 … s0+n−1 records every s in that range that is due.
"""
from __future__ import annotations

import numpy as np
from numba import literally, typeof, types

from spvmpi.engine import schemes as _schemes
from spvmpi.engine import series as _series
from spvmpi.engine.jit import kernel
from spvmpi.engine.kinematics import step_displacements, velocities
from spvmpi.engine.recorder import record_frame, record_series
from spvmpi.engine.steps import (  # noqa: F401
    STATUS_NONFINITE,
    STATUS_PREDICTOR_FAILED,
    STATUS_TOO_FAST,
    scheme_step,
)
from spvmpi.engine.tessellation import STATUS_OK, WRAP_EVERY, wrap_into_box

#: scheme name -> registry code (the studies' single-cell models take the code)
SCHEMES = {name: s.code for name, s in _schemes.SCHEMES.items()}
SERIES = _series.names()

#: default largest displacement of a cell in one step (units √A0): a step that would move
#: some cell further has its positions integrated as 2^k shorter Euler sub-steps (counted
#: as ``split_steps``); needing more than 1024 sub-steps refuses the run. Such stiff moments
#: happen when two cell centres come very close (forces grow like 1/distance).
SPLIT_DISPLACEMENT = 0.5
MAX_SPLIT = 1024


@kernel
def _split_factor(maxd2, split_disp):
    """The number m = 2^k of Euler sub-steps that keeps every move within ``split_disp``
    (1 when the step is short enough); > MAX_SPLIT means refuse."""
    m = 1
    if maxd2 > split_disp * split_disp:
        ratio = np.sqrt(maxd2) / split_disp
        while m < ratio:
            m *= 2
    return m


@kernel
def _draw_noise(noise, amp, rng):
    """Gaussian increments √(2 D_r dt) ξ_i of one step, drawn in cell order."""
    for i in range(noise.shape[0]):
        noise[i] = amp * rng.standard_normal()


@kernel
def _first_frame(frame_steps, step0):
    """Index of the first frame scheduled at or after ``step0``."""
    fptr = 0
    while fptr < frame_steps.shape[0] and frame_steps[fptr] < step0:
        fptr += 1
    return fptr


@kernel
def _step_loop(scheme, cells, mesh, prm, clock, rec, w, counts, rng):
    """Integrate ``clock.nsteps`` steps in place (see :func:`run_steps`)."""
    code = literally(scheme)
    dt = clock.dt
    noise_amp = np.sqrt(2.0 * prm.Dr * dt)
    d_valid = False
    ns = 0
    nf = 0
    fptr = _first_frame(rec.frame_steps, clock.step0)
    for k in range(clock.nsteps):
        s = clock.step0 + k
        if s % WRAP_EVERY == 0:
            wrap_into_box(cells.x, cells.img, cells.L, mesh.tri, mesh.sh)
            d_valid = False
        velocities(cells, mesh, w, prm, cells.theta, w.v, w.pol, d_valid)
        ns_k = ns  # records of this step are dropped if the step is not applied
        nf_k = nf
        if rec.series_every > 0 and s % rec.series_every == 0:
            rec.steps[ns] = s
            record_series(rec.out[ns], rec.flags, w.area, w.perim, w.v, cells.theta, prm)
            ns += 1
        if fptr < rec.frame_steps.shape[0] and rec.frame_steps[fptr] == s:
            record_frame(nf, cells, rec)
            nf += 1
            fptr += 1
        if prm.Dr > 0.0 and not (k == 0 and clock.reuse_noise):
            _draw_noise(w.noise, noise_amp, rng)
        maxd2 = step_displacements(cells.x, w.v, dt, w.xold, w.delta)
        if not np.isfinite(maxd2):
            return STATUS_NONFINITE, k, ns_k, nf_k
        m = _split_factor(maxd2, clock.split_disp)
        if m > MAX_SPLIT:
            return STATUS_TOO_FAST, k, ns_k, nf_k
        status, applied, d_valid = scheme_step(code, m, cells, mesh, w, prm, dt, counts)
        if status != STATUS_OK:
            if applied:
                return status, k + 1, ns, nf
            return status, k, ns_k, nf_k
    return STATUS_OK, clock.nsteps, ns, nf


_ENTRY: dict = {}


def run_steps(scheme: str, cells, mesh, prm, clock, rec, w, counts, rng):
    """Integrate ``clock.nsteps`` steps of scheme ``scheme`` in place (the structs of
    :mod:`spvmpi.engine.structs`). Returns (status, steps_done, n_series, n_frames).

    ``counts`` accumulates (flips, topological sub-steps, split steps). On a topology failure
    the step has been applied but the caller must rebuild the triangulation before
    continuing; for STATUS_NONFINITE, STATUS_TOO_FAST and STATUS_PREDICTOR_FAILED nothing of
    the step was applied (its records are dropped). The loop specialised to the scheme is
    looked up once per argument types (compiled, or loaded from Numba's cache, on first use).
    """
    args = (cells, mesh, prm, clock, rec, w, counts, rng)
    sig = (types.literal(_schemes.SCHEMES[scheme].code),) + tuple(typeof(a) for a in args)
    entry = _ENTRY.get(sig)
    if entry is None:
        if sig not in _step_loop.overloads:
            _step_loop.compile(sig)
        entry = _ENTRY[sig] = _step_loop.overloads[sig].entry_point
    return entry(sig[0].literal_value, *args)
