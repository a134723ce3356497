#!/usr/bin/env bash
# Secure start-ups under load (issue 12): N times, a fresh PKI (`afm security init`), `afm up
# --secure`, one small job submitted and waited for as the user alice, `afm down`; optionally with
# busy loops on every core, which is when Fast DDS 2.9.1 loses DDS Security handshakes (see
# transport DdsNode::StuckHandshakes). Prints each run's result and time, the runs in which a
# stalled handshake was recovered (a client's new participant, a service's restart), and the
# count of failures; exits 1 on any.
#   tests/soak/secure_startups.sh [--runs N] [--load K] [--build DIR]   (default 20 runs, 3 busy loops)
# It starts a RouDi: run it alone, e.g. flock /tmp/afm-instrument.lock tests/soak/secure_startups.sh
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
runs=20; load=3; build="$here/build"
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --load) load="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "secure_startups: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
afm="$build/bin/afm"
busy=()
for _ in $(seq 1 "$load"); do (while :; do :; done) & busy+=($!); done
trap 'for p in "${busy[@]}"; do kill "$p" 2>/dev/null || true; done' EXIT
ok=0; bad=0; recovered=0
for i in $(seq 1 "$runs"); do
  d="$(mktemp -d /tmp/afm-secure-startup-XXXXXX)"
  export AFM_DDS_DOMAIN=$(( 150 + i % 50 )) AFM_INSTRUMENT="secsoak$i" AFM_STATE_DIR="$d/state" AFM_DDS_INTERFACES=127.0.0.1
  cat > "$d/policy.json" <<P
{"schema": "afm-security-policy/1", "organization": "Soak", "country": "DE", "days": 2, "identities": {"alice": "user"}}
P
  "$afm" security init "$d/pki" --policy "$d/policy.json" > "$d/init.log" 2>&1
  t0=$(date +%s.%N)
  rc=0
  AFM_DDS_LOG=trace "$afm" up --data "$d/data" --secure "$d/pki" > "$d/up.log" 2>&1 || rc=$?
  if [ $rc = 0 ]; then
    AFM_DDS_LOG=trace timeout 120 "$afm" submit "$here/tests/data/jobs/small-steps.json" --wait --quiet --id soak1 --out "$d/out" \
      --identity "$d/pki/identities/alice" > "$d/submit.log" 2>&1 || rc=$?
  fi
  t1=$(date +%s.%N)
  "$afm" down > /dev/null 2>&1 || true
  note=""
  if grep -qs "stalled" "$d/up.log" "$d/submit.log" "$d"/state/logs/*.log; then recovered=$((recovered + 1)); note=" (a stalled handshake recovered)"; fi
  if [ $rc = 0 ]; then ok=$((ok + 1)); echo "run $i: ok in $(echo "$t1 - $t0" | bc) s$note"; rm -rf "$d"
  else bad=$((bad + 1)); echo "run $i: FAILED (rc $rc) after $(echo "$t1 - $t0" | bc) s$note; logs in $d"; tail -2 "$d/submit.log" "$d/up.log" 2>/dev/null; fi
done
echo "secure_startups: $ok of $runs ok, $bad failed, $recovered with a stalled handshake recovered (load: $load busy loops)"
[ $bad = 0 ]
