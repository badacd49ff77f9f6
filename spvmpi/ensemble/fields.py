"""The job fields, declared once: :data:`FIELDS`, and the :class:`JobSpec` they fill.

Each :class:`JobField` gives a job-file key's name, the JobSpec attribute it fills, its TOML
table, its type (the converter :mod:`spvmpi.ensemble.jobspec` applies), default, allowed range,
units, role in the job's identity and a doc line. The parser (``jobspec.parse``), its error
messages, the identity rules (:mod:`spvmpi.ensemble.identity`: which attributes enter the spec
hash, which only say which tasks a job has) and the key table of ``docs/RUNNER.md``
(:func:`key_table`, checked by ``tests/unit/test_job_fields.py``; rewrite it with
``python -m spvmpi.ensemble.fields docs/RUNNER.md``) are all derived from it. The model
parameters' defaults and allowed ranges are :class:`spvmpi.engine.params.ModelParams`' own.

Units are the engine's: length √A0, time 1/(μ K_A A0); step counts are integers.

Pure: no MPI, no engine state, no files.
"""
from __future__ import annotations

import dataclasses
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from spvmpi.engine.params import ModelParams
from spvmpi.engine.schemes import names as scheme_names
from spvmpi.engine.series import names as series_names
from spvmpi.observables import OBSERVABLES

__all__ = [
    "JobSpecError", "JobField", "FIELDS", "FIELD", "JobSpec", "FrameSchedule", "MODEL_PARAMS",
    "REQUIRED_PARAMS", "HASH", "GRID", "EXTEND", "NONE", "MAX_AXIS", "JOB_MIN_CELLS",
    "SECTIONS", "TOP_KEYS", "FRAME_KEYS", "attrs_with_role", "role_of", "key_table",
    "param_problem", "default_schemes", "SERIES_NAMES",
]


class JobSpecError(ValueError):
    """A bad job file. ``str(err)`` is ``"<field>: <message>"``."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


#: Roles of a JobSpec attribute in the job's identity (docs/RUNNER.md, "Runs that grow"):
#: HASH: in the spec hash (a change is refused on an existing run folder);
#: EXTEND: in the settings kept in job.json but not in the hash (may change on a run folder
#: as ``identity.growth_problem`` allows); GRID: says which tasks the job has (a change adds
#: tasks); NONE: changes no result (left out of the canonical form).
HASH, EXTEND, GRID, NONE = "hash", "extend", "grid", "none"

#: Most values one grid axis or ``replicas`` may have (a range of 10^12 values is refused at
#: parse time, before anything is built; the whole job is bounded by ``estimate.MAX_TASKS``)
MAX_AXIS = 1_000_000
#: Smallest N a job accepts. The engine tessellates from ``tissue.MIN_CELLS`` = 4 cells on, but
#: below 16 cells (a box of 4 × 4 cell diameters) a cell's neighbour shell wraps onto its own
#: periodic images, so the observables of the paper's model are not meaningful there.
JOB_MIN_CELLS = 16
#: Model parameters a job must give (no default): the two axes of the paper's phase diagram.
REQUIRED_PARAMS = ("p0", "J")


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: No default: the key must be given (or, for ``series_every``, the parser derives it).
REQUIRED: Any = _Required()

SERIES_NAMES = series_names()


def default_schemes() -> tuple[str, ...]:
    """Step-scheme names the engine accepts (:data:`spvmpi.engine.schemes.SCHEMES`)."""
    return scheme_names()


def _model_params() -> dict[str, float | None]:
    """Model parameters in grid order with their defaults, read from :class:`ModelParams` (the
    one declaration of their defaults and allowed ranges); None for :data:`REQUIRED_PARAMS`."""
    return {f.name: (None if f.name in REQUIRED_PARAMS else float(f.default))  # type: ignore[arg-type]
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


def _param_rule(name: str) -> str:
    """ModelParams' bound of ``name`` as ``"> 0"`` or ``">= 0"`` (probed with -1)."""
    return (param_problem(name, -1.0) or "").split(",")[0].removeprefix("must be ")


@dataclass(frozen=True)
class JobField:
    """One job-file key (or a JobSpec attribute no key sets directly: ``section = None`` and
    ``key`` empty).

    ``kind``: the converter (``int``, ``number``, ``string``, ``values``, ``n_cells``,
    ``scheme``, ``observables``, ``path``, ``frame``, ``table`` or ``derived``); ``lo``/``hi``:
    the bounds of an integer (inclusive); ``default``: the value the JobSpec attribute has when
    the key is absent (:data:`REQUIRED`: none); ``default_doc``: the parser's derived default
    where the attribute has none; ``table``: the TOML table the key must be in (``frames``),
    ``section``: the optional grouping table it may be in (``model``, ``system``, ``run``; the
    key may also be at the top level).
    """

    key: str
    attr: str
    kind: str
    role: str
    doc: str
    default: Any = REQUIRED
    allowed: str = ""
    units: str = ""
    section: str | None = None
    table: str | None = None
    lo: int | None = None
    hi: int | None = None
    default_doc: str | None = None

    @property
    def required(self) -> bool:
        return self.default is REQUIRED and self.default_doc is None

    @property
    def qualified(self) -> str:
        """The key as an error message names it: ``frames.every``, ``seed``."""
        return f"{self.table}.{self.key}" if self.table else self.key


_MODEL_DOCS = {  # units and meaning of each ModelParams field (Eqs. (1)-(3) of the paper)
    "p0": ("", "target shape index p0 = P0/√A0 (Eq. 1)"),
    "J": ("1/time", "alignment rate of the polarity to the velocity (Eq. 3)"),
    "v0": ("length/time", "self-propulsion speed v0 = μ f0 (Eq. 2)"),
    "Dr": ("1/time", "rotational diffusion constant (Eq. 3)"),
    "KA": ("1/(μ A0 time)", "area stiffness (Eq. 1)"),
    "KP": ("1/(μ time)", "perimeter stiffness (Eq. 1)"),
    "A0": ("length²", "preferred area (Eq. 1)"),
    "mu": ("1/(K_A A0 time)", "mobility (Eq. 2)"),
}

_VALUES = "number, list or range table (below); at most 10^6 values"

#: The declaration of every job field, in the order the parser reads them (so a job with two
#: problems is told about the first of this order).
FIELDS: tuple[JobField, ...] = (
    *(JobField(p, "grid", "values", GRID, _MODEL_DOCS[p][1], default=REQUIRED if d is None else d,
               allowed=f"{_param_rule(p).replace('>=', '≥')}, distinct", units=_MODEL_DOCS[p][0],
               section="model")
      for p, d in MODEL_PARAMS.items()),
    JobField("n_cells", "n_cells", "n_cells", GRID, "system sizes N (box L = √N)",
             allowed=f"distinct ints ≥ {JOB_MIN_CELLS} (`jobspec.JOB_MIN_CELLS`: below a 4 × 4 box a "
                     "cell's neighbour shell wraps onto its own images; the engine itself tessellates "
                     "from 4)", units="cells", section="system", lo=JOB_MIN_CELLS),
    JobField("replicas", "replicas", "int", GRID, "independent runs per grid point", default=1,
             allowed=f"[1, {MAX_AXIS}]", section="system", lo=1, hi=MAX_AXIS),
    JobField("dt", "dt", "number", HASH, "time step (a warning when max(J)·dt exceeds the scheme's "
             "`max_stable_Jdt`; refused beyond the stiffness limits of `engine.params.STIFFNESS_LIMITS`)",
             default=0.01, allowed="> 0", units="time", section="run"),
    JobField("seed", "seed", "int", HASH, "root entropy of every random stream",
             allowed="[0, 2^63)", section="run", lo=0, hi=2**63 - 1),
    JobField("scheme", "scheme", "scheme", HASH, "step scheme: one of `spvmpi.engine.schemes.SCHEMES` "
             f"({', '.join(default_schemes())}; docs/STABILITY.md)", default="euler",
             allowed="a scheme name", section="run"),
    JobField("equilibration_steps", "equilibration_steps", "int", HASH,
             "steps before production; nothing is recorded during equilibration", default=0,
             allowed="≥ 0", units="steps", section="run", lo=0),
    JobField("production_steps", "production_steps", "int", EXTEND,
             "recorded steps; may grow on an existing run folder (finished tasks are continued); "
             "equilibration + production ≥ 1", allowed="≥ 0", units="steps", section="run", lo=0),
    JobField("segment_steps", "segment_steps", "int", NONE, "checkpoint period, in absolute steps",
             default=None, default_doc="≈ 60 s at 3.2e6 cell-steps/s (`expand.default_segment_steps`)",
             allowed="≥ 1", units="steps", section="run", lo=1),
    JobField("series_every", "series_every", "int", HASH, "series sampling period, in absolute steps "
             "(≥ 1 and ≤ production when the observables need series)",
             default_doc="min(100, production)", allowed="≥ 0", units="steps", section="run", lo=0),
    JobField("frames", "frames", "table", EXTEND, "when frames are stored, in production steps "
             "(the `frames.*` keys); may change on an existing run folder only so that its frames "
             "up to the old production are exactly the stored ones", default=None,
             allowed="a table {every, origin_every, max_lag, per_decade}"),
    JobField("every", "frames", "int", EXTEND, "a frame every k production steps (0, k, 2k, ... ≤ P); "
             "0: off", default=0, allowed="≥ 0", units="steps", table="frames", lo=0),
    JobField("origin_every", "frames", "int", EXTEND, "time origins 0, k, 2k, ... of the log-spaced "
             "lags (0: a single origin at 0)", default=0, allowed="≥ 0", units="steps", table="frames", lo=0),
    JobField("max_lag", "frames", "int", EXTEND, "log-spaced lags 0, 1, ..., max_lag after each origin; "
             "0: off", default=0, allowed="≥ 0", units="steps", table="frames", lo=0),
    JobField("per_decade", "frames", "int", EXTEND, "log-spaced lags per factor 10", default=10,
             allowed="≥ 1", table="frames", lo=1),
    JobField("observables", "observables", "observables", HASH, "what the analysis will compute; "
             "decides what is stored (the registry `spvmpi.observables.OBSERVABLES`)",
             default=("phi", "chi_phi", "q"), allowed="names of observables", section="run"),
    JobField("name", "name", "string", NONE, "label in summaries", default="job",
             allowed="a non-empty string", section="run"),
    JobField("output", "output", "string", NONE, "run folder (relative to the current directory); "
             "`--output` overrides", allowed="a folder path string", section="run"),
    JobField("init", "init", "path", NONE, "a GSD file every task starts from (centres wrapped into "
             "the box, polarities; step 0) instead of random positions; relative to the job file's "
             "folder. The frame must hold N = the job's single `n_cells` value in a square box of "
             "side √N (mean cell area 1), with finite and distinct centres. Its sha256 (`init_sha256`), "
             "not its path, is part of the job's identity: a changed file is refused on resume, and "
             "checked again before each task reads it (a file changed during the run stops it, exit 3)",
             default=None, allowed="a regular GSD file of at most 2 GiB", section="system"),
    JobField("init_frame", "init_frame", "frame", HASH, "frame of `init` (-1: the last); needs `init`",
             default=-1, allowed="a frame index of `init`", section="system"),
    JobField("", "init_sha256", "derived", HASH, "sha256 of the `init` file (set by the parser)",
             default=None),
    JobField("", "seed_rule", "derived", HASH, "the seed derivation of the run folder (its format, "
             "`identity.SEED_RULES`): 3, the task's values only (folders of format 3 keep it); 4, "
             "also the settings that change the dynamics (`identity.DYNAMICS_SETTINGS`); set by the "
             "parser to the current rule and to the folder's own by `runfolder.for_folder`",
             default=3),
    JobField("", "points", "derived", GRID, "explicit (parameter values, replicas) points in place "
             "of the product of the grid (set by the refine mode; not a job-file key)", default=()),
)

#: job-file key (qualified, e.g. ``frames.every``) -> its declaration
FIELD: dict[str, JobField] = {f.qualified: f for f in FIELDS if f.key}
#: optional grouping tables -> the keys they may hold (``[model] p0 = ...`` is a top-level ``p0``)
SECTIONS: dict[str, set[str]] = {s: {f.key for f in FIELDS if f.section == s} for s in ("model", "system", "run")}
#: keys allowed at the top level of a job file
TOP_KEYS: set[str] = {f.key for f in FIELDS if f.key and not f.table}
#: keys of the ``[frames]`` table, in declaration order
FRAME_KEYS: tuple[str, ...] = tuple(f.key for f in FIELDS if f.table == "frames")


def role_of(attr: str) -> str:
    """The identity role of a JobSpec attribute (:data:`HASH` for one not declared here, so a
    new attribute counts in the hash until it is declared)."""
    roles = {f.role for f in FIELDS if f.attr == attr}
    if len(roles) > 1:  # pragma: no cover - a declaration error, caught by the tests
        raise AssertionError(f"job field {attr!r} is declared with roles {sorted(roles)}")
    return roles.pop() if roles else HASH


def attrs_with_role(role: str) -> tuple[str, ...]:
    """JobSpec attributes of one identity role, in declaration order."""
    return tuple(dict.fromkeys(f.attr for f in FIELDS if f.role == role))


def default_of(qualified: str) -> Any:
    """The declared default of a job-file key (``"frames.every"``, ``"dt"``)."""
    return FIELD[qualified].default


# --------------------------------------------------------------------------------------------
# The records the fields fill
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrameSchedule:
    """When frames are stored, in production steps (0 = first production state): the
    ``frames.*`` fields of :data:`FIELDS`.

    ``every``: linear spacing (0 = off). ``origin_every``/``max_lag``/``per_decade``: log-spaced
    lags 0, 1, ..., max_lag (``per_decade`` per factor 10) after each origin 0, origin_every, ...
    (origin_every = 0 means a single origin at 0; max_lag = 0 = off).
    """

    every: int = default_of("frames.every")
    origin_every: int = default_of("frames.origin_every")
    max_lag: int = default_of("frames.max_lag")
    per_decade: int = default_of("frames.per_decade")

    @property
    def enabled(self) -> bool:
        return self.every > 0 or self.max_lag > 0


@dataclass(frozen=True)
class JobSpec:
    """A validated job: one attribute per declared field (:data:`FIELDS`; the model parameters
    fill ``grid``, the ``frames.*`` keys ``frames``). Grid axes: ``n_cells`` then MODEL_PARAMS
    order, then replicas.

    Attributes with a default are left out of the canonical form while at that default, so a
    new field declared with a default (the value every older job implicitly had) leaves the
    spec hash of every existing run folder unchanged (``docs/RUNNER.md``, "Adding a job field").
    """

    grid: Mapping[str, tuple[float, ...]]  # model parameter -> values
    n_cells: tuple[int, ...]
    seed: int
    production_steps: int
    series_every: int
    output: str
    name: str = default_of("name")
    replicas: int = default_of("replicas")
    dt: float = default_of("dt")
    scheme: str = default_of("scheme")
    equilibration_steps: int = default_of("equilibration_steps")
    frames: FrameSchedule = FrameSchedule()
    observables: tuple[str, ...] = default_of("observables")
    segment_steps: int | None = default_of("segment_steps")  # None: ~SEGMENT_SECONDS at DEFAULT_RATE
    init: str | None = default_of("init")  # absolute path (not a result)
    init_frame: int = default_of("init_frame")
    init_sha256: str | None = None  # the init file's content hash: part of the job's identity
    #: seed derivation rule (= run-folder format): 3 = task values only, 4 = + dynamics settings
    seed_rule: int = 3
    #: explicit parameter points instead of the product of ``grid``: each a tuple of model
    #: parameter values in MODEL_PARAMS order and its replica count (``grid`` then holds the
    #: sorted values of each parameter, ``replicas`` the largest count)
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


def _check_declared() -> None:
    """JobSpec has exactly the declared attributes, each with its declared default."""
    attrs = {f.name: f for f in dataclasses.fields(JobSpec)}
    declared = dict.fromkeys(f.attr for f in FIELDS)
    if set(attrs) != set(declared):
        raise AssertionError(f"JobSpec attributes {sorted(attrs)} != declared {sorted(declared)}")
    for f in FIELDS:
        if f.attr in ("grid", "frames"):
            continue
        have = attrs[f.attr].default
        want = dataclasses.MISSING if f.default is REQUIRED else f.default
        if not (have is want or have == want):
            raise AssertionError(f"JobSpec.{f.attr} default {have!r} != declared {f.default!r}")


_check_declared()


# --------------------------------------------------------------------------------------------
# docs/RUNNER.md's key table
# --------------------------------------------------------------------------------------------
_ROLE_DOC = {HASH: "hash", EXTEND: "may grow", GRID: "grid", NONE: "none"}
TABLE_BEGIN = "<!-- job-field table: generated from spvmpi/ensemble/fields.py (python -m spvmpi.ensemble.fields docs/RUNNER.md) -->"
TABLE_END = "<!-- end of the job-field table -->"


def _default_text(f: JobField) -> str:
    if f.default_doc is not None:
        return f.default_doc
    if f.default is REQUIRED:
        return "**required**"
    if f.default is None or f.default == ():
        return "none"
    if isinstance(f.default, tuple):
        return "`[" + ", ".join(f'"{x}"' for x in f.default) + "]`"
    if isinstance(f.default, str):
        return f'`"{f.default}"`'
    return f"`{f.default:g}`" if isinstance(f.default, float) else f"`{f.default}`"


def _type_text(f: JobField) -> str:
    kinds = {"int": "int", "number": "number", "string": "string", "values": _VALUES,
             "n_cells": "list of ints", "scheme": "string", "observables": "list of names",
             "path": "path", "frame": "int", "table": "table"}
    return kinds[f.kind]


def key_table() -> str:
    """The markdown table of every job-file key, from :data:`FIELDS` (docs/RUNNER.md)."""
    rows = ["| key | table | type, allowed | default | units | identity | meaning |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for f in FIELDS:
        if not f.key:
            continue
        where = f"[{f.table}]" if f.table else (f"top or [{f.section}]" if f.section else "top")
        rows.append(f"| `{f.qualified}` | {where} | {_type_text(f)}; {f.allowed} | {_default_text(f)} | "
                    f"{f.units or '-'} | {_ROLE_DOC[f.role]} | {f.doc} |")
    return "\n".join(rows) + "\n"


def with_key_table(doc: str) -> str:
    """``doc`` with the text between :data:`TABLE_BEGIN` and :data:`TABLE_END` replaced by
    :func:`key_table`."""
    pat = re.compile(re.escape(TABLE_BEGIN) + r"\n.*?" + re.escape(TABLE_END), re.S)
    if not pat.search(doc):
        raise ValueError("no job-field table markers in the document")
    return pat.sub(lambda _: f"{TABLE_BEGIN}\n{key_table()}{TABLE_END}", doc)


if __name__ == "__main__":  # python -m spvmpi.ensemble.fields docs/RUNNER.md
    target = Path(sys.argv[1])
    target.write_text(with_key_table(target.read_text()))
