"""The schedule model: largest cost first, each task to the rank free first (pure)."""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from spvmpi.ensemble.jobspec import Task

__all__ = ["order_tasks", "plan_schedule", "plan_groups", "shard_count", "shard_of", "parse_shard"]


def order_tasks(tasks: Sequence[Task]) -> list[Task]:
    """Largest cost first; ties keep grid order (the sort is stable)."""
    return sorted(tasks, key=lambda t: -t.cost)


def plan_schedule(costs: Sequence[float], n_ranks: int) -> dict[str, Any]:
    """Simulate the dynamic queue: each task, in the given order, goes to the rank free first.

    Returns ``{"makespan", "loads" (per rank), "assignment" (rank of each task), "ideal"}`` in
    the units of ``costs`` (cell-steps, or seconds for a cost/rate).
    """
    free = np.zeros(n_ranks)
    assignment = []
    for c in costs:
        r = int(np.argmin(free))  # lowest rank wins ties, like the first Fetch_and_op
        free[r] += c
        assignment.append(r)
    return {"makespan": float(free.max()) if n_ranks else 0.0, "loads": free.tolist(),
            "assignment": assignment, "ideal": float(sum(costs)) / max(n_ranks, 1)}


def plan_groups(groups: Sequence[tuple[float, int]], n_ranks: int) -> dict[str, Any]:
    """:func:`plan_schedule` of ``count`` tasks of each ``cost``, in the given order, without a
    list of the tasks: the same loads (exactly for integer costs, to rounding for others; a heap
    of the ranks' free times, lowest rank first on ties, and whole rounds at once where every
    rank takes one task in turn), so that a dry run prices 10^6 tasks in a fraction of a second."""
    import heapq

    heap = [(0.0, r) for r in range(n_ranks)]
    top = 0.0  # the largest free time
    for cost, count in groups:
        count = int(count)
        while count > 0:
            if count >= n_ranks and top - heap[0][0] < cost:
                # every rank is free before the first one given a task again: whole rounds, one
                # task to each rank in (free time, rank) order, which the shift keeps
                m = count // n_ranks
                heap = [(t + m * cost, r) for t, r in heap]
                top += m * cost
                count -= m * n_ranks
                continue
            t, r = heapq.heappop(heap)
            heapq.heappush(heap, (t + cost, r))
            top = max(top, t + cost)
            count -= 1
    loads = [0.0] * n_ranks
    for t, r in heap:
        loads[r] = t
    total = float(sum(c * k for c, k in groups))
    return {"makespan": max(loads) if n_ranks else 0.0, "loads": loads, "ideal": total / max(n_ranks, 1)}


def shard_count(start: int, count: int, shard: tuple[int, int] | None) -> int:
    """How many of the positions ``start .. start + count - 1`` of the cost order shard ``(i,
    n)`` takes (:func:`shard_of`: every n-th from the i-th); all without a shard."""
    if shard is None:
        return count
    i, n = shard
    upto = lambda m: (m - i + n - 1) // n if m > i else 0  # noqa: E731 - positions < m that are = i mod n
    return upto(start + count) - upto(start)


def shard_of(tasks: Sequence[Task], shard: tuple[int, int] | None) -> list[Task]:
    """Shard ``(i, n)``'s share of a job's tasks: every n-th task, from the i-th, of the whole
    job's tasks in cost order (:func:`order_tasks`; ties in grid order), so the n shares are
    disjoint, cover the job and hold similar costs; a share depends on the job's task list only,
    never on which tasks are finished. None: all tasks."""
    if shard is None:
        return list(tasks)
    i, n = shard
    return [t for k, t in enumerate(order_tasks(tasks)) if k % n == i]


def parse_shard(text: str) -> tuple[int, int]:
    """``"i/n"`` -> (i, n) with 0 <= i < n; ValueError naming the allowed form otherwise."""
    parts = str(text).split("/")
    try:
        i, n = (int(p) for p in parts) if len(parts) == 2 else (-1, 0)
    except ValueError:
        i, n = -1, 0
    if not 0 <= i < n:
        raise ValueError(f"must be i/n with integers 0 <= i < n (e.g. 0/4), got {text!r}")
    return i, n
