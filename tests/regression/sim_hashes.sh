#!/usr/bin/env bash
# Byte-identity of `afm sim` against a recorded reference (issue 10: behaviour preserved).
#   sim_hashes.sh AFM_BIN HASH_FILE [--record]
# Runs `afm sim` on every job of examples/jobs and tests/data/jobs, hashes every file it writes
# (sha256, path relative to the job's output folder) and compares the list with HASH_FILE.
# --record writes HASH_FILE instead (done once, with the binary of the reference commit).
# Prints the differing lines and exits 1 on any difference.
set -euo pipefail
afm="$1"; ref="$2"; mode="${3:-check}"
src="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
got="$work/hashes.txt"
: > "$got"
for job in "$src"/examples/jobs/*.json "$src"/tests/data/jobs/*.json; do
  name="$(basename "$(dirname "$(dirname "$job")")")-$(basename "$job" .json)"
  out="$work/$name"
  if ! "$afm" sim --job "$job" --out "$out" > "$work/$name.log" 2>&1; then
    echo "sim_hashes: afm sim failed on $job:"; cat "$work/$name.log"; exit 1
  fi
  # The PNG figures and scan.nxs are left out: since issue 15 they are renderings / copies of the
  # .gsf data (tests/scan/image_png_test.cpp, tests/scan/nexus_test.cpp), which 87088b6 did not write.
  (cd "$out" && find . -type f ! -name '*.png' ! -name '*.nxs' | LC_ALL=C sort | xargs sha256sum) | sed "s|  \./|  $name/|" >> "$got"
done
if [ "$mode" = "--record" ]; then
  cp "$got" "$ref"; echo "sim_hashes: recorded $(wc -l < "$ref") files into $ref"; exit 0
fi
if diff -u "$ref" "$got" > "$work/diff.txt"; then
  echo "sim_hashes: OK, $(wc -l < "$got") files byte-identical to the reference"
else
  echo "sim_hashes: files differ from the reference ($ref):"; cat "$work/diff.txt"; exit 1
fi
