#!/bin/sh
# tests/test_dev.sh - tools/dev's own interface: help without side effects, each job's
# package list (the demo needs no Slurm, clang, gnuplot or NanoVDB), bad jobs refused.
set -u
src="${SVO_SOURCE_DIR:-$(cd "$(dirname "$0")/.." && pwd)}"
dev="$src/tools/dev"
fails=0
ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; fails=$((fails + 1)); }
check() { d=$1; shift; if "$@"; then ok "$d"; else bad "$d"; fi; }

for c in demo build test bench fuzz setup; do
    out=$(SVO_BUILD_DIR=/nonexistent/build sh "$dev" "$c" --help 2>&1); rc=$?
    check "tools/dev $c --help: exit 0, the usage, nothing built" \
        sh -c '[ "$1" -eq 0 ] && printf "%s" "$2" | grep -q "tools/dev setup" && [ ! -e /nonexistent ]' _ $rc "$out"
done
demo=$(sh "$dev" setup demo --list)
for p in slurmctld slurmd munge clang gnuplot-nox libnanovdb-dev libclang-rt-14-dev; do
    check "setup demo does not install $p" sh -c 'case " $1 " in *" $2 "*) exit 1 ;; esac' _ "$demo" $p
done
for p in gcc cmake libopenvdb-dev libglfw3-dev libepoxy-dev libgl1-mesa-dri; do
    check "setup demo installs $p" sh -c 'case " $1 " in *" $2 "*) exit 0 ;; esac; exit 1' _ "$demo" $p
done
tst=$(sh "$dev" setup test --list)
for p in slurmctld munge libnanovdb-dev libopenvdb-tools jq gcc; do
    check "setup test installs $p" sh -c 'case " $1 " in *" $2 "*) exit 0 ;; esac; exit 1' _ "$tst" $p
done
check "setup fuzz installs clang's libFuzzer runtime" sh -c 'sh "$1" setup fuzz --list | grep -q libclang-rt-14-dev' _ "$dev"
sh "$dev" setup nosuch >/dev/null 2>&1
check "setup nosuch: exit 2" [ $? -eq 2 ]
sh "$dev" frobnicate >/dev/null 2>&1
check "an unknown command: exit 2" [ $? -eq 2 ]
echo "test_dev: $fails failed"
[ $fails -eq 0 ]
