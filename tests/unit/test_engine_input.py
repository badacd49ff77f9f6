"""Bad input is refused with a ValueError that names the problem; good input is honoured."""
import numpy as np
import pytest

import spvmpi


def _pts(n=16, seed=0, L=4.0):
    return np.random.default_rng(seed).uniform(0.0, L, (n, 2)), L


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_positions(bad):
    x, L = _pts()
    x[3, 1] = bad
    with pytest.raises(ValueError, match="finite"):
        spvmpi.Tissue(x, L)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nonfinite_theta(bad):
    x, L = _pts()
    th = np.zeros(len(x))
    th[5] = bad
    with pytest.raises(ValueError, match="theta"):
        spvmpi.Tissue(x, L, theta=th)


def test_coincident_centres():
    x, L = _pts()
    x[7] = x[2]
    with pytest.raises(ValueError, match="coincident"):
        spvmpi.Tissue(x, L)


def test_coincident_through_the_periodic_boundary():
    """x = 0 and x = L are the same point."""
    x, L = _pts()
    x[4] = [0.0, 1.25]
    x[9] = [L, 1.25]
    with pytest.raises(ValueError, match="coincident"):
        spvmpi.Tissue(x, L)


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_too_few_cells(n):
    x = np.random.default_rng(1).uniform(0, 2.0, (n, 2))
    with pytest.raises(ValueError, match="too few"):
        spvmpi.Tissue(x, 2.0)
    with pytest.raises(ValueError, match="too few"):
        spvmpi.Tissue.random(n, seed=1)


@pytest.mark.parametrize("L", [0.0, -4.0, np.nan, np.inf])
def test_bad_box(L):
    x, _ = _pts()
    with pytest.raises(ValueError, match="box_size"):
        spvmpi.Tissue(x, L)


@pytest.mark.parametrize("shape", [(16, 3), (16,), (2, 16), (16, 2, 1)])
def test_wrong_position_shape(shape):
    x = np.random.default_rng(2).uniform(0, 4.0, shape)
    with pytest.raises(ValueError, match="shape"):
        spvmpi.Tissue(x, 4.0)


@pytest.mark.parametrize("shape", [(15,), (16, 1), (17,)])
def test_wrong_theta_shape(shape):
    x, L = _pts()
    with pytest.raises(ValueError, match="theta"):
        spvmpi.Tissue(x, L, theta=np.zeros(shape))


@pytest.mark.parametrize("dt", [0.0, -0.01, np.nan, np.inf])
def test_bad_dt(dt):
    t = spvmpi.Tissue.random(16, seed=3)
    before = t.state()
    with pytest.raises(ValueError, match="dt"):
        t.advance(spvmpi.ModelParams(p0=3.8), 10, dt=dt)
    after = t.state()
    assert all(np.array_equal(before[k], after[k]) for k in before), "refused call changed the state"


@pytest.mark.parametrize("name", ["KA", "KP"])
def test_negative_stiffness_refused_zero_allowed(name):
    with pytest.raises(ValueError, match=name):
        spvmpi.ModelParams(p0=3.8, **{name: -1.0})
    p = spvmpi.ModelParams(p0=3.8, **{name: 0.0})  # free-particle limit is allowed
    t = spvmpi.Tissue.random(16, seed=4)
    t.advance(spvmpi.ModelParams(p0=3.8, v0=0.0, Dr=0.0), 50, dt=1e-3)
    t.advance(p, 10, dt=0.01, seed=1)
    assert np.all(np.isfinite(t.positions))


@pytest.mark.parametrize("field,value", [("p0", 0.0), ("p0", -3.8), ("A0", 0.0), ("mu", 0.0),
                                         ("J", -1.0), ("Dr", -0.5), ("v0", -1.0),
                                         ("J", np.nan), ("KA", np.inf)])
def test_bad_model_params(field, value):
    kw = dict(p0=3.8)
    kw[field] = value
    with pytest.raises(ValueError, match=field):
        spvmpi.ModelParams(**kw)


def test_bad_advance_arguments():
    t = spvmpi.Tissue.random(16, seed=5)
    p = spvmpi.ModelParams(p0=3.8)
    with pytest.raises(ValueError, match="scheme"):
        t.advance(p, 1, scheme="rk4")
    with pytest.raises(ValueError, match="steps"):
        t.advance(p, -1)
    with pytest.raises(ValueError, match="series"):
        t.advance(p, 1, series_every=1, series=("nonsense",))


def test_positions_inside_kept_bit_identical_outside_wrapped():
    L = 5.0
    rng = np.random.default_rng(6)
    x = rng.uniform(0.0, L, (25, 2))
    x[0] = [0.0, 0.0]  # on the lower edges: inside
    x[1] = [np.nextafter(L, 0), 1.0]  # just below L: inside
    inside = np.ones(len(x), dtype=bool)
    shifted = x.copy()
    moved = [2, 3, 4, 5]
    shifted[2] += [L, 0.0]
    shifted[3] += [-L, 2 * L]
    shifted[4] += [3 * L, -7 * L]
    shifted[5, 0] = x[5, 0] - L  # the same point, one box to the left
    inside[moved] = False
    t = spvmpi.Tissue(shifted, L, theta=np.zeros(len(x)))
    pos = t.positions
    assert np.array_equal(pos[inside], x[inside]), "positions inside the box must be kept bit for bit"
    assert np.all((pos >= 0) & (pos < L))
    assert np.allclose(pos[moved], x[moved], rtol=0, atol=1e-12)
    # the tessellation is the one of the wrapped points
    ref = spvmpi.Tissue(x, L, theta=np.zeros(len(x)))
    assert np.allclose(t.areas(), ref.areas(), rtol=0, atol=1e-12)
    # the caller's array is not modified
    assert shifted[2, 0] == x[2, 0] + L


def test_position_exactly_at_L_wraps_to_zero():
    L = 4.0
    x, _ = _pts(L=L)
    x[0] = [L, 1.5]
    t = spvmpi.Tissue(x, L, theta=np.zeros(len(x)))
    assert t.positions[0, 0] == 0.0 and t.positions[0, 1] == 1.5


@pytest.mark.parametrize("bad_rng", [np.random.RandomState(1), "abc", 7])
def test_rng_must_be_a_numpy_generator(bad_rng):
    """``rng`` is documented as a numpy.random.Generator; anything else must be refused with
    a ValueError naming ``rng`` (not a Numba typing error from inside the step loop)."""
    t = spvmpi.Tissue.random(16, seed=3)
    with pytest.raises(ValueError, match="rng"):
        t.advance(spvmpi.ModelParams(p0=3.8), 1, rng=bad_rng)


@pytest.mark.parametrize("frames", [[5, 3], [2, 2, 7]])
def test_frame_steps_must_be_sorted_and_distinct(frames):
    """Unsorted or repeated frame steps are refused up front (they were silently sorted)."""
    t = spvmpi.Tissue.random(16, seed=3)
    with pytest.raises(ValueError, match="frame_steps must be sorted and distinct"):
        t.advance(spvmpi.ModelParams(p0=3.8), 10, frame_steps=frames)
    assert t.step == 0  # nothing was integrated


def test_repr_names_size_box_step_and_counters():
    t = spvmpi.Tissue.random(16, seed=3)
    t.advance(spvmpi.ModelParams(p0=3.8), 3, seed=1)
    r = repr(t)
    assert r.startswith("Tissue(n_cells=16, box_size=4, step=3, density=1,")
    for k in t.counters:
        assert f"{k}={t.counters[k]}" in r
