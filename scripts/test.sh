#!/usr/bin/env bash
# Lint, type-check and test the stack in the repo's .venv (created or updated first by setup.sh, which
# is cheap when nothing changed).
#
# usage: scripts/test.sh [PYTEST_ARGS...]     e.g. scripts/test.sh -k packaging -x
# environment:
#   UUV_SKIP_LINT=1      skip ruff and mypy (for quick local iterations; CI never sets it)
#   UUV_ROS_DOMAIN_ID=N  use this ROS_DOMAIN_ID instead of one derived from the PID
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

say() { printf 'test.sh: %s\n' "$*"; }

bash "$ROOT/scripts/setup.sh"
PY="$ROOT/.venv/bin/python"

# The algorithm cores: mypy strict (see [tool.mypy] in pyproject.toml).
CORES=(uuv_common uuv_plant uuv_observer uuv_controller uuv_reference)

if [[ "${UUV_SKIP_LINT:-0}" != "1" ]]; then
    say "ruff check"
    "$PY" -m ruff check . || { say "ruff check failed"; exit 1; }
    mypy_args=()
    for p in "${CORES[@]}"; do mypy_args+=(-p "$p"); done
    say "mypy ${mypy_args[*]}"
    "$PY" -m mypy "${mypy_args[@]}" || { say "mypy failed"; exit 1; }
else
    say "UUV_SKIP_LINT=1: skipping ruff and mypy"
fi

# Keep ROS 2 traffic on this machine and away from other runs: Fast DDS maps each domain to its own
# ports, and domains 1..100 are well inside the valid range (0 is everybody's default).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${UUV_ROS_DOMAIN_ID:-$(( $$ % 100 + 1 ))}"
unset ROS_STATIC_PEERS ROS_LOCALHOST_ONLY
say "pytest $* (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE)"

set +e
"$PY" -m pytest "$@"
rc=$?
set -e
if [[ $rc -eq 5 ]]; then
    say "error: pytest collected no tests (exit 5); a test run that runs nothing is a failure"
    exit 1
fi
exit $rc
