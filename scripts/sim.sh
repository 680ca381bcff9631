#!/usr/bin/env bash
# `make sim`: runs launch/sim.launch (the whole stack in simulation) for one scenario, headless when
# there is no display, shows the mission's progress, prints the summary and the report folder, and
# exits 0 when the mission succeeded (goal reached, no collision, clearance >= d_safe - 2 cm).
#
# Variables (make variables or environment), all optional:
#   SCENARIO   shipped scenario name or path (default square_static_moving)
#   RVIZ       true|false (default: true when $DISPLAY is set)
#   RECORD     true|false rosbag of all topics into the report folder (default false)
#   SPEED      real-time factor of the simulated clock (default 1.0)
#   SEED       noise seed (default 0)
#   NOISE      true|false Marvelmind-like noise (default true)
#   OUT        report folder (default sim_out/<scenario>-<date-time>)
#   TIME_LIMIT s of simulated time before giving up (default: the scenario's duration)
#   CONTROLLER_OVERRIDES  YAML mapping of controller settings, e.g. "{controller: mpc}"
#   SIM_ARGS   further roslaunch arguments, e.g. "latency_s:=0.1"
set -uo pipefail
# shellcheck source=ws_env.sh
. "$(dirname "${BASH_SOURCE[0]}")/ws_env.sh"
say() { printf '[sim] %s\n' "$*"; }

SCENARIO="${SCENARIO:-square_static_moving}"
SPEED="${SPEED:-1.0}"
SEED="${SEED:-0}"
NOISE="${NOISE:-true}"
RECORD="${RECORD:-false}"
TIME_LIMIT="${TIME_LIMIT:-0}"
CONTROLLER_OVERRIDES="${CONTROLLER_OVERRIDES:-}"
[ -n "$CONTROLLER_OVERRIDES" ] || CONTROLLER_OVERRIDES="{}"
if [ -z "${RVIZ:-}" ]; then
  if [ -n "${DISPLAY:-}" ]; then RVIZ=true; else RVIZ=false; fi
fi

# Validate the scenario first: a typo fails here with the loader's message, not deep in a launch.
if ! DURATION="$(/usr/bin/python3 -m mecanum_nav.offline.launch_helpers "$SCENARIO" duration)"; then
  say "unknown or invalid scenario '$SCENARIO'"
  exit 2
fi
NAME="$(/usr/bin/python3 -m mecanum_nav.offline.launch_helpers "$SCENARIO" name)"
OUT="${OUT:-$WS/sim_out/$NAME-$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"

# A master of our own on a free port, so a running ROS system is not disturbed.
PORT="${SIM_MASTER_PORT:-$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])')}"
export ROS_MASTER_URI="http://localhost:$PORT"
LIMIT="$TIME_LIMIT"
[ "$LIMIT" = "0" ] && LIMIT="$DURATION"
WALL_LIMIT="$(/usr/bin/python3 -c "print(int(float('$LIMIT') / max(float('$SPEED'), 0.01) * 3 + 120))")"

say "scenario $NAME ($SCENARIO), ${DURATION} s, speed ${SPEED}x, noise $NOISE, seed $SEED, rviz $RVIZ"
say "master $ROS_MASTER_URI (RViz elsewhere: ROS_MASTER_URI=$ROS_MASTER_URI roslaunch launch/monitor.launch)"
say "report folder $OUT; full log $OUT/launch.log"

# shellcheck disable=SC2086
timeout --signal=INT --kill-after=20 "$WALL_LIMIT" \
  roslaunch -p "$PORT" "$WS/launch/sim.launch" scenario:="$SCENARIO" rviz:="$RVIZ" \
    record:="$RECORD" speed:="$SPEED" seed:="$SEED" noise:="$NOISE" out:="$OUT" \
    time_limit:="$TIME_LIMIT" controller_overrides:="$CONTROLLER_OVERRIDES" ${SIM_ARGS:-} \
  > "$OUT/launch.log" 2>&1 &
LAUNCH_PID=$!
# Progress: mission_monitor's lines, errors and dying processes from the launch log.
tail -n +1 -F "$OUT/launch.log" 2>/dev/null --pid="$LAUNCH_PID" | \
  grep --line-buffered -E 'mission_monitor: t =|mission_monitor: mission|goal reached|\[ERROR\]|has died|ERROR:|cannot' | \
  grep --line-buffered -v -E 'mission_monitor-[0-9]+\] has died' | \
  sed -u -e 's/^\[[A-Z]*\] \[[0-9., ]*\]: //' -e 's/^/[sim] /' &
TAIL_PID=$!
wait "$LAUNCH_PID"
LAUNCH_RC=$?
sleep 0.5
kill "$TAIL_PID" 2>/dev/null
wait "$TAIL_PID" 2>/dev/null

if [ "$LAUNCH_RC" -eq 124 ]; then
  say "ERROR: the simulation did not finish within $WALL_LIMIT s of wall time (see $OUT/launch.log)"
fi
if [ ! -f "$OUT/mission.json" ]; then
  say "ERROR: no mission summary was written (roslaunch exit code $LAUNCH_RC); last lines of the log:"
  tail -n 25 "$OUT/launch.log" | sed 's/^/[sim]   /'
  exit 1
fi
/usr/bin/python3 - "$OUT/mission.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
def f(v, fmt):
    return '-' if v is None else fmt % v
def robot(r, prefix):
    print('[sim] %soutcome           %s' % (prefix, r['outcome']))
    print('[sim] %stime to goal      %s' % (prefix, f(r.get('time_to_goal_s'), '%.1f s')))
    print('[sim] %smin clearance     %s (limit %.3f m, ground truth)' % (
        prefix, f(r.get('min_clearance_m'), '%.3f m'), r['clearance_limit_m']))
    print('[sim] %scollision         %s' % (prefix, 'yes' if r['collision'] else 'no'))
    print('[sim] %srms tracking err  %s' % (prefix, f(r.get('rms_tracking_error_m'), '%.3f m')))
    print('[sim] %smean solve time   %s' % (prefix, f(r.get('solve_time_mean_ms'), '%.1f ms')))
print('[sim] ================= summary =================')
print('[sim] scenario          %s' % m['scenario'])
print('[sim] result            %s' % ('SUCCESS' if m['success'] else 'FAILED'))
if 'robots' in m:   # a fleet: each robot, then the pairs
    for name, r in m['robots'].items():
        robot(r, '%s: ' % name)
    print('[sim] all arrived       %s' % ('yes' if m['all_reached'] else 'no'))
    print('[sim] makespan          %s' % f(m.get('makespan_s'), '%.1f s'))
    print('[sim] robot-robot       %s contacts, closest %s' % (
        m['robot_robot_collisions'], f(m.get('min_robot_robot_clearance_m'), '%.3f m')))
else:
    robot(m, '')
for reason in m['reasons']:
    print('[sim] problem           %s' % reason)
print('[sim] report            %s' % m['out'])
sys.exit(0 if m['success'] else 1)
PY
exit $?
