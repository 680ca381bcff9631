# Sourced by the workspace's scripts (run_tests.sh, sim.sh, bench.sh): the built workspace's
# environment for the node interpreter. Sets WS (workspace root) and changes into it.
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$WS" || exit 1
set +u  # ROS setup files read unset variables
[ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash
# shellcheck disable=SC1091
. "$WS/devel/setup.bash"
set -u
# pyenv or a venv may put another python3 first on PATH: the nodes run under /usr/bin/python3.
export PATH="/usr/bin:$PATH"
export MPLBACKEND=Agg
export PYTHONDONTWRITEBYTECODE=1
# One OpenBLAS thread per process, as the launch files set for the nodes: idle worker threads
# busy-wait and would starve the other nodes on a 2-core machine.
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
