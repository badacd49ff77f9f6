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
from pathlib import Path
from typing import Any, Sequence

from spvmpi.ensemble import jobspec, taskfile
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError, Task
from spvmpi.ensemble.progress import FinishedTasks, Progress
from spvmpi.ensemble.runfolder import check_output, pending_tasks, prepare
from spvmpi.ensemble.schedule import order_tasks, plan_schedule
from spvmpi.ensemble.signals import StopFlag, stop_signals
from spvmpi.ensemble.summary import build_summary
from spvmpi.ensemble.workqueue import make_queue
from spvmpi.ensemble.world import bcast_from_root, staged_warmup, world

__all__ = ["run_job", "cap_threads", "order_tasks", "plan_schedule", "prepare", "pending_tasks",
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
    # and locks fail on some network file systems (effective before h5py is first imported)
    os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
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


def _setup(spec_or_path, output, size: int, retry_failed: bool) -> tuple[JobSpec, str, list[str]]:
    """Rank 0: validate, claim and prepare the folder; the ids of the pending tasks."""
    _check_launch(size)
    spec = spec_or_path if isinstance(spec_or_path, JobSpec) else jobspec.load(spec_or_path)
    run_dir = Path(output if output is not None else spec.output)
    check_output(spec, run_dir)
    prepare(spec, run_dir)
    pending = [t.task_id for t in pending_tasks(jobspec.expand(spec), run_dir, jobspec.spec_hash(spec),
                                                retry_failed)]
    return spec, str(run_dir), pending


# --------------------------------------------------------------------------------------------
# One rank's work
# --------------------------------------------------------------------------------------------
class _Rank0Duties:
    """What rank 0 does between chunks: serve the window, print progress, refresh the summary."""

    def __init__(self, spec: JobSpec, tasks: Sequence[Task], run_dir: Path, queue, prog: Progress,
                 watch: set[str], progress: bool):
        self.spec, self.tasks, self.run_dir, self.queue, self.prog = spec, tasks, run_dir, queue, prog
        self.finished = FinishedTasks(run_dir, taskfile.read_row, watch)
        self.progress, self.last_summary = progress, time.perf_counter()

    def tick(self, force: bool = False, line: bool = True) -> None:
        self.queue.poke()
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
            build_summary(self.spec, self.tasks, self.run_dir, final=False, rows=self.finished.rows)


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
          duties: _Rank0Duties | None) -> tuple[list[dict[str, Any]], int, bool]:
    """Take and run tasks until none is left or a stop is requested."""
    from spvmpi.ensemble import simulate

    mine: list[dict[str, Any]] = []
    cells_total = 0
    while not _stop_now(queue, pacer.stop):
        i = queue.take()
        if i is None:
            return mine, cells_total, False
        task = queue_list[i]
        p = pacer.for_task(task.n_cells)
        cpu0 = time.process_time()
        out = simulate.run_task(task, run_dir, spec_hash=h, between=p.between,
                                chunk_steps=p.chunk_steps, rank=rank)
        cells_total += out.cell_steps
        mine.append({"task_id": out.task_id, "status": out.status, "wall_time_s": out.wall_time_s,
                     "cpu_s": time.process_time() - cpu0, "reason": out.reason, "cost": task.cost})
        if out.status == "interrupted":
            return mine, cells_total, True
        queue.add(1, 0)
        if duties is not None:
            duties.tick()
    return mine, cells_total, True


def _wait_for_all(comm, queue, stop: StopFlag, duties: _Rank0Duties | None) -> None:
    """Wait until every rank has finished, without spinning: sleep with backoff, and pass on a
    stop request that arrives meanwhile (rank 0 keeps serving the window)."""
    if comm is None:
        return
    req = comm.Ibarrier()
    nap = 0.005
    while not req.Test():
        _stop_now(queue, stop)
        if duties is not None:
            duties.tick()
        time.sleep(nap)
        nap = min(2 * nap, IDLE_SLEEP_MAX_S if duties is None else 0.05)


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
def _result(gathered: list[dict[str, Any]], counts: dict[str, int]) -> dict[str, Any]:
    any_int = any(g["interrupted"] for g in gathered)
    status = "interrupted" if any_int or counts["pending"] or counts["interrupted"] else (
        "failed" if counts["failed"] else "complete")
    return {"status": status, "signal": max((g["signal"] for g in gathered), default=0),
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
            poll_seconds: float = 0.2, install_signals: bool = True) -> dict[str, Any]:
    """Run (or resume) a job on ``comm`` (default: MPI world if mpi4py works, else serial).

    Returns on every rank a dict: ``status`` ("complete" | "failed" | "interrupted"),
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
    spec, run_dir_s, pending = bcast_from_root(comm, lambda: _setup(spec_or_path, output, size, retry_failed))
    comm = comm if size > 1 else None
    run_dir = Path(run_dir_s)
    tasks = jobspec.expand(spec)
    by_id = {t.task_id: t for t in tasks}
    queue_list = [by_id[i] for i in pending]

    with stop_signals(install_signals) as stop:
        warm = staged_warmup(comm, (spec.scheme,)) if queue_list else 0.0
        queue = make_queue(comm, len(queue_list))
        prog = Progress(len(tasks), len(queue_list), sum(t.cost for t in queue_list),
                        enabled=progress and rank == 0)
        duties = _Rank0Duties(spec, tasks, run_dir, queue, prog, set(pending), progress) if rank == 0 else None
        target_s = poll_seconds if (rank == 0 and size > 1) else max(2.0, 10 * poll_seconds)
        # the first chunks assume a quarter of the nominal engine speed: short, then adapted
        pacer = _Pacer(queue, stop, duties, target_s, jobspec.DEFAULT_RATE / 4)
        t_work = time.perf_counter()
        mine, cells, interrupted = _work(queue, queue_list, run_dir, jobspec.spec_hash(spec), pacer,
                                         rank, duties)
        t_mine = time.perf_counter() - t_work
        _wait_for_all(comm, queue, stop, duties)
        work_s = time.perf_counter() - t_work
        queue.close()

    local = {"rank": rank, "tasks": mine, "busy_s": t_mine, "cell_steps": cells,
             "interrupted": interrupted, "signal": stop.signum}
    gathered = comm.gather(local, root=0) if comm is not None else [local]
    result: dict[str, Any] = {"run_dir": str(run_dir), "n_tasks": len(tasks), "ranks": size,
                              "warmup_s": warm, "work_s": work_s}
    if rank == 0:
        counts = build_summary(spec, tasks, run_dir, final=True)
        _final_lines(prog, duties, gathered, len(queue_list), len(tasks), run_dir, counts, progress)
        result.update(_result(gathered, counts))
    if comm is not None:
        result.update(comm.bcast({k: result.get(k) for k in ("status", "signal", "n_run", "cell_steps")}, root=0))
    result["wall_s"] = time.perf_counter() - t_call
    return result
