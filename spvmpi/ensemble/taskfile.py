"""Files of a run folder: task files, checkpoints, the run summary and ``job.json``.

Run folder layout::

    RUN_DIR/job.json                   canonical spec + its sha256 (which job this folder holds)
    RUN_DIR/tasks/<task_id>.h5         one file per finished (done or failed) task
    RUN_DIR/checkpoints/<task_id>.h5   state of an unfinished task (+ <task_id>.h5.prev)
    RUN_DIR/status/<task_id>.json      one summary row per task, written by the rank that ran it
    RUN_DIR/summary.json, summary.csv  all rows, merged by rank 0

Every file is written under a temporary name in the same folder and then ``os.replace``d, so a
reader (or a killed run) never sees half a file. Datasets are always created with an explicit
dtype. The task-file layout is the contract in ``docs/ARCHITECTURE.md``: step counts are int64,
the time of step s is ``s * dt`` with dt in units of 1/(μ K_A A0), lengths in units of √A0.
"""
from __future__ import annotations

import csv
import errno
import io
import json
import os
import shutil
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from spvmpi.ensemble.integrity import checksums
from spvmpi.io.atomic import atomic_write

__all__ = [
    "write_task", "read_task", "read_attrs", "read_group", "contents", "task_files",
    "attr_value", "GROUPS", "STATE", "read_state", "FIELDS", "dataset_meta", "task_status", "save_checkpoint", "load_checkpoint",
    "remove_checkpoint", "write_row", "read_row", "read_rows", "write_summary", "read_summary", "SUMMARY_FIELDS",
    "HEADLINE_FIELDS",
    "write_job_json", "read_job_json", "task_path", "checkpoint_path",
]


def task_path(run_dir: str | Path, task_id: str) -> Path:
    return Path(run_dir) / "tasks" / f"{task_id}.h5"


def checkpoint_path(run_dir: str | Path, task_id: str) -> Path:
    return Path(run_dir) / "checkpoints" / f"{task_id}.h5"


#: room kept free beyond an HDF5 file's arrays (metadata, attributes), bytes
HDF5_OVERHEAD = 1 << 20


def ensure_space(folder: Path, nbytes: int) -> None:
    """Raise ENOSPC *before* HDF5 writes a file that cannot fit: an HDF5 write failing half-way
    leaves the library holding a broken file, which can crash the process at exit."""
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return
    if free < nbytes + HDF5_OVERHEAD:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder))


def _nbytes(*groups: Mapping[str, Any] | None) -> int:
    return sum(np.asarray(v).nbytes for g in groups if g for v in g.values() if not isinstance(v, str))


def _h5py():
    import h5py  # lazy: keeps `spvmpi run --dry-run` and job validation light

    return h5py


def _set_attr(attrs, key: str, value: Any) -> None:
    """Write one attribute with an explicit dtype. None (HDF5 has no null) is not written: an
    absent attribute reads as unknown (``provenance`` keeps the nulls, as JSON)."""
    h5py = _h5py()
    if value is None:
        return
    if isinstance(value, str):
        attrs.create(key, value, dtype=h5py.string_dtype())
    elif isinstance(value, (list, tuple)) and (not value or isinstance(value[0], str)):
        attrs.create(key, np.array(list(value), dtype=object), shape=(len(value),),
                     dtype=h5py.string_dtype())
    elif isinstance(value, (bool, np.bool_)):
        attrs.create(key, bool(value), dtype=np.bool_)
    elif isinstance(value, (int, np.integer)):
        attrs.create(key, int(value), dtype=np.int64)
    elif isinstance(value, (float, np.floating)):
        attrs.create(key, float(value), dtype=np.float64)
    else:
        arr = np.asarray(value)
        attrs.create(key, arr, dtype=arr.dtype)


def attr_value(value: Any) -> Any:
    """An h5py attribute value as plain Python: str for strings, a list for string arrays,
    a Python scalar for numpy scalars; numeric arrays stay numpy arrays."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.dtype.kind in "OSU":
        return [attr_value(v) if isinstance(v, bytes) else str(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    return value


_get_attr = attr_value


# --------------------------------------------------------------------------------------------
# Task files
# --------------------------------------------------------------------------------------------
def write_task(path: str | Path, attrs: Mapping[str, Any], series: Mapping[str, np.ndarray] | None,
               frames: Mapping[str, np.ndarray] | None, state: Mapping[str, Any] | None = None) -> Path:
    """Write one task file atomically.

    ``series``: {"step": int64 (n_s,), name: float64 (n_s,), ...} or None (no /series group).
    ``frames``: {"step": int64 (n_f,), "positions": float64 (n_f,N,2), "theta": float64 (n_f,N)}
    (either field may be missing) or None (no /frames group).
    ``state``: the final engine state (``Tissue.state()`` plus ``rng_state``, the bit
    generator's state as JSON) in /state, or None; checksummed with the other groups.
    """
    h5py = _h5py()
    path = Path(path)
    groups = {g: {k: np.ascontiguousarray(v, dtype=np.int64 if k == "step" else np.float64)
                  for k, v in data.items()}
              for g, data in (("series", series), ("frames", frames)) if data is not None}
    path.parent.mkdir(parents=True, exist_ok=True)
    ensure_space(path.parent, _nbytes(*groups.values()))
    with atomic_write(path) as tmp:
        with h5py.File(tmp, "w") as f:
            for k, v in attrs.items():
                _set_attr(f.attrs, k, v)
            _set_attr(f.attrs, "checksums", json.dumps(checksums({**groups, STATE: state}), sort_keys=True))
            for gname, data in groups.items():
                g = f.create_group(gname)
                for k, arr in data.items():
                    g.create_dataset(k, data=arr, dtype=arr.dtype)
                _describe(g)
            if state is not None:
                _write_arrays(f.create_group(STATE), state)
                _describe(f[STATE])
    return path


#: units and meaning of the datasets of a task file (series: spvmpi.engine.series.SERIES)
FIELDS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "series/step": ("1", "production step s of each sample (0 = first production state; "
                         "time s * dt in 1/(mu K_A A0))", ("step",)),
    "frames/step": ("1", "production step s of each frame (time s * dt in 1/(mu K_A A0))", ("frame",)),
    "frames/positions": ("sqrt(A0)", "unwrapped cell centres (x, y)", ("frame", "cell", "xy")),
    "frames/theta": ("rad", "polarity angle theta_i, unwrapped (not reduced mod 2 pi)", ("frame", "cell")),
    "state/x": ("sqrt(A0)", "final wrapped centres in [0, L), engine order", ("cell", "xy")),
    "state/img": ("1", "periodic image of each centre (unwrapped = x + L img)", ("cell", "xy")),
    "state/theta": ("rad", "final polarity angles, engine order", ("cell",)),
    "state/box_size": ("sqrt(A0)", "side L of the periodic square box", ()),
    "state/step": ("1", "absolute engine step of the final state (equilibration + production)", ()),
    "state/perm": ("1", "user index of each engine-order cell", ("cell",)),
    "state/sorted_at": ("1", "engine step of the last cell re-ordering", ()),
    "state/counters": ("1", "cumulative engine counters", ("counter",)),
    "state/rng_state": ("1", "bit generator state of the dynamics stream (JSON)", ()),
}
_TOPOLOGY = ("1", "periodic Delaunay triangulation (engine state for an exact continuation)",
             ("triangle", "corner"))


def dataset_meta(group: str, name: str) -> tuple[str, str, tuple[str, ...]]:
    """(units, description, dimension names) of dataset ``group/name`` of a task file."""
    from spvmpi.engine.series import SERIES  # numba-free

    if group == "series" and name in SERIES:
        return SERIES[name].units, SERIES[name].description, ("step",)
    if group == STATE and name in ("tri", "sh", "nbr", "opp"):
        return _TOPOLOGY
    return FIELDS.get(f"{group}/{name}", ("1", "", ()))


def _describe(group) -> None:
    """``units`` and ``description`` on every dataset of ``group``, dimension labels, and its
    ``step`` made the dimension scale of every dataset's first axis (read as named dimensions
    by h5netcdf/xarray). Attributes only: the data and their checksums do not change."""
    h5py = _h5py()
    gname = group.name.strip("/")
    for name, ds in group.items():
        units, desc, dims = dataset_meta(gname, name)
        ds.attrs.create("units", units, dtype=h5py.string_dtype())
        ds.attrs.create("description", desc, dtype=h5py.string_dtype())
        for axis, label in enumerate(dims[:ds.ndim]):
            ds.dims[axis].label = label
    scale = group.get("step")
    if scale is None or gname == STATE:
        return
    scale.make_scale(dataset_meta(gname, "step")[2][0])
    for name, ds in group.items():
        if name != "step" and ds.ndim >= 1 and ds.shape[0] == scale.shape[0]:
            ds.dims[0].attach_scale(scale)


#: the data groups of a task file
GROUPS = ("series", "frames")
#: the group of a done task's final state (for extending it)
STATE = "state"
#: the record, in a run folder, of the analysis settings its adaptive rounds were planned with
#: (written by spvmpi.refine.run; a reduction of the folder reads its points under them)
SETTINGS_RECORD = "refine_analysis.json"


def task_files(run_dir: str | Path) -> list[Path]:
    """The task files of a run folder, sorted by name (temporary and rejected files excluded)."""
    return sorted(p for p in (Path(run_dir) / "tasks").glob("*.h5") if not p.name.startswith("."))


def read_attrs(path: str | Path) -> dict[str, Any]:
    """Root attributes of a task file as plain Python values (:func:`attr_value`)."""
    with _h5py().File(path, "r") as f:
        return {k: attr_value(v) for k, v in f.attrs.items()}


def contents(path: str | Path) -> dict[str, list[str]]:
    """Names of the datasets of each group, without reading arrays: {"series": [...], "frames": [...]}."""
    with _h5py().File(path, "r") as f:
        return {g: sorted(f[g].keys()) if g in f else [] for g in GROUPS}


def read_group(path: str | Path, group: str, names: Sequence[str] | None = None) -> dict[str, np.ndarray] | None:
    """Datasets of ``group`` ("series" or "frames"): ``step`` plus ``names`` (all by default;
    absent names are left out). None when the file has no such group."""
    with _h5py().File(path, "r") as f:
        if group not in f:
            return None
        g = f[group]
        keys = list(g.keys()) if names is None else ["step", *names]
        return {k: g[k][()] for k in dict.fromkeys(keys) if k in g}


def read_state(path: str | Path) -> dict[str, Any] | None:
    """The final state of a done task (/state: ``Tissue.state()`` and ``rng_state``), or None."""
    with _h5py().File(path, "r") as f:
        return _read_arrays(f[STATE]) if STATE in f else None


def read_task(path: str | Path) -> dict[str, Any]:
    """{"attrs": {...}, "series": {...} | None, "frames": {...} | None, "state": {...} | None}
    as numpy arrays."""
    return {"attrs": read_attrs(path), **{g: read_group(path, g) for g in GROUPS},
            STATE: read_state(path)}


def task_status(path: str | Path) -> str | None:
    """"done"/"failed" for a readable task file, None when absent or unreadable."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        h5py = _h5py()
        with h5py.File(path, "r") as f:
            return _get_attr(f.attrs.get("status"))
    except OSError:
        return None


# --------------------------------------------------------------------------------------------
# Checkpoints
# --------------------------------------------------------------------------------------------
def _write_arrays(group, data: Mapping[str, Any]) -> None:
    h5py = _h5py()
    for k, v in data.items():
        if isinstance(v, str):
            ds = group.create_dataset(k, data=v, dtype=h5py.string_dtype())
            ds.attrs.create("pytype", "str", dtype=h5py.string_dtype())
            continue
        arr = np.asarray(v)
        ds = group.create_dataset(k, data=arr, dtype=arr.dtype)
        if not isinstance(v, (np.ndarray, np.generic)):  # a Python scalar: restore its type
            kind = "bool" if isinstance(v, (bool, np.bool_)) else (
                "int" if isinstance(v, (int, np.integer)) else "float")
            ds.attrs.create("pytype", kind, dtype=h5py.string_dtype())


def _read_arrays(group) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, ds in group.items():
        v = ds[()]
        kind = _get_attr(ds.attrs["pytype"]) if "pytype" in ds.attrs else None
        if kind == "str":
            v = v.decode() if isinstance(v, bytes) else str(v)
        elif kind is not None:
            v = {"bool": bool, "int": int, "float": float}[kind](v)
        out[k] = v
    return out


def save_checkpoint(path: str | Path, state: Mapping[str, Any], acc: Mapping[str, Any],
                    meta: Mapping[str, Any]) -> Path:
    """Write a checkpoint atomically, keeping the previous one as ``<path>.prev``.

    ``state``: ``tissue.state()``; ``acc``: accumulated series/frames arrays; ``meta``:
    JSON-serialisable (step, rng state, wall time, spec hash, task key, ...); the checksums of
    ``state`` and ``acc`` are added to it as ``meta["checksums"]``.
    """
    h5py = _h5py()
    meta = {**meta, "checksums": checksums({"state": state, "acc": acc})}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    ensure_space(Path(path).parent, _nbytes(state, acc))
    with atomic_write(path, keep_previous=True) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.create("meta", json.dumps(meta, sort_keys=True), dtype=h5py.string_dtype())
            _write_arrays(f.create_group("state"), state)
            _write_arrays(f.create_group("acc"), acc)
    return Path(path)


def _read_checkpoint(p: Path) -> dict[str, Any]:
    with _h5py().File(p, "r") as f:
        meta = json.loads(attr_value(f.attrs["meta"]))
        return {"meta": meta, "state": _read_arrays(f["state"]), "acc": _read_arrays(f["acc"])}


def checkpoint_step(path: str | Path) -> int:
    """The step a checkpoint was written at (its ``meta["step"]``), read from the attributes
    alone; 0 when there is no readable checkpoint. An estimate for progress lines: whether the
    checkpoint passes its checks is decided when the task starts."""
    try:
        with _h5py().File(path, "r") as f:
            return int(json.loads(attr_value(f.attrs["meta"]))["step"])
    except Exception:  # noqa: BLE001 - no or damaged checkpoint: the task starts from step 0
        return 0


def load_checkpoint(path: str | Path, problem: Callable[[dict], str | None] | None = None
                    ) -> tuple[dict[str, Any] | None, list[str]]:
    """The newest acceptable checkpoint: ``path``, else ``path.prev``; and the reasons why
    the files tried before it were discarded ("<file>: <reason>").

    ``problem(ck)`` returns why a readable checkpoint must not be used (None: use it).
    """
    path = Path(path)
    reasons: list[str] = []
    for p in (path, path.with_name(path.name + ".prev")):
        if not p.exists():
            continue
        try:
            ck = _read_checkpoint(p)
            why = problem(ck) if problem is not None else None
        except Exception as err:  # noqa: BLE001 - any damage: discard this file, with the reason
            why = f"unreadable ({type(err).__name__}: {err})"
        if why is None:
            return ck, reasons
        reasons.append(f"{p.name}: {why}")
    return None, reasons


def remove_checkpoint(path: str | Path) -> None:
    path = Path(path)
    for p in (path, path.with_name(path.name + ".prev")):
        p.unlink(missing_ok=True)


# --------------------------------------------------------------------------------------------
# Summary rows, summary.json/csv, job.json
# --------------------------------------------------------------------------------------------
def _headline_fields() -> tuple[str, ...]:
    """``mean_<s>``, ``mean_<s>_err`` for every engine series s (φ first), ``chi_phi`` and
    ``chi_phi_err`` after φ's: the headline columns of summary.csv (``simulate.headline``)."""
    from spvmpi.engine.series import names  # numba-free

    out: list[str] = []
    for s in names():
        out += [f"mean_{s}", f"mean_{s}_err"] + (["chi_phi", "chi_phi_err"] if s == "phi" else [])
    return tuple(out)


HEADLINE_FIELDS = _headline_fields()
SUMMARY_FIELDS = ("task_id", "status", "n_cells", "p0", "J", "v0", "Dr", "KA", "KP", "A0", "mu",
                  "replica", "wall_time_s", "cell_steps_per_s", *HEADLINE_FIELDS, "production_steps",
                  "rank", "reason")


def _write_text(path: Path, text: str) -> None:
    with atomic_write(path) as tmp:
        tmp.write_text(text)


def write_row(run_dir: str | Path, row: Mapping[str, Any]) -> None:
    """The status row of one task (written by the rank that ran it)."""
    _write_text(Path(run_dir) / "status" / f"{row['task_id']}.json", json.dumps(dict(row), sort_keys=True))


def read_row(run_dir: str | Path, task_id: str) -> dict[str, Any]:
    """One status row; ValueError when it is not a JSON object."""
    row = json.loads((Path(run_dir) / "status" / f"{task_id}.json").read_text())
    if not isinstance(row, dict):
        raise ValueError(f"status row of {task_id} is not an object")
    return row


def read_rows(run_dir: str | Path) -> dict[str, dict[str, Any]]:
    """Every well-formed status row (a JSON object with a task_id and a status), by task id;
    malformed ones (``{}``, ``[]``, garbage) are skipped."""
    rows = {}
    for p in sorted((Path(run_dir) / "status").glob("*.json")):
        try:
            row = json.loads(p.read_text())
        except (OSError, ValueError, UnicodeDecodeError):
            continue
        if isinstance(row, dict) and isinstance(row.get("task_id"), str) and isinstance(row.get("status"), str):
            rows[row["task_id"]] = row
    return rows


def write_summary(run_dir: str | Path, rows: Sequence[Mapping[str, Any]], info: Mapping[str, Any]) -> None:
    """summary.json ({"info": ..., "tasks": [rows]}) and summary.csv (one line per task)."""
    run_dir = Path(run_dir)
    _write_text(run_dir / "summary.json", json.dumps({"info": dict(info), "tasks": list(rows)},
                                                     indent=1, sort_keys=True))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=SUMMARY_FIELDS, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in SUMMARY_FIELDS})
    _write_text(run_dir / "summary.csv", buf.getvalue())


def read_summary(run_dir: str | Path) -> dict[str, Any] | None:
    p = Path(run_dir) / "summary.json"
    if not p.exists():
        return None
    return json.loads(p.read_text())


def write_job_json(run_dir: str | Path, payload: Mapping[str, Any]) -> None:
    _write_text(Path(run_dir) / "job.json", json.dumps(dict(payload), indent=1, sort_keys=True))


def read_job_json(run_dir: str | Path) -> dict[str, Any] | None:
    p = Path(run_dir) / "job.json"
    if not p.exists():
        return None
    try:
        data = json.loads(p.read_text())
    except (ValueError, UnicodeDecodeError):
        data = None
    return data if isinstance(data, dict) else {"spec_hash": "<unreadable job.json>", "format": "unreadable"}
