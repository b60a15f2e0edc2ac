# shellcheck shell=bash
# Source this file (`source env.sh`) for a shell with the embedded ROS 2 Jazzy (.venv) and the
# built workspace (install/): the equivalent of `source /opt/ros/jazzy/setup.bash` followed by
# `source install/setup.bash` on a stock install.
_dea_repo=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
if [ ! -x "$_dea_repo/.venv/bin/python" ] || [ ! -f "$_dea_repo/install/setup.bash" ]; then
  echo "env.sh: the workspace is not set up; run 'make setup' in $_dea_repo first" >&2
  unset _dea_repo
  return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV="$_dea_repo/.venv"
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
# The wheels' bootstrapper re-executes every new Python once to set LD_LIBRARY_PATH; setting it
# here, the way the bootstrapper would, saves that second start of every node and tool.
# Done again for another venv (a shell that sourced another checkout's env.sh first): its
# libraries are another Python's, and loading them fails ("Could not import
# 'rosidl_typesupport_c'").
if [ -z "${_ROS_WHEELS_BOOTSTRAP_COMPLETE:-}" ] || [ "${_DEA_LIBRARIES_OF:-}" != "$VIRTUAL_ENV" ]; then
  LD_LIBRARY_PATH=$(env -u _ROS_WHEELS_BOOTSTRAP_COMPLETE -u LD_LIBRARY_PATH \
    "$VIRTUAL_ENV/bin/python" -c 'import os; print(os.environ.get("LD_LIBRARY_PATH", ""))')
  export LD_LIBRARY_PATH
  export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
  export _DEA_LIBRARIES_OF="$VIRTUAL_ENV"
fi
# Stay on this machine unless the user asked for more (ROS 2 Jazzy's discovery range setting).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# The suite's Fast DDS profile (src/dea_interfaces/config/fastdds_profile.xml), unless the user
# chose one: late joiners are matched within 0.5 s instead of up to 3 s.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_dea_repo/install/dea_interfaces/share/dea_interfaces/config/fastdds_profile.xml}"
# shellcheck disable=SC1091
. "$_dea_repo/install/setup.bash"
# The test kit (testkit/: the rig test kit and the benchmarks' results writer, shared by test/
# and bench/, never installed) by name, for pytest, `python bench/x.py` and what they start.
# First, so that this checkout's kit wins over one another checkout's env.sh put here.
case ":${PYTHONPATH:-}:" in
  *":$_dea_repo/testkit:"*) ;;
  *) export PYTHONPATH="$_dea_repo/testkit${PYTHONPATH:+:$PYTHONPATH}" ;;
esac
# No ros2cli wheel exists: where no real `ros2` is on PATH, put the run-only stand-in there.
if ! command -v ros2 >/dev/null 2>&1; then
  export PATH="$_dea_repo/tools/bin:$PATH"
fi
unset _dea_repo
