"""The engine side of the many-cell normal-mode theory (spvmpi.theory.normal_modes): relax a
tissue to a mechanical equilibrium, build the Hessian of the SPV energy (paper eq. 1) from the
engine's analytic forces, predict, and simulate the same tissue to compare.

`hessian`: central differences of the forces, H[:, j] = -(F(R + h e_j) - F(R - h e_j)) / (2 h),
symmetrised, with its asymmetry |H - H^T|/|H| and the change between step h and 2h (truncation
error O(h^2)). Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from spvmpi.analysis import motion as A
from spvmpi.analysis.schedule import pair_frames_by_lag
from spvmpi.engine.params import ModelParams
from spvmpi.engine.tissue import Tissue
from spvmpi.theory.normal_modes import Prediction, from_hessian

__all__ = ["relax", "hessian", "predict", "simulate"]


def relax(tissue: Tissue, params: ModelParams, dt: float = 0.05, chunk: int = 2000,
          f_tol: float = 1e-9, max_steps: int = 2_000_000) -> dict:
    """Gradient descent (overdamped dynamics at v0 = 0, Dr = 0, J = 0) of `tissue` in place until
    max_i |F_i| < f_tol. Returns {"steps", "max_force", "energy"}; raises RuntimeError if the
    force does not drop below f_tol within max_steps."""
    quiet = dataclasses.replace(params, v0=0.0, Dr=0.0, J=0.0)
    steps = 0
    while True:
        fmax = float(np.max(np.abs(tissue.forces(quiet))))
        if fmax < f_tol:
            return {"steps": steps, "max_force": fmax, "energy": tissue.energy(quiet)}
        if steps >= max_steps:
            raise RuntimeError(f"relax: max |F| = {fmax:.3g} > {f_tol:g} after {steps} steps")
        tissue.advance(quiet, chunk, dt=dt, seed=0)
        steps += chunk


def forces_at(positions: np.ndarray, L: float, params: ModelParams) -> np.ndarray:
    return Tissue(positions, L, theta=np.zeros(len(positions))).forces(params).ravel()


def hessian(tissue: Tissue, params: ModelParams, h: float = 1e-5) -> tuple[np.ndarray, dict]:
    """Central-difference Hessian (2N x 2N, units K_A A0) of the SPV energy at the tissue's
    positions, symmetrised; accuracy: {"asymmetry": |H - H^T|_F/|H|_F,
    "step_change": |H_h - H_2h|_F/|H|_F (O(h^2) truncation), "h": h}."""
    x0 = tissue.positions
    L = tissue.box_size
    n2 = x0.size

    def build(step):
        H = np.empty((n2, n2))
        for j in range(n2):
            xp, xm = x0.copy(), x0.copy()
            xp.flat[j] += step
            xm.flat[j] -= step
            H[:, j] = -(forces_at(xp, L, params) - forces_at(xm, L, params)) / (2 * step)
        return H
    H = build(h)
    H2 = build(2 * h)
    norm = np.linalg.norm(H)
    acc = {"asymmetry": float(np.linalg.norm(H - H.T) / norm),
           "step_change": float(np.linalg.norm(H - H2) / norm), "h": h}
    return 0.5 * (H + H.T), acc


def predict(tissue: Tissue, params: ModelParams, h: float = 1e-5) -> Prediction:
    """Normal-mode predictions of the J = 0 active solid around `tissue`, which must be at a
    mechanical equilibrium of the energy (use `relax` first; max |F| is checked < 1e-6).
    params supplies v0, Dr, mu and the energy parameters (p0, K_A, K_P, A0); params.J is
    ignored (the theory is for J = 0). Raises ValueError if the tissue is not relaxed or the
    Hessian has a negative eigenvalue beyond the translations (not a stable solid)."""
    fmax = float(np.max(np.abs(tissue.forces(params))))
    if fmax > 1e-6:
        raise ValueError(f"tissue is not at a force balance (max |F| = {fmax:.3g} > 1e-6); "
                         "call spvmpi.studies.normal_modes.relax first")
    H, acc = hessian(tissue, params, h)
    return from_hessian(H, acc, tissue.n_cells, params.v0, params.Dr, params.mu)


def simulate(tissue: Tissue, params: ModelParams, seed: int, lags=(0.5, 2.0, 10.0, 50.0),
             t_burn: float = 20.0, t_prod: float = 200.0, dt: float = 0.01,
             frame_dt: float = 0.5) -> dict:
    """One replica of the SPV dynamics (spvmpi.engine, Euler, J = params.J) from a copy of the
    relaxed `tissue` (unchanged) with fresh uniform polarities from `seed`: the time-averaged
    MSD in the centre-of-mass frame at `lags` (all frame origins) and the per-cell variance
    <|u_i - <u>|^2> of the displacement u from the relaxed positions, averaged over frames;
    MSD and the 2D alpha2 at `lags` are those of spvmpi.analysis.motion (msd, alpha2).
    Returns {"lags", "msd", "variance", "flips" (Delaunay edge flips: neighbour changes)}."""
    ref = tissue.unwrapped_positions
    run = Tissue(tissue.positions, tissue.box_size, seed=seed)
    shift = ref - run.unwrapped_positions  # same cells, unwrapped reference
    n_burn, n_prod = int(round(t_burn / dt)), int(round(t_prod / dt))
    every = int(round(frame_dt / dt))
    rng = np.random.default_rng(seed)
    run.advance(params, n_burn, dt=dt, rng=rng)
    frames = n_burn + np.arange(0, n_prod + 1, every)
    out = run.advance(params, n_prod + 1, dt=dt, rng=rng, frame_steps=frames)
    X = out["frame_positions"] + shift  # (F, N, 2)
    Xc = X - X.mean(axis=1, keepdims=True)  # centre-of-mass frame
    ref_cm = ref - ref.mean(axis=0)
    var = float(np.mean(np.sum((Xc - ref_cm) ** 2, axis=2)))
    # MSD and alpha2 as the analysis measures them (centre-of-mass frame, all origins)
    lag_steps = np.array([int(round(lag / dt)) for lag in lags], dtype=np.int64)
    pairs = pair_frames_by_lag(out["frame_step"], lags=lag_steps)
    msd = A.msd(X, out["frame_step"], dt, pairs=pairs, cm_frame=True).value.tolist()
    a2 = A.alpha2(X, out["frame_step"], dt, dim=2, pairs=pairs, cm_frame=True).value.tolist()
    return {"lags": list(lags), "msd": msd, "alpha2": a2, "variance": var,
            "flips": int(run.counters["flips"])}
