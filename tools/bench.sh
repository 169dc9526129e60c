#!/bin/sh
# tools/bench.sh BUILD_DIR [core|noise|vdb|view|batch|accuracy|all] [--quick|--full] - called by `tools/dev bench`.
# Benchmarks, not tests: figures go to stdout as tables; nothing here passes or fails on
# speed. `core`: svo-gen and svo-pack at 32^3..512^3 with the thesis's noise parameters,
# beside the thesis's Table 3.1.
set -eu
build=$1
shift
what=all
quick=0
full=0
for a in "$@"; do
    case "$a" in
    --quick) quick=1 ;;
    --full) full=1 ;;
    core|noise|vdb|view|batch|accuracy|all) what=$a ;;
    *) echo "bench: unknown argument '$a' (core|noise|vdb|view|batch|accuracy|all, --quick, --full)" >&2; exit 2 ;;
    esac
done
bin="$build/bin"
work="${SVO_BENCH_DIR:-$build/bench}"
mkdir -p "$work"

# jget FIELD < json: the value of a top-level scalar field of our tools' --json output.
jget() { sed -n "s/.*\"$1\": *\([^,}]*\).*/\1/p" | head -n 1; }

machine() {
    cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)
    echo "machine: $cpu, $(nproc) cores, $(free -g | awk '/^Mem:/ {print $2}') GiB; $(date -u +%Y-%m-%d)"
}

core() {
    sizes="32 64 128 256 512"
    [ $quick -eq 1 ] && sizes="32 64 128"
    echo "== core: svo-gen + svo-pack, thesis noise (8 octaves, persistence 1, scale 0.0015, -70..400)"
    machine
    echo "load: $(cut -d' ' -f1-3 /proc/loadavg) (1/5/15 min) at the start"
    printf '%5s | %8s %8s %8s | %8s %7s | %8s %8s %7s %7s %4s | %12s %12s %9s | %9s %9s %12s\n' \
        res gen_s pack_s build_s rss_MiB rss/io ref_s ref_MiB ref/pk refm/pk same array_ints skipped empty% \
        thesis_oct thesis_arr thesis_ints
    for n in $sizes; do
        case $n in
        32) t_oct=0.126 t_arr=0.145 t_ints=27352 ;;
        64) t_oct=0.947 t_arr=3.736 t_ints=189312 ;;
        128) t_oct=6.802 t_arr=9.832 t_ints=1125912 ;;
        256) t_oct=48.855 t_arr=39.020 t_ints=5031160 ;;
        512) t_oct=334.720 t_arr=853.710 t_ints=18436176 ;;
        esac
        g=$("$bin/svo-gen" --res "$n" -o "$work/bench$n.svol" --json --quiet)
        p=$("$bin/svo-pack" "$work/bench$n.svol" -o "$work/bench$n.svo" --json --quiet)
        # The reference pack (svo-pack-reference: the thesis's naive build, one thread) on
        # the same file in the same run; its .svo must be svo-pack's, byte for byte.
        r=$("$bin/svo-pack-reference" "$work/bench$n.svol" -o "$work/bench$n-ref.svo" --json --quiet)
        same=no
        cmp -s "$work/bench$n.svo" "$work/bench$n-ref.svo" && same=yes
        io=$(($(wc -c <"$work/bench$n.svol") + $(wc -c <"$work/bench$n.svo")))
        gen_s=$(echo "$g" | jget gen_seconds)
        rd=$(echo "$p" | jget read_seconds)
        bu=$(echo "$p" | jget build_seconds)
        fl=$(echo "$p" | jget flatten_seconds)
        wr=$(echo "$p" | jget write_seconds)
        ints=$(echo "$p" | jget ints)
        skipped=$(echo "$p" | jget skipped)
        voxels=$(echo "$p" | jget voxels)
        rss=$(echo "$p" | jget peak_rss_bytes)
        r_s=$(awk -v a="$(echo "$r" | jget read_seconds)" -v b="$(echo "$r" | jget build_seconds)" \
            -v c="$(echo "$r" | jget flatten_seconds)" -v d="$(echo "$r" | jget write_seconds)" \
            'BEGIN { print a + b + c + d }')
        r_rss=$(echo "$r" | jget peak_rss_bytes)
        awk -v n="$n" -v g="$gen_s" -v rd="$rd" -v bu="$bu" -v fl="$fl" -v wr="$wr" -v ints="$ints" \
            -v sk="$skipped" -v vx="$voxels" -v rss="$rss" -v io="$io" -v rs="$r_s" -v rr="$r_rss" \
            -v same="$same" -v to="$t_oct" -v ta="$t_arr" -v ti="$t_ints" 'BEGIN {
            pk = rd + bu + fl + wr
            printf "%5d | %8.3f %8.3f %8.3f | %8.1f %7.2f | %8.3f %8.1f %7.1f %7.1f %4s | %12d %12d %8.1f%% | %9.3f %9.3f %12d\n",
                n, g, pk, bu + fl, rss / 1048576, rss / io, rs, rr / 1048576, rs / pk, rr / rss, same,
                ints, sk, 100 * sk / vx, to, ta, ti }'
        rm -f "$work/bench$n.svol" "$work/bench$n.svo" "$work/bench$n-ref.svo"
    done
    echo "load: $(cut -d' ' -f1-3 /proc/loadavg) (1/5/15 min) at the end"
    echo "pack_s = svo-pack's read + build + write (zlib); build_s = its first pass (build +"
    echo "layout), beside the thesis's 'octree' + 'array' columns (svo-pack makes the array while"
    echo "it writes, so the flattening is inside pack_s); rss = svo-pack's peak memory (process"
    echo "RSS), rss/io = that over the .svol read plus the .svo written. ref = svo-pack-reference,"
    echo "the thesis's naive build (one thread) in the same run: ref_s its read + build + flatten"
    echo "+ write, ref/pk and refm/pk its time and memory over svo-pack's; same = its .svo is"
    echo "svo-pack's byte for byte."
}

# The OpenVDB bridge on 256^3 thesis noise, OpenVDB's own write/read of the grid as anchor.
vdb() {
    if [ ! -x "$bin/bench_vdb" ]; then echo "bench: bench_vdb not built (no OpenVDB bridge)"; return 0; fi
    echo "== vdb: import/export of 256^3 thesis noise against OpenVDB's own file I/O"
    machine
    "$bin/svo-gen" --res 256 -q -o "$work/vdb256.svol"
    "$bin/bench_vdb" "$work/vdb256.svol"
    rm -f "$work/vdb256.svol"
}

# svo-gen's noise kernels: evaluations per second per kernel and thread count.
noise() {
    echo "== noise: thesis octave noise, evaluations/s per kernel and thread count"
    machine
    if [ $quick -eq 1 ]; then "$bin/bench_noise" --quick; else "$bin/bench_noise"; fi
}

case $what in
core) core ;;
vdb) vdb ;;
noise) noise ;;
batch) sh "$(dirname "$0")/bench_batch.sh" "$build" $([ $quick -eq 1 ] && echo --quick) ;;
# Speed against accuracy (tools/bench_accuracy.sh; not part of all: minutes): --full adds 512^3.
accuracy) sh "$(dirname "$0")/bench_accuracy.sh" "$build" $([ $full -eq 1 ] && echo --full) ;;
view)
    if [ $quick -eq 1 ]; then "$(dirname "$0")/bench_view.sh" "$build" --quick; else "$(dirname "$0")/bench_view.sh" "$build"; fi
    ;;
all)
    core
    echo; noise
    echo; vdb
    if [ -x "$(dirname "$0")/bench_view.sh" ] && [ -x "$bin/svo-view" ]; then
        echo
        if [ $quick -eq 1 ]; then "$(dirname "$0")/bench_view.sh" "$build" --quick; else "$(dirname "$0")/bench_view.sh" "$build"; fi
    fi
    echo; sh "$(dirname "$0")/bench_batch.sh" "$build" $([ $quick -eq 1 ] && echo --quick)
    ;;
esac
