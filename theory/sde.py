"""Euler-Maruyama integrators of the reduced stochastic models, many independent particles.

Models (units: length sqrt(A0), time 1/(mu K_A A0)); each step uses the explicit Euler scheme that
theory.euler analyses exactly, with the rotational increment sqrt(2 Dr dt) xi:
* tethered ABP (mu_k = 0: free ABP):  dr = (v0 n - mu_k dr) dt   (theory.abp, theory.tethered);
* linearised flocking solid:  dy = (v0 theta - mu_k y) dt,
  dtheta = [-J (theta - ydot/vbar)] dt + sqrt(2 Dr dt) xi, ydot of the same step (theory.flocking);
* nonlinear tethered aligning particle in a cage translating at vbar along x: the cell velocity is
  v = v0 n - mu_k dr, the displacement from the moving cage obeys d(dr) = (v - vbar e_x) dt and
  dtheta = -J sin(theta - phi) dt + sqrt(2 Dr dt) xi with phi = arg(v) of the same step. Its
  small-noise linearisation about theta = 0 is the linearised flocking model (dr_y = y).

:func:`tethered_common_paths` integrates the tethered ABP with Euler and with stochastic Heun
(predictor-corrector) at several step sizes on shared Brownian paths theta(t) (common random
numbers), for the weak-order study of spvmpi.studies.accuracy; both use the same velocity
:func:`_tethered_velocity` as the Euler kernel above.

Every run returns per-particle statistics so that standard errors come from independent
particles: time averages over the production window (each particle's average is one independent
sample) and displacements from the production start at chosen lag steps (one time origin per
particle). Seeds are explicit; numba draws from the numpy Generator passed in, so runs reproduce.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from spvmpi.engine.jit import kernel


@dataclasses.dataclass(frozen=True)
class Run:
    """Per-particle output of one integration.

    lag_steps: (n_lag,) steps after the production start at which displacements were taken.
    sq_disp: (n_lag, N) squared displacement from the production start (2D: |dr|^2; flocking: y^2).
    sq_pos: (n_lag, N) squared distance from the tether point at those steps (transients).
    cos_dtheta: (n_lag, N) cos(theta(lag) - theta(start)) (tethered/free ABP only, else None).
    mean_sq: dict name -> (N,) per-particle time average over the production steps.
    dt: time step.
    """

    lag_steps: np.ndarray
    sq_disp: np.ndarray
    sq_pos: np.ndarray
    mean_sq: dict
    dt: float
    cos_dtheta: np.ndarray | None = None

    @staticmethod
    def mean_se(samples: np.ndarray) -> tuple[float, float]:
        """Mean over particles and its standard error (particles independent)."""
        samples = np.asarray(samples, dtype=float)
        return float(samples.mean()), float(samples.std(ddof=1) / np.sqrt(samples.size))

    def msd(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean squared displacement at each lag and its standard error."""
        m = self.sq_disp.mean(axis=1)
        se = self.sq_disp.std(axis=1, ddof=1) / np.sqrt(self.sq_disp.shape[1])
        return m, se

    def msd_from_start_point(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean squared distance from the tether point at each lag and its standard error."""
        return self._mean_se_rows(self.sq_pos)

    def polarity_correlation(self) -> tuple[np.ndarray, np.ndarray]:
        return self._mean_se_rows(self.cos_dtheta)

    @staticmethod
    def _mean_se_rows(a):
        return a.mean(axis=1), a.std(axis=1, ddof=1) / np.sqrt(a.shape[1])


@kernel
def _tethered_velocity(x, y, th, v0, mu_k):
    """Velocity v = v0 n(theta) - mu_k dr of the tethered ABP (sqrt(A0) per unit time)."""
    return v0 * np.cos(th) - mu_k * x, v0 * np.sin(th) - mu_k * y


@kernel
def _tethered_kernel(n, v0, Dr, mu_k, dt, n_burn, n_prod, lags, start_at_tether, rng):
    sq_disp = np.zeros((lags.size, n))
    sq_pos = np.zeros((lags.size, n))
    cos_dth = np.zeros((lags.size, n))
    r2 = np.zeros(n)
    v2 = np.zeros(n)
    amp = np.sqrt(2.0 * Dr * dt)
    for i in range(n):
        th = 2.0 * np.pi * rng.random()
        x = 0.0
        y = 0.0
        if not start_at_tether:
            # start from the cage position the free orientation would sustain, then burn in
            x = v0 * np.cos(th) / (mu_k + Dr)
            y = v0 * np.sin(th) / (mu_k + Dr)
        for _ in range(n_burn):
            vx, vy = _tethered_velocity(x, y, th, v0, mu_k)
            x += dt * vx
            y += dt * vy
            th += amp * rng.standard_normal()
        x0 = x
        y0 = y
        th0 = th
        j = 0
        for s in range(n_prod + 1):
            while j < lags.size and lags[j] == s:
                sq_disp[j, i] = (x - x0) ** 2 + (y - y0) ** 2
                sq_pos[j, i] = x * x + y * y
                cos_dth[j, i] = np.cos(th - th0)
                j += 1
            if s == n_prod:
                break
            vx, vy = _tethered_velocity(x, y, th, v0, mu_k)
            r2[i] += x * x + y * y
            v2[i] += vx * vx + vy * vy
            x += dt * vx
            y += dt * vy
            th += amp * rng.standard_normal()
        r2[i] /= n_prod
        v2[i] /= n_prod
    return sq_disp, sq_pos, cos_dth, r2, v2


def tethered(n_particles: int, v0: float, Dr: float, mu_k: float, dt: float, n_burn: int,
             n_prod: int, lag_steps, seed: int, start_at_tether: bool = False) -> Run:
    """Tethered ABP (mu_k = 0: free ABP). start_at_tether=True and n_burn=0 gives the transient
    from dr(0) = 0 with uniformly random theta(0). mean_sq has "r2" (|dr|^2) and "v2" (|v|^2)."""
    lags = np.asarray(lag_steps, dtype=np.int64)
    rng = np.random.default_rng(seed)
    sq_disp, sq_pos, cos_dth, r2, v2 = _tethered_kernel(int(n_particles), float(v0), float(Dr),
                                                float(mu_k), float(dt), int(n_burn), int(n_prod),
                                                lags, bool(start_at_tether), rng)
    return Run(lags, sq_disp, sq_pos, {"r2": r2, "v2": v2}, float(dt), cos_dth)


@kernel
def _tethered_on_path(th, stride, dt, v0, mu_k, heun):
    """|dr|^2 at the end of theta path ``th`` (fine grid), stepped every ``stride`` fine points
    with step ``dt`` from dr = 0: Euler dr += dt v(dr, theta_k), or Heun's predictor with the
    same increment (theta* = theta_{k+stride}) and trapezoidal corrector."""
    x = 0.0
    y = 0.0
    for k in range(0, th.size - 1, stride):
        vx, vy = _tethered_velocity(x, y, th[k], v0, mu_k)
        if heun:
            wx, wy = _tethered_velocity(x + dt * vx, y + dt * vy, th[k + stride], v0, mu_k)
            x += 0.5 * dt * (vx + wx)
            y += 0.5 * dt * (vy + wy)
        else:
            x += dt * vx
            y += dt * vy
    return x * x + y * y


@kernel
def _common_paths_kernel(n_paths, t_end, dt_fine, strides, v0, mu_k, Dr, rng, out):
    nf = int(round(t_end / dt_fine))
    th = np.empty(nf + 1)
    amp = np.sqrt(2.0 * Dr * dt_fine)
    for p in range(n_paths):
        th[0] = rng.uniform(-np.pi, np.pi)
        for k in range(nf):
            th[k + 1] = th[k] + amp * rng.standard_normal()
        for lev in range(strides.shape[0]):
            dt = strides[lev] * dt_fine
            out[p, lev, 0] = _tethered_on_path(th, strides[lev], dt, v0, mu_k, False)
            out[p, lev, 1] = _tethered_on_path(th, strides[lev], dt, v0, mu_k, True)


def tethered_common_paths(n_paths: int, t_end: float, dt_fine: float, strides, v0: float,
                          mu_k: float, Dr: float, rng) -> np.ndarray:
    """Tethered ABP from dr(0) = 0 with uniformly random theta(0): |dr(t_end)|^2 of each path
    for each step dt = stride * dt_fine and scheme (index 0 Euler, 1 stochastic Heun), every
    level on the same Brownian path sampled on the fine grid (exact in law). ``rng`` is a numpy
    Generator (drawn from in path order). Returns an array (n_paths, len(strides), 2)."""
    strides = np.asarray(strides, dtype=np.int64)
    out = np.empty((int(n_paths), strides.size, 2))
    _common_paths_kernel(int(n_paths), float(t_end), float(dt_fine), strides, float(v0),
                         float(mu_k), float(Dr), rng, out)
    return out


@kernel
def _flocking_linear_kernel(n, v0, Dr, mu_k, J, vbar, dt, n_burn, n_prod, lags, rng):
    sq_disp = np.zeros((lags.size, n))
    sq_pos = np.zeros((lags.size, n))
    y2 = np.zeros(n)
    th2 = np.zeros(n)
    amp = np.sqrt(2.0 * Dr * dt)
    for i in range(n):
        y = 0.0
        th = 0.0
        for _ in range(n_burn):
            ydot = v0 * th - mu_k * y
            thdot = -J * (th - ydot / vbar)
            y += dt * ydot
            th += dt * thdot + amp * rng.standard_normal()
        y0 = y
        j = 0
        for s in range(n_prod + 1):
            while j < lags.size and lags[j] == s:
                sq_disp[j, i] = (y - y0) ** 2
                sq_pos[j, i] = y * y
                j += 1
            if s == n_prod:
                break
            y2[i] += y * y
            th2[i] += th * th
            ydot = v0 * th - mu_k * y
            thdot = -J * (th - ydot / vbar)
            y += dt * ydot
            th += dt * thdot + amp * rng.standard_normal()
        y2[i] /= n_prod
        th2[i] /= n_prod
    return sq_disp, sq_pos, y2, th2


def flocking_linear(n_particles: int, v0: float, Dr: float, mu_k: float, J: float, vbar: float,
                    dt: float, n_burn: int, n_prod: int, lag_steps, seed: int) -> Run:
    """Linearised transverse flocking-solid model; mean_sq has "y2" and "theta2"."""
    lags = np.asarray(lag_steps, dtype=np.int64)
    rng = np.random.default_rng(seed)
    sq_disp, sq_pos, y2, th2 = _flocking_linear_kernel(
        int(n_particles), float(v0), float(Dr), float(mu_k), float(J), float(vbar), float(dt),
        int(n_burn), int(n_prod), lags, rng)
    return Run(lags, sq_disp, sq_pos, {"y2": y2, "theta2": th2}, float(dt))


@kernel
def _aligning_kernel(n, v0, Dr, mu_k, J, vbar, dt, n_burn, n_prod, rng):
    y2 = np.zeros(n)
    th2 = np.zeros(n)
    cos_th = np.zeros(n)
    amp = np.sqrt(2.0 * Dr * dt)
    for i in range(n):
        x = (v0 - vbar) / mu_k
        y = 0.0
        th = 0.0
        for s in range(n_burn + n_prod):
            c = np.cos(th)
            sn = np.sin(th)
            vx = v0 * c - mu_k * x
            vy = v0 * sn - mu_k * y
            speed = np.sqrt(vx * vx + vy * vy)
            # sin(theta - phi) with phi = arg(v)
            sin_d = (sn * vx - c * vy) / speed if speed > 0.0 else 0.0
            x += dt * (vx - vbar)
            y += dt * vy
            th += -J * sin_d * dt + amp * rng.standard_normal()
            if s >= n_burn:
                # theta relative to the flock direction, wrapped to (-pi, pi]
                w = th - 2.0 * np.pi * np.floor((th + np.pi) / (2.0 * np.pi))
                y2[i] += y * y
                th2[i] += w * w
                cos_th[i] += c
        y2[i] /= n_prod
        th2[i] /= n_prod
        cos_th[i] /= n_prod
    return y2, th2, cos_th


def aligning_nonlinear(n_particles: int, v0: float, Dr: float, mu_k: float, J: float,
                       vbar: float, dt: float, n_burn: int, n_prod: int, seed: int) -> dict:
    """Nonlinear tethered aligning particle in a cage moving at vbar e_x. Returns per-particle
    time averages "y2", "theta2" (theta wrapped to (-pi, pi]) and "cos" (<cos theta>)."""
    rng = np.random.default_rng(seed)
    y2, th2, c = _aligning_kernel(int(n_particles), float(v0), float(Dr), float(mu_k), float(J),
                                  float(vbar), float(dt), int(n_burn), int(n_prod), rng)
    return {"y2": y2, "theta2": th2, "cos": c}
