"""What a job will cost before anything is written: tasks, CPU time, memory per task, disk.

Pure and cheap: nothing here expands the task list or the frame schedule (a job of 10^12 tasks
or of 10^9 frames is counted, not built). Refusal bounds (``spvmpi run`` exits 2 beyond them
unless ``--no-limits``): at most :data:`MAX_TASKS` tasks; the largest task's memory times the
ranks of a node within the machine's memory; the run's disk estimate within the free space of
the output's file system. Units: bytes, seconds, cell-steps.
"""
from __future__ import annotations

import functools
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any

from spvmpi.ensemble.jobspec import JobSpec

__all__ = ["MAX_TASKS", "RATE_TABLE", "relative_rate", "engine_rate", "task_cpu_s", "group_cpu_s",
           "count_tasks", "count_frames", "count_series", "task_bytes", "estimate",
           "limit_problems", "machine_memory", "BYTES_PER_CELL_STATE"]

#: most tasks one job may have (one task file, status row and summary line each)
MAX_TASKS = 1_000_000
#: engine memory per cell, bytes: a generous round-up of the state (positions, images, angles,
#: 2N triangles with vertices, shifts, neighbours and opposite corners, ~300 B) plus the
#: per-triangle and per-cell work arrays of the step kernels and a checkpoint's copy
BYTES_PER_CELL_STATE = 4096
#: fixed memory of one rank (Python, NumPy, Numba and the compiled engine), bytes
RANK_OVERHEAD_BYTES = 300 * 2**20


#: CPU seconds of a task beyond its engine steps (set-up, HDF5 writes and checksums, status row,
#: its share of the summaries): 0.036-0.038 s measured on the 2-core development VM on
#: 2026-12-21 with 40 tasks of N = 16 and 10 steps through ``runner.run_job`` (CPU time of
#: the run less its JIT warm-up, over 40); wall time was 0.17-0.20 s per task there while
#: five other sessions shared the two cores. Tiny tasks cost this, not cell-steps / rate.
TASK_OVERHEAD_S = 0.04


#: the engine's measured rate over N (``spvmpi bench``; command, date and machine inside)
RATE_TABLE = Path(__file__).with_name("rate_table.json")


@functools.lru_cache(maxsize=1)
def _rate_table() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(log N, log r(N)/r(N_ref)) of :data:`RATE_TABLE`, sorted by N."""
    table = json.loads(RATE_TABLE.read_text())
    ref = table["reference_n"]
    rates = dict(zip(table["n_cells"], table["cpu_rate"]))
    ns = sorted(rates)
    return tuple(math.log(n) for n in ns), tuple(math.log(rates[n] / rates[ref]) for n in ns)


def relative_rate(n_cells: int) -> float:
    """The engine's rate at N cells over its rate at N = 400 (the table's ``reference_n``):
    log-log interpolation of :data:`RATE_TABLE`, constant beyond its smallest and largest N."""
    import numpy as np

    log_n, log_r = _rate_table()
    return float(np.exp(np.interp(math.log(n_cells), log_n, log_r)))


def engine_rate(n_cells: int, rate: float) -> float:
    """Cell-steps/s per core at N cells when ``rate`` is the rate at N = 400."""
    return rate * relative_rate(n_cells)


def task_cpu_s(n_cells: int, cell_steps: float, rate: float) -> float:
    """CPU seconds of one task of ``cell_steps`` at N cells (``rate``: cell-steps/s at
    N = 400), its engine steps at :func:`engine_rate` plus :data:`TASK_OVERHEAD_S`."""
    return cell_steps / engine_rate(n_cells, rate) + TASK_OVERHEAD_S


def group_cpu_s(spec: JobSpec, rate: float, shard: tuple[int, int] | None = None) -> list[tuple[float, int]]:
    """(CPU seconds of a task, number of tasks) of :func:`cost_groups`, priced by :func:`task_cpu_s`
    at the N of each group (its cost over the steps of a task)."""
    return [(task_cpu_s(c // spec.total_steps, c, rate), k) for c, k in cost_groups(spec, shard)]


def count_tasks(spec: JobSpec) -> int:
    """Number of tasks (exact integer, without expanding the grid)."""
    if spec.points:
        return sum(r for _, r in spec.points) * len(spec.n_cells)
    return math.prod(len(v) for v in spec.grid.values()) * len(spec.n_cells) * spec.replicas


def cost_groups(spec: JobSpec, shard: tuple[int, int] | None = None) -> list[tuple[int, int]]:
    """(cost in cell-steps, number of tasks) of the job's tasks (or a shard's share) in the
    runner's order, largest first, without expanding the grid: every task of one N costs
    N x total steps (:attr:`Task.cost`)."""
    from spvmpi.ensemble.schedule import shard_count

    per_n = count_tasks(spec) // max(len(spec.n_cells), 1)
    out, start = [], 0
    for n in sorted(spec.n_cells, reverse=True):
        out.append((n * spec.total_steps, shard_count(start, per_n, shard)))
        start += per_n
    return out


def count_frames(spec: JobSpec) -> int:
    """Upper bound of the frames per task (exact when only one of every / max_lag is used)."""
    if not spec.frame_fields or not spec.frames.enabled:
        return 0
    f, p = spec.frames, spec.production_steps
    n = p // f.every + 1 if f.every > 0 else 0
    if f.max_lag > 0:
        lags = (math.ceil(math.log10(f.max_lag) * f.per_decade) + 2) if f.max_lag > 1 else 2
        origins = p // f.origin_every + 1 if f.origin_every else 1
        n += min(lags * origins, p + 1)
    return min(n, p + 1)


def count_series(spec: JobSpec) -> int:
    """Series samples per task."""
    if not spec.series or spec.series_every <= 0:
        return 0
    return spec.production_steps // spec.series_every + 1


def task_bytes(spec: JobSpec, n_cells: int) -> dict[str, int]:
    """Memory and disk of one task of N cells: {"records", "state", "memory", "file", "checkpoint"}."""
    per_frame = n_cells * 8 * (2 * ("positions" in spec.frame_fields) + ("theta" in spec.frame_fields))
    records = count_frames(spec) * per_frame + count_series(spec) * 8 * (1 + len(spec.series))
    state = n_cells * BYTES_PER_CELL_STATE
    # a checkpoint joins the records once more while writing: twice the records in memory
    return {"records": records, "state": state, "memory": state + 2 * records,
            "file": records + 16 * 2**10, "checkpoint": 2 * (state + records)}


def estimate(spec: JobSpec, rate: float) -> dict[str, Any]:
    """Totals of the job: tasks, cell-steps, CPU seconds (``rate``: cell-steps/s at N = 400,
    each N at :func:`engine_rate`) plus :data:`TASK_OVERHEAD_S` per task (``overhead_s`` of
    them), memory of the
    largest task, disk of all task files plus the checkpoints of ``ranks`` running tasks."""
    n_tasks = count_tasks(spec)
    per_n = len(spec.n_cells) and n_tasks // len(spec.n_cells)
    steps = spec.equilibration_steps + spec.production_steps
    cell_steps = sum(per_n * n for n in spec.n_cells) * steps
    engine_s = sum(per_n * n * steps / engine_rate(n, rate) for n in spec.n_cells)
    big = task_bytes(spec, max(spec.n_cells))
    disk = sum(per_n * task_bytes(spec, n)["file"] for n in spec.n_cells)
    return {"tasks": n_tasks, "cell_steps": float(cell_steps), "cpu_s": engine_s + n_tasks * TASK_OVERHEAD_S,
            "overhead_s": n_tasks * TASK_OVERHEAD_S,
            "task_memory": big["memory"], "disk": disk, "checkpoint": big["checkpoint"]}


def machine_memory() -> int | None:
    """Physical memory of this machine in bytes (None when unknown)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _written_bytes(run_dir: Path) -> int:
    """Bytes of the task files already in ``run_dir`` (0 for a new folder)."""
    total = 0
    for p in Path(run_dir).expanduser().glob("tasks/*.h5"):
        try:
            total += p.stat().st_size
        except OSError:
            continue
    return total


def _free_disk(path: Path) -> int | None:
    p = Path(path).expanduser().absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def limit_problems(spec: JobSpec, run_dir: Path, ranks_per_node: int, rate: float) -> list[str]:
    """Why the job should not start on this machine (empty: it may)."""
    est = estimate(spec, rate)
    out = []
    if est["tasks"] > MAX_TASKS:
        out.append(f"{est['tasks']:.3g} tasks > {MAX_TASKS:.0e} (split the job)")
    mem = machine_memory()
    need = ranks_per_node * (est["task_memory"] + RANK_OVERHEAD_BYTES)
    if mem is not None and need > mem:
        out.append(f"{ranks_per_node} rank(s) of the largest task need ~{human_bytes(need)} of memory, "
                   f"this machine has {human_bytes(mem)} (fewer frames or cells, or fewer ranks per node)")
    free = _free_disk(run_dir)
    written = _written_bytes(run_dir)
    # task files already in the folder are not charged again; each running task may hold its
    # checkpoint and a new task file beside the old one (an extension renames it into place)
    disk = max(0, est["disk"] - written) + ranks_per_node * (est["checkpoint"] + task_bytes(
        spec, max(spec.n_cells))["file"] * (written > 0))
    if free is not None and disk > free:
        out.append(f"the run needs ~{human_bytes(disk)} more of disk, {human_bytes(free)} are free at {run_dir}")
    return out


def human_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover

