"""The runner on MPI.COMM_WORLD in this process: run serially by the plain test suite, and on two
ranks by ``test_suite_under_mpiexec`` (``mpiexec -n 2 python -m pytest`` on this file)."""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from spvmpi.ensemble import jobspec, runner, taskfile

MPI = pytest.importorskip("mpi4py.MPI")
ROOT = Path(__file__).resolve().parents[2]
MPIEXEC = Path(sys.executable).parent / "mpiexec"
UNDER_MPIEXEC = "SPVMPI_TEST_UNDER_MPIEXEC"


@pytest.fixture
def shared_dir():
    """One temporary folder for all ranks (made by rank 0, broadcast), removed at the end."""
    comm = MPI.COMM_WORLD
    d = tempfile.mkdtemp(prefix="spvmpi_mpi_") if comm.Get_rank() == 0 else None
    d = Path(comm.bcast(d, root=0))
    yield d
    comm.Barrier()
    if comm.Get_rank() == 0:
        import shutil

        shutil.rmtree(d, ignore_errors=True)


def _spec(out: Path) -> jobspec.JobSpec:
    return jobspec.parse({"n_cells": [16, 25], "p0": [3.7, 3.9], "J": [0.0, 1.0], "seed": 11,
                          "equilibration_steps": 10, "production_steps": 60, "segment_steps": 25,
                          "series_every": 5, "observables": ["phi", "q", "msd"],
                          "frames": {"every": 20}, "output": str(out)})


def test_world_run_equals_one_rank_run(shared_dir):
    comm = MPI.COMM_WORLD
    res = runner.run_job(_spec(shared_dir / "world"), comm=comm, progress=False, install_signals=False)
    assert res["status"] == "complete" and res["ranks"] == comm.Get_size()
    if comm.Get_rank() == 0:
        alone = runner.run_job(_spec(shared_dir / "self"), comm=MPI.COMM_SELF, progress=False,
                               install_signals=False)
        assert alone["status"] == "complete"
        a, b = taskfile.task_files(shared_dir / "world"), taskfile.task_files(shared_dir / "self")
        assert [p.name for p in a] == [p.name for p in b] and len(a) == 8
        for pa, pb in zip(a, b):
            da, db = taskfile.read_task(pa), taskfile.read_task(pb)
            for g in taskfile.GROUPS:
                assert all(np.array_equal(da[g][k], db[g][k]) for k in da[g])
    comm.Barrier()


def test_bad_job_is_refused_on_every_rank(shared_dir):
    with pytest.raises(jobspec.JobSpecError, match="limits|n_cells"):
        runner.run_job(_bad(shared_dir), comm=MPI.COMM_WORLD, progress=False, install_signals=False)
    assert not (shared_dir / "bad").exists()


def _bad(d: Path) -> Path:
    """A job file with N = 9 (rank 0 reads it; the error reaches every rank)."""
    p = d / "bad.toml"
    if MPI.COMM_WORLD.Get_rank() == 0:
        p.write_text(f'output = "{d / "bad"}"\nn_cells = [9]\np0 = 3.8\nJ = 0.0\nseed = 1\n'
                     'production_steps = 5\n')
    MPI.COMM_WORLD.Barrier()
    return p


def needs_launch(test):
    """Tests that start ``mpiexec -n 2 python -m pytest`` themselves (not from inside it)."""
    for mark in (pytest.mark.mpi,
                 pytest.mark.skipif(os.environ.get(UNDER_MPIEXEC) == "1", reason="already under mpiexec"),
                 pytest.mark.skipif(not MPIEXEC.exists(), reason=f"no mpiexec next to {sys.executable}")):
        test = mark(test)
    return test


def _pytest_on_two_ranks(path: Path, timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, **{UNDER_MPIEXEC: "1"})
    env = {k: v for k, v in env.items() if not k.startswith(("SLURM_", "PMI_", "OMPI_"))}
    return subprocess.run([str(MPIEXEC), "-n", "2", sys.executable, "-m", "pytest", "-q", "-x",
                           "-p", "no:cacheprovider", str(path)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


@needs_launch
def test_suite_under_mpiexec():
    p = _pytest_on_two_ranks(Path(__file__), 300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "passed" in p.stdout


@needs_launch
def test_failure_on_one_rank_aborts_all():
    p = _pytest_on_two_ranks(Path(__file__).with_name("_fails_on_rank_1.py"), 60)  # hangs without the hook
    assert p.returncode != 0 and "aborting all ranks" in p.stderr and "deliberate failure" in p.stderr

