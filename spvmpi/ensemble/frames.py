"""The frame schedule: the production steps at which a task stores frames (pure).

The one definition of the schedule: the runner stores frames at :func:`frame_steps` of a job's
``[frames]`` table (a :class:`~spvmpi.ensemble.fields.FrameSchedule`), and the analysis
(``analysis.schedule.frame_schedule``) and its synthetic task files
(``analysis.synthetic.write_synthetic_run``) use the same function, so that the analysis is
tested on files shaped like real ones. Steps are integers; the time of step s is ``s * dt``
(time 1/(μ K_A A0)).
"""
from __future__ import annotations

import math

import numpy as np

from spvmpi.ensemble.fields import FrameSchedule

__all__ = ["frame_steps", "log_lags"]


def log_lags(max_lag: int, per_decade: int) -> tuple[int, ...]:
    """Distinct integer lags 1 ... max_lag, log-spaced: ``round(x)`` for the
    ``n = ceil(log10(max_lag) · per_decade) + 1`` points x of ``logspace(0, log10(max_lag), n)``
    (evenly spaced in log from 1 to max_lag inclusive, at least ``per_decade`` per decade), in
    increasing order. ``max_lag = 1`` gives (1,)."""
    if max_lag < 1 or per_decade < 1:
        raise ValueError(f"need max_lag >= 1 and per_decade >= 1, got {max_lag}, {per_decade}")
    n = int(math.ceil(math.log10(max_lag) * per_decade)) + 1 if max_lag > 1 else 1
    return tuple(sorted({int(round(x)) for x in np.logspace(0, math.log10(max_lag), n)}))


def frame_steps(sched: FrameSchedule, production_steps: int) -> tuple[int, ...]:
    """Sorted distinct production steps (0..production_steps) at which frames are stored:
    every multiple of ``sched.every`` (if > 0), and each origin 0, origin_every, 2·origin_every,
    ... (a single origin 0 if origin_every = 0) plus each of its :func:`log_lags` (if
    ``max_lag`` > 0), as far as ``production_steps``."""
    if not sched.enabled:
        return ()
    steps: set[int] = set()
    if sched.every > 0:
        steps.update(range(0, production_steps + 1, sched.every))
    if sched.max_lag > 0:
        lags = {0, *log_lags(sched.max_lag, sched.per_decade)}
        origins = range(0, production_steps + 1, sched.origin_every) if sched.origin_every else (0,)
        for o in origins:
            steps.update(o + lag for lag in lags if o + lag <= production_steps)
    return tuple(sorted(steps))
