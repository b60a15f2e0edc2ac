#!/usr/bin/env bash
# `make test`: lint and type checks, then every test (unit and system), in the built workspace.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
# DEA_TEST_PHASE_FILE, if set, gets the name of the phase under way ("all cores", "wall clock",
# then "done"): CI starts the other CPythons' suites once the wall-clock phase leaves a core idle
phase_file=${DEA_TEST_PHASE_FILE:-}
announce() { if [ -n "$phase_file" ]; then echo "$1" >"$phase_file"; fi; }
trap 'announce done' EXIT
# shellcheck disable=SC1091
set +u  # the colcon-generated setup scripts read unset variables
source env.sh
set -u
echo "[test] ruff"
ruff check src testkit test bench tools
ruff format --check src testkit test bench tools
echo "[test] mypy"
mypy
echo "[test] firmware: the C core's unit tests (ASan, UBSan) and cppcheck"
tools/firmware.sh test check
# Two phases. First every test whose data do not depend on the machine's timing (the ROS-free
# and the lockstep tests, and the system tests that close no loop), on every core
# (pytest-xdist, a module to a worker, so that its fixtures run once; each worker on ROS
# domains of its own);
# then the tests that run a loop on the wall clock, one at a time with the machine to
# themselves, as a lab's loop would run. Each lists its 30 slowest tests.
wall_clock="(system and not (lockstep or no_loop)) or wallclock"
ran=0
failed=0
phase() { # one phase's pytest; "no test selected" (exit 5) fails no phase
  local status=0
  python -m pytest --durations=30 "$@" || status=$?
  [ "$status" = 5 ] && return 0
  ran=$((ran + 1))
  [ "$status" = 0 ] || failed=1
}
echo "[test] pytest: the ROS-free and lockstep tests, on every core"
announce "all cores"
phase -n auto --dist loadscope -m "not ($wall_clock)" "$@"
echo "[test] pytest: the wall-clock tests, one at a time"
announce "wall clock"
phase -m "$wall_clock" "$@"
if [ "$ran" = 0 ]; then
  echo "[test] no test was selected" >&2
  exit 5
fi
exit "$failed"
