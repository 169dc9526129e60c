#!/bin/sh
# tools/bench/bench_batch.sh BUILD_DIR [--quick] - called by `tools/bench/bench.sh BUILD_DIR batch`.
# tools/batch.mk on 16 thesis-smoke assets at 128^3 (seeds 1..16, gen -> pack -> CPU
# thumbnail), from scratch each time: wall time with make -j1 against -j2. Two -j2 rows:
# the tools' own threads left at their default (every core) and pinned to 1 (THREADS=1),
# since svo-gen and svo-view already spread over the cores on their own. The outputs of
# every run are checked to be the same bytes. --quick: 4 assets. A benchmark, not a test.
set -eu
build=$1
shift
n=16
for a in "$@"; do
    case "$a" in
    --quick) n=4 ;;
    *) echo "bench_batch: unknown argument '$a' (--quick)" >&2; exit 2 ;;
    esac
done
root=$(cd "$(dirname "$0")/.." && pwd)
bin="$build/bin"
work="${SVO_BENCH_DIR:-$build/bench}/batch"
rm -rf "$work"
mkdir -p "$work"
i=1
while [ $i -le $n ]; do
    echo "seed$i: gen --res 128 --seed $i"
    i=$((i + 1))
done >"$work/bench.manifest"
thumbs=no
[ -x "$bin/svo-view" ] && thumbs=yes

now() { date +%s.%N; }
# run LABEL JOBS THREADS: one build from scratch; prints a row.
run() {
    out="$work/$1"
    t0=$(now)
    make -s -f "$root/tools/batch.mk" MANIFEST="$work/bench.manifest" OUT="$out" BIN="$bin" \
        THUMBNAILS=$thumbs THREADS="$3" -j"$2" >"$work/$1.log" 2>&1 ||
        { echo "bench_batch: make failed, see $work/$1.log" >&2; exit 1; }
    t1=$(now)
    # Sum of the stages' own seconds (the summary's last 3 columns).
    awk -F, -v l="$1" -v j="$2" -v th="${3:-all}" -v t0="$t0" -v t1="$t1" -v base="${base:-0}" '
        NR > 1 { g += $14; p += $15; v += $16 }
        END { w = t1 - t0; printf "%-10s %4s %8s | %8.2f %8.2f | %8.2f %8.2f %8.2f\n",
              l, j, th, w, (base > 0 ? base / w : 1), g, p, v }' "$out/summary.csv"
    [ -n "${base:-}" ] || base=$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')
}

echo "== batch: tools/batch.mk, $n assets at 128^3 (thesis noise, seeds 1..$n), thumbnails: $thumbs"
cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)
echo "machine: $cpu, $(nproc) cores; load average before: $(cut -d' ' -f1-3 /proc/loadavg); $(date -u +%Y-%m-%d)"
printf '%-10s %4s %8s | %8s %8s | %8s %8s %8s\n' run jobs threads wall_s speedup gen_s pack_s thumb_s
base=""
run j1 1 ""
run j2 2 ""
run j2-t1 2 1
same=yes
for f in "$work/j1"/*.svo "$work/j1"/*.svol "$work/j1"/*.png; do
    [ -e "$f" ] || continue
    b=$(basename "$f")
    cmp -s "$f" "$work/j2/$b" && cmp -s "$f" "$work/j2-t1/$b" || same="NO ($b differs)"
done
echo "speedup = j1's wall time / this run's; gen_s, pack_s, thumb_s: the stages' own seconds"
echo "summed over the assets; threads: svo-gen/svo-view --threads (all: their default)."
echo "outputs of the three runs the same bytes: $same"
rm -rf "$work/j1" "$work/j2" "$work/j2-t1"
