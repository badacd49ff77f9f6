"""Each term of the equations of motion, alone, and how it scales with the time step dt.

    dr/dt = v0 n + mu F,     dtheta/dt = -J sin(theta - phi) + eta,   phi = arg(v).

(The noise term is statistical: tests/physics/test_engine_noise.py.)
"""
import copy

import numpy as np
import pytest

import spvmpi
from spvmpi.engine.kinematics import _exact_relaxation, sin_misalignment
from spvmpi.engine import schemes as _registry

SCHEMES = list(_registry.SCHEMES)  # every registered scheme (spvmpi.engine.schemes)


def _wrap(a):
    return np.angle(np.exp(1j * a))


# -------------------------------------------------------------------------------- propulsion
@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("J", [0.0, 3.0])
def test_propulsion_alone_is_exact(scheme, J):
    """K_A = K_P = 0, D_r = 0: every cell moves in a straight line, r(t) = r(0) + v0 t n,
    whatever dt (each step adds exactly dt v0 n; dt = 0.002 runs 1500 steps, across the
    periodic re-wrap at step 1024, checking the unwrapped trajectory). With K_A = K_P = 0 there are no forces, so
    phi = theta and the alignment term must do nothing even for J > 0 (sin(theta - phi) = 0 up
    to rounding): an isolated cell cannot be aligned."""
    v0, T = 0.7, 3.0
    t0 = spvmpi.Tissue.random(64, seed=1)
    n = np.stack([np.cos(t0.theta), np.sin(t0.theta)], axis=1)
    p = spvmpi.ModelParams(p0=3.8, J=J, v0=v0, Dr=0.0, KA=0.0, KP=0.0)
    for dt in (0.02, 0.01, 0.002):
        t = spvmpi.Tissue.from_state(copy.deepcopy(t0.state()))
        t.advance(p, int(round(T / dt)), dt=dt, scheme=scheme)
        disp = t.unwrapped_positions - t0.unwrapped_positions
        err = np.abs(disp - v0 * T * n).max()
        assert err <= 1e-11, f"dt={dt}: free propulsion off by {err:.3g} (expected v0 t n exactly)"
        dth = np.abs(t.theta - t0.theta).max()
        if J == 0.0:
            assert dth == 0.0
        else:
            assert dth <= 1e-12, f"alignment rotated an isolated cell by {dth:.3g}"


# -------------------------------------------------------------------------------- alignment kernels
def _sin_mis(th, vx, vy):
    """The engine's sin(theta - phi) kernel, which takes (cos theta, sin theta, vx, vy)."""
    return sin_misalignment(np.cos(th), np.sin(th), vx, vy)


def test_sin_misalignment_kernel():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        th = rng.uniform(-30, 30)
        vx, vy = rng.normal(size=2) * 10 ** rng.uniform(-8, 3)
        expected = np.sin(th - np.arctan2(vy, vx))
        assert abs(_sin_mis(th, vx, vy) - expected) <= 1e-13
    assert _sin_mis(1.0, 0.0, 0.0) == 0.0  # no velocity, no direction, no torque


def test_exact_relaxation_kernel():
    """theta' = phi + psi' with tan(psi'/2) = tan(psi/2) * decay (psi = theta - phi in (-pi, pi]),
    the exact flow of d psi/dt = -J sin psi over one step for decay = exp(-J dt); theta is
    kept unwrapped (theta' - theta is the small change of psi). It is a semigroup: two steps
    of decay d equal one of d^2."""
    rng = np.random.default_rng(1)
    for _ in range(2000):
        th = rng.uniform(-30, 30)
        vx, vy = rng.normal(size=2)
        phi = np.arctan2(vy, vx)
        decay = np.exp(-rng.uniform(0, 5))
        new = _exact_relaxation(th, vx, vy, decay)
        psi = _wrap(th - phi)
        psi_new = psi + (new - th)
        assert abs(psi_new) <= abs(psi) + 1e-12  # relaxes, never overshoots
        assert abs(np.tan(psi_new / 2) - np.tan(psi / 2) * decay) <= 1e-9 * (1 + abs(np.tan(psi / 2)))
        two = _exact_relaxation(_exact_relaxation(th, vx, vy, decay), vx, vy, decay)
        assert abs(two - _exact_relaxation(th, vx, vy, decay * decay)) <= 1e-10
    assert _exact_relaxation(0.3, 0.0, 0.0, 0.5) == 0.3


# -------------------------------------------------------------------------------- alignment in a tissue
J_ALIGN = 2.0
T_ALIGN = 1.0


def _frozen_alignment_setup():
    """v0 = 0 and a mobility mu = 1e-10: v_i = mu F_i, so phi_i = arg F_i is set by the tissue
    forces of a random configuration, while the cells move by ~1e-10 |F| per unit time and phi
    stays fixed to ~1e-7 rad over t = 1 (checked). theta does not feed back on r (v0 = 0). The
    alignment equation then reduces, per cell, to d psi/dt = -J sin psi with fixed phi:
    tan(psi(t)/2) = tan(psi(0)/2) exp(-J t) exactly."""
    t0 = spvmpi.Tissue.random(64, seed=2)
    p = spvmpi.ModelParams(p0=3.8, J=J_ALIGN, v0=0.0, Dr=0.0, mu=1e-10)
    v = t0.velocities(p)
    phi = np.arctan2(v[:, 1], v[:, 0])
    psi0 = _wrap(t0.theta - phi)
    exact = phi + 2 * np.arctan(np.tan(psi0 / 2) * np.exp(-J_ALIGN * T_ALIGN))
    return t0, p, phi, psi0, exact


def _alignment_error(t0, p, exact, scheme, dt):
    t = spvmpi.Tissue.from_state(copy.deepcopy(t0.state()))
    t.advance(p, int(round(T_ALIGN / dt)), dt=dt, scheme=scheme)
    return np.abs(_wrap(t.theta - exact)).max(), t


def test_alignment_setup_is_frozen():
    t0, p, phi, psi0, _ = _frozen_alignment_setup()
    _, t = _alignment_error(t0, p, phi, "euler", 0.01)
    v = t.velocities(p)
    drift = np.abs(_wrap(np.arctan2(v[:, 1], v[:, 0]) - phi)).max()
    assert drift < 1e-6, f"phi drifted by {drift:.3g}"
    assert np.abs(psi0).max() > 2.0 and np.median(np.abs(psi0)) > 0.5  # large misalignments present


def test_alignment_exact_scheme_matches_solution_for_any_dt():
    t0, p, _, _, exact = _frozen_alignment_setup()
    for dt in (0.1, 0.02, 0.005):
        err, _ = _alignment_error(t0, p, exact, "exact_align", dt)
        assert err <= 1e-6, f"exact_align dt={dt}: |theta - exact| = {err:.3g}"


@pytest.mark.parametrize("scheme,order", [("euler", 1), ("heun", 2)])
def test_alignment_converges_with_its_order(scheme, order):
    """With the dt factor on the J term, halving dt while doubling the steps reaches the same
    relaxed state up to O(dt^order): the error to the exact solution must fall by 2^order
    (accepted: within 12 % of it) and be small in absolute terms. Without the factor dt (the
    bug once present in the public reference code) theta would relax J/dt times too fast and
    the error would not shrink with dt."""
    t0, p, _, _, exact = _frozen_alignment_setup()
    errs = [_alignment_error(t0, p, exact, scheme, dt)[0] for dt in (0.02, 0.01, 0.005)]
    for k in range(2):
        ratio = errs[k] / errs[k + 1]
        assert abs(ratio / 2 ** order - 1) < 0.12, f"{scheme}: errors {errs}, ratio {ratio:.3f}"
    # size: Euler's local errors dt^2 |psi''|/2 with |psi''| = J^2 |sin psi cos psi| <= J^2/2,
    # summed over T/dt steps, give dt T J^2 / 4 = 0.01 at dt = 0.01 (before the growth of
    # errors where |psi| > pi/2); ceiling 3x that. Heun: ceiling 3e-4 (measured 1e-4).
    assert errs[1] < (0.03 if order == 1 else 3e-4), f"{scheme}: errors {errs}"


def test_alignment_relaxation_rate_is_J():
    """The relaxed misalignment after t = 1 follows exp(-J t) for small-angle cells (psi < 0.1:
    sin psi = psi to 0.2 %): 0.135 for J = 2, not exp(-J t / dt)."""
    t0, p, phi, psi0, exact = _frozen_alignment_setup()
    small = np.abs(psi0) < 0.1
    assert small.sum() >= 1, "set-up: need small-angle cells"
    _, t = _alignment_error(t0, p, exact, "exact_align", 0.01)
    ratios = _wrap(t.theta - phi)[small] / psi0[small]
    assert np.allclose(ratios, np.exp(-J_ALIGN * T_ALIGN), rtol=2e-3)


# -------------------------------------------------------------------------------- tissue forces
@pytest.mark.parametrize("scheme,order", [("euler", 1), ("heun", 2)])
def test_force_term_converges_with_its_order(scheme, order):
    """v0 = 0, J = 0, D_r = 0: the gradient flow dr/dt = mu F from a partly relaxed solid
    (p0 = 3.5), integrated to t = 1 with dt = 0.02 ... 0.0025. Successive differences
    |x(dt) - x(dt/2)| must shrink by 2^order (within 15 %)."""
    t0 = spvmpi.Tissue.random(64, seed=5)
    q = spvmpi.ModelParams(p0=3.5, v0=0.0, Dr=0.0, J=0.0)
    t0.advance(q, 200, dt=1e-3)
    t0.advance(q, 300, dt=0.01)
    xs = []
    for dt in (0.02, 0.01, 0.005, 0.0025):
        t = spvmpi.Tissue.from_state(copy.deepcopy(t0.state()))
        t.advance(q, int(round(1.0 / dt)), dt=dt, scheme=scheme)
        xs.append(t.unwrapped_positions)
    d = [np.abs(xs[k] - xs[k + 1]).max() for k in range(3)]
    assert d[0] > 1e-9, "set-up: the tissue should still be moving"
    for k in range(2):
        ratio = d[k] / d[k + 1]
        assert abs(ratio / 2 ** order - 1) < 0.15, f"{scheme}: differences {d}, ratio {ratio:.3f}"


def test_propulsion_keeps_user_cell_order_across_resorts():
    """Free propulsion for 9000 steps (past the engine's periodic spatial re-sort of the cells
    at step 8192 and its re-wraps): cell i of every user-facing array, and of every frame, is
    still the user's cell i, r_i(t) = r_i(0) + v0 t n_i."""
    v0, dt, steps = 0.9, 0.001, 9000
    t = spvmpi.Tissue.random(64, seed=8)
    x0, th0 = t.unwrapped_positions, t.theta
    n = np.stack([np.cos(th0), np.sin(th0)], axis=1)
    p = spvmpi.ModelParams(p0=3.8, J=0.0, v0=v0, Dr=0.0, KA=0.0, KP=0.0)
    frames = [100, 8191, 8192, 8193, 8999]
    r = t.advance(p, steps, dt=dt, frame_steps=frames)
    for k, s in enumerate(frames):
        err = np.abs(r["frame_positions"][k] - (x0 + v0 * s * dt * n)).max()
        assert err <= 1e-10, f"frame at step {s}: off by {err:.3g}"
        assert np.array_equal(r["frame_theta"][k], th0)
    assert np.abs(t.unwrapped_positions - (x0 + v0 * steps * dt * n)).max() <= 1e-10
    assert np.array_equal(t.theta, th0)
    L = t.box_size
    assert np.abs(t.positions - np.mod(x0 + v0 * steps * dt * n, L)).max() <= 1e-10
