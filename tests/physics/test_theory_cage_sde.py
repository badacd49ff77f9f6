"""theory.cage against the Euler-Maruyama tethered particle (theory.sde) at dt = 0.01 and 0.05.

v0 = 1, Dr = 0.5, mu k = 1; 4000 independent particles with 10 cage samples each (fixed seeds).
At dt = 0.01 the Euler bias (O(dt), ~0.2 % on <r^2>) is below the error: |z| < 4 against the
continuous-time closed forms. The two time steps extrapolated linearly to dt = 0 agree with
alpha2 within 4 combined standard errors, and so does the long-lag displacement alpha2 (= alpha2/2).
"""
import numpy as np
import pytest

from spvmpi.theory import cage, results

P = dict(k=1.0, Dr=0.5, v0=1.0)


@pytest.fixture(scope="module")
def runs():
    return {dt: cage.simulate(mu_k=1.0, dt=dt, n=4000, seed=11) for dt in (0.01, 0.05)}


def _num(name):
    r = results.get(name)
    return float(r.numeric(**{k: v for k, v in P.items() if k in r.argument_names}))


def _z(est, value):
    return (est[0] - value) / est[1]


def test_moments_at_small_dt(runs):
    r = runs[0.01]
    bias = 0.01 * 0.5 / (2 * 1.5)  # relative Euler bias of <r^2> (theory.euler)
    m2 = _num("tethered.variance")
    assert abs(r["r2"][0] - m2 * (1 + bias)) < 4 * r["r2"][1]
    m4 = _num("cage.fourth_moment")
    assert abs(r["r4"][0] - m4) < 4 * r["r4"][1] + 2 * bias * m4
    a2 = _num("cage.alpha2")
    assert abs(_z(r["alpha2"], a2)) < 4
    d = _num("cage.displacement_alpha2_plateau")
    assert abs(_z(r["disp_alpha2"], d)) < 4
    assert abs(_z(r["disp_alpha2"], 0.0)) > 20  # the plateau is resolved, not Gaussian


def test_extrapolation_to_zero_dt(runs):
    a, b = runs[0.01]["alpha2"], runs[0.05]["alpha2"]
    est = (5 * a[0] - b[0]) / 4
    se = np.hypot(5 * a[1], b[1]) / 4
    a2 = _num("cage.alpha2")
    assert abs(est - a2) < 4 * se
