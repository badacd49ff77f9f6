"""``paper_scale reduce``: a run folder of ``jobs/paper/`` (a refine run of
:mod:`spvmpi.refine.run` or a plain grid run) -> plain JSON (``OUT/reduced/<run>.json``):
the job's settings, every (p0, J) point with its replicas combined
(:func:`analysis.stats.combine_replicas`) and its phase call (:func:`analysis.phases.classify_point`),
the refinement's report (``refine.json``) and the run's cost. Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from pathlib import Path
from typing import Any


from spvmpi.ensemble import jobspec

from .phases import classify_point
from .stats import combine_replicas

__all__ = ["reduce_run", "QUANTITIES"]

#: the point quantities a reduced run keeps
QUANTITIES = ("phi", "chi", "q", "d_self")


def _settings(job: dict, run_dir: Path) -> dict:
    spec = jobspec.from_canonical(job["spec"], str(run_dir))
    return {"N": spec.n_cells[0], "dt": spec.dt, "Dr": spec.grid["Dr"][0], "v0": spec.grid["v0"][0],
            "seed": spec.seed, "equilibration_steps": spec.equilibration_steps,
            "production_steps": spec.production_steps}


def reduce_run(run_dir) -> dict[str, Any]:
    """The reduced data of one run folder (see the module docstring)."""
    from spvmpi.ensemble import taskfile

    from .task_analysis import AnalysisConfig, TaskError, analyze_file

    run_dir = Path(run_dir)
    job = taskfile.read_job_json(run_dir)
    if not job or "spec" not in job:
        raise SystemExit(f"error: {run_dir} is not an spvmpi run folder (no readable job.json)")
    st = _settings(job, run_dir)
    cfg = AnalysisConfig(make_figures=False)
    by_point: dict[tuple[float, float], list[dict]] = defaultdict(list)
    cost = {"tasks": 0, "cell_steps": 0, "task_cpu_s": 0.0, "ranks": 1}
    starts, ends = [], []
    for path in taskfile.task_files(run_dir):
        res = analyze_file(path, cfg)
        if isinstance(res, TaskError):  # a failed or unreadable task: neither a replica nor a cost
            continue
        attrs = taskfile.read_attrs(path)
        by_point[(float(attrs["p0"]), float(attrs["J"]))].append({k: res.scalars[k] for k in QUANTITIES
                                                                  if k in res.scalars})
        wall = float(attrs.get("wall_time_s", 0.0))
        cost["tasks"] += 1
        cost["cell_steps"] += int(attrs["n_cells"]) * (int(attrs["equilibration_steps"]) + int(attrs["production_steps"]))
        cost["task_cpu_s"] += wall
        cost["ranks"] = max(cost["ranks"], int(attrs.get("mpi_size", 1)))
        end = os.stat(path).st_mtime
        starts.append(end - wall)
        ends.append(end)
    cost["span_s"] = (max(ends) - min(starts)) if ends else 0.0
    points = []
    for (p0, J), reps in sorted(by_point.items()):
        pt: dict[str, Any] = {"p0": p0, "J": J, "n_replicas": len(reps)}
        for k in QUANTITIES:
            ests = [r[k] for r in reps if k in r]
            if ests:
                e = combine_replicas(ests)
                pt[k], pt[f"{k}_err"] = _num(e.value), _num(e.err)
        pt["solid"] = classify_point(pt.get("d_self"), pt.get("q"), pt.get("phi"), st["N"])["solid"]
        points.append(pt)
    out = {"run": run_dir.name, "settings": st, "points": points, "cost": cost}
    ref = run_dir / "refine.json"
    if ref.exists():
        rep = json.loads(ref.read_text())
        out["refine"] = {k: rep.get(k) for k in ("status", "rounds", "lines", "tasks", "cell_steps",
                                                 "task_cell_steps", "grid_equivalent_tasks", "ratio",
                                                 "grid_at_target_tasks", "ratio_at_target", "history")}
    return out


def _num(x) -> float | None:
    """A float for JSON: None for NaN or infinity."""
    return float(x) if x is not None and math.isfinite(x) else None
