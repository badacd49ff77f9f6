#!/bin/bash
# One node, one MPI rank per core. Submit from the repository root:
#   sbatch jobs/slurm/one_node.sbatch jobs/demo.toml
# Resubmit the same command after a time-out: the run resumes from its checkpoints.
#SBATCH --job-name=spvmpi
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=32          # ranks = cores of the node
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --signal=USR1@300             # 5 min before the limit every rank checkpoints and exits
#SBATCH --output=spvmpi-%j.out
set -uo pipefail
JOB=${1:?usage: sbatch one_node.sbatch jobs/<job>.toml}

# one thread per rank (set before Python starts; the engine's kernels are serial)
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
# node-local JIT cache: rank 0 compiles first, the others then load it (see docs/RUNNER.md)
export NUMBA_CACHE_DIR=${TMPDIR:-/tmp}/spvmpi-numba-$USER
# h5py wheels and network file systems: no HDF5 file locking (one writer per file anyway)
export HDF5_USE_FILE_LOCKING=FALSE

# srun must start the ranks with the PMI of the MPI that mpi4py uses (pmi2 or pmix); the runner
# stops with "error: SLURM_NTASKS: ..." if they come up as singletons.
srun --mpi=${SPVMPI_SRUN_MPI:-pmi2} --cpu-bind=cores spvmpi run "$JOB"
# Without srun/PMI support (e.g. the mpich wheel), use its own launcher instead:
#   mpirun -n "$SLURM_NTASKS" spvmpi run "$JOB"
# and add B: to the signal line (#SBATCH --signal=B:USR1@300) with a forwarding trap:
#   mpirun -n "$SLURM_NTASKS" spvmpi run "$JOB" & trap 'kill -USR1 $!' USR1; wait; wait
rc=$?
# 0 done; 1 some task failed (see summary.csv); 2 bad job or folder in use (nothing written);
# 3 run folder not writable, e.g. disk full (fix, then resubmit); 128+signal interrupted: resubmit
exit $rc
