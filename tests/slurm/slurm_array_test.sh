#!/usr/bin/env bash
# cannula batch on a real Slurm (docs/batch.md, "Beyond one machine"):
# starts a single-node cluster on this machine (munged, slurmctld, slurmd,
# every file in a temporary folder, nothing under /etc touched), then
#
#   1. submits scripts/batch.slurm as a 3-task job array over a generated
#      manifest, merges the shards as docs/batch.md does and compares the
#      result row for row with a one-process `cannula batch` (time_s apart);
#   2. cancels a shard's job (scancel) once it has written rows to its
#      .partial file, resubmits it with CANNULA_RESUME=1 and checks that the
#      rows written before the cancel were kept (byte for byte), the rest
#      planned, and the shard equals a one-process run of that shard.
#
#   bash tests/slurm/slurm_array_test.sh CANNULA_BINARY
#
# Needs root and Debian's slurmctld, slurmd, slurm-client and munge
# (scripts/debian-packages.txt). Exits 77 (ctest: skipped) with the reason
# when it is not root, a program is missing or the daemons do not come up;
# with CANNULA_REQUIRE_SLURM=1 those are failures instead. Every wait has a
# timeout, and the daemons and jobs are stopped and the folder removed on
# every exit (CANNULA_SLURM_TEST_KEEP=1 keeps the folder: logs, results).
set -euo pipefail

cannula=${1:?usage: slurm_array_test.sh CANNULA_BINARY}
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
job_script="$top/scripts/batch.slurm"
start_time=$SECONDS

log() { echo "[slurm-test $((SECONDS - start_time))s] $*"; }
fail() { echo "[slurm-test] FAILED: $*" >&2; exit 1; }
skip() {
  if [ "${CANNULA_REQUIRE_SLURM:-0}" = 1 ]; then fail "Slurm required (CANNULA_REQUIRE_SLURM=1): $*"; fi
  echo "[slurm-test] SKIPPED: $*"
  exit 77
}

[ -x "$cannula" ] || fail "no cannula executable at '$cannula'"
cannula=$(cd "$(dirname "$cannula")" && pwd)/$(basename "$cannula")
[ -f "$job_script" ] || fail "no job script $job_script"
[ "$(id -u)" -eq 0 ] || skip "needs root (munged and slurmd run as root here)"
for p in munged slurmctld slurmd sbatch squeue scancel sinfo python3; do
  command -v "$p" >/dev/null ||
    skip "'$p' not found: apt-get install slurmctld slurmd slurm-client munge (scripts/debian-packages.txt)"
done

tmp=$(mktemp -d /tmp/cannula-slurm.XXXXXX)
chmod 0700 "$tmp"
export SLURM_CONF="$tmp/etc/slurm.conf"
munged_pid="" slurmctld_pid="" slurmd_pid=""

# Processes started by this test's cluster: slurmd and sbatch run with $mark
# in their environment (not this shell's), and so do what they start
# (slurmstepd, the jobs' shells and cannula).
mark="CANNULA_SLURM_TEST=$tmp"
ours() {
  grep -lzxF "$mark" /proc/[0-9]*/environ 2>/dev/null | sed 's|^/proc/\([0-9]*\)/environ$|\1|'
  return 0
}
alive() { [ -n "$1" ] && kill -0 "$1" 2>/dev/null; }
stop() {  # pid...: TERM, then KILL after 10 s
  local p i
  for p in "$@"; do alive "$p" && kill -TERM "$p" 2>/dev/null; done
  for i in $(seq 100); do
    local any=0
    for p in "$@"; do alive "$p" && any=1; done
    [ "$any" -eq 0 ] && return 0
    sleep 0.1
  done
  for p in "$@"; do alive "$p" && kill -KILL "$p" 2>/dev/null; done
  return 0
}
cleanup() {
  local code=$?
  set +e
  if alive "$slurmctld_pid"; then
    scancel --quiet $(squeue -h -o %A 2>/dev/null) 2>/dev/null
    for _ in $(seq 50); do [ -z "$(squeue -h 2>/dev/null)" ] && break; sleep 0.2; done
  fi
  stop $slurmd_pid $slurmctld_pid
  stop $(ours)
  stop $munged_pid
  if [ "$code" -ne 0 ] && [ "$code" -ne 77 ]; then
    for f in "$tmp"/log/*.log "$tmp"/jobs/*.out; do
      [ -f "$f" ] && { echo "--- last lines of $f"; tail -n 15 "$f"; }
    done
  fi
  if [ "${CANNULA_SLURM_TEST_KEEP:-0}" = 1 ]; then
    log "cleaned up (daemons stopped; $tmp kept: CANNULA_SLURM_TEST_KEEP=1)"
  else
    rm -rf "$tmp"
    log "cleaned up (daemons stopped, $tmp removed)"
  fi
  exit "$code"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

mkdir -p "$tmp"/{etc,munge,state,spool,log,jobs,data}
tail_logs() { local f; for f in "$@"; do [ -f "$f" ] && { echo "--- $f:"; tail -n 20 "$f"; }; done; return 0; }

# --- munge: its own key, socket, pid, seed and log in the folder
dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 status=none
chmod 0400 "$tmp/munge/munge.key"
socket="$tmp/munge/munge.socket"
munged -F --force --key-file="$tmp/munge/munge.key" --socket="$socket" \
  --pid-file="$tmp/munge/munged.pid" --seed-file="$tmp/munge/munged.seed" \
  --log-file="$tmp/log/munged.log" >>"$tmp/log/munged.log" 2>&1 &
munged_pid=$!
for _ in $(seq 50); do [ -S "$socket" ] && break; alive "$munged_pid" || break; sleep 0.1; done
if ! [ -S "$socket" ]; then
  tail_logs "$tmp/log/munged.log"
  skip "munged did not start within 5 s (log above)"
fi
log "munged up (pid $munged_pid, socket $socket)"

# --- slurm.conf: this host as the only node, as slurmd -C sees it
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
node_line=$(slurmd -C 2>/dev/null | head -n 1)
case $node_line in
  NodeName=*) ;;
  *) skip "slurmd -C did not describe this node: '$node_line'" ;;
esac
node=$(sed 's/^NodeName=\([^ ]*\).*/\1/' <<<"$node_line")
cat >"$SLURM_CONF" <<EOF
ClusterName=cannulatest
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
MinJobAge=600
KillWait=5
$node_line NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF

slurmctld -D -i -f "$SLURM_CONF" >>"$tmp/log/slurmctld.out" 2>&1 &
slurmctld_pid=$!
env "$mark" slurmd -D -f "$SLURM_CONF" >>"$tmp/log/slurmd.out" 2>&1 &
slurmd_pid=$!
state=""
for _ in $(seq 150); do
  state=$(sinfo -h -n "$node" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  alive "$slurmctld_pid" && alive "$slurmd_pid" || break
  sleep 0.2
done
if [ "$state" != idle ]; then
  tail_logs "$tmp/log/slurmctld.out" "$tmp/log/slurmctld.log" "$tmp/log/slurmd.out" "$tmp/log/slurmd.log"
  skip "the single-node Slurm did not come up within 30 s (node state '${state:-none}'; logs above)"
fi
log "slurmctld (pid $slurmctld_pid) and slurmd (pid $slurmd_pid) up: node $node idle; $(sinfo -h -o '%P %c CPUs')"

# Compares two results files row for row; every key but time_s must be equal.
compare() {  # expected actual what
  python3 - "$1" "$2" "$3" <<'PY'
import json, sys
expected_file, actual_file, what = sys.argv[1:]
def rows(f):
    with open(f) as h:
        return [json.loads(line) for line in h if line.strip()]
e, a = rows(expected_file), rows(actual_file)
if len(e) != len(a):
    sys.exit(f"{what}: {len(a)} rows, expected {len(e)}")
for i, (x, y) in enumerate(zip(e, a)):
    x.pop("time_s", None); y.pop("time_s", None)
    if x != y:
        keys = sorted(k for k in set(x) | set(y) if x.get(k) != y.get(k))
        sys.exit(f"{what}: row {i} (job {x.get('job')}) differs in {keys}: "
                 f"expected {[x.get(k) for k in keys]}, got {[y.get(k) for k in keys]}")
ok = sum(r["status"] == "success" for r in e)
print(f"{what}: {len(a)} rows equal to the one-process run (every key but time_s; {ok} successes)")
PY
}
count() { if [ -f "$1" ]; then grep -c '' "$1" || true; else echo 0; fi; }
# Submits a job (sbatch args...) and waits for it, at most 90 s (polling
# squeue: sbatch --wait's own polling backs off to tens of seconds); prints
# the job id; fails unless every task COMPLETED (exit code 0).
submit() {
  local job states
  job=$(env "$mark" sbatch --parsable --cpus-per-task=1 --time=00:05:00 \
          --output="$tmp/jobs/job-%A_%a.out" "$@") || fail "sbatch $* failed: '$job'"
  job=${job%%;*}
  wait_gone "$job" 90
  states=$(squeue -h -j "$job" -t all -o '%i %T' 2>/dev/null | sort | tr '\n' ' ')
  grep -qvE '^([^ ]+ COMPLETED )+$' <<<"$states" && fail "job $job ended as: $states"
  echo "$job"
}
wait_gone() {  # job seconds: until the job is neither pending nor running
  local i
  for ((i = 0; i < $2 * 5; i++)); do
    [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0
    sleep 0.2
  done
  fail "job $1 still pending or running after $2 s: $(squeue -h -j "$1" -o '%i %T %r' 2>/dev/null | tr '\n' ' ')"
}
export CANNULA="$cannula" CANNULA_TIME_LIMIT=600

# --- 1. a 3-task array, merged, against one process
data="$tmp/data/array"
"$cannula" generate paper -o "$data" --targets 6 --environments 2 --seed 3 --quiet
manifest="$data/manifest.txt"
results="$tmp/results"
log "manifest $manifest: 2 environments x 6 targets = 12 jobs, 3 shards"
job=$(CANNULA_MANIFEST="$manifest" CANNULA_RESULTS="$results" CANNULA_SHARDS=3 \
      submit --array=0-2 "$job_script")
log "job array $job done: $(squeue -h -j "$job" -t all -o '%i %T' 2>/dev/null | sort | tr '\n' ' ')"
for i in 0 1 2; do
  n=$(count "$results/shard-$i.jsonl")
  want=0
  for ((j = i; j < 12; j += 3)); do want=$((want + 1)); done
  [ "$n" -eq "$want" ] || fail "shard $i: $n rows in $results/shard-$i.jsonl, expected $want"
  [ ! -e "$results/shard-$i.jsonl.partial" ] || fail "shard $i left its .partial file"
  log "shard $i/3: $n rows ($(grep -h 'targets planned' "$tmp/jobs/job-${job}_$i.out" | sed 's/^cannula batch: //'))"
done
# The merge, exactly as docs/batch.md gives it (the shards' planner flags:
# batch.slurm's --time-limit 600).
cat "$results"/shard-*.jsonl >"$results/all.jsonl"
cp "$results/all.jsonl" "$tmp/concatenated.jsonl"
merge_log=$("$cannula" batch --manifest "$manifest" --time-limit 600 --resume -o "$results/all.jsonl" 2>&1) ||
  fail "the merge failed: $merge_log"
log "merge: ${merge_log##*cannula batch: }"
grep -q '0 targets planned.*12 kept' <<<"$merge_log" || fail "the merge planned targets the shards should have delivered: $merge_log"
# Kept, not replanned: the merged rows are the shards' rows, time_s included.
python3 - "$tmp/concatenated.jsonl" "$results/all.jsonl" <<'PY' || fail "the merged rows are not the shards' rows"
import sys
a = sorted(open(sys.argv[1]).read().splitlines())
b = sorted(open(sys.argv[2]).read().splitlines())
sys.exit(0 if a == b else "the merged file's lines are not the shards' lines")
PY
"$cannula" batch --manifest "$manifest" --threads 1 --time-limit 600 --quiet -o "$tmp/one-process.jsonl"
compare "$tmp/one-process.jsonl" "$results/all.jsonl" "merged shards" || fail "merged shards differ from the one-process run"

# --- 2. a shard cancelled mid-run, completed with --resume
data="$tmp/data/cancel"
"$cannula" generate paper -o "$data" --targets 60 --environments 3 --seed 5 --quiet
manifest="$data/manifest.txt"
results="$tmp/results-cancel"
out="$results/shard-1.jsonl"
total=60  # jobs 1, 4, ..., 178 of 180
log "manifest $manifest: 3 environments x 60 targets = 180 jobs; shard 1/3 ($total targets) to be cancelled"
job=$(CANNULA_MANIFEST="$manifest" CANNULA_RESULTS="$results" CANNULA_SHARDS=3 \
      env "$mark" sbatch --parsable --array=1 --cpus-per-task=1 --time=00:05:00 \
        --output="$tmp/jobs/job-%A_%a.out" "$job_script")
job=${job%%;*}
for _ in $(seq 300); do
  [ "$(count "$out.partial")" -ge 3 ] && break
  [ -e "$out" ] && break
  [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && [ "$(count "$out.partial")" -eq 0 ] && [ -e "$tmp/jobs/job-${job}_1.out" ] &&
    fail "job $job ended before writing a row"
  sleep 0.1
done
[ -e "$out" ] && fail "shard 1 finished before it could be cancelled (make its share bigger)"
[ "$(count "$out.partial")" -ge 3 ] || fail "shard 1 wrote fewer than 3 rows to $out.partial within 30 s"
scancel "$job"
wait_gone "$job" 30
[ ! -e "$out" ] || fail "a cancelled shard published $out"
kept=$(count "$out.partial")
cp "$out.partial" "$tmp/before-resume.jsonl"
log "job $job cancelled (state $(squeue -h -j "$job" -t all -o %T 2>/dev/null | head -n 1)): $kept of $total rows in $(basename "$out").partial"
[ "$kept" -lt "$total" ] || fail "the cancelled shard had already planned every target"
job=$(CANNULA_MANIFEST="$manifest" CANNULA_RESULTS="$results" CANNULA_SHARDS=3 CANNULA_RESUME=1 \
      submit --array=1 "$job_script")
summary=$(grep -h 'targets planned' "$tmp/jobs/job-${job}_1.out" | sed 's/^cannula batch: //')
log "resubmitted with CANNULA_RESUME=1 as job $job: $summary"
[ ! -e "$out.partial" ] || fail "the resumed shard left $out.partial"
grep -q "$((total - kept)) targets planned.* $kept kept from an earlier run" <<<"$summary" ||
  fail "the resumed shard did not keep the $kept earlier rows and plan the other $((total - kept)): '$summary'"
python3 - "$tmp/before-resume.jsonl" "$out" <<'PY' || fail "rows written before the cancel were not kept as they were"
import sys
before = open(sys.argv[1]).read().splitlines()
after = set(open(sys.argv[2]).read().splitlines())
missing = [l for l in before if l not in after]
sys.exit(f"{len(missing)} of {len(before)} earlier rows changed or lost" if missing else 0)
PY
"$cannula" batch --manifest "$manifest" --shard 1/3 --threads 1 --time-limit 600 --quiet -o "$tmp/one-shard.jsonl"
compare "$tmp/one-shard.jsonl" "$out" "cancelled and resumed shard 1/3" ||
  fail "the resumed shard differs from a one-process run of shard 1/3"
log "PASSED in $((SECONDS - start_time)) s"
