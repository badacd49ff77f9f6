"""The little TOML job files the tests write, from plain dicts (the ``job_file`` fixture of
conftest.py, and module-scoped fixtures that cannot take it, use :func:`write_job`)."""
from __future__ import annotations

import os
from pathlib import Path

#: the smallest valid job (tests/unit/test_jobspec.py has the full rules)
SMALL_JOB = {"n_cells": [16], "p0": 3.8, "J": 0.0, "seed": 1, "production_steps": 20}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (str, os.PathLike)):
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r}")


def toml_text(fields: dict) -> str:
    """TOML of a job: top-level keys first, then one ``[table]`` per dict value."""
    top = [f"{k} = {_toml_value(v)}" for k, v in fields.items() if not isinstance(v, dict)]
    tables = [f"\n[{k}]\n" + "\n".join(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
              for k, v in fields.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "".join(t + "\n" for t in tables)


def write_job(path: Path, fields: dict, extra: str = "") -> Path:
    """Write ``fields`` (a value None drops the key) as TOML to ``path``, then the raw ``extra``."""
    path = Path(path)
    path.write_text(toml_text({k: v for k, v in fields.items() if v is not None}) + extra)
    return path
