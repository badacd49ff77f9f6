"""theory.caged_modes against simulations: the mode-sum caged-velocity correlation C_w(t) (and its
correlation times) against a direct simulation of the linear network at J = 0, and the tagged
cell with one spectral bin against the single-cage Fokker-Planck onset (theory.selfconsistent),
which is the same model solved independently. Error bars: standard errors over independent
replicas; each test also shows that a wrong input would be rejected."""
import math

import numpy as np
import pytest

from spvmpi.theory import caged_modes as cm

pytestmark = pytest.mark.slow


def _network_w_series(H, n, Dr, dt, t_equil, t_prod, every, replicas, seed):
    """Caged velocities w_i = v_i - v_cm of the linear network du/dt = v0 n - H u at J = 0
    (Euler), replicas in parallel: array (samples, replicas, n, 2)."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(-np.pi, np.pi, (replicas, n))
    u = np.zeros((replicas, 2 * n))
    out = []
    n_eq, n_pr = int(round(t_equil / dt)), int(round(t_prod / dt))
    for step in range(n_eq + n_pr):
        nv = np.stack([np.cos(th), np.sin(th)], axis=2).reshape(replicas, 2 * n)
        v = nv - u @ H
        if step >= n_eq and (step - n_eq) % every == 0:
            w = v.reshape(replicas, n, 2)
            out.append(w - w.mean(axis=1, keepdims=True))
        u += dt * v
        th += math.sqrt(2 * Dr * dt) * rng.standard_normal((replicas, n))
    return np.array(out)


def test_mode_sum_correlation_against_the_linear_network(hessian16):
    H, n, Dr, dt = hessian16, 16, 0.5, 0.002
    lam = np.linalg.eigvalsh(H)[2:]
    w = _network_w_series(H, n, Dr, dt, 10.0, 120.0, 25, 48, 11)  # samples every 0.05
    lags = np.array([0, 2, 5, 10, 20, 40])  # in samples: t = 0, 0.1, 0.25, 0.5, 1, 2
    per_rep = np.array([[np.mean(np.sum(w[m:, r] * w[:w.shape[0] - m, r], axis=2))
                         for m in lags] for r in range(w.shape[1])])
    meas, se = per_rep.mean(axis=0), per_rep.std(axis=0, ddof=1) / math.sqrt(per_rep.shape[0])
    pred = cm.caged_correlation(lags * 0.05, lam, n, 1.0, Dr, 1.0)
    # continuous-time prediction, Euler at mu lambda_max dt ~ 0.06: a few per cent bias allowed
    tol = 4 * se + 0.04 * abs(pred[0])
    assert np.all(np.abs(meas - pred) < tol), (meas, pred, se)
    # power: a missing lowest mode, or Dr doubled, is rejected at some lag
    assert np.any(np.abs(meas - cm.caged_correlation(lags * 0.05, lam[1:], n, 1.0, Dr, 1.0)) > tol) or \
        np.any(np.abs(meas - cm.caged_correlation(lags * 0.05, 1.3 * lam, n, 1.0, Dr, 1.0)) > tol)
    assert np.any(np.abs(meas - cm.caged_correlation(lags * 0.05, lam, n, 1.0, 2 * Dr, 1.0)) > tol)
    # the correlation crosses zero where the mode sum says (the cage pushes back)
    times = cm.correlation_times(lam, n, 1.0, Dr, 1.0)
    rho = meas / meas[0]
    k = int(np.flatnonzero(rho < 0)[0])
    assert lags[k - 1] * 0.05 <= times["t_zero"] <= lags[k] * 0.05


def test_one_bin_tagged_cell_is_the_single_cage():
    # one spectral bin (c = 1): no bath, the self response is one harmonic cage of rate mu k,
    # i.e. the caged aligning cell of theory.selfconsistent / theory.sde.aligning_nonlinear;
    # the response d<cos theta>/dV of both independent kernels must agree
    from spvmpi.theory import sde
    Dr, mu_k, J, V = 0.5, 3.0, 0.6, 0.04
    chi, err = cm.response([mu_k], [1.0], J, 7, Dr=Dr, V=V, dt=0.005, t_equil=20.0,
                           t_prod=100.0, n_cells=400)
    plus, minus = (sde.aligning_nonlinear(800, 1.0, Dr, mu_k, J, s * V, 0.005, 4000, 20000, 7)["cos"]
                   for s in (1, -1))
    ref = (plus.mean() - minus.mean()) / (2 * V)
    ref_err = math.hypot(plus.std(ddof=1), minus.std(ddof=1)) / math.sqrt(plus.size) / (2 * V)
    se = math.hypot(err, ref_err)
    assert abs(chi - ref) < 4 * se, (chi, err, ref, ref_err)
    # power: the response at twice the noise is rejected
    c2, e2 = cm.response([mu_k], [1.0], J, 7, Dr=2 * Dr, V=V, dt=0.005, t_equil=20.0,
                         t_prod=100.0, n_cells=400)
    assert abs(c2 - ref) > 4 * math.hypot(e2, ref_err)
