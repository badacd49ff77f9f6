"""Open a run folder and stream its task files, one at a time, with plain h5py.

Layout (docs/ARCHITECTURE.md): ``RUN_DIR/tasks/<task_id>.h5`` with root attributes (parameters,
seeds, versions, timings, status), ``/series/step`` + ``/series/<name>`` and ``/frames/step``,
``/frames/positions`` (n_f, N, 2, unwrapped, length sqrt(A0)), ``/frames/theta`` (n_f, N);
optionally a run summary ``RUN_DIR/summary.json``. The file formats are read by
:mod:`spvmpi.ensemble.taskfile` (the one task-file module); this module adds only the streaming.

Streaming contract: :func:`iter_tasks` yields :class:`TaskHandle` objects that hold only the
attributes. Arrays are read when asked for, and the file is opened and closed around each read,
so no file handle or array outlives the caller's use of it. An analysis that processes one
handle at a time holds at most one task's frames in memory. Measured peak (tracemalloc, Python
allocations including numpy buffers) of ``analysis.pipeline.analyze_run`` over 100 synthetic tasks
at N = 400 with 437 frames each (4 MiB of frames per task), without figures: 10.4 MiB, against
8.6 MiB for 12 tasks (docs/ANALYSIS.md, "Memory"; reproduce with ``python -m spvmpi.analysis.memprobe``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spvmpi.ensemble import taskfile

__all__ = ["RunError", "RunFolder", "TaskHandle", "open_run", "iter_tasks", "read_attrs",
           "read_summary", "completeness_warnings"]


class RunError(Exception):
    """A run folder or task file that cannot be analysed (message says why)."""


def read_attrs(path) -> dict:
    """Root attributes of one task file as plain Python values (:func:`spvmpi.ensemble.taskfile.read_attrs`)."""
    try:
        return taskfile.read_attrs(path)
    except OSError as e:
        raise RunError(f"cannot read task file {path}: {e}") from e


@dataclass
class TaskHandle:
    """One task file: its attributes, and lazy readers for its series and frames."""

    path: Path
    attrs: dict = field(default_factory=dict)

    def _open(self):
        import h5py

        return h5py.File(self.path, "r")

    @property
    def task_id(self) -> str:
        return str(self.attrs.get("task_id", self.path.stem))

    @property
    def ok(self) -> bool:
        """True unless the task's status attribute says it failed."""
        return str(self.attrs.get("status", "done")) == "done"

    def contents(self) -> dict:
        """Which data the file has: {'series': [names], 'frames': [names]} (no arrays read)."""
        with self._open() as h:
            return {g: sorted(h[g].keys()) if g in h else [] for g in ("series", "frames")}

    def series(self, names=None) -> dict:
        """Read /series (``step`` and the named series; all by default) as numpy arrays."""
        with self._open() as h:
            if "series" not in h:
                return {}
            g = h["series"]
            keys = list(g.keys()) if names is None else ["step", *[n for n in names if n in g]]
            return {k: g[k][()] for k in keys if k in g}

    def frame_steps(self) -> np.ndarray | None:
        """Integer steps of the stored frames, or None without a /frames group."""
        with self._open() as h:
            if "frames" not in h or "step" not in h["frames"]:
                return None
            return h["frames/step"][()].astype(np.int64)

    def frames(self, which=("positions", "theta")) -> dict:
        """Read /frames: ``step`` plus the requested arrays (absent ones omitted)."""
        with self._open() as h:
            if "frames" not in h:
                return {}
            g = h["frames"]
            out = {"step": g["step"][()].astype(np.int64)} if "step" in g else {}
            for k in which:
                if k in g:
                    out[k] = g[k][()]
            return out


@dataclass
class RunFolder:
    """A run folder: its path, the paths of the task files that passed the one reader's checks
    (:func:`spvmpi.ensemble.reader.check_folder`), the run summary (or None) and the check
    itself (what was left out and why: :meth:`left_out_lines`)."""

    path: Path
    task_paths: list
    summary: dict | None
    check: object = None

    def __len__(self) -> int:
        return len(self.task_paths)

    @property
    def n_files(self) -> int:
        """Task files in the folder, used or left out."""
        return len(self.task_paths) + (len(self.check.left_out) if self.check is not None else 0)

    def left_out_lines(self) -> list[str]:
        return self.check.lines() if self.check is not None else []


def read_summary(run_dir) -> dict | None:
    """The run summary ``summary.json`` (:func:`spvmpi.ensemble.taskfile.read_summary`), or None."""
    try:
        return taskfile.read_summary(run_dir)
    except json.JSONDecodeError as e:
        raise RunError(f"{Path(run_dir) / 'summary.json'} is not valid JSON: {e}") from e


def open_run(run_dir) -> RunFolder:
    """Check and open a run folder; raises :class:`RunError` with a clear message if unusable."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise RunError(f"run folder {run_dir} does not exist")
    if not run_dir.is_dir():
        raise RunError(f"{run_dir} is not a folder")
    tasks = run_dir / "tasks"
    if not tasks.is_dir():
        raise RunError(f"{run_dir} has no tasks/ folder (expected RUN_DIR/tasks/*.h5)")
    if not taskfile.task_files(run_dir):
        raise RunError(f"{tasks} contains no task files (*.h5)")
    from spvmpi.ensemble.reader import check_folder

    check = check_folder(run_dir)
    return RunFolder(run_dir, [p for p, _ in check.usable], read_summary(run_dir), check)


def iter_tasks(run):
    """Yield a :class:`TaskHandle` (attributes only) for each task file of a run that passed the
    reader's checks, in file order (:attr:`RunFolder.left_out_lines` says what was left out).

    ``run`` is a run folder path or a :class:`RunFolder`.
    """
    if not isinstance(run, RunFolder):
        run = open_run(run)
    attrs = {str(p): a for p, a in run.check.usable} if run.check is not None else {}
    for p in run.task_paths:
        yield TaskHandle(Path(p), attrs.get(str(p)) or read_attrs(p))


def completeness_warnings(run_dir) -> list[str]:
    """What a run folder's results leave out, one line each (:meth:`spvmpi.ensemble.reader.FolderCheck.lines`):
    tasks of the folder's jobs without a task file (pending or interrupted), failed tasks,
    done tasks of a shorter production (an extension not yet run), damaged or foreign files.
    Empty when everything the folder holds is there and sound."""
    from spvmpi.ensemble.reader import check_folder

    return check_folder(Path(run_dir)).lines()
