#!/bin/sh
# tools/bench/bench_view.sh BUILD_DIR [--quick | --full] [--cpu]
#
# svo-view frame times, both modes, beside the thesis's Table 3.2 (Radeon HD 7970,
# 1024x768). Volumes are the thesis's noise (svo-gen --res N, then svo-pack), made once
# under $SVO_BENCH_DIR (default BUILD_DIR/bench-view). Each row is the median of --frames
# frames after one warm-up frame, from svo-view --headless --stats.
#
#   default  512x384 and 1024x768; resolutions 32..256 at volume size 8; volume sizes
#            16, 32, 64 at resolution 128; 3 frames
#   --quick  512x384 only; resolutions 32..128; volume sizes 16..64 at 64; 2 frames
#   --full   the default plus resolutions 512 and 1024 (svo-gen and svo-pack of 1024^3 take
#            half a minute; its 414 MiB array is bound in chunks where a GL's shader storage
#            block is smaller, docs/viewer.md)
#   --cpu    time the --cpu path instead of the GPU
#
# "ratio" is octree frame time / texture frame time (how many times slower the octree is);
# the thesis's ratio is its texture fps / octree fps. A mode that a file does not fit (the
# SSBO or 3D texture limit of the GL) prints the viewer's one-line reason instead of a time.
# These tables render --lighting absorb, the thesis's model; the lit table times the lit
# smoke (issue 15's targets) at 512x384 on res 256 (128 with --quick): scatter with the
# shadow cache and with shadow rays, and the cache's rebuild, against the absorb frame. The
# last table is the time before the first frame (read, setup, upload) at res 256 (128 with
# --quick; 256, 512 and 1024 with --full).
set -eu

if [ $# -lt 1 ]; then
    sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
build=$1
shift
quick=0 full=0 device=--gpu
for a in "$@"; do
    case "$a" in
    --quick) quick=1 ;;
    --full) full=1 ;;
    --cpu) device=--cpu ;;
    *) echo "bench_view.sh: unknown option $a (allowed: --quick, --full, --cpu)" >&2; exit 2 ;;
    esac
done

bin="$build/bin"
for t in svo-gen svo-pack svo-view; do
    [ -x "$bin/$t" ] || { echo "bench_view.sh: $bin/$t is missing: build first" >&2; exit 1; }
done
work="${SVO_BENCH_DIR:-$build/bench-view}"
mkdir -p "$work"

if [ $quick = 1 ]; then
    sizes="512x384"; resolutions="32 64 128"; vres=64; frames=2
else
    sizes="512x384 1024x768"; resolutions="32 64 128 256"; vres=128; frames=3
    [ $full = 1 ] && resolutions="$resolutions 512 1024"
fi

volume() { # N -> path of the packed noise volume of N^3
    f="$work/noise$1.svo"
    if [ ! -f "$f" ]; then
        "$bin/svo-gen" --res "$1" -o "$work/noise$1.svol" -q
        "$bin/svo-pack" "$work/noise$1.svol" -o "$f" -q >/dev/null
        rm -f "$work/noise$1.svol"
    fi
    echo "$f"
}

# run SIZE MODE VOLUME_SIZE FILE -> median ms, or "-" with the reason on stderr
run() {
    json="$work/last.json"
    rm -f "$json"
    if "$bin/svo-view" --headless $device --size "$1" --mode "$2" --volume-size "$3" \
        --lighting absorb --frames $frames --stats "$json" "$4" >"$work/last.log" 2>&1; then
        sed -n 's/.*"median": \([0-9.]*\).*/\1/p' "$json"
    else
        echo "    ($2: $(tail -n 1 "$work/last.log"))" >&2
        echo "-"
    fi
}

# Table 3.2 of the thesis, fps at 1024x768 on a Radeon HD 7970.
thesis_texture() { case "$1" in v16) echo 59 ;; v32) echo 27 ;; v64) echo 13 ;; *) echo 111 ;; esac; }
thesis_octree() {
    case "$1" in
    r32) echo 30 ;; r64) echo 14 ;; r128) echo 9 ;; r256) echo 4 ;; r512) echo 2 ;;
    v16) echo 6 ;; v32) echo 4 ;; v64) echo 3 ;; *) echo "" ;;
    esac
}

row() { # SIZE KEY LABEL RES VOLUME_SIZE
    f=$(volume "$4")
    tex=$(run "$1" texture "$5" "$f")
    oct=$(run "$1" octree "$5" "$f")
    tt=$(thesis_texture "$2")
    to=$(thesis_octree "$2")
    awk -v label="$3" -v tex="$tex" -v oct="$oct" -v tt="$tt" -v to="$to" 'BEGIN {
        ts = tex == "-" ? "       -        " : sprintf("%8.1f (%5.2f)", tex, 1000 / tex)
        os = oct == "-" ? "       -        " : sprintf("%8.1f (%5.2f)", oct, 1000 / oct)
        r = (tex == "-" || oct == "-") ? "    -" : sprintf("%5.2f", oct / tex)
        th = to == "" ? "" : sprintf("   %3d / %3d fps  %5.2f", tt, to, tt / to)
        printf "  %-16s %s  %s  %s%s\n", label, ts, os, r, th
    }'
}

echo "svo-view frame times: ms (fps), median of $frames frames after 1 warm-up, device $device"
"$bin/svo-view" --headless $device --size 8x8 --stats "$work/probe.json" "$(volume 32)" >/dev/null 2>&1 &&
    sed -n 's/.*"device": "\(.*\)".*/  renderer: \1/p' "$work/probe.json"
echo "  thesis: Table 3.2, Radeon HD 7970 at 1024x768 (texture / octree fps, ratio)"
for size in $sizes; do
    echo
    echo "$size             texture ms (fps)   octree ms (fps)   ratio   thesis tex/oct   ratio"
    for n in $resolutions; do
        row "$size" "r$n" "res $n^3, V 8" "$n" 8
    done
    for v in 16 32 64; do
        row "$size" "v$v" "res $vres^3, V $v" "$vres" "$v"
    done
done

# lit MODE N OPTS... -> "median_ms cache_ms" of svo-view on noise N^3 at 512x384, or "- -"
lit() {
    mode=$1 n=$2
    shift 2
    json="$work/lit.json"
    rm -f "$json"
    if "$bin/svo-view" --headless $device --size 512x384 --mode "$mode" --stats "$json" "$@" \
        "$(volume "$n")" >"$work/last.log" 2>&1; then
        med=$(sed -n 's/.*"frame_ms": {"median": \([0-9.]*\).*/\1/p' "$json")
        [ -n "$med" ] || med=$(sed -n 's/.*"median": \([0-9.]*\).*/\1/p' "$json" | head -n 1)
        cache=$(sed -n 's/.*"cache_ms": \([0-9.]*\).*/\1/p' "$json")
        echo "$med ${cache:--}"
    else
        echo "    ($mode $*: $(tail -n 1 "$work/last.log"))" >&2
        echo "- -"
    fi
}

n=256
[ $quick = 1 ] && n=128
echo
echo "lit smoke, res $n^3, 512x384 (ms; x: over the same mode's absorb frame; goals: scatter +"
echo "cache <= 1.5x, the cache's rebuild <= 5 absorb frames, octree cache <= texture cache)"
echo "  mode     absorb    scatter+cache (x)   rebuild (frames)   scatter+ray (x)"
for mode in octree texture; do
    set -- $(lit $mode $n --lighting absorb --frames $frames)
    abs=$1
    set -- $(lit $mode $n --lighting scatter --shadows cache --frames $frames)
    sc=$1 reb=$2
    # A shadow ray per segment costs 15-51x: one frame.
    set -- $(lit $mode $n --lighting scatter --shadows ray --frames 1)
    ray=$1
    awk -v m="$mode" -v a="$abs" -v s="$sc" -v b="$reb" -v r="$ray" 'BEGIN {
        x = (a == "-" || s == "-") ? "  -  " : sprintf("%5.2f", s / a)
        y = (a == "-" || b == "-") ? "  -  " : sprintf("%5.1f", b / a)
        z = (a == "-" || r == "-") ? "  -  " : sprintf("%5.1f", r / a)
        printf "  %-7s %8s   %9s (%s)   %8s (%s)   %9s (%s)\n", m, ms(a), ms(s), x, ms(b), y, ms(r), z
    }
    function ms(v) { return v == "-" ? "-" : sprintf("%.1f", v)
    }'
done

# The time before the frames (svo-view's read_seconds, setup_seconds, prepare_seconds and
# first_frame_seconds) on the largest volumes, octree mode, absorb, 512x384, one frame.
load_res=256
[ $quick = 1 ] && load_res=128
[ $full = 1 ] && load_res="256 512 1024"
echo
echo "load, octree mode, 512x384 (s; read: the file decoded and validated, the goal <= 1.5 at"
echo "1024^3; prepare: the occupancy bytes and the node buffer's upload; first: the first frame)"
echo "  res      read    setup  prepare    first    total"
for n in $load_res; do
    json="$work/load.json"
    rm -f "$json"
    if "$bin/svo-view" --headless $device --size 512x384 --mode octree --lighting absorb \
        --frames 1 --stats "$json" "$(volume "$n")" >"$work/last.log" 2>&1; then
        awk -v n="$n" -F': ' '
            /"read_seconds"/ { r = $2 + 0 } /"setup_seconds"/ { s = $2 + 0 }
            /"prepare_seconds"/ { p = $2 + 0 } /"first_frame_seconds"/ { f = $2 + 0 }
            END { printf "  %-6s %7.3f  %7.3f  %7.3f  %7.3f  %7.3f\n", n, r, s, p, f, r + s + p + f }' "$json"
    else
        echo "  $n: $(tail -n 1 "$work/last.log")"
    fi
done
