"""A job's identity: its canonical form and spec hash, task ids and random seeds (pure).

What enters the identity is declared per field in :data:`spvmpi.ensemble.fields.FIELDS` (role
``hash``, ``extend``, ``grid`` or ``none``). Existing run folders depend on every rule here:
the spec hash in ``job.json``, the task ids (file names) and the seeds of each task
(``tests/unit/test_identity_golden.py`` pins them for every job in ``jobs/``; a change must
bump :data:`FOLDER_FORMAT`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import json
from typing import Any, Mapping

import numpy as np

from spvmpi.ensemble.fields import (
    EXTEND, GRID, MODEL_PARAMS, NONE, REQUIRED_PARAMS, FrameSchedule, JobSpec, JobSpecError,
    attrs_with_role, role_of,
)
from spvmpi.ensemble.frames import frame_steps

__all__ = [
    "canonical_value", "VALUE_DIGITS", "VALUE_ULPS",
    "NOT_RESULTS", "GRID_FIELDS", "EXTENDABLE", "FOLDER_FORMAT", "canonical", "from_canonical",
    "settings", "identity_settings", "spec_hash", "settings_diff", "growth_problem", "key_words",
    "value_tag", "task_id_of", "seed_sequence", "seed_key", "READABLE_FORMATS", "SEED_RULES",
    "DYNAMICS_SETTINGS", "RECORDING_SETTINGS",
]

#: JobSpec attributes that do not change any result: left out of the canonical form
NOT_RESULTS = attrs_with_role(NONE)
#: JobSpec attributes that say which tasks a job has, not how each is run: a job that changes
#: only these (more p0 or J values, more replicas) extends a run folder instead of conflicting
GRID_FIELDS = attrs_with_role(GRID)
#: settings a job may change on an existing run folder: production may only grow (finished
#: tasks are continued), and the frame schedule must keep the finished tasks' frames
#: (:func:`growth_problem`); they are not part of :func:`spec_hash`
EXTENDABLE = attrs_with_role(EXTEND)
#: version of the run-folder layout; 2: tasks keyed and seeded by their parameter values;
#: 3: the spec hash leaves out :data:`EXTENDABLE`, task files keep their final state;
#: 4: the seeds also derive from the settings that change the dynamics (:data:`SEED_RULES`)
FOLDER_FORMAT = 4
#: formats this version reads and grows; a folder keeps its own format and seed rule
READABLE_FORMATS = (3, 4)
#: seed derivation of each readable format (the JobSpec's ``seed_rule``)
SEED_RULES = {
    3: "the root seed and the task's own values (N, model parameters, replica)",
    4: "the root seed, the task's own values and DYNAMICS_SETTINGS (dt, scheme, equilibration "
       "steps, initial configuration)",
}
#: settings of role ``hash`` that change the trajectory of a task: under seed rule 4 they enter
#: its seeds, so two jobs that differ in any of them draw independent streams. The other
#: ``hash`` settings (RECORDING_SETTINGS) only choose what is recorded: the engine draws no random
#: number for a record, so the same streams give the same trajectory whatever is recorded.
DYNAMICS_SETTINGS = ("dt", "scheme", "equilibration_steps", "init_sha256", "init_frame")
RECORDING_SETTINGS = ("seed", "series_every", "observables", "seed_rule")


def _plain(value: Any) -> Any:
    """A field value as JSON types; a dataclass value without its fields at their defaults."""
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not _at_default(f, getattr(value, f.name))}
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _at_default(f: dataclasses.Field, value: Any) -> bool:
    if f.default is not dataclasses.MISSING:
        return value == f.default
    if f.default_factory is not dataclasses.MISSING:
        return value == f.default_factory()
    return False


def canonical(spec: JobSpec) -> dict[str, Any]:
    """Everything that determines the results, as plain JSON types: no attribute of role
    ``none`` (output, segment length, name, init path), and none (nor frames key) at its
    declared default."""
    return {f.name: _plain(getattr(spec, f.name)) for f in dataclasses.fields(spec)
            if role_of(f.name) != NONE and not _at_default(f, getattr(spec, f.name))}


def from_canonical(d: Mapping[str, Any], output: str, name: str = "job") -> JobSpec:
    """The JobSpec of a canonical form (as kept in ``job.json``); inverse of :func:`canonical`."""
    d = dict(d)
    d["grid"] = {k: tuple(float(x) for x in d["grid"][k]) for k in MODEL_PARAMS}  # grid order
    d["n_cells"] = tuple(int(x) for x in d["n_cells"])
    d["frames"] = FrameSchedule(**d.get("frames", {}))
    if "observables" in d:
        d["observables"] = tuple(d["observables"])
    if "points" in d:
        d["points"] = tuple((tuple(float(x) for x in vals), int(r)) for vals, r in d["points"])
    return JobSpec(**d, output=output, name=name)


def settings(spec: JobSpec) -> dict[str, Any]:
    """The canonical form without the grid: what every task of the job shares."""
    return {k: v for k, v in canonical(spec).items() if k not in GRID_FIELDS}


def identity_settings(settings_: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`settings` without :data:`EXTENDABLE`: what a finished task must share with a job
    to count as (a prefix of) its result."""
    return {k: v for k, v in settings_.items() if k not in EXTENDABLE}


def spec_hash(spec: JobSpec) -> str:
    """sha256 (hex) of :func:`identity_settings`: equal for two jobs whose common tasks give
    the same results up to the shorter production."""
    blob = json.dumps(identity_settings(settings(spec)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def settings_diff(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """Names of the identity settings (:func:`identity_settings`) that differ between two
    :func:`settings` dicts (defaults omitted)."""
    a, b = identity_settings(a), identity_settings(b)
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def growth_problem(old: JobSpec, new: JobSpec) -> JobSpecError | None:
    """Why ``new`` cannot continue the finished tasks of ``old`` (same :func:`spec_hash`), or
    None: production may only grow, and ``new``'s frames up to ``old``'s last production step
    must be exactly ``old``'s (frames already stored are kept, none can be added before it)."""
    p_old, p_new = old.production_steps, new.production_steps
    if p_new < p_old:
        return JobSpecError("production_steps", f"may only grow on an existing run folder: it holds "
                            f"{p_old} production steps per task, this job asks for {p_new}")
    if not (old.frame_fields or new.frame_fields):
        return None
    have = set(frame_steps(old.frames, p_old)) if old.frame_fields else set()
    want = {s for s in (frame_steps(new.frames, p_new) if new.frame_fields else ()) if s <= p_old}
    if have != want:
        lost, extra = sorted(have - want)[:5], sorted(want - have)[:5]
        return JobSpecError("frames", f"this schedule (production_steps = {p_new}) must contain the "
                            f"finished tasks' frames and add none up to their production step {p_old}: "
                            f"missing {lost}, new {extra}; use another output folder")
    return None


def key_words(key: Mapping[str, Any]) -> tuple[int, ...]:
    """Four 32-bit words of the sha256 of a task key (floats by their shortest exact repr)."""
    blob = json.dumps(dict(key), sort_keys=True, separators=(",", ":")).encode()
    d = hashlib.sha256(blob).digest()
    return tuple(int.from_bytes(d[4 * i:4 * i + 4], "little") for i in range(4))


def seed_key(key: Mapping[str, Any], rule: int, dynamics: Mapping[str, Any]) -> dict[str, Any]:
    """What a task's seeds derive from, besides the root seed: under rule 3 its own values
    ``key``; under rule 4 also ``{"dynamics": {setting: value}}`` of :data:`DYNAMICS_SETTINGS`
    (every one, at its default too, so the rule does not depend on what a job file spells
    out)."""
    if rule == 3:
        return dict(key)
    if rule == 4:
        return {**key, "dynamics": {k: dynamics[k] for k in DYNAMICS_SETTINGS}}
    raise ValueError(f"seed_rule must be one of {sorted(SEED_RULES)}, got {rule!r}")


def seed_sequence(seed: int, key: Mapping[str, Any]) -> np.random.SeedSequence:
    """Root of a task's random streams: the job's root ``seed`` and the task's own parameter
    values ``key`` (never its rank, order or place in the grid)."""
    return np.random.SeedSequence(entropy=seed, spawn_key=key_words(key))


#: significant digits of the decimal a grid value is snapped to (:func:`canonical_value`)
VALUE_DIGITS = 12
#: how close (in units in the last place) a value must be to that decimal to be snapped
VALUE_ULPS = 4


def canonical_value(x: float) -> float:
    """An axis value as a job holds it: a value within :data:`VALUE_ULPS` ulps of a decimal of
    :data:`VALUE_DIGITS` significant digits is that decimal, so that ``linspace(2.5, 2.9, 5)``'s
    2.9000000000000004 and a typed 2.9 are one point (one task id, one seed); any other value
    (as typed, or a genuine fraction such as linspace(3.4, 4.3, 31)'s 3.519354838709677) is
    kept exactly, so that no existing task id changes. The one rounding of grids, of their
    growth and of the refine rounds (:func:`spvmpi.refine.plan.canon`)."""
    x = float(x)
    y = float(f"{x:.{VALUE_DIGITS}g}")
    return y if abs(x - y) <= VALUE_ULPS * math.ulp(x) else x


def value_tag(x: float) -> str:
    """A parameter value as it appears in a task id: its shortest exact repr, no trailing ``.0``."""
    r = repr(float(x))
    return r[:-2] if r.endswith(".0") else r


def task_id_of(n_cells: int, params: Mapping[str, float], replica: int) -> str:
    """``N{N}_p0={p0}_J={J}`` plus ``_{name}={value}`` for each other parameter away from its
    default, then ``_r{replica}``: the task's values, unambiguous in a file name."""
    parts = [f"N{n_cells}"]
    for name, value in params.items():
        if name in REQUIRED_PARAMS or value != MODEL_PARAMS[name]:
            parts.append(f"{name}={value_tag(value)}")
    return "_".join(parts + [f"r{replica}"])
