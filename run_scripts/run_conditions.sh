#!/usr/bin/env bash
# The paper's conditions I-III (Table 1) one after another under mpirun: bash run_conditions.sh [RANKS] [extra parsph options]
# At 2.5 mm spacing and dt = 1e-5 s each is about 3e5 steps of ~1e5 particles: a cluster job (see README).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ranks="${1:-2}"
bash "$root/run_scripts/setup_env.sh"
cores=$(( $(nproc) / ranks > 0 ? $(nproc) / ranks : 1 ))  # each rank pinned to its share of the cores
for condition in I II III; do
    "$root/.venv/bin/mpiexec" -bind-to "core:$cores" -n "$ranks" "$root/.venv/bin/parsph" run \
        "$root/run_scripts/girder_condition_$condition.toml" \
        --out "$root/runs/girder_condition_$condition" --quiet "${@:2}"
done
