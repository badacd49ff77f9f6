"""The run folder on rank 0: is it ours, create it, which tasks are left.

Nothing here runs a task; :mod:`spvmpi.ensemble.taskfile` reads and writes the files.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Sequence

from spvmpi.ensemble import integrity, jobspec, taskfile
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError, Task
from spvmpi.ensemble.lock import LOCK_NAME
from spvmpi.ensemble.schedule import order_tasks

__all__ = ["check_output", "folder_job", "prepare", "pending_tasks",
           "finished_file_problem", "finished_file", "to_extend", "reject", "job_record", "SUBFOLDERS"]

SUBFOLDERS = ("tasks", "checkpoints", "status")


def _leftovers_only(run_dir: Path) -> bool:
    """True when the folder holds nothing but what a run killed before its first job.json
    leaves, or what a shard starting at the same moment has made so far: the whole-job or a
    shard lock, temporary files and empty standard subfolders."""
    for p in run_dir.iterdir():
        if p.name == LOCK_NAME or p.name.startswith(LOCK_NAME + ".shard-") \
                or (p.name.startswith(".") and ".tmp" in p.name):
            continue
        if p.name in SUBFOLDERS and p.is_dir() and not any(p.iterdir()):
            continue
        return False
    return True


def check_output(spec: JobSpec, run_dir: Path) -> None:
    """Refuse an output folder that holds another job (or unrelated files). Writes nothing.

    A folder of the same job settings (:func:`jobspec.settings`) is accepted whatever its grid:
    a job with more p0/J/N values or replicas extends it, and its finished tasks are reused.
    """
    have = taskfile.read_job_json(run_dir)
    if have is None:
        if run_dir.exists() and (not run_dir.is_dir() or not _leftovers_only(run_dir)):
            raise JobSpecError("output", f"{run_dir} exists and is not an spvmpi run folder (no job.json)")
        return
    if have.get("format") == "unreadable":
        raise JobSpecError("output", f"{run_dir / 'job.json'} is unreadable or not an spvmpi job record; "
                           "choose another output folder")
    if have.get("format") != jobspec.FOLDER_FORMAT:
        raise JobSpecError("output", f"{run_dir} was written by an older spvmpi (run-folder format "
                           f"{have.get('format', 1)}), whose task files this version (format "
                           f"{jobspec.FOLDER_FORMAT}: spec hash without production_steps and frames, "
                           "final states kept for extension) cannot check; run into a new folder")
    if have.get("spec_hash") != jobspec.spec_hash(spec):
        theirs = s if isinstance(s := have.get("settings"), dict) else {}
        diff = jobspec.settings_diff(theirs, jobspec.settings(spec)) or ["unreadable settings"]
        raise JobSpecError("output", f"{run_dir} holds a different job (differs in: {', '.join(diff)}); "
                           "choose another output folder")
    old = folder_job(run_dir, have)
    problem = jobspec.growth_problem(old, spec) if old is not None else None
    if problem is not None:
        raise problem


def folder_job(run_dir: Path, have: dict | None = None) -> JobSpec | None:
    """The job recorded in ``run_dir/job.json`` (its latest grid and production), or None."""
    have = taskfile.read_job_json(run_dir) if have is None else have
    if not have or have.get("format") != jobspec.FOLDER_FORMAT:
        return None
    try:
        return jobspec.from_canonical(have["spec"], str(run_dir), str(have.get("name", "job")))
    except (KeyError, TypeError, ValueError):
        return None


def _clean_temporaries(run_dir: Path) -> None:
    """Remove temporary files of a killed run (the folder lock says nobody writes them now)."""
    for sub in ("", *SUBFOLDERS):
        for tmp in (run_dir / sub).glob(".*.tmp*"):
            tmp.unlink(missing_ok=True)


def job_record(spec: JobSpec, created: str | None = None) -> dict:
    """The content of job.json: format, spec hash, settings, the current grid, versions."""
    from spvmpi.version import __version__

    return {"format": jobspec.FOLDER_FORMAT, "spec_hash": jobspec.spec_hash(spec), "name": spec.name,
            "settings": jobspec.settings(spec), "spec": jobspec.canonical(spec),
            "spvmpi_version": __version__, "init": spec.init,
            "created": created or time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def prepare(spec: JobSpec, run_dir: Path, clean: bool = True) -> None:
    """Write job.json (atomically, before anything else: a kill leaves no half folder), then the
    subfolders; a grown grid updates job.json's ``spec`` (after :func:`check_output`).
    ``clean``: remove temporary files of killed runs (not while other shards write theirs)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    if clean:
        _clean_temporaries(run_dir)
    have = taskfile.read_job_json(run_dir)
    if have is None or have.get("spec") != jobspec.canonical(spec):
        taskfile.write_job_json(run_dir, job_record(spec, have.get("created") if have else None))
    for sub in SUBFOLDERS:
        (run_dir / sub).mkdir(exist_ok=True)


def finished_file_problem(path: Path, task: Task, spec_hash: str) -> str | None:
    """Why the task file at ``path`` cannot count as this task's result, or as the start of
    its extension (None: it can)."""
    return finished_file(path, task, spec_hash)[0]


def finished_file(path: Path, task: Task, spec_hash: str) -> tuple[str | None, dict | None]:
    """(problem or None, the file's data when usable). A done file of a shorter production
    (same spec hash) is usable when its records are those of ``task`` up to that production
    (:meth:`Task.shortened`) and it holds its final state, so that it can be continued."""
    try:
        data = taskfile.read_task(path)
    except Exception as err:  # noqa: BLE001 - any damage makes the file unusable
        return f"unreadable ({type(err).__name__}: {err})", None
    attrs = data["attrs"]
    problem = (integrity.identity_problem(attrs, task, spec_hash)
               or integrity.checksum_problem(attrs.get("checksums"),
                                             {g: data[g] for g in (*taskfile.GROUPS, taskfile.STATE)}))
    if problem:
        return problem, None
    made = attrs.get("production_steps")
    if not isinstance(made, int) or made > task.production_steps:
        return f"production_steps = {made!r} in the file, {task.production_steps} in this job", None
    if made < task.production_steps and attrs.get("status") == "done" and data[taskfile.STATE] is None:
        return f"a shorter production ({made} steps) without its final state: cannot be extended", None
    problem = integrity.task_data_problem(attrs, data["series"], data["frames"], task.shortened(made))
    return problem, (None if problem else data)


def to_extend(data: dict | None, task: Task) -> bool:
    """True for the data of a done task file shorter than ``task`` (to be continued)."""
    return data is not None and bool(data) and data["attrs"].get("status") == "done" \
        and data["attrs"].get("production_steps") < task.production_steps


def reject(path: Path, reason: str) -> Path:
    """Move a task file that failed its checks aside (``<name>.rejected``), with a warning."""
    dest = path.with_name(path.name + ".rejected")
    os.replace(path, dest)
    print(f"warning: {path} rejected ({reason}); moved to {dest.name}, the task runs again",
          file=sys.stderr, flush=True)
    return dest


def pending_tasks(tasks: Sequence[Task], run_dir: Path, spec_hash: str, retry_failed: bool = False,
                  dry_run: bool = False) -> list[Task]:
    """Tasks without a finished task file that passes its checks (failed ones too with
    ``retry_failed``; done ones of a shorter production, to be continued), largest first.

    A task file that fails its checks (:func:`finished_file_problem`) is moved aside and its
    task counts as pending; a checkpoint left beside a good finished task (a kill between the
    two renames) is removed. ``dry_run`` changes nothing on disk.
    """
    keep = []
    for t in tasks:
        path = taskfile.task_path(run_dir, t.task_id)
        if path.exists():
            problem, data = finished_file(path, t, spec_hash)
            if problem is None and data is not None and not to_extend(data, t):
                st = data["attrs"].get("status")
                if st == "done" or (st == "failed" and not retry_failed):
                    if not dry_run:
                        taskfile.remove_checkpoint(taskfile.checkpoint_path(run_dir, t.task_id))
                    continue
            elif problem is not None and not dry_run:
                reject(path, problem)
        keep.append(t)
    return order_tasks(keep)
