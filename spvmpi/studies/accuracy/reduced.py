"""Part A1/A2: reduced models with exact answers, stepped with the engine's own formulas.

A1 alignment relaxation (φ frozen, D_r = 0) uses :func:`spvmpi.engine.kinematics.polarity_step`
(and, for Heun, the engine's predictor and trapezoidal corrector written with
:func:`spvmpi.engine.kinematics.sin_misalignment`). A2 tethered particle uses the integrator of
the theory package, :func:`spvmpi.theory.sde.tethered_common_paths` (Euler and Heun on common
Brownian paths). Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import math
import time

import numpy as np

from spvmpi.engine.jit import kernel
from spvmpi.engine.kinematics import polarity_step, sin_misalignment
from spvmpi.studies.accuracy import exact
from spvmpi.studies.accuracy.config import Config, scheme_code, uses_heun_positions
from spvmpi.theory.sde import tethered_common_paths

#: kernel code of the engine's Heun scheme (the reduced model writes its corrector out)
_HEUN = scheme_code("heun")


@kernel
def _relax_path(psi0, J, dt, nsteps, scheme, heun_code, out):
    """ψ after each step of the reduced alignment model (φ = 0 frozen, D_r = 0), with the
    engine's polarity update. out[k] = ψ after k steps (out has nsteps + 1 entries)."""
    theta = np.array([psi0])
    theta2 = np.zeros(1)
    pol = np.zeros((1, 2))
    pol2 = np.zeros((1, 2))
    v = np.zeros((1, 2))
    v[0, 0] = 1.0  # velocity along φ = 0
    noise = np.zeros(1)
    decay = np.exp(-J * dt)
    out[0] = psi0
    for k in range(nsteps):
        pol[0, 0] = np.cos(theta[0])
        pol[0, 1] = np.sin(theta[0])
        if scheme == heun_code:  # the engine's predictor then trapezoidal corrector
            theta2[0] = theta[0]
            polarity_step(theta2, pol, v, noise, J, 0.0, dt, decay, 0)
            pol2[0, 0] = np.cos(theta2[0])
            pol2[0, 1] = np.sin(theta2[0])
            theta[0] -= 0.5 * J * dt * (sin_misalignment(pol[0, 0], pol[0, 1], v[0, 0], v[0, 1])
                                        + sin_misalignment(pol2[0, 0], pol2[0, 1], v[0, 0], v[0, 1]))
        else:
            polarity_step(theta, pol, v, noise, J, 0.0, dt, decay, scheme)
        out[k + 1] = theta[0]


def relaxation_path(psi0, J, dt, nsteps, scheme):
    """The reduced alignment relaxation stepped by ``scheme``: array of ψ_k, k = 0 … nsteps."""
    out = np.empty(nsteps + 1)
    _relax_path(float(psi0), float(J), float(dt), int(nsteps), scheme_code(scheme), _HEUN, out)
    return out


def study_alignment(cfg: Config) -> dict:
    """A1: error of ψ(t) at t = relax_t for each scheme and dt (deterministic)."""
    ex = float(exact.relaxation_exact(cfg.relax_psi0, cfg.relax_J, cfg.relax_t))
    rows = []
    for s in cfg.schemes:
        for dt in cfg.relax_dts:
            n = int(round(cfg.relax_t / dt))
            relaxation_path(cfg.relax_psi0, cfg.relax_J, dt, 1, s)  # compile
            t0 = time.perf_counter()
            path = relaxation_path(cfg.relax_psi0, cfg.relax_J, dt, n, s)
            wall = time.perf_counter() - t0
            rows.append(dict(scheme=s, dt=dt, value=float(path[-1]), error=float(path[-1] - ex),
                             sigma=0.0, wall=wall))
    return dict(name="alignment", exact=ex, rows=rows,
                label=f"alignment relaxation ψ(t={cfg.relax_t:g}), ψ0 = {cfg.relax_psi0:g}, "
                      f"J = {cfg.relax_J:g} (reduced model)")


def stiff_alignment_demo(schemes=("euler", "exact_align"), J_dts=(0.5, 1.5, 2.5, 10.0, 100.0),
                         psi0=1.0, n=12) -> list:
    """For J·dt in ``J_dts`` (J = 1, dt = J·dt): does |ψ| decay monotonically, and the
    final |ψ|, for each scheme (reduced model)."""
    out = []
    for jdt in J_dts:
        for s in schemes:
            path = relaxation_path(psi0, 1.0, jdt, n, s)
            wrapped = np.abs(np.angle(np.exp(1j * path)))
            mono = bool(np.all(np.diff(wrapped) <= 1e-15))
            out.append(dict(jdt=jdt, scheme=s, monotone=mono, final=float(wrapped[-1]),
                            exact=float(abs(exact.relaxation_exact(psi0, 1.0, n * jdt)))))
    return out


def j8_alignment_error(J=8.0, dt=0.01, psi0=2.5, t=0.5) -> dict:
    """Alignment-term error at J·dt = 0.08 in the reduced model: the effective small-angle
    relaxation rate of Euler, −ln(1 − J dt)/dt, against J (exact_align relaxes at exactly J),
    and the error of ψ(t) from ψ0."""
    n = int(round(t / dt))
    psi = {s: float(relaxation_path(psi0, J, dt, n, s)[-1]) for s in ("euler", "heun", "exact_align")}
    return dict(J=J, dt=dt, rate_euler=-math.log(1 - J * dt) / dt, rate_heun=None,
                psi_exact=float(exact.relaxation_exact(psi0, J, t)), psi_euler=psi["euler"],
                psi_heun=psi["heun"], psi_exact_align=psi["exact_align"], t=t, psi0=psi0)


def _mean_se(x):
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x)))


def study_tethered(cfg: Config) -> dict:
    """A2: ⟨δr²⟩ at t = teth_t for each dt, same Brownian paths (common random numbers); the
    bias of each dt is measured against the same scheme at dt_fine = min(dt)/fine_factor."""
    dt_f = min(cfg.teth_dts) / cfg.teth_fine_factor
    strides = [int(round(dt / dt_f)) for dt in cfg.teth_dts] + [1]
    tethered_common_paths(2, 0.1, 0.05, [1], 1.0, cfg.teth_a, 0.5, np.random.default_rng(0))  # compile
    t0 = time.perf_counter()
    out = tethered_common_paths(cfg.teth_paths, cfg.teth_t, dt_f, strides, 1.0, cfg.teth_a, 0.5,
                                np.random.default_rng(cfg.seed + 2))
    wall_total = time.perf_counter() - t0
    cost = np.asarray(strides[:-1], dtype=float) ** -1.0
    rows = []
    for s in cfg.schemes:
        j = 1 if uses_heun_positions(s) else 0
        for lev, dt in enumerate(cfg.teth_dts):
            x = out[:, lev, j]
            value, sigma_value = _mean_se(x)
            error, sigma = _mean_se(x - out[:, -1, j])  # CRN: against the fine path of the scheme
            rows.append(dict(scheme=s, dt=dt, value=value, sigma_value=sigma_value, error=error,
                             sigma=sigma, wall=wall_total * cost[lev] / cost.sum() * (2 if j else 1) / 3))
    fine = {name: dict(zip(("value", "sigma"), _mean_se(out[:, -1, j])))
            for name, j in (("euler", 0), ("heun", 1))}
    return dict(name="tethered", exact=float(exact.tethered_moment(cfg.teth_t, 1.0, cfg.teth_a, 0.5)),
                rows=rows, fine=fine, dt_fine=dt_f, fine_factor=cfg.teth_fine_factor,
                stationary=exact.tethered_stationary(1.0, cfg.teth_a, 0.5),
                si_printed=exact.si_printed_tethered_limit(1.0, cfg.teth_a, 0.5),
                label=f"tethered particle ⟨δr²⟩(t={cfg.teth_t:g}), μk = {cfg.teth_a:g}, "
                      f"D_r = 0.5 (reduced model, {cfg.teth_paths} paths)")
