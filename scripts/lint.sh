#!/usr/bin/env bash
# Static checks: `make lint` (ruff, rules in ruff.toml) and `make typecheck` (mypy, settings in mypy.ini).
#   scripts/lint.sh ruff [ARGS...]   ruff check src tests scripts (ARGS e.g. --fix, --statistics)
#   scripts/lint.sh mypy [ARGS...]   mypy over every package directory src/<pkg>/<pkg>
#   scripts/lint.sh                  both; the exit status is non-zero if either found something
set -uo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/ruff ] && [ -x .venv/bin/mypy ] || { echo "lint: .venv lacks ruff/mypy; run make setup" >&2; exit 2; }
mkdir -p out/.cache

run_ruff() {
  echo "[lint] ruff check src tests scripts"
  .venv/bin/ruff check src tests scripts "$@"
}

run_mypy() {
  local pkgs=() d
  for d in src/*/hand_*/__init__.py; do pkgs+=("$(dirname "$d")"); done
  echo "[typecheck] mypy ${pkgs[*]}"
  .venv/bin/mypy --config-file mypy.ini "$@" "${pkgs[@]}"
}

what=${1:-all}
[ $# -gt 0 ] && shift
case "$what" in
  ruff) run_ruff "$@" ;;
  mypy) run_mypy "$@" ;;
  all) rc=0; run_ruff || rc=1; run_mypy || rc=1; exit $rc ;;
  *) echo "usage: scripts/lint.sh [ruff|mypy|all] [ARGS...]" >&2; exit 2 ;;
esac
