"""``spvmpi analyze RUN_DIR``: stream a run's task files, compute observables, classify phases,
write figures, ``analysis.json``, ``curves.h5`` and ``analysis.md`` into ``RUN_DIR/analysis/``.

Flow: for each task file (one at a time, :func:`analysis.load.iter_tasks`) every registered
observable (:data:`spvmpi.observables.OBSERVABLES`) whose raw data the file holds is computed
(:mod:`analysis.measure`): from the series phi, chi_phi, q, energy, speed, ⟨|v|²⟩; from the frames
MSD, D_self, MSD_theta, alpha_2, MSS_nn, tau_cage, Q, chi_4, tau_Q and the displacement
correlation C(x_par, x_perp). Only small per-task results are kept (curves on the lag grid,
scalars, summed correlation maps); the frames of a task are released before the next file is
opened (only files that pass :mod:`spvmpi.ensemble.reader`'s checks; the others are named).
Tasks are then grouped by their state point (N and every model parameter, dt and scheme:
:data:`analysis.grouping.POINT_KEYS`) and each output summarised by its observable's
rule (:func:`analysis.stats.combine_replicas`: value, error, n_eff), a phase diagram per slice
of the parameters other than (p0, J)
(:func:`analysis.phases.phase_diagram`) and the figures of :mod:`analysis.figures`.

Outputs (``out_dir``, default ``RUN_DIR/analysis``):

* ``analysis.json``: configuration, per-point scalars with errors and labels, transition lines,
  notes (skipped data, failed tasks, criterion disagreements), list of figures;
* ``curves.h5``: every grouped curve, ``/<point name>/<name>/{t, value, sem, n_pairs}``
  (:func:`analysis.grouping.point_name`; the group's attributes hold every point key), written
  atomically; ``analysis.json`` records the task files it read (``inputs``), so that tables
  know when it is stale;
* ``analysis.md``: a Markdown summary; figures as PNG and PDF.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from spvmpi._argtypes import at_least, print_error

from . import figures as figs
from .grouping import POINT_KEYS, group_results, slice_key, slice_name
from .load import RunError, open_run
from .outputs import jsonable, markdown, write_curves, write_figures
from .phases import phase_diagram
from .task_analysis import CURVES, SCALARS, AnalysisConfig, TaskError, TaskResult, analyze_file, analyze_task

__all__ = ["AnalysisConfig", "TaskResult", "TaskError", "analyze_task", "analyze_file", "group_results",
           "analyze_run", "main", "SCALARS", "CURVES", "POINT_KEYS", "inputs_of"]


def _analysed_tasks(run, cfg: AnalysisConfig, jobs: int, progress):
    """Each task file's analysis in file order, on ``jobs`` worker processes (1: in this one);
    ``progress(done, total)`` after each file."""
    paths, total = list(run.task_paths), len(run.task_paths)
    if jobs <= 1 or total <= 1:
        results = (analyze_file(p, cfg) for p in paths)
        pool = None
    else:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=min(jobs, total))
        results = pool.map(analyze_file, paths, [cfg] * total)
    try:
        for i, r in enumerate(results, 1):
            if progress is not None:
                progress(i, total)
            yield r
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)


class _Progress:
    """``analysed k/n task files, elapsed, ETA`` on one rewritten stderr line (a TTY) or a line
    about every 10 % (a log file)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.t0 = time.monotonic()
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.last = -1

    def __call__(self, done: int, total: int) -> None:
        step = max(1, total // 10)
        if not self.tty and done != total and done // step == self.last:
            return
        self.last = done // step
        el = time.monotonic() - self.t0
        eta = el / done * (total - done)
        end = "\r" if self.tty and done != total else "\n"
        print(f"analysed {done}/{total} task files, elapsed {_clock(el)}, ETA {_clock(eta)}",
              end=end, file=self.stream, flush=True)


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


def _diagrams(points: list, cfg: AnalysisConfig, notes: list) -> tuple[dict, list]:
    """A phase diagram per slice (N and every point key but p0, J; :func:`slice_key`), keyed
    by :func:`slice_name`, each point labelled from its own slice; and the points the figures
    show: per N its slice with the most points (notes name the others)."""
    slices: dict = {}
    for p in points:
        slices.setdefault(slice_key(p), []).append(p)
    per_N: dict = {}
    for key, pts in slices.items():
        per_N.setdefault(pts[0]["N"], []).append(key)
    best = {N: max(sorted(keys), key=lambda k: len(slices[k])) for N, keys in per_N.items()}
    diagrams, fig_points = {}, []
    for key in sorted(slices):
        pts = slices[key]
        N = pts[0]["N"]
        name = slice_name(pts[0], alone=len(per_N[N]) == 1)
        dg = phase_diagram(pts, n_cells=N, phi_factor=cfg.phi_factor, n_boot=cfg.n_boot)
        dg["slice"] = {k: pts[0][k] for k in POINT_KEYS if k not in ("p0", "J")}
        for p in pts:
            iJ = int(np.searchsorted(dg["J"], p["J"]))
            ip = int(np.searchsorted(dg["p0"], p["p0"]))
            p["phase"] = dg["label"][iJ, ip] or None
            p["solid"] = dg["solid"][iJ, ip]
            p["flocking"] = dg["flocking"][iJ, ip]
        shown = key == best[N]
        if shown:
            fig_points += pts
        diagrams[name] = (dg, shown)
    for N, keys in per_N.items():
        if len(keys) > 1:
            notes.append(f"N = {N}: {len(keys)} slices of other parameters (phase diagrams "
                         f"{', '.join(sorted(slice_name(slices[k][0], False) for k in keys))}); "
                         "the curve figures show the one with the most points")
    return diagrams, fig_points


def inputs_of(run_dir) -> dict:
    """{task file name: [size, mtime_ns]} of the files an analysis used and left out: what
    :func:`spvmpi.tables.results` compares to know whether the analysis is stale."""
    from spvmpi.ensemble.taskfile import task_files

    out = {}
    for p in task_files(run_dir):
        try:
            st = p.stat()
        except OSError:
            continue
        out[p.name] = [st.st_size, st.st_mtime_ns]
    return out


def analyze_run(run_dir, out_dir=None, config: AnalysisConfig | None = None, *, jobs: int = 1,
                progress=None) -> dict:
    """Analyse a run folder end to end (see module docstring). Returns the result dict that is
    also written to ``analysis.json`` (points without curves; curves in ``curves.h5``).
    ``jobs`` worker processes analyse the task files (results do not depend on it);
    ``progress(done, total)`` is called after each file.

    Raises :class:`analysis.load.RunError` for a missing folder or no task files.
    """
    cfg = config or AnalysisConfig()
    inputs = inputs_of(run_dir)  # before reading: a file written meanwhile makes the analysis stale
    run = open_run(run_dir)
    out_dir = Path(out_dir) if out_dir is not None else run.path / "analysis"
    out_dir.mkdir(parents=True, exist_ok=True)
    task_results, notes, n_failed = [], [], 0
    for r in _analysed_tasks(run, cfg, jobs, progress):
        if isinstance(r, TaskError):
            n_failed += 1
            notes.append(r.error)
            continue
        notes += r.notes
        task_results.append(r)
    if not task_results:
        raise RunError(f"no analysable task files in {run.path} ({n_failed} failed or unreadable)")
    # collapse repeated per-task notes ("no frames") into one line each
    notes = sorted(set(notes))
    points = group_results(task_results)
    del task_results
    diagrams, fig_points = _diagrams(points, cfg, notes)
    written = []
    if cfg.make_figures:
        saved = figs.FORMATS
        figs.FORMATS = tuple(cfg.figure_formats)
        try:
            written = write_figures(fig_points, {k: dg for k, (dg, _) in diagrams.items()}, out_dir, cfg, notes)
        finally:
            figs.FORMATS = saved
    diagrams = {k: dg for k, (dg, _) in diagrams.items()}
    left_out = run.left_out_lines()
    res = dict(run_dir=str(run.path), out_dir=str(out_dir), n_tasks=run.n_files,
               n_failed=n_failed + run.n_files - len(run),
               config=asdict(cfg), summary=run.summary, notes=notes + left_out,
               warnings=left_out, inputs=inputs,
               figures=[str(f) for f in written],
               diagrams={str(N): dict(N=dg["N"], slice=dg["slice"], p0=dg["p0"], J=dg["J"], label=dg["label"],
                                      solid=dg["solid"], flocking=dg["flocking"],
                                      solid_liquid=dg["solid_liquid"],
                                      solid_liquid_J=dg["solid_liquid_J"],
                                      flocking_line=dg["flocking_line"],
                                      disagreements=dg["disagreements"],
                                      phi_factor=dg["phi_factor"])
                         for N, dg in diagrams.items()},
               points=[{k: v for k, v in p.items() if k not in ("curves", "maps")} | dict(
                   curves=sorted(p["curves"]), has_maps="maps" in p) for p in points])
    write_curves(points, out_dir / "curves.h5")
    res = jsonable(res)
    (out_dir / "analysis.json").write_text(json.dumps(res, indent=1))
    (out_dir / "analysis.md").write_text(markdown(res | dict(diagrams=diagrams)))
    return res


def main(argv=None) -> int:
    """``spvmpi analyze RUN_DIR [--out DIR] [--no-figures] [--delta D] [--overlap M]``."""
    ap = argparse.ArgumentParser(prog="spvmpi analyze",
                                 description="Observables, phases and figures of a run folder.")
    ap.add_argument("run_dir", help="run folder with tasks/*.h5")
    ap.add_argument("--out", default=None, help="output folder (default RUN_DIR/analysis)")
    ap.add_argument("--no-figures", action="store_true", help="skip the figures")
    ap.add_argument("--formats", default="png,pdf", help="figure formats (default png,pdf)")
    ap.add_argument("--delta", type=at_least(float, 0, strict=True), default=AnalysisConfig.delta,
                    help="overlap site size / cutoff (default 0.66)")
    ap.add_argument("--overlap", choices=("lattice", "particle"), default="lattice")
    ap.add_argument("--tau-alpha", type=at_least(float, 0, strict=True), default=AnalysisConfig.tau_alpha)
    ap.add_argument("--D0", type=at_least(float, 0, strict=True), default=None,
                    help="D_self normalisation (default v0^2/(2Dr))")
    ap.add_argument("--jobs", type=at_least(int, 1), default=1, metavar="K",
                    help="analyse task files on K processes (default 1; results do not depend on K)")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    problem = _bad_options(args)
    if problem:
        ap.error(problem)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    cfg = AnalysisConfig(delta=args.delta, overlap_method=args.overlap, tau_alpha=args.tau_alpha,
                         D0=args.D0, make_figures=not args.no_figures,
                         figure_formats=tuple(f.strip() for f in args.formats.split(",") if f.strip()))
    try:
        res = analyze_run(args.run_dir, args.out, cfg, jobs=args.jobs,
                          progress=None if args.quiet else _Progress())
    except RunError as e:
        print_error(str(e))
        return 2
    except OSError as e:  # an output folder that cannot be made or written
        print_error(f"cannot write the analysis: {e.strerror or e}"
                    f"{f' ({e.filename})' if e.filename else ''}")
        return 2
    for w in res.get("warnings", []):
        print(f"spvmpi analyze: warning: {w}", file=sys.stderr)
    print(f"analysed {res['n_tasks'] - res['n_failed']} of {res['n_tasks']} task files "
          f"({res['n_failed']} skipped), {len(res['points'])} state points -> "
          f"{res['out_dir']}/analysis.md, analysis.json, curves.h5, {len(res['figures'])} figure files")
    return 0


def _bad_options(args) -> str | None:
    """A figure format matplotlib cannot write, as a message for ``ap.error``."""
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    known = _figure_formats()
    bad = [f for f in formats if f not in known]
    if bad or not formats:
        return f"--formats: unknown figure format {bad[0] if bad else args.formats!r} " \
               f"(allowed: {', '.join(sorted(known))})"
    return None


def _figure_formats() -> set:
    """File formats matplotlib can write (no backend is selected by asking)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return set(FigureCanvasBase.get_supported_filetypes())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
