#!/usr/bin/env bash
# Run the benchmarks and write docs/performance.md (and bench/results.json) from a fresh clone:
#   bash bench/run.sh [--repeats N] [--quick] [--no-graph] [--out FILE]
# Each figure is the median of N repeats (default 3), each repeat in its own process. The machine should
# be otherwise idle: the load average is recorded beside the figures.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh" >/dev/null
cd "$ROOT"
exec "$ROOT/.venv/bin/python" -m bench "$@"
