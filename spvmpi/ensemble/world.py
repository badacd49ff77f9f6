"""The MPI edge of the runner: which world to run on, rank-0 decisions, staged JIT warm-up."""
from __future__ import annotations

import os
import time
from typing import Any, Callable

from spvmpi.ensemble.jobspec import JobSpecError

__all__ = ["world", "bcast_from_root", "wait_sleeping", "staged_warmup", "launched_by_mpi", "MAX_NAP_S"]

#: longest sleep of a rank waiting for the others (s): the bound on the latency it adds
MAX_NAP_S = 0.2

#: environment variables that a process manager (mpiexec/mpirun/srun) sets on its ranks
_LAUNCHER_VARS = ("PMI_RANK", "PMI_SIZE", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS",
                  "HYDI_CONTROL_FD", "PMI_FD")


def launched_by_mpi() -> bool:
    """True when a process manager started this process (one of its variables is set)."""
    return any(v in os.environ for v in _LAUNCHER_VARS)


def world(comm, use_mpi: bool):
    """``comm`` if given; else MPI.COMM_WORLD when mpi4py works; else None (serial).

    Under a launcher a failing mpi4py is an error, not a serial run: every rank would otherwise
    run the whole job alone into the same folder.
    """
    if comm is not None:
        return comm
    if not use_mpi or os.environ.get("SPVMPI_NO_MPI"):
        return None
    try:
        from mpi4py import MPI
    except Exception as err:  # noqa: BLE001 - no MPI: run serially, unless a launcher started us
        if launched_by_mpi():
            raise JobSpecError("mpi", f"started by an MPI launcher but mpi4py cannot start MPI "
                               f"({type(err).__name__}: {err}); fix the MPI install or use --no-mpi") from None
        return None
    return MPI.COMM_WORLD


def wait_sleeping(req, tick: Callable[[], None] | None = None, max_nap: float = MAX_NAP_S) -> None:
    """Wait for a non-blocking MPI request (``Ibarrier``) sleeping with a doubling nap from 5 ms
    up to ``max_nap``, calling ``tick()`` between naps: a waiting rank uses next to no CPU,
    where a blocking MPI call polls at 100 % of a core, and its Python signal handlers run."""
    nap = 0.005
    while not req.Test():
        if tick is not None:
            tick()
        time.sleep(nap)
        nap = min(2 * nap, max_nap)


def bcast_from_root(comm, fn: Callable[[], Any]) -> Any:
    """Run ``fn`` on rank 0 and broadcast the result; a JobSpecError is re-raised on every rank.
    The other ranks wait for it sleeping (:func:`wait_sleeping`), not spinning."""
    res: Any = None
    if comm is None or comm.Get_rank() == 0:
        try:
            res = ("ok", fn())
        except JobSpecError as err:
            res = ("err", (err.field, err.message))
    if comm is not None and comm.Get_size() > 1:
        wait_sleeping(comm.Ibarrier())
        res = comm.bcast(res, root=0)
    if res[0] == "err":
        raise JobSpecError(*res[1])
    return res[1]


def staged_warmup(comm, schemes: tuple[str, ...]) -> float:
    """Compile the engine on rank 0, then on the first rank of every node, then on the rest
    (which load Numba's cache): never two ranks of a node compiling at once. Seconds spent."""
    from spvmpi.ensemble import simulate

    if comm is None or comm.Get_size() == 1:
        return simulate.warmup(schemes)
    from mpi4py import MPI

    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    rank, local = comm.Get_rank(), node.Get_rank()
    spent = 0.0
    for stage in (rank == 0, rank != 0 and local == 0, rank != 0 and local != 0):
        if stage:
            spent = simulate.warmup(schemes)
        comm.Barrier()
    node.Free()
    return spent
