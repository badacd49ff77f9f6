"""phi and chi_phi for random orientations: <phi> = sqrt(pi/(4N)), N Var(phi) -> 1 - pi/4."""

import numpy as np

from spvmpi.analysis.synthetic import random_phi_series
from spvmpi.analysis.vicsek import chi_random, phi_random, vicsek_stats


def test_random_orientations():
    # N = 400, 20000 independent samples. Finite-N corrections are O(1/N) relative
    # (pi/(16N) = 5e-4 on N Var), below the statistical errors; tolerance 4 errors.
    N = 400
    phi = random_phi_series(N, 20000, np.random.default_rng(4))
    r = vicsek_stats(phi, N)
    assert abs(r["phi"] - phi_random(N)) < 4 * r["phi_err"]
    assert abs(r["chi"] - chi_random()) < 4 * r["chi_err"]
    assert abs(r["chi_noN"] - chi_random(False, N)) < 4 * r["chi_noN_err"]
    assert r["chi_noN"] * N == r["chi"]
    # the errors themselves are sensible: sem of the mean = sqrt((1-pi/4)/N / n) within 20 %
    assert abs(r["phi_err"] / np.sqrt(chi_random() / N / phi.size) - 1) < 0.2


def test_ordered_phi_well_above_random():
    phi = random_phi_series(100, 2000, np.random.default_rng(5), kappa=20.0)
    r = vicsek_stats(phi, 100)
    assert r["phi"] > 0.9 > 10 * r["phi_random"]


def test_autocorrelated_series_error_grows():
    # A phi series held constant over blocks of 50 samples has tau_int ~ 25 samples: the blocking
    # error must be ~ sqrt(50) times the naive one (within 30 %).
    base = random_phi_series(100, 800, np.random.default_rng(6))
    phi = np.repeat(base, 50)
    r = vicsek_stats(phi, 100)
    naive = phi.std() / np.sqrt(phi.size)
    assert abs(r["phi_err"] / (naive * np.sqrt(50)) - 1) < 0.3
