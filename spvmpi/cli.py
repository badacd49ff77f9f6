"""Command line: ``spvmpi run | status | analyze | theory | report | render | export | bench | accuracy | stability``.

``run`` and ``status`` live here; the others are thin delegations to entry points elsewhere,
imported only when called (one small function each, listed in :data:`DELEGATES`). Exit status: 0 success, 1 some
task failed (or ``status --verify`` found bad files), 2 a bad job file, command line or run
folder (nothing written), 3 the run folder could not be written (disk full, read-only; the run
is resumable once fixed), 70 an internal error (a bug: ``--debug`` shows the traceback),
128+signal when a run was interrupted by a signal after checkpointing (rerun to resume).
Every failure is one line ``error: ...`` on stderr; tracebacks only with ``--debug``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Sequence

from spvmpi import __version__
from spvmpi._argtypes import at_least, print_error

# Subcommands that live elsewhere. Each is a function that imports its entry point when called
# (so that `spvmpi run` never loads matplotlib or sympy, and `--help` never loads Numba); the
# imports are written out, so the dependency is visible to readers and tools.
def _analyze(argv):
    from spvmpi.analysis.pipeline import main
    return main(argv)


def _theory(argv):
    from spvmpi.theory import cli_main
    return cli_main(argv)


def _report(argv):
    from spvmpi.analysis.render import report_main  # the report with the tissue's pictures
    return report_main(argv)


def _bench(argv):
    from spvmpi.studies.bench import main
    return main(argv)


def _accuracy(argv):
    from spvmpi.studies.accuracy import main
    return main(argv)


def _stability(argv):
    from spvmpi.studies.stability import main
    return main(argv)


def _export(argv):
    from spvmpi.export import main
    return main(argv)


def _render(argv):
    from spvmpi.analysis.render import main
    return main(argv)


#: subcommand -> (entry point taking the remaining argv and returning the exit status, help)
DELEGATES: dict[str, tuple] = {
    "analyze": (_analyze, "observables, errors, phases and figures of a run folder"),
    "theory": (_theory, "theory results and their checks (Markdown, JSON, LaTeX)"),
    "report": (_report, "Markdown report of a run: theory vs simulation"),
    "bench": (_bench, "engine speed and parallel efficiency"),
    "accuracy": (_accuracy, "time-step accuracy of every scheme"),
    "stability": (_stability, "stiff and extreme cases for every scheme"),
    "export": (_export, "write each task's frames as a GSD trajectory"),
    "render": (_render, "pictures and movies of the tissue (Voronoi cells, polarities)"),
}


def _err(msg: str) -> None:
    print_error(msg)


def _delegate(entry, argv: list[str]) -> int:
    try:
        rc = entry(argv)
    except ModuleNotFoundError as err:  # a dependency missing from a broken installation
        _err(f"{err.name or err} is not installed (pip install spvmpi brings every dependency)")
        return 2
    return int(rc or 0)


def _parser() -> argparse.ArgumentParser:
    from spvmpi.ensemble.jobspec import CELLGPU_RATE, DEFAULT_RATE

    ap = argparse.ArgumentParser(prog="spvmpi", description="Polar SPV model: ensembles over MPI, "
                                 "analysis and theory. Units: length √A0, time 1/(μ K_A A0).")
    ap.add_argument("--version", action="version", version=f"spvmpi {__version__}")
    ap.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run or resume a job (mpirun -n K spvmpi run job.toml)")
    r.add_argument("job", help="job file (TOML)")
    r.add_argument("--dry-run", action="store_true", help="print task count and cost; write nothing")
    r.add_argument("--rate", type=at_least(float, 0.0, strict=True), default=DEFAULT_RATE,
                   help=f"engine speed for estimates, cell-steps/s per core at N = 400 (default {DEFAULT_RATE:g}; "
                        f"cellGPU CPU: {CELLGPU_RATE:g})")
    r.add_argument("--output", help="run folder (default: the job's `output`)")
    r.add_argument("--ranks", type=at_least(int, 1), default=None,
                   help="ranks for the dry run's wall-time estimate (default: SLURM_NTASKS or 1)")
    r.add_argument("--no-limits", action="store_true",
                   help="run even beyond the task, memory and disk bounds (docs/RUNNER.md)")
    r.add_argument("--retry-failed", action="store_true", help="run failed tasks again")
    r.add_argument("--shard", default=None, metavar="I/N",
                   help="run only share I of N (0 <= I < N) of the job's tasks: N runs (a Slurm job "
                        "array) fill one folder, equal to one run (docs/RUNNER.md)")
    r.add_argument("--threads", type=at_least(int, 1), default=None,
                   help="threads per rank, >= 1 (default 1, or the NUMBA/OMP_NUM_THREADS you set)")
    r.add_argument("--no-mpi", action="store_true", help="run serially without importing mpi4py")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.add_argument("--report", action="store_true", help="afterwards run `analyze` and `report` (rank 0);"
                   " for a [refine] job: the report of its lines in RUN/report (analysis.paper_scale)")
    s = sub.add_parser("status", help="progress of a run folder")
    s.add_argument("run_dir")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.add_argument("--verify", action="store_true",
                   help="check every task file and checkpoint (identity, checksums, consistency)")
    for name, (_, help_) in DELEGATES.items():
        d = sub.add_parser(name, help=help_, add_help=False)
        d.add_argument("args", nargs=argparse.REMAINDER)
    return ap


def _dry_run(args, shard: tuple[int, int] | None = None) -> int:
    from spvmpi.ensemble import estimate, jobspec, runner
    from spvmpi.ensemble.schedule import plan_groups, shard_of
    from spvmpi.ensemble.progress import duration
    from spvmpi.ensemble.estimate import human_bytes

    spec = jobspec.load(args.job)
    run_dir = Path(args.output or spec.output).expanduser()
    spec = runner.with_folder_defaults(runner.for_folder(spec, run_dir), run_dir)
    runner.check_output(spec, run_dir)
    for w in jobspec.warnings(spec):
        print(f"warning: {w}", file=sys.stderr)
    ranks = args.ranks or int(os.environ.get("SLURM_NTASKS", "1") or 1)
    est = estimate.estimate(spec, args.rate)
    print(f"job {spec.name}: {est['tasks']} tasks, {est['cell_steps']:.4g} cell-steps")
    print(f"estimated CPU time: {duration(est['cpu_s'])} at {args.rate:.3g} cell-steps/s per core at N = 400 "
          f"(other N by the measured rate table) and {estimate.TASK_OVERHEAD_S:g} s per task "
          f"({duration(est['cell_steps'] / jobspec.CELLGPU_RATE + est['overhead_s'])} at the cellGPU CPU rate "
          f"{jobspec.CELLGPU_RATE:.3g})")
    print(f"memory: {human_bytes(est['task_memory'])} for the largest task (per rank); "
          f"disk: {human_bytes(est['disk'])} of task files + {human_bytes(est['checkpoint'])} of "
          "checkpoints per running task")
    problems = estimate.limit_problems(spec, run_dir, ranks, args.rate)
    for p in problems:
        print(f"limit: {p}")
    if est["tasks"] <= estimate.MAX_TASKS:
        groups = estimate.group_cpu_s(spec, args.rate, shard)  # priced without expanding the tasks
        n_own = sum(k for _, k in groups)
        if shard is not None:
            print(f"shard {shard[0]}/{shard[1]}: {n_own} of {est['tasks']} tasks, "
                  f"{duration(sum(s * k for s, k in groups))} CPU:")
            for t in shard_of(jobspec.expand(spec), shard):  # the tasks this shard runs
                print(f"  {t.task_id}  ({duration(estimate.task_cpu_s(t.n_cells, t.cost, args.rate))} CPU)")
        plan = plan_groups(groups, ranks)
        print(f"estimated wall time on {ranks} rank(s): {duration(plan['makespan'])} "
              f"(ideal {duration(plan['ideal'])})")
        if (run_dir / "job.json").exists():  # same job settings (check_output passed): what is left
            tasks = shard_of(jobspec.expand(spec), shard)
            left = runner.pending_tasks(tasks, run_dir, jobspec.spec_hash(spec), dry_run=True)
            print(f"resume: {len(tasks) - len(left)} of {len(tasks)} tasks finished; {len(left)} left, "
                  f"{duration(sum(estimate.task_cpu_s(t.n_cells, t.cost, args.rate) for t in left))} CPU")
    print(f"output: {run_dir}  (observables: {', '.join(spec.observables)})")
    return 2 if problems and not args.no_limits else 0


def _run(args) -> int:
    from spvmpi.ensemble import jobspec, runner

    runner.cap_threads(args.threads)
    from spvmpi.refine import run as refine_run

    if refine_run.is_refine_job(args.job):  # a [refine] table: rounds of grown jobs (docs/REFINE.md)
        if args.shard:
            _err("--shard: a [refine] job runs its rounds on all ranks of one run; shards are "
                 "for grid jobs")
            return 2
        return refine_run.cli_run(args)
    shard = _shard(args.shard)
    if args.dry_run:
        return _dry_run(args, shard)
    if _rank() == 0 or "mpi4py.MPI" not in sys.modules:
        try:
            for w in jobspec.warnings(jobspec.load(args.job)):
                print(f"warning: {w}", file=sys.stderr)
        except jobspec.JobSpecError:
            pass  # reported by run_job, on rank 0 only
    res = runner.run_job(args.job, output=args.output, use_mpi=not args.no_mpi,
                         progress=not args.quiet, retry_failed=args.retry_failed,
                         limits=not args.no_limits, shard=shard)
    rank0 = "counts" in res
    if res["status"] == "stopped":
        if rank0:
            _err(f"{res['error']}; the run folder {res['run_dir']} is resumable: fix the cause and "
                 "rerun the same command")
        return 3
    if res["status"] == "interrupted":
        if rank0:
            print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 128 + int(res.get("signal") or 15)
    if rank0 and args.report:
        for entry in (_analyze, _report):
            _delegate(entry, [res["run_dir"]])
    if res["status"] == "failed":
        if rank0:
            print(f"{res['counts']['failed']} task(s) failed; see {res['run_dir']}/summary.csv",
                  file=sys.stderr)
        return 1
    return 0


def _shard(text: str | None) -> tuple[int, int] | None:
    from spvmpi.ensemble.jobspec import JobSpecError
    from spvmpi.ensemble.schedule import parse_shard

    if text is None:
        return None
    try:
        return parse_shard(text)
    except ValueError as err:
        raise JobSpecError("--shard", str(err)) from None


def _status(args) -> int:
    from spvmpi.ensemble import status
    from spvmpi.ensemble.progress import printable

    run_dir = Path(args.run_dir).expanduser()
    if args.verify:  # the progress line, then every file checked
        problems = status.verify(run_dir)
        print(printable(_progress_line(*status.rows(run_dir))))
        for line in problems:
            print(printable(line))
        print(f"{run_dir}: {'no problem found' if not problems else f'{len(problems)} problem(s)'}"
              " (checksums, identity and consistency of every task file and checkpoint)")
        return 1 if problems else 0
    info, rows_l = status.rows(run_dir)
    if args.json:
        print(json.dumps({"info": info, "tasks": rows_l}, indent=1))
        return 0
    print(printable(_progress_line(info, rows_l)))
    cols = ("task_id", "status", "n_cells", "p0", "J", "replica", "wall_time_s", "mean_phi", "chi_phi",
            "mean_q", "reason")
    table = [cols] + [tuple(printable(_fmt(r.get(c))) for c in cols) for r in rows_l]
    widths = [max(len(row[i]) for row in table) for i in range(len(cols))]
    for row in table:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip())
    return 0


def _progress_line(info: dict, rows_l: list) -> str:
    """``demo: 32 tasks: 30 done, 0 failed, 0 interrupted, 2 pending``."""
    counts = {k: sum(1 for r in rows_l if r.get("status") == k) for k in ("done", "failed", "interrupted", "pending")}
    return (f"{info.get('name', '?')}: {len(rows_l)} tasks: " + ", ".join(f"{v} {k}" for k, v in counts.items())
            + (f" ({info['note']})" if info.get("note") else ""))


def _fmt(v) -> str:
    from spvmpi._format import fmt

    return fmt(v, digits=4, missing="-") if v is None or isinstance(v, float) else str(v)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``spvmpi`` console script; returns the exit status."""
    from spvmpi.ensemble.jobspec import JobSpecError

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = bool(argv) and argv[0] == "--debug"
    delegate = DELEGATES.get(argv[debug]) if argv[debug:] else None
    if delegate is not None:  # its own parser takes every option (argparse's REMAINDER
        return _delegate(delegate[0], argv[debug + 1:])  # drops a leading --flag)
    args = _parser().parse_args(argv)
    try:
        if args.cmd == "run":
            return _run(args)
        if args.cmd == "status":
            return _status(args)
        return _delegate(DELEGATES[args.cmd][0], list(args.args))
    except JobSpecError as err:
        if _rank() == 0:
            _err(str(err))
        return 2
    except BrokenPipeError:  # `spvmpi status RUN | head`
        sys.stdout = open(os.devnull, "w")
        return 0
    except KeyboardInterrupt:
        _err("interrupted")
        return 130
    except Exception as err:  # noqa: BLE001 - a bug: one line (traceback with --debug), abort MPI
        if args.debug:
            import traceback

            traceback.print_exc()
        _err(f"internal error: {type(err).__name__}: {err} (rank {_rank()}; rerun with --debug for the "
             "traceback)")
        sys.stderr.flush()
        _abort_other_ranks()
        return 70


def _abort_other_ranks() -> None:
    """A bug on one rank would leave the others waiting on it forever: abort the world."""
    mpi = sys.modules.get("mpi4py.MPI")
    try:
        if mpi is None or not mpi.Is_initialized() or mpi.Is_finalized() or mpi.COMM_WORLD.Get_size() == 1:
            return
    except Exception:  # noqa: BLE001
        return
    mpi.COMM_WORLD.Abort(70)


def _rank() -> int:
    mpi = sys.modules.get("mpi4py.MPI")
    try:
        return mpi.COMM_WORLD.Get_rank() if mpi is not None else 0
    except Exception:  # noqa: BLE001
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
