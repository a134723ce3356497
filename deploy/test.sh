#!/usr/bin/env bash
# Builds everything (installing what is missing) and runs every test with ctest.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$here/deploy/setup.sh"
cd "$here/build"
ctest --output-on-failure -j "${AFM_TEST_JOBS:-2}" "$@"
