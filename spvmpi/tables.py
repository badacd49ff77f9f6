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
#: table column of each curve field: the standard error is ``value_err``, like the ``<obs>_err``
#: columns of :func:`results` (and not ``sem``, which is ``DataFrame.sem`` to attribute access)
_COLUMN_OF = {"sem": "value_err"}


def _run_dirs(run_dirs) -> list[Path]:
    if isinstance(run_dirs, (str, os.PathLike)):
        run_dirs = [run_dirs]
    return [Path(r) for r in run_dirs]


def _pd():
    import pandas as pd  # lazy: only the table functions need pandas

    return pd


def _task_results(run, cfg=None) -> Iterable[tuple[dict, dict]]:
    """(attrs, analyze_task result) of every task file of a run folder (a path or an opened
    :class:`spvmpi.analysis.load.RunFolder`) that passes the reader's checks."""
    from spvmpi.analysis.load import iter_tasks
    from spvmpi.analysis.pipeline import analyze_task

    for h in iter_tasks(run):
        yield h.attrs, analyze_task(h, cfg)


def _open(run_dir: Path):
    """The run folder, checked once (:func:`spvmpi.analysis.load.open_run`), with a
    :class:`RuntimeWarning` per thing its tables leave out (missing, failed, shorter, damaged
    or foreign task files)."""
    import warnings

    from spvmpi.analysis.load import open_run

    run = open_run(run_dir)
    for w in run.left_out_lines():
        warnings.warn(f"{run_dir}: {w}", RuntimeWarning, stacklevel=4)
    return run


def _task_row(run_dir: Path, attrs: dict, res: dict) -> dict:
    m = res.meta
    row = {"run_dir": str(run_dir), "task_id": m["task_id"], "N": m["N"], "p0": m["p0"],
           "J": m["J"], "replica": m["replica"]}
    row.update({k: attrs[k] for k in PARAMETERS[3:] if k in attrs})
    for name, est in res.scalars.items():
        row[name], row[name + "_err"] = float(est.value), float(est.err)
        row[name + "_neff"] = float(est.n_eff)
    return row


def _fresh_analysis(run_dir: Path) -> dict | None:
    """``analysis.json`` when it was computed from the task files the folder holds now (same
    names, sizes and modification times: :func:`spvmpi.analysis.pipeline.inputs_of`), else
    None with a :class:`RuntimeWarning` saying the table is recomputed from the task files
    (grown or extended since, or written by an spvmpi that did not record its inputs)."""
    import warnings

    from spvmpi.analysis.pipeline import inputs_of

    p = run_dir / "analysis" / _ANALYSIS_JSON
    if not p.is_file():
        return None
    try:
        res = json.loads(p.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        res = None
    if not isinstance(res, dict) or res.get("inputs") != inputs_of(run_dir):
        why = "unreadable" if not isinstance(res, dict) else (
            "without the list of its task files" if "inputs" not in res else
            "older than the task files (the run grew or was extended since)")
        warnings.warn(f"{run_dir}: {p} is {why}: recomputed from the task files "
                      f"(`spvmpi analyze {run_dir}` refreshes it)", RuntimeWarning, stacklevel=4)
        return None
    return res


def _point_rows(run) -> list[dict]:
    from spvmpi.analysis.pipeline import POINT_KEYS, SCALARS, group_results

    run_dir = run.path
    res = _fresh_analysis(run_dir)
    if res is not None:
        points = res["points"]
    else:
        points = group_results([r for _, r in _task_results(run)])
    rows = []
    for p in points:
        row = {"run_dir": str(run_dir), **{k: p.get(k) for k in POINT_KEYS},
               "n_replicas": p["n_replicas"]}
        for k in SCALARS:
            if k in p:
                row[k] = np.nan if p[k] is None else p[k]
                row[k + "_err"] = np.nan if p.get(k + "_err") is None else p[k + "_err"]
        for k in ("phase", "solid", "flocking"):
            if k in p:
                row[k] = p[k]
        rows.append(row)
    return rows


def results(run_dirs, per: str = "task"):
    """A pandas DataFrame of one or several run folders: one row per task (``per="task"``)
    or per state point (``per="point"``: N and every model parameter, dt and scheme,
    :data:`spvmpi.analysis.pipeline.POINT_KEYS`), with a ``run_dir`` column. Only task files
    that pass the reader's checks count (:mod:`spvmpi.ensemble.reader`); the per-point table
    comes from ``analysis.json`` only while it matches the task files, else it is recomputed.

    Columns: the parameters (:data:`PARAMETERS`, ``replica`` per task, ``n_replicas`` per
    point), each observable of :data:`spvmpi.analysis.pipeline.SCALARS` that the run has and
    its error ``<name>_err`` (NaN where an error is not estimated), and per point the phase
    labels of the analysis. A run folder missing tasks of its job (pending, failed, shorter,
    damaged, foreign) gives a :class:`RuntimeWarning` naming them. Raises ValueError for a bad ``per``; a missing
    run folder raises :class:`spvmpi.analysis.load.RunError` naming it.
    """
    if per not in ("task", "point"):
        raise ValueError(f"per must be 'task' or 'point', got {per!r}")
    rows = []
    for rd in _run_dirs(run_dirs):
        run = _open(rd)
        if per == "task":
            rows += [_task_row(rd, a, r) for a, r in _task_results(run)]
        else:
            rows += _point_rows(run)
    return _pd().DataFrame(rows)


def _curve_rows(keys: dict, c: dict) -> list[dict]:
    n = len(c["t"])
    cols = {k: np.asarray(c[k]) for k in _CURVE_COLUMNS if k in c}
    return [dict(keys, **{_COLUMN_OF.get(k, k): v[i].item() for k, v in cols.items()})
            for i in range(n)]


def _point_curves(run_dir: Path, observable: str) -> list[dict]:
    import h5py

    from spvmpi.analysis.pipeline import POINT_KEYS

    path = run_dir / "analysis" / "curves.h5"
    res = _fresh_analysis(run_dir) if path.is_file() else None
    if res is not None:  # the analysis' own list of what it left out
        import warnings

        for w in res.get("warnings") or []:
            warnings.warn(f"{run_dir}: {w}", RuntimeWarning, stacklevel=3)
    else:
        from spvmpi.analysis.pipeline import group_results

        points = group_results([r for _, r in _task_results(_open(run_dir))])
        return sum((_curve_rows({"run_dir": str(run_dir), **{k: p[k] for k in POINT_KEYS}},
                                p["curves"][observable])
                    for p in points if observable in p["curves"]), [])
    rows = []
    with h5py.File(path, "r") as h:
        for g in h.values():
            if observable in g:
                keys = {"run_dir": str(run_dir)}
                for k in POINT_KEYS:
                    v = g.attrs[k]
                    keys[k] = v.decode() if isinstance(v, bytes) else v.item() if hasattr(v, "item") else v
                rows += _curve_rows(keys, {k: g[observable][k][()] for k in g[observable]})
    return rows


def curves(run_dirs, observable: str = "msd", per: str = "point"):
    """Long-form DataFrame of a lag curve (``msd``, ``msd_theta``, ``alpha2``, ``mss_nn``,
    ``Q``, ``chi4``; :data:`spvmpi.analysis.pipeline.CURVES`): one row per (run, N, p0, J[,
    task_id, replica], lag) with ``lag_steps``, ``t`` (= lag·dt), ``value``, ``value_err`` (its
    standard error) and ``n_pairs``; per point also every other point key
    (:data:`spvmpi.analysis.pipeline.POINT_KEYS`). ``per="point"`` reads ``analysis/curves.h5``
    (replica means; computed from the task files, with a RuntimeWarning, when absent or older
    than the task files), ``per="task"`` computes each task's own curve."""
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
        for _, r in _task_results(_open(rd)):
            if observable in r.curves:
                m = r.meta
                keys = {"run_dir": str(rd), "task_id": m["task_id"], "N": m["N"], "p0": m["p0"],
                        "J": m["J"], "replica": m["replica"]}
                rows += _curve_rows(keys, r.curves[observable])
    return _pd().DataFrame(rows, columns=None if rows else [
        "run_dir", "N", "p0", "J", *(_COLUMN_OF.get(k, k) for k in _CURVE_COLUMNS)])


def to_xarray(curve_table):
    """An ``xarray.Dataset`` over (N, p0, J[, replica], lag_steps) from a :func:`curves` table
    (requires xarray; ImportError otherwise). Lags absent at a point are NaN."""
    try:
        import xarray  # noqa: F401
    except ImportError as err:
        raise ImportError("to_xarray needs xarray (pip install xarray)") from err
    dims = [d for d in ("N", "p0", "J", "replica", "lag_steps") if d in curve_table.columns]
    cols = [c for c in ("t", "value", "value_err", "n_pairs") if c in curve_table.columns]
    return curve_table.set_index(dims)[cols].to_xarray()
