"""What advance() records: the series and frames describe the state at the start of the step
they are labelled with (docs/ARCHITECTURE.md), and velocities are v0 n + mu F."""
import copy

import numpy as np
import pytest

import spvmpi
from spvmpi.engine.schemes import SCHEMES

P = spvmpi.ModelParams(p0=3.8, J=1.0, v0=0.8, mu=1.3)


def _liquid():
    t = spvmpi.Tissue.random(64, seed=31)
    t.advance(spvmpi.ModelParams(p0=3.8, v0=0.0, Dr=0.0), 200, dt=1e-3)
    t.advance(P, 300, dt=0.01, seed=1)
    return t


def test_velocities_are_propulsion_plus_mobility_times_force():
    t = _liquid()
    n = np.stack([np.cos(t.theta), np.sin(t.theta)], axis=1)
    v = t.velocities(P)
    assert np.allclose(v, P.v0 * n + P.mu * t.forces(P), rtol=0, atol=1e-12)


@pytest.mark.parametrize("scheme", list(SCHEMES))  # every registered scheme
def test_series_and_frames_describe_the_labelled_step(scheme):
    t = _liquid()
    snaps = []
    probe = spvmpi.Tissue.from_state(copy.deepcopy(t.state()))
    s0 = probe.step
    g = np.random.default_rng(9)
    for _ in range(6):
        v = probe.velocities(P)
        sp = np.hypot(v[:, 0], v[:, 1])
        snaps.append(dict(
            step=probe.step,
            phi=np.hypot(*(v / sp[:, None]).sum(axis=0)) / probe.n_cells,
            q=np.mean(probe.perimeters() / np.sqrt(probe.areas())),
            energy=probe.energy(P),
            speed=sp.mean(),
            speed_sq=np.mean(sp ** 2),
            polarisation=np.hypot(np.cos(probe.theta).sum(), np.sin(probe.theta).sum()) / probe.n_cells,
            v_cm=np.hypot(*v.mean(axis=0)),
            pos=probe.unwrapped_positions,
            theta=probe.theta,
        ))
        probe.advance(P, 1, dt=0.01, rng=g, scheme=scheme)
    # one call over the same six steps, with a generator in the same initial state
    r = t.advance(P, 6, dt=0.01, rng=np.random.default_rng(9), scheme=scheme, series_every=1,
                  frame_steps=[s0 + k for k in range(6)])
    assert r["series_step"].tolist() == [sn["step"] for sn in snaps]
    assert r["frame_step"].tolist() == [sn["step"] for sn in snaps]
    for k, snap in enumerate(snaps):
        for key in ("phi", "q", "energy", "speed", "speed_sq", "polarisation"):
            assert r[key][k] == pytest.approx(snap[key], rel=1e-12, abs=1e-12), f"step {snap['step']}: {key}"
        # the forces of Eq. 1 sum to zero, so P = |v_cm| / v0 (Eq. 2)
        assert r["polarisation"][k] == pytest.approx(snap["v_cm"] / P.v0, rel=1e-9)
        assert np.array_equal(r["frame_positions"][k], snap["pos"])
        assert np.array_equal(r["frame_theta"][k], snap["theta"])


def test_series_schedule_uses_absolute_steps():
    t = _liquid()
    s0 = t.step  # 500
    r = t.advance(P, 95, dt=0.01, seed=2, series_every=7, series=("q",))
    expected = [s for s in range(s0, s0 + 95) if s % 7 == 0]
    assert r["series_step"].tolist() == expected
    assert set(r) >= {"series_step", "q"} and "energy" not in r
    r2 = t.advance(P, 10, dt=0.01, seed=3, frame_steps=[0, s0 + 95, s0 + 99, s0 + 105])
    assert r2["frame_step"].tolist() == [s0 + 95, s0 + 99]
    assert r2["frame_positions"].shape == (2, t.n_cells, 2)


def test_theta_is_never_wrapped():
    """theta is an unwrapped angle: strong noise carries it far beyond +-pi, continuously."""
    t = spvmpi.Tissue.random(64, seed=4)
    p = spvmpi.ModelParams(p0=3.8, J=0.0, v0=0.0, Dr=50.0, KA=0.0, KP=0.0)
    r = t.advance(p, 200, dt=0.01, seed=5, frame_steps=range(200))
    th = r["frame_theta"]
    assert np.abs(t.theta).max() > 2 * np.pi
    assert np.abs(np.diff(th, axis=0)).max() < 5.0  # steps of sqrt(2 Dr dt) = 1, never 2 pi jumps


def test_zero_steps_changes_nothing():
    t = _liquid()
    before = t.state()
    r = t.advance(P, 0, dt=0.01, seed=1, series_every=1, frame_steps=[t.step])
    after = t.state()
    assert all(np.array_equal(before[k], after[k]) for k in before)
    assert len(r["series_step"]) == 0 and len(r["frame_step"]) == 0


@pytest.mark.parametrize("extra", ["speed_sq", "polarisation"])
def test_a_series_column_is_computed_only_when_requested_and_changes_no_other(extra):
    """speed_sq, polarisation (or any column) recorded or not: the other series, frames and
    state are bit-identical, and a series left out is not returned."""
    runs = []
    for series in (("phi", "q", "energy", "speed"), ("phi", "q", "energy", "speed", extra)):
        t = _liquid()
        r = t.advance(P, 40, dt=0.01, rng=np.random.default_rng(3), series_every=3, series=series,
                      frame_steps=[t.step + 5])
        runs.append((t, r))
    (a, ra), (b, rb) = runs
    assert extra not in ra and extra in rb
    for k in ra:
        assert np.array_equal(ra[k], rb[k]), k
    assert np.array_equal(a.unwrapped_positions, b.unwrapped_positions)
    assert np.array_equal(a.theta, b.theta)
