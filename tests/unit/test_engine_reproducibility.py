"""Reproducibility: same seed, bit-identical; a run cut in two through state()/from_state() and
a saved generator state equals the unbroken run bit for bit; zero rates change nothing else."""
import copy
import dataclasses

import numpy as np
import pytest

import spvmpi
from spvmpi.engine import schemes as _registry

SCHEMES = list(_registry.SCHEMES)  # every registered scheme (spvmpi.engine.schemes)
P = spvmpi.ModelParams(p0=3.8, J=1.0)
STEPS = 1500  # crosses the periodic re-wrap at step 1024
FRAMES = [0, 5, 699, 700, 701, 824, 1024, 1499]  # relative to the start of the run


PREP = 200  # gradient-flow steps before the runs; step counts (frames, series) are absolute
FRAMES_ABS = [PREP + f for f in FRAMES]


def _liquid(n=64, seed=3):
    t = spvmpi.Tissue.random(n, seed=seed)
    t.advance(spvmpi.ModelParams(p0=3.8, v0=0.0, Dr=0.0), PREP, dt=1e-3)
    return t


def _same_state(a, b, label):
    sa, sb = a.state(), b.state()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), f"{label}: state[{k!r}] differs"
    assert np.array_equal(a.unwrapped_positions, b.unwrapped_positions), label
    assert np.array_equal(a.theta, b.theta), label
    assert a.counters == b.counters, f"{label}: counters {a.counters} vs {b.counters}"


def _same_records(r1, r2, label):
    assert r1.keys() == r2.keys()
    for k in r1:
        assert np.array_equal(r1[k], r2[k]), f"{label}: record {k!r} differs"


@pytest.mark.parametrize("scheme", SCHEMES)
def test_same_seed_bit_identical(scheme):
    base = _liquid()
    a = spvmpi.Tissue.from_state(copy.deepcopy(base.state()))
    b = spvmpi.Tissue.from_state(copy.deepcopy(base.state()))
    kw = dict(dt=0.01, seed=12345, scheme=scheme, series_every=10, frame_steps=FRAMES_ABS)
    ra = a.advance(P, STEPS, **kw)
    rb = b.advance(P, STEPS, **kw)
    _same_state(a, b, scheme)
    _same_records(ra, rb, scheme)
    assert len(ra["series_step"]) == STEPS // 10
    assert list(ra["frame_step"]) == FRAMES_ABS
    # and a different seed gives a different run
    c = spvmpi.Tissue.from_state(copy.deepcopy(base.state()))
    c.advance(P, STEPS, **dict(kw, seed=54321))
    assert not np.array_equal(c.theta, a.theta)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("cut", [700, 1024])
def test_split_run_equals_unbroken_run(scheme, cut):
    base = _liquid()
    kw = dict(dt=0.01, scheme=scheme, series_every=10, frame_steps=FRAMES_ABS)
    whole = spvmpi.Tissue.from_state(copy.deepcopy(base.state()))
    r_whole = whole.advance(P, STEPS, rng=np.random.default_rng(99), **kw)

    first = spvmpi.Tissue.from_state(copy.deepcopy(base.state()))
    rng1 = np.random.default_rng(99)
    r1 = first.advance(P, cut, rng=rng1, **kw)
    saved_state = first.state()
    saved_rng = copy.deepcopy(rng1.bit_generator.state)
    del first, rng1
    second = spvmpi.Tissue.from_state(saved_state)
    rng2 = np.random.Generator(np.random.PCG64())
    rng2.bit_generator.state = saved_rng
    r2 = second.advance(P, STEPS - cut, rng=rng2, **kw)

    label = f"{scheme}, cut at {cut}"
    assert second.step == whole.step == PREP + STEPS
    _same_state(second, whole, label)
    for k in r_whole:
        joined = np.concatenate([r1[k], r2[k]])
        assert np.array_equal(joined, r_whole[k]), f"{label}: record {k!r} differs"


def test_from_state_does_not_alias_the_state_dict():
    """A state dict is a snapshot: advancing a tissue restored from it must not change it
    (otherwise restoring twice from one checkpoint gives two different runs)."""
    base = _liquid()
    snap = base.state()
    keep = copy.deepcopy(snap)
    t = spvmpi.Tissue.from_state(snap)
    t.advance(P, 300, dt=0.01, seed=1)
    changed = [k for k in keep if not np.array_equal(keep[k], snap[k])]
    assert not changed, f"advancing a restored tissue modified the state dict entries {changed}"


def test_restoring_twice_from_one_state_gives_the_same_run():
    base = _liquid()
    snap = base.state()
    a = spvmpi.Tissue.from_state(snap)
    a.advance(P, 300, dt=0.01, seed=1)
    b = spvmpi.Tissue.from_state(snap)
    b.advance(P, 300, dt=0.01, seed=1)
    _same_state(a, b, "two restores of one state dict")


def test_state_with_int64_topology_restores_the_same_run():
    """The topology is stored as uint32 indices and int32 shifts (spvmpi.engine.tessellation.INDEX,
    SHIFT); a state dict holding int64 arrays, as checkpoints written before that change do,
    restores to the same tissue and the same run bit for bit. Indices outside the range of
    the storage type are refused."""
    snap = _liquid().state()
    assert snap["tri"].dtype == np.uint32 and snap["sh"].dtype == np.int32
    old = {k: (v.astype(np.int64) if k in ("tri", "sh", "nbr", "opp") else v) for k, v in snap.items()}
    a = spvmpi.Tissue.from_state(snap)
    b = spvmpi.Tissue.from_state(old)
    for t in (a, b):
        t.advance(P, 300, dt=0.01, seed=1)
    _same_state(a, b, "int64 topology in the state dict")
    bad = dict(old, nbr=np.where(old["nbr"] == 0, -1, old["nbr"]))
    with pytest.raises(ValueError, match="'nbr'.*uint32"):
        spvmpi.Tissue.from_state(bad)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_zero_noise_consumes_no_random_numbers(scheme):
    t = _liquid()
    rng = np.random.default_rng(7)
    before = copy.deepcopy(rng.bit_generator.state)
    t.advance(spvmpi.ModelParams(p0=3.8, J=1.0, Dr=0.0), 300, dt=0.01, rng=rng, scheme=scheme)
    assert rng.bit_generator.state == before, "Dr = 0 drew random numbers"
    # with noise the generator does advance
    t.advance(spvmpi.ModelParams(p0=3.8, J=1.0, Dr=0.5), 1, dt=0.01, rng=rng, scheme=scheme)
    assert rng.bit_generator.state != before


@pytest.mark.parametrize("scheme", ["euler", "heun"])
def test_zero_rates_take_the_general_path(scheme):
    """J = 0 behaves as the J -> 0 limit and Dr = 0 as the Dr -> 0 limit, bit for bit: with
    J = 1e-300 the alignment increment J dt sin(.) ~ 1e-302 and with Dr = 1e-300 the noise
    sqrt(2 Dr dt) xi ~ 1e-151 are absorbed by rounding of theta ~ O(1), so the trajectories
    must coincide exactly with the zero-rate ones (only the generator state differs).
    (exact_align: see the next test.)"""
    base = _liquid()
    kw = dict(dt=0.01, scheme=scheme)
    runs = {}
    for J, Dr in [(0.0, 0.0), (1e-300, 0.0), (0.0, 1e-300)]:
        t = spvmpi.Tissue.from_state(copy.deepcopy(base.state()))
        t.advance(spvmpi.ModelParams(p0=3.8, J=J, Dr=Dr), 400, rng=np.random.default_rng(3), **kw)
        runs[(J, Dr)] = t
    ref = runs[(0.0, 0.0)]
    assert np.abs(ref.theta).min() > 1e-100  # the absorption argument needs theta != 0
    for key, t in runs.items():
        _same_state(t, ref, f"{scheme}, J={key[0]}, Dr={key[1]}")


def test_exact_align_zero_rate_limit():
    """exact_align at J -> 0 (decay e^{-J dt} = 1.0 in floating point) maps theta to
    phi + 2 atan(tan(psi/2)), which equals theta only to rounding: an O(1 ulp) kick per step
    that a liquid's chaotic dynamics then amplify, so the J = 1e-300 and J = 0 runs are not
    bit-identical over many steps. What is required: the kernel changes theta by at most a few
    ulp at decay = 1, for every misalignment including psi near +-pi, and the Dr -> 0 limit is
    exact."""
    from spvmpi.engine.kinematics import _exact_relaxation

    rng = np.random.default_rng(0)
    for theta in np.concatenate([np.linspace(-20, 20, 4001), [np.pi, -np.pi, 0.0]]):
        vx, vy = rng.normal(size=2)
        new = _exact_relaxation(theta, vx, vy, 1.0)
        assert abs(new - theta) <= 4 * np.spacing(max(abs(theta), np.pi)), (theta, new)
    base = _liquid()
    runs = []
    for Dr in (0.0, 1e-300):
        t = spvmpi.Tissue.from_state(copy.deepcopy(base.state()))
        t.advance(spvmpi.ModelParams(p0=3.8, J=1.0, Dr=Dr), 400, dt=0.01, scheme="exact_align",
                  rng=np.random.default_rng(3))
        runs.append(t)
    _same_state(runs[0], runs[1], "exact_align, Dr = 1e-300 vs 0")


def test_returned_arrays_are_copies():
    """Arrays handed to the caller (state, positions, theta, topology, geometry) are snapshots:
    writing into them must not change the tissue."""
    t = _liquid()
    ref = copy.deepcopy(t.state())
    st = t.state()
    for v in st.values():
        if isinstance(v, np.ndarray) and v.ndim > 0:
            v[...] = 0
    t.positions[:] = 0.0
    t.unwrapped_positions[:] = 0.0
    t.theta[:] = 0.0
    t.topology_positions[:] = 0.0
    topo = t.topology
    topo.tri[:] = 0
    topo.sh[:] = 0
    t.areas()[:] = 0.0
    now = t.state()
    for k in ref:
        assert np.array_equal(ref[k], now[k]), f"writing into a returned array changed state[{k!r}]"


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("cut", [8192, 8193])
def test_split_run_across_the_spatial_resort(scheme, cut):
    """The engine renumbers its cells along a space-filling curve every 8192 steps. A run from
    step 8000 to 8400, cut exactly at the re-sort step (or one after), equals the unbroken run.
    The start state is a liquid whose step counter is set to 8000 in its TissueState."""
    base = _liquid()
    st = dataclasses.replace(copy.deepcopy(base.state()), step=np.int64(8000), sorted_at=np.int64(8000))
    kw = dict(dt=0.01, scheme=scheme, series_every=10, frame_steps=[8100, 8191, 8192, 8193, 8399])
    whole = spvmpi.Tissue.from_state(copy.deepcopy(st))
    rw = whole.advance(P, 400, rng=np.random.default_rng(4), **kw)
    a = spvmpi.Tissue.from_state(copy.deepcopy(st))
    g = np.random.default_rng(4)
    r1 = a.advance(P, cut - 8000, rng=g, **kw)
    b = spvmpi.Tissue.from_state(copy.deepcopy(a.state()))
    r2 = b.advance(P, 8400 - cut, rng=g, **kw)
    _same_state(b, whole, f"{scheme}, cut at {cut}")
    for k in rw:
        assert np.array_equal(np.concatenate([r1[k], r2[k]]), rw[k]), f"{scheme}: record {k!r}"
