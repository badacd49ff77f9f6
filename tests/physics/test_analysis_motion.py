"""Statistical checks of the two-time observables against exact results (fixed seeds).

Tolerances are stated in standard errors (sem) estimated from independent replicas or from
independent frame pairs; with fixed seeds the tests are deterministic.
"""

import numpy as np
import pytest

from spvmpi.analysis.motion import alpha2, alpha2_theta, d0_free, d_self, msd, msd_theta
from spvmpi.analysis.schedule import frame_schedule, pair_frames_by_lag
from spvmpi.analysis.stats import replica_mean
from spvmpi.analysis.structure import mss_nn, tau_cage
from spvmpi.analysis.synthetic import abp_frames, abp_msd, abp_msd_discrete, brownian_frames

DT = 0.01


def test_abp_msd_matches_exact_within_errors():
    # 16 independent replicas of N = 100 free ABPs (v0 = 1, Dr = 0.5), one origin each plus
    # log lags up to t = 40; the CM-frame MSD of N independent particles is (1 - 1/N) times the
    # single-particle MSD. Every lag must agree with the exact discrete-scheme value within
    # 4 replica sems (the lags share trajectories, so their deviations are correlated and a
    # chi^2 over lags would not have its nominal distribution).
    v0, Dr, N, R = 1.0, 0.5, 100, 16
    steps = frame_schedule(4000, 4000, 4000, 8)
    rng = np.random.default_rng(11)
    curves = []
    for _ in range(R):
        pos, _ = abp_frames(N, steps, DT, v0, Dr, rng)
        curves.append(msd(pos, steps, DT).value)
    m, s, _ = replica_mean(curves)
    lags = pair_frames_by_lag(steps).lags
    exact = (1 - 1 / N) * abp_msd_discrete(lags, DT, v0, Dr)
    z = (m - exact) / s
    assert np.all(np.abs(z) < 4), z
    # the discrete scheme differs from the continuous formula by O(Dr dt): < 1 % here
    cont = abp_msd(lags * DT, v0, Dr)
    assert np.all(np.abs(abp_msd_discrete(lags, DT, v0, Dr) / cont - 1) < 0.01)


def test_abp_multiple_origins_and_dself_tends_to_one():
    # Long ABP run with many origins: D_self = slope/(4 D0) on the late window -> (1 - 1/N)
    # (free cells: D_eff = D0 = v0^2/(2 Dr)). The late window [100, 1000] has a residual
    # ballistic offset but the slope is exact; tolerance 4 sigma of d_self_err or 5 %.
    v0, Dr, N = 1.0, 0.5, 200
    steps = frame_schedule(200000, 10000, 100000, 4)
    pos, th = abp_frames(N, steps, DT, v0, Dr, np.random.default_rng(5))
    c = msd(pos, steps, DT, max_lag=100000)
    r = d_self(c, d0_free(v0, Dr))
    assert r["window"][1] == pytest.approx(1000.0)
    assert abs(r["d_self"] - (1 - 1 / N)) < max(4 * r["d_self_err"], 0.05)
    # MSD_theta = 2 Dr t: per-pair sems assume independent pairs, so restrict the origins to the
    # origin grid and the lags to <= its spacing (disjoint windows: independent Brownian
    # increments); every lag within 4 sem. With all frames as origins (overlapping windows) the
    # curve must agree with the exact value within 4 sem of the restricted estimate as well.
    pairs = pair_frames_by_lag(steps, origins=np.arange(0, 200001, 10000), max_lag=10000)
    mt = msd_theta(th, steps, DT, pairs=pairs)
    z = (mt.value - 2 * Dr * mt.t) / mt.sem
    assert np.all(np.abs(z) < 4), z
    mt_all = msd_theta(th, steps, DT, max_lag=10000)
    common = np.isin(mt_all.lag_steps, mt.lag_steps)
    assert np.all(np.abs(mt_all.value[common] - 2 * Dr * mt.t) < 4 * mt.sem)
    assert mt_all.n_pairs[common].sum() > mt.n_pairs.sum()


def test_dself_brownian_known_D():
    # Brownian particles with D = 0.05 (D0 = 1): CM-frame MSD = 4 D (1 - 1/N) t exactly, so
    # D_self = 0.05 (1 - 1/N). 8 replicas; the replica mean must match within 4 replica sems.
    D, N = 0.05, 256
    steps = frame_schedule(100000, 5000, 20000, 5)
    rng = np.random.default_rng(8)
    vals = []
    for _ in range(8):
        pos = brownian_frames(N, steps, DT, D, rng)
        vals.append(d_self(msd(pos, steps, DT), 1.0)["d_self"])
    m, s, _ = replica_mean(vals)
    assert abs(m - D * (1 - 1 / N)) < 4 * s
    assert s < 0.1 * D


def test_alpha2_gaussian_zero_and_laplace_exact():
    rng = np.random.default_rng(21)
    # Gaussian: Brownian angles (Dr = 0.5), 100 independent origins (non-overlapping windows)
    # of 400 cells; alpha2 = 0 within 4 jackknife errors at every lag.
    steps = frame_schedule(100 * 1000, 1000, 500, 4)
    _, th = abp_frames(400, steps, DT, 0.0, 0.5, rng)
    a = alpha2_theta(th, steps, DT, max_lag=500)
    assert np.all(np.isfinite(a.sem))
    assert np.all(np.abs(a.value) < 4 * a.sem), a.value / a.sem
    # Laplace: i.i.d. Laplace increments between consecutive frames (scale b). For one
    # increment <x^2> = 2 b^2, <x^4> = 24 b^4, so alpha2 = 24/(3*4) - 1 = 1; the sum of n
    # i.i.d. increments has excess kurtosis 3/n, so alpha2(n) = 1/n exactly.
    n_f, N = 201, 2000
    inc = rng.laplace(0.0, 0.3, (n_f - 1, N))
    th = np.concatenate([np.zeros((1, N)), np.cumsum(inc, axis=0)])
    st = np.arange(n_f, dtype=np.int64) * 10
    a = alpha2_theta(th, st, DT, max_lag=40)
    exact = 1.0 / (a.lag_steps / 10)
    assert np.all(np.abs(a.value - exact) < 4 * a.sem), (a.value, exact, a.sem)
    # 2-D Gaussian displacements (Brownian, 100 non-overlapping origins): the 2-D
    # normalisation 1/2 gives 0 within 4 jackknife errors
    pos = brownian_frames(500, steps, DT, 0.1, rng)
    a2 = alpha2(pos, steps, DT, dim=2, max_lag=500)
    assert np.all(np.abs(a2.value) < 4 * a2.sem), a2.value / a2.sem


def test_mss_nn_ideal_gas():
    # Independent Brownian particles, D = 0.02: the separation of two independent walkers grows
    # by 2 particles x 2 components x 2 D t = 8 D t in <r^2>, so MSS_nn(t) = MSS_nn(0) + 8 D t.
    # For Poisson points of density 1 the 3rd/4th-neighbour mean-square distance is
    # (3 + 4)/(2 pi) = 1.114 (<r_k^2> = k/(pi rho)). 12 replicas, 4 sem.
    D, N = 0.02, 400
    steps = frame_schedule(20000, 5000, 5000, 4)
    rng = np.random.default_rng(31)
    curves = []
    for _ in range(12):
        pos = brownian_frames(N, steps, DT, D, rng)
        curves.append(mss_nn(pos, steps, DT, box=np.sqrt(N)).value)
    m, s, _ = replica_mean(curves)
    c = mss_nn(pos, steps, DT, box=np.sqrt(N))
    exact = m[0] + 8 * D * c.t
    z = (m[1:] - exact[1:]) / s[1:]
    assert np.all(np.abs(z) < 4), z
    assert abs(m[0] - 7 / (2 * np.pi)) < 4 * s[0] + 0.02
    # tau_cage of the ideal gas: MSS(0) = 8 D tau -> tau = MSS(0)/(8 D) (linear growth, so
    # linear interpolation is exact up to the noise)
    tc = tau_cage(c.t, c.value)
    assert tc["found"]
    assert tc["tau_cage"] == pytest.approx(c.value[0] / (8 * D), rel=0.1)
    assert tc["tau_cage_star"] == pytest.approx(tc["tau_cage"] - 1.0)
