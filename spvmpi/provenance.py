"""Provenance of a result: the host, the MPI world and the library versions that made it.

:func:`provenance` is cheap and has no side effects: versions come from the installed package
metadata (Numba is not imported, so no JIT starts), and MPI is asked only when ``mpi4py.MPI``
is already imported and initialised (this function never initialises MPI).
"""
from __future__ import annotations

import platform
import socket
import sys
from importlib.metadata import PackageNotFoundError, version

__all__ = ["provenance", "LIBRARIES"]

#: distributions whose versions are recorded (package-metadata names)
LIBRARIES = ("spvmpi", "numpy", "scipy", "numba", "h5py", "mpi4py")


def _version(dist: str) -> str | None:
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def _mpi() -> dict[str, object]:
    """MPI world size and library (first line of MPI_Get_library_version), when mpi4py's MPI
    module is imported and initialised; size 1 and library None otherwise."""
    mpi = sys.modules.get("mpi4py.MPI")
    try:
        if mpi is not None and mpi.Is_initialized() and not mpi.Is_finalized():
            lib = mpi.Get_library_version().strip().splitlines()
            return {"mpi_size": int(mpi.COMM_WORLD.Get_size()), "mpi_library": lib[0] if lib else None}
    except Exception:  # noqa: BLE001  (a broken MPI must not stop a task file being written)
        pass
    return {"mpi_size": 1, "mpi_library": None}


def provenance() -> dict[str, object]:
    """{"host", "platform", "python_version", "<lib>_version" for :data:`LIBRARIES` (None when
    not installed), "mpi_size", "mpi_library"}: plain str/int/None values, ready to be stored
    as task-file attributes."""
    out: dict[str, object] = {"host": socket.gethostname(), "platform": platform.platform(),
                              "python_version": platform.python_version()}
    for lib in LIBRARIES:
        out[f"{lib}_version"] = _version(lib)
    out.update(_mpi())
    return out
