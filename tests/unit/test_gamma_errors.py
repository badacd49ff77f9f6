"""Point errors against known answers (issue 23): the Γ-method error of a time average, of χ = N var
and of D_self, each on synthetic series whose exact answer is known, and each with the degrees of
freedom it states checked against the actual scatter of the errors.

A calibrated error σ̂ with ν degrees of freedom makes the pull (x − x_true)/σ̂ a Student t_ν
variable; F_ν then maps it to a uniform, and Φ⁻¹ of that to a standard normal u. The rms of u
over m independent series is 1 ± 1/√(2m) whatever ν is, so a stated ν that is too large (an
error said to be better known than it is) shows as rms(u) > 1."""
import math

import numpy as np
import pytest
from scipy import stats as st
from scipy.signal import lfilter

from spvmpi.analysis import motion, stats
from spvmpi.analysis.schedule import pair_frames_by_lag
from spvmpi.analysis.vicsek import vicsek_stats


def gaussianised_rms(pulls, dofs):
    u = st.norm.ppf(np.clip(st.t.cdf(np.asarray(pulls), np.asarray(dofs)), 1e-15, 1 - 1e-15))
    return float(np.sqrt(np.mean(u**2)))


def ar1(rng, m, n, tau_exp):
    """m stationary AR(1) series x_t = a x_{t−1} + ξ_t, a = e^{−1/τ_exp}: variance 1/(1 − a²),
    τ_int = (1 + a)/(2(1 − a)) samples; the exact variance of the mean of n samples is
    (σ²/n)[1 + 2 Σ_{k<n} (1 − k/n) a^k]."""
    a = math.exp(-1.0 / tau_exp)
    x = lfilter([1.0], [1.0, -a], rng.standard_normal((m, n)), axis=1)
    x += np.outer(rng.standard_normal(m) / math.sqrt(1 - a * a), a ** np.arange(1, n + 1))
    k = np.arange(1, n)
    sem = math.sqrt(1 / (1 - a * a) / n * (1 + 2 * np.sum((1 - k / n) * a**k)))
    return x, (1 + a) / (2 * (1 - a)), sem


def test_gamma_error_of_an_ar1_mean_is_exact_and_states_its_dof():
    """600 AR(1) series of 2000 samples, τ_int = 15 (~130 τ_int: the segment protocol's old
    length in units of φ's τ). The error is the exact sem within 5 %; the pulls against the
    true mean 0 are calibrated; and the errors scatter as an error with the stated ν does,
    sd(σ̂)/σ̄ ≈ 1/√(2ν) (the former dof n_eff − 1 ≈ 70 promised 8 % and they scatter by 20 %)."""
    rng = np.random.default_rng(11)
    x, tau, sem = ar1(rng, 600, 2000, 15.0)
    ests = [stats.time_average(xi) for xi in x]
    v = np.array([e.value for e in ests])
    s = np.array([e.err for e in ests])
    nu = np.array([e.dof for e in ests])
    assert abs(math.sqrt(np.mean(s**2)) / sem - 1) < 0.05
    g = stats.gamma_error(x[0])
    assert abs(g["tau_int"] / tau - 1) < 0.6 and g["dof"] == pytest.approx(2000 / (2 * g["window"] + 1))
    assert abs(gaussianised_rms(v / s, nu) - 1) < 3 / math.sqrt(2 * 600)
    assert abs((s.std() / s.mean()) * math.sqrt(2 * np.median(nu)) - 1) < 0.25


def test_gamma_error_of_white_noise_and_of_a_constant():
    rng = np.random.default_rng(1)
    g = stats.gamma_error(rng.standard_normal(20000))
    assert abs(g["sem"] * math.sqrt(20000) - 1) < 0.05 and abs(g["tau_int"] - 0.5) < 0.1
    c = stats.gamma_error(np.full(100, 0.3))
    assert c["sem"] == 0.0 and c["dof"] == math.inf
    assert math.isnan(stats.gamma_error([1.0, 2.0]).get("sem"))


def telegraph_phi(rng, m, n, p, a, b, mean=0.5):
    """φ_t = mean + σ_t s_t with white signs s_t and σ_t² a two-state telegraph on {a, b}
    (switch probability p per sample): φ is white, (φ − ⟨φ⟩)² correlated over 1/(2p) samples;
    the true var(φ) is (a + b)/2."""
    flips = rng.random((m, n)) < p
    state = (rng.integers(0, 2, size=(m, 1)) + np.cumsum(flips, axis=1)) % 2
    return mean + np.sqrt(np.where(state == 0, a, b)) * rng.choice([-1.0, 1.0], size=(m, n))


def test_chi_error_on_short_telegraph_series_is_calibrated():
    """300 series of 4096 samples with the fluctuations correlated over 50 samples (~40 τ of the
    fluctuations: a short segment). χ = N var(φ) against the true N (a + b)/2: the Γ-method error,
    with its own ν, gives calibrated pulls (raw rms 1.09; the former 8-block jackknife gave 1.28
    with 7 dof, t₇ predicting 1.18: it passes this check within its few dof too, what it lacked
    were degrees of freedom)."""
    rng = np.random.default_rng(4)
    N, n, p, a, b = 100, 4096, 1e-2, 0.2**2, 0.6**2
    res = [vicsek_stats(x, N) for x in telegraph_phi(rng, 300, n, p, a, b)]
    chi = np.array([r["chi"] for r in res])
    err = np.array([r["chi_err"] for r in res])
    nu = np.array([r["chi_dof"] for r in res])
    assert abs(gaussianised_rms((chi - N * (a + b) / 2) / err, nu) - 1) < 3 / math.sqrt(600)
    assert abs((err.std() / err.mean()) * math.sqrt(2 * np.median(nu)) - 1) < 0.25


def test_d_self_of_brownian_walkers_from_at_least_8_origin_blocks():
    """16 independent Brownian walkers (D/D0 = 1; the CM-frame MSD is 4D(1 − 1/N)t, so
    D_self = 1 − 1/N exactly), runs 32 times the longest lag: the origin jackknife has 16
    blocks (15 dof; at most 8 before, whose t₇ pulls have rms 1.18) and its pulls over 150 runs
    are calibrated."""
    rng = np.random.default_rng(7)
    n_cells, n_steps, every, D, dt = 16, 64000, 100, 0.25, 0.01
    steps = np.arange(0, n_steps + 1, every)
    pairs = pair_frames_by_lag(steps, max_lag=n_steps // 32)
    pulls, dofs = [], []
    for _ in range(150):
        inc = rng.standard_normal((steps.size - 1, n_cells, 2)) * math.sqrt(2 * D * every * dt)
        pos = np.concatenate([np.zeros((1, n_cells, 2)), np.cumsum(inc, axis=0)])
        c = motion.msd(pos, steps, dt, pairs=pairs)
        err, dof = motion.d_self_origin_jackknife(c, D, with_dof=True)
        pulls.append((motion.d_self(c, D)["d_self"] - (1 - 1 / n_cells)) / err)
        dofs.append(dof)
    assert set(dofs) == {15.0}
    assert abs(gaussianised_rms(pulls, dofs) - 1) < 3 / math.sqrt(300)


def test_d_self_blocks_follow_the_run_length():
    """Lags up to half the span (the pipeline's default) leave 2 blocks, 1 dof, stated; a span
    of origins plus t_max of 8 t_max gives 8 blocks, of 17 t_max the 16 at most."""
    rng = np.random.default_rng(2)
    steps = np.arange(0, 32001, 100)
    pos = np.cumsum(rng.standard_normal((steps.size, 8, 2)), axis=0)
    for max_lag, blocks in ((16000, 2), (4500, 8), (2000, 16)):
        c = motion.msd(pos, steps, 0.01, pairs=pair_frames_by_lag(steps, max_lag=max_lag))
        assert motion.d_self_origin_jackknife(c, 1.0, with_dof=True)[1] == blocks - 1
