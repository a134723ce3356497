#!/usr/bin/env bash
# `afm sweep --engine slurm` on a real single-node Slurm cluster that this test configures,
# starts and stops itself (issue 15): its own munged socket, SLURM_CONF, state and spool folders
# and ports, under a temporary folder. Checks:
#  1. a 4-point sweep on Slurm gives the local engine's sweep.csv byte for byte, and every
#     point's files (summary, .gsf images, line profiles) equal the local engine's;
#  2. a point whose task dies (its afm sim killed) is run again in a second array and ends done;
#  3. Ctrl-C of the sweep leaves the array running, the same command again waits for that array
#     (no new one), and `afm sweep cancel DIR` cancels it: the waiting sweep ends with the
#     unfinished points failed as cancelled, none retried.
# Needs root (slurmd and a munge daemon; deploy/setup.sh installs slurmctld, slurmd,
# slurm-client and munge). Missing tools fail the test, never skip it.
#   tests/scan/slurm_sweep.sh AFM_BIN TEST_DATA_DIR
set -uo pipefail
afm="$(realpath "${1:?afm executable}")"
data="$(realpath "${2:?test data folder}")"
fail() { echo "FAIL: $*" >&2; exit 1; }
for t in slurmctld slurmd sbatch squeue scancel sinfo scontrol munged runuser; do
  command -v "$t" > /dev/null || fail "$t not found (deploy/setup.sh installs slurmctld slurmd slurm-client munge)"
done
[ "$(id -u)" -eq 0 ] || fail "needs root (slurmd runs the tasks as root here)"
[ -r /etc/munge/munge.key ] || fail "/etc/munge/munge.key missing (the munge package makes it)"

dir="$(mktemp -d /tmp/afm-slurm-XXXXXX)"
chmod 755 "$dir"
mkdir -p "$dir"/{munge,state,spool,log}
chown munge:munge "$dir/munge"
ctld_pid="" d_pid=""
cleanup() {
  SLURM_CONF="$dir/slurm.conf" scontrol shutdown > /dev/null 2>&1
  for p in $ctld_pid $d_pid; do
    for _ in $(seq 50); do kill -0 "$p" 2> /dev/null || break; sleep 0.1; done
    kill -9 "$p" 2> /dev/null
  done
  [ -f "$dir/munge/munged.pid" ] && kill "$(cat "$dir/munge/munged.pid")" 2> /dev/null
  if [ "${keep:-0}" = 1 ]; then echo "kept $dir"; else rm -rf "$dir"; fi
}
trap cleanup EXIT
keep=1  # until the end: a failure keeps the logs

runuser -u munge -- munged --socket="$dir/munge/munge.sock" --pid-file="$dir/munge/munged.pid" \
  --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed" || fail "munged did not start"

# Two free TCP ports for slurmctld and slurmd.
port_free() { ! ss -Htln "sport = :$1" 2> /dev/null | grep -q .; }
ctld_port="" d_port=""
for _ in $(seq 100); do
  p=$((20000 + RANDOM % 30000))
  if port_free "$p" && port_free $((p + 1)); then ctld_port=$p d_port=$((p + 1)); break; fi
done
[ -n "$ctld_port" ] || fail "no free port pair"
mem_mb=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2))
cat > "$dir/slurm.conf" << EOF
ClusterName=afmtest
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$d_port
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.sock
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MailProg=/bin/true
NodeName=localhost CPUs=2 RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -D > "$dir/log/slurmctld.out" 2>&1 &
ctld_pid=$!
slurmd -D > "$dir/log/slurmd.out" 2>&1 &
d_pid=$!
for _ in $(seq 100); do
  [ "$(sinfo -h -o %T 2> /dev/null)" = idle ] && break
  sleep 0.2
done
[ "$(sinfo -h -o %T 2> /dev/null)" = idle ] || { tail -5 "$dir"/log/*; fail "the Slurm node is not idle after 20 s"; }
echo "slurm: node idle (ports $ctld_port/$d_port)"

# 1. Slurm equals local.
cat > "$dir/sweep.json" << EOF
{"schema": "afm-sweep/1", "base": "$data/jobs/small-steps.json",
 "axes": [{"field": "/controller/params/ki", "values": [300, 700]}, {"field": "/seed", "values": [1, 2]}]}
EOF
"$afm" sweep "$dir/sweep.json" --out "$dir/slurm-out" --engine slurm --mem-mb 500 --time-min 10 --quiet ||
  fail "the sweep on Slurm failed: $(cat "$dir"/slurm-out/points/*/sim.log 2> /dev/null | tail -5)"
"$afm" sweep "$dir/sweep.json" --out "$dir/local-out" --quiet || fail "the local sweep failed"
cmp "$dir/slurm-out/sweep.csv" "$dir/local-out/sweep.csv" || fail "sweep.csv differs between the engines"
for p in "$dir"/local-out/points/p*; do
  n="$(basename "$p")"
  for f in "$p"/*; do
    b="$(basename "$f")"
    case "$b" in point.json | sim.log | task.json) continue ;; esac
    cmp -s "$f" "$dir/slurm-out/points/$n/$b" || fail "$n/$b differs between the engines"
  done
done
grep -q '"engine": "slurm"' "$dir/slurm-out/points/p00000/point.json" || fail "point.json does not name the engine"
echo "ok: 4 points on Slurm, table and point files equal the local engine's"

# 2. A task that dies is retried in a second array.
cat > "$dir/retry.json" << EOF
{"schema": "afm-sweep/1", "base": "$data/jobs/small-steps.json",
 "axes": [{"field": "/scan/lines", "values": [8, 256]}]}
EOF
"$afm" sweep "$dir/retry.json" --out "$dir/retry-out" --engine slurm --retries 1 --quiet > "$dir/retry.log" 2>&1 &
sweep_pid=$!
killed=0
for _ in $(seq 300); do
  if pkill -KILL -f "sim --job $dir/retry-out/points/p00001/point-job.json" 2> /dev/null; then killed=1; break; fi
  sleep 0.05
done
[ "$killed" = 1 ] || fail "point 1's afm sim never ran"
wait "$sweep_pid" || fail "the sweep with a retried point failed: $(cat "$dir/retry.log")"
[ -f "$dir/retry-out/slurm/attempt-2.points" ] || fail "no second array"
[ "$(cat "$dir/retry-out/slurm/attempt-2.points")" = 1 ] || fail "the second array holds $(cat "$dir/retry-out/slurm/attempt-2.points"), not point 1"
grep -q '"attempt": 2' "$dir/retry-out/points/p00001/point.json" || fail "point 1 not done in attempt 2"
grep -c ',done,' "$dir/retry-out/sweep.csv" | grep -qx 2 || fail "not both points done: $(cat "$dir/retry-out/sweep.csv")"
echo "ok: the killed point ran again in a second array and is done"

# 3. Ctrl-C leaves the array; the same command waits for it; afm sweep cancel cancels it.
cat > "$dir/long.json" << EOF
{"schema": "afm-sweep/1", "base": "$data/jobs/small-steps.json",
 "axes": [{"field": "/scan/lines", "values": [512, 513]}]}
EOF
"$afm" sweep "$dir/long.json" --out "$dir/long-out" --engine slurm --jobs 1 --quiet > "$dir/long1.log" 2>&1 &
sweep_pid=$!
for _ in $(seq 200); do [ -f "$dir/long-out/points/p00000/sim.log" ] && break; sleep 0.05; done
[ -f "$dir/long-out/points/p00000/sim.log" ] || fail "the long sweep's first task did not start"
kill -INT "$sweep_pid"
wait "$sweep_pid"
rc=$?
[ "$rc" = 130 ] || fail "Ctrl-C of the sweep: exit $rc, not 130: $(cat "$dir/long1.log")"
job="$(sed -n 's/.*"job_id": "\([0-9]*\)".*/\1/p' "$dir/long-out/slurm/array.json")"
[ -n "$job" ] || fail "no array.json after Ctrl-C"
[ -n "$(squeue -h -j "$job" -o %i)" ] || fail "the array $job stopped with the sweep"
"$afm" sweep "$dir/long.json" --out "$dir/long-out" --engine slurm --jobs 1 --quiet > "$dir/long2.log" 2>&1 &
sweep_pid=$!
sleep 1.5
[ ! -f "$dir/long-out/slurm/attempt-2.points" ] || fail "the resumed sweep submitted a new array instead of waiting"
grep -q "\"job_id\": \"$job\"" "$dir/long-out/slurm/array.json" || fail "the resumed sweep replaced the array $job"
"$afm" sweep cancel "$dir/long-out" || fail "afm sweep cancel failed"
wait "$sweep_pid"
rc=$?
[ "$rc" = 1 ] || fail "the cancelled sweep: exit $rc, not 1: $(cat "$dir/long2.log")"
[ ! -f "$dir/long-out/slurm/attempt-2.points" ] || fail "cancelled points were retried"
grep -q "cancelled (afm sweep cancel)" "$dir/long-out/points/p00001/point.json" || fail "point 1 not failed as cancelled"
for _ in $(seq 50); do [ -z "$(squeue -h -j "$job" -o %i 2> /dev/null)" ] && break; sleep 0.2; done
[ -z "$(squeue -h -j "$job" -o %i 2> /dev/null)" ] || fail "the array $job still queued after cancel"
"$afm" sweep cancel "$dir/long-out" > /dev/null 2>&1
[ $? = 1 ] || fail "a second cancel should find no array (exit 1)"
echo "ok: Ctrl-C left the array, the same command waited for it, afm sweep cancel cancelled it (no retry)"
keep=0
echo "PASS"
