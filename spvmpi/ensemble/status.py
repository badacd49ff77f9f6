"""``spvmpi status``: the state of a run folder, from its first second on, and ``--verify``.

Rows come from, in order of authority: the status files of finished tasks, the last
summary.json, and the job's task list in job.json (written before anything else), so that a run
killed before its first summary still shows its tasks. Malformed rows and a garbage summary
are skipped with a note, never a traceback.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from spvmpi.ensemble import integrity, jobspec, taskfile
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError, Task
from spvmpi.ensemble.runfolder import folder_job, held_tasks
from spvmpi.ensemble.summary import pending_row, row_status, unfinished_status

__all__ = ["rows", "verify", "job_of"]


def job_of(run_dir: Path) -> JobSpec | None:
    """The job in ``run_dir/job.json`` (its latest grid), or None when absent or unreadable."""
    return folder_job(run_dir)


def _summary(run_dir: Path) -> tuple[dict, list[dict], str]:
    try:
        summ = taskfile.read_summary(run_dir)
    except (OSError, ValueError, UnicodeDecodeError):
        return {}, [], "summary.json unreadable"
    if summ is None:
        return {}, [], ""
    if not isinstance(summ, dict) or not isinstance(summ.get("tasks"), list):
        return {}, [], "summary.json malformed"
    info = i if isinstance(i := summ.get("info"), dict) else {}
    good = [r for r in summ["tasks"] if isinstance(r, dict) and isinstance(r.get("task_id"), str)]
    return info, good, "" if len(good) == len(summ["tasks"]) else "malformed summary rows skipped"


def rows(run_dir: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(info, one row per task) of a run folder; raises JobSpecError when it is not one."""
    spec = job_of(run_dir)
    info, summ_rows, note = _summary(run_dir)
    if spec is None and not summ_rows:
        raise JobSpecError("run_dir", f"{run_dir} is not an spvmpi run folder (no readable job.json "
                                      "or summary.json)")
    by_id: dict[str, dict[str, Any]] = {r["task_id"]: r for r in summ_rows}
    tasks = {t.task_id: t for t in held_tasks(run_dir) or []} if spec is not None else {}
    if spec is not None:
        info = {**info, "name": spec.name}
        base = {r["task_id"]: r for r in summ_rows}
        by_id = {t.task_id: _summary_row(run_dir, base.get(t.task_id), t) for t in tasks.values()}
    for tid, r in taskfile.read_rows(run_dir).items():  # rows newer than the last summary
        if tid in by_id and (row_status(r, tasks[tid]) if tid in tasks else r.get("status")) in ("done", "failed"):
            by_id[tid] = r
    if note:
        info = {**info, "note": note}
    return info, list(by_id.values())


def _summary_row(run_dir: Path, row: dict[str, Any] | None, task: Task) -> dict[str, Any]:
    """A task's row of the last summary, unless it no longer holds (a done row of a shorter
    production, or a done row whose task file is now shorter than the folder's job: an
    extension under way or killed); then the task's pending or interrupted row."""
    if row is not None and row_status(row, task) is not None and not (row.get("status") == "done" and _file_short(run_dir, task)):
        return row
    return pending_row(task, unfinished_status(run_dir, task))


def _file_short(run_dir: Path, task: Task) -> bool:
    try:
        made = taskfile.read_attrs(taskfile.task_path(run_dir, task.task_id)).get("production_steps")
    except OSError:
        return True
    return made != task.production_steps


def verify(run_dir: Path) -> list[str]:
    """One line per problem found in the task files and checkpoints of ``run_dir`` (empty:
    none): every task file in the folder, also those outside the latest job's grid, is checked
    by the one reader (:func:`spvmpi.ensemble.reader.check_folder`; files of a shorter
    production, still to be extended, and failed tasks are not problems)."""
    from spvmpi.ensemble.reader import check_folder

    spec = job_of(run_dir)
    if spec is None:
        raise JobSpecError("run_dir", f"{run_dir} has no readable job.json (format "
                                      f"{jobspec.FOLDER_FORMAT}): nothing to verify against")
    h = jobspec.spec_hash(spec)
    out = [f"{run_dir / 'tasks' / name}: {why}" for name, why, kind in check_folder(run_dir).left_out
           if kind == "bad"]
    for t in held_tasks(run_dir) or []:
        ck = taskfile.checkpoint_path(run_dir, t.task_id)
        _, notes = taskfile.load_checkpoint(ck, lambda c, t=t: integrity.checkpoint_problem(c, t, h))  # type: ignore[misc]
        if notes and not (ck.exists() or ck.with_name(ck.name + ".prev").exists()):
            continue  # removed while being read: the running job finished or moved it on
        out.extend(f"{ck.parent / n}" for n in notes)
    return out
