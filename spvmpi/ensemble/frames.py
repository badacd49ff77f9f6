"""The frame schedule: the production steps at which a task stores frames (pure).

A :class:`~spvmpi.ensemble.fields.FrameSchedule` (the job's ``[frames]`` table) and the
production length give the sorted distinct production steps 0..production_steps with a frame;
the time of step s is ``s * dt`` (time 1/(μ K_A A0)).
"""
from __future__ import annotations

import math

import numpy as np

from spvmpi.ensemble.fields import FrameSchedule

__all__ = ["frame_steps"]


def frame_steps(sched: FrameSchedule, production_steps: int) -> tuple[int, ...]:
    """Sorted distinct production steps (0..production_steps) at which frames are stored."""
    if not sched.enabled:
        return ()
    steps: set[int] = set()
    if sched.every > 0:
        steps.update(range(0, production_steps + 1, sched.every))
    if sched.max_lag > 0:
        n = int(math.ceil(math.log10(sched.max_lag) * sched.per_decade)) + 1 if sched.max_lag > 1 else 1
        lags = {0} | {int(round(x)) for x in np.logspace(0, math.log10(sched.max_lag), n)}
        origins = range(0, production_steps + 1, sched.origin_every) if sched.origin_every else (0,)
        for o in origins:
            steps.update(o + lag for lag in lags if o + lag <= production_steps)
    return tuple(sorted(steps))
