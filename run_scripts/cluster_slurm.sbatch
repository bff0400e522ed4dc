#!/bin/bash
# Slurm batch example: one of the paper's conditions on 2 nodes x 32 ranks, one Numba thread per rank.
# Submit from the checkout after `bash run_scripts/setup_env.sh` (or point PARSPH_VENV at an existing venv):
#   sbatch run_scripts/cluster_slurm.sbatch run_scripts/girder_condition_I.toml
# Slurm sends SIGTERM 5 minutes before the time limit (--signal); parsph then writes a checkpoint and stops.
# Continue the run by submitting the checkpoint instead of the case file:
#   sbatch run_scripts/cluster_slurm.sbatch runs/girder_condition_I-JOBID/checkpoints/checkpoint_000123456.h5
#SBATCH --job-name=parsph
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=32
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
#SBATCH --output=parsph-%j.out
#SBATCH --signal=TERM@300
set -euo pipefail
venv="${PARSPH_VENV:-$SLURM_SUBMIT_DIR/.venv}"
case_file="${1:-run_scripts/girder_condition_I.toml}"
export NUMBA_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"   # ranks x threads = cores
# srun starts the ranks; with MPICH built for Slurm (PMI), `mpiexec -n $SLURM_NTASKS` works the same
if [[ "$case_file" == *.h5 ]]; then
    srun "$venv/bin/parsph" restart "$case_file" --quiet
else
    srun "$venv/bin/parsph" run "$case_file" --out "runs/$(basename "$case_file" .toml)-$SLURM_JOB_ID" --quiet \
        --set output.checkpoint_minutes=60
fi
