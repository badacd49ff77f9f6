"""The harmonic-network model (theory.harmonic_network) against exact results: its J = 0 statistics
against the mode sums of the same Hessian (Euler-exact), the Kuramoto limit of the
linear-alignment variant, and the grouped Hessian (spvmpi.studies.relaxed_tissue) against the
column-by-column one. Each statistical check states its error bar (standard error over
independent seeds) and shows that a wrong Hessian, a wrong noise intensity or a missing mode
would be rejected."""
import math

import numpy as np
import pytest

from spvmpi.engine.params import ModelParams
from spvmpi.theory import harmonic_network as hn
from spvmpi.studies import normal_modes as study_nm
from spvmpi.theory import normal_modes as nm

pytestmark = pytest.mark.slow


def test_network_at_J0_reproduces_the_mode_sums(hessian16):
    H = hessian16
    lam = np.linalg.eigvalsh(H)[2:]
    csr = hn.sparse_hessian(H)
    n, Dr, dt = 16, 0.5, 0.01
    runs = [hn.caged_velocity(csr, n, seed, Dr=Dr, dt=dt, t_equil=20, t_prod=400)
            for seed in range(1, 11)]
    w2 = np.array([r["w2"] for r in runs])
    u2 = np.array([r["u2"] for r in runs])
    se_w, se_u = w2.std(ddof=1) / math.sqrt(w2.size), u2.std(ddof=1) / math.sqrt(u2.size)
    pred_w = hn.caged_speed_sum(lam, n, 1.0, Dr, 1.0, dt)
    pred_u = nm.mode_sums(lam, n, 1.0, Dr, 1.0, dt=dt)["variance_euler"]
    assert abs(w2.mean() - pred_w) < 4 * se_w
    assert abs(u2.mean() - pred_u) < 4 * se_u
    # the comparison has the power to reject: a missing (lowest) mode, a noise intensity 2 Dr,
    # or a Hessian 20 % too stiff each move a prediction by more than 8 se
    assert abs(u2.mean() - nm.mode_sums(lam[1:], n, 1.0, Dr, 1.0, dt=dt)["variance_euler"]) > 8 * se_u
    assert abs(w2.mean() - hn.caged_speed_sum(lam, n, 1.0, 2 * Dr, 1.0, dt)) > 8 * se_w
    assert abs(u2.mean() - nm.mode_sums(1.2 * lam, n, 1.0, Dr, 1.0, dt=dt)["variance_euler"]) > 8 * se_u


def _uniform_stiff_network(n, s):
    """H = s (1 - translation projector): every non-translation mode at lambda = s."""
    P = np.zeros((2 * n, 2 * n))
    for c in (0, 1):
        e = np.zeros(2 * n)
        e[c::2] = 1 / math.sqrt(n)
        P += np.outer(e, e)
    return s * (np.eye(2 * n) - P)


def test_linear_alignment_in_the_rigid_limit_is_kuramoto():
    # Kuramoto below K_c = 2 Dr: N <r^2> = 1/(1 - K/K_c) (Gaussian linear response, +O(1/N));
    # at K = Dr the exact large-N value is 2 (independent polarities: 1)
    n, Dr, s, dt = 32, 0.5, 50.0, 0.005
    csr = hn.sparse_hessian(_uniform_stiff_network(n, s))
    vals = []
    for seed in range(1, 9):
        r = hn.run(csr, n, Dr, seed, Dr=Dr, dt=dt, t_equil=20, t_prod=300, sample_dt=1.0,
                   alignment="linear")
        vals.append(n * np.mean(r["polar"] ** 2))
    vals = np.array(vals)
    se = vals.std(ddof=1) / math.sqrt(vals.size)
    # finite-N and caged-noise corrections: O(1/N) relative, O(sigma_w^2) with sigma_w^2 ~ Dr/s
    tol = 4 * se + 2.0 * (2.0 / n + Dr / s)
    assert abs(vals.mean() - 2.0) < tol
    assert abs(vals.mean() - 1.0) > tol  # no alignment would be rejected
    assert abs(vals.mean() - 1 / (1 - 0.25)) > tol  # nor a noise 2 Dr (K/K_c = 1/4)


def test_grouped_hessian_equals_column_by_column():
    from spvmpi.studies import relaxed_tissue as rt
    t = rt.relaxed(196, 3.1, 2)
    p = ModelParams(p0=3.1)
    H, acc = rt.local_hessian(t, p)
    H0, _ = study_nm.hessian(t, p)
    assert acc["force_evaluations"] < 4 * 196  # fewer than one pair per coordinate
    assert np.linalg.norm(H - H0) / np.linalg.norm(H0) < 1e-9
    # too short a reach mixes the responses of cells displaced together: caught
    Hs, accs = rt.local_hessian(t, p, reach=2.5)
    assert np.linalg.norm(Hs - H0) / np.linalg.norm(H0) > 1e-3 and accs["asymmetry"] > 1e-4


def test_chains_of_one_call_are_independent_kuramoto_chains():
    # run_chains advances chains at different J together: at J = 0 every chain must keep
    # N <r^2> = 1 (independent rotors), at K = Dr = K_c/2 the Kuramoto value 2 (as above); a
    # chain reading another chain's coupling or displacements would break one of the two
    n, Dr, s, dt = 32, 0.5, 50.0, 0.005
    csr = hn.sparse_hessian(_uniform_stiff_network(n, s))
    r = hn.run_chains(csr, n, [0.0, Dr] * 5, 5, Dr=Dr, dt=dt, t_equil=20, t_prod=300,
                      sample_dt=1.0, alignment="linear")
    val = n * np.mean(r["polar"] ** 2, axis=0)
    tol_model = 2.0 * (2.0 / n + Dr / s)
    for chains, exact, wrong in ((val[0::2], 1.0, 2.0), (val[1::2], 2.0, 1.0)):
        se = chains.std(ddof=1) / math.sqrt(chains.size)
        assert abs(chains.mean() - exact) < 4 * se + tol_model, (chains, exact)
        assert abs(chains.mean() - wrong) > 4 * se + tol_model
    with pytest.raises(ValueError, match="Js"):
        hn.run_chains(csr, n, [], 1)
