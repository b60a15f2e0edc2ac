#!/usr/bin/env bash
# `make test`: lint and type checks, then every test (unit and system), in the built workspace.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
# shellcheck disable=SC1091
set +u  # the colcon-generated setup scripts read unset variables
source env.sh
set -u
echo "[test] ruff"
ruff check src testkit test bench tools
ruff format --check src testkit test bench tools
echo "[test] mypy"
mypy
echo "[test] pytest"
# every core (pytest-xdist): the wall-clock tests one at a time on one worker, the rest spread
# over the others (test/conftest.py); the 30 slowest tests are listed at the end
python -m pytest -n auto --dist loadgroup --durations=30 "$@"
