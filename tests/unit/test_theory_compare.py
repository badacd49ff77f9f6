"""spvmpi.theory.compare on synthetic data generated from the theory with known noise."""
import numpy as np
import pytest

from spvmpi.theory import compare, results

K_TRUE = 0.85


def _pc_data(rng, sigma=0.01):
    J = np.array([1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0])
    pc = results.get("transitions.pc_flocking").numeric(J=J, k=K_TRUE)
    return J, pc + sigma * rng.standard_normal(J.size), np.full(J.size, sigma)


def _Jc_data(rng, rel=0.05):
    p0 = np.array([3.3, 3.4, 3.5, 3.6, 3.65, 3.7])
    Jc = results.get("transitions.Jc").numeric(p0=p0, k=K_TRUE)
    err = rel * Jc
    return p0, Jc + err * rng.standard_normal(p0.size), err


def test_fit_k_from_pc_recovers_k_and_error_bars_are_calibrated():
    rng = np.random.default_rng(1)
    pulls, chi2 = [], []
    for _ in range(200):
        fit = compare.fit_k_from_pc(*_pc_data(rng))
        pulls.append((fit.k - K_TRUE) / fit.k_err)
        chi2.append(fit.chi2_dof)
    pulls = np.array(pulls)
    assert abs(pulls.mean()) < 0.25 and 0.8 < pulls.std() < 1.2
    assert 0.8 < np.mean(chi2) < 1.2


def test_fit_k_from_pc_with_p0_star():
    rng = np.random.default_rng(2)
    fit = compare.fit_k_from_pc(*_pc_data(rng, sigma=0.003), fit_p0_star=True)
    assert abs(fit.k - K_TRUE) < 4 * fit.k_err
    p0s, p0s_err = fit.extra["p0_star"]
    assert abs(p0s - 3.81) < 4 * p0s_err
    assert fit.dof == 5


def test_fit_k_from_Jc_and_collapse():
    rng = np.random.default_rng(3)
    pulls = []
    for _ in range(200):
        fit = compare.fit_k_from_Jc(*_Jc_data(rng))
        pulls.append((fit.k - K_TRUE) / fit.k_err)
    pulls = np.array(pulls)
    assert abs(pulls.mean()) < 0.25 and 0.8 < pulls.std() < 1.2
    p0, Jc, err = _Jc_data(np.random.default_rng(4))
    col = compare.Jc_collapse(p0, Jc, err)
    assert col["dof"] == 5 and col["p_value"] > 1e-3
    assert abs(col["k"] - K_TRUE) < 4 * col["k_err"]
    # a wrong p0* breaks the collapse
    bad = compare.Jc_collapse(p0, Jc, err, p0_star=3.95)
    assert bad["p_value"] < 1e-6 and bad["chi2"] > 5 * col["chi2"]


def test_fit_detects_wrong_model():
    # data generated with J_c ~ 1/(p0* - p0)^2: chi2/dof must flag it
    p0 = np.linspace(3.2, 3.7, 8)
    Jc = 0.2 / (3.81 - p0) ** 2
    fit = compare.fit_k_from_Jc(p0, Jc, 0.03 * Jc)
    assert fit.chi2_dof > 10


@pytest.mark.parametrize("kind", ["stationary", "variance"])
def test_mu_k_from_msd_plateau_inverts_theory(kind):
    name = "tethered.msd_stationary_plateau" if kind == "stationary" else "tethered.variance"
    for mk in (0.3, 1.0, 2.5):
        P = float(results.get(name).numeric(k=mk))
        val, err = compare.mu_k_from_msd_plateau(P, 0.01 * P, kind=kind)
        assert val == pytest.approx(mk, rel=1e-10)
        # propagated error matches a finite difference
        v2, _ = compare.mu_k_from_msd_plateau(1.001 * P, 0.0, kind=kind)
        assert err == pytest.approx(abs(v2 - val) / 0.001 * 0.01, rel=1e-2)
    # using the wrong MSD gives a clearly different mu k
    P = float(results.get("tethered.msd_stationary_plateau").numeric(k=1.0))
    assert compare.mu_k_from_msd_plateau(P, 0.0, kind="variance")[0] < 0.75


def test_mu_k_from_mean_square_speed_continuous_and_euler():
    v2 = float(results.get("tethered.mean_square_speed").numeric(k=1.2))
    val, err = compare.mu_k_from_mean_square_speed(v2, 0.001)
    assert val == pytest.approx(1.2, rel=1e-10) and err > 0
    # an Euler simulation at dt = 0.1 has a biased <v^2>; the dt-aware inversion removes it
    from spvmpi.theory import sde
    run = sde.tethered(4000, 1.0, 0.5, 1.2, 0.1, 300, 1000, [0], seed=5)
    m, se = run.mean_se(run.mean_sq["v2"])
    biased, b_err = compare.mu_k_from_mean_square_speed(m, se)
    fixed, f_err = compare.mu_k_from_mean_square_speed(m, se, dt=0.1)
    assert abs(fixed - 1.2) < 4 * f_err
    assert abs(biased - 1.2) > 4 * b_err


def test_J_flock_deviations():
    d = compare.J_flock_solid_deviation(0.55, 0.05)
    assert d["predicted"] == 0.5 and d["z"] == pytest.approx(1.0)
    tau = np.array([3.0, 5.0, 0.5])
    pred = 1 / (tau - 1.0) + 0.5
    out = compare.J_flock_liquid_deviation(pred + 0.1, 0.1, tau, 0.0, a_rel_err=0.0)
    assert np.allclose(out["predicted"][:2], pred[:2])
    assert np.allclose(out["z"][:2], 1.0) and np.isnan(out["z"][2]) and not out["valid"][2]
    out = compare.J_flock_liquid_deviation(pred, 0.0, tau, 0.2, a_rel_err=0.0)
    assert np.allclose(out["predicted_err"][:2], 0.2 / (tau[:2] - 1.0) ** 2)
    # tau_free's own error (10 % of a/v0 = 1) adds in quadrature to tau_cage's
    out = compare.J_flock_liquid_deviation(pred, 0.0, tau, 0.2)
    assert np.allclose(out["predicted_err"][:2], np.hypot(0.2, 0.1) / (tau[:2] - 1.0) ** 2)
    # near the divergence (tau*_cage within 2 errors of 0) the prediction is undetermined
    near = compare.J_flock_liquid_deviation(3.0, 0.1, 1.3, 0.2)
    assert near["valid"] and near["near_divergence"] and np.isnan(near["z"])


def test_fit_error_scaled_by_chi2_and_ratio_R():
    rng = np.random.default_rng(4)
    J = np.array([1.0, 2.0, 4.0, 8.0])
    pc = np.array([float(compare._pc_flock_fn()(j, 0.8, 1, 0.5, 1, 3.81, 1, 1)) for j in J])
    f = compare.fit_k_from_pc(J, pc + 0.05 * rng.standard_normal(4), np.full(4, 0.005))
    assert f.chi2_dof > 1 and f.scaled and f.k_err_scaled == pytest.approx(f.k_err * np.sqrt(f.chi2_dof))
    g = compare.fit_k_from_pc(J, pc, np.full(4, 0.005))
    assert not g.scaled and g.k_err_scaled == g.k_err and g.k == pytest.approx(0.8, rel=1e-6)
    # R from the lines at k = 0.8: p0* - p_c(0) = 1/(0.8 + 0.5), J_c (p0* - p0) = 0.5/0.8
    R, R_err = compare.ratio_R(3.81, 0.0, 3.81 - 1 / 1.3, 0.0, 0.5 / 0.8, 0.01)
    assert R == pytest.approx(compare.ratio_R_theory(0.8, 0.0)[0]) and R_err > 0
