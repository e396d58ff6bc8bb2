#!/usr/bin/env bash
# `make unit`: the fast layer only -- no DDS, no whole-graph replays, nothing slow (pytest.ini's markers); under a
# minute on 2 cores. Extra arguments go to pytest (e.g. tests/hand_carver, -k sync).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
start=$(date +%s)
rc=0
.venv/bin/python -m pytest -q -p no:cacheprovider -m "not node and not replay and not slow" "${@:-tests}" || rc=$?
echo "[unit] $(( $(date +%s) - start )) s"
exit $rc
