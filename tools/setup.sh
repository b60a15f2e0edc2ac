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

# 1b. The firmware core's host tools (src/dea_hardware/firmware): cmocka for its unit tests and
#     cppcheck, from Debian where apt-get is there; said so where it is not (make firmware and
#     make test then say what they skip). CI's set-ups run at once: apt waits for the lock.
mapfile -t firmware_missing < <("$repo/tools/firmware.sh" --missing)
if [ ${#firmware_missing[@]} -gt 0 ]; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    say "installing Debian packages for the firmware's host tests: ${firmware_missing[*]}"
    apt-get -o DPkg::Lock::Timeout=300 update -qq
    DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=300 install -y -qq \
      --no-install-recommends "${firmware_missing[@]}"
  else
    say "no apt-get (as root) here: install ${firmware_missing[*]} for the firmware's host tests"
  fi
fi

# 2. The interpreter: PYTHON= if given; else the one .venv already has; else python3 if it is a
#    supported CPython, else the newest supported one found (the ros-jazzy-* wheels are built for
#    each of tools/find_python.sh's versions).
supported=$(tools/find_python.sh --supported)
venv_version=""
[ -x "$venv/bin/python" ] && venv_version=$(tools/find_python.sh --check "$venv/bin/python" || true)
if [ -n "${PYTHON:-}" ]; then
  python=$PYTHON
  version=$(tools/find_python.sh --check "$python") || {
    echo "[setup] error: PYTHON=$python is not CPython ${supported// /, } (it is:" \
      "$("$python" --version 2>&1 || echo 'not an interpreter that runs')); the ros-jazzy-*" \
      "wheels are built for those versions only" >&2
    exit 1
  }
elif [ -n "$venv_version" ]; then
  python="$venv/bin/python"
  version=$venv_version
else
  read -r version python < <(tools/find_python.sh || true) || true
  if [ -z "${python:-}" ]; then
    echo "[setup] error: no CPython ${supported// /, } found (as python3.X or python3 on PATH," \
      "or under pyenv); install one, or set PYTHON=/path/to/python3.X" >&2
    exit 1
  fi
fi
say "CPython $("$python" -c 'import platform; print(platform.python_version())') ($python)"
# A venv, and the colcon trees built with it, belong to one interpreter: another starts afresh.
if [ -e "$venv" ] && [ "$venv_version" != "$version" ]; then
  say "replacing .venv (CPython ${venv_version:-that no longer runs}) and build/, install/, log/" \
    "for CPython $version"
  rm -rf "$venv" "$repo/build" "$repo/install" "$repo/log"
fi
"$python" -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' || {
  say "installing python3-dev (Python.h is missing)"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-dev
}

# 3. The virtual environment, and the pinned packages (re-installed when the lock changes).
if [ ! -x "$venv/bin/python" ]; then
  say "creating $venv"
  "$python" -m venv "$venv"
fi
stamp="$venv/.lock-installed"
if [ ! -f "$stamp" ] || ! cmp -s "$lock" "$stamp"; then
  pip_install() { "$venv/bin/python" -m pip install -q --disable-pip-version-check "$@"; }
  if pip_install -r "$repo/requirements/bootstrap.txt"; then
    say "installing requirements/lock.txt into .venv (uv)"
    # uv reads the CA bundle a machine gives pip (PIP_CERT), as pip does
    cert=${SSL_CERT_FILE:-${PIP_CERT:-}}
    # --compile-bytecode: as pip does; where PYTHONDONTWRITEBYTECODE is set, nothing else writes
    # the .pyc files, and every process would compile numpy, scipy and rclpy again at import
    ${cert:+env SSL_CERT_FILE="$cert"} "$venv/bin/uv" pip install --quiet --compile-bytecode \
      --python "$venv/bin/python" -r "$lock"
  else
    say "uv could not be installed: installing requirements/lock.txt with pip"
    pip_install -r "$lock"
  fi
  "$venv/bin/python" tools/patch_wheel_cmake.py
  cp "$lock" "$stamp"
fi

# 4. The workspace.
"$repo/tools/build.sh"
say "done: source env.sh to use it"
