#!/bin/sh
# tests/test_batch_slurm.sh - tools/batch-slurm.sh on a real single-node Slurm (Debian's
# slurmctld, slurmd and munge), started here on localhost in a temporary folder and
# stopped on exit: the job array's outputs must be the same bytes as tools/batch.mk's for
# the same manifest, a failing line included, and equal to the tools run by hand.
# Skips (77) when it cannot run a cluster: not root, or the packages missing (tools/dev
# setup installs them), or the daemons do not come up.
set -u
src="${SVO_SOURCE_DIR:-$(cd "$(dirname "$0")/.." && pwd)}"
bin="${SVO_BINARY_DIR:-$src/build}/bin"
skip() { echo "SKIP: $*"; exit 77; }
for t in svo-gen svo-pack svo-view; do [ -x "$bin/$t" ] || skip "$bin/$t not built"; done
[ "$(id -u)" -eq 0 ] || skip "a test Slurm cluster needs root (munged and slurmd as root)"
for c in munged slurmctld slurmd sbatch sinfo scontrol; do
    command -v $c >/dev/null || skip "$c not installed (tools/dev setup slurm installs slurmctld slurmd slurm-client munge)"
done
command -v make >/dev/null || skip "no make"

d=$(mktemp -d "${TMPDIR:-/tmp}/test_batch_slurm.XXXXXX") || exit 1
chmod 755 "$d"
export SLURM_CONF="$d/slurm.conf"
# The daemons run in the foreground as this script's children (so that a kill of the
# test's process tree takes them along); stop() ends them by their pids.
pids=""
stop() {
    if [ -n "$pids" ]; then
        timeout 5 squeue -h -o %i 2>/dev/null | xargs -r timeout 5 scancel >/dev/null 2>&1
        timeout 10 scontrol shutdown >/dev/null 2>&1
        for p in $pids; do
            n=0
            while kill -0 "$p" 2>/dev/null && [ $n -lt 50 ]; do
                [ $n -eq 20 ] && kill -TERM "$p" 2>/dev/null
                sleep 0.1; n=$((n + 1))
            done
            kill -KILL "$p" 2>/dev/null
        done
        wait 2>/dev/null
    fi
    rm -rf "$d"
}
trap stop EXIT
trap 'exit 130' INT TERM HUP
logs() { for f in "$d"/*.log "$d"/*.out; do [ -s "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }; done; }
fails=0
ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; fails=$((fails + 1)); }
check() { d_=$1; shift; if "$@"; then ok "$d_"; else bad "$d_"; fi; }

# Two free TCP ports (none listening on them in /proc/net/tcp{,6}).
port_free() {
    h=$(printf ':%04X ' "$1")
    ! grep -qi "$h" /proc/net/tcp /proc/net/tcp6 2>/dev/null
}
base=$(( (($$ * 7919) % 20000) + 30000 ))
while ! port_free $base || ! port_free $((base + 1)); do base=$((base + 2)); done

# munge: our own key, socket and files.
dd if=/dev/urandom of="$d/munge.key" bs=1024 count=1 2>/dev/null && chmod 400 "$d/munge.key"
munged -F --force --socket="$d/munge.sock" --key-file="$d/munge.key" --log-file="$d/munged.log" \
    --pid-file="$d/munged.pid" --seed-file="$d/munged.seed" >"$d/munged.out" 2>&1 &
pids="$!"
n=0
until [ -S "$d/munge.sock" ]; do
    n=$((n + 1)); kill -0 $pids 2>/dev/null && [ $n -lt 100 ] ||
        skip "munged did not start: $(tail -n 1 "$d/munged.log" "$d/munged.out" 2>/dev/null)"
    sleep 0.1
done
mkdir -p "$d/state" "$d/spool"
cat >"$SLURM_CONF" <<EOF
ClusterName=svotest
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$base
SlurmdPort=$((base + 1))
AuthType=auth/munge
AuthInfo=socket=$d/munge.sock
CredType=cred/munge
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/slurmctld.pid
SlurmdPidFile=$d/slurmd.pid
SlurmctldLogFile=$d/slurmctld.log
SlurmdLogFile=$d/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
ReturnToService=2
SlurmdParameters=config_overrides
MailProg=/bin/true
# sbatch --wait polls every 2 s while min_job_age / 3 <= 2, else every 8, then 32 s; a
# finished job's record must outlive a poll on a loaded machine: 6 s lost one under load 6
# ("Job 2 no longer found and exit code not found": --wait then exits 0).
MinJobAge=30
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=test Nodes=localhost Default=YES MaxTime=10 State=UP
EOF
slurmctld -D -i -f "$SLURM_CONF" >"$d/slurmctld.out" 2>&1 &
pids="$pids $!"
slurmd -D -N localhost -f "$SLURM_CONF" >"$d/slurmd.out" 2>&1 &
pids="$pids $!"
n=0
until [ "$(timeout 5 sinfo -h -n localhost -o %T 2>/dev/null)" = idle ]; do
    n=$((n + 1))
    for p in $pids; do kill -0 "$p" 2>/dev/null || { logs; skip "a Slurm daemon exited at start (logs above)"; }; done
    [ $n -lt 60 ] || { logs; skip "the node did not come up idle in 30 s (logs above)"; }
    sleep 0.5
done
echo "ok   single-node Slurm up on ports $base, $((base + 1)): $(sinfo -h -o '%P %D %T %C' | head -n 1)"

cat >"$d/m.manifest" <<'EOF'
# assets for the Slurm test
a: gen --res 32 --seed 1 --threshold 180
b: gen --res 32 --seed 2 --threshold 180 | pack --tolerance 2

c: gen --dims 48,32,40 --seed 3 --threshold 200 | pack --max-depth 4 | view --size 64x48
bad: gen --res 32 --no-such-option
d: gen --res 40 --seed 4 --threshold 170 --offset 100,0,0
EOF
names="a b c d"

# The make path.
timeout 60 make -f "$src/tools/batch.mk" MANIFEST="$d/m.manifest" OUT="$d/make" BIN="$bin" -j2 >"$d/make.log" 2>&1
mrc=$?
check "make: non-zero for the failing line (rc $mrc)" [ $mrc -ne 0 ]

# The Slurm path: the array and its summary, waiting for both.
t0=$(date +%s)
SVO_BIN="$bin" timeout 150 sh "$src/tools/batch-slurm.sh" submit "$d/m.manifest" "$d/slurm" -- --wait >"$d/submit.out" 2>"$d/submit.log"
rc=$?
echo "     batch-slurm.sh submit --wait: exit $rc after $(( $(date +%s) - t0 )) s; jobs $(cat "$d/submit.out")"
check "submit --wait: exit 1 (one asset failed)" [ $rc -eq 1 ]
check "the array covered manifest lines 2-3,5-7" grep -q 'manifest lines 2-3,5-7 ' "$d/submit.log"
ntask=$(find "$d/slurm/.batch" -name 'slurm-*_*.out' 2>/dev/null | wc -l)
check "5 array task logs ($ntask)" [ "$ntask" -eq 5 ]
for n in $names; do
    for e in svol svo png json; do
        check "$n.$e: Slurm's bytes = make's" cmp -s "$d/slurm/$n.$e" "$d/make/$n.$e"
    done
done
# And both the tools' bytes (so the two paths do not agree on something wrong).
"$bin/svo-gen" --dims 48,32,40 --seed 3 --threshold 200 -o "$d/c.svol" --quiet &&
    "$bin/svo-pack" "$d/c.svol" -o "$d/c.svo" --max-depth 4 --quiet &&
    "$bin/svo-view" --headless --cpu --size 64x48 --screenshot "$d/c.png" "$d/c.svo" >/dev/null 2>&1
for e in svol svo png; do check "c.$e: Slurm's bytes = the tools' by hand" cmp -s "$d/slurm/c.$e" "$d/c.$e"; done
mgen=$("$bin/svo-gen" --res 32 --no-such-option -o "$d/x.svol" 2>&1 | grep -v '^[[:space:]]*$' | tail -n 1)
check "bad: failed in Slurm with svo-gen's message ($mgen)" \
    grep -qF "m.manifest:6: bad: gen failed: $mgen" "$d/slurm/.batch/bad.gen.err"
check "summary.csv without times: Slurm's = make's" \
    [ "$(cut -d, -f1-13 "$d/slurm/summary.csv")" = "$(cut -d, -f1-13 "$d/make/summary.csv")" ]
check "summary.csv: 4 ok, 1 failed" [ "$(grep -c ',ok,' "$d/slurm/summary.csv")" -eq 4 ] &&
    [ "$(grep -c '^bad,failed,' "$d/slurm/summary.csv")" -eq 1 ]
check "summary.json: records without times equal" \
    [ "$(sed 's/"seconds": {[^}]*}//' "$d/slurm/summary.json")" = "$(sed 's/"seconds": {[^}]*}//' "$d/make/summary.json")" ]

if [ $fails -ne 0 ]; then
    echo "$fails check(s) failed"
    cat "$d/submit.log"; tail -n 5 "$d"/slurm/.batch/slurm-*.out; logs
    exit 1
fi
echo "all checks passed"
