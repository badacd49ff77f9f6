"""Run one task with the engine, in checkpointed segments.

``run_task`` owns a task from start (or from its last checkpoint) to its task file. It needs no
MPI: the runner passes a ``between`` callback that is called after every chunk of steps and
may ask it to stop (signals, or rank 0 serving the work queue).

Steps: the tissue's own counter ``tissue.step`` is absolute (equilibration starts at 0); the
task file stores *production* steps (0 = first production state), as ``docs/ARCHITECTURE.md``
says. A record at step s describes the state at s (the engine records, in a call covering
steps s0..s0+n-1, every s due in that range): series cover production steps 0..P-1 (those with
absolute step % series_every == 0); frames may include P, the final state, taken here.
Segment boundaries are absolute multiples of ``task.segment_steps``; a checkpoint is
written at each one, and at the chunk where a stop is requested. Chunking does not change the
result: the engine's ``advance`` is bit-identical however the steps are split.
"""
from __future__ import annotations

import json
import math
import re
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from spvmpi.ensemble import taskfile as taskfile
from spvmpi.ensemble.jobspec import SERIES_NAMES, Task
from spvmpi.ensemble.taskfile import HEADLINE_FIELDS

__all__ = ["run_task", "Outcome", "StorageError", "InitChanged", "NonFiniteState", "warmup", "task_attrs",
           "headline", "library_versions", "row_from_file"]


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


def library_versions() -> dict[str, Any]:
    """Task-file provenance (:func:`spvmpi.provenance.provenance`: host, MPI size and library,
    Python and library versions) as flat attributes (None: not written, see
    ``taskfile._set_attr``) plus ``provenance``, the same as JSON (None as null); the running
    spvmpi's own ``__version__`` as ``spvmpi_version``."""
    from spvmpi.version import __version__
    from spvmpi.provenance import provenance

    prov = {**provenance(), "spvmpi_version": __version__}
    return {**prov, "provenance": json.dumps(prov, sort_keys=True)}


def headline(series: dict[str, np.ndarray] | None, n_cells: int) -> dict[str, float | None]:
    """Every recorded series' time mean ``mean_<name>`` with its error ``mean_<name>_err``
    (:func:`spvmpi.analysis.stats.time_average`: the standard error from the integrated
    autocorrelation time), and χ_φ = N (⟨φ²⟩ − ⟨φ⟩²) (the SI's definition, with the factor N)
    with ``chi_phi_err`` from the Γ method of the fluctuations
    (:func:`spvmpi.analysis.stats.variance_error`, the analysis' method). None where the series was not recorded or an error is undefined.
    Units: those of each series (:data:`spvmpi.engine.series.SERIES`)."""
    out: dict[str, float | None] = dict.fromkeys(HEADLINE_FIELDS)
    for name, x in (series or {}).items():
        if name == "step" or name not in SERIES_NAMES or not len(x):
            continue
        from spvmpi.analysis.stats import time_average, variance_error  # scipy: on first use

        x = np.asarray(x, dtype=np.float64)
        out[f"mean_{name}"] = float(np.mean(x))
        out[f"mean_{name}_err"] = _finite(time_average(x).err)
        if name == "phi":
            out["chi_phi"] = float(n_cells * np.var(x))
            out["chi_phi_err"] = _finite(variance_error(x, n_cells)["sem"]) if len(x) >= 4 else None
    return out


def _finite(v: float) -> float | None:
    """NaN (too few samples for an error) as None: an empty cell in summary.csv, null in JSON."""
    return float(v) if np.isfinite(v) else None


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

    @classmethod
    def of_task_file(cls, task: Task, data: dict[str, Any]) -> "_Records":
        """The records of a finished task file, to be continued (same keys as :meth:`fresh`)."""
        recs = cls.fresh(task)
        for group, prefix in (("series", "series_"), ("frames", "frame_")):
            for k, v in (data.get(group) or {}).items():
                if prefix + k in recs._parts:
                    recs.append(prefix + k, v)
        return recs

    def last(self, key: str) -> int | None:
        """The last value recorded under ``key`` (a step array), None when empty."""
        part = self._parts[key][-1]
        return int(part[-1]) if len(part) else None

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


class StorageError(OSError):
    """Writing to the run folder failed (disk full, read-only, quota): an error of the run, not
    of the task, so the runner stops the job (which stays resumable) instead of failing tasks."""


class InitChanged(StorageError):
    """The job's ``init`` GSD file no longer has the sha256 taken when the job was parsed (it
    was replaced or damaged during the run): an error of the run, not of the task, so the job
    stops (exit 3, resumable once the original file is back) and no task starts from it."""


@contextmanager
def _storage(what: Path) -> Iterator[None]:
    try:
        yield
    except OSError as err:
        why = err.strerror or str(err)
        hdf5 = re.search(r"error message = '([^']*)'", why)  # HDF5's long text: its C error only
        why = " ".join((hdf5.group(1) if hdf5 else why).split())
        raise StorageError(err.errno, f"cannot write {what}: {why}") from err


@dataclass
class _Progressing:
    """A task under way: the tissue, its random stream, its records, wall time of earlier runs."""

    tissue: Any
    rng: np.random.Generator
    acc: _Records
    wall_before: float = 0.0
    notes: list[str] = field(default_factory=list)


def _start(task: Task, ckpt_path: Path, spec_hash: str) -> _Progressing:
    """From the newest checkpoint that passes its checks, else from the task's seeds."""
    from spvmpi.ensemble.integrity import checkpoint_problem

    Tissue, _ = _engine()
    ck, notes = taskfile.load_checkpoint(ckpt_path, lambda c: checkpoint_problem(c, task, spec_hash))
    for note in notes:
        print(f"warning: task {task.task_id}: checkpoint discarded: {note}", file=sys.stderr, flush=True)
    if ck is not None:
        return _Progressing(Tissue.from_state(ck["state"]), _rng_from(ck["meta"]["rng_state"]),
                            _Records(ck["acc"]), float(ck["meta"]["wall_time_s"]), notes)
    done = _finished_to_extend(task, ckpt_path, spec_hash)
    if done is not None:
        st = dict(done["state"])
        rng = _rng_from(st.pop("rng_state"))
        made = done["attrs"]["production_steps"]
        return _Progressing(Tissue.from_state(st), rng, _Records.of_task_file(task, done),
                            float(done["attrs"].get("wall_time_s", 0.0)),
                            notes + [f"extended from production_steps = {made}"])
    if notes:
        notes.append("restarted from step 0")
    return _Progressing(_initial_tissue(task), np.random.default_rng(task.seeds()[1]),
                        _Records.fresh(task), 0.0, notes)


def _initial_tissue(task: Task):
    """The tissue at step 0: the job's ``init`` frame (its centres, wrapped into the box of side
    √N, and polarities, in a fresh tissue), else uniformly random from the task's own seed."""
    Tissue, _ = _engine()
    if task.init is None:
        return Tissue.random(task.n_cells, seed=task.seeds()[0])
    from spvmpi.io.gsd import read_configuration

    _check_init_hash(task)
    conf = read_configuration(task.init, task.init_frame)  # jobspec checked N and the box
    return Tissue(conf["positions"], math.sqrt(task.n_cells), theta=conf["theta"])


def _check_init_hash(task: Task) -> None:
    """Raise :class:`InitChanged` unless the init file still hashes to ``task.init_sha256``."""
    from spvmpi.ensemble.jobspec import JobSpecError, init_file_sha256

    if task.init_sha256 is None or task.init is None:
        return
    try:
        have = init_file_sha256(Path(task.init))
    except JobSpecError as err:
        raise InitChanged(0, f"{err}; put the job's init file back") from err
    if have != task.init_sha256:
        raise InitChanged(0, f"init: {task.init} changed during the run (sha256 {have[:12]}, the job "
                             f"was parsed with {task.init_sha256[:12]}); no task starts from it: put "
                             "the original back")


def _finished_to_extend(task: Task, ckpt_path: Path, spec_hash: str) -> dict[str, Any] | None:
    """The data of this task's done file of a shorter production, if it passes its checks."""
    from spvmpi.ensemble.runfolder import finished_file, to_extend

    path = taskfile.task_path(ckpt_path.parent.parent, task.task_id)
    if not path.exists():
        return None
    problem, data = finished_file(path, task, spec_hash)
    return data if problem is None and to_extend(data, task) else None


def _advance(run: _Progressing, task: Task, params, step: int, end: int, frames_abs: np.ndarray) -> None:
    """Steps ``step`` .. ``end - 1``; records only in production."""
    eq, n = task.equilibration_steps, end - step
    if step < eq:
        run.tissue.advance(params, n, dt=task.dt, rng=run.rng, scheme=task.scheme,
                           series_every=0, series=(), frame_steps=None)
    else:
        fs = frames_abs[(frames_abs >= step) & (frames_abs < end)]
        rec = run.tissue.advance(params, n, dt=task.dt, rng=run.rng, scheme=task.scheme,
                                 series_every=task.series_every if task.series else 0,
                                 series=task.series, frame_steps=fs if len(fs) else None)
        _collect(rec, run.acc, task, eq)
    if not np.all(np.isfinite(run.tissue.positions)):
        raise NonFiniteState(f"non-finite positions at step {int(run.tissue.step)}")


def _integrate(run: _Progressing, task: Task, ckpt_path: Path, spec_hash: str, t_start: float,
               between, chunk_steps) -> tuple[bool, int]:
    """Advance to the end, checkpointing at segment ends and on a stop: (stopped?, cell-steps)."""
    _, ModelParams = _engine()
    params = ModelParams(**task.params)
    eq, total, seg = task.equilibration_steps, task.total_steps, max(1, task.segment_steps)
    frames_abs = np.asarray(task.frame_steps, dtype=np.int64) + eq
    last = run.acc.last("frame_step")  # a continued task holds its frames up to here already
    if last is not None:
        frames_abs = frames_abs[frames_abs > last + eq]
    done_now = 0
    while True:
        step = int(run.tissue.step)
        if step >= total:
            # a call covering steps s0..s0+n-1 records those; the last state is taken here
            if task.frame_fields and len(frames_abs) and frames_abs[-1] == total:
                _record_state_frame(run.tissue, run.acc, task, task.production_steps)
            return False, done_now
        end = min(((step // seg) + 1) * seg, total, eq if step < eq else total)
        if chunk_steps is not None:
            end = min(end, step + max(1, int(chunk_steps())))
        _advance(run, task, params, step, end, frames_abs)
        done_now += (end - step) * task.n_cells
        stop = between((end - step) * task.n_cells) if between is not None else False
        if end < total and (end % seg == 0 or stop):
            meta = {"task_id": task.task_id, "spec_hash": spec_hash, "key": task.key,
                    "step": int(run.tissue.step), "rng_state": _rng_json(run.rng),
                    "wall_time_s": run.wall_before + time.perf_counter() - t_start}
            with _storage(ckpt_path):
                taskfile.save_checkpoint(ckpt_path, run.tissue.state().arrays(), run.acc.arrays(), meta)
        if stop and end < total:
            return True, done_now


def run_task(task: Task, run_dir: str | Path, *, spec_hash: str = "",
             between: Callable[[int], bool] | None = None, chunk_steps: Callable[[], int] | None = None,
             rank: int = 0) -> Outcome:
    """Run (or resume) ``task`` and write its task file; returns an :class:`Outcome`.

    ``between(cell_steps_just_done) -> stop?`` is called after each chunk. ``chunk_steps()``
    gives the largest chunk to advance in one engine call (default: to the segment boundary).
    Any exception inside the task (an engine failure, a non-finite state, MemoryError, ...)
    gives a task file with status "failed" and the reason; only :class:`StorageError` (the run
    folder cannot be written) propagates, for the runner to stop the job.
    """
    t_start = time.perf_counter()
    run_dir = Path(run_dir)
    ckpt_path = taskfile.checkpoint_path(run_dir, task.task_id)
    run = None
    try:
        run = _start(task, ckpt_path, spec_hash)
        stopped, done_now = _integrate(run, task, ckpt_path, spec_hash, t_start, between, chunk_steps)
    except StorageError:
        raise
    except Exception as err:  # noqa: BLE001 - fails this task only (the job goes on)
        wall = (run.wall_before if run else 0.0) + time.perf_counter() - t_start
        return _write_result(task, run_dir, spec_hash, wall, run, rank, f"{type(err).__name__}: {err}")
    wall = run.wall_before + time.perf_counter() - t_start
    if stopped:
        return Outcome(task.task_id, "interrupted", "stop requested", wall, done_now)
    out = _write_result(task, run_dir, spec_hash, wall, run, rank, "")
    out.cell_steps = done_now
    return out


def _write_result(task: Task, run_dir: Path, spec_hash: str, wall: float, run: _Progressing | None,
                  rank: int, reason: str) -> Outcome:
    """The task file (done, or failed with ``reason``), its status row; the checkpoint goes."""
    tissue = run.tissue if run is not None else None
    series = frames = state = None
    if not reason:  # a finished task: its run and tissue are there
        assert run is not None and tissue is not None
        state = {**tissue.state().arrays(), "rng_state": _rng_json(run.rng)}
        acc = run.acc.arrays()
        if task.series:
            series = {"step": acc["series_step"], **{s: acc[f"series_{s}"] for s in task.series}}
        if task.frame_fields:
            frames = {"step": acc["frame_step"], **{f: acc[f"frame_{f}"] for f in task.frame_fields}}
    status = "failed" if reason else "done"
    attrs = task_attrs(task)
    attrs["spec_hash"] = spec_hash
    if tissue is not None and not reason:
        attrs["box_size"] = float(getattr(tissue, "box_size", attrs["box_size"]))
    attrs.update(library_versions())
    attrs.update(_timing(task, wall, tissue, status=status, reason=reason))
    if run is not None and run.notes:
        attrs["notes"] = "; ".join(run.notes)
    out_path = taskfile.task_path(run_dir, task.task_id)
    with _storage(out_path):
        taskfile.write_task(out_path, attrs, series, frames, state)
        taskfile.remove_checkpoint(taskfile.checkpoint_path(run_dir, task.task_id))
        row = _row(task, attrs, series, rank)
        taskfile.write_row(run_dir, row)
    return Outcome(task.task_id, status, reason, wall, 0, row)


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
           "rank": rank, "reason": attrs.get("reason", ""), "cost": task.cost,
           "production_steps": attrs["production_steps"]}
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
