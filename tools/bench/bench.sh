#!/bin/sh
# tools/bench/bench.sh BUILD_DIR [core|noise|vdb|view|traversal|peers|batch|accuracy|lod|all] [--quick|--full] - called by `tools/dev bench`.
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
    core|noise|vdb|view|traversal|peers|batch|accuracy|lod|all) what=$a ;;
    *) echo "bench: unknown argument '$a' (core|noise|vdb|view|traversal|peers|batch|accuracy|lod|all, --quick, --full)" >&2; exit 2 ;;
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
        wr=$(echo "$p" | jget write_seconds)
        ints=$(echo "$p" | jget ints)
        skipped=$(echo "$p" | jget empty_voxels)
        voxels=$(echo "$p" | jget voxels)
        rss=$(echo "$p" | jget peak_rss_bytes)
        r_s=$(awk -v a="$(echo "$r" | jget read_seconds)" -v b="$(echo "$r" | jget build_seconds)" \
            -v c="$(echo "$r" | jget flatten_seconds)" -v d="$(echo "$r" | jget write_seconds)" \
            'BEGIN { print a + b + c + d }')
        r_rss=$(echo "$r" | jget peak_rss_bytes)
        awk -v n="$n" -v g="$gen_s" -v rd="$rd" -v bu="$bu" -v wr="$wr" -v ints="$ints" \
            -v sk="$skipped" -v vx="$voxels" -v rss="$rss" -v io="$io" -v rs="$r_s" -v rr="$r_rss" \
            -v same="$same" -v to="$t_oct" -v ta="$t_arr" -v ti="$t_ints" 'BEGIN {
            pk = rd + bu + wr
            printf "%5d | %8.3f %8.3f %8.3f | %8.1f %7.2f | %8.3f %8.1f %7.1f %7.1f %4s | %12d %12d %8.1f%% | %9.3f %9.3f %12d\n",
                n, g, pk, bu, rss / 1048576, rss / io, rs, rr / 1048576, rs / pk, rr / rss, same,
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

# The public peers on the same asset, camera and machine: NanoVDB's C++ HDDA (double, 2
# threads) against svo-view --cpu (2 threads), and PNanoVDB.h's HDDA in a GLSL compute
# shader against svo-view's octree mode, both on the GL svo-view gets (llvmpipe here).
# svo-view renders --volume-only --world-units (the smoke's optical depth over the
# background, no platform or shadows: the peers' work) and every program gets the same
# --eye/--target/--fov (svo-view's default three-quarter view of the box, aimed at its
# centre), --sigma-scale (svo-view's default for the asset) and ray stop (tau > ln 1000).
# Three rounds, each running the four programs in turn (the order alternating between
# rounds); each figure is the median over the rounds of each run's median frame (--frames 3
# after a warm-up); the load average is printed with each row. "agree" is svo-accuracy
# agree of each peer's tau against svo-view's (mean and max relative difference, tau clamped
# at the stop) from the last round: equal work. Assets: 256^3 thesis noise (128^3 with --quick), and
# ../shared/testdata/vdb/smoke_000002.vdb when present.
peers() {
    for t in bench_nanovdb bench_pnanovdb svo-view svo-gen svo-pack svo-info svo-accuracy; do
        if [ ! -x "$bin/$t" ]; then
            echo "bench: peers: $t not built (the peers need libnanovdb-dev: tools/dev setup)"
            return 0
        fi
    done
    res=256 rounds=3 size=512x384
    [ $quick -eq 1 ] && res=128 rounds=1
    echo "== peers: NanoVDB HDDA (C++, GLSL) against svo-view --volume-only, $size, tau stop ln 1000"
    machine
    p="$work/peers"
    mkdir -p "$p"
    "$bin/svo-gen" --res $res -q -o "$p/noise$res.svol"
    "$bin/svo-gen" --import "$p/noise$res.svol" -q -o "$p/noise$res.vdb"
    "$bin/svo-pack" "$p/noise$res.svol" -q -o "$p/noise$res.svo" >/dev/null
    rm -f "$p/noise$res.svol"
    assets="noise$res:$p/noise$res.vdb"
    # Blender's smoke and OpenUSD's Houdini-like plume, where ../shared has them.
    for a in smoke2:smoke_000002 plume:densityAndHeat; do
        vdb="$(dirname "$0")/../../../shared/testdata/vdb/${a#*:}.vdb"
        if [ -f "$vdb" ]; then
            "$bin/svo-pack" "$vdb" -q -o "$p/${a%%:*}.svo" >/dev/null
            assets="$assets ${a%%:*}:$vdb"
        else
            echo "(../shared/testdata/vdb/${a#*:}.vdb absent: not timed)"
        fi
    done
    printf '%-9s %9s %9s %6s %9s %9s %6s  %-24s %-24s %s\n' asset nano_ms cpu_ms ratio \
        pnano_ms oct_ms ratio "agree nano/cpu" "agree pnano/oct" load
    for a in $assets; do
        name=${a%%:*} vdb=${a#*:} svo="$p/$name.svo"
        # A three-quarter view of the whole box (svo-view's default before it framed the smoke
        # alone), aimed at the box's centre, so the peers' figures stay comparable across runs.
        cam=$("$bin/svo-info" --json "$svo" | awk '{
            match($0, /"world_min": \[[^]]*\]/); lo = substr($0, RSTART + 14, RLENGTH - 15)
            match($0, /"world_max": \[[^]]*\]/); hi = substr($0, RSTART + 14, RLENGTH - 15)
            split(lo, l, ", "); split(hi, h, ", ")
            v = 0; for (k = 1; k <= 3; k++) { c[k] = (l[k] + h[k]) / 2; if (h[k] - l[k] > v) v = h[k] - l[k] }
            printf "--eye %.9g,%.9g,%.9g --target %.9g,%.9g,%.9g --fov 45",
                c[1] + 1.45 * v, c[2] + 0.65 * v, c[3] + 2.6 * v, c[1], c[2], c[3] }')
        "$bin/svo-view" --headless --cpu --world-units --size 8x8 --stats "$p/sigma.json" "$svo" >/dev/null
        sigma=$(jget sigma_scale < "$p/sigma.json")
        common="--size $size --frames 3 --sigma-scale $sigma $cam"
        : > "$p/$name.times"
        r=1
        while [ $r -le $rounds ]; do
            # One round: the four programs; odd rounds peer first, even rounds ours first.
            for prog in $([ $((r % 2)) -eq 1 ] && echo "nano cpu pnano gl" || echo "cpu nano gl pnano"); do
                case $prog in
                nano) "$bin/bench_nanovdb" "$vdb" --threads 2 $common --stats "$p/$prog.json" \
                          --optical-depth "$p/$prog.pfm" >/dev/null ;;
                pnano) "$bin/bench_pnanovdb" "$vdb" $common --stats "$p/$prog.json" \
                          --optical-depth "$p/$prog.pfm" >/dev/null ;;
                cpu) "$bin/svo-view" --headless --lighting absorb --cpu --threads 2 --world-units --volume-only $common \
                          --stats "$p/$prog.json" --optical-depth "$p/$prog.pfm" "$svo" ;;
                gl) "$bin/svo-view" --headless --lighting absorb --gpu --world-units --volume-only $common \
                          --stats "$p/$prog.json" --optical-depth "$p/$prog.pfm" "$svo" ;;
                esac
                echo "$prog $(sed -n 's/.*"median": \([0-9.]*\).*/\1/p' "$p/$prog.json")" >> "$p/$name.times"
            done
            r=$((r + 1))
        done
        ac=$("$bin/svo-accuracy" agree "$p/cpu.pfm" "$p/nano.pfm" --clamp 6.907755278982137 | awk -F, '{printf "mean %.1e max %.1e", $3, $2}')
        ag=$("$bin/svo-accuracy" agree "$p/gl.pfm" "$p/pnano.pfm" --clamp 6.907755278982137 | awk -F, '{printf "mean %.1e max %.1e", $3, $2}')
        load=$(sed 's/ .*//' /proc/loadavg)
        awk -v name="$name" -v ac="$ac" -v ag="$ag" -v load="$load" '
            { v[$1, ++n[$1]] = $2 }
            function med(p,   k, i, j, t, a) {
                for (i = 1; i <= n[p]; i++) a[i] = v[p, i]
                for (i = 1; i <= n[p]; i++) for (j = i + 1; j <= n[p]; j++) if (a[j] < a[i]) { t = a[i]; a[i] = a[j]; a[j] = t }
                k = n[p]; return k % 2 ? a[(k + 1) / 2] : (a[k / 2] + a[k / 2 + 1]) / 2 }
            END {
                nm = med("nano"); c = med("cpu"); pn = med("pnano"); g = med("gl")
                printf "%-9s %9.1f %9.1f %6.2f %9.1f %9.1f %6.2f  %-24s %-24s %s\n",
                    name, nm, c, c / nm, pn, g, g / pn, ac, ag, load }' "$p/$name.times"
    done
    echo "nano_ms: bench_nanovdb (nanovdb::HDDA, double, 2 threads); cpu_ms: svo-view --cpu --threads 2;"
    echo "pnano_ms: bench_pnanovdb (PNanoVDB.h's HDDA, GLSL 4.50); oct_ms: svo-view octree mode on"
    echo "the same GL; ratio = ours / peer (the goal: <= 1.00); load: 1-minute load average after the row."
}

case $what in
core) core ;;
peers) peers ;;
vdb) vdb ;;
noise) noise ;;
batch) sh "$(dirname "$0")/bench_batch.sh" "$build" $([ $quick -eq 1 ] && echo --quick) ;;
# Speed against accuracy (tools/bench/bench_accuracy.sh; not part of all: minutes): --full adds 512^3.
accuracy) sh "$(dirname "$0")/bench_accuracy.sh" "$build" $([ $full -eq 1 ] && echo --full) ;;
# Level of detail against exact and supersampled references (tools/bench/bench_lod.sh; minutes).
lod) sh "$(dirname "$0")/bench_lod.sh" "$build" $([ $quick -eq 1 ] && echo --quick) ;;
view)
    if [ $quick -eq 1 ]; then "$(dirname "$0")/bench_view.sh" "$build" --quick
    elif [ $full -eq 1 ]; then "$(dirname "$0")/bench_view.sh" "$build" --full
    else "$(dirname "$0")/bench_view.sh" "$build"; fi
    ;;
# The traversals against the texture on issue 7's default asset (tools/bench/bench_traversal.sh).
traversal) sh "$(dirname "$0")/bench_traversal.sh" "$build" $([ $quick -eq 1 ] && echo --quick) ;;
all)
    core
    echo; noise
    echo; vdb
    if [ -x "$(dirname "$0")/bench_view.sh" ] && [ -x "$bin/svo-view" ]; then
        echo
        if [ $quick -eq 1 ]; then "$(dirname "$0")/bench_view.sh" "$build" --quick; else "$(dirname "$0")/bench_view.sh" "$build"; fi
    fi
    echo; sh "$(dirname "$0")/bench_traversal.sh" "$build" $([ $quick -eq 1 ] && echo --quick)
    echo; peers
    echo; sh "$(dirname "$0")/bench_batch.sh" "$build" $([ $quick -eq 1 ] && echo --quick)
    ;;
esac
