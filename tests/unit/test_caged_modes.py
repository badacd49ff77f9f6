"""theory.caged_modes: the mode velocity correlation (symbolic), the Gaussian direction
correlation against Monte Carlo, the spectral bins and the onset interpolation on a known answer.
The statistical checks against simulations are in tests/physics/test_caged_modes_physics.py."""
import math

import numpy as np
import pytest

from spvmpi.theory import caged_modes as cm
from spvmpi.theory import harmonic_network as hn


def test_symbolic_checks_vanish():
    for name, residual in cm.mode_correlation_checks().items():
        assert residual == 0, name


def test_correlation_at_zero_lag_is_the_caged_speed_and_integrates_to_zero():
    lam = np.geomspace(0.05, 30.0, 198)
    C0 = cm.caged_correlation([0.0], lam, 100, 1.0, 0.5, 1.0)[0]
    assert C0 == pytest.approx(hn.caged_speed_sum(lam, 100, 1.0, 0.5, 1.0), rel=1e-12)
    t = np.concatenate([[0.0], np.geomspace(1e-5, 2000.0, 200_000)])
    C = cm.caged_correlation(t, lam, 100, 1.0, 0.5, 1.0)
    assert abs(np.trapezoid(C, t)) < 1e-3 * np.trapezoid(np.abs(C), t)
    # a rate equal to Dr (the removable singularity) is finite and continuous
    c = cm.mode_correlation([0.0, 1.0], [0.5, 0.5 * (1 + 1e-4)], 1.0, 0.5)
    assert np.allclose(c[:, 0], c[:, 1], rtol=1e-3)


def test_direction_correlation_against_monte_carlo():
    rng = np.random.default_rng(3)
    n = 400_000
    for rho in (0.3, 0.8, -0.5):
        a = rng.normal(size=(n, 2))
        b = rho * a + math.sqrt(1 - rho**2) * rng.normal(size=(n, 2))
        cos = np.sum(a * b, axis=1) / (np.hypot(*a.T) * np.hypot(*b.T))
        se = cos.std() / math.sqrt(n)
        pred = float(cm.direction_correlation(rho))
        assert abs(cos.mean() - pred) < 4 * se
        assert abs(cos.mean() - rho) > 8 * se or abs(rho) > 0.9  # not the linear guess rho
    assert float(cm.direction_correlation(1.0)) == pytest.approx(1.0)


def test_spectral_bins_keep_every_mode():
    lam = np.random.default_rng(1).uniform(0.1, 30.0, 398)
    g, c = cm.spectral_bins(lam, 2.0, 8)
    assert c.sum() == pytest.approx(1.0) and len(g) == 8
    assert np.all(np.diff(g) > 0) and g[0] >= 0.2 and g[-1] <= 60.0


def test_onset_from_response_recovers_a_known_crossing():
    Js = np.array([0.2, 0.4, 0.6, 0.8])
    chi = 0.5 + 1.0 * Js  # v0 chi = 1 at J = 0.5
    Jc, err = cm.onset_from_response(Js, chi, np.full(4, 0.02))
    assert Jc == pytest.approx(0.5)
    assert err == pytest.approx(math.hypot(0.5 * 0.02, 0.5 * 0.02) / 1.0)
    assert math.isnan(cm.onset_from_response(Js, chi * 0.1, np.full(4, 0.02))[0])
