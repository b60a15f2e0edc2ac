#!/usr/bin/env bash
# `make setup`: the embedded ROS 2 Jazzy environment and the built workspace, from nothing.
# Idempotent: each step is skipped when its result is already there and up to date.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
venv="$repo/.venv"
lock="$repo/requirements/lock.txt"

say() { printf '[setup] %s\n' "$*"; }

# 1. Build tools, from Debian only when missing (the wheels need a C compiler and CMake to build
#    the rosidl typesupport of dea_interfaces).
missing=()
for tool in cmake gcc g++ make; do
  command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing Debian packages for: ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq cmake build-essential
fi

# 2. The wheels are CPython 3.11 builds: find a 3.11.
python=${PYTHON:-}
if [ -z "$python" ]; then
  for candidate in python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1 &&
      "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
      python=$candidate
      break
    fi
  done
fi
if [ -z "$python" ]; then
  echo "[setup] error: the ros-jazzy-* wheels need CPython 3.11; none found (set PYTHON=...)" >&2
  exit 1
fi
"$python" -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' || {
  say "installing python3-dev (Python.h is missing)"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-dev
}

# 3. The virtual environment, and the pinned packages (re-installed when the lock changes).
if [ ! -x "$venv/bin/python" ]; then
  say "creating $venv with $("$python" --version)"
  "$python" -m venv "$venv"
fi
stamp="$venv/.lock-installed"
if [ ! -f "$stamp" ] || ! cmp -s "$lock" "$stamp"; then
  say "installing requirements/lock.txt into .venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$lock"
  "$venv/bin/python" tools/patch_wheel_cmake.py
  cp "$lock" "$stamp"
fi

# 4. The workspace.
"$repo/tools/build.sh"
say "done: source env.sh to use it"
