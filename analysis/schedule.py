"""Frame schedules: build them, and pair frames by lag for multi-origin averages.

A frame schedule is a sorted array of integer production steps at which the engine stores
unwrapped positions and angles (docs/ARCHITECTURE.md, ``frame_steps``); it is built by the
runner's own rule, :func:`spvmpi.ensemble.frames.frame_steps`. Time of step ``s`` is
``s * dt`` in units of 1/(mu K_A A0). Two-time quantities (MSD, MSD_theta, MSS_nn, Q, alpha_2,
chi_4) are averaged over every pair (origin, origin + lag) present in the schedule, so a schedule
made of linearly spaced origins, each followed by log-spaced lags, gives many time origins per lag
at short lags and still reaches long lags.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spvmpi.ensemble import frames as _frames
from spvmpi.ensemble.fields import FrameSchedule

__all__ = ["frame_schedule", "log_lags", "LagPairs", "pair_frames_by_lag", "thin_pairs",
           "select_log_lags"]


def log_lags(max_lag: int, per_decade: int) -> np.ndarray:
    """Distinct integer lags 1 <= l <= max_lag, log-spaced with at least ``per_decade`` per
    decade, starting at 1 and ending at ``max_lag``: the lags the runner stores after each time
    origin (:func:`spvmpi.ensemble.frames.log_lags`, the one definition), as int64."""
    max_lag = int(max_lag)
    per_decade = int(per_decade)
    if max_lag < 1:
        raise ValueError(f"max_lag must be >= 1, got {max_lag}")
    if per_decade < 1:
        raise ValueError(f"per_decade must be >= 1, got {per_decade}")
    return np.array(_frames.log_lags(max_lag, per_decade), dtype=np.int64)


def frame_schedule(total_steps: int, origin_every: int, max_lag: int, per_decade: int,
                   linear_every: int | None = None) -> np.ndarray:
    """The frame schedule a task of the runner stores (sorted unique int64 production steps in
    [0, total_steps]): :func:`spvmpi.ensemble.frames.frame_steps` of the job table
    ``[frames] origin_every, max_lag, per_decade, every = linear_every``, as an array.

    Frames are stored at:

    * every time origin ``o = 0, origin_every, 2*origin_every, ... <= total_steps``;
    * ``o + l`` for each origin and each lag ``l`` of :func:`log_lags(max_lag, per_decade)`,
      whenever ``o + l <= total_steps``;
    * if ``linear_every`` is given, every multiple of ``linear_every`` (a linear movie, e.g. for
      displacement maps or long-time MSD from linearly spaced origins).

    Parameters are integer step counts (time = step * dt). The number of frames is about
    ``(total_steps/origin_every) * len(log_lags) + total_steps/linear_every``; choose
    ``origin_every >= max_lag`` to keep it small, since lags longer than ``origin_every`` are
    still paired across origins by :func:`pair_frames_by_lag`.
    """
    total_steps = int(total_steps)
    origin_every = int(origin_every)
    if total_steps < 0:
        raise ValueError(f"total_steps must be >= 0, got {total_steps}")
    if origin_every < 1:
        raise ValueError(f"origin_every must be >= 1, got {origin_every}")
    log_lags(max_lag, per_decade)  # the bounds, with their messages
    if linear_every is not None and int(linear_every) < 1:
        raise ValueError(f"linear_every must be >= 1, got {linear_every}")
    sched = FrameSchedule(every=int(linear_every or 0), origin_every=origin_every,
                          max_lag=int(max_lag), per_decade=int(per_decade))
    return np.array(_frames.frame_steps(sched, total_steps), dtype=np.int64)


@dataclass(frozen=True)
class LagPairs:
    """Frame pairs grouped by lag.

    Attributes
    ----------
    lags : int64 (n_lags,)
        Lags in steps, increasing, all > 0.
    first, second : list of int64 arrays
        ``first[k][m]`` and ``second[k][m]`` are frame *indices* (into the schedule) with
        ``steps[second] - steps[first] == lags[k]``.
    """

    lags: np.ndarray
    first: list
    second: list

    def __len__(self) -> int:
        return len(self.lags)

    def n_pairs(self) -> np.ndarray:
        """Number of (origin, origin + lag) pairs for each lag."""
        return np.array([len(a) for a in self.first], dtype=np.int64)

    def items(self):
        """Iterate over (lag, first_indices, second_indices)."""
        return zip(self.lags, self.first, self.second)


def pair_frames_by_lag(steps, lags=None, origins=None, max_lag=None, min_pairs: int = 1) -> LagPairs:
    """Find every pair of frames (i, j) with steps[j] - steps[i] = lag, for each lag.

    Parameters
    ----------
    steps : int array (n_f,)
        Frame steps, strictly increasing (a schedule from :func:`frame_schedule` or any other).
    lags : int array, optional
        Lags (steps) to look for. Default: every lag realised from the first frame,
        ``steps[1:] - steps[0]``; for a schedule from :func:`frame_schedule` this is the
        log-spaced lags, the origin spacings and the linear spacings.
    origins : int array, optional
        Steps allowed as time origins (default: every frame).
    max_lag : int, optional
        Drop lags above this.
    min_pairs : int
        Drop lags with fewer pairs than this.

    Returns
    -------
    LagPairs
        Lags with at least ``min_pairs`` pairs, and the frame indices of each pair.
    """
    steps = np.asarray(steps)
    if steps.ndim != 1 or not np.issubdtype(steps.dtype, np.integer):
        raise TypeError("steps must be a 1-D integer array (store integer steps, not float times)")
    if steps.size > 1 and np.any(np.diff(steps) <= 0):
        raise ValueError("steps must be strictly increasing")
    steps = steps.astype(np.int64)
    if lags is None:
        lags = steps[1:] - steps[0] if steps.size else np.zeros(0, np.int64)
    lags = np.unique(np.asarray(lags, dtype=np.int64))
    lags = lags[lags > 0]
    if max_lag is not None:
        lags = lags[lags <= int(max_lag)]
    if origins is None:
        origin_idx = np.arange(steps.size)
    else:
        origin_idx = np.flatnonzero(np.isin(steps, np.asarray(origins, dtype=np.int64)))
    o_steps = steps[origin_idx]
    out_l, out_a, out_b = [], [], []
    for lag in lags:
        target = o_steps + lag
        pos = np.searchsorted(steps, target)
        pos_c = np.minimum(pos, steps.size - 1)
        ok = (pos < steps.size) & (steps[pos_c] == target)
        if ok.sum() >= max(min_pairs, 1):
            out_l.append(lag)
            out_a.append(origin_idx[ok].astype(np.int64))
            out_b.append(pos[ok].astype(np.int64))
    return LagPairs(np.array(out_l, dtype=np.int64), out_a, out_b)


def thin_pairs(pairs: LagPairs, max_pairs: int | None) -> LagPairs:
    """Keep at most ``max_pairs`` pairs per lag, evenly spaced over the available origins.

    Bounds the cost of expensive two-time observables on dense schedules; the spread of origins
    over the whole trajectory is preserved. ``None`` returns ``pairs`` unchanged.
    """
    if max_pairs is None:
        return pairs
    first, second = [], []
    for _, a, b in pairs.items():
        if len(a) > max_pairs:
            keep = np.unique(np.linspace(0, len(a) - 1, int(max_pairs)).round().astype(np.int64))
            a, b = a[keep], b[keep]
        first.append(a)
        second.append(b)
    return LagPairs(pairs.lags.copy(), first, second)


def select_log_lags(pairs: LagPairs, per_decade: int = 10) -> LagPairs:
    """Keep one lag per logarithmic bin (width 1/per_decade decades): the one with most pairs.

    Schedules made of origins plus log lags realise clusters of nearby lags around each multiple
    of the origin spacing (origin_every + l for every log lag l), each with few pairs; on a log
    time axis they add noise but no information. Ties go to the smaller lag.
    """
    if len(pairs) == 0:
        return pairs
    b = np.floor(np.log10(pairs.lags) * per_decade + 1e-9).astype(np.int64)
    n = pairs.n_pairs()
    keep = []
    for bin_id in np.unique(b):
        idx = np.flatnonzero(b == bin_id)
        keep.append(idx[np.argmax(n[idx])])   # argmax takes the first (smallest lag) on ties
    keep = np.array(sorted(keep))
    return LagPairs(pairs.lags[keep], [pairs.first[k] for k in keep],
                    [pairs.second[k] for k in keep])
