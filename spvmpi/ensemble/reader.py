"""The one validated reader of a run folder's task files, for every command that reads results
(``spvmpi analyze``, ``spvmpi.results``/``curves``, ``spvmpi export``, ``spvmpi status --verify``).

A task file counts only when it is the result of a task the folder holds (:func:`runfolder.held_tasks`,
the union of every grid run on it): its identity (spec hash and parameter values), the checksums
of every dataset and the consistency of its records (:func:`runfolder.finished_file`, the
runner's own check), a ``done`` status and the full production of the folder's job. Every
other file is *left out* with a one-line reason, and the tasks without a file are listed, so
that a reader can say what its numbers do not include. A folder without job.json (synthetic
data, older tools) is read with the status check only, and says so.

The check reads each file once in full (the checksums need its bytes): for the tiny and
moderate task files of this project that doubles the reading time of an analysis at most.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from spvmpi.ensemble import jobspec, taskfile
from spvmpi.ensemble.jobspec import Task

__all__ = ["FolderCheck", "check_folder", "NOT_CHECKED"]

#: the note of a folder without job.json (its files cannot be checked against a job)
NOT_CHECKED = "no readable job.json: task files checked for their status only (identity and checksums not checked)"


@dataclass
class FolderCheck:
    """What a run folder's task files are worth: ``usable`` [(path, attrs)] in file order,
    ``left_out`` [(file name, reason, kind "failed" | "short" | "bad")], ``missing`` (held task ids without a task file),
    ``n_held`` (tasks the folder holds; 0 without job.json) and ``checked`` (False: no job.json)."""

    run_dir: Path
    usable: list = field(default_factory=list)
    left_out: list = field(default_factory=list)
    missing: list = field(default_factory=list)
    n_held: int = 0
    checked: bool = True
    production_steps: int = 0

    def lines(self, examples: int = 3) -> list[str]:
        """One line per kind of thing left out (what a reader prints or warns): tasks without a
        file, failed tasks, shorter productions, then each damaged or foreign file."""
        def ids(xs: list[str]) -> str:
            more = f", ... ({len(xs) - examples} more)" if len(xs) > examples else ""
            return ", ".join(xs[:examples]) + more

        n = self.n_held or len(self.usable) + len(self.left_out)
        failed = [f"{Path(name).stem} ({why})" for name, why, kind in self.left_out if kind == "failed"]
        short = [Path(name).stem for name, _, kind in self.left_out if kind == "short"]
        out = [] if self.checked else [NOT_CHECKED]
        if self.missing:
            out.append(f"{len(self.missing)} of {n} tasks of the job have no task file (pending or "
                       f"interrupted: the run is not finished; `spvmpi status {self.run_dir}`): "
                       f"{ids(self.missing)}")
        if failed:
            out.append(f"{len(failed)} of {n} tasks failed and are left out: {ids(failed)}")
        if short:
            out.append(f"{len(short)} of {n} task files hold fewer production steps than the job's "
                       f"{self.production_steps} (an extension not yet run) and are left out: {ids(short)}")
        out += [f"left out {name}: {why}" for name, why, kind in self.left_out if kind == "bad"]
        return out


def _usable_problem(path: Path, task: Task | None, spec_hash: str) -> tuple[tuple | None, dict | None]:
    """((reason, kind) or None, the attributes of a usable file)."""
    from spvmpi.ensemble.runfolder import finished_file

    if task is None:
        return ("not a task of this folder's job (no such task in job.json)", "bad"), None
    problem, data = finished_file(path, task, spec_hash)
    if problem or data is None:
        return (problem or "unreadable", "bad"), None
    attrs = data["attrs"]
    if attrs.get("status") != "done":
        return (str(attrs.get("reason", "")), "failed"), None
    made = attrs.get("production_steps")
    if made != task.production_steps:
        return (f"{made} production steps", "short"), None
    return None, attrs


def _unchecked(run_dir: Path, paths: list[Path]) -> FolderCheck:
    out = FolderCheck(run_dir, checked=False)
    for p in paths:
        try:
            attrs = taskfile.read_attrs(p)
        except OSError as err:
            out.left_out.append((p.name, f"unreadable ({err})", "bad"))
            continue
        st = str(attrs.get("status", "done"))
        if st != "done":
            out.left_out.append((p.name, str(attrs.get("reason", st)), "failed"))
        else:
            out.usable.append((p, attrs))
    return out


def check_folder(run_dir: str | Path) -> FolderCheck:
    """Check every task file of ``run_dir`` (see the module docstring)."""
    from spvmpi.ensemble.runfolder import folder_job, held_tasks

    run_dir = Path(run_dir)
    paths = taskfile.task_files(run_dir)
    have = taskfile.read_job_json(run_dir)
    spec = folder_job(run_dir, have)
    if spec is None:
        return _unchecked(run_dir, paths)
    tasks = {t.task_id: t for t in held_tasks(run_dir, have) or []}
    h = jobspec.spec_hash(spec)
    out = FolderCheck(run_dir, n_held=len(tasks), production_steps=spec.production_steps)
    for p in paths:
        problem, attrs = _usable_problem(p, tasks.get(p.stem), h)
        if problem:
            out.left_out.append((p.name, *problem))
        else:
            out.usable.append((p, attrs))
    stems = {p.stem for p in paths}
    out.missing = [tid for tid in tasks if tid not in stems]
    return out
