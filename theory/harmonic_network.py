"""The harmonic-network model: the linearised elastic dynamics of a relaxed tissue with the full
nonlinear alignment rule on every polarity. No Voronoi tessellation, no T1 events.

Model (paper eq. 2 with the SPV force linearised about a mechanical equilibrium R*, and the
paper's alignment rule, eq. 3, kept exactly):
    du_i/dt = v_i,          v = v0 n - mu H u,           n_i = (cos theta_i, sin theta_i),
    dtheta_i = -J sin(theta_i - phi_i) dt + sqrt(2 Dr) dW_i,   phi_i = arg v_i,
with u = R - R* (2N components, cell i at [2i, 2i + 1]) and H the Hessian of the SPV energy at
R* (units K_A A0; theory.normal_modes.hessian). It isolates what linear elasticity alone
predicts for the flocking onset. Variant `alignment="linear"`: torque -J (|v_i|/v0)
sin(theta_i - phi_i) = -(J/v0) (v_i x n_i)_z; in the rigid limit (H -> oo on the non-translation
modes) v_i = v_cm = (v0/N) sum_j n_j for every cell and this variant is exactly the Kuramoto
model with coupling K = J (mean-field threshold K_c = 2 Dr; theory.onset.kuramoto_threshold).

Integrator: the engine's Euler-Maruyama scheme (spvmpi.engine, docs/ARCHITECTURE.md), same
order of updates: v from the current state, then u += dt v and
theta += -J dt sin(theta - phi) + sqrt(2 Dr dt) xi, so the harmonic network at the engine's dt is
compared like for like with the SPV runs. H is applied as a sparse (CSR) matrix; one chain costs
O(nnz(H)) per step; run_chains advances K chains (a J grid) on one Hessian
together, the product over the chains vectorised. Stability of the elastic part needs mu lambda_max dt < 2.

Recorded every `sample_every` steps: the Vicsek order parameter phi = |sum_i v_i/|v_i|| / N
(the engine's phi, analysis.vicsek) and the polar order |sum_i n_i| / N.
Kernels: spvmpi.engine.jit.kernel (the engine's flags and cache). Random numbers: numba's
generator seeded with each chain's seed (bit-identical per seed).
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import math

import numpy as np

from spvmpi.engine.jit import kernel

ALIGNMENTS = {"nonlinear": 0, "linear": 1}


def sparse_hessian(H: np.ndarray, rel_tol: float = 1e-12):
    """CSR arrays (indptr, indices, data) of the dense Hessian H, dropping entries with
    |H_ab| <= rel_tol max|H| (the finite-difference noise of entries between distant cells)."""
    import scipy.sparse as sps
    H = np.asarray(H, dtype=float)
    keep = np.abs(H) > rel_tol * np.max(np.abs(H))
    m = sps.csr_matrix(np.where(keep, H, 0.0))
    m.sort_indices()
    return m.indptr.astype(np.int64), m.indices.astype(np.int64), m.data.astype(np.float64)


@kernel
def _matvec(indptr, indices, data, u, f):
    """f = H u for H in CSR form."""
    for a in range(f.size):
        s = 0.0
        for p in range(indptr[a], indptr[a + 1]):
            s += data[p] * u[indices[p]]
        f[a] = s


@kernel
def _chains(indptr, indices, data, u, theta, v0, Dr, mu, Js, dt, n_steps, sample_every, seed,
            alignment, phi_out, polar_out):
    """K chains on one Hessian advanced together (u: (2N, K), theta: (N, K); chain k at
    coupling Js[k]) by n_steps Euler steps, writing phi and the polar order of each chain every
    sample_every steps (after the step) into phi_out / polar_out, shape (n_samples, K). The
    sparse product H u runs over the K chains at once (innermost, contiguous axis), so the cost
    per cell-step falls with K. One random stream per call (numba's generator seeded with
    `seed`), drawn in the order (step, cell, chain)."""
    np.random.seed(seed)  # noqa: NPY002 (numba's per-thread generator, seeded per call)
    n, K = theta.shape
    f = np.empty((2 * n, K))
    sx = np.empty(K)
    sy = np.empty(K)
    nx = np.empty(K)
    ny = np.empty(K)
    noise = math.sqrt(2.0 * Dr * dt)
    m = 0
    for step in range(n_steps):
        for a in range(2 * n):  # f = H u, every chain
            for k in range(K):
                f[a, k] = 0.0
            for p in range(indptr[a], indptr[a + 1]):
                d = data[p]
                j = indices[p]
                for k in range(K):
                    f[a, k] += d * u[j, k]
        for k in range(K):
            sx[k] = 0.0
            sy[k] = 0.0
            nx[k] = 0.0
            ny[k] = 0.0
        for i in range(n):
            for k in range(K):
                c = math.cos(theta[i, k])
                si = math.sin(theta[i, k])
                vx = v0 * c - mu * f[2 * i, k]
                vy = v0 * si - mu * f[2 * i + 1, k]
                speed = math.sqrt(vx * vx + vy * vy)
                cross = si * vx - c * vy  # |v| sin(theta - phi)
                if alignment == 0:
                    torque = cross / speed if speed > 0.0 else 0.0
                else:
                    torque = cross / v0
                u[2 * i, k] += dt * vx
                u[2 * i + 1, k] += dt * vy
                theta[i, k] += -Js[k] * dt * torque + noise * np.random.standard_normal()  # noqa: NPY002
                if speed > 0.0:
                    sx[k] += vx / speed
                    sy[k] += vy / speed
                nx[k] += c
                ny[k] += si
        if (step + 1) % sample_every == 0:
            for k in range(K):
                phi_out[m, k] = math.sqrt(sx[k] * sx[k] + sy[k] * sy[k]) / n
                polar_out[m, k] = math.sqrt(nx[k] * nx[k] + ny[k] * ny[k]) / n
            m += 1


def run_chains(hessian_csr, n_cells: int, Js, seed: int, v0: float = 1.0, Dr: float = 0.5,
               mu: float = 1.0, dt: float = 0.01, t_equil: float = 100.0, t_prod: float = 400.0,
               sample_dt: float = 0.5, alignment: str = "nonlinear",
               stiffness: float = 1.0) -> dict:
    """K = len(Js) trajectories of the harmonic network on one Hessian, chain k at coupling
    Js[k], from u = 0 and uniform polarities drawn from numpy.random.default_rng(seed); noise
    from numba's generator seeded with `seed` (equilibration) and seed + 1_000_003 (production).
    hessian_csr: (indptr, indices, data) of H (sparse_hessian); stiffness multiplies H (the
    rigid limit is stiffness -> oo). Returns {"phi", "polar"}: arrays (n_samples, K) over the
    production (equilibration discarded), one sample every sample_dt. The same Hessian, Js,
    seed and times give bit-identical series; the chains are statistically independent."""
    if alignment not in ALIGNMENTS:
        raise ValueError(f"alignment must be one of {sorted(ALIGNMENTS)}, got {alignment!r}")
    Js = np.ascontiguousarray(np.atleast_1d(np.asarray(Js, dtype=np.float64)))
    if Js.ndim != 1 or Js.size == 0:
        raise ValueError(f"Js must be a non-empty list of couplings, got shape {Js.shape}")
    indptr, indices, data = hessian_csr
    K = Js.size
    every = max(1, int(round(sample_dt / dt)))
    n_eq = int(round(t_equil / dt))
    n_prod = int(round(t_prod / dt)) // every * every
    rng = np.random.default_rng(seed)
    theta = np.ascontiguousarray(rng.uniform(-np.pi, np.pi, (K, n_cells)).T)
    u = np.zeros((2 * n_cells, K))
    d = np.ascontiguousarray(data * stiffness)
    code = ALIGNMENTS[alignment]
    scratch = np.empty((max(1, n_eq // every) + 1, K))
    _chains(indptr, indices, d, u, theta, v0, Dr, mu, Js, dt, n_eq, every, seed, code,
            scratch, scratch.copy())
    phi = np.empty((n_prod // every, K))
    polar = np.empty_like(phi)
    _chains(indptr, indices, d, u, theta, v0, Dr, mu, Js, dt, n_prod, every, seed + 1_000_003,
            code, phi, polar)
    return {"phi": phi, "polar": polar}


def run(hessian_csr, n_cells: int, J: float, seed: int, v0: float = 1.0, Dr: float = 0.5,
        mu: float = 1.0, dt: float = 0.01, t_equil: float = 100.0, t_prod: float = 400.0,
        sample_dt: float = 0.5, alignment: str = "nonlinear", stiffness: float = 1.0) -> dict:
    """One trajectory at coupling J (run_chains with one chain; the same random draws as the
    single-chain integrator of earlier versions). Returns {"phi", "polar"} over the production,
    one sample every sample_dt."""
    out = run_chains(hessian_csr, n_cells, [J], seed, v0, Dr, mu, dt, t_equil, t_prod,
                     sample_dt, alignment, stiffness)
    return {"phi": out["phi"][:, 0], "polar": out["polar"][:, 0]}


@kernel
def _caged_chain(indptr, indices, data, u, theta, v0, Dr, mu, dt, n_steps, sample_every, seed,
                 w2_out, inv_w_out, w4_out, u2_out, frames):
    """J = 0 chain recording the caged velocity w_i = v_i - v_cm: per sample the cell means of
    |w|^2, 1/|w|, |w|^4, and |u_i - u_cm|^2; u itself into frames[k] if frames has rows."""
    np.random.seed(seed)  # noqa: NPY002 (numba's per-thread generator, seeded per chain)
    n = theta.size
    f = np.empty(2 * n)
    vx = np.empty(n)
    vy = np.empty(n)
    noise = math.sqrt(2.0 * Dr * dt)
    k = 0
    for step in range(n_steps):
        _matvec(indptr, indices, data, u, f)
        mx = 0.0
        my = 0.0
        for i in range(n):
            vx[i] = v0 * math.cos(theta[i]) - mu * f[2 * i]
            vy[i] = v0 * math.sin(theta[i]) - mu * f[2 * i + 1]
            mx += vx[i]
            my += vy[i]
        mx /= n
        my /= n
        if (step + 1) % sample_every == 0:
            a2 = 0.0
            ai = 0.0
            a4 = 0.0
            ux = 0.0
            uy = 0.0
            for i in range(n):
                ux += u[2 * i]
                uy += u[2 * i + 1]
            ux /= n
            uy /= n
            b2 = 0.0
            for i in range(n):
                w2 = (vx[i] - mx) ** 2 + (vy[i] - my) ** 2
                a2 += w2
                a4 += w2 * w2
                ai += 1.0 / math.sqrt(w2)
                b2 += (u[2 * i] - ux) ** 2 + (u[2 * i + 1] - uy) ** 2
            w2_out[k] = a2 / n
            if frames.shape[0] > 0:
                frames[k, :] = u
            inv_w_out[k] = ai / n
            w4_out[k] = a4 / n
            u2_out[k] = b2 / n
            k += 1
        for i in range(n):
            u[2 * i] += dt * vx[i]
            u[2 * i + 1] += dt * vy[i]
            theta[i] += noise * np.random.standard_normal()  # noqa: NPY002


def caged_velocity(hessian_csr, n_cells: int, seed: int, v0: float = 1.0, Dr: float = 0.5,
                   mu: float = 1.0, dt: float = 0.01, t_equil: float = 50.0,
                   t_prod: float = 200.0, sample_dt: float = 0.5,
                   stiffness: float = 1.0, lags=()) -> dict:
    """Statistics of the caged velocity w_i = v_i - v_cm at J = 0 (one trajectory): time means of
    the per-cell <|w|^2>, <1/|w|>, <|w|^4> and <|u_i - u_cm|^2>, and the non-Gaussian parameter
    alpha2 = <|w|^4>/(2 <|w|^2>^2) - 1 (2D). With `lags` (times, multiples of sample_dt), also
    "msd" and "alpha2_lag": the centre-of-mass-frame MSD and 2D alpha2 of the displacements
    over each lag, all time origins (as analysis.motion measures the SPV runs)."""
    indptr, indices, data = hessian_csr
    every = max(1, int(round(sample_dt / dt)))
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-np.pi, np.pi, n_cells)
    u = np.zeros(2 * n_cells)
    d = np.ascontiguousarray(data * stiffness)
    n_eq = int(round(t_equil / dt)) // every * every
    n_prod = int(round(t_prod / dt)) // every * every
    bufs = [np.empty(n_eq // every) for _ in range(4)]
    _caged_chain(indptr, indices, d, u, theta, v0, Dr, mu, dt, n_eq, every, seed, *bufs,
                 np.empty((0, 2 * n_cells)))
    bufs = [np.empty(n_prod // every) for _ in range(4)]
    frames = np.empty((n_prod // every if len(lags) else 0, 2 * n_cells))
    _caged_chain(indptr, indices, d, u, theta, v0, Dr, mu, dt, n_prod, every, seed + 1_000_003,
                 *bufs, frames)
    w2, inv_w, w4, u2 = (float(b.mean()) for b in bufs)
    out = {"w2": w2, "inv_w": inv_w, "w4": w4, "u2": u2, "alpha2": w4 / (2 * w2**2) - 1.0,
           "n_samples": int(bufs[0].size)}
    if len(lags):
        X = frames.reshape(len(frames), n_cells, 2)
        X = X - X.mean(axis=1, keepdims=True)
        msd, a2 = [], []
        for lag in lags:
            m = int(round(lag / sample_dt))
            d2 = np.sum((X[m:] - X[:-m]) ** 2, axis=2)
            msd.append(float(d2.mean()))
            a2.append(float(np.mean(d2**2) / (2 * d2.mean() ** 2) - 1.0))
        out.update(lags=list(lags), msd=msd, alpha2_lag=a2)
    return out


def binder(series: np.ndarray) -> float:
    """Binder cumulant U = 2 - <phi^4>/<phi^2>^2 of pooled samples of the modulus of a
    two-component order parameter: U -> 0 for a Gaussian (disordered) vector, 1 when ordered."""
    x = np.asarray(series, dtype=float)
    m2, m4 = np.mean(x**2), np.mean(x**4)
    return float(2.0 - m4 / m2**2)


def mode_speed_euler(rate, v0: float, Dr: float, dt: float):
    """Stationary <w_n^2> of one Cartesian mode velocity w = v0 N - g a of the Euler scheme
    a_{k+1} = c a_k + dt v0 N_k, c = 1 - g dt, g = mu lambda_n, with <N_k N_j> =
    (1/2) rho^|k-j|, rho = exp(-Dr dt) (Gaussian angle increments):
        <a N> = (dt v0/2) rho/(1 - c rho),  <a^2> = (dt^2 v0^2/2)(1 + c rho)/((1 - c^2)(1 - c rho)),
        <w^2> = v0^2/2 - 2 g v0 <a N> + g^2 <a^2>;
    -> v0^2 Dr/(2 (Dr + g)) (theory.tethered.mean_square_speed/2) as dt -> 0."""
    g = np.asarray(rate, dtype=float)
    c, rho = 1.0 - g * dt, math.exp(-Dr * dt)
    aN = 0.5 * dt * v0 * rho / (1.0 - c * rho)
    a2 = 0.5 * dt**2 * v0**2 * (1.0 + c * rho) / ((1.0 - c**2) * (1.0 - c * rho))
    return 0.5 * v0**2 - 2.0 * g * v0 * aN + g**2 * a2


def caged_speed_sum(eigenvalues, n_cells: int, v0: float, Dr: float, mu: float,
                    dt: float | None = None) -> float:
    """sigma_w^2 = <|w_i|^2> per cell = (1/N) sum_n <w_n^2> over the non-translation modes:
    continuous time (dt None, v0^2 Dr/(2 (Dr + mu lambda_n)) per mode) or the exact value of
    the Euler scheme of step dt (mode_speed_euler)."""
    lam = np.asarray(eigenvalues, dtype=float)
    if dt is None:
        per_mode = 0.5 * v0**2 * Dr / (Dr + mu * lam)
    else:
        per_mode = mode_speed_euler(mu * lam, v0, Dr, dt)
    return float(np.sum(per_mode) / n_cells)
