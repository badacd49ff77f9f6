"""Many-cell linear theory (theory.normal_modes): the mode sums against an independent
Lyapunov solution of the linear active dynamics, the finite-difference Hessian against the
force response, and refusal of an unrelaxed tissue."""
import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from spvmpi.engine.params import ModelParams
from spvmpi.engine.tissue import Tissue
from spvmpi.studies import normal_modes as study
from spvmpi.theory import normal_modes as nm


def test_mode_sums_equal_lyapunov_of_the_linear_model():
    # du = (v0 N - mu H u) dt with the polarity components replaced by OU processes of the same
    # second moments (<N_a N_b>(t) = delta_ab e^{-Dr t}/2): joint Lyapunov equation for (u, N).
    rng = np.random.default_rng(2)
    n_cells, v0, Dr, mu = 5, 0.7, 0.5, 1.3
    B = rng.normal(size=(2 * n_cells, 2 * n_cells))
    H = B @ B.T / n_cells + 0.2 * np.eye(2 * n_cells)
    m = 2 * n_cells
    A = np.block([[-mu * H, v0 * np.eye(m)], [np.zeros((m, m)), -Dr * np.eye(m)]])
    Q = np.zeros((2 * m, 2 * m))
    Q[m:, m:] = np.eye(m) * Dr  # 2 Dr x variance 1/2
    Sig = solve_continuous_lyapunov(A, -Q)
    var_lyap = np.trace(Sig[:m, :m]) / n_cells
    v2_lyap = np.trace(v0**2 * Sig[m:, m:] - mu * H @ Sig[:m, m:] * v0
                       - v0 * Sig[m:, :m] @ (mu * H) + mu**2 * H @ Sig[:m, :m] @ H) / n_cells
    sums = nm.mode_sums(np.linalg.eigvalsh(H), n_cells, v0, Dr, mu)
    assert sums["variance"] == pytest.approx(var_lyap, rel=1e-10)
    assert sums["v2_cm"] == pytest.approx(v2_lyap, rel=1e-10)


def test_single_mode_is_the_tethered_cell_and_k_eff_inverts_it():
    # two degenerate modes at lambda = k per cell: the 2D tethered cell, plateau 2 v0^2/(g(g+Dr))
    k, v0, Dr = 1.7, 1.0, 0.5
    s = nm.mode_sums(np.array([k, k]), 1, v0, Dr, 1.0)
    assert s["plateau"] == pytest.approx(2 * v0**2 / (k * (k + Dr)), rel=1e-12)
    assert nm.mu_k_effective(s["plateau"], v0, Dr, 1.0) == pytest.approx(k, rel=1e-12)
    # Euler-exact variance tends to the continuous one as dt -> 0, with bias +O(dt)
    e = nm.mode_sums(np.array([k, k]), 1, v0, Dr, 1.0, dt=1e-3)
    assert 0 < e["variance_euler"] / s["variance"] - 1 < 2e-3


@pytest.fixture(scope="module")
def relaxed():
    t = Tissue.random(16, seed=4)
    p = ModelParams(p0=3.2)
    info = study.relax(t, p)
    return t, p, info


def test_relaxed_hessian_predicts_force_response(relaxed):
    t, p, info = relaxed
    assert info["max_force"] < 1e-9
    H, acc = study.hessian(t, p)
    assert acc["asymmetry"] < 1e-7 and acc["step_change"] < 1e-6
    lam = np.linalg.eigvalsh(H)
    assert abs(lam[0]) < 1e-6 and abs(lam[1]) < 1e-6 and lam[2] > 1e-3  # two translations
    rng = np.random.default_rng(0)
    d = 1e-4 * rng.normal(size=t.positions.shape)
    F1 = Tissue(t.positions + d, t.box_size, theta=np.zeros(16)).forces(p).ravel()
    assert np.linalg.norm(F1 + H @ d.ravel()) < 1e-3 * np.linalg.norm(H @ d.ravel())
    pr = study.predict(t, dataclasses_replace(p, v0=1.0))
    assert pr.plateau == pytest.approx(pr.msd([1e4])[0], rel=1e-9)
    assert pr.msd([0.0])[0] == pytest.approx(0.0, abs=1e-14)


def dataclasses_replace(p, **kw):
    import dataclasses
    return dataclasses.replace(p, **kw)


def test_unrelaxed_tissue_refused():
    t = Tissue.random(16, seed=5)
    with pytest.raises(ValueError, match="not at a force balance"):
        study.predict(t, ModelParams(p0=3.2))
