# shellcheck shell=bash
# Shared by scripts/build, scripts/test and scripts/run: workspace lock, set-up, build.

WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$WS"

# One build/test at a time per work tree (the machine is shared and colcon's build/ is not
# safe for concurrent use). Children inherit the lock through PADUAV_WS_LOCKED.
paduav_lock() {
  if [ -n "${PADUAV_WS_LOCKED:-}" ] || ! command -v flock >/dev/null 2>&1; then
    return 0
  fi
  local lock
  lock="${TMPDIR:-/tmp}/paduav-ws-$(printf '%s' "$WS" | sha256sum | cut -c1-12).lock"
  exec 9>"$lock"
  if ! flock -n 9; then
    echo "waiting for another build/test of $WS to finish ($lock)"
    flock 9
  fi
  export PADUAV_WS_LOCKED=1
}

paduav_setup() {
  bash "$WS/scripts/setup"
  # shellcheck source=env.sh
  source "$WS/scripts/lib/env.sh"
}

# paduav_build [colcon build args...]: plain (copying) build of every package; colcon.meta
# holds per-package arguments. A symlink install is not used: ament_cmake + ament_python mixed
# workspaces are more robust without it.
#
# PYTHONDONTWRITEBYTECODE (set by some shells and CI images) is cleared for colcon only: with it
# set, setuptools' build_py and install_lib skip byte-compiling the install tree and each warns
# on stderr ("byte-compiling is disabled"), which colcon then reports as "N packages had stderr
# output". The source tree is not written either way (build/ and install/ receive the .pyc).
paduav_build() {
  local t0=$SECONDS
  if [ ! -d "$WS/install/paduav_msgs" ]; then
    echo 'build: first build: usually about 1 minute, most of it generating paduav_msgs'
    echo "build: (several minutes on a busy machine); later builds take 10-30 s"
  fi
  env -u PYTHONDONTWRITEBYTECODE colcon build "$@"
  local rc=$?
  echo "build: colcon build finished in $((SECONDS - t0)) s (exit $rc)"
  # shellcheck source=env.sh
  [ "$rc" = 0 ] && source "$WS/scripts/lib/env.sh"
  return "$rc"
}
