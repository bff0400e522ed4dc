#!/usr/bin/env bash
# The main job: set up .venv if needed, run the coarse girder case on 2 ranks, post-process it.
# Outputs land in runs/girder_coarse/ (README, "Two commands"): forces, particle files, ParaView series,
# and from post-processing the force plot, flow snapshots, the animation and report.md / report.html.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/run_scripts/setup_env.sh"
cd "$root"
case_file="${1:-run_scripts/girder_coarse.toml}"
name="$(basename "$case_file" .toml)"
ranks="${PARSPH_RANKS:-2}"
# each rank pinned to its share of the cores (parsph gives it that many Numba threads): steadier steps
cores=$(( $(nproc) / ranks > 0 ? $(nproc) / ranks : 1 ))
"$root/.venv/bin/mpiexec" -bind-to "core:$cores" -n "$ranks" \
    "$root/.venv/bin/parsph" run "$case_file" --out "runs/$name" "${@:2}"
"$root/.venv/bin/python" postprocessing/report.py "runs/$name" --animation
