"""The neighbour-relative melting criterion and D_self's checks (analysis.melting) on synthetic
frames with known answers."""

import math

import numpy as np
import pytest

from spvmpi.analysis import melting
from spvmpi.analysis.motion import d_self, msd
from spvmpi.analysis.schedule import frame_schedule, pair_frames_by_lag
from spvmpi.analysis.structure import mss_nn
from spvmpi.analysis.synthetic import brownian_frames, domain_frames

DT = 0.01
STEPS = frame_schedule(20000, 500, 10000, 5)
D0 = 1.0  # D_self and D_nn below are in units of this D0


def _curves(pos, box):
    pairs = pair_frames_by_lag(STEPS, max_lag=10000)
    return msd(pos, STEPS, DT, pairs=pairs), mss_nn(pos, STEPS, DT, box, pairs=pairs)


def test_rigid_translation_of_a_lattice_is_not_melting():
    # the whole lattice random-walks (D_block = 0.5): the lab-frame D_self is D_block/D0 = 0.5,
    # but no neighbour moves away: D_nn = 0 (to the jitter's noise)
    rng = np.random.default_rng(1)
    pos = domain_frames(12, STEPS, DT, 0.5, 0.05, rng, rigid=True)
    lab = d_self(msd(pos, STEPS, DT, pairs=pair_frames_by_lag(STEPS, max_lag=10000), cm_frame=False), D0)
    _, mss = _curves(pos, 12.0)
    nn = melting.neighbour_diffusion(mss, D0)
    assert lab["d_self"] > 0.1
    assert abs(nn["d_nn"]) < 1e-4 < lab["d_self"] / 1000


def test_a_sliding_polar_domain_has_cm_frame_d_self_but_little_d_nn():
    # half the lattice slides against the other half with the CM at rest: every cell has a
    # CM-frame D_self = (D_block/4)/D0 = 0.25 > 1e-3 ("liquid" by D_self), yet only the pairs
    # straddling the two interfaces separate: D_nn is several times smaller
    rng = np.random.default_rng(2)
    pos = domain_frames(16, STEPS, DT, 1.0, 0.05, rng)
    m, mss = _curves(pos, 16.0)
    ds = d_self(m, D0)["d_self"]
    nn = melting.neighbour_diffusion(mss, D0)["d_nn"]
    assert ds == pytest.approx(0.25, rel=0.6)  # one Brownian path: known only to tens of %
    assert 0 <= nn < ds / 3


def test_independent_diffusers_have_d_nn_equal_to_d_self():
    # a gas: pairs separate as 8 D t, so D_nn = D_self = D/D0 (D = 0.05; within 3 errors)
    rng = np.random.default_rng(3)
    N, box = 100, 10.0
    pos = brownian_frames(N, STEPS, DT, 0.05, rng, box=box)
    m, mss = _curves(pos, box)
    ds = d_self(m, D0)
    nn = melting.neighbour_diffusion(mss, D0)
    assert nn["d_nn"] == pytest.approx(0.05 * (1 - 1 / N), abs=3 * nn["d_nn_err"] + 0.003)
    assert nn["d_nn"] == pytest.approx(ds["d_self"], abs=3 * math.hypot(nn["d_nn_err"], ds["d_self_err"]) + 0.003)


def test_aging_halves_see_a_diffusivity_that_changes_and_not_one_that_does_not():
    rng = np.random.default_rng(4)
    N = 200
    steady = brownian_frames(N, STEPS, DT, 0.05, rng, box=14.0)
    a = melting.aging_halves(steady, STEPS, DT, D0)
    assert abs(a["z"]) < 3
    assert a["first"][0] == pytest.approx(0.05, rel=0.3) and a["second"][0] == pytest.approx(0.05, rel=0.3)
    # the second half moves 4x faster
    late = STEPS > STEPS[-1] / 2
    inc = np.diff(steady, axis=0, prepend=steady[:1])
    inc[late] *= 2.0
    aged = np.cumsum(inc, axis=0)
    b = melting.aging_halves(aged, STEPS, DT, D0)
    assert b["z"] > 3 and b["second"][0] / b["first"][0] == pytest.approx(4.0, rel=0.3)


def test_early_window_agrees_with_the_last_decade_for_diffusion():
    rng = np.random.default_rng(5)
    pos = brownian_frames(200, STEPS, DT, 0.05, rng, box=14.0)
    m, _ = _curves(pos, 14.0)
    late, early = d_self(m, D0), melting.early_window(m, D0)
    assert early["d_self"] == pytest.approx(late["d_self"], abs=3 * math.hypot(early["d_self_err"], late["d_self_err"]) + 0.003)
    assert early["window"][1] == pytest.approx(m.t[-1] / 10, rel=0.3)
