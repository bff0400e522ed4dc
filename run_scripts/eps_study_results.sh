#!/usr/bin/env bash
# The eps study's results for docs/results/ from the runs of run_scripts/eps_study.sh (README, "The eps study"):
# each finished or stopped run's small files (forces, gauges, diagnostics, run.json; never particle files), the
# figures and the table; a run whose folder is gone counts by the files already under RESULTS_DIR.
# Usage: bash run_scripts/eps_study_results.sh [RUNS_DIR] [RESULTS_DIR]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
runs="${1:-$root/runs/eps_study}"
results="${2:-$root/docs/results}"
python="$root/.venv/bin/python"
study="$root/postprocessing/eps_study.py"
# run.json records the case file and checkpoint as the runs were given them (absolute, inside this checkout):
# the copies under docs/results name them relative to the checkout, so no path there points outside a clone
root_pattern="$(printf '%s/' "$root" | sed 's/[][\.*^$|]/\\&/g')"
relative() { sed -i "s|$root_pattern||g" "$1"; }
mkdir -p "$results"
present=()
for dir in "$runs"/*/; do
    name="$(basename "$dir")"
    [ -f "$dir/forces.csv" ] || continue
    mkdir -p "$results/$name"
    cp "$dir"/{forces.csv,gauges.csv,diagnostics.csv,run.json} "$results/$name/"
    relative "$results/$name/run.json"
    present+=("$name")
done
# runs whose folders are gone (an earlier session's) count by their small files already under docs/results; the
# measures that need particle files (the disorder) come from the measures.json written when the folders were there
for dir in "$results"/I*_*mm*/; do  # the study's runs (I_5mm, II_2.5mm, ...), not the schemes' suction_* runs
    name="$(basename "$dir")"
    [ -f "$dir/forces.csv" ] && [ ! -f "$runs/$name/forces.csv" ] && present+=("$name")
done
mapfile -t present < <(printf '%s\n' "${present[@]}" | sort)
has() { [[ " ${present[*]} " == *" $1 "* ]]; }
folder() { if [ -f "$runs/$1/forces.csv" ]; then echo "$runs/$1"; else echo "$results/$1"; fi; }
recorded=(--recorded "$results/measures.json")
for dx in 5mm 2.5mm; do  # the paper's Figs. 5-7, 9 and 10: the three conditions side by side at one spacing
    conditions=()
    for c in "I_$dx" "II_$dx" "III_$dx"; do has "$c" && conditions+=("$(folder "$c")"); done
    [ ${#conditions[@]} -gt 0 ] || continue
    "$python" "$study" forces "${conditions[@]}" --out "$results/conditions_$dx"
    # the snapshots need every condition's particle files: without them the figure stays as it was drawn
    if [ ${#conditions[@]} -eq 3 ] && [ "$(ls -d "$runs"/{I,II,III}_"$dx"/particles 2>/dev/null | wc -l)" -eq 3 ]; then
        "$python" "$study" snapshots "${conditions[@]}" --time 1.6 --vmax 3.0 --out "$results/conditions_${dx}_t1.6.png"
    fi
done
literal=(); scaled=()
for r in I_10mm_literal I_5mm_literal I_2.5mm; do has "$r" && literal+=("$(folder "$r")"); done
for r in I_10mm I_5mm I_2.5mm; do has "$r" && scaled+=("$(folder "$r")"); done
# without I_10mm, the main job stands in for it: the same scaled smoothing at 10 mm, with an adaptive dt
if ! has I_10mm && [ -f "$root/runs/girder_coarse/forces.csv" ]; then
    mkdir -p "$results/girder_coarse"
    cp "$root/runs/girder_coarse"/{forces.csv,gauges.csv,diagnostics.csv,run.json} "$results/girder_coarse/"
    relative "$results/girder_coarse/run.json"
fi
if ! has I_10mm && [ -f "$results/girder_coarse/forces.csv" ]; then
    scaled=("$(folder girder_coarse)" "${scaled[@]}")
fi
if [ ${#literal[@]} -gt 0 ] && [ ${#scaled[@]} -gt 0 ]; then
    "$python" "$study" convergence --literal "${literal[@]}" --scaled "${scaled[@]}" --out "$results/convergence_condition_I.png"
fi
for dx in 5mm 10mm 2.5mm; do
    # the whole twins (from t = 0, the start moved by round-off, or the same run with sessions 23's and 24's codes,
    # which sum the same pairs in another order; session 5's 2.5 mm run had the two passes before the one walk, so
    # it stays out) and all twins, the ones continued from 1.15 s too
    whole=(); spread=()
    for r in "I_$dx" "I_${dx}_jitter1" "I_${dx}_jitter2" "I_${dx}_session23" "I_${dx}_session24"; do
        has "$r" && whole+=("$(folder "$r")")
    done
    spread=("${whole[@]}")
    for r in "I_${dx}_twin37" "I_${dx}_twin53"; do has "$r" && spread+=("$(folder "$r")"); done
    if [ ${#spread[@]} -gt 1 ]; then
        "$python" "$study" forces "${spread[@]}" --out "$results/spread_I_$dx"
        "$python" "$study" spread "${spread[@]}" "${recorded[@]}" | tee "$results/spread_I_$dx.md"
    fi
    if [ ${#whole[@]} -gt 1 ]; then
        "$python" "$study" spread "${whole[@]}" "${recorded[@]}" | tee "$results/spread_I_${dx}_whole_twin.md"
    fi
done
all=(); for name in "${present[@]}"; do all+=("$(folder "$name")"); done
[ -d "$results/girder_coarse" ] && all+=("$(folder girder_coarse)")
"$python" "$study" table "${all[@]}" --markdown --json "$results/measures.json" "${recorded[@]}" | tee "$results/measures.md"
