"""Adaptive phase lines, the pure part: the ``[refine]`` table and the round logic (issue 15).

A refine job locates the solid-liquid line p_c(J) (the up-crossing of D_self(p0) through
D_self = 10⁻³, paper "Model and Methods") at each J of a list, and optionally the flocking line
J_flock(p0) (the χ_φ peak in J, paper Fig. 2) at each p0 of a list, in rounds. A *line* is one
such search: a fixed value (J or p0), a bracket on the other axis, and the points run so far,
each with a number of replicas. Each round asks every running line for new points
(:func:`next_points`), from the analysed results of the earlier rounds only:

1. round 0: ``initial_points`` evenly spaced values over the bracket (bracketing);
2. while the interpolation error of the line (:func:`spvmpi.analysis.phases.crossing_interpolation_error`,
   :func:`~spvmpi.analysis.phases.peak_interpolation_error`) is at least its resampled point
   error: one secant point (the log-linear crossing, kept a quarter of the bracket away from its
   ends, so the bracket shrinks at least by 3/4 each round) for a crossing; the midpoints on
   either side of the maximum for a peak;
3. otherwise more replicas (doubled, up to ``max_replicas``) at the points that fix the line:
   the bracketing pair of a crossing, the maximum and its neighbours for a peak.

A line stops at its target (total error ≤ target, with at least ``crossing_replicas`` at the
points that fix it), at the resolution (nothing left to add), or when the next round would
exceed the budget (:mod:`spvmpi.refine.run`). All new values are rounded to
:data:`DIGITS` decimals, so task keys (and seeds) are stable. Units: p0 dimensionless, J in
μ K_A A0 (the engine's rate unit), costs in cell-steps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from spvmpi.ensemble.jobspec import DEFAULT_RATE, JobSpecError, canonical_value, param_problem

__all__ = ["RefineSpec", "Line", "LineResult", "parse_refine", "make_lines", "next_points",
           "measure_line", "canon", "DIGITS", "estimate_tasks", "spacing_needed", "RULES"]

#: decimals of every p0 or J value a refinement adds (task keys stay exactly representable)
DIGITS = 6
_KEYS = {"J", "p0", "target", "budget_cell_steps", "budget_core_hours", "replicas",
         "crossing_replicas", "max_replicas", "initial_points", "resolution", "max_rounds",
         "flock_p0", "flock_J", "flock_target", "flock_resolution", "flock_initial_points", "rules"}
#: the stopping and locating rules: 1 = issue 15's (kept so that folders refined under them
#: replay the same rounds), 2 = issue 23's (spacing, five-point peak models, confirmation),
#: 3 = window fits over the whole peak top / crossing region with the whole location resampled
#: (docs/REFINE.md, "Rules 3"); a job without ``rules`` gets the newest, or on resume the
#: rules its folder records (:func:`spvmpi.refine.run.recorded_rules`)
RULES = (1, 2, 3)


def canon(x: float) -> float:
    """``x`` rounded to :data:`DIGITS` decimals: the value a task key holds (already canonical
    for the job's grids: :func:`spvmpi.ensemble.jobspec.canonical_value` leaves it unchanged)."""
    return canonical_value(round(float(x), DIGITS))


@dataclass(frozen=True)
class RefineSpec:
    """The validated ``[refine]`` table (docs/REFINE.md)."""

    J: tuple[float, ...]                 # p_c(J) lines (may be absent when flock_p0 is given)
    p0: tuple[float, float]              # p0 bracket of the p_c lines
    target: float                        # wanted error of p_c (p0 units)
    budget: float                        # cell-steps
    replicas: int = 1                    # replicas of every new point
    crossing_replicas: int = 4           # at least this many at the points that fix a line
    max_replicas: int = 16
    initial_points: int = 3
    resolution: float = 1e-4             # no two p0 values of a line closer than this
    max_rounds: int = 40
    flock_p0: tuple[float, ...] = ()     # J_flock(p0) lines
    flock_J: tuple[float, float] | None = None
    flock_target: float = 0.0
    flock_resolution: float = 1e-3
    flock_initial_points: int = 3        # round-0 points of the J_flock lines
    rules: int = 3                       # RULES: 1 (issue 15), 2 or 3 (issue 23)
    rules_stated: bool = True            # False: the job left ``rules`` out (a resumed folder keeps its own)

    def initial(self, kind: str) -> int:
        """Round-0 points of a line of ``kind`` ("p_c" or "J_flock")."""
        return self.initial_points if kind == "p_c" else self.flock_initial_points


# --------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------
def number_of(table: Mapping, key: str, default: Any, lo: float, strict: bool, integer: bool = False) -> Any:
    name = f"refine.{key}"
    v = table.get(key, default)
    kind = "an integer" if integer else "a number"
    rel = ">" if strict else ">="
    ok = (isinstance(v, int) if integer else isinstance(v, (int, float))) and not isinstance(v, bool)
    if v is None or not ok or not math.isfinite(v) or (v <= lo if strict else v < lo):
        raise JobSpecError(name, f"must be {kind} {rel} {lo:g}, got {v!r}")
    return int(v) if integer else float(v)


def _values(table: Mapping, key: str, param: str, required: bool) -> tuple[float, ...]:
    name = f"refine.{key}"
    v = table.get(key)
    if v is None and not required:
        return ()
    if not isinstance(v, list) or not v:
        raise JobSpecError(name, f"must be a non-empty list of {param} values, got {v!r}")
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise JobSpecError(name, f"entries must be finite numbers, got {x!r}")
        problem = param_problem(param, float(x))
        if problem:
            raise JobSpecError(name, f"{param} {problem}")
    vals = tuple(canon(x) for x in v)
    if len(set(vals)) != len(vals):
        raise JobSpecError(name, f"values must be distinct (at {DIGITS} decimals)")
    return vals


def bracket_of(table: Mapping, key: str, param: str) -> tuple[float, float]:
    name = f"refine.{key}"
    v = table.get(key)
    if not isinstance(v, list) or len(v) != 2:
        raise JobSpecError(name, f"must be a bracket [lo, hi] of {param} values, got {v!r}")
    (lo,), (hi,) = (_values({key: [x]}, key, param, True) for x in v)
    if not lo < hi:
        raise JobSpecError(name, f"need lo < hi, got [{v[0]!r}, {v[1]!r}]")
    return lo, hi


def budget_of(table: Mapping) -> float:
    given = [k for k in ("budget_cell_steps", "budget_core_hours") if k in table]
    if len(given) != 1:
        raise JobSpecError("refine.budget_cell_steps", "give exactly one of budget_cell_steps and "
                           f"budget_core_hours (got {', '.join(given) or 'none'})")
    v = number_of(table, given[0], None, 0.0, True)
    return v if given[0] == "budget_cell_steps" else v * 3600.0 * DEFAULT_RATE


def _rules(table: Mapping) -> int:
    v = table.get("rules", RULES[-1])
    if isinstance(v, bool) or v not in RULES:
        raise JobSpecError("refine.rules", f"must be one of {', '.join(map(str, RULES))} "
                           f"(1: issue 15's stopping rules, 2 and 3: issue 23's), got {v!r}")
    return int(v)


def parse_refine(table: Any) -> RefineSpec:
    """Validate a ``[refine]`` table; :class:`JobSpecError` names the field and the allowed range."""
    if not isinstance(table, Mapping):
        raise JobSpecError("refine", "must be a table")
    for k in table:
        if k not in _KEYS:
            raise JobSpecError(f"refine.{k}", f"unknown key (allowed: {', '.join(sorted(_KEYS))})")
    reps = number_of(table, "replicas", 1, 1, False, True)
    cross = number_of(table, "crossing_replicas", max(4, reps), reps, False, True)
    only_flock = "J" not in table and "flock_p0" in table  # then target may be given as flock_target
    target = number_of(table, "target", table.get("flock_target") if only_flock else None, 0.0, True)
    rs = RefineSpec(
        J=_values(table, "J", "J", "flock_p0" not in table),
        p0=bracket_of(table, "p0", "p0") if "J" in table else (0.0, 0.0), target=target,
        budget=budget_of(table), replicas=reps, crossing_replicas=cross,
        max_replicas=number_of(table, "max_replicas", max(16, cross), cross, False, True),
        initial_points=number_of(table, "initial_points", 3, 2, False, True),
        flock_initial_points=number_of(table, "flock_initial_points", table.get("initial_points", 3), 2, False, True),
        resolution=number_of(table, "resolution", 1e-4, 10.0 ** -DIGITS, False),
        max_rounds=number_of(table, "max_rounds", 40, 1, False, True),
        flock_p0=_values(table, "flock_p0", "p0", False),
        flock_J=bracket_of(table, "flock_J", "J") if "flock_p0" in table else None,
        flock_target=number_of(table, "flock_target", target, 0.0, True),
        flock_resolution=number_of(table, "flock_resolution", 1e-3, 10.0 ** -DIGITS, False),
        rules=_rules(table), rules_stated="rules" in table)
    if "flock_J" in table and not rs.flock_p0:
        raise JobSpecError("refine.flock_J", "given without refine.flock_p0 (the p0 of the flocking lines)")
    return rs


# --------------------------------------------------------------------------------------------
# Lines and rounds
# --------------------------------------------------------------------------------------------
@dataclass
class Line:
    """One search: ``kind`` "p_c" (over p0 at fixed J) or "J_flock" (over J at fixed p0)."""

    kind: str
    fixed: float
    bracket: tuple[float, float]
    target: float
    resolution: float
    points: dict[float, int] = field(default_factory=dict)  # value on the axis -> replicas
    status: str = "running"  # running | target | resolution | budget | no bracket | max rounds
    rules: int = 1           # RULES
    confirmed: bool = False  # rules 2: the last round was the confirmation round at the target
    stopped_confirmed: bool = False  # rules 2: stopped at the target after a confirmation round

    @property
    def name(self) -> str:
        return f"p_c(J={self.fixed:g})" if self.kind == "p_c" else f"J_flock(p0={self.fixed:g})"

    @property
    def axis(self) -> str:
        return "p0" if self.kind == "p_c" else "J"

    def params(self, x: float) -> dict[str, float]:
        """The (p0, J) of the point at ``x`` on this line's axis."""
        return {"p0": x, "J": self.fixed} if self.kind == "p_c" else {"p0": self.fixed, "J": x}


@dataclass
class LineResult:
    """A line's estimate from its points: value, total error and its two parts, and the points
    that fix it (a peak at an edge: that edge and its neighbour); ``value`` NaN without one."""

    value: float
    err: float
    err_resample: float
    err_interpolation: float
    fixing: tuple[float, ...]
    err_model: float = 0.0        # rules 2, peaks: the spread of the local models
    n_local: int = 0              # rules 2, peaks: points around the maximum (up to 5)
    spacing: float = math.nan     # largest gap between neighbouring fixing points
    x_max: float = math.nan       # peaks: the grid maximum


def make_lines(rs: RefineSpec) -> list[Line]:
    """Every line of the refinement, p_c lines first, with their round-0 points."""
    lines = [Line("p_c", J, rs.p0, rs.target, rs.resolution, rules=rs.rules) for J in rs.J]
    lines += [Line("J_flock", p0, rs.flock_J, rs.flock_target, rs.flock_resolution, rules=rs.rules)  # type: ignore[arg-type]
              for p0 in rs.flock_p0]
    for ln in lines:
        lo, hi = ln.bracket
        ln.points = {canon(x): rs.replicas for x in np.linspace(lo, hi, rs.initial(ln.kind))}
    return lines


def measure_line(line: Line, values: Mapping[float, tuple[float, float]], n_boot: int = 300) -> LineResult:
    """The line's estimate from ``values`` (axis value -> (point value, point error): D_self for
    p_c lines, χ_φ for J_flock lines), by the analysis' own line functions: under rules 2 a
    peak by :func:`spvmpi.analysis.local_models.peak_line` and a crossing by
    :func:`~spvmpi.analysis.local_models.crossing_line` (local models, their spread the model
    error; no separate interpolation term)."""
    from spvmpi.analysis import local_models, phases

    xs = np.array(sorted(values))
    v = np.array([values[x][0] for x in xs])
    e = np.array([values[x][1] for x in xs])
    if line.rules >= 3:
        return _measure_window(line, xs, v, e, n_boot)
    if line.kind == "p_c" and line.rules >= 2:
        r = local_models.crossing_line(xs, v, e, phases.D_SOLID, n_boot=n_boot, seed=0)
        val, k = r["x_c"], r["k"]
        r["err_interpolation"] = 0.0
        fixing = () if k < 0 else (float(xs[k]), float(xs[k + 1]))
    elif line.kind == "p_c":
        r = phases.solid_liquid_line(xs, v, e, n_boot=n_boot, seed=0)
        val, k = r["x_c"], phases.first_bracket(xs, v, phases.D_SOLID, 1e-6, "up")[2]
        fixing = () if k is None else (float(xs[k]), float(xs[k + 1]))
    elif line.rules >= 2:
        r = local_models.peak_line(xs, v, e, n_boot=n_boot, seed=0)
        val = np.nan if r["at_edge"] else r["x_peak"]
        r["err_interpolation"] = 0.0
    else:
        r = phases.flocking_line(xs, v, e, n_boot=n_boot, seed=0)
        val = np.nan if r["at_edge"] else r["J_c"]
    x_max = math.nan
    if line.kind != "p_c":
        k = int(np.nanargmax(v)) if np.isfinite(v).any() else 0
        x_max = float(xs[k])
        w = 2 if line.rules >= 2 and not r["at_edge"] else 1  # rules 2: the five local points
        fixing = tuple(float(x) for x in xs[max(k - w, 0):k + w + 1])  # at an edge: the edge and its neighbour
    gaps = np.diff(fixing) if len(fixing) >= 2 else np.array([np.nan])
    return LineResult(float(val), float(r["err"]), float(np.nan_to_num(r["err_resample"])),
                      float(np.nan_to_num(r["err_interpolation"])), fixing,
                      float(r.get("err_model", 0.0)), int(r.get("n_local", 0)), float(np.max(gaps)), x_max)


def _measure_window(line: Line, xs, v, e, n_boot: int) -> LineResult:
    """Rules 3: the line by :func:`spvmpi.analysis.local_models.window_line`. The fixing points
    are the fit window (a peak anchored at an edge: NaN value, the window by that edge). The
    spacing of a peak is the widest gap of its window; that of a crossing the gap that holds
    the root (the straight-line fit over the window uses every point in it whatever their
    spacing, so only the bracket of the root must be as fine as the target needs)."""
    from spvmpi.analysis import local_models, phases

    r = local_models.window_line("crossing" if line.kind == "p_c" else "peak", xs, v, e, phases.D_SOLID,
                                 n_boot=n_boot, seed=0)
    lo, hi = r["window"]
    val = float(r["value"])
    fixing = tuple(float(x) for x in xs[lo:hi + 1]) if lo >= 0 else ()
    gaps = np.diff(fixing) if len(fixing) >= 2 else np.array([np.nan])
    if line.kind == "p_c" and np.isfinite(val):  # the gap that holds the root: a line fit needs no finer window
        k = int(np.clip(np.searchsorted(xs, val) - 1, 0, xs.size - 2))
        gaps = np.array([xs[k + 1] - xs[k]])
    x_max = float(xs[np.argmin(np.abs(xs - val))]) if np.isfinite(val) else math.nan
    return LineResult(val, float(r["err"]), float(np.nan_to_num(r["err_resample"])), 0.0, fixing, 0.0,
                      int(r["n_local"]), float(np.max(gaps)), x_max)


def _window_abscissae(line: Line, res: LineResult) -> list[float]:
    """Rules 3: for a peak, the midpoint of every gap of the fit window wider than
    :func:`spacing_needed`; for a crossing, in the gap that holds the root if it is wider, the
    root itself kept a quarter of the gap from its ends (the safeguarded secant step of rules 1
    and 2)."""
    xs = sorted(line.points)
    h_t = spacing_needed(line)
    cands = []
    for a, b in zip(res.fixing[:-1], res.fixing[1:]):
        if b - a <= h_t * (1.0 + 1e-9) or (line.kind == "p_c" and not a <= res.value <= b):
            continue
        h = b - a
        if line.kind == "p_c" and a <= res.value <= b:
            cands.append(min(max(res.value, a + h / 4), b - h / 4))
        else:
            cands.append(0.5 * (a + b))
    out = []
    for c in map(canon, cands):
        if min(abs(c - x) for x in xs) >= line.resolution and c not in out:
            out.append(c)
    return out


def _new_abscissae(line: Line, res: LineResult) -> list[float]:
    """Values that shrink the interpolation error: a safeguarded secant step inside the bracket
    (p_c) or the midpoints beside the maximum (J_flock); those too close to a point are dropped."""
    xs = sorted(line.points)
    if line.kind == "p_c":
        a, b = res.fixing
        h = b - a
        cands = [min(max(res.value, a + h / 4), b - h / 4)]
    else:
        if line.rules >= 2 and np.isfinite(res.x_max):  # rules 1 keep their own choice
            k = xs.index(res.x_max)
        else:
            k = xs.index(res.fixing[1]) if len(res.fixing) == 3 else xs.index(res.fixing[0])
        cands = [0.5 * (xs[i] + xs[i + 1]) for i in (k - 1, k) if 0 <= i < len(xs) - 1]
    out = []
    for c in map(canon, cands):
        if min(abs(c - x) for x in xs) >= line.resolution and c not in out:
            out.append(c)
    return out


def _raised(line: Line, xs, rs: RefineSpec, at_least: int) -> dict[float, int]:
    """The points of ``xs`` whose replicas double (to at least ``at_least``, at most
    ``max_replicas``), with their new counts; those already at the cap are left out."""
    want = {x: min(rs.max_replicas, max(at_least, 2 * line.points[x])) for x in xs}
    return {x: r for x, r in want.items() if r > line.points[x]}


def spacing_needed(line: Line) -> float:
    """The widest spacing of the fixing points that the target allows: h_t = target·√6, whose
    interpolation error h/√12 is target/√2 (the pricing's own rule, :func:`estimate_tasks`)."""
    return max(line.target * math.sqrt(6.0), line.resolution)


def next_points(line: Line, res: LineResult, rs: RefineSpec) -> dict[float, int]:
    """The points (value -> total replicas) the next round adds or raises for ``line``; sets
    ``line.status`` when the line is finished. Depends only on ``line``, ``res`` and, under
    rules 2, whether the last round confirmed (``line.confirmed``)."""
    if line.rules >= 3:
        return _next_points_3(line, res, rs)
    if line.rules >= 2:
        return _next_points_2(line, res, rs)
    if not np.isfinite(res.value):  # lost its bracket to noise (a peak now at an edge): more replicas there
        more = _raised(line, res.fixing, rs, 1)
        if not more:
            line.status = "no bracket"
        return more
    low_reps = [x for x in res.fixing if line.points[x] < rs.crossing_replicas]
    if res.err <= line.target and not low_reps:
        line.status = "target"
        return {}
    if res.err_interpolation >= res.err_resample:
        new = _new_abscissae(line, res)
        if new:
            return {x: rs.replicas for x in new}
    raised = _raised(line, res.fixing, rs, rs.crossing_replicas)
    if not raised:
        new = _new_abscissae(line, res)
        if new:
            return {x: rs.replicas for x in new}
        line.status = "resolution"
    return raised


def _next_points_2(line: Line, res: LineResult, rs: RefineSpec) -> dict[float, int]:
    """Issue 23's rules. A line may stop at its target only when (i) its error is at most the
    target with ≥ ``crossing_replicas`` at the fixing points, (ii) the fixing points are no
    wider apart than :func:`spacing_needed` (an error that happens to be small on a coarse
    bracket does not count) and (iii) a peak has five local points; and then only after a
    *confirmation round*: fresh replicas at the fixing points (their replicas doubled) and the
    conditions met again on the grown data, so that the first noisy dip of the error below the
    target (optional stopping) does not end the line. At ``max_replicas`` no fresh replicas
    exist and the line stops unconfirmed."""
    if not np.isfinite(res.value):
        return _lost(line, res, rs)
    coarse, few, ready = _design(line, res, rs, 5)
    if ready:
        return _confirm_or_stop(line, res, rs)
    shape = res.err_interpolation + res.err_model >= res.err_resample
    if coarse or few or shape:
        new = _new_abscissae(line, res)
        if new:
            return {x: rs.replicas for x in new}
    raised = _raised(line, res.fixing, rs, rs.crossing_replicas)
    if not raised:
        # at max_replicas: a finer spacing only helps when the shape, not the noise, limits
        new = _new_abscissae(line, res) if shape else []
        if new:
            return {x: rs.replicas for x in new}
        line.status = "resolution"
    return raised


def _lost(line: Line, res: LineResult, rs: RefineSpec) -> dict[float, int]:
    """Rules 2 and 3, a line without a value (its peak at an edge): more replicas at its fixing
    points, or the status "no bracket" when they are at ``max_replicas``."""
    line.confirmed = False
    more = _raised(line, res.fixing, rs, 1)
    if not more:
        line.status = "no bracket"
    return more


def _design(line: Line, res: LineResult, rs: RefineSpec, min_local: int) -> tuple[bool, bool, bool]:
    """Rules 2 and 3: (the fixing points are wider apart than :func:`spacing_needed`, a peak
    has fewer than ``min_local`` local points, the stop conditions hold: error ≤ target with
    ≥ ``crossing_replicas`` at every fixing point and neither of the two). Not ready clears
    ``line.confirmed``."""
    low_reps = any(line.points[x] < rs.crossing_replicas for x in res.fixing)
    coarse = not res.spacing <= spacing_needed(line) * (1.0 + 1e-9)
    few = line.kind == "J_flock" and res.n_local < min_local
    ready = res.err <= line.target and not (low_reps or coarse or few)
    if not ready:
        line.confirmed = False
    return coarse, few, ready


def _confirm_or_stop(line: Line, res: LineResult, rs: RefineSpec) -> dict[float, int]:
    """Rules 2 and 3, the stop conditions met: the confirmation round (fresh replicas at the
    fixing points) unless the last round was one; then the line stops at its target."""
    fresh = {} if line.confirmed else _raised(line, res.fixing, rs, rs.crossing_replicas)
    if not fresh:
        line.status, line.stopped_confirmed = "target", line.confirmed
    line.confirmed = bool(fresh)
    return fresh


def _next_points_3(line: Line, res: LineResult, rs: RefineSpec) -> dict[float, int]:
    """Rules 3: the stop conditions of rules 2 on the fit window (error ≤ target, ≥
    ``crossing_replicas`` at every window point, no window gap wider than
    :func:`spacing_needed`, a peak window of at least six points), then the confirmation round.
    Otherwise: a coarse window is filled (:func:`_window_abscissae`); a fine one gets its
    replicas doubled; at ``max_replicas`` the line stops at ``resolution`` (the target is out
    of reach of the points' noise)."""
    from spvmpi.analysis.local_models import PEAK_DEGREE

    if not np.isfinite(res.value):
        return _lost(line, res, rs)
    coarse, few, ready = _design(line, res, rs, PEAK_DEGREE + 2)
    if ready:
        return _confirm_or_stop(line, res, rs)
    if coarse or few:
        new = _window_abscissae(line, res)
        if new:
            return {x: rs.replicas for x in new}
    raised = _raised(line, res.fixing, rs, rs.crossing_replicas)
    if not raised:
        line.status = "resolution"
    return raised


# --------------------------------------------------------------------------------------------
# A-priori cost (for --dry-run)
# --------------------------------------------------------------------------------------------
def estimate_tasks(line: Line, rs: RefineSpec) -> dict[str, float]:
    """Tasks of one line, adaptive and on a uniform grid of the same precision, before any run.

    Adaptive: the round-0 points, one bisection point per halving of the bracket spacing down to
    h_t = target·√6 (an interpolation error h/√12 of target/√2, half the error budget in
    quadrature), then ``crossing_replicas`` at the points that fix the line (2 for a crossing,
    3 for a peak), and under rules 2 the confirmation round (as many again at those points).
    Grid: spacing h_t over the bracket, each point with ``crossing_replicas`` (a grid does not
    know beforehand which points will fix the line).
    """
    lo, hi = line.bracket
    h_t = max(line.target * math.sqrt(6.0), line.resolution)
    n0 = rs.initial(line.kind)
    h0 = (hi - lo) / (n0 - 1)
    steps = max(0, math.ceil(math.log2(h0 / h_t))) if h0 > h_t else 0
    n_fix = 2 if line.kind == "p_c" else 3
    per = 1 if line.kind == "p_c" else 2
    adaptive = (n0 + per * steps) * rs.replicas + n_fix * (rs.crossing_replicas - rs.replicas)
    if rs.rules >= 2:
        adaptive += n_fix * min(rs.crossing_replicas, rs.max_replicas - rs.crossing_replicas)
    grid_points = math.ceil((hi - lo) / h_t) + 1
    return {"adaptive": adaptive, "grid": grid_points * rs.crossing_replicas, "grid_points": grid_points,
            "rounds": 1 + steps + 1}
