"""The run summary: the status rows of all tasks merged into summary.json and summary.csv.

Rows are written by the rank that ran a task (``status/<task_id>.json``); rank 0 merges them
every ~30 s and at the end. Runs of several shards of one job (``--shard i/n``) write it in
turn, under an advisory lock (``RUN_DIR/.flock-summary``, ``flock``), each from every task file it
sees: each shard writes its final summary after its own task files, so the last one to write
sees all of them. A malformed row (not a JSON object, no status) is ignored: the task
then counts from its task file or checkpoint, like a task without a row.
"""
from __future__ import annotations

import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator
from typing import Any, Sequence

from spvmpi.ensemble import jobspec, taskfile
from spvmpi.ensemble.jobspec import JobSpec, Task

__all__ = ["build_summary", "pending_row", "unfinished_status", "row_status", "STATES"]

STATES = ("done", "failed", "pending", "interrupted")


def pending_row(task: Task, status: str) -> dict[str, Any]:
    """The row of a task without a finished file: ``pending`` or ``interrupted``."""
    return {"task_id": task.task_id, "status": status, "n_cells": task.n_cells, **task.params,
            "replica": task.replica, "cost": task.cost}


def unfinished_status(run_dir: Path, task: Task) -> str:
    ck = taskfile.checkpoint_path(run_dir, task.task_id)
    return "interrupted" if ck.exists() or ck.with_name(ck.name + ".prev").exists() else "pending"


def row_status(row: dict[str, Any] | None, task: Task) -> str | None:
    """A status row's status for ``task``; None for no row, and for a done row of a shorter
    production (the task is to be extended: pending until then)."""
    if not row:
        return None
    st = row.get("status")
    made = row.get("production_steps", task.production_steps)
    return None if st == "done" and isinstance(made, int) and made < task.production_steps else st


def _final_row(run_dir: Path, task: Task, row: dict[str, Any] | None) -> tuple[str | None, dict | None]:
    """Status from the task file (authoritative); a missing or stale row is rebuilt from it."""
    path = taskfile.task_path(run_dir, task.task_id)
    st = taskfile.task_status(path)
    if st == "done" and taskfile.read_attrs(path).get("production_steps") != task.production_steps:
        return None, None  # a shorter production: to be extended
    if st in ("done", "failed") and (row is None or row.get("status") != st):
        # killed between the task file and its row: rebuild the row from the file
        from spvmpi.ensemble.simulate import row_from_file

        row = row_from_file(task, path)
        taskfile.write_row(run_dir, row)
    return st, row


@contextmanager
def _summary_lock(run_dir: Path) -> Iterator[None]:
    """One summary writer at a time (an flock; where the file system has none, no lock)."""
    try:
        import fcntl

        fh = open(run_dir / ".flock-summary", "a")
    except (ImportError, OSError):
        yield
        return
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX)
        except OSError:
            pass
        yield


def build_summary(spec: JobSpec, tasks: Sequence[Task], run_dir: Path, final: bool,
                  rows: dict[str, dict[str, Any]] | None = None,
                  count: set[str] | None = None) -> dict[str, int]:
    """Merge the status rows into summary.json/csv; returns counts of :data:`STATES` (of the
    tasks whose ids are in ``count``, default all: a shard counts its own).

    ``final``: take each status from the task files (authoritative) rather than the rows.
    """
    with _summary_lock(Path(run_dir)):
        return _build_summary(spec, tasks, Path(run_dir), final, rows, count)


def _build_summary(spec: JobSpec, tasks: Sequence[Task], run_dir: Path, final: bool,
                   rows: dict[str, dict[str, Any]] | None, count: set[str] | None) -> dict[str, int]:
    rows = taskfile.read_rows(run_dir) if rows is None else rows
    out, counts, mine = [], dict.fromkeys(STATES, 0), dict.fromkeys(STATES, 0)
    for t in tasks:
        row = rows.get(t.task_id)
        st = row_status(row, t)
        if final:
            st, row = _final_row(run_dir, t, row)
        if st not in ("done", "failed"):
            st = unfinished_status(run_dir, t)
            row = pending_row(t, st)
        assert row is not None  # a done or failed task has its row, any other its pending row
        counts[st] += 1
        if count is None or t.task_id in count:
            mine[st] += 1
        out.append(dict(row, status=st))
    info = {"name": spec.name, "spec_hash": jobspec.spec_hash(spec), "n_tasks": len(tasks),
            "updated": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **counts}
    taskfile.write_summary(run_dir, out, info)
    return mine
