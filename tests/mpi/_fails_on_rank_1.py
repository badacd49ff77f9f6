"""Run only by ``test_failure_on_one_rank_aborts_all`` under mpiexec: rank 1 fails while rank 0
waits in a barrier, which without the abort hook of tests/mpi/conftest.py would hang for ever."""
from mpi4py import MPI


def test_rank_1_fails_rank_0_waits():
    comm = MPI.COMM_WORLD
    if comm.Get_rank() == 1:
        assert False, "deliberate failure on rank 1"
    comm.Barrier()
