"""Ensemble runner: spreads the tasks of a job over MPI ranks (or runs them serially).

Scheduling. Every rank computes the same task list (``jobspec.expand`` is pure), drops the tasks
whose file already says done (or failed), and sorts the rest by cost, largest first (cost = N x
steps). A shared counter in an MPI one-sided window on rank 0 hands out the next index of that
list: each rank ``Fetch_and_op``s it when it needs work, so every rank, rank 0 included,
simulates — there is no idle master. The window is locked once (``Lock_all``) for the run, so
taking a task is one atomic and a flush; on one node MPICH does that in shared memory at once.
Across nodes an MPI may need the target to enter MPI now and then, so rank 0 advances in short
chunks (``poll_seconds``) and calls ``Iprobe`` between them; the other ranks advance in longer
chunks. Chunking never changes results.

Seeds come from the task's grid indices only (``Task.seed_sequence``), never from the rank.

Signals. SIGTERM, SIGUSR1 and SIGINT set a flag; the rank checkpoints its task at the end of the
current chunk, raises a stop flag in the window so every rank does the same, and the run returns
status "interrupted" (the CLI exits with 128 + signal number; rerun the command to resume).

JIT. Rank 0 compiles the engine first (warm-up), then the first rank of every node, then all the
others: compiled code is written to the Numba cache by one rank at a time and the rest load it.
"""
from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from spvmpi.ensemble import taskfile as taskfile, jobspec
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError, Task

__all__ = ["run_job", "cap_threads", "order_tasks", "plan_schedule", "prepare", "pending_tasks"]

_THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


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
# Pure scheduling helpers
# --------------------------------------------------------------------------------------------
def order_tasks(tasks: Sequence[Task]) -> list[Task]:
    """Largest cost first; ties keep grid order (the sort is stable)."""
    return sorted(tasks, key=lambda t: -t.cost)


def plan_schedule(costs: Sequence[float], n_ranks: int) -> dict[str, Any]:
    """Simulate the dynamic queue: each task, in the given order, goes to the rank free first.

    Returns ``{"makespan", "loads" (per rank), "assignment" (rank of each task), "ideal"}`` in
    the units of ``costs`` (cell-steps, or seconds for a cost/rate).
    """
    free = np.zeros(n_ranks)
    assignment = []
    for c in costs:
        r = int(np.argmin(free))  # lowest rank wins ties, like the first Fetch_and_op
        free[r] += c
        assignment.append(r)
    return {"makespan": float(free.max()) if n_ranks else 0.0, "loads": free.tolist(),
            "assignment": assignment, "ideal": float(sum(costs)) / max(n_ranks, 1)}


# --------------------------------------------------------------------------------------------
# Work queues: a local one and one over an MPI window
# --------------------------------------------------------------------------------------------
class _LocalQueue:
    """Serial run: the same interface as the MPI queue."""

    size = 1
    rank = 0

    def __init__(self, n: int):
        self.n, self.next_i, self.stop, self.done, self.cell_steps = n, 0, False, 0, 0

    def take(self) -> int | None:
        i, self.next_i = self.next_i, self.next_i + 1
        return i if i < self.n else None

    def request_stop(self) -> None:
        self.stop = True

    def stop_requested(self) -> bool:
        return self.stop

    def add(self, tasks_done: int, cell_steps: int) -> None:
        self.done += tasks_done
        self.cell_steps += cell_steps

    def counters(self) -> tuple[int, int]:
        return self.done, self.cell_steps

    def poke(self) -> None:
        pass

    def close(self) -> None:
        pass


class _WindowQueue:
    """int64[4] on rank 0: next task index, stop flag, tasks finished, cell-steps integrated."""

    NEXT, STOP, DONE, CELLS = range(4)

    def __init__(self, comm, n: int):
        from mpi4py import MPI

        self.MPI, self.comm, self.n = MPI, comm, n
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        self.win = MPI.Win.Allocate(4 * 8 if self.rank == 0 else 0, 8, comm=comm)
        if self.rank == 0:
            np.frombuffer(self.win.tomemory(), dtype=np.int64)[:] = 0
        comm.Barrier()
        # one passive-target epoch for the whole run: each operation is then a single atomic
        # plus a flush (on one node MPICH does it in shared memory, without rank 0's help)
        self.win.Lock_all()
        self._one = np.ones(1, np.int64)
        self._res = np.zeros(1, np.int64)

    def _op(self, slot: int, value: int, op) -> int:
        self._one[0] = value
        self.win.Fetch_and_op(self._one, self._res, 0, slot, op)
        self.win.Flush(0)
        return int(self._res[0])

    def take(self) -> int | None:
        i = self._op(self.NEXT, 1, self.MPI.SUM)
        return i if i < self.n else None

    def request_stop(self) -> None:
        self._op(self.STOP, 1, self.MPI.REPLACE)

    def stop_requested(self) -> bool:
        return self._op(self.STOP, 0, self.MPI.NO_OP) != 0

    def add(self, tasks_done: int, cell_steps: int) -> None:
        if tasks_done:
            self._op(self.DONE, tasks_done, self.MPI.SUM)
        if cell_steps:
            self._op(self.CELLS, cell_steps, self.MPI.SUM)

    def counters(self) -> tuple[int, int]:
        if self.win is None:  # closed: the values read at close()
            return self._final
        return self._op(self.DONE, 0, self.MPI.NO_OP), self._op(self.CELLS, 0, self.MPI.NO_OP)

    def poke(self) -> None:
        """Let MPI progress the other ranks' requests on this rank's window."""
        if self.win is not None:
            self.comm.Iprobe()

    def close(self) -> None:
        """Collective: free the window (after every rank's last access)."""
        self.comm.Barrier()
        self._final = self.counters()
        self.win.Unlock_all()
        self.comm.Barrier()
        self.win.Free()
        self.win = None


# --------------------------------------------------------------------------------------------
# Run-folder preparation (rank 0) and pending tasks
# --------------------------------------------------------------------------------------------
def _resolve(spec_or_path: JobSpec | str | os.PathLike) -> JobSpec:
    if isinstance(spec_or_path, JobSpec):
        return spec_or_path
    return jobspec.load(spec_or_path)


def check_output(spec: JobSpec, run_dir: Path) -> None:
    """Refuse an output folder that holds another job (or unrelated files). Writes nothing."""
    have = taskfile.read_job_json(run_dir)
    want = jobspec.spec_hash(spec)
    if have is not None:
        if have.get("spec_hash") != want:
            raise JobSpecError("output", f"{run_dir} holds a different job (spec hash "
                               f"{str(have.get('spec_hash'))[:12]} != {want[:12]}); "
                               "choose another output folder")
    elif run_dir.exists() and (not run_dir.is_dir() or any(run_dir.iterdir())):
        raise JobSpecError("output", f"{run_dir} exists and is not an spvmpi run folder (no job.json)")


def prepare(spec: JobSpec, run_dir: Path) -> None:
    """Create the run folder and job.json (after :func:`check_output`)."""
    from spvmpi import __version__

    for sub in ("tasks", "checkpoints", "status"):
        (run_dir / sub).mkdir(parents=True, exist_ok=True)
        # temporary files of a killed run (one run per folder at a time: nobody writes them now)
        for tmp in (run_dir / sub).glob(".*.tmp*"):
            tmp.unlink(missing_ok=True)
    if taskfile.read_job_json(run_dir) is None:
        taskfile.write_job_json(run_dir, {"spec_hash": jobspec.spec_hash(spec), "name": spec.name,
                                      "spec": jobspec.canonical(spec), "spvmpi_version": __version__,
                                      "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})


def pending_tasks(tasks: Sequence[Task], run_dir: Path, retry_failed: bool = False,
                  dry_run: bool = False) -> list[Task]:
    """Tasks without a finished task file (failed ones too with ``retry_failed``), largest first.

    A checkpoint left beside a finished task (a kill between the two renames) is removed
    (unless ``dry_run``).
    """
    keep = []
    for t in tasks:
        st = taskfile.task_status(taskfile.task_path(run_dir, t.task_id))
        if st == "done" or (st == "failed" and not retry_failed):
            if not dry_run:
                taskfile.remove_checkpoint(taskfile.checkpoint_path(run_dir, t.task_id))
            continue
        keep.append(t)
    return order_tasks(keep)


def build_summary(spec: JobSpec, tasks: Sequence[Task], run_dir: Path, final: bool,
                  rows: dict[str, dict[str, Any]] | None = None) -> dict[str, int]:
    """Merge the status rows into summary.json/csv; counts of done/failed/pending.

    ``final``: take each status from the task files (authoritative) rather than the rows.
    """
    rows = taskfile.read_rows(run_dir) if rows is None else rows
    out, counts = [], {"done": 0, "failed": 0, "pending": 0, "interrupted": 0}
    for t in tasks:
        row = rows.get(t.task_id)
        st = row["status"] if row else None
        if final:
            st = taskfile.task_status(taskfile.task_path(run_dir, t.task_id))
            if st in ("done", "failed") and (row is None or row.get("status") != st):
                # killed between the task file and its row: rebuild the row from the file
                from spvmpi.ensemble.simulate import row_from_file

                row = row_from_file(t, taskfile.task_path(run_dir, t.task_id))
                taskfile.write_row(run_dir, row)
        if st not in ("done", "failed"):
            ck = taskfile.checkpoint_path(run_dir, t.task_id)
            st = "interrupted" if ck.exists() or ck.with_name(ck.name + ".prev").exists() else "pending"
            row = {"task_id": t.task_id, "status": st, "n_cells": t.n_cells, **t.params,
                   "replica": t.replica, "cost": t.cost}
        counts[st] += 1
        out.append(dict(row, status=st))
    info = {"name": spec.name, "spec_hash": jobspec.spec_hash(spec), "n_tasks": len(tasks),
            "updated": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **counts}
    taskfile.write_summary(run_dir, out, info)
    return counts


# --------------------------------------------------------------------------------------------
# Progress (rank 0, stderr)
# --------------------------------------------------------------------------------------------
def _hms(s: float) -> str:
    if not np.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class _Progress:
    def __init__(self, n_total: int, n_pending: int, cost_pending: int, enabled: bool):
        self.n_total, self.n_prev = n_total, n_total - n_pending
        self.cost, self.enabled, self.t0 = cost_pending, enabled, time.perf_counter()
        self.tty = enabled and sys.stderr.isatty()
        self.last_done, self.last_t = -1, 0.0

    def show(self, done: int, cells: int, force: bool = False, note: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and done == self.last_done and (not self.tty or now - self.last_t < 1.0):
            return
        if force and not self.tty and done == self.last_done and not note:
            return  # the last line already said it
        self.last_done, self.last_t = done, now
        el = now - self.t0
        rate = cells / el if el > 0 else 0.0
        eta = (self.cost - cells) / rate if rate > 0 else float("inf")
        msg = (f"[{self.n_prev + done}/{self.n_total} tasks] {rate:.3g} cell-steps/s, "
               f"elapsed {_hms(el)}, ETA {_hms(max(eta, 0.0))}{note}")
        if self.tty:
            print("\r" + msg + "\033[K", end="" if not force else "\n", file=sys.stderr, flush=True)
        else:
            print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
def _world(comm, use_mpi: bool):
    if comm is not None:
        return comm
    if not use_mpi or os.environ.get("SPVMPI_NO_MPI"):
        return None
    try:
        from mpi4py import MPI
    except Exception:  # noqa: BLE001 - no MPI: run serially
        return None
    return MPI.COMM_WORLD


def _bcast(comm, fn: Callable[[], Any]) -> Any:
    """Run ``fn`` on rank 0 and broadcast the result; a JobSpecError is re-raised on every rank."""
    res: Any = None
    if comm is None or comm.Get_rank() == 0:
        try:
            res = ("ok", fn())
        except JobSpecError as err:
            res = ("err", (err.field, err.message))
    if comm is not None and comm.Get_size() > 1:
        res = comm.bcast(res, root=0)
    if res[0] == "err":
        raise JobSpecError(*res[1])
    return res[1]


def _staged_warmup(comm, schemes: tuple[str, ...]) -> float:
    from spvmpi.ensemble import simulate

    if comm is None or comm.Get_size() == 1:
        return simulate.warmup(schemes)
    from mpi4py import MPI

    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    rank, local = comm.Get_rank(), node.Get_rank()
    spent = 0.0
    for stage in (rank == 0, rank != 0 and local == 0, rank != 0 and local != 0):
        if stage:
            spent = simulate.warmup(schemes)
        comm.Barrier()
    node.Free()
    return spent


@dataclass
class _StopFlag:
    signum: int = 0  # the signal that asked this rank to stop (0: none)


def run_job(spec_or_path: JobSpec | str | os.PathLike, comm=None, *, output: str | os.PathLike | None = None,
            use_mpi: bool = True, progress: bool = True, retry_failed: bool = False,
            poll_seconds: float = 0.2, install_signals: bool = True) -> dict[str, Any]:
    """Run (or resume) a job on ``comm`` (default: MPI world if mpi4py works, else serial).

    Returns on every rank a dict: ``status`` ("complete" | "failed" | "interrupted"),
    ``signal``, ``run_dir``, ``n_tasks``, ``n_run`` (tasks finished now), ``wall_s`` (whole
    call), ``work_s`` (from the first task handed out to the last rank finishing), ``warmup_s``,
    ``ranks``, ``cell_steps`` (integrated now), and on rank 0 ``per_rank`` (list of dicts: rank,
    tasks with their wall and CPU times (``wall_time_s``, ``cpu_s`` of this invocation), busy_s), ``ideal_s`` (sum of task wall times / ranks: compare
    with ``work_s``, the makespan) and ``counts`` (done/failed/pending/interrupted).

    Benchmarks: pass ``comm=MPI.COMM_SELF`` (or ``use_mpi=False``) for one rank and a fresh
    ``output`` folder per timing.
    """
    t_call = time.perf_counter()
    cap_threads(None)
    comm = _world(comm, use_mpi)
    size = comm.Get_size() if comm is not None else 1
    rank = comm.Get_rank() if comm is not None else 0

    def validate():
        nt = os.environ.get("SLURM_NTASKS")
        if nt is not None and nt.isdigit() and int(nt) != size:
            raise JobSpecError("SLURM_NTASKS", f"Slurm started {nt} tasks but the MPI world has {size} "
                               "rank(s): launch with srun --mpi=pmi2/pmix or mpirun from the same MPI "
                               "that mpi4py uses")
        spec = _resolve(spec_or_path)
        run_dir = Path(output if output is not None else spec.output)
        check_output(spec, run_dir)
        prepare(spec, run_dir)
        return spec, str(run_dir)

    spec, run_dir_s = _bcast(comm, validate)
    comm = comm if size > 1 else None
    run_dir = Path(run_dir_s)
    tasks = jobspec.expand(spec)
    h = jobspec.spec_hash(spec)
    pending = _bcast(comm, lambda: [t.task_id for t in pending_tasks(tasks, run_dir, retry_failed)])
    by_id = {t.task_id: t for t in tasks}
    queue_list = [by_id[i] for i in pending]

    stop = _StopFlag()
    old_handlers = {}
    if install_signals:
        def handler(signum, frame):  # noqa: ARG001
            if stop.signum and signum == signal.SIGINT:
                raise KeyboardInterrupt
            stop.signum = signum
        for s in (signal.SIGTERM, signal.SIGUSR1, signal.SIGINT):
            try:
                old_handlers[s] = signal.signal(s, handler)
            except ValueError:  # not the main thread
                break

    warm = _staged_warmup(comm, (spec.scheme,)) if queue_list else 0.0
    cap_threads(None)
    queue = _WindowQueue(comm, len(queue_list)) if comm is not None else _LocalQueue(len(queue_list))
    prog = _Progress(len(tasks), len(queue_list), sum(t.cost for t in queue_list),
                     enabled=progress and rank == 0)
    rate = {"cells_per_s": jobspec.DEFAULT_RATE / 4}
    last_summary = [time.perf_counter()]

    rows_cache: dict[str, dict[str, Any]] = {}
    pending_set = set(pending)

    def new_rows() -> list[dict[str, Any]]:
        """Rows of tasks finished since the last call (only new status files are read)."""
        fresh = []
        for name in sorted(os.listdir(run_dir / "status")):
            tid = name[:-5]
            if not name.endswith(".json") or tid in rows_cache:
                continue
            try:
                row = taskfile.read_row(run_dir, tid)
            except (OSError, ValueError):
                continue
            if row.get("status") in ("done", "failed"):
                rows_cache[tid] = row
                fresh.append(row)
        return fresh

    def show_finished(force=False, line=True):
        if rank != 0:
            return
        done, cells = queue.counters()
        if done != prog.last_done or force:
            for row in new_rows():
                if progress and row["task_id"] in pending_set:
                    extra = f" {row['reason']}" if row.get("reason") else ""
                    print(("\r\033[K" if prog.tty else "") +  # clear the progress line first
                          f"  {row['status']:6s} {row['task_id']} (rank {row.get('rank', '?')}, "
                          f"{row.get('wall_time_s', 0):.1f} s){extra}", file=sys.stderr, flush=True)
        if line:
            prog.show(done, cells, force=force)
        if time.perf_counter() - last_summary[0] > 30.0:
            last_summary[0] = time.perf_counter()
            build_summary(spec, tasks, run_dir, final=False, rows=rows_cache)

    def make_between():
        state = {"t": time.perf_counter()}

        def between(cell_steps: int) -> bool:
            now = time.perf_counter()
            dt = now - state["t"]
            if dt > 0:
                rate["cells_per_s"] = 0.5 * rate["cells_per_s"] + 0.5 * cell_steps / dt
            state["t"] = now
            queue.add(0, cell_steps)
            if rank == 0:
                queue.poke()
                show_finished()
            if stop.signum and not queue.stop_requested():
                queue.request_stop()
            return bool(stop.signum) or queue.stop_requested()
        return between

    def chunk_for(n_cells: int) -> Callable[[], int]:
        seconds = poll_seconds if (rank == 0 and size > 1) else max(2.0, 10 * poll_seconds)
        return lambda: max(1, int(rate["cells_per_s"] * seconds / n_cells))

    from spvmpi.ensemble import simulate

    t_work = time.perf_counter()
    mine: list[dict[str, Any]] = []
    cells_total = 0
    interrupted = False
    while not interrupted:
        if stop.signum or queue.stop_requested():
            interrupted = True
            if stop.signum:
                queue.request_stop()
            break
        i = queue.take()
        if i is None:
            break
        task = queue_list[i]
        cpu0 = time.process_time()
        out = simulate.run_task(task, run_dir, spec_hash=h, between=make_between(),
                                chunk_steps=chunk_for(task.n_cells), rank=rank)
        cpu_s = time.process_time() - cpu0
        cells_total += out.cell_steps
        if out.status == "interrupted":
            interrupted = True
        else:
            queue.add(1, 0)
        mine.append({"task_id": out.task_id, "status": out.status, "wall_time_s": out.wall_time_s,
                     "cpu_s": cpu_s, "reason": out.reason, "cost": task.cost})
        if rank == 0:
            show_finished()
    t_mine = time.perf_counter() - t_work
    # rank 0 keeps serving the window until everyone is done (close() is a barrier)
    if rank == 0 and comm is not None:
        req = comm.Ibarrier()
        while not req.Test():
            show_finished()
            time.sleep(0.05)
    elif comm is not None:
        comm.Ibarrier().Wait()
    work_s = time.perf_counter() - t_work
    queue.close()
    for s, old in old_handlers.items():
        signal.signal(s, old)

    local = {"rank": rank, "tasks": mine, "busy_s": t_mine, "cell_steps": cells_total,
             "interrupted": interrupted, "signal": stop.signum}
    gathered = comm.gather(local, root=0) if comm is not None else [local]
    result: dict[str, Any] = {"run_dir": str(run_dir), "n_tasks": len(tasks), "ranks": size,
                              "warmup_s": warm, "work_s": work_s}
    if rank == 0:
        task_s = sum(t["wall_time_s"] for g in gathered for t in g["tasks"])
        result["ideal_s"] = task_s / size  # perfect balance of the task times measured now
    if rank == 0:
        any_int = any(g["interrupted"] for g in gathered)
        counts = build_summary(spec, tasks, run_dir, final=True)
        show_finished(force=True, line=False)
        if queue_list:
            prog.show(*queue_counters_final(gathered), force=True,
                      note=" (interrupted; rerun the same command to resume)" if any_int else "")
        elif progress:
            print(f"nothing to do: all {len(tasks)} tasks of {run_dir} are finished "
                  f"({counts['done']} done, {counts['failed']} failed)", file=sys.stderr)
        sig = max((g["signal"] for g in gathered), default=0)
        status = "interrupted" if any_int or counts["pending"] or counts["interrupted"] else (
            "failed" if counts["failed"] else "complete")
        result.update(status=status, signal=sig, counts=counts, per_rank=gathered,
                      n_run=sum(1 for g in gathered for t in g["tasks"] if t["status"] != "interrupted"),
                      cell_steps=sum(g["cell_steps"] for g in gathered))
    if comm is not None:
        shared = comm.bcast({k: result.get(k) for k in ("status", "signal", "n_run", "cell_steps")}, root=0)
        result.update(shared)
    result["wall_s"] = time.perf_counter() - t_call
    return result


def queue_counters_final(gathered: list[dict[str, Any]]) -> tuple[int, int]:
    done = sum(1 for g in gathered for t in g["tasks"] if t["status"] in ("done", "failed"))
    return done, sum(g["cell_steps"] for g in gathered)
