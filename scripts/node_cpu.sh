#!/usr/bin/env bash
# CPU share of the robot-side nodes (hedge_bridge, base_node, obstacle_tracker, mpc_dcbf) in
# sim.launch at real time, headless: the paper's square scenario and a clicked goal among four
# moving obstacles, ~40 s of wall time each; prints each node's % of one core and writes
# bench/node_cpu.json. Part of `make bench`; extra arguments go to the tool
# (python3 -m mecanum_nav.offline.node_cpu -h: --cases, --window, --warmup, --out).
set -uo pipefail
# shellcheck source=ws_env.sh
. "$(dirname "${BASH_SOURCE[0]}")/ws_env.sh"
mkdir -p bench
exec /usr/bin/python3 -m mecanum_nav.offline.node_cpu --out bench/node_cpu.json "$@"
