#!/usr/bin/env bash
# Set up (if needed) and run the test suite against the installed package.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
VENV="${HANDOVER_VENV:-.venv}"
# Run pytest from the tests folder's parent without putting the source tree on
# sys.path, so the tests exercise the installed package (models as package data).
exec "$VENV/bin/python" -P -m pytest -q -p no:cacheprovider "$@" tests
