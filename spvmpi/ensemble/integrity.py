"""Is a task file or a checkpoint what it claims to be? (pure checks on arrays and attributes)

Every task file and checkpoint carries ``checksums``: the sha256 of each dataset (its dtype,
shape and bytes), and its identity: the job's spec hash and the task's own parameter values.
Before a file is trusted it must pass, in order: its identity (a file of another job or another
task is *foreign*), its checksums (random bytes, a replaced array), and its consistency (array
lengths against the step count, finite values, a known bit generator, a topology that indexes
the cells). Each check returns None or a one-line reason naming what differs.
"""
from __future__ import annotations

import hashlib
import json
from typing import Any, Mapping

import numpy as np

from spvmpi.engine.state import TissueState
from spvmpi.ensemble.jobspec import Task

__all__ = ["digest", "checksums", "checksum_problem", "identity_problem", "expected_series_steps",
           "task_data_problem", "checkpoint_problem", "BIT_GENERATORS"]

#: numpy bit generators a checkpoint may name (the runner uses PCG64)
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


def digest(value: Any) -> str:
    """sha256 of an array's dtype, shape and bytes (strings: of their UTF-8 bytes)."""
    h = hashlib.sha256()
    if isinstance(value, (str, bytes)):
        h.update(b"str:" + (value.encode() if isinstance(value, str) else value))
        return h.hexdigest()
    arr = np.ascontiguousarray(value)
    h.update(f"{arr.dtype.str}{arr.shape}".encode())
    h.update(arr.tobytes())
    return h.hexdigest()


def checksums(groups: Mapping[str, Mapping[str, Any] | None]) -> dict[str, str]:
    """{"group/name": digest} over every dataset of every group (None groups skipped)."""
    return {f"{g}/{k}": digest(v) for g, data in groups.items() if data for k, v in data.items()}


def checksum_problem(stored: Any, groups: Mapping[str, Mapping[str, Any] | None]) -> str | None:
    """Compare the stored checksums (JSON text or dict) with the datasets read back."""
    try:
        want = json.loads(stored) if isinstance(stored, str) else dict(stored)
    except (TypeError, ValueError):
        return "no readable checksums (written by an older spvmpi, or damaged)"
    have = checksums(groups)
    if set(want) != set(have):
        return f"datasets {sorted(set(want) ^ set(have))} missing or unexpected"
    bad = sorted(k for k in want if want[k] != have[k])
    return f"checksum mismatch in {', '.join(bad)}" if bad else None


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        try:
            return float(a) == float(b)
        except (TypeError, ValueError):
            return False
    return a == b


def identity_problem(attrs: Mapping[str, Any], task: Task, spec_hash: str) -> str | None:
    """Does a file belong to this task of this job? Names the first fields that differ."""
    diffs = [f"{k} = {attrs.get(k)!r} in the file, {v!r} in this job" for k, v in task.key.items()
             if not _same(attrs.get(k), v)]
    if attrs.get("spec_hash") != spec_hash:
        diffs.append(f"spec hash {str(attrs.get('spec_hash'))[:12]} in the file, {spec_hash[:12]} "
                     "in this job (another seed, dt, scheme, step counts or observables)")
    return ("foreign file: " + "; ".join(diffs[:3])) if diffs else None


def expected_series_steps(task: Task, upto: int | None = None) -> np.ndarray:
    """Production steps of the series samples before production step ``upto`` (default: all):
    absolute steps that are multiples of ``series_every``."""
    if not task.series or task.series_every <= 0:
        return np.zeros(0, np.int64)
    end = task.production_steps if upto is None else max(0, min(upto, task.production_steps))
    first = (-task.equilibration_steps) % task.series_every
    return np.arange(first, end, task.series_every, dtype=np.int64)


def _records_problem(series: Mapping | None, frames: Mapping | None, task: Task,
                     upto: int | None) -> str | None:
    """Series and frames against the schedule: step arrays, lengths and finite values."""
    want_s = expected_series_steps(task, upto)
    fsteps = np.asarray(task.frame_steps, np.int64)
    want_f = fsteps if upto is None else fsteps[fsteps < upto]
    for name, data, want, fields in (("series", series, want_s, task.series),
                                     ("frames", frames, want_f, task.frame_fields)):
        if not fields:
            continue
        if not data or data.get("step") is None:
            return f"no {name}"
        if not np.array_equal(np.asarray(data["step"]), want):
            return f"{name} hold {len(data['step'])} samples, the schedule {len(want)} up to this step"
        for f in fields:
            arr = data.get(f)
            if arr is None or len(arr) != len(want):
                return f"{name}/{f} has {0 if arr is None else len(arr)} entries, expected {len(want)}"
            if not np.all(np.isfinite(arr)):
                return f"{name}/{f} holds non-finite values"
    return None


def task_data_problem(attrs: Mapping[str, Any], series, frames, task: Task) -> str | None:
    """A finished task file's status and records against its task."""
    status = attrs.get("status")
    if status not in ("done", "failed"):
        return f"unknown status {status!r}"
    if status == "failed":
        return None
    return _records_problem(series, frames, task, None)


def _state_problem(state: Mapping[str, Any], task: Task, step: int) -> str | None:
    """The stored engine state against its task: the :class:`~spvmpi.engine.state.TissueState`
    schema's own check, for the task's N at the checkpoint's step."""
    try:
        st = TissueState.from_arrays(state)
    except (ValueError, TypeError) as err:
        return str(err)
    return st.problem(task.n_cells, step)


def checkpoint_problem(ck: Mapping[str, Any], task: Task, spec_hash: str) -> str | None:
    """Identity, checksums and consistency of a loaded checkpoint {"meta", "state", "acc"}."""
    meta = ck.get("meta")
    if not isinstance(meta, dict):
        return "no metadata"
    ident = identity_problem({**meta.get("key", {}), "spec_hash": meta.get("spec_hash")}, task, spec_hash)
    if ident:
        return ident
    bad = checksum_problem(meta.get("checksums"), {"state": ck.get("state"), "acc": ck.get("acc")})
    if bad:
        return bad
    step = meta.get("step")
    if not isinstance(step, int) or not 0 <= step < task.total_steps:
        return f"step {step!r} outside 0 .. {task.total_steps - 1}"
    try:
        rng = json.loads(meta["rng_state"])
        if rng.get("bit_generator") not in BIT_GENERATORS:
            return f"unknown bit generator {rng.get('bit_generator')!r}"
    except (KeyError, TypeError, ValueError, AttributeError):
        return "no readable random-generator state"
    problem = _state_problem(ck["state"], task, step)
    if problem:
        return problem
    acc = ck["acc"]
    upto = step - task.equilibration_steps
    series = {"step": acc.get("series_step"), **{s: acc.get(f"series_{s}") for s in task.series}}
    frames = {"step": acc.get("frame_step"), **{f: acc.get(f"frame_{f}") for f in task.frame_fields}}
    return _records_problem(series, frames, task, upto)
