#!/usr/bin/env bash
# Set up (if needed) and run the demo: the station in Meshcat, with a static
# HTML replay left in out/replay.html. Extra arguments go to `simulate`.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
VENV="${HANDOVER_VENV:-.venv}"
exec "$VENV/bin/handover-drake" simulate --meshcat --duration 10 --record out/replay.html "$@"
