#!/usr/bin/env bash
# The libFuzzer targets of tests/fuzz (issue 11): build, replay, fuzz.
#   tests/fuzz/run.sh --ci                 build the targets (clang++-14, ASan + UBSan + libFuzzer),
#                                          replay every committed corpus and crasher input once,
#                                          then fuzz each target 10 s with a fixed seed (-seed=1)
#   tests/fuzz/run.sh --hours H [TARGET]   fuzz TARGET (default: every target, one after the other,
#                                          H hours each) with a random seed; new inputs are kept in
#                                          BUILD/corpus/TARGET (merge them into the committed corpus
#                                          with TARGET -merge=1 tests/fuzz/corpus/TARGET BUILD/corpus/TARGET)
#   tests/fuzz/run.sh --build-only
# The build folder is $AFM_FUZZ_BUILD (default build-fuzz/ at the top of the tree); -j$AFM_JOBS (2).
# $AFM_NUMERICS_BUILD (ctest sets it to the instrument's build folder): link libs/signal and
# libs/loop from there instead of compiling them again (tests/fuzz/CMakeLists.txt).
# A crash leaves its input in BUILD/artifacts/TARGET/ and fails the script: fix the code, add a
# unit test, and commit the input under tests/fuzz/crashers/TARGET/ (replayed from then on).
# clang++-14 or libFuzzer missing is an error (deploy/setup.sh installs clang-14 and
# libclang-rt-14-dev), never a silent skip.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
build="${AFM_FUZZ_BUILD:-$root/build-fuzz}"
jobs="${AFM_JOBS:-2}"
TARGETS=(job profile recording scan_handlers plant_handlers controller_handlers tuner_handlers web)

mode="" hours="" only=""
case "${1:-}" in
  --ci) mode=ci ;;
  --build-only) mode=build ;;
  --hours)
    mode=hours
    hours="${2:?--hours needs a number of hours}"
    only="${3:-}"
    ;;
  *)
    sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac

fail() {
  echo "fuzz: FAILED: $*" >&2
  exit 1
}

command -v clang++-14 >/dev/null || fail "clang++-14 not found (deploy/setup.sh installs clang-14 and libclang-rt-14-dev)"
rt="$(clang++-14 -print-resource-dir)/lib/linux/libclang_rt.fuzzer-x86_64.a"
[ -f "$rt" ] || fail "libFuzzer runtime $rt not found (Debian package libclang-rt-14-dev)"

t0=$(date +%s)
cmake -S "$here" -B "$build" -DCMAKE_CXX_COMPILER=clang++-14 -DAFM_NUMERICS_BUILD="${AFM_NUMERICS_BUILD:-}" >/dev/null ||
  fail "cmake configure"
cmake --build "$build" -j "$jobs" >"$build/build.log" 2>&1 || {
  tail -40 "$build/build.log"
  fail "build (log: $build/build.log)"
}
echo "fuzz: built ${#TARGETS[@]} targets in $(($(date +%s) - t0)) s ($build)"
[ "$mode" = build ] && exit 0

run_target() {  # target, seconds, seed
  local t="$1" secs="$2" seed="$3"
  local work="$build/corpus/$t" art="$build/artifacts/$t/"
  mkdir -p "$work" "$art"
  local out="$build/$t.log"
  local args=(-seed="$seed" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1
    -artifact_prefix="$art" -dict="$here/json.dict")
  if ! "$build/${t}_fuzz" "${args[@]}" "$work" "$here/corpus/$t" >"$out" 2>&1; then
    tail -60 "$out"
    fail "$t: a crash, leak or timeout; input in $art"
  fi
  local execs speed
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$out")
  speed=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$out")
  echo "fuzz: $t: ${secs} s, ${execs:-?} executions, ${speed:-?} exec/s, corpus $(find "$work" -type f | wc -l) new inputs, no crash"
}

if [ "$mode" = ci ]; then
  for t in "${TARGETS[@]}"; do
    inputs=()
    for d in "$here/corpus/$t" "$here/crashers/$t"; do
      [ -d "$d" ] && while IFS= read -r f; do inputs+=("$f"); done < <(find "$d" -type f ! -name README.md | sort)
    done
    [ ${#inputs[@]} -gt 0 ] || fail "$t: no corpus in tests/fuzz/corpus/$t"
    if ! "$build/${t}_fuzz" -timeout=30 -rss_limit_mb=2048 "${inputs[@]}" >"$build/$t.replay.log" 2>&1; then
      tail -60 "$build/$t.replay.log"
      fail "$t: replaying the corpus and crashers"
    fi
    echo "fuzz: $t: replayed ${#inputs[@]} inputs"
  done
  for t in "${TARGETS[@]}"; do run_target "$t" 10 1; done
else
  sel=("${TARGETS[@]}")
  if [ -n "$only" ]; then
    [ -x "$build/${only}_fuzz" ] || fail "no target $only (one of ${TARGETS[*]})"
    sel=("$only")
  fi
  secs=$(awk -v h="$hours" 'BEGIN { s = int(h * 3600); print (s < 1 ? 1 : s) }')
  for t in "${sel[@]}"; do run_target "$t" "$secs" 0; done
fi
echo "fuzz: OK in $(($(date +%s) - t0)) s"
