"""Error estimates: blocking analysis on an AR(1) series with a known error of the mean."""

import numpy as np
import pytest

from spvmpi.analysis.stats import block_jackknife, blocking, replica_mean


def ar1(n, a, rng):
    x = np.empty(n)
    e = rng.standard_normal(n)
    x[0] = e[0] / np.sqrt(1 - a * a)
    for k in range(1, n):
        x[k] = a * x[k - 1] + e[k]
    return x


def test_blocking_ar1_matches_exact_sem():
    # AR(1), x_k = a x_{k-1} + e_k with unit noise: Var(x) = 1/(1-a^2) and for n >> tau
    # Var(mean) = Var(x)/n * (1+a)/(1-a). Blocking must find it within 15 % (its own relative
    # error at the chosen level is ~ 1/sqrt(2*64) ~ 9 %; seed fixed).
    rng = np.random.default_rng(1)
    a, n = 0.9, 2**17
    x = ar1(n, a, rng)
    exact = np.sqrt(1 / (1 - a * a) / n * (1 + a) / (1 - a))
    b = blocking(x)
    assert b["converged"]
    assert abs(b["sem"] / exact - 1) < 0.15
    # tau_int = (1/2)(1+a)/(1-a) = 9.5 samples
    assert abs(b["tau_int"] / 9.5 - 1) < 0.3
    naive = x.std() / np.sqrt(n)
    assert b["sem"] > 3 * naive


def test_blocking_white_noise():
    rng = np.random.default_rng(2)
    x = rng.standard_normal(2**14)
    b = blocking(x)
    assert abs(b["sem"] / (1 / np.sqrt(x.size)) - 1) < 0.15


def test_block_jackknife_variance_of_white_noise():
    # Var of N(0, 4) from 40000 samples: error of the variance = 4 sqrt(2/n) = 0.028; the
    # jackknife error must agree within 30 % and the estimate lie within 4 of its own errors.
    rng = np.random.default_rng(3)
    x = 2 * rng.standard_normal(40000)
    v, e, nb = block_jackknife(x, np.var, n_blocks=40)
    assert nb == 40
    assert abs(e / (4 * np.sqrt(2 / x.size)) - 1) < 0.3
    assert abs(v - 4) < 4 * e


def test_replica_mean():
    m, s, n = replica_mean([[1.0, 2.0], [3.0, np.nan]])
    assert m.tolist() == [2.0, 2.0]
    assert np.isclose(s[0], np.std([1, 3], ddof=1) / np.sqrt(2)) and np.isnan(s[1])
    assert n.tolist() == [2, 1]


def test_time_average_and_replica_combination():
    from spvmpi.analysis.stats import combine_replicas, student_t_factor, time_average

    rng = np.random.default_rng(11)
    # white noise: n_eff ~ n; AR(1) with a = 0.9: tau_int = (1 + a)/(2(1 - a)) = 9.5 samples
    e = time_average(rng.standard_normal(4096))
    assert 0.6 * 4096 < e.n_eff < 1.5 * 4096
    x = np.zeros(2**15)
    for i in range(1, x.size):
        x[i] = 0.9 * x[i - 1] + rng.standard_normal()
    e = time_average(x)
    assert 0.6 < e.n_eff / (x.size / 19.0) < 1.5
    # few replicas: the within-replica errors; many: the scatter times the Student-t factor
    two = combine_replicas([(1.0, 0.1, 50.0), (1.4, 0.1, 50.0)])
    assert two.err == pytest.approx(np.sqrt(0.02) / 2) and two.n_eff == 100.0
    vals = rng.normal(0.0, 1.0, 20)
    many = combine_replicas([(v, 0.01, 10.0) for v in vals])
    assert many.err == pytest.approx(vals.std(ddof=1) / np.sqrt(20) * student_t_factor(20))
    assert student_t_factor(2) == pytest.approx(1.8373, abs=1e-3)
