#!/usr/bin/env bash
# Benchmarks the MPC-DCBF solver back-ends side by side (make bench): N in {10, 20, 40}, M in {1, 4,
# 8}, every back-end; prints the table and the per-step profile and writes bench/results.json.
# Then (unless NODE_CPU=false) the robot-side nodes' CPU share in sim.launch at real time
# (scripts/node_cpu.sh: ~2.5 minutes, bench/node_cpu.json). Expects the workspace to be built
# (scripts/setup.sh). Extra arguments go to the benchmark (see: rosrun mecanum_nav bench -h).
set -uo pipefail
# shellcheck source=ws_env.sh
. "$(dirname "${BASH_SOURCE[0]}")/ws_env.sh"
mkdir -p bench
/usr/bin/python3 -m mecanum_nav.offline.bench --out bench/results.json "$@" || exit $?
if [ "${NODE_CPU:-true}" != "false" ]; then
  echo
  echo "robot-side nodes' CPU share in sim.launch at real time (NODE_CPU=false skips this):"
  exec bash "$WS/scripts/node_cpu.sh"
fi
