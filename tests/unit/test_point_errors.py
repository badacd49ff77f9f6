"""Point errors with known answers (issue 23, item "point errors"): χ_φ's error windowed on the
autocorrelation of the fluctuations, degrees of freedom carried through the replica
combination, and verdict thresholds from t quantiles with a Šidák look-elsewhere factor."""

import math

import numpy as np
import pytest
from scipy import stats as st

from spvmpi.analysis.stats import (Estimate, combine_replicas, satterthwaite_dof, verdict,
                                   z_threshold)
from spvmpi.analysis.vicsek import vicsek_stats


def telegraph_phi(m, n, p, a, b, rng, mean=0.5):
    """φ_t = mean + σ_t s_t: s_t = ±1 white signs, σ_t² a symmetric two-state Markov chain on
    {a, b} switching with probability p per sample. φ itself is white (τ_int = 1/2), but
    (φ − ⟨φ⟩)² = σ_t² is the telegraph process, correlated as λ^k with λ = 1 − 2p."""
    flips = rng.random((m, n)) < p
    start = rng.integers(0, 2, size=(m, 1))
    state = (start + np.cumsum(flips, axis=1)) % 2
    sig2 = np.where(state == 0, a, b)
    s = rng.choice([-1.0, 1.0], size=(m, n))
    return mean + np.sqrt(sig2) * s


def exact_sd_of_variance(n, p, a, b):
    """Exact sd of the sample mean of σ_t² (= the time variance of φ up to O(1/n) terms) for the
    stationary chain: Var = (v/n)[1 + 2 Σ_{k<n} (1 − k/n) λ^k], v = ((a − b)/2)²."""
    lam = 1.0 - 2.0 * p
    k = np.arange(1, n)
    v = ((a - b) / 2.0) ** 2
    return math.sqrt(v / n * (1.0 + 2.0 * np.sum((1.0 - k / n) * lam**k)))


def test_chi_error_sized_by_the_fluctuations_matches_the_exact_answer():
    # 160 series of 2^16 samples, (φ − ⟨φ⟩)² correlated over 1/(2p) = 500 samples while φ is
    # white. Blocks sized by φ's τ_int (64 blocks of 1024 samples) made the error ~25 % small;
    # the error windowed on the fluctuations' own autocorrelation (Γ method of the projected
    # series) must give the exact sd within 10 % (the rms of 160 errors each with ~13 dof is
    # itself known to ~2 %).
    rng = np.random.default_rng(23)
    N, n, p, a, b = 100, 2**16, 1e-3, 0.2**2, 0.6**2
    phis = telegraph_phi(160, n, p, a, b, rng)
    exact = N * exact_sd_of_variance(n, p, a, b)
    res = [vicsek_stats(x, N) for x in phis]
    chi = np.array([r["chi"] for r in res])
    err = np.array([r["chi_err"] for r in res])
    rms_err = math.sqrt(np.mean(err**2))
    # the ensemble itself agrees with the exact formula (3 sd of an sd of 160 values: 17 %)
    assert abs(chi.std(ddof=1) / exact - 1) < 3 / math.sqrt(2 * 159)
    assert abs(rms_err / exact - 1) < 0.10, (rms_err, exact)
    assert all(r["chi_dof"] == pytest.approx(n / (2 * r["chi_window"] + 1)) for r in res)
    assert res[0]["tau_chi"] > 100 * 0.5  # the fluctuations' τ, not φ's (1/2)


def test_chi_error_of_gaussian_ar1_unchanged_in_scale():
    # Gaussian AR(1): ρ_{x²} = ρ_x², so x² decorrelates faster and φ's own τ still sets the
    # blocks; the error must match the exact Var(var) = (2σ⁴/n)(1 + a²)/(1 − a²) within 15 %.
    rng = np.random.default_rng(5)
    a, n, m = 0.8, 2**14, 60
    e = rng.standard_normal((m, n))
    x = np.empty_like(e)
    x[:, 0] = e[:, 0] / math.sqrt(1 - a * a)
    for k in range(1, n):
        x[:, k] = a * x[:, k - 1] + e[:, k]
    s2 = 1.0 / (1 - a * a)
    exact = math.sqrt(2 * s2**2 / n * (1 + a * a) / (1 - a * a))
    err = np.array([vicsek_stats(xi, 1)["chi_err"] for xi in x])
    assert abs(math.sqrt(np.mean(err**2)) / exact - 1) < 0.15


def test_satterthwaite_dof_known_answers():
    # equal errors with ν each: n ν; one dominant exact term: ∞-like; unknown: NaN
    assert satterthwaite_dof([1, 1, 1, 1], [3, 3, 3, 3]) == pytest.approx(12.0)
    assert satterthwaite_dof([1, 1], [1, math.nan]) == pytest.approx(4.0)
    assert math.isnan(satterthwaite_dof([1, 1], [math.nan, math.nan]))


def test_combine_replicas_carries_dof():
    within = combine_replicas([Estimate(1.0, 0.1, 10, "x", 1.0)] * 4)
    assert within.dof == pytest.approx(4.0)
    scatter = combine_replicas([Estimate(v, 0.1, 10, "x", 1.0) for v in (1, 2, 3, 4, 5)])
    assert scatter.dof == 4.0


def test_z_threshold_known_quantiles():
    assert z_threshold() == pytest.approx(3.0)
    p = 2 * st.norm.sf(3.0)
    assert z_threshold(looks=10) == pytest.approx(st.norm.isf((1 - (1 - p) ** 0.1) / 2))
    assert z_threshold(looks=10) > 3.6
    assert z_threshold(dof=3) == pytest.approx(st.t.isf(p / 2, 3))
    assert z_threshold(dof=3) > 9


def test_t_threshold_has_the_gaussian_false_alarm_rate():
    # z = x/σ̂ with σ̂² from ν = 2 degrees of freedom: the |z| ≤ 3 rule would alarm at ~9.5 %,
    # z_threshold(2) at the Gaussian 0.27 % (200000 draws: ± 3 binomial sd).
    rng = np.random.default_rng(7)
    n, nu = 200_000, 2
    z = rng.standard_normal(n) / np.sqrt(rng.chisquare(nu, n) / nu)
    p = 2 * st.norm.sf(3.0)
    rate = np.mean([verdict(zi, nu) == "disagrees" for zi in z[:20000]])
    rate_all = np.mean(np.abs(z) > z_threshold(nu))
    assert abs(rate_all - p) < 3 * math.sqrt(p * (1 - p) / n)
    assert np.mean(np.abs(z) > 3) > 10 * p
    assert rate == pytest.approx(np.mean(np.abs(z[:20000]) > z_threshold(nu)))


def test_sidak_worst_of_k_has_the_single_false_alarm_rate():
    # the worst of k = 10 independent Gaussian pulls beyond z_threshold(looks=10): rate p.
    rng = np.random.default_rng(8)
    n, k = 100_000, 10
    worst = np.abs(rng.standard_normal((n, k))).max(axis=1)
    p = 2 * st.norm.sf(3.0)
    assert abs(np.mean(worst > z_threshold(looks=k)) - p) < 3 * math.sqrt(p * (1 - p) / n)
    assert np.mean(worst > 3.0) > 5 * p
