# shellcheck shell=bash
# Environment of the PADUAV workspace. Source it (bash): `source scripts/lib/env.sh`.
# It does not install anything (scripts/setup does); it only sets variables:
#   - ROS 2 Jazzy already sourced (ROS_DISTRO=jazzy): keep it, add the venv (made with
#     --system-site-packages) in front of PATH for the non-ROS Python tools.
#   - otherwise: the venv holding the ROS 2 Jazzy wheels is the ROS prefix, so AMENT_PREFIX_PATH
#     and CMAKE_PREFIX_PATH name it.
# Then the workspace's install/setup.bash if it exists, and DDS discovery kept on this host.

PADUAV_WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
export PADUAV_WS
export PADUAV_VENV="${PADUAV_VENV:-$PADUAV_WS/.venv}"

if [ "${ROS_DISTRO:-}" = jazzy ] && [ -n "${AMENT_PREFIX_PATH:-}" ] \
    && [ "${PADUAV_ROS_MODE:-}" != venv ]; then
  export PADUAV_ROS_MODE=system
else
  export PADUAV_ROS_MODE=venv
fi

_paduav_prepend() {  # _paduav_prepend VAR DIR: put DIR first in VAR once
  local var="$1" dir="$2" cur
  cur="${!var:-}"
  case ":$cur:" in
    *":$dir:"*) ;;
    *) export "$var=$dir${cur:+:$cur}" ;;
  esac
}

if [ -x "$PADUAV_VENV/bin/python" ]; then
  export VIRTUAL_ENV="$PADUAV_VENV"
  _paduav_prepend PATH "$PADUAV_VENV/bin"
  if [ "$PADUAV_ROS_MODE" = venv ]; then
    _paduav_prepend AMENT_PREFIX_PATH "$PADUAV_VENV"
    _paduav_prepend CMAKE_PREFIX_PATH "$PADUAV_VENV"
    export ROS_DISTRO=jazzy
    # rclpy's default middleware; the [fastrtps] extra of ros-jazzy-rclpy provides it.
    export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  fi
fi

# DDS discovery only on this host (no multicast to the LAN), unless the caller chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

if [ -f "$PADUAV_WS/install/setup.bash" ]; then
  # colcon's scripts read unset variables: source them with `set -u` off, then restore it.
  case $- in *u*) _paduav_u=1; set +u ;; *) _paduav_u= ;; esac
  # shellcheck disable=SC1091
  source "$PADUAV_WS/install/setup.bash"
  [ -n "$_paduav_u" ] && set -u
  unset _paduav_u
fi

# ros2_run PKG EXE [ARGS...]: `ros2 run` when ros2cli exists, else the same ament-index lookup
# (<prefix of PKG>/lib/PKG/EXE), which is all `ros2 run` does to find an executable.
ros2_run() {
  local pkg="$1" exe="$2"
  shift 2
  if command -v ros2 >/dev/null 2>&1; then
    ros2 run "$pkg" "$exe" "$@"
    return $?
  fi
  local path
  path="$(python3 - "$pkg" "$exe" <<'PY'
import os
import sys

from ament_index_python.packages import get_package_prefix, PackageNotFoundError

pkg, exe = sys.argv[1], sys.argv[2]
try:
    prefix = get_package_prefix(pkg)
except PackageNotFoundError:
    sys.exit(f'ros2_run: package {pkg!r} not found in the ament index (built and sourced?)')
path = os.path.join(prefix, 'lib', pkg, exe)
if not (os.path.isfile(path) and os.access(path, os.X_OK)):
    sys.exit(f'ros2_run: no executable {exe!r} in {os.path.dirname(path)} '
             f'(is its entry point in src/{pkg}/setup.py and the workspace rebuilt?)')
print(path)
PY
)" || return 1
  "$path" "$@"
}
