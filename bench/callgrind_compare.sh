#!/usr/bin/env bash
# bench/callgrind_compare.sh OLD_AFM NEW_AFM [OUT_DIR]
# Instruction counts (valgrind callgrind, exact and independent of machine load) of the hot path
# of two `afm` binaries on the same jobs (bench/jobs/callgrind-*.json: thesis-rig + I and the
# physical plant + I). Prints, per job and function, the inclusive instructions of OLD and NEW and
# NEW/OLD; exits 1 when a ratio exceeds 1.03 (issue 10: "callgrind instruction counts within 3 %").
# Run from the repository root; needs valgrind (deploy/setup.sh installs it).
set -euo pipefail
old="$(readlink -f "$1")"; new="$(readlink -f "$2")"; out="${3:-build/callgrind}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mkdir -p "$out"; out="$(readlink -f "$out")"
command -v valgrind >/dev/null || { echo "callgrind_compare: valgrind not installed"; exit 2; }
funcs=('afm::loop::RunLoop(' 'afm::physics::ModalPlant::Step(' 'afm::physics::PhysicalPlant::Step(' 'afm::scan::RunSequence(')
fail=0
printf '%-28s %-34s %14s %14s %8s\n' job function old new new/old
for job in "$here"/bench/jobs/callgrind-*.json; do
  name="$(basename "$job" .json)"
  for side in old new; do
    bin="$old"; [ "$side" = new ] && bin="$new"
    (cd "$here" && valgrind --tool=callgrind --callgrind-out-file="$out/$name-$side.cg" \
       "$bin" sim --job "$job" --out "$out/$name-$side" >/dev/null 2>"$out/$name-$side.log")
    callgrind_annotate --inclusive=yes "$out/$name-$side.cg" >"$out/$name-$side.txt" 2>/dev/null
  done
  for f in "${funcs[@]}"; do
    a="$(grep -F "$f" "$out/$name-old.txt" | head -1 | awk '{gsub(",","",$1); print $1}' || true)"
    b="$(grep -F "$f" "$out/$name-new.txt" | head -1 | awk '{gsub(",","",$1); print $1}' || true)"
    if [ -z "$a" ] || [ -z "$b" ]; then continue; fi
    r="$(awk -v a="$a" -v b="$b" 'BEGIN{printf "%.4f", b/a}')"
    printf '%-28s %-34s %14s %14s %8s\n' "$name" "${f%(}" "$a" "$b" "$r"
    if awk -v r="$r" 'BEGIN{exit !(r > 1.03)}'; then fail=1; fi
  done
done
exit $fail
