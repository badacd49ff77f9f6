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
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError
from spvmpi.ensemble.runfolder import finished_file_problem, folder_job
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
    tasks = {t.task_id: t for t in jobspec.expand(spec)} if spec is not None else {}
    if spec is not None:
        info = {**info, "name": spec.name}
        base = {r["task_id"]: r for r in summ_rows}
        by_id = {t.task_id: base.get(t.task_id) or pending_row(t, unfinished_status(run_dir, t))
                 for t in tasks.values()}
    for tid, r in taskfile.read_rows(run_dir).items():  # rows newer than the last summary
        if tid in by_id and (row_status(r, tasks[tid]) if tid in tasks else r.get("status")) in ("done", "failed"):
            by_id[tid] = r
    if note:
        info = {**info, "note": note}
    return info, list(by_id.values())


def verify(run_dir: Path) -> list[str]:
    """One line per problem found in the task files and checkpoints of ``run_dir`` (empty: none)."""
    spec = job_of(run_dir)
    if spec is None:
        raise JobSpecError("run_dir", f"{run_dir} has no readable job.json (format "
                                      f"{jobspec.FOLDER_FORMAT}): nothing to verify against")
    h = jobspec.spec_hash(spec)
    out = []
    for t in jobspec.expand(spec):
        path = taskfile.task_path(run_dir, t.task_id)
        if path.exists():
            problem = finished_file_problem(path, t, h)
            if problem:
                out.append(f"{path}: {problem}")
        ck = taskfile.checkpoint_path(run_dir, t.task_id)
        _, notes = taskfile.load_checkpoint(ck, lambda c, t=t: integrity.checkpoint_problem(c, t, h))  # type: ignore[misc]
        out.extend(f"{ck.parent / n}" for n in notes)
    return out
