#!/usr/bin/env bash
# mpirun example: a case on N ranks with T Numba threads each (ranks x threads = the cores you have).
#   bash run_scripts/mpirun_example.sh CASE.toml [RANKS] [THREADS]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case_file="${1:?usage: mpirun_example.sh CASE.toml [RANKS] [THREADS]}"
ranks="${2:-2}"
threads="${3:-1}"
bash "$root/run_scripts/setup_env.sh"
# each rank pinned to as many cores as it has threads (MPICH's hydra syntax)
"$root/.venv/bin/mpiexec" -bind-to "core:$threads" -n "$ranks" \
    "$root/.venv/bin/parsph" run "$case_file" --threads "$threads" --out "$root/runs/$(basename "$case_file" .toml)"
