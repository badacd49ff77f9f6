"""The run folder on rank 0: is it ours, create it, which tasks are left.

Nothing here runs a task; :mod:`spvmpi.ensemble.taskfile` reads and writes the files.
"""
from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path
from typing import Sequence

from spvmpi.ensemble import identity, integrity, jobspec, taskfile
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError, Task
from spvmpi.ensemble.lock import LOCK_NAME
from spvmpi.ensemble.schedule import order_tasks

__all__ = ["check_output", "with_folder_defaults", "folder_job", "held_tasks", "shard_version_problem",
           "recorded_grids", "prepare", "pending_tasks", "finished_file_problem", "finished_file", "to_extend",
           "reject", "job_record", "remaining_cost", "SUBFOLDERS"]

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


def for_folder(spec: JobSpec, run_dir: Path) -> JobSpec:
    """``spec`` with the seed rule of the run folder it goes to: an existing folder keeps its
    own (its ``job.json`` format: 3 for folders written before seed rule 4, so their tasks keep
    their seeds and can still be resumed and grown); a new folder takes ``spec``'s (the
    parser's: the current :data:`identity.FOLDER_FORMAT`). An unreadable or foreign folder is
    left to :func:`check_output` to refuse."""
    have = taskfile.read_job_json(run_dir)
    fmt = have.get("format") if have else None
    if fmt in identity.READABLE_FORMATS and fmt != spec.seed_rule:
        return dataclasses.replace(spec, seed_rule=int(fmt))
    return spec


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
    if have.get("format") not in identity.READABLE_FORMATS:
        raise JobSpecError("output", f"{run_dir} was written by an older spvmpi (run-folder format "
                           f"{have.get('format', 1)}), whose task files this version (formats "
                           f"{', '.join(map(str, identity.READABLE_FORMATS))}: spec hash without "
                           "production_steps and frames, final states kept for extension) cannot "
                           "check; run into a new folder")
    if have.get("format") != spec.seed_rule:
        raise JobSpecError("output", f"{run_dir} is a run folder of format {have.get('format')}, "
                           f"this job derives its seeds by rule {spec.seed_rule} "
                           "(runfolder.for_folder adopts the folder's rule)")
    if have.get("spec_hash") != jobspec.spec_hash(spec):
        theirs = s if isinstance(s := have.get("settings"), dict) else {}
        diff = jobspec.settings_diff(theirs, jobspec.settings(spec)) or ["unreadable settings"]
        raise JobSpecError("output", f"{run_dir} holds a different job (differs in: {', '.join(diff)}); "
                           "choose another output folder")
    old = folder_job(run_dir, have)
    if old is not None and spec.production_steps < old.production_steps:
        old = _held_production(run_dir, old, spec)
    problem = jobspec.growth_problem(old, spec) if old is not None else None
    if problem is not None:
        raise problem


def _held_production(run_dir: Path, old: JobSpec, spec: JobSpec) -> JobSpec:
    """A job of a shorter production than job.json's: allowed when no task file holds more
    production steps than it asks for (an extension started but none of its tasks extended:
    the folder returns to the shorter job); else refused naming the task files that do."""
    made = []
    for p in taskfile.task_files(run_dir):
        try:
            n = taskfile.read_attrs(p).get("production_steps")
        except OSError:
            continue
        if isinstance(n, int):
            made.append(n)
    longer = [n for n in made if n > spec.production_steps]
    if longer:
        raise JobSpecError("production_steps", f"may only grow on an existing run folder: {len(longer)} of "
                           f"its task files hold {max(longer)} production steps (an extension to "
                           f"{old.production_steps} was started), this job asks for {spec.production_steps}; "
                           f"rerun with production_steps = {old.production_steps} to finish it, or use "
                           "another output folder")
    return dataclasses.replace(old, production_steps=max(made, default=spec.production_steps))


def with_folder_defaults(spec: JobSpec, run_dir: Path) -> JobSpec:
    """``spec`` with the folder's ``series_every`` when both are the parser's default for their
    production (:func:`jobspec.default_series_every`) and it is the only setting that differs:
    a longer production left at the default would otherwise change the spec hash and be refused
    (a production of 60 samples every 60 steps, one of 120 every 100). Says so on stderr."""
    old = folder_job(run_dir)
    if old is None or old.series_every == spec.series_every \
            or spec.series_every != jobspec.default_series_every(spec.production_steps) \
            or old.series_every != jobspec.default_series_every(old.production_steps):
        return spec
    kept = dataclasses.replace(spec, series_every=old.series_every)
    if jobspec.spec_hash(kept) != jobspec.spec_hash(old):
        return spec  # other settings differ too: check_output names them
    print(f"warning: series_every: kept at the run folder's {old.series_every} (the default for its "
          f"{old.production_steps} production steps), not {spec.series_every}; give series_every to "
          "choose", file=sys.stderr, flush=True)
    return kept


def folder_job(run_dir: Path, have: dict | None = None) -> JobSpec | None:
    """The job recorded in ``run_dir/job.json`` (its latest grid and production), or None."""
    have = taskfile.read_job_json(run_dir) if have is None else have
    if not have or have.get("format") not in identity.READABLE_FORMATS:
        return None
    try:
        return jobspec.from_canonical(have["spec"], str(run_dir), str(have.get("name", "job")))
    except (KeyError, TypeError, ValueError):
        return None


def _grid_part(canon: dict) -> dict:
    return {k: canon[k] for k in jobspec.GRID_FIELDS if k in canon}


def recorded_grids(have: dict | None, spec: JobSpec | None = None) -> list[dict]:
    """The grids (:data:`jobspec.GRID_FIELDS` of the canonical form) of every job that wrote to
    the folder, oldest first, plus ``spec``'s: the record in job.json that never shrinks. A
    folder written before this record existed starts it with its job.json ``spec``."""
    grids = [g for g in (have or {}).get("grids", []) if isinstance(g, dict)]
    if not grids and have and isinstance(have.get("spec"), dict):
        grids = [_grid_part(have["spec"])]
    if spec is not None and _grid_part(jobspec.canonical(spec)) not in grids:
        grids.append(_grid_part(jobspec.canonical(spec)))
    return grids


def held_tasks(run_dir: Path, have: dict | None = None) -> list[Task] | None:
    """Every task any job run on this folder had: the union over job.json's :func:`recorded_grids`,
    each with the folder's latest settings (its production and frames: production only grows),
    the latest job's tasks first. None without a readable job.json."""
    have = taskfile.read_job_json(run_dir) if have is None else have
    spec = folder_job(run_dir, have)
    if spec is None:
        return None
    base = {k: v for k, v in jobspec.canonical(spec).items() if k not in jobspec.GRID_FIELDS}
    out = {t.task_id: t for t in jobspec.expand(spec)}
    for g in recorded_grids(have):
        try:
            old = jobspec.from_canonical({**base, **g}, spec.output, spec.name)
        except (KeyError, TypeError, ValueError):
            continue
        for t in jobspec.expand(old):
            out.setdefault(t.task_id, t)
    return list(out.values())


def shard_version_problem(spec: JobSpec, run_dir: Path) -> JobSpecError | None:
    """Why a shard (``--shard i/n``) of ``spec`` may not run on ``run_dir`` now, or None: a
    shard may change the folder's job (another grid or production than job.json's) only once
    every task of the recorded job is finished, or shards of two versions of a job file would
    each run their share of a different task list and leave tasks of both unrun."""
    old = folder_job(run_dir)
    if old is None or jobspec.canonical(old) == jobspec.canonical(spec):
        return None
    open_ = []
    for t in jobspec.expand(old):
        path = taskfile.task_path(run_dir, t.task_id)
        st = taskfile.task_status(path)
        if st not in ("done", "failed") or (st == "done" and taskfile.read_attrs(path).get(
                "production_steps") != t.production_steps):
            open_.append(t.task_id)
    if not open_:
        return None
    return JobSpecError("shard", f"{run_dir} holds an unfinished run of another version of the job "
                        f"(job.json's grid or production differ from this job file's; {len(open_)} of its "
                        f"tasks are unfinished, e.g. {open_[0]}): run every shard with the same job file, "
                        "or finish that job first")


def _clean_temporaries(run_dir: Path) -> None:
    """Remove temporary files of a killed run (the folder lock says nobody writes them now)."""
    for sub in ("", *SUBFOLDERS):
        for tmp in (run_dir / sub).glob(".*.tmp*"):
            tmp.unlink(missing_ok=True)


def job_record(spec: JobSpec, created: str | None = None, grids: list[dict] | None = None) -> dict:
    """The content of job.json: format, spec hash, settings, the current grid, the grids of
    every job run on the folder (:func:`recorded_grids`), versions."""
    from spvmpi.version import __version__

    return {"format": spec.seed_rule, "spec_hash": jobspec.spec_hash(spec), "name": spec.name,
            "settings": jobspec.settings(spec), "spec": jobspec.canonical(spec),
            "grids": grids if grids is not None else recorded_grids(None, spec),
            "spvmpi_version": __version__, "init": spec.init,
            "created": created or time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def prepare(spec: JobSpec, run_dir: Path, clean: bool = True) -> None:
    """Write job.json (atomically, before anything else: a kill leaves no half folder), then the
    subfolders; another grid updates job.json's ``spec`` (after :func:`check_output`) and adds
    to its ``grids``, which never lose an entry (:func:`held_tasks`).
    ``clean``: remove temporary files of killed runs (not while other shards write theirs)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    if clean:
        _clean_temporaries(run_dir)
    have = taskfile.read_job_json(run_dir)
    grids = recorded_grids(have, spec)
    if have is None or have.get("spec") != jobspec.canonical(spec) or have.get("grids") != grids:
        taskfile.write_job_json(run_dir, job_record(spec, have.get("created") if have else None, grids))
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


def remaining_cost(task: Task, run_dir: Path) -> int:
    """Cell-steps still to integrate for ``task``: N x (total steps - the steps already made),
    these from its checkpoint, else from a done task file of a shorter production that is to be
    extended (equilibration + its production steps); the task's whole cost otherwise. It feeds
    the progress line's ETA, which counts only the cell-steps integrated in this invocation."""
    made = taskfile.checkpoint_step(taskfile.checkpoint_path(run_dir, task.task_id))
    if made == 0:
        path = taskfile.task_path(run_dir, task.task_id)
        try:
            attrs = taskfile.read_attrs(path) if path.exists() else {}
        except Exception:  # noqa: BLE001 - an unreadable file is rejected when the task starts
            attrs = {}
        if to_extend({"attrs": attrs}, task):
            made = task.equilibration_steps + int(attrs["production_steps"])
    return task.n_cells * max(task.total_steps - made, 0)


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
