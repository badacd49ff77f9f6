"""The schedule model: largest cost first, each task to the rank free first (pure)."""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from spvmpi.ensemble.jobspec import Task

__all__ = ["order_tasks", "plan_schedule"]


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
