#!/usr/bin/env bash
# colcon build of src/ into install/, against the embedded ROS 2 in .venv.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
venv="$repo/.venv"
# rosidl finds its typesupport generators through the ament index, which lives in the venv prefix.
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export PATH="$venv/bin:$PATH"
"$venv/bin/colcon" --log-base "$repo/log" build \
  --base-paths "$repo/src" --build-base "$repo/build" --install-base "$repo/install" \
  "$@" \
  --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF
# setuptools byte-compiles nothing where PYTHONDONTWRITEBYTECODE is set (colcon then says
# "byte-compiling is disabled"): without .pyc files every node would compile its package again
# at each start
"$venv/bin/python" -m compileall -q "$repo/install"
# the firmware core for the host's Python (build/firmware/libdea_device.so, through ctypes)
make -s -C "$repo/src/dea_hardware/firmware" lib
