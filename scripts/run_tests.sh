#!/usr/bin/env bash
# Runs every test of the workspace in one pytest session: the unit tests of each package and every
# rostest integration test. Expects the workspace to be built (scripts/setup.sh). Exits non-zero if
# any test fails, and also when no test was collected (pytest exit code 5): there are tests.
set -uo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$WS"
set +u  # ROS setup files read unset variables
[ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash
# shellcheck disable=SC1091
. "$WS/devel/setup.bash"
set -u
export PATH="/usr/bin:$PATH"
export MPLBACKEND=Agg
export PYTHONDONTWRITEBYTECODE=1
paths=()
for d in src/*/test test; do [ -d "$d" ] && paths+=("$d"); done
/usr/bin/python3 -m pytest "${paths[@]}" "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "run_tests: pytest collected no tests (exit code 5): this workspace has tests, so this is an error" >&2
  exit 1
fi
exit "$rc"
