"""Adaptive flocking onsets across system sizes: the ``[refine]`` onset line (issue 23).

A finite-N susceptibility peak is not the onset of the infinite system (docs/ANALYSIS.md,
"Finite-size scaling"). An onset line therefore runs the SAME J values at every size of the
job's ``n_cells`` (at a fixed p0 and the job's other parameters), measures the Binder cumulant
U_P(J; N) of the polarisation at each point (``spvmpi.analysis.moments``), and estimates
J_c(∞) from the Binder crossings of every pair of sizes (:func:`spvmpi.analysis.fss.onset`:
extrapolated in N̄^(−θ), with a statistical and a systematic error). Rounds, from the analysed
results of the earlier rounds only:

1. round 0: ``onset_initial_points`` (≥ 4) J values evenly spaced over the bracket, at every size;
   no crossing in any pair: exit 2 naming ``refine.onset_J``;
2. while the J spacing around the crossing is wider than h_t = target·√6 (the pricing's own
   rule, docs/REFINE.md: the interpolation error h/√12 is then ≤ target/√2): the midpoints of the
   three intervals around the crossing, at every size;
3. otherwise the replicas at the four J values around the crossing double (every size), up to
   ``max_replicas``;
4. the line stops at ``target`` only when the TOTAL error of J_c(∞) (statistical ⊕ systematic)
   is ≤ ``onset_target``, the spacing there is ≤ h_t and those points have at least
   ``crossing_replicas`` replicas; at ``systematic`` when, with that spacing and those
   replicas, the systematic error (the drift of the crossings across sizes) alone exceeds the
   target while the statistical one is below half of it (more replicas cannot help: larger
   sizes are needed); else at ``resolution`` (nothing left to add), ``budget`` or
   ``max rounds``.

The job file: ``n_cells`` with at least two sizes, one value of each model parameter other than
p0 and J, observables including ``polarisation``, and in ``[refine]`` the keys ``onset_p0``,
``onset_J`` (a bracket [lo, hi], or a table of brackets per size whose common part is the
line's bracket), ``onset_target`` (J units), a budget, and optionally ``onset_initial_points``,
``onset_resolution``, ``replicas``, ``crossing_replicas``, ``max_replicas``, ``max_rounds``.
An onset line runs alone in its job (no ``J`` or ``flock_p0`` lines beside it).

The run is :func:`spvmpi.ensemble.runner.run_job` on one folder per round (explicit points at
every size, :attr:`JobSpec.points`), so it is resumable, rank-independent and reuses every
finished task, like the other refine lines (:mod:`spvmpi.refine.run`). Units: J in
μ K_A A0, costs in cell-steps.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from spvmpi.ensemble import jobspec
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError
from spvmpi.refine.plan import DIGITS, bracket_of, budget_of, number_of, canon

__all__ = ["OnsetSpec", "OnsetLine", "OnsetResult", "is_onset_table", "parse_onset", "load",
           "next_points", "onset_rounds", "round_spec", "plan_cost", "run_onset", "cli_run",
           "QUANTITY", "OBSERVABLE"]

#: the analysed scalar an onset line follows, and the observable a job needs for it
QUANTITY, OBSERVABLE = "binder_P", "polarisation"
_KEYS = {"onset_p0", "onset_J", "onset_target", "onset_initial_points", "onset_resolution",
         "replicas", "crossing_replicas", "max_replicas", "max_rounds", "budget_cell_steps",
         "budget_core_hours"}


def is_onset_table(table: Any) -> bool:
    """True for a ``[refine]`` table that declares an onset line."""
    return isinstance(table, Mapping) and "onset_p0" in table


@dataclass(frozen=True)
class OnsetSpec:
    """The validated onset keys of a ``[refine]`` table (module docstring)."""

    p0: float
    bracket: tuple[float, float]
    target: float
    budget: float
    initial_points: int = 5
    resolution: float = 1e-3
    replicas: int = 1
    crossing_replicas: int = 4
    max_replicas: int = 16
    max_rounds: int = 40

    @property
    def h_target(self) -> float:
        """The spacing the target needs around the crossing: target·√6."""
        return self.target * math.sqrt(6.0)


def _onset_bracket(table: Mapping, sizes: Sequence[int]) -> tuple[float, float]:
    """``onset_J``: one bracket, or one per size (TOML keys = the sizes) whose common part is
    the line's bracket; sizes without a common part cannot share one J grid: refused."""
    v = table.get("onset_J")
    if not isinstance(v, Mapping):
        return bracket_of(table, "onset_J", "J")
    keys = {str(n) for n in sizes}
    if set(v) != keys:
        raise JobSpecError("refine.onset_J", f"a table of brackets needs exactly the sizes of n_cells "
                           f"as keys ({', '.join(sorted(keys, key=int))}), got {', '.join(sorted(v))}")
    br = {k: bracket_of({"onset_J": b}, "onset_J", "J") for k, b in v.items()}
    lo, hi = max(b[0] for b in br.values()), min(b[1] for b in br.values())
    if not lo < hi:
        raise JobSpecError("refine.onset_J", "the sizes have no common J range ("
                           + ", ".join(f"N = {k}: [{b[0]:g}, {b[1]:g}]" for k, b in sorted(br.items(), key=lambda kv: int(kv[0])))
                           + "): an onset line places the same J values at every size")
    return lo, hi


def parse_onset(table: Any, sizes: Sequence[int]) -> OnsetSpec:
    """Validate the onset keys of a ``[refine]`` table for a job over ``sizes``;
    :class:`JobSpecError` names the field and the allowed range."""
    for k in table:
        if k not in _KEYS:
            raise JobSpecError(f"refine.{k}", f"not a key of an onset line (allowed: {', '.join(sorted(_KEYS))}); "
                               "an onset line runs alone in its job")
    if len(sizes) < 2:
        raise JobSpecError("n_cells", f"an onset line needs at least 2 sizes (Binder crossings between "
                           f"sizes), got {list(sizes)}")
    p0v = table.get("onset_p0")
    if isinstance(p0v, bool) or not isinstance(p0v, (int, float)) or not math.isfinite(p0v):
        raise JobSpecError("refine.onset_p0", f"must be one finite p0 value, got {p0v!r}")
    problem = jobspec.param_problem("p0", float(p0v))
    if problem:
        raise JobSpecError("refine.onset_p0", f"p0 {problem}")
    reps = number_of(table, "replicas", 1, 1, False, True)
    cross = number_of(table, "crossing_replicas", max(4, reps), reps, False, True)
    os_ = OnsetSpec(
        p0=canon(p0v), bracket=_onset_bracket(table, sizes),
        target=number_of(table, "onset_target", None, 0.0, True), budget=budget_of(table),
        initial_points=number_of(table, "onset_initial_points", 5, 4, False, True),
        resolution=number_of(table, "onset_resolution", 1e-3, 10.0 ** -DIGITS, False),
        replicas=reps, crossing_replicas=cross,
        max_replicas=number_of(table, "max_replicas", max(16, cross), cross, False, True),
        max_rounds=number_of(table, "max_rounds", 40, 1, False, True))
    if os_.h_target < os_.resolution:
        raise JobSpecError("refine.onset_target", f"{os_.target:g} needs a J spacing target·√6 = "
                           f"{os_.h_target:.3g} below refine.onset_resolution = {os_.resolution:g}: "
                           f"unreachable (allowed: ≥ {os_.resolution / math.sqrt(6.0):.3g})")
    lo, hi = os_.bracket
    if (hi - lo) / (os_.initial_points - 1) < os_.resolution:
        raise JobSpecError("refine.onset_initial_points", f"{os_.initial_points} points over "
                           f"[{lo:g}, {hi:g}] are closer than refine.onset_resolution = {os_.resolution:g}")
    return os_


@dataclass
class OnsetLine:
    """The one onset line: J values (the same at every size) -> replicas, and its status."""

    spec: OnsetSpec
    points: dict[float, int] = field(default_factory=dict)
    status: str = "running"  # running | target | systematic | resolution | budget | no crossing | max rounds

    @property
    def name(self) -> str:
        return f"J_c(inf; p0={self.spec.p0:g})"


@dataclass
class OnsetResult:
    """J_c(∞) of the line with its errors (:func:`spvmpi.analysis.fss.onset`), the J values that
    fix it (the four around the crossing) and the local spacing there."""

    value: float
    err: float
    err_stat: float
    err_sys: float
    fixing: tuple[float, ...]
    spacing: float
    fss: dict = field(default_factory=dict)


def initial_line(os_: OnsetSpec) -> OnsetLine:
    lo, hi = os_.bracket
    return OnsetLine(os_, {canon(x): os_.replicas for x in np.linspace(lo, hi, os_.initial_points)})


def measure(line: OnsetLine, sizes: Sequence[int], values: Mapping[tuple[int, float], tuple[float, float]],
            n_boot: int = 200) -> OnsetResult:
    """J_c(∞) from ``values`` ((N, J) -> (U_P, its error)) by :func:`spvmpi.analysis.fss.onset`
    (seed 0: the same values give the same result on every rank and rerun)."""
    from spvmpi.analysis import fss

    xs = np.array(sorted(line.points))
    us = [np.array([values[(n, x)][0] for x in xs]) for n in sizes]
    es = [np.array([values[(n, x)][1] for x in xs]) for n in sizes]
    ok = [np.isfinite(u) & np.isfinite(e) & (e > 0) for u, e in zip(us, es)]
    r = fss.onset(list(sizes), [xs[k] for k in ok], [u[k] for u, k in zip(us, ok)],
                  [e[k] for e, k in zip(es, ok)], n_boot=n_boot, seed=0)
    x = r["x_c"]
    if not math.isfinite(x):
        return OnsetResult(math.nan, math.nan, math.nan, math.nan, (), math.nan, r)
    k = int(np.clip(np.searchsorted(xs, x) - 1, 0, xs.size - 2))
    fixing = tuple(float(v) for v in xs[max(k - 1, 0):k + 3])
    return OnsetResult(float(x), float(r["err"]), float(r["err_stat"]),
                       float(np.nan_to_num(r["err_sys"])), fixing, float(xs[k + 1] - xs[k]), r)


def next_points(line: OnsetLine, res: OnsetResult) -> dict[float, int]:
    """The J values (-> replicas, at every size) the next round adds or raises; sets
    ``line.status`` when the line is finished (module docstring)."""
    os_ = line.spec
    if not math.isfinite(res.value):
        more = {x: min(os_.max_replicas, 2 * r) for x, r in line.points.items() if r < os_.max_replicas}
        if not more:
            line.status = "no crossing"
        return more
    xs = sorted(line.points)
    low = [x for x in res.fixing if line.points[x] < os_.crossing_replicas]
    fine = res.spacing <= os_.h_target * (1 + 1e-9)
    if res.err <= os_.target and fine and not low:
        line.status = "target"
        return {}
    if fine and not low and res.err_sys > os_.target and res.err_stat <= 0.5 * res.err_sys:
        line.status = "systematic"  # the drift across sizes, not the replicas, limits J_c(∞)
        return {}
    if res.spacing > os_.h_target * (1 + 1e-9):
        new = []
        for a, b in zip(res.fixing[:-1], res.fixing[1:]):
            c = canon(0.5 * (a + b))
            if b - a > os_.h_target * (1 + 1e-9) and min(abs(c - v) for v in xs) >= os_.resolution:
                new.append(c)
        if new:
            return {c: os_.replicas for c in new}
    raised = {x: min(os_.max_replicas, max(os_.crossing_replicas, 2 * line.points[x]))
              for x in res.fixing}
    raised = {x: r for x, r in raised.items() if r > line.points[x]}
    if not raised:
        line.status = "resolution"
    return raised


# --------------------------------------------------------------------------------------------
# Job file, round specs, costs
# --------------------------------------------------------------------------------------------
def load(path: str) -> tuple[JobSpec, OnsetSpec]:
    """The job's settings (a JobSpec over the round-0 points at every size) and the validated
    onset line. Raises :class:`JobSpecError` naming the field."""
    from spvmpi.refine.run import check_budget, check_line_job

    raw = dict(jobspec.read_toml(path))
    table = raw.pop("refine")
    for name in ("p0", "J"):
        if name in raw or name in (raw.get("model") or {}):
            raise JobSpecError(name, "set by the [refine] table (refine.onset_p0, refine.onset_J): remove it")
    n_raw = raw.get("n_cells", (raw.get("system") or {}).get("n_cells"))
    sizes = sorted(int(n) for n in n_raw) if isinstance(n_raw, list) and all(
        isinstance(n, int) and not isinstance(n, bool) for n in n_raw) else None
    if sizes is None:
        raise JobSpecError("n_cells", f"an onset line needs a list of at least 2 sizes, got {n_raw!r}")
    os_ = parse_onset(table, sizes)
    line = initial_line(os_)
    raw["p0"] = [os_.p0]
    raw["J"] = sorted(line.points)
    spec = jobspec.parse(raw, base=Path(path).parent)
    check_line_job(spec, "an onset line")
    if OBSERVABLE not in spec.observables:
        raise JobSpecError("observables", f"an onset line needs {OBSERVABLE!r} (the Binder cumulant U_P)")
    check_budget(plan_cost(spec, line), os_.budget)
    return spec, os_


def _point(spec: JobSpec, p0: float, J: float) -> tuple[float, ...]:
    own = {"p0": p0, "J": J}
    return tuple(own.get(k, v[0]) for k, v in spec.grid.items())


def round_spec(spec: JobSpec, line: OnsetLine) -> JobSpec:
    """The job spec of a round: every J of the line, at every size, with its replicas."""
    points = tuple(sorted((_point(spec, line.spec.p0, x), r) for x, r in line.points.items()))
    grid = {k: tuple(sorted({vals[i] for vals, _ in points})) for i, k in enumerate(spec.grid)}
    return dataclasses.replace(spec, grid=grid, replicas=max(line.points.values()), points=points)


def plan_cost(spec: JobSpec, line: OnsetLine) -> float:
    """Cell-steps of every task of the line (finished or not): Σ_N N × steps × Σ replicas."""
    return sum(line.points.values()) * sum(spec.n_cells) * spec.total_steps


def onset_rounds(spec: JobSpec, os_: OnsetSpec, run_round: Callable[[OnsetLine], str],
                 measure_fn: Callable[[OnsetLine], OnsetResult], *,
                 log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Run rounds until the line stops (pure given ``run_round`` and ``measure_fn``). Returns
    the report dict (``status``: "complete" or the runner's)."""
    line = initial_line(os_)
    res: OnsetResult | None = None
    history: list[dict[str, Any]] = []
    for rnd in range(os_.max_rounds):
        status = run_round(line)
        if status not in ("complete", "failed"):
            return _report(spec, line, res, rnd, status, history)
        res = measure_fn(line)
        history.append({"round": rnd, "tasks": sum(line.points.values()) * len(spec.n_cells),
                        "value": res.value, "err": res.err})
        if rnd == 0 and not math.isfinite(res.value):
            lo, hi = os_.bracket
            raise JobSpecError("refine.onset_J", f"[{lo:g}, {hi:g}] does not bracket a Binder crossing "
                               f"of any pair of sizes after round 0; widen the bracket")
        plan = next_points(line, res)
        log(f"round {rnd}: {line.name} = {res.value:.5g} ± {res.err:.2g} (stat {res.err_stat:.2g}, "
            f"sys {res.err_sys:.2g}; spacing {res.spacing:.3g}) [{line.status}]")
        if line.status == "running" and rnd + 1 == os_.max_rounds:
            line.status = "max rounds"  # the last plan is not run: it stays out of the report
        if line.status != "running":
            return _report(spec, line, res, rnd + 1, "complete", history)
        before = dict(line.points)
        line.points.update(plan)
        if plan_cost(spec, line) > os_.budget:
            line.points = before
            line.status = "budget"
            return _report(spec, line, res, rnd + 1, "complete", history)
    return _report(spec, line, res, os_.max_rounds, "complete", history)  # max_rounds < 1: unreachable


def _report(spec, line, res, rounds, status, history) -> dict[str, Any]:
    row: dict[str, Any] = {"line": line.name, "kind": "onset", "fixed": line.spec.p0,
                           "status": line.status, "target": line.spec.target,
                           "sizes": list(spec.n_cells),
                           "points": {repr(x): n for x, n in sorted(line.points.items())},
                           "tasks": sum(line.points.values()) * len(spec.n_cells)}
    if res is not None:
        row |= {"value": res.value, "err": res.err, "err_stat": res.err_stat, "err_sys": res.err_sys,
                "fixing": list(res.fixing), "spacing": res.spacing, "fss": res.fss}
    return {"status": status, "rounds": rounds, "lines": [row], "tasks": row["tasks"],
            "cell_steps": plan_cost(spec, line), "budget_cell_steps": line.spec.budget,
            "history": history}


# --------------------------------------------------------------------------------------------
# Running on a run folder
# --------------------------------------------------------------------------------------------
class _Measure:
    """Rank 0: U_P at every (N, J) of the line from its task files (each analysed once), under
    ``settings`` (:func:`spvmpi.refine.run.analysis_settings`), recorded in the run folder like
    the other refine lines'."""

    def __init__(self, spec: JobSpec, run_dir: Path, settings: dict[str, Any]):
        self.spec, self.run_dir, self.cache, self.settings = spec, run_dir, {}, settings

    def _value(self, n: int, J: float, replicas: int) -> tuple[float, float]:
        from spvmpi.analysis.task_analysis import AnalysisConfig, analyze_file
        from spvmpi.analysis.stats import combine_replicas
        from spvmpi.ensemble import taskfile

        ests = []
        for rep in range(replicas):
            tid = jobspec.task_id_of(n, dict(zip(self.spec.grid, _point(self.spec, self._p0, J))), rep)
            if tid not in self.cache:
                config = AnalysisConfig(make_figures=False, **self.settings["analysis"])
                res = analyze_file(taskfile.task_path(self.run_dir, tid), config)
                self.cache[tid] = getattr(res, "scalars", {}).get(QUANTITY)  # a TaskError: a missing replica
            if self.cache[tid] is not None:
                ests.append(self.cache[tid])
        e = combine_replicas(ests)
        return e.value, e.err

    def __call__(self, line: OnsetLine) -> OnsetResult:
        from spvmpi.refine.run import record_analysis_settings

        record_analysis_settings(self.run_dir, self.settings)  # the round ran: the folder is ours
        self._p0 = line.spec.p0
        vals = {(n, x): self._value(n, x, r) for n in self.spec.n_cells for x, r in line.points.items()}
        return measure(line, list(self.spec.n_cells), vals)


def run_onset(path: str, comm=None, *, output: str | None = None, use_mpi: bool = True,
              progress: bool = True, limits: bool = True) -> dict[str, Any]:
    """Run (or resume) the onset job at ``path`` on every rank of ``comm``; the report on every
    rank, written to ``RUN/refine.json`` by rank 0."""
    from spvmpi.refine.run import RoundRunner, analysis_settings, check_analysis_settings

    spec, os_ = load(path)
    spec = dataclasses.replace(spec, output=str(output or spec.output))
    run_dir = Path(spec.output).expanduser()
    rr = RoundRunner(comm, use_mpi=use_mpi, progress=progress, limits=limits)
    settings = analysis_settings()
    rr.on_root(lambda: check_analysis_settings(run_dir, settings))  # before any round
    meas = _Measure(spec, run_dir, settings)
    report = onset_rounds(spec, os_, lambda line: rr.run(round_spec(spec, line)),
                          lambda line: rr.on_root(lambda: meas(line)), log=rr.log)
    return rr.finish(report, run_dir, report["status"] == "complete")


def cli_run(args) -> int:
    """``spvmpi run JOB`` for an onset job: exit 0 done, 2 bad input (or no crossing after round
    0), 3 folder not writable, 128+signal interrupted (rerun the same command to resume)."""
    from spvmpi.refine.run import run_from_cli

    if args.dry_run:
        spec, os_ = load(args.job)
        print(f"onset line at p0 = {os_.p0:g}, N = {', '.join(map(str, spec.n_cells))}: round 0 "
              f"{os_.initial_points} J values in [{os_.bracket[0]:g}, {os_.bracket[1]:g}] at every size, "
              f"{plan_cost(spec, initial_line(os_)):.4g} cell-steps; budget {os_.budget:.4g}")
        return 0
    report, rank0, code = run_from_cli(run_onset, args)
    if code is not None:
        return code
    if rank0:
        row = report["lines"][0]
        val = f"{row['value']:.5g} ± {row['err']:.2g}" if "value" in row else "not measured"
        print(f"{row['line']} = {val}: stopped at {row['status']} (target {row['target']:g}, "
              f"{row['tasks']} tasks over N = {', '.join(map(str, row['sizes']))}); report: "
              f"{report['run_dir']}/refine.json")
    return 0
