"""Tidy tables of runs for pandas (and xarray): one row per task or per state point.

``results(run_dirs, per="task" | "point")``: one column per parameter, per observable and per
error (``<name>_err``). Per task the observables come from the task files through
:func:`spvmpi.analysis.pipeline.analyze_task` (errors within the trajectory); per point from the
``analysis.json`` that ``spvmpi analyze`` wrote (replica means, errors = spread across replicas,
phase labels), or, without it, from grouping the per-task results the same way.
``curves(run_dirs, observable)`` gives the lag curves in long form. Units: length √A0, time
1/(μ K_A A0); the observables and their definitions are those of :mod:`spvmpi.analysis.pipeline`.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable

import numpy as np

__all__ = ["results", "curves", "to_xarray", "PARAMETERS"]

#: parameter columns of every row (task attributes; see docs/ARCHITECTURE.md)
PARAMETERS = ("N", "p0", "J", "v0", "Dr", "KA", "KP", "A0", "mu", "dt")
#: name of the analysis output written by `spvmpi analyze`
_ANALYSIS_JSON = "analysis.json"
_CURVE_COLUMNS = ("lag_steps", "t", "value", "sem", "n_pairs")


def _run_dirs(run_dirs) -> list[Path]:
    if isinstance(run_dirs, (str, os.PathLike)):
        run_dirs = [run_dirs]
    return [Path(r) for r in run_dirs]


def _pd():
    import pandas as pd  # lazy: only the table functions need pandas

    return pd


def _task_results(run_dir: Path, cfg=None) -> Iterable[tuple[dict, dict]]:
    """(attrs, analyze_task result) of every finished task of a run folder."""
    from spvmpi.analysis.load import iter_tasks
    from spvmpi.analysis.pipeline import analyze_task

    for h in iter_tasks(run_dir):
        if h.ok:
            yield h.attrs, analyze_task(h, cfg)


def _task_row(run_dir: Path, attrs: dict, res: dict) -> dict:
    m = res.meta
    row = {"run_dir": str(run_dir), "task_id": m["task_id"], "N": m["N"], "p0": m["p0"],
           "J": m["J"], "replica": m["replica"]}
    row.update({k: attrs[k] for k in PARAMETERS[3:] if k in attrs})
    for name, est in res.scalars.items():
        row[name], row[name + "_err"] = float(est.value), float(est.err)
        row[name + "_neff"] = float(est.n_eff)
    return row


def _read_analysis(run_dir: Path) -> dict | None:
    p = run_dir / "analysis" / _ANALYSIS_JSON
    return json.loads(p.read_text()) if p.is_file() else None


def _point_rows(run_dir: Path) -> list[dict]:
    from spvmpi.analysis.pipeline import SCALARS, group_results

    res = _read_analysis(run_dir)
    if res is not None:
        points = res["points"]
    else:
        points = group_results([r for _, r in _task_results(run_dir)])
    rows = []
    for p in points:
        row = {"run_dir": str(run_dir), "N": p["N"], "p0": p["p0"], "J": p["J"],
               "n_replicas": p["n_replicas"], "Dr": p.get("Dr")}
        for k in SCALARS:
            if k in p:
                row[k] = np.nan if p[k] is None else p[k]
                row[k + "_err"] = np.nan if p.get(k + "_err") is None else p[k + "_err"]
        for k in ("phase", "solid", "flocking"):
            if k in p:
                row[k] = p[k]
        rows.append(row)
    return rows


def _warn_incomplete(run_dir: Path) -> None:
    """A :class:`RuntimeWarning` per thing a half-finished run lacks against its job
    (:func:`spvmpi.analysis.load.completeness_warnings`: missing, failed, shorter tasks)."""
    import warnings

    from spvmpi.analysis.load import completeness_warnings

    for w in completeness_warnings(run_dir):
        warnings.warn(f"{run_dir}: {w}", RuntimeWarning, stacklevel=3)


def results(run_dirs, per: str = "task"):
    """A pandas DataFrame of one or several run folders: one row per task (``per="task"``)
    or per (N, p0, J) state point (``per="point"``), with a ``run_dir`` column.

    Columns: the parameters (:data:`PARAMETERS`, ``replica`` per task, ``n_replicas`` per
    point), each observable of :data:`spvmpi.analysis.pipeline.SCALARS` that the run has and
    its error ``<name>_err`` (NaN where an error is not estimated), and per point the phase
    labels of the analysis. A run folder missing tasks of its job (pending, failed, shorter)
    gives a :class:`RuntimeWarning` naming them. Raises ValueError for a bad ``per``; a missing
    run folder raises :class:`spvmpi.analysis.load.RunError` naming it.
    """
    if per not in ("task", "point"):
        raise ValueError(f"per must be 'task' or 'point', got {per!r}")
    rows = []
    for rd in _run_dirs(run_dirs):
        _warn_incomplete(rd)
        if per == "task":
            rows += [_task_row(rd, a, r) for a, r in _task_results(rd)]
        else:
            rows += _point_rows(rd)
    return _pd().DataFrame(rows)


def _curve_rows(keys: dict, c: dict) -> list[dict]:
    n = len(c["t"])
    cols = {k: np.asarray(c[k]) for k in _CURVE_COLUMNS if k in c}
    return [dict(keys, **{k: v[i].item() for k, v in cols.items()}) for i in range(n)]


def _point_curves(run_dir: Path, observable: str) -> list[dict]:
    import h5py

    path = run_dir / "analysis" / "curves.h5"
    if not path.is_file():
        from spvmpi.analysis.pipeline import group_results

        points = group_results([r for _, r in _task_results(run_dir)])
        return sum((_curve_rows({"run_dir": str(run_dir), "N": p["N"], "p0": p["p0"], "J": p["J"]},
                                p["curves"][observable])
                    for p in points if observable in p["curves"]), [])
    rows = []
    with h5py.File(path, "r") as h:
        for g in h.values():
            if observable in g:
                keys = {"run_dir": str(run_dir), "N": int(g.attrs["N"]), "p0": float(g.attrs["p0"]),
                        "J": float(g.attrs["J"])}
                rows += _curve_rows(keys, {k: g[observable][k][()] for k in g[observable]})
    return rows


def curves(run_dirs, observable: str = "msd", per: str = "point"):
    """Long-form DataFrame of a lag curve (``msd``, ``msd_theta``, ``alpha2``, ``mss_nn``,
    ``Q``, ``chi4``; :data:`spvmpi.analysis.pipeline.CURVES`): one row per (run, N, p0, J[,
    task_id, replica], lag) with ``lag_steps``, ``t`` (= lag·dt), ``value``, ``sem`` and
    ``n_pairs``. ``per="point"`` reads ``analysis/curves.h5`` (replica means; computed when
    absent), ``per="task"`` computes each task's own curve."""
    from spvmpi.analysis.pipeline import CURVES

    if observable not in CURVES:
        raise ValueError(f"observable must be one of {list(CURVES)}, got {observable!r}")
    if per not in ("task", "point"):
        raise ValueError(f"per must be 'task' or 'point', got {per!r}")
    rows: list[dict] = []
    for rd in _run_dirs(run_dirs):
        if per == "point":
            rows += _point_curves(rd, observable)
            continue
        for _, r in _task_results(rd):
            if observable in r.curves:
                m = r.meta
                keys = {"run_dir": str(rd), "task_id": m["task_id"], "N": m["N"], "p0": m["p0"],
                        "J": m["J"], "replica": m["replica"]}
                rows += _curve_rows(keys, r.curves[observable])
    return _pd().DataFrame(rows, columns=None if rows else ["run_dir", "N", "p0", "J",
                                                             *_CURVE_COLUMNS])


def to_xarray(curve_table):
    """An ``xarray.Dataset`` over (N, p0, J[, replica], lag_steps) from a :func:`curves` table
    (requires xarray; ImportError otherwise). Lags absent at a point are NaN."""
    try:
        import xarray  # noqa: F401
    except ImportError as err:
        raise ImportError("to_xarray needs xarray (pip install xarray)") from err
    dims = [d for d in ("N", "p0", "J", "replica", "lag_steps") if d in curve_table.columns]
    cols = [c for c in ("t", "value", "sem", "n_pairs") if c in curve_table.columns]
    return curve_table.set_index(dims)[cols].to_xarray()
