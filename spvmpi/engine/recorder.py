"""What the step loop records at a step: the series of :data:`spvmpi.engine.series.SERIES` and
the frames. Quantities recorded at step s describe the state x(s) and the velocities v(s) that
carry it to x(s+1). Units: length √A0, time 1/(μ K_A A0), energy K_A A0².
"""
from __future__ import annotations

import numpy as np

from spvmpi.engine.forces import energy
from spvmpi.engine.jit import kernel
from spvmpi.engine.series import names as _series_names

#: column of each series in the recorder array (registry order)
COLUMN = {name: j for j, name in enumerate(_series_names())}
PHI, Q, ENERGY, SPEED, SPEED_SQ, POLARISATION = (
    COLUMN[s] for s in ("phi", "q", "energy", "speed", "speed_sq", "polarisation"))


@kernel
def _polar_order(v):
    """Vicsek order parameter |Σ_i v_i/|v_i|| / N (cells at rest count as zero)."""
    sx = 0.0
    sy = 0.0
    for i in range(v.shape[0]):
        sp = np.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1])
        if sp > 0.0:
            sx += v[i, 0] / sp
            sy += v[i, 1] / sp
    return np.sqrt(sx * sx + sy * sy) / v.shape[0]


@kernel
def _polarisation(theta):
    """P = |Σ_i (cos θ_i, sin θ_i)| / N: the polarity order parameter. Since the forces of Eq. 1
    sum to zero, Σ_i v_i = v0 Σ_i n_i (Eq. 2), so P = |v_cm|/v0."""
    sx = 0.0
    sy = 0.0
    for i in range(theta.shape[0]):
        sx += np.cos(theta[i])
        sy += np.sin(theta[i])
    return np.sqrt(sx * sx + sy * sy) / theta.shape[0]


@kernel
def _mean_shape_index(area, perim):
    """q = ⟨P_i/√A_i⟩ (Methods)."""
    qs = 0.0
    for i in range(area.shape[0]):
        qs += perim[i] / np.sqrt(area[i])
    return qs / area.shape[0]


@kernel
def _mean_speed(v, squared):
    """⟨|v_i|⟩, or ⟨|v_i|²⟩ when ``squared``."""
    ss = 0.0
    for i in range(v.shape[0]):
        s2 = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]
        ss += s2 if squared else np.sqrt(s2)
    return ss / v.shape[0]


@kernel
def record_series(row, flags, area, perim, v, theta, prm):
    """Fill the flagged columns of one recorder row (the others stay untouched)."""
    if flags[PHI]:
        row[PHI] = _polar_order(v)
    if flags[Q]:
        row[Q] = _mean_shape_index(area, perim)
    if flags[ENERGY]:
        row[ENERGY] = energy(area, perim, prm.KA, prm.KP, prm.A0, prm.P0)
    if flags[SPEED]:
        row[SPEED] = _mean_speed(v, False)
    if flags[SPEED_SQ]:
        row[SPEED_SQ] = _mean_speed(v, True)
    if flags[POLARISATION]:
        row[POLARISATION] = _polarisation(theta)


@kernel
def record_frame(f, cells, rec):
    """Frame ``f``: unwrapped positions x + L img and θ (kernel cell order)."""
    x, img, L = cells.x, cells.img, cells.L
    for i in range(x.shape[0]):
        rec.frame_pos[f, i, 0] = x[i, 0] + L * img[i, 0]
        rec.frame_pos[f, i, 1] = x[i, 1] + L * img[i, 1]
        rec.frame_theta[f, i] = cells.theta[i]
