#!/usr/bin/env bash
# The whole test suite (unit, physics validation, and the two-rank MPI tests), after setting up .venv.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/run_scripts/setup_env.sh"
cd "$root"
exec "$root/.venv/bin/python" -m pytest -ra "$@"
