#!/usr/bin/env bash
# `make firmware` (and make test's firmware step): the firmware core's targets on the host
# (src/dea_hardware/firmware/Makefile: test, lib, check; all by default). A target whose
# tool is missing (cmocka for test, cppcheck for check) is skipped with the reason; make setup
# installs both where apt-get is there (`tools/firmware.sh --missing` lists the Debian packages
# that are not installed, one a line).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
firmware="$repo/src/dea_hardware/firmware"
cmocka_found() {
  printf '#include <stdarg.h>\n#include <stddef.h>\n#include <setjmp.h>\n#include <cmocka.h>\n' |
    cc -E -x c - >/dev/null 2>&1
}
cppcheck_found() { command -v cppcheck >/dev/null 2>&1; }
if [ "${1:-}" = --missing ]; then
  cmocka_found || echo libcmocka-dev
  cppcheck_found || echo cppcheck
  exit 0
fi
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(test lib check)
run=()
for target in "${targets[@]}"; do
  case $target in
    test)
      if cmocka_found; then
        run+=(test)
      else
        echo "[firmware] skipped the C unit tests: cmocka is not installed (libcmocka-dev)"
      fi
      ;;
    check)
      if cppcheck_found; then
        run+=(check)
      else
        echo "[firmware] skipped the static analysis: cppcheck is not installed"
      fi
      ;;
    *) run+=("$target") ;;
  esac
done
[ ${#run[@]} -eq 0 ] || make -s -C "$firmware" "${run[@]}"
