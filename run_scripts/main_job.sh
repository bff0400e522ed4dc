#!/usr/bin/env bash
# The main job: set up .venv if needed, then run the demo case; outputs land in runs/<case name>/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/run_scripts/setup_env.sh"
cd "$root"
case_file="${1:-run_scripts/dam_break_martin_moyce.toml}"
exec "$root/.venv/bin/parsph" run "$case_file" "${@:2}"
