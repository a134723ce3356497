#!/usr/bin/env bash
# Runs every benchmark of the project (build/bench/*_bench) and gathers the rows listed in
# bench/targets.json into build/bench/summary.json, printed as a table. Builds first if needed.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
[ -x build/bin/afm ] || ./deploy/setup.sh
# The benchmarks are built even if this build folder was configured without them.
cmake -S . -B build -DAFM_BUILD_BENCH=ON >/dev/null
cmake --build build -j "$(nproc)" >/dev/null
mkdir -p build/bench/json
min_time="${AFM_BENCH_MIN_TIME:-1.0}"
for b in build/bench/*_bench; do
  [ -x "$b" ] || continue
  n="$(basename "$b")"
  echo "running $n ..." >&2
  "$b" --benchmark_min_time="$min_time" --benchmark_out="build/bench/json/$n.json" \
       --benchmark_out_format=json >/dev/null
done
./build/bin/afm bench-summary --targets bench/targets.json --out build/bench/summary.json \
  build/bench/json/*.json
