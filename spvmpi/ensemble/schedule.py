"""The schedule model: largest cost first, each task to the rank free first (pure)."""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from spvmpi.ensemble.jobspec import Task

__all__ = ["order_tasks", "plan_schedule", "shard_of", "parse_shard"]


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
