"""The run summary: the status rows of all tasks merged into summary.json and summary.csv.

Rows are written by the rank that ran a task (``status/<task_id>.json``); rank 0 merges them
every ~30 s and at the end. A malformed row (not a JSON object, no status) is ignored: the task
then counts from its task file or checkpoint, like a task without a row.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Sequence

from spvmpi.ensemble import jobspec, taskfile
from spvmpi.ensemble.jobspec import JobSpec, Task

__all__ = ["build_summary", "pending_row", "unfinished_status", "STATES"]

STATES = ("done", "failed", "pending", "interrupted")


def pending_row(task: Task, status: str) -> dict[str, Any]:
    """The row of a task without a finished file: ``pending`` or ``interrupted``."""
    return {"task_id": task.task_id, "status": status, "n_cells": task.n_cells, **task.params,
            "replica": task.replica, "cost": task.cost}


def unfinished_status(run_dir: Path, task: Task) -> str:
    ck = taskfile.checkpoint_path(run_dir, task.task_id)
    return "interrupted" if ck.exists() or ck.with_name(ck.name + ".prev").exists() else "pending"


def _final_row(run_dir: Path, task: Task, row: dict[str, Any] | None) -> tuple[str | None, dict | None]:
    """Status from the task file (authoritative); a missing or stale row is rebuilt from it."""
    path = taskfile.task_path(run_dir, task.task_id)
    st = taskfile.task_status(path)
    if st in ("done", "failed") and (row is None or row.get("status") != st):
        # killed between the task file and its row: rebuild the row from the file
        from spvmpi.ensemble.simulate import row_from_file

        row = row_from_file(task, path)
        taskfile.write_row(run_dir, row)
    return st, row


def build_summary(spec: JobSpec, tasks: Sequence[Task], run_dir: Path, final: bool,
                  rows: dict[str, dict[str, Any]] | None = None) -> dict[str, int]:
    """Merge the status rows into summary.json/csv; returns counts of :data:`STATES`.

    ``final``: take each status from the task files (authoritative) rather than the rows.
    """
    rows = taskfile.read_rows(run_dir) if rows is None else rows
    out, counts = [], dict.fromkeys(STATES, 0)
    for t in tasks:
        row = rows.get(t.task_id)
        st = row.get("status") if row else None
        if final:
            st, row = _final_row(run_dir, t, row)
        if st not in ("done", "failed"):
            st = unfinished_status(run_dir, t)
            row = pending_row(t, st)
        counts[st] += 1
        out.append(dict(row, status=st))
    info = {"name": spec.name, "spec_hash": jobspec.spec_hash(spec), "n_tasks": len(tasks),
            "updated": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **counts}
    taskfile.write_summary(run_dir, out, info)
    return counts
