"""Shared pytest setup.

* The package under test is the one the import system finds (CI: the installed wheel; a
  developer: the editable install, CONTRIBUTING.md); nothing here puts the source tree on
  ``sys.path``. ``PYTHONSAFEPATH=1`` is set for the subprocesses the tests start (``python -m
  spvmpi ...`` with the repository as working directory), so that they too import the installed
  copy, never the folder they run in.
* ``tests/validation`` is put on the path: it holds ``engine_reference.py``, the independent
  (numpy/scipy) reference computations that the engine tests compare against; and ``tests``
  itself, for ``engine_invariants.py`` and ``toolchain_run.py`` (test helpers, not the package).
* Each test gets the marker of its tier from its folder (``unit``, ``physics``, ``mpi``,
  ``faults``, ``validation``): ``pytest -m unit`` runs the fast tier alone.
* ``job_file``: the shared factory of the little TOML jobs the tests write (``jobfiles.py``).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

_TESTS = Path(__file__).resolve().parent
for _p in (_TESTS / "validation", _TESTS):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))
os.environ.setdefault("PYTHONSAFEPATH", "1")

from jobfiles import SMALL_JOB, write_job  # noqa: E402  (tests/, just put on the path)

#: the test tiers: one folder and one marker each (registered in pyproject.toml)
TIERS = ("unit", "physics", "mpi", "faults", "validation")


def pytest_collection_modifyitems(config, items):
    for item in items:
        tier = Path(str(item.fspath)).resolve().relative_to(_TESTS).parts[0]
        if tier in TIERS:
            item.add_marker(getattr(pytest.mark, tier))


@pytest.fixture
def job_file(tmp_path):
    """``job_file(name="job.toml", base=SMALL_JOB, extra="", **fields) -> Path``: write a TOML
    job into ``tmp_path``: ``base`` updated by ``fields`` (a value None drops the key), its
    ``output`` ``tmp_path/"run"`` unless given, then the raw text ``extra`` (for bad TOML)."""
    def make(name: str = "job.toml", base: dict | None = None, extra: str = "", **fields) -> Path:
        spec = {**(SMALL_JOB if base is None else base), "output": tmp_path / "run", **fields}
        return write_job(tmp_path / name, spec, extra)

    return make
