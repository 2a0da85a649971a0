#!/usr/bin/env bash
# Set up (if needed) and run the test suite against the installed package.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
VENV="${HANDOVER_VENV:-.venv}"
# Run pytest from the tests folder's parent without putting the source tree on
# sys.path, so the tests exercise the installed package (models as package data).
# Optional backends that set-up installs must run here, not skip (tests/test_contact_graspnet.py).
export HANDOVER_REQUIRE_OPTIONAL=1
exec "$VENV/bin/python" -P -m pytest -q -p no:cacheprovider "$@" tests
