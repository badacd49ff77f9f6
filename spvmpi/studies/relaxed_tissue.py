"""A relaxed SPV tissue and its Hessian for the harmonic-network studies (engine-driven).

`relaxed(n_cells, p0, seed)`: a Poisson configuration (Tissue.random, seed) relaxed by gradient
descent (spvmpi.studies.normal_modes.relax) to max |F| < 1e-9.

`local_hessian`: the central-difference Hessian H[:, j] = -(F(R + h e_j) - F(R - h e_j))/(2h) of
the SPV energy (paper eq. 1) built by displacing many cells at once. The force on cell i depends
on the positions of the cells within two Delaunay shells (its vertices are circumcentres of
triangles of its neighbours), so H_ij = 0 beyond a range `reach`; cells displaced together are
at least 2 reach apart (minimum image), and the force change at cell i is assigned to the one
displaced cell within `reach` of it. Cost: about 2 * 2 * L^2/(2 reach)^2 * (packing factor)
force evaluations instead of 4N; `tests/unit/test_harmonic_network.py` checks it against the
column-by-column Hessian. Units: K_A A0 (energy per area). Pure numerics of theory.normal_modes
otherwise; the engine is used only here and in spvmpi.studies.normal_modes.
"""
from __future__ import annotations

import numpy as np

from spvmpi.engine.params import ModelParams
from spvmpi.engine.tissue import Tissue
from spvmpi.studies import normal_modes as nm

#: distance (sqrt(A0)) beyond which a cell's displacement leaves another cell's force unchanged
REACH = 4.5


def relaxed(n_cells: int, p0: float, seed: int, max_steps: int = 2_000_000) -> Tissue:
    """Poisson configuration `seed`, relaxed at shape index p0 (v0 = 0); RuntimeError if max |F|
    has not fallen below 1e-9 within max_steps gradient-descent steps (normal_modes.relax)."""
    tissue = Tissue.random(n_cells, seed=seed)
    nm.relax(tissue, ModelParams(p0=p0), max_steps=max_steps)
    return tissue


def _min_image(d: np.ndarray, L: float) -> np.ndarray:
    return d - L * np.round(d / L)


def _groups(x: np.ndarray, L: float, sep: float) -> list[np.ndarray]:
    """Greedy partition of the cells into sets whose members are pairwise > sep apart."""
    n = len(x)
    d = _min_image(x[:, None, :] - x[None, :, :], L)
    close = np.hypot(d[..., 0], d[..., 1]) <= sep
    left = list(range(n))
    out = []
    while left:
        chosen, blocked = [], np.zeros(n, bool)
        rest = []
        for i in left:
            if blocked[i]:
                rest.append(i)
            else:
                chosen.append(i)
                blocked |= close[i]
        out.append(np.array(chosen))
        left = rest
    return out


def local_hessian(tissue: Tissue, params: ModelParams, h: float = 1e-5,
                  reach: float = REACH) -> tuple[np.ndarray, dict]:
    """Dense symmetrised Hessian (2N x 2N) from grouped displacements; accuracy
    {"asymmetry": |H - H^T|_F/|H|_F, "force_evaluations", "reach", "h"}."""
    x0 = tissue.positions
    L = tissue.box_size
    n = len(x0)
    d = _min_image(x0[:, None, :] - x0[None, :, :], L)
    near = np.hypot(d[..., 0], d[..., 1]) <= reach  # near[i, j]: j's displacement reaches i
    H = np.zeros((2 * n, 2 * n))
    evals = 0
    for group in _groups(x0, L, 2 * reach):
        owner = np.full(n, -1)
        for j in group:
            owner[near[:, j]] = j
        for c in (0, 1):
            xp, xm = x0.copy(), x0.copy()
            xp[group, c] += h
            xm[group, c] -= h
            dF = -(nm.forces_at(xp, L, params) - nm.forces_at(xm, L, params)) / (2 * h)
            evals += 2
            dF = dF.reshape(n, 2)
            hit = owner >= 0
            rows = np.flatnonzero(hit)
            cols = 2 * owner[hit] + c
            H[2 * rows, cols] = dF[hit, 0]
            H[2 * rows + 1, cols] = dF[hit, 1]
    norm = np.linalg.norm(H)
    acc = {"asymmetry": float(np.linalg.norm(H - H.T) / norm), "force_evaluations": evals,
           "reach": reach, "h": h}
    return 0.5 * (H + H.T), acc
