"""An onset run folder (the ``[refine]`` onset line of :mod:`spvmpi.refine.onset`, the same J
values at several sizes N and one p0) -> small plain JSON that can be committed (issue 24).

:func:`reduce_onset_run` reads every finished task file of the folder and returns, per size N and
per J, the replicas combined (:func:`analysis.stats.combine_replicas`) for the quantities
:data:`ONSET_QUANTITIES` (U_P, U_φ, χ_φ, χ_P, φ, P, D_self, and D_nn where the job recorded the
``melting`` observable), each with its error and the replica count; the cost per size
(cell-steps, the CPU seconds the task files record); the line's state: the refinement report
(``refine.json``: status, J_c(∞), errors, rounds) when the line has stopped, else ``in progress``
with the rounds started and the tasks done of the latest round's plan; and its provenance (run
name, the job's spec hash, the code version that ran it and the one that reduced it, the date).

U_φ comes from the φ series by :func:`analysis.moments.order_moments` also where the job did not
request ``binder_phi`` (the moments need nothing but the series). The points are analysed under
the settings the line was planned with (``refine_analysis.json``) when the folder records them.

Units: J and D_r in μ K_A A0, D_self and D_nn in units of D0 = v0²/(2 D_r), χ dimensionless.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

__all__ = ["reduce_onset_run", "is_onset_job", "OnsetInputError", "ONSET_QUANTITIES", "FORMAT"]

#: the point quantities an onset reduction keeps (analysis scalar names; ``chi`` is χ_φ)
ONSET_QUANTITIES = ("binder_P", "binder_phi", "chi", "chi_P", "phi", "P", "d_self", "d_nn", "q")
#: the format of a reduced onset file (``kind`` = "onset line")
FORMAT = 1


class OnsetInputError(ValueError):
    """A folder or file that is not an onset run (the message names what is wrong)."""


def is_onset_job(job: dict | None) -> bool:
    """True for a job.json of an onset line: at least two sizes, one p0, the polarisation
    observable (the Binder cumulant U_P the line follows)."""
    spec = (job or {}).get("spec")
    if not isinstance(spec, dict):
        return False
    grid = spec.get("grid") or {}
    return (len(spec.get("n_cells") or ()) >= 2 and len(grid.get("p0") or ()) == 1
            and "polarisation" in (spec.get("observables") or ()))


def _job_of(run_dir: Path) -> dict:
    from spvmpi.ensemble import taskfile

    if not run_dir.is_dir():
        raise OnsetInputError(f"{run_dir} is not a run folder (not a directory)")
    job = taskfile.read_job_json(run_dir)
    if not job or not isinstance(job.get("spec"), dict):
        raise OnsetInputError(f"{run_dir} is not an spvmpi run folder (no readable job.json)")
    if not is_onset_job(job):
        sp = job["spec"]
        raise OnsetInputError(
            f"{run_dir} is not an onset line: job.json has n_cells = {sp.get('n_cells')}, "
            f"p0 = {(sp.get('grid') or {}).get('p0')}, observables = {sp.get('observables')} "
            "(an onset line needs >= 2 sizes, one p0 and 'polarisation'); reduce it with "
            "`python -m spvmpi.analysis.paper_scale reduce`")
    return job


def _config(run_dir: Path):
    """The analysis settings the line was planned with, else today's defaults (figures off:
    no value depends on them)."""
    from spvmpi.ensemble.taskfile import SETTINGS_RECORD

    from .task_analysis import AnalysisConfig

    path = run_dir / SETTINGS_RECORD
    if not path.exists():
        return AnalysisConfig(make_figures=False), False
    return AnalysisConfig(make_figures=False, **json.loads(path.read_text())["analysis"]), True


def _task_scalars(path: Path, cfg) -> tuple[dict | None, dict]:
    """The scalar estimates of one finished task (None for a failed or unreadable one) and its
    attributes; U_φ from the φ series where the job did not ask for it."""
    from spvmpi.ensemble import taskfile

    from .load import RunError, TaskHandle
    from .measure import TaskData, binder_phi
    from .task_analysis import analyze_task

    try:
        attrs = taskfile.read_attrs(path)
        h = TaskHandle(path, attrs)
    except RunError:
        return None, {}
    if not h.ok:
        return None, attrs
    res = analyze_task(h, cfg)
    scal = dict(res.scalars)
    if "binder_phi" not in scal:
        task = TaskData(h, cfg)
        if "phi" in task.series:
            scal["binder_phi"] = binder_phi(task)["binder_phi"]
    return scal, attrs


def _planned(job: dict, run_dir: Path) -> tuple[int, dict[tuple[int, float], int]]:
    """Rounds started (one recorded grid each) and the latest round's plan {(N, J): replicas}."""
    from spvmpi.ensemble import jobspec

    grids = [g for g in job.get("grids") or [] if isinstance(g, dict)] or [job["spec"]]
    spec = jobspec.from_canonical({**job["spec"], **grids[-1]}, str(run_dir))
    names = list(spec.grid)
    pts = spec.points or [((J if k == "J" else v[0] for k, v in spec.grid.items()), spec.replicas)
                          for J in spec.grid["J"]]
    plan = {(int(n), float(dict(zip(names, vals))["J"])): int(r) for vals, r in pts for n in spec.n_cells}
    return len(grids), plan


def _num(x) -> float | None:
    return float(x) if x is not None and math.isfinite(float(x)) else None


def _refine_state(run_dir: Path, rounds_started: int, done: int, planned: int) -> dict[str, Any]:
    """The line's state: the stopped line's report, or ``in progress`` and how far."""
    ref = run_dir / "refine.json"
    if ref.exists():
        rep = json.loads(ref.read_text())
        row = (rep.get("lines") or [{}])[0]
        if rep.get("status") == "complete" and row.get("status") not in (None, "running"):
            keep = ("status", "target", "value", "err", "err_stat", "err_sys", "fixing", "spacing", "points")
            return {"state": "stopped", "rounds": rep.get("rounds"), "history": rep.get("history"),
                    **{("line_status" if k == "status" else k): row.get(k) for k in keep}}
    return {"state": "in progress", "rounds_started": rounds_started, "tasks_done": done,
            "tasks_planned": planned,
            "note": f"round {rounds_started - 1} is {'finished' if done >= planned else 'running'} "
                    f"({done} of {planned} tasks of its plan done); the line has not stopped"}


def reduce_onset_run(run_dir, target: float | None = None) -> dict[str, Any]:
    """The reduced data of one onset run folder (module docstring). ``target``: the line's
    ``refine.onset_target`` when the folder's report does not give it (a line in progress)."""
    from spvmpi.ensemble import jobspec, taskfile
    from spvmpi.version import __version__

    from .stats import combine_replicas

    run_dir = Path(run_dir)
    job = _job_of(run_dir)
    spec = job["spec"]
    cfg, recorded = _config(run_dir)
    by: dict[tuple[int, float], list[dict]] = defaultdict(list)
    cost: dict[int, dict[str, float]] = defaultdict(lambda: {"tasks": 0, "cell_steps": 0, "task_cpu_s": 0.0})
    failed = 0
    for path in taskfile.task_files(run_dir):
        scal, attrs = _task_scalars(path, cfg)
        if scal is None:
            failed += 1
            continue
        n, J = int(attrs["n_cells"]), float(attrs["J"])
        by[(n, J)].append(scal)
        c = cost[n]
        c["tasks"] += 1
        c["cell_steps"] += n * (int(attrs["equilibration_steps"]) + int(attrs["production_steps"]))
        c["task_cpu_s"] += float(attrs.get("wall_time_s", 0.0))
    rounds, plan = _planned(job, run_dir)
    points = []
    for (n, J), reps in sorted(by.items()):
        pt: dict[str, Any] = {"N": n, "J": J, "n_replicas": len(reps),
                              "planned_replicas": plan.get((n, J), 0)}
        for k in ONSET_QUANTITIES:
            ests = [r[k] for r in reps if k in r]
            if ests:
                e = combine_replicas(ests)
                pt[k], pt[f"{k}_err"] = _num(e.value), _num(e.err)
        points.append(pt)
    done = sum(min(len(by.get(key, ())), r) for key, r in plan.items())
    state = _refine_state(run_dir, rounds, done, sum(plan.values()))
    if state.get("target") is None:
        state["target"] = target
    sp = jobspec.from_canonical(spec, str(run_dir))
    return {
        "kind": "onset line", "format": FORMAT, "run": run_dir.name,
        "settings": {"sizes": sorted(sp.n_cells), "p0": float(sp.grid["p0"][0]), "Dr": float(sp.grid["Dr"][0]),
                     "v0": float(sp.grid["v0"][0]), "dt": float(sp.dt), "seed": sp.seed,
                     "equilibration_steps": sp.equilibration_steps, "production_steps": sp.production_steps,
                     "observables": list(sp.observables)},
        "provenance": {"run": run_dir.name, "spec_hash": job.get("spec_hash"),
                       "run_created": job.get("created"), "run_code_version": job.get("spvmpi_version"),
                       "reduced_by": __version__,
                       "reduced_at": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
                       "analysis_settings": "recorded by the line (refine_analysis.json)" if recorded
                       else "today's defaults (the folder records none: no round was measured yet)"},
        "line": state,
        "cost": {"by_size": {str(n): c for n, c in sorted(cost.items())},
                 "tasks": sum(c["tasks"] for c in cost.values()),
                 "cell_steps": sum(c["cell_steps"] for c in cost.values()),
                 "task_cpu_s": sum(c["task_cpu_s"] for c in cost.values()), "failed_tasks": failed},
        "points": points,
    }
