#!/usr/bin/env bash
# Idempotent set-up of the workspace on a fresh machine: system packages, Python packages for the
# interpreter the ROS nodes run under, and the catkin build. Every step checks first and skips
# work already done, so a second run takes seconds.
#
# Supported: Debian 12 (Debian's own ROS 1 packages, ros_comm 1.15 = Noetic API) and
# Ubuntu 20.04 with ROS Noetic under /opt/ros/noetic.
set -euo pipefail

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$WS"
log() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null 2>&1 || die "not root and no sudo: cannot install system packages"
  SUDO="sudo"
fi

# The interpreter the nodes run under: catkin_install_python writes #!/usr/bin/python3 into the
# devel-space wrappers, so that is the one that must import rospy, numpy and casadi.
NODE_PYTHON=/usr/bin/python3

# ---- 1. platform and system packages ---------------------------------------------------------
. /etc/os-release 2>/dev/null || true
# What the nodes and tools import, from the distribution (built against its numpy 1.x): scipy,
# shapely and networkx (path layer), dask + distributed (campaign cluster), tqdm (progress bars).
COMMON_PKGS="python3-pip python3-pytest python3-yaml python3-numpy python3-matplotlib python3-serial
  python3-scipy python3-shapely python3-networkx python3-tqdm python3-jsonschema
  xvfb imagemagick"
if [ -f /opt/ros/noetic/setup.bash ] || [ "${ID:-}" = "ubuntu" ]; then
  PLATFORM="noetic"
  ROS_PKGS="ros-noetic-ros-base ros-noetic-rostest ros-noetic-roslaunch ros-noetic-rosbash
    ros-noetic-geometry-msgs ros-noetic-nav-msgs ros-noetic-sensor-msgs
    ros-noetic-visualization-msgs ros-noetic-diagnostic-msgs ros-noetic-tf2-ros
    ros-noetic-rosbag ros-noetic-dynamic-reconfigure ros-noetic-rviz ros-noetic-diagnostic-updater
    python3-catkin-pkg"
elif [ "${ID:-}" = "debian" ]; then
  PLATFORM="debian"
  ROS_PKGS="ros-base-dev catkin python3-rospy python3-rostest python3-roslaunch rosbash
    python3-geometry-msgs python3-nav-msgs python3-sensor-msgs python3-visualization-msgs
    python3-diagnostic-msgs python3-tf2-ros python3-rosbag python3-dynamic-reconfigure
    libdynamic-reconfigure-config-init-mutex-dev rviz python3-diagnostic-updater python3-dask
    python3-distributed"
else
  die "unsupported platform '${PRETTY_NAME:-unknown}': use Debian 12 or Ubuntu 20.04 with ROS Noetic"
fi

missing=""
for p in $COMMON_PKGS $ROS_PKGS; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing="$missing $p"
  fi
done
if [ -n "$missing" ]; then
  log "installing system packages:$missing"
  if [ "$PLATFORM" = "noetic" ] && [ ! -f /opt/ros/noetic/setup.bash ]; then
    die "ROS Noetic apt repository not configured: see http://wiki.ros.org/noetic/Installation/Ubuntu"
  fi
  $SUDO apt-get update -qq
  # shellcheck disable=SC2086
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing \
    >/tmp/mecanum_setup_apt.log 2>&1 || { tail -30 /tmp/mecanum_setup_apt.log; die "apt-get install failed"; }
else
  log "system packages: all present ($PLATFORM)"
fi

# ---- 2. Python packages for the node interpreter ----------------------------------------------
# casadi from PyPI. numpy stays the distribution's numpy 1.x: matplotlib and scipy from apt are
# built against it, and a numpy 2 pulled in by pip would break them.
CASADI_SPEC="casadi>=3.6.5,<3.9"
if ! "$NODE_PYTHON" - <<'PY' 2>/dev/null
import casadi, numpy
v = tuple(int(x) for x in casadi.__version__.split('.')[:2])
assert (3, 6) <= v < (3, 9) and numpy.__version__.startswith('1.')
PY
then
  log "installing $CASADI_SPEC for $NODE_PYTHON"
  # PIP_BREAK_SYSTEM_PACKAGES: Debian 12 marks its Python externally managed; older pips ignore it.
  PIP_BREAK_SYSTEM_PACKAGES=1 $SUDO env PIP_BREAK_SYSTEM_PACKAGES=1 "$NODE_PYTHON" -m pip install \
    --quiet --disable-pip-version-check "$CASADI_SPEC" "numpy<2" \
    || die "pip install of casadi failed"
  "$NODE_PYTHON" -c 'import casadi, numpy; print("[setup] casadi", casadi.__version__, "numpy", numpy.__version__)'
else
  log "python packages: casadi present for $NODE_PYTHON"
fi
# Ubuntu 20.04's dask/distributed packages are too old for the campaign runner: PyPI there
# (Debian 12 has python3-dask and python3-distributed 2022.12 from step 1).
if ! "$NODE_PYTHON" -c 'import dask, distributed' 2>/dev/null; then
  log "installing dask[distributed] for $NODE_PYTHON"
  PIP_BREAK_SYSTEM_PACKAGES=1 $SUDO env PIP_BREAK_SYSTEM_PACKAGES=1 "$NODE_PYTHON" -m pip install \
    --quiet --disable-pip-version-check "dask[distributed]>=2021.3" "numpy<2" \
    || die "pip install of dask[distributed] failed"
fi

# ---- 3. catkin build ---------------------------------------------------------------------------
# shellcheck disable=SC1091
if [ "$PLATFORM" = "noetic" ]; then set +u; . /opt/ros/noetic/setup.bash; set -u; fi
# The upstream marvelmind_nav, when installed system-wide, is the original: do not build a second
# copy that would shadow it.
BLACKLIST=""
if rospack find marvelmind_nav 2>/dev/null | grep -qv "^$WS/"; then
  log "upstream marvelmind_nav found at $(rospack find marvelmind_nav): not building src/marvelmind_nav"
  BLACKLIST="marvelmind_nav"
  # A copy built earlier would still come first on the paths: remove its generated files.
  rm -rf "$WS"/devel/lib/python3*/dist-packages/marvelmind_nav "$WS"/devel/share/marvelmind_nav \
    "$WS"/devel/include/marvelmind_nav "$WS"/devel/share/*/ros/marvelmind_nav
fi
# pyenv or a venv may put another python3 first on PATH: catkin must use the node interpreter.
export PATH="/usr/bin:$PATH"
log "building the workspace (catkin_make)"
catkin_make -C "$WS" -DPYTHON_EXECUTABLE="$NODE_PYTHON" -DCMAKE_BUILD_TYPE=Release \
  -DCATKIN_BLACKLIST_PACKAGES="$BLACKLIST" -DCATKIN_ENABLE_TESTING=OFF \
  >"$WS/build_catkin.log" 2>&1 || { tail -40 "$WS/build_catkin.log"; die "catkin_make failed (full log: build_catkin.log)"; }
log "workspace ready: source $WS/devel/setup.bash"
