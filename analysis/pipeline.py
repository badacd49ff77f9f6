"""``spvmpi analyze RUN_DIR``: stream a run's task files, compute observables, classify phases,
write figures, ``analysis.json``, ``curves.h5`` and ``analysis.md`` into ``RUN_DIR/analysis/``.

Flow: for each task file (one at a time, :func:`analysis.load.iter_tasks`) every registered
observable (:data:`spvmpi.observables.OBSERVABLES`) whose raw data the file holds is computed
(:mod:`analysis.measure`): from the series phi, chi_phi, q, energy, speed, ⟨|v|²⟩; from the frames
MSD, D_self, MSD_theta, alpha_2, MSS_nn, tau_cage, Q, chi_4, tau_Q and the displacement
correlation C(x_par, x_perp). Only small per-task results are kept (curves on the lag grid,
scalars, summed correlation maps); the frames of a task are released before the next file is
opened. Tasks are then grouped by (N, D_r, p0, J) and each output summarised by its observable's
rule (:func:`analysis.stats.combine_replicas`: value, error, n_eff), a phase diagram per N
(:func:`analysis.phases.phase_diagram`) and the figures of :mod:`analysis.figures`.

Outputs (``out_dir``, default ``RUN_DIR/analysis``):

* ``analysis.json``: configuration, per-point scalars with errors and labels, transition lines,
  notes (skipped data, failed tasks, criterion disagreements), list of figures;
* ``curves.h5``: every grouped curve, ``/<N>_<p0>_<J>/<name>/{t, value, sem, n_pairs}``;
* ``analysis.md``: a Markdown summary; figures as PNG and PDF.
"""

from __future__ import annotations

import argparse
import time
import json
import logging
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from spvmpi._argtypes import at_least
from spvmpi._format import fmt
from spvmpi.observables import FRAME_FIELDS, OBSERVABLES, curve_names, scalar_names

from . import figures as figs
from .load import RunError, completeness_warnings, open_run
from .measure import TaskData
from .motion import LagCurve, d0_free
from .phases import phase_diagram
from .stats import Estimate, combine_replicas, replica_mean

log = logging.getLogger(__name__)

__all__ = ["AnalysisConfig", "analyze_task", "analyze_file", "group_results", "analyze_run", "main", "SCALARS",
           "CURVES"]

#: Scalar and curve outputs of the built-in observables (spvmpi.observables.scalar_names() and
#: curve_names() also see observables registered later).
SCALARS = scalar_names()
CURVES = curve_names()


@dataclass
class AnalysisConfig:
    """Choices of the analysis (all times in units 1/(mu K_A A0), lengths sqrt(A0)).

    delta: overlap site size / cutoff (SI: 0.66). overlap_method: 'lattice' (SI) or 'particle'.
    tau_alpha: interval of the displacement maps (SI: 100; the nearest available lag is used).
    t_star: lower limit of tau_Q. max_lag_fraction: two-time curves use lags up to this fraction
    of the frame span, one per log bin of 1/lags_per_decade decades (the lag with most pairs).
    max_pairs: at most this many origins per lag (evenly spread).
    max_maps: displacement maps per task. discard_fraction: leading fraction of each series
    dropped. phi_factor: flocking threshold in units of sqrt(pi/(4N)). D0: normalisation of
    D_self (None: v0^2/(2 Dr) from the task attributes). a: cell size for tau_free = a/v0.
    J_msd: J at which MSD, Q, alpha_2 are compared across p0 (paper: 2); J_cage: J of the
    MSS_nn figure (paper: 0).
    """

    delta: float = 0.66
    overlap_method: str = "lattice"
    tau_alpha: float = 100.0
    t_star: float = 1.0
    max_lag_fraction: float = 0.5
    max_pairs: int | None = 256
    lags_per_decade: int = 10
    max_maps: int = 16
    discard_fraction: float = 0.0
    phi_factor: float = 4.0
    D0: float | None = None
    a: float = 1.0
    n_boot: int = 300
    J_msd: float = 2.0
    J_cage: float = 0.0
    make_figures: bool = True
    figure_formats: tuple = ("png", "pdf")


def _lag_curve_summary(c: LagCurve) -> dict:
    return dict(lag_steps=c.lag_steps, t=c.t, value=c.value, sem=c.sem, n_pairs=c.n_pairs)


def _store(out: dict, obs, name: str, value) -> None:
    """File one compute output under scalars, curves or maps, as its observable declares."""
    if isinstance(value, Estimate) and name in obs.scalars:
        out["scalars"][name] = value
    elif isinstance(value, LagCurve) and name in obs.curves:
        out["curves"][name] = _lag_curve_summary(value)
    elif name == "maps":
        out["maps"] = value
    else:
        raise TypeError(f"observable {obs.name!r} returned undeclared output {name!r} "
                        f"({type(value).__name__})")


def _missing_notes(task: TaskData) -> list:
    tid = task.handle.task_id
    if not task.series:
        return [f"{tid}: no /series"]
    if task.frame_steps is None or task.frame_steps.size < 2:
        return [f"{tid}: no frames (MSD, MSS_nn, Q, maps skipped)"]
    if task.pairs is None:
        return [f"{tid}: frames give no lag pairs"]
    return [f"{tid}: no /frames/{f}" for f in FRAME_FIELDS if f not in task.frame_names]


def analyze_task(handle, cfg: AnalysisConfig | None = None) -> dict:
    """All registered observables (:data:`spvmpi.observables.OBSERVABLES`) whose raw data one
    task file (a :class:`analysis.load.TaskHandle`) holds.

    Returns a dict with keys ``meta`` (task id, N, p0, J, replica, dt, box, v0, Dr),
    ``scalars`` (name -> :class:`analysis.stats.Estimate`), ``curves`` (name -> dict of arrays),
    ``maps`` (summed C, count, example field), ``summaries`` (output name -> the summary rule of
    its observable), ``extra`` and ``notes``.
    """
    task = TaskData(handle, cfg or AnalysisConfig())
    out = dict(meta=task.meta, scalars={}, curves={}, maps=None, summaries={},
               notes=_missing_notes(task), extra=task.extra)
    for obs in OBSERVABLES.values():
        if not task.has(obs):
            continue
        for name, value in obs.compute_fn()(task).items():
            _store(out, obs, name, value)
            out["summaries"][name] = obs.summary
    task.release()
    return out


def _combine_curves(curves: list) -> dict:
    """Replica mean of curves on their common lags; error = spread across replicas (>= 2) or the
    within-trajectory sem (1 replica)."""
    common = curves[0]["lag_steps"]
    for c in curves[1:]:
        common = np.intersect1d(common, c["lag_steps"])
    vals, sems, npairs = [], [], 0
    for c in curves:
        idx = np.searchsorted(c["lag_steps"], common)
        vals.append(c["value"][idx])
        sems.append(c["sem"][idx])
        npairs = npairs + c["n_pairs"][idx]
    t = np.interp(common, curves[0]["lag_steps"], curves[0]["t"])  # common lags are a subset
    if len(curves) >= 2:
        m, s, _ = replica_mean(vals)
    else:
        m, s = vals[0], sems[0]
    return dict(lag_steps=common, t=t, value=np.asarray(m), sem=np.asarray(s),
                n_pairs=np.asarray(npairs), n_replicas=len(curves))


def _summarise_scalars(pt: dict, rs: list) -> None:
    """Each scalar output across the replicas of a point, by its observable's summary rule:
    value, ``_err``, ``_neff`` (effective independent samples), ``_method`` and the replicas."""
    names = sorted({k for r in rs for k in r["scalars"]})
    for k in names:
        have = [r["scalars"][k] for r in rs if k in r["scalars"]]
        rule = next(r["summaries"][k] for r in rs if k in r["scalars"])
        e = combine_replicas(have) if rule == "replicas" else rule(have)
        pt["replicas"][k] = [h.value for h in have]
        pt["replica_errors"][k] = [h.err for h in have]
        pt[k], pt[k + "_err"], pt[k + "_neff"], pt[k + "_method"] = e.value, e.err, e.n_eff, e.method
        pt[k + "_dof"] = e.dof  # degrees of freedom of the error (NaN: unknown)


def _summarise_maps(rs: list) -> dict | None:
    maps = [r["maps"] for r in rs if r.get("maps")]
    if not maps:
        return None
    n = sum(mp["n"] for mp in maps)
    return dict(C=sum(mp["C_sum"] for mp in maps) / n, n=n, x=maps[0]["x"],
                field=maps[0]["field"], h=maps[0]["h"], tau=maps[0]["tau"])


def group_results(task_results: list) -> list:
    """Group per-task results by (N, D_r, p0, J) into points (replica summaries, replica lists)."""
    groups: dict = {}
    for r in task_results:
        m = r["meta"]
        groups.setdefault((m["N"], m["Dr"], m["p0"], m["J"]), []).append(r)
    points = []
    for (N, Dr, p0, J), rs in sorted(groups.items()):
        pt = dict(N=N, p0=p0, J=J, Dr=Dr, n_replicas=len(rs),
                  task_ids=[r["meta"]["task_id"] for r in rs], replicas={}, replica_errors={},
                  curves={})
        _summarise_scalars(pt, rs)
        for k in sorted({k for r in rs for k in r["curves"]}):
            pt["curves"][k] = _combine_curves([r["curves"][k] for r in rs if k in r["curves"]])
        maps = _summarise_maps(rs)
        if maps:
            pt["maps"] = maps
        windows = [r["extra"]["d_self_window"] for r in rs if "d_self_window" in r["extra"]]
        if windows:
            pt["d_self_window"] = windows[0]
        if any(r["extra"].get("tau_Q_truncated") for r in rs):
            pt["tau_Q_truncated"] = True
        points.append(pt)
    return points


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _nearest(values, target):
    values = np.asarray(sorted(set(values)))
    return float(values[np.argmin(np.abs(values - target))]) if values.size else None


def _fmt(v, e=None):
    return fmt(v, e, digits=4, missing="–")


def _figures(points, diagrams, out_dir: Path, cfg: AnalysisConfig, notes: list) -> list:
    written = []

    def note_skip(name, why):
        notes.append(f"figure {name} skipped: {why}")
        log.info("figure %s skipped: %s", name, why)

    for N, dg in diagrams.items():
        w = figs.plot_phase_diagram(dg, out_dir / f"phase_diagram_N{N}")
        written += w or []
        if not w:
            note_skip(f"phase_diagram_N{N}", "no classified points")
    Ns = sorted({p["N"] for p in points})
    Nmain = max(Ns, key=lambda n: (sum(p["N"] == n for p in points), n))
    main = [p for p in points if p["N"] == Nmain]

    def curves_at(J, name, label_fmt="p0={p0:g}"):
        Jn = _nearest([p["J"] for p in main if name in p["curves"]], J)
        sel = sorted([p for p in main if p["J"] == Jn and name in p["curves"]], key=lambda p: p["p0"])
        return Jn, [dict(label=label_fmt.format(**p), Dr=p["Dr"], **p["curves"][name]) for p in sel]

    Jn, cs = curves_at(cfg.J_msd, "msd")
    if cs:
        D0 = cfg.D0 if cfg.D0 is not None else d0_free(1.0, main[0]["Dr"])
        written += figs.plot_msd(cs, out_dir / f"msd_N{Nmain}", D0=D0,
                                 title=f"N={Nmain}, J={Jn:g}")
    else:
        note_skip("msd", "no frames in this run")
    # phi, chi vs J for several N (p0 values nearest to the paper's 3.1 and 3.7, or all if few)
    p0s = sorted({p["p0"] for p in points})
    p0_sel = p0s if len(p0s) <= 3 else sorted({_nearest(p0s, 3.1), _nearest(p0s, 3.7)})
    series = []
    for N in Ns:
        for p0 in p0_sel:
            sel = sorted([p for p in points if p["N"] == N and p["p0"] == p0 and "phi" in p],
                         key=lambda p: p["J"])
            if len(sel) >= 2:
                series.append(dict(label=f"N={N}, p0={p0:g}", N=N,
                                   J=np.array([p["J"] for p in sel]),
                                   phi=np.array([p["phi"] for p in sel]),
                                   phi_err=np.array([p.get("phi_err", np.nan) for p in sel]),
                                   chi=np.array([p["chi"] for p in sel]),
                                   chi_err=np.array([p.get("chi_err", np.nan) for p in sel])))
    w = figs.plot_vicsek(series, out_dir / "vicsek")
    written += w
    if not w:
        note_skip("vicsek", "phi series at fewer than 2 J values per (N, p0)")
    Jc, cs = curves_at(cfg.J_cage, "mss_nn")
    if cs:
        sel = sorted([p for p in main if p["J"] == Jc and "inv_tau_cage" in p], key=lambda p: p["p0"])
        written += figs.plot_cage(cs, [p["p0"] for p in sel], [p["inv_tau_cage"] for p in sel],
                                  out_dir / f"cage_N{Nmain}", tau_free=cfg.a)
    else:
        note_skip("cage", "no frames in this run")
    _, qc = curves_at(cfg.J_msd, "Q")
    _, ac = curves_at(cfg.J_msd, "alpha2")
    w = figs.plot_overlap_alpha2(qc, ac, out_dir / f"overlap_alpha2_N{Nmain}")
    written += w
    if not w:
        note_skip("overlap_alpha2", "no frames in this run")
    _, mt = curves_at(cfg.J_msd, "msd_theta")
    _, c4 = curves_at(cfg.J_msd, "chi4")
    written += figs.plot_msd_theta_chi4(mt, c4, out_dir / f"msd_theta_chi4_N{Nmain}")
    with_maps = [p for p in main if "maps" in p]
    if with_maps:
        p0m = _nearest([p["p0"] for p in with_maps], float(np.median([p["p0"] for p in with_maps])))
        done = set()
        for Jt in (cfg.J_cage, cfg.J_msd):
            Jm = _nearest([p["J"] for p in with_maps if p["p0"] == p0m], Jt)
            if Jm in done:
                continue
            done.add(Jm)
            p = next(p for p in with_maps if p["p0"] == p0m and p["J"] == Jm)
            mp = p["maps"]
            written += figs.plot_maps(mp["field"], mp["h"], mp["x"], mp["C"],
                                      out_dir / figs.stem("maps", N=Nmain, p0=float(p0m), J=float(Jm)),
                                      title=f"N={Nmain} p0={p0m:g} J={Jm:g}, tau={mp['tau']:g}")
    else:
        note_skip("maps", "no frames in this run")
    return written


def _write_curves(points, path: Path):
    import h5py

    with h5py.File(path, "w") as h:
        for p in points:
            g = h.create_group(f"N{p['N']}_p0{p['p0']:g}_J{p['J']:g}")
            for k in ("N", "p0", "J", "n_replicas"):
                g.attrs[k] = p[k]
            for name, c in p["curves"].items():
                gc = g.create_group(name)
                for k in ("lag_steps", "t", "value", "sem", "n_pairs"):
                    arr = np.asarray(c[k])
                    gc.create_dataset(k, data=arr, dtype=arr.dtype)
            if "maps" in p:
                gm = g.create_group("C_par_perp")
                gm.create_dataset("x", data=np.asarray(p["maps"]["x"], np.float64), dtype=np.float64)
                gm.create_dataset("C", data=np.asarray(p["maps"]["C"], np.float64), dtype=np.float64)
                gm.attrs["n_maps"] = p["maps"]["n"]
                gm.attrs["tau"] = p["maps"]["tau"]


def _markdown(res: dict) -> str:
    L = [f"# Analysis of `{res['run_dir']}`", "",
         f"{res['n_tasks']} task files, {res['n_failed']} failed/skipped; "
         f"{len(res['points'])} (N, p0, J) points.", "",
         "Conventions: chi = N<(phi-<phi>)^2> (SI; chi_noN without N also in analysis.json); "
         "D_self = slope/(4 D0) on the last decade of lags, D0 = v0^2/(2 Dr); "
         f"overlap method {res['config']['overlap_method']!r}, delta = {res['config']['delta']}; "
         "errors: analysis.stats.combine_replicas (within-replica errors for fewer than "
         "5 replicas, replica scatter × Student t from 5 on).", "",
         "n_eff: effective number of independent samples behind phi and q (summed over replicas).", "",
         "| N | p0 | J | rep | phi | n_eff(phi) | chi | q | n_eff(q) | D_self | tau_cage | phase |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in res["points"]:
        L.append(f"| {p['N']} | {p['p0']:g} | {p['J']:g} | {p['n_replicas']} | "
                 f"{_fmt(p.get('phi'), p.get('phi_err'))} | {_fmt(p.get('phi_neff'))} | "
                 f"{_fmt(p.get('chi'), p.get('chi_err'))} | "
                 f"{_fmt(p.get('q'), p.get('q_err'))} | {_fmt(p.get('q_neff'))} | "
                 f"{_fmt(p.get('d_self'), p.get('d_self_err'))} | "
                 f"{_fmt(p.get('tau_cage'))} | {p.get('phase') or '–'} |")
    for N, dg in res["diagrams"].items():
        L += ["", f"## Transition lines, N = {N}", "", "Solid-liquid (D_self = 1e-3 crossing in p0):", ""]
        for r in dg["solid_liquid"]:
            L.append(f"- J = {r['J']:g}: p0_c = {_fmt(r['p0_c'], r['err'])}"
                     f" (resampling {_fmt(r.get('err_resample'))}, interpolation {_fmt(r.get('err_interpolation'))})")
        L += ["", "Solid-liquid (D_self = 1e-3 crossing in J):", ""]
        for r in dg.get("solid_liquid_J", []):
            L.append(f"- p0 = {r['p0']:g}: J_c = {_fmt(r['J_c'], r['err'])}")
        L += ["", "Flocking (chi_phi peak in J):", ""]
        for r in dg["flocking_line"]:
            edge = " (at grid edge)" if r["at_edge"] else ""
            L.append(f"- p0 = {r['p0']:g}: J_c = {_fmt(r['J_c'], r['err'])}{edge}")
        if dg["disagreements"]:
            L += ["", "Criterion disagreements:", ""] + [f"- {d}" for d in dg["disagreements"]]
    if res["notes"]:
        L += ["", "## Notes", ""] + [f"- {n}" for n in res["notes"]]
    if res["figures"]:
        L += ["", "## Figures", ""] + [f"- `{Path(f).name}`" for f in res["figures"]]
    return "\n".join(L) + "\n"


def analyze_file(path, cfg: AnalysisConfig) -> dict:
    """One task file: its analysis, or ``{"error": reason}`` (failed or unreadable task)."""
    from .load import TaskHandle, read_attrs

    try:
        h = TaskHandle(Path(path), read_attrs(path))
    except RunError as e:
        return {"error": f"{Path(path).stem}: unreadable, skipped ({e})"}
    if not h.ok:
        return {"error": f"{h.task_id}: status {h.attrs.get('status')!r} "
                         f"({h.attrs.get('reason', '')}), skipped"}
    try:
        return analyze_task(h, cfg)
    except (KeyError, ValueError, OSError) as e:
        return {"error": f"{h.task_id}: could not be analysed ({type(e).__name__}: {e})"}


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


def analyze_run(run_dir, out_dir=None, config: AnalysisConfig | None = None, *, jobs: int = 1,
                progress=None) -> dict:
    """Analyse a run folder end to end (see module docstring). Returns the result dict that is
    also written to ``analysis.json`` (points without curves; curves in ``curves.h5``).
    ``jobs`` worker processes analyse the task files (results do not depend on it);
    ``progress(done, total)`` is called after each file.

    Raises :class:`analysis.load.RunError` for a missing folder or no task files.
    """
    cfg = config or AnalysisConfig()
    run = open_run(run_dir)
    out_dir = Path(out_dir) if out_dir is not None else run.path / "analysis"
    out_dir.mkdir(parents=True, exist_ok=True)
    task_results, notes, n_failed = [], [], 0
    for r in _analysed_tasks(run, cfg, jobs, progress):
        if "error" in r:
            n_failed += 1
            notes.append(r["error"])
            continue
        notes += r.pop("notes")
        task_results.append(r)
    if not task_results:
        raise RunError(f"no analysable task files in {run.path} ({n_failed} failed or unreadable)")
    # collapse repeated per-task notes ("no frames") into one line each
    notes = sorted(set(notes))
    points = group_results(task_results)
    del task_results
    diagrams = {}
    for N in sorted({p["N"] for p in points}):
        dg = phase_diagram(points, n_cells=N, phi_factor=cfg.phi_factor, n_boot=cfg.n_boot)
        diagrams[N] = dg
        for p in points:
            if p["N"] != N:
                continue
            iJ = int(np.searchsorted(dg["J"], p["J"]))
            ip = int(np.searchsorted(dg["p0"], p["p0"]))
            p["phase"] = dg["label"][iJ, ip] or None
            p["solid"] = dg["solid"][iJ, ip]
            p["flocking"] = dg["flocking"][iJ, ip]
    written = []
    if cfg.make_figures:
        saved = figs.FORMATS
        figs.FORMATS = tuple(cfg.figure_formats)
        try:
            written = _figures(points, diagrams, out_dir, cfg, notes)
        finally:
            figs.FORMATS = saved
    res = dict(run_dir=str(run.path), out_dir=str(out_dir), n_tasks=len(run), n_failed=n_failed,
               config=asdict(cfg), summary=run.summary, notes=notes,
               warnings=completeness_warnings(run.path),
               figures=[str(f) for f in written],
               diagrams={str(N): dict(N=dg["N"], p0=dg["p0"], J=dg["J"], label=dg["label"],
                                      solid=dg["solid"], flocking=dg["flocking"],
                                      solid_liquid=dg["solid_liquid"],
                                      solid_liquid_J=dg["solid_liquid_J"],
                                      flocking_line=dg["flocking_line"],
                                      disagreements=dg["disagreements"],
                                      phi_factor=dg["phi_factor"])
                         for N, dg in diagrams.items()},
               points=[{k: v for k, v in p.items() if k not in ("curves", "maps")} | dict(
                   curves=sorted(p["curves"]), has_maps="maps" in p) for p in points])
    _write_curves(points, out_dir / "curves.h5")
    res = _jsonable(res)
    (out_dir / "analysis.json").write_text(json.dumps(res, indent=1))
    (out_dir / "analysis.md").write_text(_markdown(res | dict(diagrams=diagrams)))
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
        print(f"spvmpi analyze: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # an output folder that cannot be made or written
        print(f"spvmpi analyze: error: cannot write the analysis: {e.strerror or e}"
              f"{f' ({e.filename})' if e.filename else ''}", file=sys.stderr)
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
