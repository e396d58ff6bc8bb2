#!/usr/bin/env bash
# The whole suite (unit, oracle, node and replay layers) with loopback DDS and a domain of its own. `make test`
# runs set-up, `make lint` and `make typecheck` first; arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/env.sh
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
exec .venv/bin/python -m pytest -q -p no:cacheprovider tests "$@"
