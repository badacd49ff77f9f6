"""Overlap Q (lattice and particle definitions) and chi_4 on hand-made configurations."""

import numpy as np
import pytest

from spvmpi.analysis.motion import chi4, overlap, overlap_pairs

DT = 0.01


def two_frames(r0, d):
    r0 = np.asarray(r0, float)
    return np.stack([r0, r0 + np.asarray(d, float)]), np.array([0, 10])


def test_frozen_tissue_q_is_one():
    rng = np.random.default_rng(0)
    r0 = rng.uniform(0, 10, (100, 2))
    pos = np.stack([r0] * 5)
    st = np.arange(5) * 7
    for method in ("lattice", "particle"):
        q = overlap(pos, st, DT, 0.66, box=10.0, method=method)
        assert np.all(q.value == 1.0)
    # a rigid translation is removed by the CM frame (flocks do not decorrelate Q) ...
    pos_t, st2 = two_frames(r0, np.tile([3.3, -1.2], (100, 1)))
    assert overlap(pos_t, st2, DT, 0.66, box=10.0).value[0] == 1.0
    # ... and counts fully without it (every cell moved 3.5 > delta)
    assert overlap(pos_t, st2, DT, 0.66, box=10.0, method="particle", cm_frame=False).value[0] == 0.0


def test_known_displacements_hand():
    # 8 cells at the centres of distinct sites (delta = 0.5, centre offset 0.25): cells 0-3 move
    # by +-0.15 (= 0.3 delta, stay in their site), cells 4-7 by +-0.3 (= 0.6 delta, leave).
    # The signs balance so the CM does not move. Lattice Q = 4/8; particle Q with cutoff 0.5:
    # every |dr| < 0.5 -> 1; with cutoff 0.2: 4/8.
    delta = 0.5
    sites = np.array([[2 * k, 3] for k in range(8)], float)
    r0 = (sites + 0.5) * delta
    dx = np.array([0.15, 0.15, -0.15, -0.15, 0.3, 0.3, -0.3, -0.3])
    pos, st = two_frames(r0, np.stack([dx, np.zeros(8)], 1))
    assert overlap(pos, st, DT, delta, box=10.0).value[0] == 0.5
    assert overlap(pos, st, DT, 0.5, method="particle").value[0] == 1.0
    assert overlap(pos, st, DT, 0.2, method="particle").value[0] == 0.5


def test_lattice_counts_sites_not_cells():
    # A and B share site (0, 0) of side 0.5; C sits alone at the centre of site (4, 4).
    # A stays, B moves +0.4 (leaves), C moves -0.4 (leaves): CM fixed. The shared site still
    # holds one of its t0 cells -> scores 1; C's site scores 0. Lattice Q = 1/2, while the
    # particle overlap with cutoff 0.3 is 1/3.
    r0 = [[0.1, 0.1], [0.3, 0.3], [2.25, 2.25]]
    d = [[0.0, 0.0], [0.4, 0.0], [-0.4, 0.0]]
    pos, st = two_frames(r0, d)
    assert overlap(pos, st, DT, 0.5, box=5.0).value[0] == 0.5
    assert overlap(pos, st, DT, 0.3, method="particle").value[0] == pytest.approx(1 / 3)


def test_lattice_overlap_statistical():
    # One cell per site (delta = 1, 100 x 100 sites) at a uniform random offset; half move +eps,
    # half -eps along x (CM fixed). A cell stays in its site with probability 1 - eps/delta
    # = 0.7; binomial sd sqrt(0.21/1e4) = 0.0046; tolerance 4 sd.
    rng = np.random.default_rng(3)
    g = np.stack(np.meshgrid(np.arange(100), np.arange(100), indexing="ij"), -1).reshape(-1, 2)
    r0 = g + rng.uniform(0, 1, g.shape)
    s = np.where(np.arange(g.shape[0]) % 2 == 0, 1.0, -1.0)
    pos, st = two_frames(r0, np.stack([0.3 * s, np.zeros_like(s)], 1))
    q = overlap(pos, st, DT, 1.0, box=100.0).value[0]
    assert abs(q - 0.7) < 4 * np.sqrt(0.21 / 1e4)


def test_chi4_hand_computed():
    # Two cells on a line, 4 frames at steps 0, 1, 2, 3, particle overlap with cutoff 0.5,
    # no CM correction. x_A = 0, 0, 1, 1 ; x_B = 5, 5, 5, 6.
    # lag 1: pairs (0,1): both still -> Q = 1; (1,2): A moved -> 1/2; (2,3): B moved -> 1/2.
    #        <Q> = 2/3, <Q^2> = (1 + 1/4 + 1/4)/3 = 1/2, chi4 = 2 (1/2 - 4/9) = 1/9.
    # lag 2: (0,2): A moved -> 1/2; (1,3): both moved -> 0. <Q> = 1/4, <Q^2> = 1/8,
    #        chi4 = 2 (1/8 - 1/16) = 1/8.
    # lag 3: the single pair (0,3): both moved -> Q = 0; one value -> chi4 = 0.
    xa, xb = [0, 0, 1, 1], [5, 5, 5, 6]
    pos = np.zeros((4, 2, 2))
    pos[:, 0, 0], pos[:, 1, 0] = xa, xb
    st = np.arange(4)
    pairs, q = overlap_pairs(pos, st, 0.5, method="particle", cm_frame=False)
    assert [list(v) for v in q] == [[1.0, 0.5, 0.5], [0.5, 0.0], [0.0]]
    c = chi4(q, pairs, n_cells=2, dt=1.0)
    assert c.value == pytest.approx([1 / 9, 1 / 8, 0.0])
    assert c.lag_steps.tolist() == [1, 2, 3]
    assert np.isfinite(c.sem[0]) and np.isnan(c.sem[2])


def test_overlap_bad_method():
    with pytest.raises(ValueError):
        overlap(np.zeros((2, 3, 2)), np.array([0, 1]), DT, 0.5, method="nope")
    with pytest.raises(ValueError):
        overlap(np.zeros((2, 3, 2)), np.array([0, 1]), DT, 0.5, method="lattice")
