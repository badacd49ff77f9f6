"""Frame schedules: construction and pairing by lag on hand-made schedules."""

import numpy as np
import pytest

from spvmpi.analysis.schedule import frame_schedule, log_lags, pair_frames_by_lag


def test_log_lags_hand():
    # the runner's lags: n = ceil(2 log10 150) + 1 = 6 points 150**(k/5), k = 0..5
    # -> 1, 2.72, 7.42, 20.2, 55.1, 150 -> rounded 1, 3, 7, 20, 55, 150
    assert log_lags(150, 2).tolist() == [1, 3, 7, 20, 55, 150]
    # a whole number of decades: 10**(k/2) -> 1, 3.16, 10, 31.6, 100
    assert log_lags(100, 2).tolist() == [1, 3, 10, 32, 100]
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


#: (production steps, origin_every, max_lag, per_decade, linear every or None): the demo's
#: table, the paper jobs' shapes and small hand cases
RUNNER_SHAPES = [(65536, 16384, 32768, 8, None), (20000, 2000, 2000, 5, None), (4000, 1000, 1000, 4, None),
                 (120, 50, 150, 2, None), (1000, 100, 100, 4, 30), (7, 3, 5, 3, 2)]


@pytest.mark.parametrize("shape", RUNNER_SHAPES)
def test_analysis_schedule_is_the_runners(shape):
    """frame_schedule gives exactly the frames a task of a job with that [frames] table stores."""
    from spvmpi.ensemble import jobspec

    prod, origin_every, max_lag, per_decade, every = shape
    frames = {"origin_every": origin_every, "max_lag": max_lag, "per_decade": per_decade}
    if every:
        frames["every"] = every
    spec = jobspec.parse({"n_cells": [16], "p0": 3.8, "J": 1.0, "seed": 1, "production_steps": prod,
                          "series_every": 1, "output": "x", "observables": ["msd"], "frames": frames})
    runner = jobspec.expand(spec)[0].frame_steps
    assert frame_schedule(prod, origin_every, max_lag, per_decade, linear_every=every).tolist() == list(runner)


@pytest.mark.parametrize("shape", RUNNER_SHAPES[1:4])
def test_synthetic_task_files_hold_the_runners_frames(tmp_path, shape):
    """The synthetic writer's task files hold the frames the runner's would (default and given)."""
    from spvmpi.analysis.load import open_run
    from spvmpi.analysis.synthetic import write_synthetic_run
    from spvmpi.ensemble import jobspec
    from spvmpi.ensemble.fields import FrameSchedule

    prod, origin_every, max_lag, per_decade, _ = shape
    want = jobspec.frame_steps(FrameSchedule(origin_every=origin_every, max_lag=max_lag,
                                             per_decade=per_decade), prod)
    default = shape == (20000, 2000, 2000, 5, None)  # the writer's default schedule
    write_synthetic_run(tmp_path, p0s=(3.6,), Js=(0.0,), n_cells=16, replicas=1, n_series=50,
                        frame_steps=None if default else frame_schedule(prod, origin_every, max_lag, per_decade))
    run = open_run(tmp_path)
    import h5py

    with h5py.File(run.task_paths[0], "r") as h:
        assert h["frames/step"][()].tolist() == list(want)
