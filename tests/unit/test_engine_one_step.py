"""One step of each scheme against its update formula, written out from the public state.

This pins down the time discretisation the paper states: phi_i is the direction of the
velocity v_i = v0 n_i + mu F_i of the *same* step as the position update (not the previous
step's), the J term carries dt, and the noise is sqrt(2 Dr dt) times standard normals."""
import copy

import numpy as np
import pytest

import spvmpi
from spvmpi.engine.schemes import SCHEMES

P = spvmpi.ModelParams(p0=3.8, J=3.0, v0=0.9, Dr=0.0, mu=1.1)
DT = 0.01


def _liquid():
    t = spvmpi.Tissue.random(64, seed=13)
    t.advance(spvmpi.ModelParams(p0=3.8, v0=0.0, Dr=0.0), 200, dt=1e-3)
    t.advance(P, 200, dt=DT, seed=1)
    return t


def _copy(t):
    return spvmpi.Tissue.from_state(copy.deepcopy(t.state()))


def _one(t, p, scheme, rng=None):
    c = _copy(t)
    c.advance(p, 1, dt=DT, scheme=scheme, rng=rng if rng is not None else np.random.default_rng(0))
    assert c.counters["split_steps"] == t.counters["split_steps"], "set-up: no split step wanted"
    return c


def _sin_mis(theta, v):
    return np.sin(theta - np.arctan2(v[:, 1], v[:, 0]))


def test_euler_step():
    t = _liquid()
    v = t.velocities(P)
    new = _one(t, P, "euler")
    assert np.allclose(new.unwrapped_positions, t.unwrapped_positions + DT * v, rtol=0, atol=1e-13)
    expected = t.theta - P.J * DT * _sin_mis(t.theta, v)
    assert np.allclose(new.theta, expected, rtol=0, atol=1e-13)


def test_exact_align_step():
    t = _liquid()
    v = t.velocities(P)
    new = _one(t, P, "exact_align")
    assert np.allclose(new.unwrapped_positions, t.unwrapped_positions + DT * v, rtol=0, atol=1e-13)
    phi = np.arctan2(v[:, 1], v[:, 0])
    psi = np.angle(np.exp(1j * (t.theta - phi)))
    psi_new = 2 * np.arctan(np.tan(psi / 2) * np.exp(-P.J * DT))
    assert np.allclose(new.theta, t.theta + (psi_new - psi), rtol=0, atol=1e-12)


def test_heun_step():
    """Predictor: the Euler step (x*, theta*); corrector: x' = x + dt/2 (v(x, theta) +
    v(x*, theta*)), theta' = theta - J dt/2 (sin(theta - phi) + sin(theta* - phi*))."""
    t = _liquid()
    v = t.velocities(P)
    pred = _one(t, P, "euler")
    v2 = pred.velocities(P)
    new = _one(t, P, "heun")
    x_exp = t.unwrapped_positions + 0.5 * DT * (v + v2)
    th_exp = t.theta - 0.5 * P.J * DT * (_sin_mis(t.theta, v) + _sin_mis(pred.theta, v2))
    assert np.allclose(new.unwrapped_positions, x_exp, rtol=0, atol=1e-13)
    assert np.allclose(new.theta, th_exp, rtol=0, atol=1e-13)


@pytest.mark.parametrize("scheme", list(SCHEMES))  # every registered scheme
def test_noise_increments_are_sqrt_2_Dr_dt_normals(scheme):
    """J = 0, Dr = 0.7: theta' - theta are sqrt(2 Dr dt) times the generator's next N standard
    normals (the engine may hand them to its cells in its own order, so the multisets are
    compared), and the generator has advanced by exactly N normals."""
    t = _liquid()
    p = spvmpi.ModelParams(p0=3.8, J=0.0, v0=0.9, Dr=0.7, mu=1.1)
    new = _one(t, p, scheme, rng=np.random.default_rng(5))
    g = np.random.default_rng(5)
    z = np.sqrt(2 * p.Dr * DT) * g.standard_normal(t.n_cells)
    assert np.allclose(np.sort(new.theta - t.theta), np.sort(z), rtol=0, atol=1e-14)
    # positions moved with the start-of-step polarity (noise enters theta only)
    if scheme != "heun":
        v = t.velocities(p)
        assert np.allclose(new.unwrapped_positions, t.unwrapped_positions + DT * v, rtol=0, atol=1e-13)
    g2 = np.random.default_rng(5)
    new2 = _copy(t)
    new2.advance(p, 1, dt=DT, scheme=scheme, rng=g2)
    assert g2.bit_generator.state == g.bit_generator.state, "the step must draw exactly N normals"


def test_sincos_matches_the_library_within_two_ulp():
    """kinematics.sincos (one argument reduction, Taylor polynomials) against numpy's sin and
    cos: exact quadrant points, small and large angles, and the fallback beyond 1e5."""
    from spvmpi.engine.kinematics import sincos

    rng = np.random.default_rng(11)
    th = np.concatenate([np.arange(-40, 41) * np.pi / 4, rng.uniform(-7, 7, 20000),
                         rng.uniform(-1e5, 1e5, 20000), [0.0, -0.0, 1e-300, 3e5, -7e8]])
    out = np.array([sincos(v) for v in th])
    for got, want in ((out[:, 0], np.sin(th)), (out[:, 1], np.cos(th))):
        ulp = np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))
        big = np.abs(want) > 1e-3  # near a zero the reduction's absolute error 1e-16 rules
        assert np.all(np.abs(got - want)[big] <= 2 * ulp[big])
        assert np.all(np.abs(got - want) <= 2.5e-16 * np.maximum(1.0, np.abs(th) / 1e5))
    assert np.all(out[:, 0] ** 2 + out[:, 1] ** 2 == pytest.approx(1.0, abs=1e-15))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_diverged_velocity_is_detected_before_the_move(bad):
    """The largest squared displacement of a step must not be finite when one velocity is
    nan or infinite wherever it sits among finite ones (nan fails every comparison)."""
    from spvmpi.engine.kinematics import step_displacements

    for where in range(5):
        x = np.zeros((5, 2))
        v = np.ones((5, 2))
        v[where, where % 2] = bad
        assert not np.isfinite(step_displacements(x, v, 0.01, np.empty_like(x), np.empty_like(x)))
