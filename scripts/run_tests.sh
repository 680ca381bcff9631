#!/usr/bin/env bash
# Runs every test of the workspace in one pytest session: the unit tests of each package and of the
# firmware (firmware/*/test), and every
# rostest integration test. Arguments go to pytest; when the first one names tests
# (scripts/run_tests.sh test/stale_localisation.test -q), only those run. Expects the workspace to be built (scripts/setup.sh). Exits non-zero if
# any test fails, and also when no test was collected (pytest exit code 5): there are tests.
set -uo pipefail
# shellcheck source=ws_env.sh
. "$(dirname "${BASH_SOURCE[0]}")/ws_env.sh"
paths=()
if [ "$#" -gt 0 ] && [ "${1#-}" = "$1" ]; then
  : # the first argument names tests (a file, a directory, file::test): run only what is named
else
  for d in src/*/test firmware/*/test test; do [ -d "$d" ] && paths+=("$d"); done
fi
/usr/bin/python3 -m pytest "${paths[@]}" "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "run_tests: pytest collected no tests (exit code 5): this workspace has tests, so this is an error" >&2
  exit 1
fi
exit "$rc"
