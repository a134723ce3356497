#!/usr/bin/env bash
# The soak of issue 11 ("Load"): continuous tiny jobs (three in flight), a status query every
# second and an `afm status` command every 10 s against a real instrument (`afm up`: RouDi and
# the four services), for the given time after the first 20 jobs; passes when every service's
# resident memory (VmRSS, the smallest of 20 readings over 2 s) at the end has grown by at most 5 % or 2 MiB (the larger) over its value
# after those 20 jobs. Prints the figures per process.
#   tests/soak/soak.sh [--minutes N | --seconds N] [--build DIR]     (default 30 minutes, build/)
# It starts a RouDi: run it alone on the machine, e.g. under the system tests' lock:
#   flock /tmp/afm-instrument.lock tests/soak/soak.sh --minutes 30
# CI runs 60 s of it as the ctest InstrumentLoad.SoakKeepsEveryServicesMemoryFlat.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
seconds=1800
build="$here/build"
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) seconds=$(( $2 * 60 )); shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$seconds" in ''|*[!0-9]*) echo "soak.sh: the duration must be a whole number of minutes or seconds" >&2; exit 2 ;; esac
[ "$seconds" -gt 0 ] || { echo "soak.sh: the duration must be positive" >&2; exit 2; }
[ -x "$build/tests/load_test" ] || { echo "soak.sh: $build/tests/load_test not built (cmake --build $build --target load_test)" >&2; exit 2; }
AFM_SOAK_SECONDS="$seconds" exec "$build/tests/load_test" --gtest_filter='InstrumentLoad.SoakKeepsEveryServicesMemoryFlat'
