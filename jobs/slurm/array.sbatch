#!/bin/bash
# A Slurm job array of N serial runs filling one run folder: array task i runs share i of N of
# the job's tasks (`spvmpi run --shard i/N`). The folder ends up identical, task file for task
# file, to one `mpirun` run of the whole job. Submit from the repository root:
#   sbatch --array=0-7 jobs/slurm/array.sbatch jobs/demo.toml
# (the share count N is the array's size, SLURM_ARRAY_TASK_COUNT). Resubmit the same command
# after a time-out: each shard resumes from its checkpoints. Every shard writes the whole job's
# summary.json/csv when it ends, so the last shard to finish leaves the complete summary;
# `spvmpi status RUN_DIR` is current at any time.
#SBATCH --job-name=spvmpi-array
#SBATCH --ntasks=1                    # one serial run per array task (or a few MPI ranks: see below)
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --signal=USR1@300             # 5 min before the limit the shard checkpoints and exits
#SBATCH --output=spvmpi-%A_%a.out
set -uo pipefail
JOB=${1:?usage: sbatch --array=0-<N-1> array.sbatch jobs/<job>.toml}
: "${SLURM_ARRAY_TASK_ID:?submit with sbatch --array=0-<N-1>}"
N=${SLURM_ARRAY_TASK_COUNT:?this Slurm sets no SLURM_ARRAY_TASK_COUNT: pass --array=0-<N-1> and set N here}

export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
# a JIT cache per node: the first shard on a node compiles, the others load it
export NUMBA_CACHE_DIR=${TMPDIR:-/tmp}/spvmpi-numba-$USER
export HDF5_USE_FILE_LOCKING=FALSE

spvmpi run "$JOB" --shard "$SLURM_ARRAY_TASK_ID/$N" --no-mpi --quiet
# Small MPI runs per shard instead: --ntasks=4 above and
#   srun --mpi=${SPVMPI_SRUN_MPI:-pmi2} spvmpi run "$JOB" --shard "$SLURM_ARRAY_TASK_ID/$N"
rc=$?
# 0 this shard done; 1 some of its tasks failed; 2 bad job, or this shard already running
# (nothing written); 3 run folder not writable (fix, resubmit); 128+signal interrupted: resubmit
exit $rc
