"""Run one task with the engine, in checkpointed segments.

``run_task`` owns a task from start (or from its last checkpoint) to its task file. It needs no
MPI: the runner passes a ``between`` callback that is called after every chunk of steps and
may ask it to stop (signals, or rank 0 serving the work queue).

Steps: the tissue's own counter ``tissue.step`` is absolute (equilibration starts at 0); the
task file stores *production* steps (0 = first production state), as ``docs/ARCHITECTURE.md``
says. A record at step s describes the state at s (the engine records, in a call covering
steps s0..s0+n-1, every s due in that range): series cover production steps 0..P-1 (those with
absolute step % series_every == 0); frames may include P, the final state, taken here. Segment boundaries are absolute multiples of ``task.segment_steps``; a checkpoint is
written at each one, and at the chunk where a stop is requested. Chunking does not change the
result: the engine's ``advance`` is bit-identical however the steps are split.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from spvmpi.ensemble import taskfile as taskfile
from spvmpi.ensemble.jobspec import Task

__all__ = ["run_task", "Outcome", "warmup", "task_attrs", "headline", "library_versions", "row_from_file"]


class NonFiniteState(FloatingPointError):
    """The tissue state or a recorded value became NaN/inf."""


@dataclass
class Outcome:
    """What happened to one task in this invocation."""

    task_id: str
    status: str  # "done" | "failed" | "interrupted"
    reason: str = ""
    wall_time_s: float = 0.0  # total over all invocations
    cell_steps: int = 0  # integrated in this invocation
    row: dict[str, Any] = field(default_factory=dict)


def _engine():
    from spvmpi.engine.params import ModelParams  # lazy: keeps the pure edges importable without Numba
    from spvmpi.engine.tissue import Tissue

    return Tissue, ModelParams


def library_versions() -> dict[str, str]:
    import h5py
    import numba

    from spvmpi import __version__

    return {"spvmpi_version": __version__, "numpy_version": np.__version__,
            "numba_version": numba.__version__, "h5py_version": h5py.__version__}


def headline(series: dict[str, np.ndarray] | None, n_cells: int) -> dict[str, float | None]:
    """mean φ, χ_φ = N (⟨φ²⟩ − ⟨φ⟩²) (the SI's definition, with the factor N) and mean q."""
    out: dict[str, float | None] = {"mean_phi": None, "chi_phi": None, "mean_q": None}
    if not series:
        return out
    phi = series.get("phi")
    if phi is not None and len(phi):
        out["mean_phi"] = float(np.mean(phi))
        out["chi_phi"] = float(n_cells * np.var(phi))
    q = series.get("q")
    if q is not None and len(q):
        out["mean_q"] = float(np.mean(q))
    return out


def task_attrs(task: Task) -> dict[str, Any]:
    """Root attributes of a task file that come from the task alone."""
    a: dict[str, Any] = {"task_id": task.task_id, "grid_index": np.asarray(task.grid_index, np.int64),
                         "n_cells": task.n_cells, "box_size": math.sqrt(task.n_cells)}
    a.update({k: float(v) for k, v in task.params.items()})
    a.update({"dt": task.dt, "scheme": task.scheme, "equilibration_steps": task.equilibration_steps,
              "production_steps": task.production_steps, "replica": task.replica,
              "seed_entropy": task.seed_entropy, "spawn_key": np.asarray(task.spawn_key, np.int64),
              "series_every": task.series_every, "observables": list(task.observables)})
    return a


def warmup(schemes: tuple[str, ...] = ("euler",)) -> float:
    """Compile (or load from cache) every engine path a job uses; returns seconds spent."""
    Tissue, ModelParams = _engine()
    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    for scheme in schemes:
        for J in (0.0, 1.0):
            t = Tissue.random(16, seed=0)
            t.advance(ModelParams(p0=3.8, J=J), 2, dt=0.01, rng=rng, scheme=scheme)
            t.advance(ModelParams(p0=3.8, J=J), 2, dt=0.01, rng=rng, scheme=scheme, series_every=1,
                      series=("phi", "q", "energy", "speed"),
                      frame_steps=np.array([3, 4], dtype=np.int64))
            Tissue.from_state(t.state())
    return time.perf_counter() - t0


class _Records:
    """Series and frames recorded so far: kept as lists of chunks, joined only when needed
    (checkpoints and the task file), so a long task never copies its records per chunk."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        self._parts = {k: [np.asarray(v)] for k, v in arrays.items()}

    @classmethod
    def fresh(cls, task: Task) -> "_Records":
        arrays = {"series_step": np.zeros(0, np.int64), "frame_step": np.zeros(0, np.int64)}
        for s in task.series:
            arrays[f"series_{s}"] = np.zeros(0, np.float64)
        if "positions" in task.frame_fields:
            arrays["frame_positions"] = np.zeros((0, task.n_cells, 2), np.float64)
        if "theta" in task.frame_fields:
            arrays["frame_theta"] = np.zeros((0, task.n_cells), np.float64)
        return cls(arrays)

    def append(self, key: str, new) -> None:
        new = np.asarray(new, dtype=self._parts[key][0].dtype)
        if not np.all(np.isfinite(new)):
            raise NonFiniteState(f"non-finite value recorded in {key}")
        if len(new):
            self._parts[key].append(new)

    def arrays(self) -> dict[str, np.ndarray]:
        for k, parts in self._parts.items():
            if len(parts) > 1:
                self._parts[k] = [np.concatenate(parts)]
        return {k: parts[0] for k, parts in self._parts.items()}


def _rng_from(state_json: str) -> np.random.Generator:
    st = json.loads(state_json)
    bg = getattr(np.random, st["bit_generator"])()
    bg.state = st
    return np.random.Generator(bg)


def _rng_json(rng: np.random.Generator) -> str:
    return json.dumps(rng.bit_generator.state)


def run_task(task: Task, run_dir: str | Path, *, spec_hash: str = "",
             between: Callable[[int], bool] | None = None, chunk_steps: Callable[[], int] | None = None,
             rank: int = 0) -> Outcome:
    """Run (or resume) ``task`` and write its task file; returns an :class:`Outcome`.

    ``between(cell_steps_just_done) -> stop?`` is called after each chunk. ``chunk_steps()``
    gives the largest chunk to advance in one engine call (default: to the segment boundary).
    A failure (engine exception, non-finite state) gives a task file with status "failed".
    """
    t_start = time.perf_counter()
    run_dir = Path(run_dir)
    ckpt_path = taskfile.checkpoint_path(run_dir, task.task_id)
    out_path = taskfile.task_path(run_dir, task.task_id)
    eq, total, seg = task.equilibration_steps, task.total_steps, max(1, task.segment_steps)
    frames_abs = np.asarray(task.frame_steps, dtype=np.int64) + eq
    wall_before = 0.0
    done_now = 0
    tissue = None
    try:
        Tissue, ModelParams = _engine()
        params = ModelParams(**task.params)
        ck = taskfile.load_checkpoint(ckpt_path)
        if ck is not None and ck["meta"].get("task_id") == task.task_id \
                and ck["meta"].get("spec_hash") == spec_hash:
            tissue = Tissue.from_state(ck["state"])
            rng = _rng_from(ck["meta"]["rng_state"])
            acc = _Records(ck["acc"])
            wall_before = float(ck["meta"]["wall_time_s"])
        else:
            init_seed, dyn_seq = task.seeds()
            tissue = Tissue.random(task.n_cells, seed=init_seed)
            rng = np.random.default_rng(dyn_seq)
            acc = _Records.fresh(task)

        def checkpoint() -> None:
            meta = {"task_id": task.task_id, "spec_hash": spec_hash, "step": int(tissue.step),
                    "rng_state": _rng_json(rng),
                    "wall_time_s": wall_before + time.perf_counter() - t_start}
            taskfile.save_checkpoint(ckpt_path, tissue.state(), acc.arrays(), meta)

        while True:
            step = int(tissue.step)
            if step >= total:
                # a call covering steps s0..s0+n-1 records those; the last state is taken here
                if task.frame_fields and len(frames_abs) and frames_abs[-1] == total:
                    _record_state_frame(tissue, acc, task, task.production_steps)
                break
            end = min(((step // seg) + 1) * seg, total, eq if step < eq else total)
            if chunk_steps is not None:
                end = min(end, step + max(1, int(chunk_steps())))
            n = end - step
            if step < eq:
                tissue.advance(params, n, dt=task.dt, rng=rng, scheme=task.scheme,
                               series_every=0, series=(), frame_steps=None)
            else:
                fs = frames_abs[(frames_abs >= step) & (frames_abs < end)]
                rec = tissue.advance(params, n, dt=task.dt, rng=rng, scheme=task.scheme,
                                     series_every=task.series_every if task.series else 0,
                                     series=task.series, frame_steps=fs if len(fs) else None)
                _collect(rec, acc, task, eq)
            if not np.all(np.isfinite(tissue.positions)):
                raise NonFiniteState(f"non-finite positions at step {int(tissue.step)}")
            done_now += n * task.n_cells
            stop = between(n * task.n_cells) if between is not None else False
            if end < total and (end % seg == 0 or stop):
                checkpoint()
            if stop and end < total:
                wall = wall_before + time.perf_counter() - t_start
                return Outcome(task.task_id, "interrupted", "stop requested", wall, done_now)
    except (RuntimeError, ArithmeticError, ValueError) as err:  # the engine's failures (and
        # NonFiniteState) fail this task only; anything else is a bug and stops the run
        wall = wall_before + time.perf_counter() - t_start
        attrs = task_attrs(task)
        attrs.update(library_versions())
        attrs.update(_timing(task, wall, tissue, status="failed", reason=f"{type(err).__name__}: {err}"))
        taskfile.write_task(out_path, attrs, None, None)
        taskfile.remove_checkpoint(ckpt_path)
        row = _row(task, attrs, None, rank)
        taskfile.write_row(run_dir, row)
        return Outcome(task.task_id, "failed", attrs["reason"], wall, done_now, row)

    wall = wall_before + time.perf_counter() - t_start
    acc = acc.arrays()
    series = None
    if task.series:
        series = {"step": acc["series_step"], **{s: acc[f"series_{s}"] for s in task.series}}
    frames = None
    if task.frame_fields:
        frames = {"step": acc["frame_step"]}
        for f in task.frame_fields:
            frames[f] = acc[f"frame_{f}"]
    attrs = task_attrs(task)
    attrs["box_size"] = float(getattr(tissue, "box_size", attrs["box_size"]))
    attrs.update(library_versions())
    attrs.update(_timing(task, wall, tissue, status="done", reason=""))
    taskfile.write_task(out_path, attrs, series, frames)
    taskfile.remove_checkpoint(ckpt_path)
    row = _row(task, attrs, series, rank)
    taskfile.write_row(run_dir, row)
    return Outcome(task.task_id, "done", "", wall, done_now, row)


def _timing(task: Task, wall: float, tissue, status: str, reason: str) -> dict[str, Any]:
    counters = dict(getattr(tissue, "counters", {}) or {}) if tissue is not None else {}
    steps = int(tissue.step) if tissue is not None else 0
    out = {"wall_time_s": float(wall),
           "cell_steps_per_s": float(task.n_cells * steps / wall) if wall > 0 else 0.0,
           "status": status, "reason": reason}
    for k in ("flips", "substeps", "rebuilds", *counters):  # every engine counter, cumulative
        out[k] = int(counters.get(k, 0))
    return out


def row_from_file(task: Task, path: str | Path) -> dict[str, Any]:
    """The summary row of a finished task, rebuilt from its task file."""
    data = taskfile.read_task(path)
    return _row(task, data["attrs"], data["series"], rank=-1)


def _row(task: Task, attrs: dict[str, Any], series, rank: int) -> dict[str, Any]:
    row = {"task_id": task.task_id, "status": attrs["status"], "n_cells": task.n_cells,
           **{k: float(v) for k, v in task.params.items()}, "replica": task.replica,
           "wall_time_s": attrs["wall_time_s"], "cell_steps_per_s": attrs["cell_steps_per_s"],
           "rank": rank, "reason": attrs.get("reason", ""), "cost": task.cost}
    row.update(headline(series, task.n_cells))
    return row


def _record_state_frame(tissue, acc: _Records, task: Task, prod_step: int) -> None:
    """Store the current state as a frame (same arithmetic as the engine's recorder)."""
    acc.append("frame_step", np.array([prod_step], np.int64))
    if "positions" in task.frame_fields:
        acc.append("frame_positions", np.asarray(tissue.unwrapped_positions, np.float64)[None])
    if "theta" in task.frame_fields:
        acc.append("frame_theta", np.asarray(tissue.theta, np.float64)[None])


def _collect(rec: dict[str, np.ndarray], acc: _Records, task: Task, eq: int) -> None:
    if task.series:
        acc.append("series_step", np.asarray(rec["series_step"], np.int64) - eq)
        for s in task.series:  # absent when no sample fell in this call
            acc.append(f"series_{s}", rec.get(s, np.zeros(0, np.float64)))
    fstep = rec.get("frame_step")
    if task.frame_fields and fstep is not None and len(fstep):
        acc.append("frame_step", np.asarray(fstep, np.int64) - eq)
        if "positions" in task.frame_fields:
            acc.append("frame_positions", rec["frame_positions"])
        if "theta" in task.frame_fields:
            acc.append("frame_theta", rec["frame_theta"])
