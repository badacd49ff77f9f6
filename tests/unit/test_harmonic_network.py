"""The harmonic-network model (theory.harmonic_network): the Euler-exact per-mode caged speed
against an independent discrete Lyapunov solution, and the Binder cumulant's two limits. The
statistical checks (network vs mode sums, Kuramoto limit) and the grouped Hessian are in
tests/physics/test_harmonic_network_physics.py."""
import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from spvmpi.theory import harmonic_network as hn


def test_euler_mode_speed_is_the_discrete_lyapunov_solution():
    # state (a, N): a' = c a + dt v0 N, N' = rho N + noise with <N^2> = 1/2 (same second moments
    # as one Cartesian polarity component of the Euler scheme); w = v0 N - g a
    v0, Dr, dt = 1.3, 0.7, 0.02
    for g in (0.3, 5.0, 40.0):
        c, rho = 1 - g * dt, math.exp(-Dr * dt)
        A = np.array([[c, dt * v0], [0.0, rho]])
        Q = np.diag([0.0, 0.5 * (1 - rho**2)])
        S = solve_discrete_lyapunov(A, Q)
        b = np.array([-g, v0])
        assert hn.mode_speed_euler(g, v0, Dr, dt) == pytest.approx(b @ S @ b, rel=1e-10)
    # continuous-time limit: half the tethered mean-square speed
    assert hn.mode_speed_euler(2.0, v0, Dr, 1e-7) == pytest.approx(v0**2 * Dr / (2 * (Dr + 2.0)),
                                                                    rel=1e-5)


def test_binder_limits():
    rng = np.random.default_rng(1)
    gauss = np.hypot(*rng.normal(size=(2, 200_000)))  # modulus of a 2D Gaussian vector: U = 0
    assert abs(hn.binder(gauss)) < 0.02
    assert hn.binder(np.full(100, 0.7)) == pytest.approx(1.0)
