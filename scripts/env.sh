# shellcheck shell=bash
# Environment of the dock suite for an interactive or scripted bash:
#
#   source scripts/env.sh        (after bash scripts/setup.sh; from any directory)
#
# Activates .venv, puts the venv's ROS prefix first on AMENT_PREFIX_PATH and
# sources ros2_ws/install/setup.bash (the built dock_* packages), and sets the
# middleware defaults: RMW_IMPLEMENTATION=rmw_fastrtps_cpp,
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and FASTRTPS_DEFAULT_PROFILES_FILE=
# scripts/fastdds_profiles.xml (a service server waits up to 5 s, not 100 ms, for a new
# client's response reader before it drops the response), each unless already set.
# Safe to source with `set -u` (and `set -e`) active; sourcing twice is harmless.

_dock_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_dock_venv="$_dock_root/.venv"
_dock_install="$_dock_root/ros2_ws/install"

if [ ! -x "$_dock_venv/bin/python" ] || [ ! -f "$_dock_install/setup.bash" ]; then
  echo "env.sh: $_dock_root is not set up yet; run: bash $_dock_root/scripts/setup.sh" >&2
  unset _dock_root _dock_venv _dock_install
  return 1 2>/dev/null || exit 1
fi

# The scripts sourced below are not written for nounset/errexit: relax both
# while they run and restore the caller's options afterwards.
_dock_opts="$-"
set +eu

# shellcheck disable=SC1091
. "$_dock_venv/bin/activate"

# The ROS prefix installed by the wheels is the venv itself; it must be on
# AMENT_PREFIX_PATH (first) before the workspace is sourced.
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$_dock_venv:"*) ;;
  *) export AMENT_PREFIX_PATH="$_dock_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
case ":${CMAKE_PREFIX_PATH:-}:" in
  *":$_dock_venv:"*) ;;
  *) export CMAKE_PREFIX_PATH="$_dock_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;;
esac

# shellcheck disable=SC1091
. "$_dock_install/setup.bash"

export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_dock_root/scripts/fastdds_profiles.xml}"
export DOCK_ROOT="$_dock_root"
case ":$PATH:" in
  *":$_dock_root:"*) ;;
  *) export PATH="$_dock_root:$PATH" ;;  # the `dock` command (the ./dock wrapper)
esac

case "$_dock_opts" in *e*) set -e ;; esac
case "$_dock_opts" in *u*) set -u ;; esac
unset _dock_root _dock_venv _dock_install _dock_opts
