"""Adaptive phase lines, the run: rounds of grown job specs on one run folder (docs/REFINE.md).

Each round turns the points of every line into one job spec (:func:`round_spec`: the job's
settings with explicit (p0, J) points) and runs it with :func:`spvmpi.ensemble.runner.run_job`
on the same folder, every rank taking part. Finished tasks are reused bit for bit, so rerunning
the same command after a kill re-derives every finished round from the task files on disk and
continues where it stopped. After each round rank 0 analyses the task files of the lines (per
task :func:`spvmpi.analysis.pipeline.analyze_file` under :func:`analysis_settings`, replicas
combined by :func:`spvmpi.analysis.stats.combine_replicas`) and broadcasts the point values;
every rank then plans the next round from them alone (:func:`spvmpi.refine.plan.next_points`),
so the run is the same on any number of ranks.

Two files in the run folder: ``refine_analysis.json`` records the analysis settings the rounds
are planned with (written once the first round has run); a resumed run whose settings differ
(another code version's analysis defaults) is refused before it runs anything
(:func:`check_analysis_settings`), since replanning from the same task files under other
settings would silently mix two plans. ``refine.json`` is the report, rewritten at the end;
nothing reads it back.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from spvmpi.ensemble import jobspec
from spvmpi.ensemble.jobspec import JobSpec, JobSpecError
from spvmpi.ensemble.taskfile import SETTINGS_RECORD
from spvmpi.refine.plan import (
    Line,
    LineResult,
    RefineSpec,
    estimate_tasks,
    make_lines,
    measure_line,
    next_points,
    parse_refine,
)

__all__ = ["load", "is_refine_job", "round_spec", "plan_cost", "refine_rounds", "run_refine",
           "analysis_settings", "check_analysis_settings", "record_analysis_settings",
           "price", "dry_run", "price_table", "cli_run", "main", "QUANTITY", "ANALYSIS_FILE",
           "RoundRunner", "stopped_exit", "is_rank0", "run_from_cli", "check_line_job", "recorded_rules",
           "check_budget"]

#: the analysed scalar each kind of line follows
QUANTITY = {"p_c": "d_self", "J_flock": "chi"}
_NEEDS = {"p_c": "d_self", "J_flock": "chi_phi"}  # observable of the job that gives it
#: the record of the analysis settings in the run folder
ANALYSIS_FILE = SETTINGS_RECORD


# --------------------------------------------------------------------------------------------
# The job file
# --------------------------------------------------------------------------------------------
def is_refine_job(path: str) -> bool:
    """True when the job file parses as TOML and has a ``[refine]`` table."""
    try:
        return "refine" in jobspec.read_toml(path)
    except JobSpecError:
        return False


def load(path: str) -> tuple[JobSpec, RefineSpec]:
    """The job's settings (a JobSpec over every value the refinement starts from) and its
    validated ``[refine]`` table. Raises :class:`JobSpecError` naming the field."""
    raw = dict(jobspec.read_toml(path))
    rs = parse_refine(raw.pop("refine"))
    for name in ("p0", "J"):
        if name in raw or name in (raw.get("model") or {}):
            raise JobSpecError(name, "set by the [refine] table (refine.J, refine.p0, refine.flock_p0, "
                                     "refine.flock_J): remove it")
    lines = make_lines(rs)
    raw["p0"] = sorted({ln.params(x)["p0"] for ln in lines for x in ln.points})
    raw["J"] = sorted({ln.params(x)["J"] for ln in lines for x in ln.points})
    spec = jobspec.parse(raw)
    check_line_job(spec, "a refine job", "(a line per run folder)")
    if len(spec.n_cells) != 1:
        raise JobSpecError("n_cells", f"a refine job locates lines at one system size, got {list(spec.n_cells)}")
    for ln in lines:
        if _NEEDS[ln.kind] not in spec.observables:
            raise JobSpecError("observables", f"the {ln.kind} lines need {_NEEDS[ln.kind]!r}")
    check_budget(plan_cost(spec, lines), rs.budget, f" (the bracketing points of {len(lines)} line(s))")
    return spec, rs


def check_line_job(spec: JobSpec, what: str, why: str = "") -> None:
    """A line job holds one value of every model parameter but p0 and J (JobSpecError naming it)."""
    for k, v in spec.grid.items():
        if len(v) != 1 and k not in ("p0", "J"):
            raise JobSpecError(k, f"{what} takes one {k} value{' ' + why if why else ''}, got {list(v)}")


def check_budget(first: float, budget: float, detail: str = "") -> None:
    """The first round must fit the budget (JobSpecError naming refine.budget_cell_steps)."""
    if first > budget:
        raise JobSpecError("refine.budget_cell_steps", f"{budget:.4g} cell-steps is less than the first "
                           f"round's {first:.4g}{detail}")


# --------------------------------------------------------------------------------------------
# Lines -> job specs and costs
# --------------------------------------------------------------------------------------------
def _params(spec: JobSpec, line: Line, x: float) -> dict[str, float]:
    own = line.params(x)
    return {k: own.get(k, v[0]) for k, v in spec.grid.items()}


def _point(spec: JobSpec, line: Line, x: float) -> tuple[float, ...]:
    """The model parameter values (grid order) of the line's point at ``x``."""
    return tuple(_params(spec, line, x).values())


def round_spec(spec: JobSpec, lines: Sequence[Line]) -> JobSpec:
    """One job spec for a round: the job's settings and, as explicit :attr:`JobSpec.points`,
    every point of every line with the most replicas any line asks of it. Its tasks are exactly
    the lines' tasks, so all ranks share one queue (no rank idles between lines)."""
    reps: dict[tuple[float, ...], int] = {}
    for ln in lines:
        for x, r in ln.points.items():
            key = _point(spec, ln, x)
            reps[key] = max(r, reps.get(key, 0))
    points = tuple(sorted(reps.items()))
    grid = {k: tuple(sorted({vals[i] for vals in reps})) for i, k in enumerate(spec.grid)}
    return dataclasses.replace(spec, grid=grid, replicas=max(reps.values()), points=points)


def _task_keys(spec: JobSpec, lines: Sequence[Line]) -> set[tuple]:
    return {(_point(spec, ln, x), rep) for ln in lines for x, r in ln.points.items() for rep in range(r)}


def plan_cost(spec: JobSpec, lines: Sequence[Line]) -> float:
    """Cell-steps of every distinct task the lines' points need (finished or not)."""
    return len(_task_keys(spec, lines)) * spec.n_cells[0] * spec.total_steps


# --------------------------------------------------------------------------------------------
# The rounds (pure given run_round and measure)
# --------------------------------------------------------------------------------------------
def _grow(spec: JobSpec, rs: RefineSpec, lines: Sequence[Line], plans: dict[int, dict[float, int]]) -> None:
    """Add each line's planned points in line order while the whole plan fits the budget; a
    line whose points do not fit stops with status "budget"."""
    for i, ln in enumerate(lines):
        if i not in plans:
            continue
        before = dict(ln.points)
        ln.points.update(plans[i])
        if plan_cost(spec, lines) > rs.budget:
            ln.points = before
            ln.status = "budget"


def _check_brackets(lines: Sequence[Line], results: Sequence[LineResult], status: str = "complete") -> None:
    bad = [ln for ln, r in zip(lines, results) if not math.isfinite(r.value)]
    if bad and status == "failed":  # failed tasks, not the bracket, may have left the line unmeasured
        ln = bad[0]
        raise JobSpecError("refine", f"{ln.name} could not be measured after round 0: tasks of the round "
                           "failed (RUN_DIR/summary.csv names them and why): fix their cause and run again "
                           f"into a new output folder; {len(bad)} line(s) unmeasured")
    if bad:
        ln = bad[0]
        field = "refine.p0" if ln.kind == "p_c" else "refine.flock_J"
        what = ("D_self does not cross 1e-3 upwards" if ln.kind == "p_c"
                else "the chi_phi maximum is at an edge")
        fix = "widen the bracket" if ln.kind == "p_c" else (
            "widen the bracket, or raise refine.flock_initial_points if the peak may lie between "
            "the edge and its neighbour")
        raise JobSpecError(field, f"[{ln.bracket[0]:g}, {ln.bracket[1]:g}] does not bracket {ln.name}: "
                           f"{what} (after round 0; {len(bad)} line(s)); {fix}")


def refine_rounds(spec: JobSpec, rs: RefineSpec, run_round: Callable[[list[Line]], str],
                  measure: Callable[[list[Line]], list[LineResult]], *,
                  stop_after: int | None = None, log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Run rounds until every line has stopped. ``run_round(lines)`` runs the lines' points and
    returns the runner status; ``measure(lines)`` gives each line's :class:`LineResult` from the
    finished tasks. ``stop_after``: return after that many rounds (an interruption between
    rounds, for the tests). Returns the report dict (``status``: "complete" or the runner's)."""
    lines = make_lines(rs)
    results: list[LineResult] = []
    history: list[dict[str, Any]] = []  # per round: distinct tasks so far, each line's value and error
    for rnd in range(rs.max_rounds):
        status = run_round([ln for ln in lines])
        if status not in ("complete", "failed"):
            return _report(spec, rs, lines, results, rnd, status, history)
        results = measure(lines)
        history.append({"round": rnd, "tasks": len(_task_keys(spec, lines)),
                         "lines": [[r.value, r.err] for r in results]})
        if rnd == 0:
            _check_brackets(lines, results, status)
        plans = {i: next_points(ln, r, rs) for i, (ln, r) in enumerate(zip(lines, results))
                 if ln.status == "running"}
        log(f"round {rnd}: " + "; ".join(f"{ln.name} = {r.value:.5g} ± {r.err:.2g} [{ln.status}]"
                                         for ln, r in zip(lines, results)))
        if rnd + 1 < rs.max_rounds:  # the last round's plan is not run: it stays out of the report
            _grow(spec, rs, lines, {i: p for i, p in plans.items() if p})
        if not any(ln.status == "running" for ln in lines) or (stop_after is not None and rnd + 1 >= stop_after):
            return _report(spec, rs, lines, results, rnd + 1,
                           "complete" if stop_after is None or rnd + 1 < stop_after else "paused", history)
    for ln in lines:
        if ln.status == "running":
            ln.status = "max rounds"
    return _report(spec, rs, lines, results, rs.max_rounds, "complete", history)


def _grid_equivalent(spec: JobSpec, rs: RefineSpec, ln: Line, r: LineResult) -> dict[str, float]:
    """Tasks of a uniform grid over the bracket with the same precision as the line reached:
    spacing err·√6 (interpolation error ≤ err/√2) and, at every point, the replicas the line
    needed at its fixing points; ``target_points``/``target_tasks``: the same for the line's
    target instead of the error reached (a grid that stops at the target)."""
    if not math.isfinite(r.err) or r.err <= 0:
        return {"points": math.nan, "tasks": math.nan}
    lo, hi = ln.bracket
    reps = max((ln.points[x] for x in r.fixing), default=rs.replicas)
    pts, at_target = (math.ceil((hi - lo) / max(e * math.sqrt(6.0), ln.resolution)) + 1
                      for e in (r.err, max(r.err, ln.target)))
    return {"points": pts, "replicas": reps, "tasks": pts * reps,
            "target_points": at_target, "target_tasks": at_target * reps}


def _report(spec, rs, lines, results, rounds, status, history=()) -> dict[str, Any]:
    """The refinement's report (``refine.json``): per line its value, errors, points, stop
    status and grid equivalent; the distinct tasks and cell-steps; per round (``history``) the
    distinct tasks so far and every line's [value, error] after it (error against cost)."""
    task_cost = spec.n_cells[0] * spec.total_steps
    rows = []
    for i, ln in enumerate(lines):
        r = results[i] if i < len(results) else None
        row = {"line": ln.name, "kind": ln.kind, "fixed": ln.fixed, "status": ln.status,
               "target": ln.target, "points": {repr(x): n for x, n in sorted(ln.points.items())},
               "tasks": sum(ln.points.values())}
        if r is not None:
            row |= {"value": r.value, "err": r.err, "err_resample": r.err_resample,
                    "err_interpolation": r.err_interpolation, "fixing": list(r.fixing),
                    "grid_equivalent": _grid_equivalent(spec, rs, ln, r)}
            if rs.rules >= 2:  # rules 1 reports stay as they were
                row |= {"rules": rs.rules, "err_model": r.err_model, "n_local": r.n_local,
                        "spacing": r.spacing, "confirmed": ln.stopped_confirmed}
        rows.append(row)
    used = len(_task_keys(spec, lines))
    grid = sum(row.get("grid_equivalent", {}).get("tasks", math.nan) for row in rows)
    grid_t = sum(row.get("grid_equivalent", {}).get("target_tasks", math.nan) for row in rows)
    return {"status": status, "rounds": rounds, "lines": rows, "tasks": used,
            "cell_steps": used * task_cost, "budget_cell_steps": rs.budget,
            "grid_equivalent_tasks": grid, "ratio": grid / used if used else math.nan,
            "grid_at_target_tasks": grid_t, "ratio_at_target": grid_t / used if used else math.nan,
            "task_cell_steps": task_cost, "history": list(history)}


# --------------------------------------------------------------------------------------------
# Running and measuring on a run folder
# --------------------------------------------------------------------------------------------
def analysis_settings(rules: int = 1) -> dict[str, Any]:
    """The settings the rounds are measured and planned with: every field of the analysis
    configuration that changes a value (:class:`spvmpi.analysis.pipeline.AnalysisConfig`,
    figures off), the scalar each kind of line follows and, from rules 2 on, the planner's
    ``refine.rules`` (a folder recorded without it was planned under rules 1, the only ones
    then, so it records the same settings as a rules-1 job and is refused to a rules-2 job)."""
    from spvmpi.analysis.pipeline import AnalysisConfig

    config = dataclasses.asdict(AnalysisConfig(make_figures=False))
    for name in ("make_figures", "figure_formats"):  # figures only: no value depends on them
        config.pop(name)
    out: dict[str, Any] = {"analysis": config, "quantity": dict(QUANTITY)}
    if rules >= 2:
        out["planner"] = {"rules": rules}
    return out


def check_analysis_settings(run_dir: Path, settings: dict[str, Any]) -> None:
    """JobSpecError when ``run_dir`` records other analysis settings than ``settings`` (the
    earlier rounds were planned with them); nothing when it records none or the same."""
    path = Path(run_dir) / ANALYSIS_FILE
    if not path.exists():
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise JobSpecError("output", f"{path} is unreadable ({err}); it records the analysis "
                                     "settings of the earlier rounds") from None
    if old == json.loads(json.dumps(settings)):
        return
    diff = [f"{sect}.{k}: {old.get(sect, {}).get(k)!r} -> {settings[sect].get(k)!r}"
            for sect in settings for k in sorted(set(old.get(sect, {})) | set(settings[sect]))
            if old.get(sect, {}).get(k) != json.loads(json.dumps(settings[sect].get(k)))]
    raise JobSpecError("output", f"the earlier rounds in {run_dir} were planned under other analysis "
                                 f"settings ({'; '.join(diff) or 'other keys'}, {ANALYSIS_FILE}); "
                                 "resume with the code that started the run or use a new output folder")


def recorded_rules(run_dir: Path, default: int) -> int:
    """The refine rules a run folder was planned under (its ``refine_analysis.json``: the
    ``planner.rules`` section, or 1 for a folder recorded before the section existed);
    ``default`` for a new folder or an unreadable record (refused by
    :func:`check_analysis_settings`)."""
    path = Path(run_dir) / ANALYSIS_FILE
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return default
    rules = (old.get("planner") or {}).get("rules", 1) if isinstance(old, dict) else default
    return int(rules) if isinstance(rules, int) and not isinstance(rules, bool) else default


def record_analysis_settings(run_dir: Path, settings: dict[str, Any]) -> None:
    """Write ``run_dir/refine_analysis.json`` atomically unless it is already there."""
    from spvmpi.io.atomic import atomic_write

    path = Path(run_dir) / ANALYSIS_FILE
    if path.exists():
        return
    with atomic_write(path) as tmp:
        tmp.write_text(json.dumps(settings, indent=1, sort_keys=True) + "\n")


class _Measure:
    """Rank 0: each line's point values from its task files (analysed once per process), under
    ``settings`` (:func:`analysis_settings`), which it records in the run folder first."""

    def __init__(self, spec: JobSpec, run_dir: Path, settings: dict[str, Any]):
        self.spec, self.run_dir, self.cache, self.settings = spec, run_dir, {}, settings

    def _scalars(self, task_id: str) -> dict:
        if task_id not in self.cache:
            from spvmpi.analysis.pipeline import AnalysisConfig, analyze_file
            from spvmpi.ensemble import taskfile

            config = AnalysisConfig(make_figures=False, **self.settings["analysis"])
            res = analyze_file(taskfile.task_path(self.run_dir, task_id), config)
            self.cache[task_id] = getattr(res, "scalars", {})  # a TaskError (failed, unreadable): a missing replica
        return self.cache[task_id]

    def point(self, line: Line, x: float) -> tuple[float, float]:
        from spvmpi.analysis.stats import combine_replicas

        n = self.spec.n_cells[0]
        ests = [self._scalars(jobspec.task_id_of(n, _params(self.spec, line, x), rep)).get(QUANTITY[line.kind])
                for rep in range(line.points[x])]
        e = combine_replicas([e for e in ests if e is not None])
        return e.value, e.err

    def __call__(self, lines: Sequence[Line]) -> list[LineResult]:
        record_analysis_settings(self.run_dir, self.settings)  # the round ran: the folder is ours
        return [measure_line(ln, {x: self.point(ln, x) for x in ln.points}) for ln in lines]


def _write_report(run_dir: Path, report: dict) -> None:
    """refine.json, atomically (a report: nothing reads it back)."""
    tmp = run_dir / ".refine.json.tmp"
    tmp.write_text(json.dumps(report, indent=1, default=float))
    tmp.replace(run_dir / "refine.json")


class RoundRunner:
    """What the refine drivers share: ``run(spec)`` runs one round's job spec with
    :func:`spvmpi.ensemble.runner.run_job` on every rank and returns "complete" (or the runner's
    interruption status), keeping the runner's result in ``last``; ``log`` prints on rank 0."""

    def __init__(self, comm, *, use_mpi: bool, progress: bool, limits: bool):
        from spvmpi.ensemble.world import world

        self.comm = world(comm, use_mpi)
        self.rank0 = self.comm is None or self.comm.Get_rank() == 0
        self.use_mpi, self.progress, self.limits = use_mpi, progress, limits
        self.last: dict[str, Any] = {}
        self.stop = None  # the stop flag of :meth:`stop_signals`, while it holds them

    @contextmanager
    def stop_signals(self, install: bool = True) -> Iterator[Any]:
        """Hold the stop signals over every round and the measuring between them: a signal while
        rank 0 measures stops the next round at its start (exit 128 + signal, resumable)
        instead of killing the job; each round's :func:`run_job` uses this flag."""
        from spvmpi.ensemble.signals import stop_signals

        with stop_signals(install) as flag:
            self.stop = flag
            try:
                yield flag
            finally:
                self.stop = None

    def run(self, spec: JobSpec) -> str:
        from spvmpi.ensemble.runner import run_job

        res = run_job(spec, self.comm, use_mpi=self.use_mpi, progress=self.progress, limits=self.limits,
                      stop=self.stop)
        self.last = dict(res)
        return res["status"] if res["status"] not in ("complete", "failed") else "complete"

    def log(self, line: str) -> None:
        if self.progress and self.rank0:
            print(line, file=sys.stderr, flush=True)

    def on_root(self, fn: Callable[[], Any]) -> Any:
        """``fn()`` on rank 0, broadcast to every rank."""
        from spvmpi.ensemble.world import bcast_from_root

        return bcast_from_root(self.comm, fn)

    def finish(self, report: dict[str, Any], run_dir: Path, write: bool) -> dict[str, Any]:
        """The report with the run folder and the last runner signal/error; ``refine.json``
        written by rank 0 when ``write``."""
        report |= {"run_dir": str(run_dir), "signal": self.last.get("signal", 0),
                   "error": self.last.get("error", "")}
        if self.rank0 and write:
            _write_report(run_dir, report)
        return report


def run_refine(path: str, comm=None, *, output: str | None = None, use_mpi: bool = True,
               progress: bool = True, limits: bool = True, stop_after: int | None = None,
               install_signals: bool = True) -> dict[str, Any]:
    """Run (or resume) the refine job at ``path`` on every rank of ``comm``; the report on every rank."""
    spec, rs = load(path)
    spec = dataclasses.replace(spec, output=str(output or spec.output))
    run_dir = Path(spec.output).expanduser()
    rr = RoundRunner(comm, use_mpi=use_mpi, progress=progress, limits=limits)
    if not rs.rules_stated:  # a job without refine.rules resumes its folder under the rules it started with
        rs = dataclasses.replace(rs, rules=rr.on_root(lambda: recorded_rules(run_dir, rs.rules)))
    settings = analysis_settings(rs.rules)
    rr.on_root(lambda: check_analysis_settings(run_dir, settings))  # before any round
    measure = _Measure(spec, run_dir, settings)
    with rr.stop_signals(install_signals):  # one stop flag over the rounds and the measuring between them
        report = refine_rounds(spec, rs, lambda lines: rr.run(round_spec(spec, lines)),
                               lambda lines: rr.on_root(lambda: measure(lines)),
                               stop_after=stop_after, log=rr.log)
    return rr.finish(report, run_dir, report["status"] in ("complete", "paused"))


# --------------------------------------------------------------------------------------------
# Command line (spvmpi run JOB with a [refine] table)
# --------------------------------------------------------------------------------------------
def price(path: str, rate: float, output: str | None = None, simulate: bool = True) -> dict[str, Any]:
    """The a-priori cost of a refine job: the expected tasks of the simulated refinement
    (:func:`spvmpi.refine.forecast.forecast`), the bisection lower bound per line
    (:func:`spvmpi.refine.plan.estimate_tasks`) and the uniform grid of the same precision;
    checks the output folder, writes nothing. ``simulate=False`` leaves the simulation out
    (``simulated`` None)."""
    from spvmpi.ensemble import runner
    from spvmpi.ensemble.estimate import engine_rate
    from spvmpi.refine import forecast

    spec, rs = load(path)
    run_dir = Path(output or spec.output).expanduser()
    spec = runner.for_folder(spec, run_dir)
    runner.check_output(spec, run_dir)
    task_cost = spec.n_cells[0] * spec.total_steps
    rate_n = engine_rate(spec.n_cells[0], rate)  # ``rate`` is the rate at N = 400
    lines = [{"line": ln.name, **estimate_tasks(ln, rs)} for ln in make_lines(rs)]
    ad, gr = (sum(ln[k] for ln in lines) for k in ("adaptive", "grid"))
    sim = forecast.forecast(spec, rs) if simulate else None
    return {"job": path, "name": spec.name, "N": spec.n_cells[0], "steps": spec.total_steps, "lines": lines,
            "simulated": sim, "simulated_cpu_s": sim["tasks"] * task_cost / rate_n if sim else None,
            "replicas": rs.crossing_replicas, "adaptive_tasks": ad, "grid_tasks": gr,
            "adaptive_cpu_s": ad * task_cost / rate_n, "grid_cpu_s": gr * task_cost / rate_n,
            "adaptive_cell_steps": ad * task_cost, "grid_cell_steps": gr * task_cost,
            "budget": rs.budget, "budget_cpu_s": rs.budget / rate_n, "rate": rate, "run_dir": str(run_dir)}


def dry_run(path: str, output: str | None, rate: float) -> int:
    """Print the a-priori cost of the refinement against a uniform grid of the same precision."""
    from spvmpi.ensemble.progress import duration

    pr = price(path, rate, output)
    for ln in pr["lines"]:
        print(f"{ln['line']}: at least {ln['adaptive']} tasks in about {ln['rounds']} rounds if noise never limits "
              f"it; grid of the same precision {ln['grid_points']} points x {pr['replicas']} replicas = "
              f"{ln['grid']} tasks")
    sim = pr["simulated"]
    print(f"refine job {pr['name']} (N = {pr['N']}, {pr['steps']} steps per task): about {sim['tasks']:.0f} tasks "
          f"(10-90 % of {sim['runs'] - sim['unbracketed']} simulated refinements: {sim['low']:.0f}-{sim['high']:.0f}"
          + (f", {sim['unbracketed']} more did not bracket a line in round 0" if sim["unbracketed"] else "")
          + "; "
          f"docs/REFINE.md, \"Cost\"), {duration(pr['simulated_cpu_s'])} CPU at {rate:.3g} cell-steps/s at "
          f"N = 400 (N = {pr['N']} by the measured rate table); at least {pr['adaptive_tasks']} tasks, "
          f"{pr['adaptive_cell_steps']:.4g} cell-steps, {duration(pr['adaptive_cpu_s'])} CPU; "
          f"full grid of the same precision: {pr['grid_tasks']} tasks, {pr['grid_cell_steps']:.4g} "
          f"cell-steps, {duration(pr['grid_cpu_s'])} CPU; ratio {pr['grid_tasks'] / sim['tasks']:.3g}")
    print(f"budget: {pr['budget']:.4g} cell-steps ({duration(pr['budget_cpu_s'])} CPU); output: {pr['run_dir']}")
    return 0


def price_table(paths: Sequence[str], rate: float, measured: Sequence[str] = (),
                ran: Sequence[tuple[str, str]] = ()) -> str:
    """Markdown: the a-priori price of each refine job, the measured refinements
    (``refine.json`` reports) against their grid of the same precision, and, for each
    (job, committed report) of ``ran``, the estimate against the tasks that ran
    (:func:`spvmpi.refine.forecast.forecast_table`)."""
    from spvmpi.ensemble.progress import duration
    from spvmpi.refine import forecast

    out = [f"Generated by `python -m spvmpi.refine.run --rate {rate:g} {' '.join(paths)}"
           + "".join(f" --measured {m}" for m in measured) + "".join(f" --ran {j}={r}" for j, r in ran)
           + "`.", "",
           f"CPU times at {rate:g} cell-steps/s per core at N = 400, other N scaled by the engine's measured "
           "rate over N (spvmpi/ensemble/rate_table.json, `spvmpi bench`).", "",
           "| job | N | steps/task | lines | adaptive tasks (simulated) | CPU | lower bound | grid tasks (same precision) "
           "| CPU | ratio | budget CPU |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in paths:
        pr = price(p, rate, output="/nonexistent/refine-price")
        sim = pr["simulated"]
        out.append(f"| `{p}` | {pr['N']} | {pr['steps']} | {len(pr['lines'])} | {sim['tasks']:.0f} | "
                   f"{duration(pr['simulated_cpu_s'])} | {pr['adaptive_tasks']} | {pr['grid_tasks']} | "
                   f"{duration(pr['grid_cpu_s'])} | {pr['grid_tasks'] / sim['tasks']:.3g} | {duration(pr['budget_cpu_s'])} |")
    if measured:
        out += ["", "| measured report | line | value ± err | stopped at | tasks | grid points x replicas |",
                "|---|---|---|---|---|---|"]
        for m in measured:
            rep = json.loads(Path(m).read_text())
            for row in rep["lines"]:
                g = row.get("grid_equivalent", {})
                out.append(f"| `{m}` | {row['line']} | {row.get('value', math.nan):.4g} ± {row.get('err', math.nan):.2g} | "
                           f"{row['status']} | {row['tasks']} | {g.get('points')} x {g.get('replicas')} |")
            out.append(f"| `{m}` | all | | | {rep['tasks']} distinct | {rep['grid_equivalent_tasks']} tasks: "
                       f"ratio {rep['ratio']:.3g} |")
    if ran:
        out += ["", "The estimate against what ran (docs/REFINE.md, \"Cost\"): the simulated refinements' mean "
                f"distinct tasks ({forecast.RUNS} per job) and the bisection lower bound, against the distinct tasks "
                "of the committed refinement.", "", forecast.forecast_table(ran).rstrip("\n")]
    return "\n".join(out) + "\n"


def _job_report(text: str) -> tuple[str, str]:
    import argparse

    job, sep, report = text.partition("=")
    if not (sep and job and report):
        raise argparse.ArgumentTypeError(f"must be JOB=REPORT, got {text!r}")
    return job, report


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m spvmpi.refine.run JOB... [--measured refine.json] [--ran JOB=REPORT]``: the
    price table."""
    import argparse

    from spvmpi._argtypes import at_least

    ap = argparse.ArgumentParser(prog="python -m spvmpi.refine.run")
    ap.add_argument("jobs", nargs="+")
    ap.add_argument("--measured", action="append", default=[])
    ap.add_argument("--ran", action="append", default=[], type=_job_report, metavar="JOB=REPORT",
                    help="a job and the committed report of its run: the estimate against what ran")
    ap.add_argument("--rate", type=at_least(float, 0.0, strict=True), default=jobspec.DEFAULT_RATE)
    args = ap.parse_args(argv)
    try:
        sys.stdout.write(price_table(args.jobs, args.rate, args.measured, args.ran))
    except JobSpecError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


def _print_lines(report: dict) -> None:
    for row in report["lines"]:
        val = f"{row['value']:.5g} ± {row['err']:.2g}" if "value" in row else "not measured"
        print(f"{row['line']} = {val}: stopped at {row['status']} (target {row['target']:g}, "
              f"{row['tasks']} tasks)")
    grid = report["grid_equivalent_tasks"]
    same = (f"{grid:.4g} tasks (ratio {report['ratio']:.3g})" if math.isfinite(grid)
            else "not defined (a line was not located)")
    print(f"{report['tasks']} tasks, {report['cell_steps']:.4g} cell-steps of a budget of "
          f"{report['budget_cell_steps']:.4g}; a uniform grid of the same precision: {same}; "
          f"report: {report['run_dir']}/refine.json")


def _stability_warnings(path: str) -> None:
    """The grid job's warnings (:func:`jobspec.warnings`: a scheme beyond its stable J·dt) for
    the J values of the refinement's round 0, which span every line's bracket."""
    try:
        spec, _ = load(path)
    except JobSpecError:
        return  # reported by the run, with its exit status
    for w in jobspec.warnings(spec):
        print(f"warning: {w}", file=sys.stderr)


def is_rank0() -> bool:
    """True on rank 0 of an MPI run, and in a serial one."""
    return "mpi4py.MPI" not in sys.modules or sys.modules["mpi4py.MPI"].COMM_WORLD.Get_rank() == 0


def run_from_cli(run_fn: Callable[..., dict[str, Any]], args) -> tuple[dict[str, Any], bool, int | None]:
    """Run a refine driver (``run_refine``, ``onset.run_onset``) with the command line's options:
    (report, rank 0?, the exit code of an unfinished run or None)."""
    report = run_fn(args.job, output=args.output, use_mpi=not args.no_mpi, progress=not args.quiet,
                    limits=not args.no_limits)
    rank0 = is_rank0()
    return report, rank0, stopped_exit(report, rank0)


def stopped_exit(report: dict[str, Any], rank0: bool) -> int | None:
    """The exit code of a refine run that did not finish (3: the folder could not be written,
    128+signal: interrupted; rerun the same command), with its message on rank 0; None if it
    finished."""
    if report["status"] == "stopped" and report["error"]:
        if rank0:
            print(f"error: {report['error']}; rerun the same command once fixed", file=sys.stderr)
        return 3
    if report["status"] == "interrupted":
        if rank0:
            print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 128 + int(report.get("signal") or 15)
    return None


def cli_run(args) -> int:
    """``spvmpi run JOB`` for a refine job: exit 0 done, 1 a line lost its bracket in a later round,
    2 bad input (or no bracket after round 0), 3 folder not writable, 128+signal interrupted
    (rerun the same command to resume). An onset line (``refine.onset_p0``, several sizes) runs
    in :mod:`spvmpi.refine.onset`."""
    from spvmpi.refine import onset

    if onset.is_onset_table(jobspec.read_toml(args.job).get("refine")):
        return onset.cli_run(args)
    if is_rank0():
        _stability_warnings(args.job)
    if args.dry_run:
        return dry_run(args.job, args.output, args.rate)
    report, rank0, code = run_from_cli(run_refine, args)
    if code is not None:
        return code
    if rank0:
        _print_lines(report)
        if args.report:  # the lines' report: analysis.paper_scale on this folder
            from spvmpi.analysis import paper_scale

            paper_scale.main(["reduce", report["run_dir"], "--out", str(Path(report["run_dir"]) / "report"),
                              "--provenance", f"Made by `spvmpi run --report {args.job}` from the run folder "
                              f"`{report['run_dir']}` (its reduced data in `report/reduced/`)."])
    lost = [row["line"] for row in report["lines"] if row["status"] == "no bracket"]
    if lost and rank0:
        print(f"error: {', '.join(lost)}: the line left its bracket in a later round (noise at the edge "
              "even at max_replicas); widen the bracket or raise max_replicas", file=sys.stderr)
    return 1 if lost else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
