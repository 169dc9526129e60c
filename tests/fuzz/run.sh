#!/bin/sh
# tests/fuzz/run.sh BUILD_DIR SECONDS - what `tools/dev fuzz [SECONDS]` runs.
#
# Builds the tests/fuzz harnesses with clang, libFuzzer, AddressSanitizer and
# UndefinedBehaviorSanitizer into BUILD_DIR (default build-fuzz), makes seed corpora from
# real files (small .svol/.svo made by this build's svo-gen and svo-pack, .vdb files from
# ../shared/testdata/vdb when present: read in place, never copied into the repository),
# and runs each harness for SECONDS. A crash, a leak, a timeout (one input over 25 s) or an
# out-of-memory (over 2.5 GiB) fails the run: the input lands in BUILD_DIR/artifacts/ and
# belongs, once fixed, in tests/fuzz/regressions/<harness>/. Prints one line per harness:
# executions, execs/s, corpus size, result; a failed one also the lines of its log that
# say why (a report without a stack frame included: nothing here may end the script early).
# SVO_FUZZ_HARNESSES (default: all of them, "svo svol options traverse vdb") picks which run:
#   SVO_FUZZ_HARNESSES=vdb tools/dev fuzz 600      # the OpenVDB bridge alone, ten minutes
set -eu
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:-$root/build-fuzz}
seconds=${2:-60}
jobs=$(nproc 2>/dev/null || echo 2)

cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_C_FLAGS=-fsanitize=fuzzer-no-link -DCMAKE_CXX_FLAGS=-fsanitize=fuzzer-no-link \
    -DSVO_SANITIZE=ON -DSVO_FUZZ=ON -DSVO_WERROR=OFF >/dev/null
harnesses="${SVO_FUZZ_HARNESSES:-svo svol options traverse vdb}"
for h in $harnesses; do
    case " svo svol options traverse vdb " in
    *" $h "*) ;;
    *) echo "tests/fuzz/run.sh: no harness '$h' (svo svol options traverse vdb)" >&2; exit 2 ;;
    esac
done
targets="svo-gen svo-pack"
for h in $harnesses; do targets="$targets fuzz_$h"; done
# shellcheck disable=SC2086
cmake --build "$build" -j "$jobs" --target $targets >/dev/null

bin="$build/bin"
seeds="$build/seeds"
rm -rf "$seeds"
mkdir -p "$seeds" "$build/artifacts"
for h in svo svol options traverse vdb; do mkdir -p "$seeds/$h" "$build/corpus/$h"; done

# .svol and .svo seeds: small, odd-shaped, empty, raw and compressed, lossy and coarse.
# (The tools are this ASan build's: leak checks of their own are not the point here.)
export ASAN_OPTIONS=detect_leaks=0
g="$bin/svo-gen" p="$bin/svo-pack" s="$seeds"
"$g" --res 16 -q -o "$s/svol/a.svol"
"$g" --dims 9,17,5 --threshold 150 --seed 3 -q -o "$s/svol/b.svol"
"$g" --res 8 --threshold 100000 -q -o "$s/svol/empty.svol"
"$g" --dims 24,8,12 --low 0 --high 400 --threshold 0 -q -o "$s/svol/full.svol"
for v in a b full; do
    "$p" "$s/svol/$v.svol" -q -o "$s/svo/$v.svo"
    "$p" "$s/svol/$v.svol" -q --raw -o "$s/svo/$v-raw.svo"
    "$p" "$s/svol/$v.svol" -q --zlib -o "$s/svo/$v-zlib.svo"
done
"$p" "$s/svol/a.svol" -q --max-depth 2 -o "$s/svo/a-lod.svo"
"$p" "$s/svol/full.svol" -q --tolerance 50 --raw -o "$s/svo/full-lossy-raw.svo"
"$p" "$s/svol/empty.svol" -q --raw -o "$s/svo/empty-raw.svo"
# traverse: byte 0 = depth - 1, 12 ray bytes, then a packed array (a raw .svo's payload).
i=0
for f in "$s"/svo/*-raw.svo; do
    for d in 1 3 4 15 19; do
        i=$((i + 1))
        { printf "\\$(printf %o "$d")"; printf 'ray-0123456\001'; tail -c +257 "$f"; } >"$s/traverse/t$i"
    done
done
# options: byte 0 picks the parser and range, the rest is the text.
n=0
for t in 0 0100 x1,2,3 1e308 -0 nan inf 0x1f 1,2 ,,, 9999999999999999999 " 5" 3e-7 a.b/c.svo; do
    for sel in 0 1 2 3 4 5 6 7 10 27 51; do
        n=$((n + 1))
        { printf "\\$(printf %o "$sel")"; printf '%s' "$t"; } >"$s/options/o$n"
    done
done
# vdb: the shared real files (linked, not copied), plus one this build exports.
if [ -d "$root/../shared/testdata/vdb" ]; then
    for f in "$root"/../shared/testdata/vdb/*.vdb; do [ -f "$f" ] && ln -s "$f" "$s/vdb/"; done
fi
"$g" --res 12 -q -o "$s/vdb/gen.vdb" 2>/dev/null || rm -f "$s/vdb/gen.vdb"
unset ASAN_OPTIONS

# Every harness for SECONDS. Leaks are on (libFuzzer's default under ASan).
export ASAN_OPTIONS="allocator_may_return_null=1:detect_stack_use_after_return=0"
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS="suppressions=$root/tests/sanitize/lsan.supp:print_suppressions=0"
failed=0
for h in $harnesses; do
    exe="$bin/fuzz_$h"
    [ -x "$exe" ] || { echo "fuzz $h: not built (its library is not part of this build)"; continue; }
    log="$build/fuzz_$h.log"
    rm -f "$build/artifacts/$h-"*
    rc=0
    # Every harness alike, vdb included: its OpenVDB reads run in sandboxed children
    # (issue 17), so whatever OpenVDB does with a forged file comes back to the harness as
    # an error, and any crash, leak or timeout libFuzzer sees is the parent's: a failure.
    "$exe" -max_total_time="$seconds" -timeout=25 -rss_limit_mb=2560 -print_final_stats=1 \
        -artifact_prefix="$build/artifacts/$h-" "$build/corpus/$h" "$seeds/$h" \
        >"$log" 2>&1 || rc=$?
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
    units=$(find "$build/corpus/$h" -type f | wc -l)
    if [ "$rc" -eq 0 ]; then
        echo "fuzz $h: ${execs:-?} executions in ${seconds} s (${rate:-?}/s), corpus $units inputs: no crash"
    else
        failed=$((failed + 1))
        echo "fuzz $h: FAILED (exit $rc) after ${execs:-?} executions; log $log:"
        grep -h -E "ERROR|SUMMARY|Test unit written|==[0-9]+==|runtime error" "$log" \
            "$build/artifacts/$h-"*.log 2>/dev/null | head -n 12
    fi
done
[ "$failed" -eq 0 ] || { echo "tools/dev fuzz: $failed harness(es) failed" >&2; exit 1; }
