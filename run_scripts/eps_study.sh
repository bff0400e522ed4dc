#!/usr/bin/env bash
# The eps study of issue 13, one run after another on 2 ranks (README, "The eps study"):
#   bash run_scripts/eps_study.sh [NAME ...]        (no NAME: every run below, in this order)
# Runs land in runs/eps_study/NAME with a checkpoint every 10 minutes; a run whose run.json says "completed"
# is skipped, and one with checkpoints is continued from its newest by `parsph restart`.
# Spacings: 5 mm at dt = 2e-5 s and 10 mm at dt = 4e-5 s keep the paper's dt / (h / c0) (Table 1); "scaled"
# keeps its eps h^2 / dt; "literal" runs the paper's eps and dt = 1e-5 s at the coarser spacing as printed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/run_scripts/setup_env.sh"
ranks="${PARSPH_RANKS:-2}"
cores=$(( $(nproc) / ranks > 0 ? $(nproc) / ranks : 1 ))
out="$root/runs/eps_study"
common=(--set output.checkpoint_minutes=10 --set output.particles_interval=0.1 --set output.vtk=false --quiet)

options() {  # NAME -> case file and overrides
    case "$1" in
        I_5mm|II_5mm|III_5mm) echo "girder_condition_${1%_5mm}.toml sph.spacing=0.005 time.dt=2e-5 sph.xsph_rule=\"scaled\"" ;;
        # the spread: the same run with the water's start moved by 1e-9 of a spacing (two seeds), to 2.45 s (the
        # second after impact; jitter1 was run to 2.0 s)
        I_5mm_jitter1|I_5mm_jitter2) echo "girder_condition_I.toml sph.spacing=0.005 time.dt=2e-5 sph.xsph_rule=\"scaled\" sph.initial_jitter=1e-9 sph.jitter_seed=${1#I_5mm_jitter} time.end_time=2.45" ;;
        I_10mm_jitter1|I_10mm_jitter2) echo "girder_condition_I.toml sph.spacing=0.01 time.dt=4e-5 sph.xsph_rule=\"scaled\" sph.initial_jitter=1e-9 sph.jitter_seed=${1#I_10mm_jitter}" ;;
        I_2.5mm|II_2.5mm|III_2.5mm) echo "girder_condition_${1%_2.5mm}.toml" ;;
        I_10mm) echo "girder_condition_I.toml sph.spacing=0.01 time.dt=4e-5 sph.xsph_rule=\"scaled\"" ;;
        # the paper's eps and dt taken literally at a coarser spacing, to 1.8 s (10 mm) and 2.5 s (5 mm)
        I_10mm_literal) echo "girder_condition_I.toml sph.spacing=0.01 time.end_time=1.8" ;;
        I_5mm_literal) echo "girder_condition_I.toml sph.spacing=0.005 time.end_time=2.5" ;;
        # the spread, cheaper: condition I at 5 mm continued from its checkpoint before impact (t = 1.15 s) with
        # the slabs re-cut at another rhythm, so the sums run in another order: twins that part by round-off
        I_5mm_twin37|I_5mm_twin53) echo "twin parallel.rebalance_interval=${1#I_5mm_twin} time.end_time=2.4" ;;
        *) echo "unknown run $1" >&2; return 1 ;;
    esac
}

runs=("$@")
[ ${#runs[@]} -gt 0 ] || runs=(I_5mm II_5mm III_5mm I_5mm_twin37 I_10mm_literal I_5mm_twin53 I_10mm
                                  I_5mm_jitter1 I_5mm_jitter2 I_5mm_literal I_2.5mm)
for name in "${runs[@]}"; do
    read -r case_file overrides <<<"$(options "$name")"
    sets=()
    for o in $overrides; do sets+=(--set "$o"); done
    dir="$out/$name"
    launch=("$root/.venv/bin/mpiexec" -bind-to "core:$cores" -n "$ranks" "$root/.venv/bin/parsph")
    if [ -f "$dir/run.json" ] && grep -q '"status": "completed"' "$dir/run.json"; then
        echo "[eps_study] $name: completed, skipped"; continue
    fi
    newest="$(ls "$dir"/checkpoints/checkpoint_*.h5 2>/dev/null | sort | tail -1 || true)"
    if [ "$case_file" = twin ] && [ -z "$newest" ]; then
        base="$out/I_5mm"
        newest="$(ls "$base"/checkpoints/checkpoint_*.h5 | sort | head -1)"
        mkdir -p "$dir"
        cp "$base"/{forces,gauges,diagnostics}.csv "$dir/"  # the restart keeps their rows up to its start
    fi
    echo "[eps_study] $name: $(date +%T) ${newest:+restart from $newest}"
    if [ -n "$newest" ]; then
        "${launch[@]}" restart "$newest" --out "$dir" --set output.checkpoint_minutes=10 "${sets[@]}" --quiet \
            || echo "[eps_study] $name failed"
    else
        "${launch[@]}" run "$root/run_scripts/$case_file" --out "$dir" "${sets[@]}" "${common[@]}" || echo "[eps_study] $name failed"
    fi
done
echo "[eps_study] done $(date +%T)"
