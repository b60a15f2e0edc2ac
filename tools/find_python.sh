#!/usr/bin/env bash
# The CPython interpreters this project supports (those the ros-jazzy-* wheels are built for),
# found on this machine: as python3.X or python3 on PATH, or installed under pyenv.
#
#   tools/find_python.sh            the one to use: python3 if it is a supported CPython (the
#                                   platform's own), else the newest found: "<X.Y> <path>"
#   tools/find_python.sh --all      one line "<X.Y> <path>" per supported version found
#   tools/find_python.sh 3.12       that version's interpreter, or exit 1
#   tools/find_python.sh --check P  "<X.Y>" if interpreter P is a supported CPython, else exit 1
#   tools/find_python.sh --supported  the supported versions, newest first
set -euo pipefail

SUPPORTED=(3.13 3.12 3.11)

# "<X.Y>" of a CPython interpreter that runs, or nothing (a pyenv shim for a version that is not
# active fails to run, and is skipped like a missing one).
version_of() {
  "$1" -c 'import sys; sys.implementation.name == "cpython" and print("%d.%d" % sys.version_info[:2])' \
    2>/dev/null || true
}

find_version() {
  local want=$1 candidate root dir
  for candidate in "python$want" python3; do
    if command -v "$candidate" >/dev/null 2>&1 && [ "$(version_of "$candidate")" = "$want" ]; then
      "$candidate" -c 'import sys; print(sys.executable)'
      return 0
    fi
  done
  if command -v pyenv >/dev/null 2>&1 && root=$(pyenv root 2>/dev/null); then
    # the newest patch release first (3.12.10 after 3.12.9)
    while IFS= read -r dir; do
      candidate="$dir/bin/python$want"
      if [ -x "$candidate" ] && [ "$(version_of "$candidate")" = "$want" ]; then
        echo "$candidate"
        return 0
      fi
    done < <(find "$root/versions" -mindepth 1 -maxdepth 1 -name "$want.*" 2>/dev/null | sort -rV)
  fi
  return 1
}

case "${1:-}" in
  --supported)
    echo "${SUPPORTED[*]}"
    ;;
  --check)
    v=$(version_of "${2:?--check needs an interpreter}")
    for s in "${SUPPORTED[@]}"; do
      if [ "$v" = "$s" ]; then
        echo "$v"
        exit 0
      fi
    done
    exit 1
    ;;
  "")
    if v=$("$0" --check python3 2>/dev/null); then
      echo "$v $(python3 -c 'import sys; print(sys.executable)')"
      exit 0
    fi
    all=$("$0" --all) || exit 1
    echo "${all%%$'\n'*}"
    ;;
  --all)
    found=1
    for v in "${SUPPORTED[@]}"; do
      if path=$(find_version "$v"); then
        echo "$v $path"
        found=0
      fi
    done
    exit "$found"
    ;;
  *)
    for s in "${SUPPORTED[@]}"; do
      [ "$1" = "$s" ] && exec_find=1
    done
    if [ -z "${exec_find:-}" ]; then
      echo "find_python: $1 is not a supported version (${SUPPORTED[*]})" >&2
      exit 2
    fi
    find_version "$1"
    ;;
esac
