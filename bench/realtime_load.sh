#!/usr/bin/env bash
# Real-time jobs alone and with `afm status` started every 0.5 s beside them (each a new process and
# DDS participant): prints the attempts each job needed and why attempts were interrupted
# (docs/services.md, "What is not there yet": real time on a 2-core machine). Starts its own
# instrument (RouDi included): run it alone, e.g. under the system tests' lock:
#   flock /tmp/afm-instrument.lock bench/realtime_load.sh [JOBS_EACH (3)]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
B="$here/build/bin"
n="${1:-3}"
case "$n" in ''|*[!0-9]*) echo "realtime_load.sh: JOBS_EACH must be a whole number" >&2; exit 2 ;; esac
[ -x "$B/afm" ] || { echo "realtime_load.sh: $B/afm not built (./deploy/setup.sh)" >&2; exit 2; }
work="$(mktemp -d /tmp/afm-rtload-XXXXXX)"
D="$work/data"
job="$here/tests/data/jobs/small-steps.json"
"$B/afm" up --clock realtime --data "$D" >/dev/null
trap '"$B/afm" down >/dev/null 2>&1 || true' EXIT
attempts() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['attempts'])" "$D/retired/$1.json"; }
for k in $(seq 1 "$n"); do
  "$B/afm" submit "$job" --id "alone$k" --wait --quiet --out "$work/alone$k" >/dev/null 2>&1 || true
  echo "alone$k: $(attempts "alone$k") attempt(s)"
done
for k in $(seq 1 "$n"); do
  ( while true; do "$B/afm" status >/dev/null 2>&1 || true; sleep 0.5; done ) &
  poll=$!
  "$B/afm" submit "$job" --id "polled$k" --wait --quiet --out "$work/polled$k" >/dev/null 2>&1 || true
  kill "$poll"; wait "$poll" 2>/dev/null || true
  echo "polled$k: $(attempts "polled$k") attempt(s)"
done
echo "interruptions:"
cat "$D"/jobs/*/interrupted-*.json 2>/dev/null | grep '"reason"' | grep -v stop_reason | sort | uniq -c || true
