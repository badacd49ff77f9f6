"""Frame schedules: construction and pairing by lag on hand-made schedules."""

import numpy as np
import pytest

from spvmpi.analysis.schedule import frame_schedule, log_lags, pair_frames_by_lag


def test_log_lags_hand():
    # 10**(k/2) for k = 0..4 -> 1, 3.16, 10, 31.6, 100 -> rounded 1, 3, 10, 32, 100; plus max_lag 150
    assert log_lags(150, 2).tolist() == [1, 3, 10, 32, 100, 150]
    assert log_lags(1, 5).tolist() == [1]
    with pytest.raises(ValueError):
        log_lags(0, 3)


def test_frame_schedule_hand():
    # origins 0, 10, 20; lags 1, 3, 10 (max_lag 10, 2 per decade -> 1, 3, 10)
    s = frame_schedule(20, 10, 10, 2)
    assert s.dtype == np.int64
    assert s.tolist() == [0, 1, 3, 10, 11, 13, 20]
    s2 = frame_schedule(20, 10, 10, 2, linear_every=4)
    assert s2.tolist() == [0, 1, 3, 4, 8, 10, 11, 12, 13, 16, 20]


def test_pairing_hand_made():
    steps = np.array([0, 1, 3, 10, 11, 13, 20])
    p = pair_frames_by_lag(steps)
    # lags realised from frame 0: 1, 3, 10, 11, 13, 20
    assert p.lags.tolist() == [1, 3, 10, 11, 13, 20]
    got = {int(lag): sorted(zip(steps[a].tolist(), steps[b].tolist())) for lag, a, b in p.items()}
    assert got[1] == [(0, 1), (10, 11)]
    assert got[3] == [(0, 3), (10, 13)]
    assert got[10] == [(0, 10), (1, 11), (3, 13), (10, 20)]
    assert got[11] == [(0, 11)]
    assert got[20] == [(0, 20)]
    assert p.n_pairs().tolist() == [2, 2, 4, 1, 1, 1]  # lag 13: only 0->13


def test_pairing_options():
    steps = np.array([0, 1, 3, 10, 11, 13, 20])
    p = pair_frames_by_lag(steps, lags=[2, 10, 7], origins=[0, 10], min_pairs=2)
    # lag 2: 1->3, 11->13 but origins restricted to {0, 10}: none; lag 7: 3->10, 13->20 not origins
    assert p.lags.tolist() == [10]
    assert steps[p.first[0]].tolist() == [0, 10]
    assert steps[p.second[0]].tolist() == [10, 20]
    assert pair_frames_by_lag(steps, max_lag=3).lags.tolist() == [1, 3]


def test_pairing_rejects_float_and_unsorted():
    with pytest.raises(TypeError):
        pair_frames_by_lag(np.array([0.0, 0.1]))
    with pytest.raises(ValueError):
        pair_frames_by_lag(np.array([0, 5, 3]))


def test_schedule_pairs_every_origin():
    s = frame_schedule(1000, 100, 100, 4)
    p = pair_frames_by_lag(s, max_lag=100)
    # each log lag <= 100 is realised from each of the 11 origins except those running past 1000
    for lag, a, b in p.items():
        assert np.all(s[b] - s[a] == lag)
        assert len(a) >= 10


def test_thin_pairs():
    from spvmpi.analysis.schedule import thin_pairs

    steps = np.arange(0, 101)
    p = pair_frames_by_lag(steps, lags=[1, 50])
    t = thin_pairs(p, 5)
    assert t.n_pairs().tolist() == [5, 5]
    # evenly spread: first and last origins are kept
    assert steps[t.first[0]].tolist() == [0, 25, 50, 74, 99]
    assert np.all(steps[t.second[1]] - steps[t.first[1]] == 50)
    assert thin_pairs(p, None) is p


def test_select_log_lags():
    from spvmpi.analysis.schedule import select_log_lags

    # origins every 100 with lags 1, 3, 10, 32, 100 -> realised lags cluster at 100 + {1,3,10,32}
    s = frame_schedule(1000, 100, 100, 2)
    p = pair_frames_by_lag(s)
    q = select_log_lags(p, per_decade=2)
    # bins of half a decade: [1,3.16) [3.16,10) [10,31.6) [31.6,100) [100,316) [316,1000) {1000}
    assert q.lags.tolist() == [1, 10, 32, 100, 400, 1000]
    n = dict(zip(p.lags.tolist(), p.n_pairs().tolist()))
    # in [100, 316) lag 100 has the most pairs (every origin and every origin+l frame)
    assert n[100] == max(v for k, v in n.items() if 100 <= k < 316)
    # lag 3 (bin [1, 3.16)) has as many pairs as lag 1: the tie goes to the smaller lag
    assert n[1] == n[3]
