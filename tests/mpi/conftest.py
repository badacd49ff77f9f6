"""Under ``mpiexec -n K python -m pytest tests/mpi/test_inprocess_mpi.py`` (HOOMD-blue's habit:
the same tests serially and on several ranks), a failing test aborts every rank at once, with
the failure printed, instead of leaving the other ranks waiting in a collective for ever."""
from __future__ import annotations

import sys


def _world():
    mpi = sys.modules.get("mpi4py.MPI")
    if mpi is None or not mpi.Is_initialized() or mpi.Is_finalized():
        return None
    return mpi.COMM_WORLD


def pytest_runtest_logreport(report):
    comm = _world()
    if report.failed and comm is not None and comm.Get_size() > 1:
        sys.stderr.write(f"\nrank {comm.Get_rank()}: {report.nodeid} failed, aborting all ranks:\n"
                         f"{report.longreprtext}\n")
        sys.stderr.flush()
        comm.Abort(1)
