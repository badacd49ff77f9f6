#!/bin/bash
# Several nodes, one MPI rank per core; the runner's dynamic queue spans all of them.
#   sbatch --nodes=8 jobs/slurm/many_nodes.sbatch jobs/<job>.toml
# Resubmit the same command after a time-out: the run resumes from its checkpoints
# (or chain: sbatch --dependency=afterany:<jobid> ...).
#SBATCH --job-name=spvmpi
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=32
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
#SBATCH --signal=USR1@600             # 10 min before the limit: checkpoint and exit cleanly
#SBATCH --output=spvmpi-%j.out
set -uo pipefail
JOB=${1:?usage: sbatch many_nodes.sbatch jobs/<job>.toml}

export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
# node-local cache: the first rank of each node compiles (after rank 0), then the rest load it
export NUMBA_CACHE_DIR=${TMPDIR:-/tmp}/spvmpi-numba-$USER
export HDF5_USE_FILE_LOCKING=FALSE    # task files live on the shared file system

spvmpi run --dry-run "$JOB"            # task count and core-hour estimate in the log
srun --mpi=${SPVMPI_SRUN_MPI:-pmi2} --cpu-bind=cores spvmpi run "$JOB"
rc=$?
spvmpi status "$(python -c 'import sys, tomllib; print(tomllib.load(open(sys.argv[1], "rb"))["output"])' "$JOB")" | head -5
if [ "$rc" -ge 128 ]; then echo "interrupted: resubmit to resume"; fi
if [ "$rc" -eq 3 ]; then echo "run folder not writable (disk full?): fix, then resubmit to resume"; fi
exit $rc
