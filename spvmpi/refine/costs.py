"""The cost of a list of job files before they run (the dry run's pricing, issue 24): per job its
tasks, cell-steps, core-hours, and the span on a machine of k cores.

Each kind of job is priced as ``spvmpi run --dry-run`` prices it:

* a plain grid job: every task (:func:`spvmpi.ensemble.estimate.group_cpu_s`);
* a ``[refine]`` line job: the a-priori adaptive estimate of :func:`spvmpi.refine.run.price`
  (round 0, the bisections down to the target's spacing, the replicas at the fixing points);
* an onset line (:mod:`spvmpi.refine.onset`): round 0 at every size, priced exactly; the later
  rounds depend on the data, so the budget (``refine.budget_*``) is given as the ceiling.

Core-hours are at ``rate`` cell-steps/s per core at N = 400, other N scaled by the engine's
measured rate over N (``spvmpi/ensemble/rate_table.json``). The span on k cores is the larger of
the CPU time over k and the longest chain the job cannot split: one task for a grid or an onset
round, the rounds of a refine job times its task (rounds run one after another).
Units: seconds of one core unless named hours.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Sequence

__all__ = ["job_cost", "planned_onset", "plan_document", "main"]


def _onset_cost(path: str, rate: float) -> dict[str, Any]:
    from spvmpi.ensemble import estimate
    from spvmpi.refine import onset

    spec, os_ = onset.load(path)
    r0 = onset.round_spec(spec, onset.initial_line(os_))
    groups = estimate.group_cpu_s(r0, rate)
    cpu = sum(c * k for c, k in groups)
    longest = max(c for c, _ in groups)
    share = [n / sum(spec.n_cells) for n in spec.n_cells]  # a size's share of the cell-steps of a J value
    budget_cpu = sum(os_.budget * f / estimate.engine_rate(n, rate) for n, f in zip(spec.n_cells, share))
    return {"kind": "onset line (round 0)", "N": ", ".join(map(str, spec.n_cells)),
            "tasks": sum(k for _, k in groups), "cell_steps": onset.plan_cost(spec, onset.initial_line(os_)),
            "cpu_s": cpu, "chain_s": longest, "budget_cpu_s": budget_cpu}


def _refine_cost(path: str, rate: float) -> dict[str, Any]:
    from spvmpi.ensemble.estimate import task_cpu_s
    from spvmpi.refine import run as refine_run

    pr = refine_run.price(path, rate, output="/nonexistent/refine-price")
    task = task_cpu_s(pr["N"], pr["N"] * pr["steps"], rate)
    rounds = max(ln["rounds"] for ln in pr["lines"])
    return {"kind": f"refine, {len(pr['lines'])} lines (estimate)", "N": str(pr["N"]),
            "tasks": pr["adaptive_tasks"], "cell_steps": pr["adaptive_cell_steps"], "cpu_s": pr["adaptive_cpu_s"],
            "chain_s": rounds * task, "budget_cpu_s": pr["budget_cpu_s"]}


def _grid_cost(path: str, rate: float) -> dict[str, Any]:
    from spvmpi.ensemble import estimate, jobspec

    spec = jobspec.load(path)
    groups = estimate.group_cpu_s(spec, rate)
    tasks = jobspec.expand(spec)
    return {"kind": "grid", "N": ", ".join(map(str, spec.n_cells)), "tasks": len(tasks),
            "cell_steps": float(sum(t.cost for t in tasks)), "cpu_s": sum(c * k for c, k in groups),
            "chain_s": max(c for c, _ in groups), "budget_cpu_s": None}


def job_cost(path: str, rate: float) -> dict[str, Any]:
    """The price of one job file (module docstring): kind, N, tasks, cell_steps, cpu_s,
    chain_s (the part no number of cores shortens) and budget_cpu_s (None for a grid)."""
    from spvmpi.ensemble import jobspec
    from spvmpi.refine import onset
    from spvmpi.refine import run as refine_run

    if not refine_run.is_refine_job(path):
        out = _grid_cost(path, rate)
    elif onset.is_onset_table(jobspec.read_toml(path)["refine"]):
        out = _onset_cost(path, rate)
    else:
        out = _refine_cost(path, rate)
    return {"job": path, "name": Path(path).stem, **out}


def planned_onset(path: str) -> dict[str, Any] | None:
    """The onset line a job file plans (run name, p0, D_r, sizes, target, dt, the phase its file
    name gives), or None when it is not an onset job."""
    from spvmpi.ensemble import jobspec
    from spvmpi.refine import onset
    from spvmpi.refine import run as refine_run

    if not refine_run.is_refine_job(path) or not onset.is_onset_table(jobspec.read_toml(path)["refine"]):
        return None
    spec, os_ = onset.load(path)
    return {"run": spec.name, "p0": os_.p0, "D_r": float(spec.grid["Dr"][0]), "sizes": list(spec.n_cells),
            "target": os_.target, "dt": spec.dt, "phase": "liquid" if "liquid" in Path(path).stem else "solid",
            "job": path}


def plan_document(paths: Sequence[str], rate: float) -> dict[str, Any]:
    """The committed plan of a set of runs (``docs/reproduction/paper/plan.json``): the onset
    lines the job files plan and every job's price, as plain data for the report (which may
    not read job files itself: the analysis sits below the refine layer)."""
    paths = [str(p) for p in paths]
    return {"made_by": "python -m spvmpi.refine.costs --rate " + f"{rate:g} --plan OUT " + " ".join(paths),
            "jobs": paths, "rate": rate,
            "onset_lines": [p for p in map(planned_onset, paths) if p is not None],
            "costs": [job_cost(p, rate) for p in paths]}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m spvmpi.refine.costs JOB... [--rate R] [--plan OUT.json]``: the cost table
    (Markdown, on stdout), and with ``--plan`` the plan document (:func:`plan_document`)."""
    import argparse

    from spvmpi._argtypes import at_least, print_error
    from spvmpi._format import document_json
    from spvmpi.analysis.onset_claims import cost_table
    from spvmpi.ensemble import jobspec
    from spvmpi.ensemble.jobspec import JobSpecError

    ap = argparse.ArgumentParser(prog="python -m spvmpi.refine.costs", description=__doc__.splitlines()[0])
    ap.add_argument("jobs", nargs="+")
    ap.add_argument("--rate", type=at_least(float, 0.0, strict=True), default=jobspec.DEFAULT_RATE,
                    help="cell-steps/s per core at N = 400")
    ap.add_argument("--plan", default=None, help="write the plan document (JSON) here")
    args = ap.parse_args(argv)
    try:
        doc = plan_document(args.jobs, args.rate)
    except (JobSpecError, OSError) as e:
        print_error(str(e))
        return 2
    sys.stdout.write("\n".join(cost_table(doc["costs"], args.rate)) + "\n")
    if args.plan:
        Path(args.plan).write_text(document_json(doc))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
