# Source this file: activates tmkit's venv and workspace, keeps DDS on loopback.
#   source env.sh
_tmkit_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -x "$_tmkit_root/.venv/bin/python" ] || [ ! -f "$_tmkit_root/ros_ws/install/setup.bash" ]; then
  echo "tmkit: not set up yet; run 'make setup' in $_tmkit_root first" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_tmkit_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_tmkit_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# The workspace's setup scripts read unset variables; relax nounset while sourcing.
_tmkit_u=$-; set +u
# shellcheck disable=SC1091
source "$_tmkit_root/ros_ws/install/setup.bash"
case $_tmkit_u in *u*) set -u;; esac
# All DDS traffic stays on this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Participants announce themselves every 0.25 s (config/fastdds.xml), unless a profile is chosen.
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] && [ -z "${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_tmkit_root/config/fastdds.xml"
  export FASTDDS_DEFAULT_PROFILES_FILE="$_tmkit_root/config/fastdds.xml"
fi
# The tmkit command and the nodes' entry points.
export PATH="$_tmkit_root/ros_ws/install/tmkit_cli/lib/tmkit_cli:$_tmkit_root/ros_ws/install/tmkit_executor/lib/tmkit_executor:$_tmkit_root/ros_ws/install/tmkit_planner/lib/tmkit_planner:$PATH"
export TMKIT_ROOT="$_tmkit_root"
unset _tmkit_root _tmkit_u
