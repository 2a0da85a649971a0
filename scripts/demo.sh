#!/usr/bin/env bash
# Set up (if needed) and run the demo: a whole simulated handover, live in Meshcat,
# leaving a static HTML replay (out/demo/replay.html), a summary picture
# (out/demo/summary.png) and the result (out/demo/result.json). Extra arguments
# go to `simulate` (e.g. --command "Give me the mug, I'll hold the handle" --target mug).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
VENV="${HANDOVER_VENV:-.venv}"
exec "$VENV/bin/handover-drake" simulate --meshcat --record out/demo/replay.html --out out/demo "$@"
