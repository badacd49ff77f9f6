"""Job specifications: TOML file -> validated :class:`JobSpec` -> list of :class:`Task`.

Everything here is pure: no MPI, no engine, no files written. Units are the engine's: length
√A0, time 1/(μ K_A A0); step counts are integers (the time of step s is ``s * dt``).

A job file is flat TOML (keys may also be grouped in optional ``[model]``, ``[system]`` and
``[run]`` tables); see ``docs/RUNNER.md`` for the full reference. Each model parameter is a
scalar, a list, ``{start, stop, num}`` (inclusive linspace) or ``{start, stop, step}`` (a range
whose stop is included when it falls on the grid, within 1e-9 of a step).

This module parses and validates; every key's default, bounds, table and role are declared
once in :mod:`spvmpi.ensemble.fields`. The identity rules (canonical form, spec hash, task
ids, seeds) are in :mod:`spvmpi.ensemble.identity`, the frame schedule in
:mod:`spvmpi.ensemble.frames`, the expansion into tasks in :mod:`spvmpi.ensemble.expand`; their
public names are importable from here as before.
"""
from __future__ import annotations

import difflib
import hashlib
import math
import os
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from spvmpi.engine.params import stiffness_problem
from spvmpi.ensemble.expand import (  # noqa: F401 - re-exported
    CELLGPU_RATE, DEFAULT_RATE, SEGMENT_SECONDS, Task, default_segment_steps, expand,
)
from spvmpi.ensemble.fields import (  # noqa: F401 - re-exported
    FIELD, FRAME_KEYS, JOB_MIN_CELLS, MAX_AXIS, MODEL_PARAMS, REQUIRED, REQUIRED_PARAMS, SECTIONS,
    SERIES_NAMES, TOP_KEYS, FrameSchedule, JobSpec, JobSpecError, default_schemes, param_problem,
)
from spvmpi.ensemble.frames import frame_steps  # noqa: F401 - re-exported
from spvmpi.ensemble.identity import (  # noqa: F401 - re-exported
    EXTENDABLE, FOLDER_FORMAT, GRID_FIELDS, NOT_RESULTS, canonical, canonical_value,
    from_canonical, growth_problem,
    identity_settings, key_words, settings, settings_diff, spec_hash, task_id_of, value_tag,
)
from spvmpi.observables import OBSERVABLES

import tomllib as _toml  # Python >= 3.11 (pyproject requires-python)

__all__ = [
    "JobSpecError", "JobSpec", "Task", "FrameSchedule", "OBSERVABLES", "MODEL_PARAMS",
    "load", "parse", "expand", "frame_steps", "spec_hash", "canonical", "default_schemes", "settings",
    "settings_diff", "task_id_of", "from_canonical", "FOLDER_FORMAT", "warnings", "MAX_AXIS",
    "EXTENDABLE", "growth_problem", "read_toml",
]


# --------------------------------------------------------------------------------------------
# Parsing and validation
# --------------------------------------------------------------------------------------------
def _flatten(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Merge the optional [model]/[system]/[run] tables into the top level."""
    flat = {k: v for k, v in raw.items() if k not in SECTIONS}
    for sec, allowed in SECTIONS.items():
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


def _unknown(key: str, allowed: Iterable[str], where: str = "") -> JobSpecError:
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


def _int(raw: Mapping, key: str, where: str = "") -> int:
    """The integer job field ``where + key``: its declared default, bounds and message."""
    name = f"{where}{key}"
    decl = FIELD[name]
    lo = decl.lo if decl.lo is not None else 0
    if key not in raw:
        if decl.default is REQUIRED:
            raise JobSpecError(name, "required (an integer >= %d)" % lo)
        return decl.default
    v = raw[key]
    if isinstance(v, float) and math.isfinite(v) and v.is_integer():
        v = int(v)  # production_steps = 1e5 is the integer 100000 (and hashes as one)
    if not _is_int(v):
        raise JobSpecError(name, f"must be an integer >= {lo}, got {v!r} ({type(v).__name__})")
    if v < lo:
        raise JobSpecError(name, f"must be an integer >= {lo}, got {v}")
    if decl.hi is not None and v > decl.hi:
        raise JobSpecError(name, f"must be an integer in {decl.allowed}, got {v}")
    return int(v)


def _values(name: str, v: Any) -> tuple[float, ...]:
    """Scalar, list, {start, stop, num} or {start, stop, step} -> tuple of floats, each
    :func:`canonical_value` (12 significant digits)."""
    return tuple(canonical_value(x) for x in _raw_values(name, v))


def _raw_values(name: str, v: Any) -> tuple[float, ...]:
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
                rule = str(param_problem(pname, -1.0)).split(",")[0].removeprefix("must be ")
                raise JobSpecError(pname, f"required (a number {rule}, a list or a range)")
            grid[pname] = (default,)
            continue
        vals = _values(pname, raw[pname])
        for x in (min(vals), max(vals)):  # ModelParams' rules are bounds: the extremes decide
            problem = param_problem(pname, x)
            if problem:
                raise JobSpecError(pname, problem)
        if len(set(vals)) != len(vals):
            raise JobSpecError(pname, "values must be distinct (a value a few ulps from a short decimal counts as "
                                      "that decimal: identity.canonical_value)")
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
    dt = raw.get("dt", FIELD["dt"].default)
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
        if key not in FRAME_KEYS:
            raise _unknown(key, FRAME_KEYS, "frames.")
    return FrameSchedule(**{key: _int(fr, key, "frames.") for key in FRAME_KEYS})


def _observables(raw: Mapping[str, Any]) -> tuple[str, ...]:
    obs = raw.get("observables", list(FIELD["observables"].default))
    if not isinstance(obs, list) or not all(isinstance(o, str) for o in obs):
        raise JobSpecError("observables", f"must be a list of names, got {obs!r}")
    for o in obs:
        if o not in OBSERVABLES:
            close = difflib.get_close_matches(o, sorted(OBSERVABLES), n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise JobSpecError("observables", f"unknown observable {o!r}{hint} (allowed: {', '.join(OBSERVABLES)})")
    return tuple(dict.fromkeys(obs))


def _string(raw: Mapping[str, Any], key: str) -> str:
    """The string job field ``key`` (its declared default; ``allowed`` names what it must be)."""
    default, what = FIELD[key].default, FIELD[key].allowed
    default = None if default is REQUIRED else default
    v = raw.get(key, default)
    if not isinstance(v, str) or not v:
        raise JobSpecError(key, (f"must be {what}" if default else f"required ({what})") + f", got {v!r}")
    return v


def _run_settings(raw: Mapping[str, Any], schemes: tuple[str, ...] | None) -> dict[str, Any]:
    """seed, scheme, step counts, segment length, series period."""
    seed = _int(raw, "seed")
    allowed_schemes = tuple(schemes) if schemes is not None else default_schemes()
    scheme = raw.get("scheme", FIELD["scheme"].default)
    if not isinstance(scheme, str) or scheme not in allowed_schemes:
        raise JobSpecError("scheme", f"unknown scheme {scheme!r} (allowed: {', '.join(allowed_schemes)})")
    eq = _int(raw, "equilibration_steps")
    prod = _int(raw, "production_steps")
    if eq + prod == 0:
        raise JobSpecError("production_steps", "the job integrates no steps (need eq + prod >= 1)")
    seg = _int(raw, "segment_steps")
    # series_every's default is derived (declared as FIELD["series_every"].default_doc)
    every = _int(raw, "series_every") if "series_every" in raw else default_series_every(prod)
    return {"seed": seed, "scheme": scheme, "equilibration_steps": eq, "production_steps": prod,
            "segment_steps": seg, "series_every": every}


def default_series_every(production_steps: int) -> int:
    """``series_every`` when the job file leaves it out: every 100 steps, or once for a shorter
    production (it enters the spec hash: :func:`spvmpi.ensemble.runfolder.with_folder_defaults`
    keeps a folder's own default when a longer production extends it)."""
    return min(100, max(production_steps, 1))


def _init(raw: Mapping[str, Any], n_cells: tuple[int, ...], base: Path | None) -> dict[str, Any]:
    """``init`` (a GSD file, relative to ``base``, the job file's folder) and ``init_frame``:
    the frame must hold one configuration of the job's single N in the square box of side √N
    (√A0) every task uses; returns the JobSpec fields, the file's sha256 among them."""
    if "init" not in raw:
        if "init_frame" in raw:
            raise JobSpecError("init_frame", "needs init (a GSD file to start the tasks from)")
        return {}
    path = _string(raw, "init")
    frame = raw.get("init_frame", FIELD["init_frame"].default)
    if not _is_int(frame):
        raise JobSpecError("init_frame", f"must be an integer (frame index, -1 = last), got {frame!r}")
    p = (Path(base or ".") / Path(path).expanduser()).resolve()
    digest = init_file_sha256(p)
    conf = _init_configuration(p, frame)  # the GSD reader refuses non-finite or coincident centres, a 3D box
    n, L = conf["n_cells"], conf["box_size"]
    if tuple(n_cells) != (n,):
        raise JobSpecError("init", f"{p} frame {frame} holds N = {n} cells; the job's n_cells must be "
                                   f"[{n}], got {list(n_cells)}")
    if not math.isclose(L, math.sqrt(n), rel_tol=1e-6):
        raise JobSpecError("init", f"{p} frame {frame} has a box of side {L:g}; the tasks' box for "
                                   f"N = {n} has side sqrt(N) = {math.sqrt(n):g} (mean cell area 1)")
    return {"init": str(p), "init_frame": int(frame), "init_sha256": digest}


#: largest init GSD file accepted, bytes (one frame of N = 10^6 cells takes ~30 MB)
MAX_INIT_BYTES = 1 << 31


def init_file_sha256(p: Path) -> str:
    """sha256 of an ``init`` file, read in chunks; :class:`JobSpecError` ("init") for anything
    but a readable regular file of at most :data:`MAX_INIT_BYTES` (a named pipe would block, a
    device such as /dev/zero never ends). Used at parse time and before each task starts."""
    import stat

    try:
        st = os.stat(p)
    except OSError as err:
        raise JobSpecError("init", f"cannot read {p}: {err.strerror or err}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a named pipe" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "not a file")
        raise JobSpecError("init", f"{p} is {kind}: init must be a regular GSD file")
    if st.st_size > MAX_INIT_BYTES:
        raise JobSpecError("init", f"{p} has {st.st_size} bytes, more than the {MAX_INIT_BYTES} an init "
                                   "GSD file may have (keep only the frame to start from)")
    try:
        with open(p, "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError as err:
        raise JobSpecError("init", f"cannot read {p}: {err.strerror or err}") from None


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
        if key not in TOP_KEYS and key not in SECTIONS:
            raise _unknown(key, TOP_KEYS | set(SECTIONS))
    raw = _flatten(raw)
    grid = _grid(raw)
    n_cells = _n_cells(raw)
    replicas = _int(raw, "replicas")
    dt = _time_step(raw, grid)
    run = _run_settings(raw, schemes)
    spec = JobSpec(grid=grid, n_cells=n_cells, replicas=replicas, dt=dt, frames=_frames(raw),
                   observables=_observables(raw), name=_string(raw, "name"), output=_string(raw, "output"),
                   **_init(raw, n_cells, Path(base) if base is not None else None), **run,
                   seed_rule=FOLDER_FORMAT)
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


