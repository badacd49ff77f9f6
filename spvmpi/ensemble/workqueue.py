"""Work queues of the runner: a local one (serial runs) and one over an MPI one-sided window.

Both hand out indices 0..n-1 of the pending-task list, carry a job-wide stop flag and two
counters (tasks finished, cell-steps integrated). The MPI queue keeps ``int64[4]`` on rank 0 and
is locked once for the run (``Lock_all``): every operation is one atomic plus a flush, which on
one node MPICH does in shared memory without rank 0's help. Across nodes an MPI may need rank 0
to enter MPI now and then: :meth:`WindowQueue.poke` does that.
"""
from __future__ import annotations

import numpy as np

__all__ = ["LocalQueue", "WindowQueue", "make_queue"]


class LocalQueue:
    """Serial run: the same interface as :class:`WindowQueue`."""

    size = 1
    rank = 0

    def __init__(self, n: int):
        self.n, self.next_i, self.stop, self.done, self.cell_steps = n, 0, False, 0, 0

    def take(self) -> int | None:
        i, self.next_i = self.next_i, self.next_i + 1
        return i if i < self.n else None

    def request_stop(self) -> None:
        self.stop = True

    def stop_requested(self) -> bool:
        return self.stop

    def add(self, tasks_done: int, cell_steps: int) -> None:
        self.done += tasks_done
        self.cell_steps += cell_steps

    def counters(self) -> tuple[int, int]:
        return self.done, self.cell_steps

    def poke(self) -> None:
        pass

    def close(self) -> None:
        pass


class WindowQueue:
    """int64[4] on rank 0: next task index, stop flag, tasks finished, cell-steps integrated."""

    NEXT, STOP, DONE, CELLS = range(4)

    def __init__(self, comm, n: int):
        from mpi4py import MPI

        self.MPI, self.comm, self.n = MPI, comm, n
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        self.win = MPI.Win.Allocate(4 * 8 if self.rank == 0 else 0, 8, comm=comm)
        if self.rank == 0:
            np.frombuffer(self.win.tomemory(), dtype=np.int64)[:] = 0  # type: ignore[call-overload]
        comm.Barrier()
        self.win.Lock_all()  # one passive-target epoch for the whole run
        self._one = np.ones(1, np.int64)
        self._res = np.zeros(1, np.int64)
        self._final = (0, 0)

    def _op(self, slot: int, value: int, op) -> int:
        self._one[0] = value
        self.win.Fetch_and_op(self._one, self._res, 0, slot, op)
        self.win.Flush(0)
        return int(self._res[0])

    def take(self) -> int | None:
        i = self._op(self.NEXT, 1, self.MPI.SUM)
        return i if i < self.n else None

    def request_stop(self) -> None:
        self._op(self.STOP, 1, self.MPI.REPLACE)

    def stop_requested(self) -> bool:
        if self.win is None:
            return False
        return self._op(self.STOP, 0, self.MPI.NO_OP) != 0

    def add(self, tasks_done: int, cell_steps: int) -> None:
        if tasks_done:
            self._op(self.DONE, tasks_done, self.MPI.SUM)
        if cell_steps:
            self._op(self.CELLS, cell_steps, self.MPI.SUM)

    def counters(self) -> tuple[int, int]:
        if self.win is None:  # closed: the values read at close()
            return self._final
        return self._op(self.DONE, 0, self.MPI.NO_OP), self._op(self.CELLS, 0, self.MPI.NO_OP)

    def poke(self) -> None:
        """Let MPI progress the other ranks' requests on this rank's window."""
        if self.win is not None:
            self.comm.Iprobe()

    def close(self) -> None:
        """Collective: free the window (after every rank's last access)."""
        self.comm.Barrier()
        self._final = self.counters()
        self.win.Unlock_all()
        self.comm.Barrier()
        self.win.Free()
        self.win = None  # type: ignore[assignment]  # freed: any later use fails loudly


def make_queue(comm, n: int):
    """The MPI queue on a communicator of several ranks, else the local one."""
    return WindowQueue(comm, n) if comm is not None else LocalQueue(n)
