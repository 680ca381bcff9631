#!/usr/bin/env bash
# Benchmarks the MPC-DCBF solver back-ends side by side (make bench): N in {10, 20, 40}, M in {1, 4,
# 8}, every back-end; prints the table and writes bench/results.json. Expects the workspace to be
# built (scripts/setup.sh). Extra arguments go to the benchmark (see: rosrun mecanum_nav bench -h).
set -uo pipefail
# shellcheck source=ws_env.sh
. "$(dirname "${BASH_SOURCE[0]}")/ws_env.sh"
mkdir -p bench
exec /usr/bin/python3 -m mecanum_nav.offline.bench --out bench/results.json "$@"
