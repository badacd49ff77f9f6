"""Job specifications: TOML file -> validated :class:`JobSpec` -> list of :class:`Task`.

Everything here is pure: no MPI, no engine, no files written. Units are the engine's: length
√A0, time 1/(μ K_A A0); step counts are integers (the time of step s is ``s * dt``).

A job file is flat TOML (keys may also be grouped in optional ``[model]``, ``[system]`` and
``[run]`` tables); see ``docs/RUNNER.md`` for the full reference. Each model parameter is a
scalar, a list, ``{start, stop, num}`` (inclusive linspace) or ``{start, stop, step}`` (a range
whose stop is included when it falls on the grid, within 1e-9 of a step).
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from spvmpi.engine.params import ModelParams, stiffness_problem
from spvmpi.engine.schemes import names as scheme_names
from spvmpi.engine.series import names as series_names
from spvmpi.observables import OBSERVABLES

import tomllib as _toml  # Python >= 3.11 (pyproject requires-python)

__all__ = [
    "JobSpecError", "JobSpec", "Task", "FrameSchedule", "OBSERVABLES", "MODEL_PARAMS",
    "load", "parse", "expand", "frame_steps", "spec_hash", "canonical", "default_schemes", "settings",
    "settings_diff", "task_id_of", "from_canonical", "FOLDER_FORMAT", "warnings", "MAX_AXIS",
    "EXTENDABLE", "growth_problem",
]

#: Engine speed used for cost estimates and default segment lengths, cell-steps per second per
#: core: a deliberately low figure, below the `spvmpi bench` medians at N = 400 on the 2-core
#: development machine (docs/BENCH.md), so that estimates err on the long side.
DEFAULT_RATE = 3.2e6
#: CPU rate of the public reference code cellGPU, for comparison (cell-steps/s per core).
CELLGPU_RATE = 7.0e5
#: Most values one grid axis or ``replicas`` may have (a range of 10^12 values is refused here,
#: before anything is built; the whole job is bounded by ``estimate.MAX_TASKS``)
MAX_AXIS = 1_000_000
#: Wall-clock target of one checkpointed segment when ``segment_steps`` is not given, seconds.
SEGMENT_SECONDS = 60.0


class JobSpecError(ValueError):
    """A bad job file. ``str(err)`` is ``"<field>: <message>"``."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


# --------------------------------------------------------------------------------------------
# Model parameters and observables
# --------------------------------------------------------------------------------------------
#: Model parameters a job must give (no default): the two axes of the paper's phase diagram.
REQUIRED_PARAMS = ("p0", "J")


def _model_params() -> dict[str, float | None]:
    """Model parameters in grid order with their defaults, read from :class:`ModelParams` (the
    one declaration of their defaults and allowed ranges); None for :data:`REQUIRED_PARAMS`."""
    return {f.name: (None if f.name in REQUIRED_PARAMS else float(f.default))
            for f in dataclasses.fields(ModelParams)}


#: Model parameters in grid order -> default (paper values; None: required).
MODEL_PARAMS: dict[str, float | None] = _model_params()


def param_problem(name: str, value: float) -> str | None:
    """Why ``value`` is not allowed for model parameter ``name`` (ModelParams' own rule), or None."""
    try:
        ModelParams(**{"p0": 1.0, name: value})
    except ValueError as err:
        return str(err).removeprefix(f"ModelParams.{name} ")
    return None


#: Smallest N a job accepts. The engine tessellates from ``tissue.MIN_CELLS`` = 4 cells on, but
#: below 16 cells (a box of 4 × 4 cell diameters) a cell's neighbour shell wraps onto its own
#: periodic images, so the observables of the paper's model are not meaningful there.
JOB_MIN_CELLS = 16

SERIES_NAMES = series_names()


def default_schemes() -> tuple[str, ...]:
    """Step-scheme names the engine accepts (:data:`spvmpi.engine.schemes.SCHEMES`)."""
    return scheme_names()


# --------------------------------------------------------------------------------------------
# Data classes
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrameSchedule:
    """When frames are stored, in production steps (0 = first production state).

    ``every``: linear spacing (0 = off). ``origin_every``/``max_lag``/``per_decade``: log-spaced
    lags 0, 1, ..., max_lag (``per_decade`` per factor 10) after each origin 0, origin_every, ...
    (origin_every = 0 means a single origin at 0; max_lag = 0 = off).
    """

    every: int = 0
    origin_every: int = 0
    max_lag: int = 0
    per_decade: int = 10

    @property
    def enabled(self) -> bool:
        return self.every > 0 or self.max_lag > 0


@dataclass(frozen=True)
class JobSpec:
    """A validated job. Grid axes: ``n_cells`` then MODEL_PARAMS order, then replicas.

    Fields with a default are left out of :func:`canonical` while at that default, so a new
    field added here with a default (the value every older job implicitly had) leaves the
    spec hash of every existing run folder unchanged (``docs/RUNNER.md``, "Adding a job field").
    """

    grid: Mapping[str, tuple[float, ...]]  # model parameter -> values
    n_cells: tuple[int, ...]
    seed: int
    production_steps: int
    series_every: int
    output: str
    name: str = "job"
    replicas: int = 1
    dt: float = 0.01
    scheme: str = "euler"
    equilibration_steps: int = 0
    frames: FrameSchedule = FrameSchedule()
    observables: tuple[str, ...] = ("phi", "chi_phi", "q")
    segment_steps: int | None = None  # None: ~SEGMENT_SECONDS at DEFAULT_RATE
    init: str | None = None  # GSD file every task starts from (absolute path; not a result)
    init_frame: int = -1  # its frame
    init_sha256: str | None = None  # the file's content hash: part of the job's identity
    #: explicit parameter points instead of the product of ``grid``: each a tuple of model
    #: parameter values in MODEL_PARAMS order and its replica count (``grid`` then holds the
    #: sorted values of each parameter, ``replicas`` the largest count). Set by programs that
    #: choose their points, the refine mode (one spec per round); not a job-file key.
    points: tuple[tuple[tuple[float, ...], int], ...] = ()

    @property
    def series(self) -> tuple[str, ...]:
        """Engine series the observables need, in SERIES_NAMES order."""
        need = {s for o in self.observables for s in OBSERVABLES[o].series}
        return tuple(s for s in SERIES_NAMES if s in need)

    @property
    def frame_fields(self) -> tuple[str, ...]:
        need = {f for o in self.observables for f in OBSERVABLES[o].frames}
        return tuple(f for f in ("positions", "theta") if f in need)

    @property
    def total_steps(self) -> int:
        return self.equilibration_steps + self.production_steps


@dataclass(frozen=True)
class Task:
    """One simulation of the grid: parameters, grid indices, seed and cost."""

    task_id: str
    grid_index: tuple[int, ...]  # place in this job's grid (i_N, i_p0, ..., i_mu, replica); not identity
    n_cells: int
    params: Mapping[str, float]  # p0, J, v0, Dr, KA, KP, A0, mu
    replica: int
    seed_entropy: int
    dt: float
    scheme: str
    equilibration_steps: int
    production_steps: int
    series_every: int
    series: tuple[str, ...]
    frame_fields: tuple[str, ...]
    frame_steps: tuple[int, ...] = field(repr=False)  # production steps
    observables: tuple[str, ...] = ()
    segment_steps: int = 0
    init: str | None = None  # GSD file of the initial configuration (None: random, from the seeds)
    init_frame: int = -1

    @property
    def key(self) -> dict[str, Any]:
        """The task's own parameter values: what it is, whatever job or grid it came from."""
        return {"n_cells": self.n_cells, **{k: float(v) for k, v in self.params.items()},
                "replica": self.replica}

    @property
    def spawn_key(self) -> tuple[int, ...]:
        """Four 32-bit words of the sha256 of :attr:`key`: the task's place among the root
        seed's streams, from its parameter values alone (not from the grid it came from)."""
        return key_words(self.key)

    @property
    def seed_sequence(self) -> np.random.SeedSequence:
        """Root of this task's random streams; depends only on the root seed and the task's
        parameter values (so a grown grid keeps every existing task's streams)."""
        return np.random.SeedSequence(entropy=self.seed_entropy, spawn_key=self.spawn_key)

    def seeds(self) -> tuple[int, np.random.SeedSequence]:
        """(integer seed for the initial positions, SeedSequence for the dynamics rng)."""
        init, dyn = self.seed_sequence.spawn(2)
        return int(init.generate_state(1, np.uint64)[0]), dyn

    @property
    def total_steps(self) -> int:
        return self.equilibration_steps + self.production_steps

    def shortened(self, production_steps: int) -> "Task":
        """This task as a job with only ``production_steps`` of production ran it: the same
        streams, series and the frames up to that step (a finished task file of a shorter job)."""
        return dataclasses.replace(self, production_steps=int(production_steps),
                                   frame_steps=tuple(s for s in self.frame_steps if s <= production_steps))

    @property
    def cost(self) -> int:
        """Cell-steps: N x total steps."""
        return self.n_cells * self.total_steps


# --------------------------------------------------------------------------------------------
# Parsing and validation
# --------------------------------------------------------------------------------------------
_TOP_KEYS = {
    "name", "n_cells", "replicas", "seed", "dt", "scheme", "equilibration_steps",
    "production_steps", "segment_steps", "series_every", "frames", "observables", "output",
    "init", "init_frame", *MODEL_PARAMS,
}
_FRAME_KEYS = {"every", "origin_every", "max_lag", "per_decade"}
#: optional grouping tables: ``[model] p0 = ...`` is the same as a top-level ``p0 = ...``
_SECTIONS = {
    "model": set(MODEL_PARAMS),
    "system": {"n_cells", "replicas", "init", "init_frame"},
    "run": {"name", "seed", "dt", "scheme", "equilibration_steps", "production_steps",
            "segment_steps", "series_every", "observables", "output"},
}


def _flatten(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Merge the optional [model]/[system]/[run] tables into the top level."""
    flat = {k: v for k, v in raw.items() if k not in _SECTIONS}
    for sec, allowed in _SECTIONS.items():
        if sec not in raw:
            continue
        table = raw[sec]
        if not isinstance(table, dict):
            raise JobSpecError(sec, f"must be a table of {', '.join(sorted(allowed))}")
        for k, v in table.items():
            if k not in allowed:
                raise _unknown(k, allowed, f"{sec}.")
            if k in flat:
                raise JobSpecError(f"{sec}.{k}", "given twice (also at the top level or in another table)")
            flat[k] = v
    return flat


def _unknown(key: str, allowed: set[str], where: str = "") -> JobSpecError:
    close = difflib.get_close_matches(key, sorted(allowed), n=1, cutoff=0.6)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return JobSpecError(f"{where}{key}", f"unknown key{hint} (allowed: {', '.join(sorted(allowed))})")


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_num(x: Any) -> bool:
    return (isinstance(x, (int, float)) and not isinstance(x, bool)) and math.isfinite(x)


def _number(name: str, x: Any, what: str = "must be a finite number") -> None:
    """Refuse a non-number, naming a non-finite one (nan, inf) as such."""
    if isinstance(x, float) and not math.isfinite(x):
        raise JobSpecError(name, f"{what}, got {x!r}")
    if not _is_num(x):
        raise JobSpecError(name, f"{what}, got {x!r} ({type(x).__name__})")


def _int(raw: Mapping, key: str, default: int | None, lo: int, where: str = "") -> int:
    name = f"{where}{key}"
    if key not in raw:
        if default is None:
            raise JobSpecError(name, "required (an integer >= %d)" % lo)
        return default
    v = raw[key]
    if not _is_int(v):
        raise JobSpecError(name, f"must be an integer >= {lo}, got {v!r} ({type(v).__name__})")
    if v < lo:
        raise JobSpecError(name, f"must be an integer >= {lo}, got {v}")
    return int(v)


def _values(name: str, v: Any) -> tuple[float, ...]:
    """Scalar, list, {start, stop, num} or {start, stop, step} -> tuple of floats."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        _number(name, v)
        return (float(v),)
    if isinstance(v, list):
        if not v:
            raise JobSpecError(name, "empty list: the grid would be empty")
        for x in v:
            _number(name, x, "list entries must be finite numbers")
        if len(v) > MAX_AXIS:
            raise JobSpecError(name, f"{len(v)} values > {MAX_AXIS}")
        return tuple(float(x) for x in v)
    if isinstance(v, dict):
        keys = set(v)
        if keys == {"start", "stop", "num"}:
            if not (_is_num(v["start"]) and _is_num(v["stop"])):
                raise JobSpecError(name, "start and stop must be finite numbers")
            if not _is_int(v["num"]) or not 1 <= v["num"] <= MAX_AXIS:
                raise JobSpecError(f"{name}.num", f"must be an integer in [1, {MAX_AXIS}], got {v['num']!r}")
            return tuple(float(x) for x in np.linspace(v["start"], v["stop"], v["num"]))
        if keys == {"start", "stop", "step"}:
            if not all(_is_num(v[k]) for k in keys):
                raise JobSpecError(name, "start, stop and step must be finite numbers")
            start, stop, step = float(v["start"]), float(v["stop"]), float(v["step"])
            if step <= 0 or stop < start:
                raise JobSpecError(f"{name}.step", "need step > 0 and stop >= start")
            n_float = (stop - start) / step
            if not n_float < MAX_AXIS:
                raise JobSpecError(f"{name}.step", f"the range has more than {MAX_AXIS} values")
            n = int(math.floor(n_float + 1e-9)) + 1
            return tuple(float(start + i * step) for i in range(n))
        for k in keys - {"start", "stop", "num", "step"}:
            raise _unknown(k, {"start", "stop", "num", "step"}, f"{name}.")
        raise JobSpecError(name, "a range table needs {start, stop, num} or {start, stop, step}")
    raise JobSpecError(
        name, f"must be a number, a list of numbers, or a range table, got {type(v).__name__}")


def _grid(raw: Mapping[str, Any]) -> dict[str, tuple[float, ...]]:
    """The model-parameter axes, each checked against ModelParams' rules."""
    grid: dict[str, tuple[float, ...]] = {}
    for pname, default in MODEL_PARAMS.items():
        if pname not in raw:
            if default is None:
                rule = param_problem(pname, -1.0).split(",")[0].removeprefix("must be ")
                raise JobSpecError(pname, f"required (a number {rule}, a list or a range)")
            grid[pname] = (default,)
            continue
        vals = _values(pname, raw[pname])
        for x in (min(vals), max(vals)):  # ModelParams' rules are bounds: the extremes decide
            problem = param_problem(pname, x)
            if problem:
                raise JobSpecError(pname, problem)
        if len(set(vals)) != len(vals):
            raise JobSpecError(pname, "values must be distinct")
        grid[pname] = vals
    return grid


def _n_cells(raw: Mapping[str, Any]) -> tuple[int, ...]:
    if "n_cells" not in raw:
        raise JobSpecError("n_cells", f"required (a list of integers >= {JOB_MIN_CELLS})")
    nc = raw["n_cells"]
    nc = [nc] if _is_int(nc) else nc
    if not isinstance(nc, list) or not all(_is_int(x) for x in nc):
        raise JobSpecError("n_cells", f"must be a list of integers >= {JOB_MIN_CELLS}, got {raw['n_cells']!r}")
    if not nc:
        raise JobSpecError("n_cells", "empty list: the grid would be empty")
    if any(x < JOB_MIN_CELLS for x in nc):
        raise JobSpecError("n_cells", f"must be integers >= {JOB_MIN_CELLS}, got {min(nc)}")
    if len(set(nc)) != len(nc) or len(nc) > MAX_AXIS:
        raise JobSpecError("n_cells", f"values must be distinct (at most {MAX_AXIS})")
    return tuple(nc)


def _time_step(raw: Mapping[str, Any], grid: Mapping[str, tuple[float, ...]]) -> float:
    dt = raw.get("dt", 0.01)
    _number("dt", dt, "must be a number > 0")
    if dt <= 0:
        raise JobSpecError("dt", f"must be a number > 0, got {dt!r}")
    # μ K_A A0 dt and μ K_P dt grow with each parameter: the largest values decide
    mu, KA, KP, A0 = (max(grid[k]) for k in ("mu", "KA", "KP", "A0"))
    problem = stiffness_problem(mu, KA, KP, A0, dt)
    if problem:
        raise JobSpecError("dt", f"{problem} (at KA = {KA:g}, KP = {KP:g}, A0 = {A0:g}, mu = {mu:g})")
    return float(dt)


def _frames(raw: Mapping[str, Any]) -> FrameSchedule:
    fr = raw.get("frames", {})
    if not isinstance(fr, dict):
        raise JobSpecError("frames", f"must be a table {{every, origin_every, max_lag, per_decade}}, got {fr!r}")
    for key in fr:
        if key not in _FRAME_KEYS:
            raise _unknown(key, _FRAME_KEYS, "frames.")
    return FrameSchedule(
        every=_int(fr, "every", 0, 0, "frames."),
        origin_every=_int(fr, "origin_every", 0, 0, "frames."),
        max_lag=_int(fr, "max_lag", 0, 0, "frames."),
        per_decade=_int(fr, "per_decade", 10, 1, "frames."),
    )


def _observables(raw: Mapping[str, Any]) -> tuple[str, ...]:
    obs = raw.get("observables", ["phi", "chi_phi", "q"])
    if not isinstance(obs, list) or not all(isinstance(o, str) for o in obs):
        raise JobSpecError("observables", f"must be a list of names, got {obs!r}")
    for o in obs:
        if o not in OBSERVABLES:
            close = difflib.get_close_matches(o, sorted(OBSERVABLES), n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise JobSpecError("observables", f"unknown observable {o!r}{hint} (allowed: {', '.join(OBSERVABLES)})")
    return tuple(dict.fromkeys(obs))


def _string(raw: Mapping[str, Any], key: str, default: str | None, what: str) -> str:
    v = raw.get(key, default)
    if not isinstance(v, str) or not v:
        raise JobSpecError(key, (f"must be {what}" if default else f"required ({what})") + f", got {v!r}")
    return v


def _run_settings(raw: Mapping[str, Any], schemes: tuple[str, ...] | None) -> dict[str, Any]:
    """seed, scheme, step counts, segment length, series period."""
    seed = _int(raw, "seed", None, 0)
    if seed >= 2**63:
        raise JobSpecError("seed", f"must be an integer in [0, 2^63), got {seed}")
    allowed_schemes = tuple(schemes) if schemes is not None else default_schemes()
    scheme = raw.get("scheme", "euler")
    if not isinstance(scheme, str) or scheme not in allowed_schemes:
        raise JobSpecError("scheme", f"unknown scheme {scheme!r} (allowed: {', '.join(allowed_schemes)})")
    eq = _int(raw, "equilibration_steps", 0, 0)
    prod = _int(raw, "production_steps", None, 0)
    if eq + prod == 0:
        raise JobSpecError("production_steps", "the job integrates no steps (need eq + prod >= 1)")
    seg = _int(raw, "segment_steps", None, 1) if "segment_steps" in raw else None
    return {"seed": seed, "scheme": scheme, "equilibration_steps": eq, "production_steps": prod,
            "segment_steps": seg, "series_every": _int(raw, "series_every", min(100, max(prod, 1)), 0)}


def _init(raw: Mapping[str, Any], n_cells: tuple[int, ...], base: Path | None) -> dict[str, Any]:
    """``init`` (a GSD file, relative to ``base``, the job file's folder) and ``init_frame``:
    the frame must hold one configuration of the job's single N in the square box of side √N
    (√A0) every task uses; returns the JobSpec fields, the file's sha256 among them."""
    if "init" not in raw:
        if "init_frame" in raw:
            raise JobSpecError("init_frame", "needs init (a GSD file to start the tasks from)")
        return {}
    path = _string(raw, "init", None, "a GSD file path string")
    frame = raw.get("init_frame", -1)
    if not _is_int(frame):
        raise JobSpecError("init_frame", f"must be an integer (frame index, -1 = last), got {frame!r}")
    p = (Path(base or ".") / Path(path).expanduser()).resolve()
    try:
        blob = p.read_bytes()
    except OSError as err:
        raise JobSpecError("init", f"cannot read {p}: {err.strerror or err}") from None
    conf = _init_configuration(p, frame)
    n, L = conf["n_cells"], conf["box_size"]
    if tuple(n_cells) != (n,):
        raise JobSpecError("init", f"{p} frame {frame} holds N = {n} cells; the job's n_cells must be "
                                   f"[{n}], got {list(n_cells)}")
    if not math.isclose(L, math.sqrt(n), rel_tol=1e-6):
        raise JobSpecError("init", f"{p} frame {frame} has a box of side {L:g}; the tasks' box for "
                                   f"N = {n} has side sqrt(N) = {math.sqrt(n):g} (mean cell area 1)")
    return {"init": str(p), "init_frame": int(frame), "init_sha256": hashlib.sha256(blob).hexdigest()}


def _init_configuration(p: Path, frame: int) -> dict[str, Any]:
    try:
        from spvmpi.io.gsd import read_configuration

        return read_configuration(p, frame)
    except ModuleNotFoundError as err:
        raise JobSpecError("init", f"reading GSD files needs the gsd package ({err})") from None
    except ValueError as err:
        field = "init_frame" if "frame must be" in str(err) else "init"
        raise JobSpecError(field, str(err)) from None
    except Exception as err:  # noqa: BLE001 - gsd's own errors for a file that is not GSD
        raise JobSpecError("init", f"{p} is not a readable GSD file ({type(err).__name__}: {err})") from None


def parse(raw: Mapping[str, Any], *, schemes: tuple[str, ...] | None = None,
          base: str | Path | None = None) -> JobSpec:
    """Validate a job dict (as read from TOML) and return a :class:`JobSpec`.

    ``base``: the folder relative ``init`` paths start from (default: the working directory).
    Raises :class:`JobSpecError` naming the offending field and the allowed range.
    """
    if not isinstance(raw, Mapping):
        raise JobSpecError("job", "the job file must be a TOML table")
    if "refine" in raw:  # a refine job: its own driver (spvmpi.refine.run) builds the rounds
        raise JobSpecError("refine", "a [refine] job runs with `spvmpi run JOB` (spvmpi.refine.run)")
    for key in raw:
        if key not in _TOP_KEYS and key not in _SECTIONS:
            raise _unknown(key, _TOP_KEYS | set(_SECTIONS))
    raw = _flatten(raw)
    grid = _grid(raw)
    n_cells = _n_cells(raw)
    replicas = _int(raw, "replicas", 1, 1)
    if replicas > MAX_AXIS:
        raise JobSpecError("replicas", f"must be an integer in [1, {MAX_AXIS}], got {replicas}")
    dt = _time_step(raw, grid)
    run = _run_settings(raw, schemes)
    spec = JobSpec(grid=grid, n_cells=n_cells, replicas=replicas, dt=dt, frames=_frames(raw),
                   observables=_observables(raw), name=_string(raw, "name", "job", "a non-empty string"),
                   output=_string(raw, "output", None, "a folder path string"),
                   **_init(raw, n_cells, Path(base) if base is not None else None), **run)
    _check_records(spec)
    _check_meaningful(spec)
    return spec


def _check_records(spec: JobSpec) -> None:
    """Series and frames scheduled as the observables need them."""
    every, prod = spec.series_every, spec.production_steps
    if spec.series and every == 0:
        raise JobSpecError("series_every", f"must be >= 1: observables need series {', '.join(spec.series)}")
    if spec.series and every > max(prod, 1):
        raise JobSpecError("series_every", f"must be <= production_steps ({prod}), got {every}")
    if spec.frame_fields and not spec.frames.enabled:
        raise JobSpecError("frames", "observables need frames: set frames.every or frames.max_lag >= 1")


def _check_meaningful(spec: JobSpec) -> None:
    """Refuse jobs that cannot produce what they ask for."""
    if not spec.observables:
        raise JobSpecError("observables", "empty: the job would store nothing (allowed: "
                                          f"{', '.join(OBSERVABLES)})")
    if spec.series and spec.production_steps == 0:
        raise JobSpecError("production_steps", f"must be >= 1: observables need series "
                                               f"{', '.join(spec.series)}, recorded in production only")
    if spec.frame_fields:
        fr = spec.frames
        if spec.production_steps == 0 or (fr.max_lag == 0 and fr.every > spec.production_steps):
            raise JobSpecError("frames", f"the only frame would be production step 0 (production_steps = "
                                         f"{spec.production_steps}): the observables "
                                         f"{', '.join(o for o in spec.observables if OBSERVABLES[o].frames)} "
                                         "need frames at two steps at least")


def warnings(spec: JobSpec) -> list[str]:
    """Things that are allowed but probably not meant: a scheme beyond its stable range."""
    from spvmpi.engine.schemes import SCHEMES

    out = []
    limit = SCHEMES[spec.scheme].max_stable_Jdt
    jdt = max(spec.grid["J"]) * spec.dt
    if limit is not None and jdt > limit:
        out.append(f"scheme {spec.scheme!r} is unstable for J·dt > {limit:g} (docs/STABILITY.md); this "
                   f"job reaches J·dt = {jdt:.3g}: use a smaller dt or scheme = \"exact_align\"")
    return out


def _toml_message(path: Path, err: Exception) -> str:
    """tomllib's message, plus the key when it names a line that redefines one."""
    msg = str(err)
    m = re.search(r"line (\d+)", msg)
    if "overwrite" in msg.lower() and m:
        try:
            line = path.read_text().splitlines()[int(m.group(1)) - 1]
        except (OSError, IndexError, UnicodeDecodeError):
            return msg
        key = line.split("=", 1)[0].strip()
        return f"key {key!r} is given twice ({msg})"
    return msg


def load(path: str | Path, *, schemes: tuple[str, ...] | None = None) -> JobSpec:
    """Read and validate a TOML job file (paths in it, e.g. ``init``, relative to its folder)."""
    return parse(read_toml(path), schemes=schemes, base=Path(path).parent)


def read_toml(path: str | Path) -> dict[str, Any]:
    """The job file as a dict (not validated); JobSpecError("job", ...) when it cannot be read."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            raw = _toml.load(fh)
    except FileNotFoundError:
        raise JobSpecError("job", f"no such file: {p}") from None
    except _toml.TOMLDecodeError as err:
        raise JobSpecError("job", f"not valid TOML: {_toml_message(p, err)}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise JobSpecError("job", f"cannot read {p}: {getattr(err, 'strerror', None) or err}") from None
    return raw


# --------------------------------------------------------------------------------------------
# Canonical form and hash
# --------------------------------------------------------------------------------------------
#: JobSpec fields that do not change any result: left out of the canonical form
NOT_RESULTS = ("output", "segment_steps", "name", "init")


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
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return value == f.default_factory()  # type: ignore[misc]
    return False


def canonical(spec: JobSpec) -> dict[str, Any]:
    """Everything that determines the results, as plain JSON types: not output, segment length
    or name, and no field (nor frames key) at its declared default."""
    return {f.name: _plain(getattr(spec, f.name)) for f in dataclasses.fields(spec)
            if f.name not in NOT_RESULTS and not _at_default(f, getattr(spec, f.name))}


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


#: JobSpec fields that say which tasks a job has, not how each is run: a job that changes only
#: these (more p0 or J values, more replicas) extends a run folder instead of conflicting with it
GRID_FIELDS = ("grid", "n_cells", "replicas", "points")
#: version of the run-folder layout; 2: tasks keyed and seeded by their parameter values;
#: 3: the spec hash leaves out :data:`EXTENDABLE`, task files keep their final state
FOLDER_FORMAT = 3
#: settings a job may change on an existing run folder: production may only grow (finished
#: tasks are continued), and the frame schedule must keep the finished tasks' frames
#: (:func:`growth_problem`); they are not part of :func:`spec_hash`
EXTENDABLE = ("production_steps", "frames")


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


# --------------------------------------------------------------------------------------------
# Expansion
# --------------------------------------------------------------------------------------------
def frame_steps(sched: FrameSchedule, production_steps: int) -> tuple[int, ...]:
    """Sorted distinct production steps (0..production_steps) at which frames are stored."""
    if not sched.enabled:
        return ()
    steps: set[int] = set()
    if sched.every > 0:
        steps.update(range(0, production_steps + 1, sched.every))
    if sched.max_lag > 0:
        n = int(math.ceil(math.log10(sched.max_lag) * sched.per_decade)) + 1 if sched.max_lag > 1 else 1
        lags = {0} | {int(round(x)) for x in np.logspace(0, math.log10(sched.max_lag), n)}
        origins = range(0, production_steps + 1, sched.origin_every) if sched.origin_every else (0,)
        for o in origins:
            steps.update(o + lag for lag in lags if o + lag <= production_steps)
    return tuple(sorted(steps))


def default_segment_steps(n_cells: int, rate: float = DEFAULT_RATE) -> int:
    """Steps of one checkpointed segment, about SEGMENT_SECONDS at ``rate`` cell-steps/s."""
    return max(1000, int(SEGMENT_SECONDS * rate / n_cells))


def _grid_points(spec: JobSpec) -> Iterator[tuple[tuple[int, ...], int, dict[str, float], int]]:
    """(grid index, N, parameters, replica) of every task: the product of the grid, or the
    explicit :attr:`JobSpec.points` (index: N, point, replica)."""
    names = list(spec.grid)
    if spec.points:
        for i_n, n in enumerate(spec.n_cells):
            for i_p, (vals, reps) in enumerate(spec.points):
                for rep in range(reps):
                    yield (i_n, i_p, rep), n, dict(zip(names, vals)), rep
        return
    axes = [range(len(spec.n_cells))] + [range(len(v)) for v in spec.grid.values()] + [range(spec.replicas)]
    for idx in itertools.product(*axes):
        i_n, pidx, rep = idx[0], idx[1:-1], idx[-1]
        yield idx, spec.n_cells[i_n], {p: spec.grid[p][pidx[k]] for k, p in enumerate(names)}, rep


def expand(spec: JobSpec) -> list["Task"]:
    """All tasks of the job in grid order (N outermost, replica innermost).

    ``task_id`` and the random streams come from the task's own parameter values
    (:func:`task_id_of`, :attr:`Task.spawn_key`), so they do not change when the grid grows.
    """
    fsteps = frame_steps(spec.frames, spec.production_steps) if spec.frame_fields else ()
    tasks = []
    for idx, n, params, rep in _grid_points(spec):
        tasks.append(Task(
            task_id=task_id_of(n, params, rep), grid_index=tuple(int(i) for i in idx), n_cells=n,
            params=params, replica=rep,
            seed_entropy=spec.seed, dt=spec.dt, scheme=spec.scheme,
            equilibration_steps=spec.equilibration_steps, production_steps=spec.production_steps,
            series_every=spec.series_every if spec.series else 0, series=spec.series,
            frame_fields=spec.frame_fields, frame_steps=fsteps, observables=spec.observables,
            segment_steps=spec.segment_steps or default_segment_steps(n),
            init=spec.init, init_frame=spec.init_frame,
        ))
    return tasks
