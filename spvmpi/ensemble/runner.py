"""Ensemble runner: spreads the tasks of a job over MPI ranks (or runs them serially).

The parts, one module each: :mod:`~spvmpi.ensemble.runfolder` (is the folder ours, what is
left), :mod:`~spvmpi.ensemble.workqueue` (hand-out over an MPI window), :mod:`~spvmpi.ensemble.signals`
(stop requests), :mod:`~spvmpi.ensemble.progress` (stderr lines), :mod:`~spvmpi.ensemble.summary`
(summary.json/csv), :mod:`~spvmpi.ensemble.schedule` (the cost model), :mod:`~spvmpi.ensemble.world`
(MPI world, rank-0 decisions, warm-up). This module puts them in order: set up on rank 0, hand
out tasks until none is left or a stop is requested, wait for every rank, summarise.

Scheduling. Every rank computes the same task list (``jobspec.expand`` is pure); rank 0 drops
the tasks whose file already says done (or failed) and sorts the rest by cost, largest first
(cost = N x steps). Every rank, rank 0 included, takes the next index from the work queue when
it needs work: there is no idle master. Rank 0 advances in short chunks (``poll_seconds``) so
that it enters MPI often; the other ranks in chunks of about 2 s. Chunking never changes results.

Seeds come from the task alone (``Task.seed_sequence``), never from the rank.

Signals. SIGTERM, SIGUSR1 and SIGINT on any rank raise the job-wide stop flag; every rank
checkpoints its task at the end of its current chunk (or, idle, just stops waiting), and the run
returns status "interrupted" (the CLI exits with 128 + signal number; rerun to resume).
"""
from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Sequence

from spvmpi.ensemble import estimate, jobspec, taskfile
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError, Task
from spvmpi.ensemble.lock import FolderLock, LockedError, live_locks
from spvmpi.ensemble.progress import FinishedTasks, Progress
from spvmpi.ensemble.runfolder import (check_output, for_folder, pending_tasks, prepare, remaining_cost,
                                       shard_version_problem, with_folder_defaults)
from spvmpi.ensemble.schedule import order_tasks, plan_schedule, shard_of
from spvmpi.ensemble.signals import StopFlag, stop_signals
from spvmpi.ensemble.summary import build_summary
from spvmpi.ensemble.workqueue import make_queue
from spvmpi.ensemble.world import bcast_from_root, staged_warmup, wait_sleeping, world

__all__ = ["run_job", "cap_threads", "order_tasks", "plan_schedule", "prepare", "pending_tasks", "for_folder",
           "check_output", "build_summary"]

_THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: seconds between two rewrites of summary.json/csv during a run
SUMMARY_EVERY_S = 30.0
#: longest sleep of a rank waiting for the others (it wakes up to check the stop flag)
IDLE_SLEEP_MAX_S = 0.2


def cap_threads(threads: int | None = None) -> None:
    """One thread per rank unless the user set the variables (or passes ``threads``).

    Only effective for libraries not yet imported. Numba re-reads ``NUMBA_NUM_THREADS`` at
    every compilation and refuses a change once its threads run, so that variable is left
    alone when Numba is already imported (the engine's kernels are serial anyway); the sbatch
    templates export the caps before Python starts.
    """
    # one writer per file and readers only see renamed, finished files: no HDF5 locks needed,
    # and locks fail on some network file systems. Set, not defaulted: a cluster module's TRUE
    # would make a task file that a notebook holds open unreadable, and so rejected and
    # recomputed (effective before h5py is first imported, as in `spvmpi run`)
    os.environ["HDF5_USE_FILE_LOCKING"] = "FALSE"
    for var in _THREAD_VARS:
        if var == "NUMBA_NUM_THREADS" and "numba" in sys.modules:
            continue
        if threads is not None:
            os.environ[var] = str(threads)
        else:
            os.environ.setdefault(var, "1")


# --------------------------------------------------------------------------------------------
# Set-up on rank 0
# --------------------------------------------------------------------------------------------
def _check_launch(size: int) -> None:
    nt = os.environ.get("SLURM_NTASKS")
    if nt is not None and nt.isdigit() and int(nt) != size:
        raise JobSpecError("SLURM_NTASKS", f"Slurm started {nt} tasks but the MPI world has {size} "
                           "rank(s): launch with srun --mpi=pmi2/pmix or mpirun from the same MPI "
                           "that mpi4py uses")


class _Setup:
    """Rank 0 before any task: validate, check the limits, lock and prepare the folder, and
    list the pending tasks. Keeps the folder lock (released by :meth:`release`)."""

    def __init__(self, spec_or_path, output, size: int, retry_failed: bool, limits: bool,
                 shard: tuple[int, int] | None = None):
        self.args = (spec_or_path, output, size, retry_failed, limits)
        self.shard = shard
        self.lock: FolderLock | None = None

    def __call__(self) -> tuple[JobSpec, str, list[str]]:
        spec_or_path, output, size, retry_failed, limits = self.args
        _check_launch(size)
        spec = spec_or_path if isinstance(spec_or_path, JobSpec) else jobspec.load(spec_or_path)
        run_dir = Path(output if output is not None else spec.output).expanduser()
        with _path_errors(run_dir):
            spec = with_folder_defaults(for_folder(spec, run_dir), run_dir)
            check_output(spec, run_dir)
            if limits:
                problems = estimate.limit_problems(spec, run_dir, _ranks_per_node(size), jobspec.DEFAULT_RATE)
                if problems:
                    raise JobSpecError("limits", "; ".join(problems) + " (--no-limits to run anyway)")
            run_dir.mkdir(parents=True, exist_ok=True)
            self.lock = FolderLock(run_dir, self.shard)
            try:
                self.lock.acquire()
            except LockedError as err:
                self.lock = None
                raise JobSpecError("output", str(err)) from None
            try:
                problem = shard_version_problem(spec, run_dir) if self.shard is not None else None
                if problem is not None:
                    raise problem
                prepare(spec, run_dir, clean=len(live_locks(run_dir)) <= 1)  # no other shard writes
                tasks = shard_of(jobspec.expand(spec), self.shard)
                pending = [t.task_id for t in pending_tasks(tasks, run_dir, jobspec.spec_hash(spec), retry_failed)]
            except BaseException:
                self.release()
                raise
        return spec, str(run_dir), pending

    def release(self) -> None:
        if self.lock is not None:
            self.lock.release()
            self.lock = None


def _ranks_per_node(size: int) -> int:
    """Ranks sharing this machine's memory: the launcher's local count, else the world size."""
    for var in ("MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE", "SLURM_NTASKS_PER_NODE"):
        v = os.environ.get(var, "")
        if v.isdigit():
            return int(v)
    return size


@contextmanager
def _path_errors(run_dir: Path) -> Iterator[None]:
    """An output path that cannot be used is a bad command line: one line, exit 2."""
    try:
        yield
    except (OSError, ValueError) as err:
        if isinstance(err, JobSpecError):
            raise
        why = getattr(err, "strerror", None) or str(err)
        raise JobSpecError("output", f"cannot use {str(run_dir)!r} as the run folder: {why}") from None


# --------------------------------------------------------------------------------------------
# One rank's work
# --------------------------------------------------------------------------------------------
class _Rank0Duties:
    """What rank 0 does between chunks: serve the window, print progress, refresh the summary."""

    def __init__(self, spec: JobSpec, tasks: Sequence[Task], run_dir: Path, queue, prog: Progress,
                 watch: set[str], progress: bool, lock: FolderLock | None):
        self.spec, self.tasks, self.run_dir, self.queue, self.prog = spec, tasks, run_dir, queue, prog
        self.lock = lock
        self.finished = FinishedTasks(run_dir, taskfile.read_row, watch)
        self.progress, self.last_summary = progress, time.perf_counter()

    def tick(self, force: bool = False, line: bool = True) -> None:
        self.queue.poke()
        if self.lock is not None:
            self.lock.beat()
        done, cells = self.queue.counters()
        if done != self.prog.last_done or force:
            if self.progress:
                self.finished.print_fresh(self.prog.tty)
            else:
                self.finished.fresh()
        if line:
            self.prog.show(done, cells, force=force)
        if time.perf_counter() - self.last_summary > SUMMARY_EVERY_S:
            self.last_summary = time.perf_counter()
            try:
                build_summary(self.spec, self.tasks, self.run_dir, final=False, rows=self.finished.rows)
            except OSError as err:  # a full disk: the final summary tries again
                print(f"warning: summary not updated: {err}", file=sys.stderr, flush=True)


class _Pacer:
    """Chunk sizes of one task and the callback between its chunks.

    A chunk targets ``target_s`` seconds from the running engine speed (cell-steps/s), and is
    at most twice the previous chunk of the same task, so that a task stepping more slowly than
    the last one still reaches the next stop check within about ``target_s``.
    """

    def __init__(self, queue, stop: StopFlag, duties: _Rank0Duties | None, target_s: float,
                 cells_per_s: float):
        self.queue, self.stop, self.duties, self.target_s = queue, stop, duties, target_s
        self.cells_per_s = cells_per_s

    def for_task(self, n_cells: int) -> "_Pacer":
        self.n_cells, self.last_n, self.t = n_cells, 0, time.perf_counter()
        return self

    def chunk_steps(self) -> int:
        n = max(1, int(self.cells_per_s * self.target_s / self.n_cells))
        if self.last_n:
            n = min(n, 2 * self.last_n)
        else:  # the first chunk of a task: an eighth, then doubling
            n = max(1, n // 8)
        self.last_n = n
        return n

    def between(self, cell_steps: int) -> bool:
        now = time.perf_counter()
        if now > self.t:
            self.cells_per_s = 0.5 * self.cells_per_s + 0.5 * cell_steps / (now - self.t)
        self.t = now
        self.queue.add(0, cell_steps)
        if self.duties is not None:
            self.duties.tick()
        return _stop_now(self.queue, self.stop)


def _stop_now(queue, stop: StopFlag) -> bool:
    """Publish a local stop request; True when this rank or any other asked to stop."""
    if stop and not queue.stop_requested():
        queue.request_stop()
    return bool(stop) or queue.stop_requested()


def _work(queue, queue_list: Sequence[Task], run_dir: Path, h: str, pacer: _Pacer, rank: int,
          duties: _Rank0Duties | None) -> dict[str, Any]:
    """Take and run tasks until none is left, a stop is requested or the folder cannot be
    written (then the stop flag goes up for every rank). Returns this rank's record."""
    from spvmpi.ensemble import simulate

    mine: dict[str, Any] = {"tasks": [], "cell_steps": 0, "interrupted": True, "error": ""}
    while not _stop_now(queue, pacer.stop):
        i = queue.take()
        if i is None:
            mine["interrupted"] = False
            break
        task = queue_list[i]
        p = pacer.for_task(task.n_cells)
        cpu0 = time.process_time()
        try:
            out = simulate.run_task(task, run_dir, spec_hash=h, between=p.between,
                                    chunk_steps=p.chunk_steps, rank=rank)
        except simulate.StorageError as err:
            queue.request_stop()
            mine["error"] = f"task {task.task_id}: {err.strerror or err}"
            break
        mine["cell_steps"] += out.cell_steps
        mine["tasks"].append({"task_id": out.task_id, "status": out.status, "wall_time_s": out.wall_time_s,
                              "cpu_s": time.process_time() - cpu0, "reason": out.reason, "cost": task.cost})
        if out.status == "interrupted":
            break
        queue.add(1, 0)
        if duties is not None:
            duties.tick()
    return mine


def _wait_for_all(comm, queue, stop: StopFlag, duties: _Rank0Duties | None) -> None:
    """Wait until every rank has finished, without spinning (:func:`world.wait_sleeping`), and
    pass on a stop request that arrives meanwhile (rank 0 keeps serving the window)."""
    if comm is None:
        return

    def tick() -> None:
        _stop_now(queue, stop)
        if duties is not None:
            duties.tick()

    wait_sleeping(comm.Ibarrier(), tick, IDLE_SLEEP_MAX_S if duties is None else 0.05)


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
def _result(gathered: list[dict[str, Any]], counts: dict[str, int]) -> dict[str, Any]:
    any_int = any(g["interrupted"] for g in gathered)
    error = next((g["error"] for g in gathered if g["error"]), "")
    status = "stopped" if error else "interrupted" if any_int or counts["pending"] or counts["interrupted"] else (
        "failed" if counts["failed"] else "complete")
    return {"status": status, "error": error, "signal": max((g["signal"] for g in gathered), default=0),
            "counts": counts, "per_rank": gathered,
            "n_run": sum(1 for g in gathered for t in g["tasks"] if t["status"] != "interrupted"),
            "cell_steps": sum(g["cell_steps"] for g in gathered),
            "ideal_s": sum(t["wall_time_s"] for g in gathered for t in g["tasks"]) / len(gathered)}


def _final_lines(prog: Progress, duties: _Rank0Duties, gathered, n_queued: int, n_tasks: int,
                 run_dir: Path, counts: dict[str, int], progress: bool) -> None:
    duties.tick(force=True, line=False)
    if n_queued:
        any_int = any(g["interrupted"] for g in gathered)
        done = sum(1 for g in gathered for t in g["tasks"] if t["status"] in ("done", "failed"))
        prog.show(done, sum(g["cell_steps"] for g in gathered), force=True,
                  note=" (interrupted; rerun the same command to resume)" if any_int else "")
    elif progress:
        print(f"nothing to do: all {n_tasks} tasks of {run_dir} are finished "
              f"({counts['done']} done, {counts['failed']} failed)", file=sys.stderr)


def run_job(spec_or_path: JobSpec | str | os.PathLike, comm=None, *, output: str | os.PathLike | None = None,
            use_mpi: bool = True, progress: bool = True, retry_failed: bool = False,
            poll_seconds: float = 0.2, install_signals: bool = True, limits: bool = True,
            shard: tuple[int, int] | None = None, stop: StopFlag | None = None) -> dict[str, Any]:
    """Run (or resume) a job on ``comm`` (default: MPI world if mpi4py works, else serial).

    The stop signals (:mod:`spvmpi.ensemble.signals`) are caught from the first line on (the
    set-up's reading of the folder included) to the last, unless ``install_signals`` is False;
    ``stop``: a flag whose handlers the caller installed (the refine rounds: one flag over
    every round and the measuring between them), used instead.

    ``limits``: refuse a job beyond the bounds of :mod:`spvmpi.ensemble.estimate` (exit 2).
    ``shard=(i, n)``: run only that share of the job's tasks (:func:`schedule.shard_of`); n
    shards may run at once on one folder (:mod:`spvmpi.ensemble.lock`), each writes the whole
    job's summary at its end, serialised, so the last to finish leaves the complete one.

    Returns on every rank a dict: ``status`` ("complete" | "failed" | "interrupted" |
    "stopped": the run folder could not be written, ``error`` says why; resumable),
    ``signal``, ``run_dir``, ``n_tasks``, ``n_run`` (tasks finished now), ``wall_s`` (whole
    call), ``work_s`` (from the first task handed out to the last rank finishing), ``warmup_s``,
    ``ranks``, ``cell_steps`` (integrated now), and on rank 0 ``per_rank`` (list of dicts: rank,
    tasks with their wall and CPU times (``wall_time_s``, ``cpu_s`` of this invocation),
    busy_s), ``ideal_s`` (sum of task wall times / ranks: compare with ``work_s``, the
    makespan) and ``counts`` (done/failed/pending/interrupted).

    Benchmarks: pass ``comm=MPI.COMM_SELF`` (or ``use_mpi=False``) for one rank and a fresh
    ``output`` folder per timing.
    """
    t_call = time.perf_counter()
    cap_threads(None)
    comm = world(comm, use_mpi)
    size = comm.Get_size() if comm is not None else 1
    rank = comm.Get_rank() if comm is not None else 0
    with stop_signals(install_signals and stop is None) as own:
        flag = stop if stop is not None else own
        setup = _Setup(spec_or_path, output, size, retry_failed, limits, shard)
        spec, run_dir_s, pending = bcast_from_root(comm, setup)
        try:
            return _run(spec, Path(run_dir_s), pending, comm if size > 1 else None, rank, size, setup.lock,
                        flag, progress=progress, poll_seconds=poll_seconds, t_call=t_call, shard=shard)
        finally:
            setup.release()


def _run(spec: JobSpec, run_dir: Path, pending: list[str], comm, rank: int, size: int,
         lock: FolderLock | None, stop: StopFlag, *, progress: bool, poll_seconds: float,
         t_call: float, shard: tuple[int, int] | None = None) -> dict[str, Any]:
    """Every rank: warm up, work, wait for the others, summarise (rank 0). Stop signals set the
    flag until the very end (:func:`run_job` holds them), so that a SIGTERM during the final
    summary cannot cut it short."""
    tasks = jobspec.expand(spec)
    by_id = {t.task_id: t for t in tasks}
    queue_list = [by_id[i] for i in pending]
    warm = staged_warmup(comm, (spec.scheme,)) if queue_list else 0.0
    queue = make_queue(comm, len(queue_list))
    prog = Progress(len(tasks), len(queue_list),
                    sum(remaining_cost(t, run_dir) for t in queue_list) if rank == 0 else 0,
                    enabled=progress and rank == 0)
    duties = _Rank0Duties(spec, tasks, run_dir, queue, prog, set(pending), progress, lock) \
        if rank == 0 else None
    target_s = poll_seconds if (rank == 0 and size > 1) else max(2.0, 10 * poll_seconds)
    # the first chunks assume a quarter of the nominal engine speed: short, then adapted
    pacer = _Pacer(queue, stop, duties, target_s, jobspec.DEFAULT_RATE / 4)
    t_work = time.perf_counter()
    local = _work(queue, queue_list, run_dir, jobspec.spec_hash(spec), pacer, rank, duties)
    local.update(rank=rank, busy_s=time.perf_counter() - t_work)
    _wait_for_all(comm, queue, stop, duties)
    work_s = time.perf_counter() - t_work
    queue.close()
    local["signal"] = stop.signum
    gathered = comm.gather(local, root=0) if comm is not None else [local]
    result: dict[str, Any] = {"run_dir": str(run_dir), "n_tasks": len(tasks), "ranks": size,
                              "warmup_s": warm, "work_s": work_s}
    if rank == 0:
        own = shard_of(tasks, shard)
        counts = _final_summary(spec, tasks, run_dir, gathered, {t.task_id for t in own})
        assert duties is not None  # rank 0 has its duties
        _final_lines(prog, duties, gathered, len(queue_list), len(own), run_dir, counts, progress)
        result.update(_result(gathered, counts))
    if comm is not None:
        result.update(comm.bcast({k: result.get(k) for k in ("status", "signal", "n_run", "cell_steps",
                                                             "error")}, root=0))
    result["wall_s"] = time.perf_counter() - t_call
    return result


def _final_summary(spec: JobSpec, tasks: Sequence[Task], run_dir: Path, gathered,
                   own: set[str]) -> dict[str, int]:
    """summary.json/csv from the task files; returns the counts of the ``own`` tasks (this
    run's: all, or a shard's); on a write error the counts still come back."""
    try:
        return build_summary(spec, tasks, run_dir, final=True, count=own)
    except OSError as err:
        if not any(g["error"] for g in gathered):
            gathered[0]["error"] = f"summary: {err.strerror or err}"
        counts = dict.fromkeys(("done", "failed", "pending", "interrupted"), 0)
        counts["pending"] = len(own)
        return counts
