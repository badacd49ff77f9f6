"""The rotational noise, alone and with self-propulsion (free active Brownian particles).

With K_A = K_P = 0 there are no tissue forces. Tolerances: 4 standard errors (SE from the
spread over cells, which are independent), stated at each assertion. Fixed seeds.
"""
import numpy as np
import pytest

import spvmpi
from spvmpi.engine import schemes as _registry

SCHEMES = list(_registry.SCHEMES)  # every registered scheme (spvmpi.engine.schemes)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_rotational_diffusion(scheme, dt):
    """v0 = 0, K_A = K_P = 0 (nothing moves), D_r = 0.5, J = 0: theta(t) - theta(0) is a sum of
    t/dt Gaussian increments of variance 2 D_r dt, so <dtheta^2> = 2 D_r t = 1 at t = 1 for
    *any* dt (this is what checks the sqrt(dt) scaling of the noise: a wrong power of dt would
    change the result between dt = 0.01 and 0.05 by a factor 5^{+-1/2} or more). Also
    <cos dtheta> = exp(-D_r t) and the kurtosis <dtheta^4>/<dtheta^2>^2 = 3 (Gaussian),
    and increments of different cells are uncorrelated."""
    n, Dr, T = 4900, 0.5, 1.0
    t = spvmpi.Tissue.random(n, seed=17)
    th0 = t.theta
    p = spvmpi.ModelParams(p0=3.8, J=0.0, v0=0.0, Dr=Dr, KA=0.0, KP=0.0)
    t.advance(p, int(round(T / dt)), dt=dt, seed=1234, scheme=scheme)
    assert np.array_equal(t.positions, spvmpi.Tissue.random(n, seed=17).positions)
    d = t.theta - th0
    m2, se2 = np.mean(d ** 2), np.std(d ** 2, ddof=1) / np.sqrt(n)
    assert abs(m2 - 2 * Dr * T) <= 4 * se2, f"<dtheta^2> = {m2:.4f} +- {se2:.4f}, expected {2 * Dr * T}"
    c, sec = np.mean(np.cos(d)), np.std(np.cos(d), ddof=1) / np.sqrt(n)
    assert abs(c - np.exp(-Dr * T)) <= 4 * sec, f"<cos dtheta> = {c:.4f} +- {sec:.4f}"
    kurt = np.mean(d ** 4) / m2 ** 2
    assert abs(kurt - 3.0) <= 4 * np.sqrt(24.0 / n), f"kurtosis {kurt:.3f}"  # SE of kurtosis ~ sqrt(24/n)
    # neighbouring cell indices are uncorrelated (the generator is used in cell order)
    r = np.corrcoef(d[:-1], d[1:])[0, 1]
    assert abs(r) <= 4 / np.sqrt(n), f"lag-1 correlation {r:.4f}"


@pytest.mark.parametrize("scheme", ["euler", "heun"])
def test_free_active_brownian_msd(scheme):
    """K_A = K_P = 0, v0 = 1, D_r = 0.5, J = 1 (alignment cannot act: phi = theta): the free
    active Brownian particle, MSD(t) = (2 v0^2/D_r^2)(D_r t - 1 + exp(-D_r t)). Checked at
    t = 1 and t = 4 (ballistic-to-diffusive crossover) with N = 2500 independent cells. The
    time-discretisation bias (relative ~ D_r dt) is far below the 4 SE tolerance."""
    n, v0, Dr, dt = 2500, 1.0, 0.5, 0.01
    t = spvmpi.Tissue.random(n, seed=23)
    x0 = t.unwrapped_positions
    p = spvmpi.ModelParams(p0=3.8, J=1.0, v0=v0, Dr=Dr, KA=0.0, KP=0.0)
    for T, steps in ((1.0, 100), (4.0, 300)):
        t.advance(p, steps, dt=dt, seed=int(T * 10), scheme=scheme)
        r2 = np.sum((t.unwrapped_positions - x0) ** 2, axis=1)
        msd, se = r2.mean(), r2.std(ddof=1) / np.sqrt(n)
        exact = 2 * v0 ** 2 / Dr ** 2 * (Dr * T - 1 + np.exp(-Dr * T))
        assert abs(msd - exact) <= 4 * se, f"t={T}: MSD {msd:.4f} +- {se:.4f}, exact {exact:.4f}"


@pytest.mark.parametrize("scheme", SCHEMES)
def test_alignment_with_noise_reaches_von_mises(scheme):
    """Alignment and noise together, at a frozen velocity direction phi (v0 = 0, mobility
    mu = 1e-10: v = mu F, phi = arg F fixed to ~1e-7; see tests/unit/test_engine_dt_scaling.py):
    d psi = -J sin psi dt + sqrt(2 D_r) dW has the stationary density exp(kappa cos psi)/(2 pi I0),
    kappa = J/D_r, so <cos psi> = I1(kappa)/I0(kappa) = 0.8635 for J = 2, D_r = 0.5.
    N = 900 cells from random psi(0), sampled at t = 5, 7, ..., 23 (relaxation time 1/J = 0.5,
    so the samples are independent); SE from the spread of the 9000 samples; tolerance 4 SE.
    The Euler bias at dt = 0.01 (~J dt/4 relative) is below 1 SE."""
    from scipy.special import i0, i1

    J, Dr, dt = 2.0, 0.5, 0.01
    t = spvmpi.Tissue.random(900, seed=41)
    p = spvmpi.ModelParams(p0=3.8, J=J, v0=0.0, Dr=Dr, mu=1e-10)
    v = t.velocities(p)
    phi = np.arctan2(v[:, 1], v[:, 0])
    frames = [int(round(s / dt)) for s in np.arange(5.0, 24.0, 2.0)]
    r = t.advance(p, frames[-1] + 1, dt=dt, seed=77, scheme=scheme, frame_steps=frames)
    c = np.cos(r["frame_theta"] - phi[None, :]).ravel()
    m, se = c.mean(), c.std(ddof=1) / np.sqrt(c.size)
    kappa = J / Dr
    exact = i1(kappa) / i0(kappa)
    assert abs(m - exact) <= 4 * se, f"{scheme}: <cos psi> = {m:.4f} +- {se:.4f}, von Mises {exact:.4f}"
    # the sine is odd under psi -> -psi: zero mean
    s = np.sin(r["frame_theta"] - phi[None, :]).ravel()
    assert abs(s.mean()) <= 4 * s.std(ddof=1) / np.sqrt(s.size)
