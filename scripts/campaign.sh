#!/usr/bin/env bash
# Runs a Monte-Carlo safety campaign (make campaign): the shipped default spec (245 short
# scenarios over every family) unless the first argument names another spec; writes the scenarios,
# per-case results, summary.json, report.md and figures under campaign_results/<spec name>.
# Expects the workspace to be built (scripts/setup.sh). Arguments go to the campaign tool
# (see: rosrun mecanum_nav campaign -h), e.g. CAMPAIGN_ARGS="--count 50 --workers 2".
set -uo pipefail
# shellcheck source=ws_env.sh
. "$(dirname "${BASH_SOURCE[0]}")/ws_env.sh"
if [ "$#" -eq 0 ] || [ "${1#-}" != "$1" ]; then
  set -- default "$@"
fi
exec /usr/bin/python3 -m mecanum_nav.offline.campaign "$@"
