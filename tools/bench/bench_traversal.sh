#!/bin/sh
# tools/bench/bench_traversal.sh BUILD_DIR [--quick] [--rounds N] - the octree traversals against the
# texture on issue 7's default asset (`tools/dev bench traversal`).
#
# 256^3 thesis noise (svo-gen --res 256, svo-pack), volume size 8, 512x384, the default
# scene (shadows on), on the GPU (llvmpipe here). Each configuration is rendered in every
# round (rounds alternate the configurations, so a load change hits all of them alike) and
# its figure is the median over rounds of svo-view's median of 3 frames after 1 warm-up.
#   - every --traversal: frame ms, nodes read and leaves integrated per pixel (svo-view
#     --stats: primary and shadow rays), and its ratio to texture mode at step 0.1;
#   - texture mode at steps 0.1 down to an eighth of a voxel: frame ms and tau error;
#   - "equal accuracy": the first texture step whose mean |tau error| is at most the
#     octree's; when even the finest step is less accurate, the ratio against it is an
#     upper bound (a finer step only costs more), printed with "<".
# Tau errors are of the primary rays' optical depth against svo-accuracy's exact reference
# (double precision, its own cell walk), as in tools/bench/bench_accuracy.sh.
# --quick: 64^3 instead of 256^3, one round.
set -eu
if [ $# -lt 1 ]; then sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
build=$1
shift
res=256 rounds=3
while [ $# -gt 0 ]; do
    case "$1" in
    --quick) res=64; rounds=1 ;;
    --rounds) rounds=$2; shift ;;
    *) echo "bench_traversal.sh: unknown option $1 (allowed: --quick, --rounds N)" >&2; exit 2 ;;
    esac
    shift
done
bin="$build/bin"
for t in svo-gen svo-pack svo-view svo-accuracy; do
    [ -x "$bin/$t" ] || { echo "bench_traversal.sh: $bin/$t is missing: build first" >&2; exit 1; }
done
work="${SVO_BENCH_DIR:-$build/bench-traversal}"
mkdir -p "$work"
size=512x384
f="$work/noise$res.svo"
if [ ! -f "$f" ]; then
    "$bin/svo-gen" --res "$res" -o "$work/noise$res.svol" -q
    "$bin/svo-pack" "$work/noise$res.svol" -o "$f" -q >/dev/null
    rm -f "$work/noise$res.svol"
fi
jget() { sed -n "s/.*\"$1\": *{\"mean\": *\([^,}]*\).*/\1/p" | head -n 1; }
median_of() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }

"$bin/svo-accuracy" ref "$f" --size $size -o "$work/ref.pfm"
"$bin/svo-view" --headless --lighting absorb --gpu --size $size --no-shadows --sigma-scale 1e-30 \
    --screenshot "$work/behind.png" "$f" >/dev/null 2>&1
voxel=$(awk -v n="$res" 'BEGIN { printf "%.6g", 8.0 / n }')
# Coarse to fine: the search for equal accuracy walks them in this order.
steps=$(awk -v v="$voxel" 'BEGIN { printf "0.1\n0.05\n0.025\n0.0125\n%.6g\n%.6g\n%.6g\n", v / 2, v / 4, v / 8 }' |
    sort -g -r -u | tr '\n' ' ')
configs="revelles hdda lattice"
for s in $steps; do configs="$configs step=$s"; done

# run CONFIG ROUND: one svo-view run; appends "CONFIG ms nodes leaves error" to runs.txt
run() {
    case $1 in
    step=*) opts="--mode texture --step ${1#step=}" ;;
    *) opts="--mode octree --traversal $1" ;;
    esac
    # shellcheck disable=SC2086
    "$bin/svo-view" --headless --lighting absorb --gpu --size $size --frames 3 --stats "$work/s.json" \
        --optical-depth "$work/t.pfm" $opts "$f" >"$work/log" 2>&1 ||
        { echo "bench_traversal.sh: $1: $(tail -n 1 "$work/log")" >&2; exit 1; }
    ms=$(sed -n 's/.*"median": *\([0-9.]*\).*/\1/p' "$work/s.json" | head -n 1)
    nodes=$(jget nodes_visited <"$work/s.json")
    leaves=$(jget samples_taken <"$work/s.json")
    err=$("$bin/svo-accuracy" compare "$work/ref.pfm" "$work/t.pfm" "$work/behind.png" | cut -d, -f1,3)
    # "-" for a count the mode does not report (texture mode reads no nodes), so that the
    # error stays the fifth field.
    echo "$1 $ms ${nodes:--} ${leaves:--} ${err:?}" >>"$work/runs.txt"
}

rm -f "$work/runs.txt"
r=1
while [ $r -le "$rounds" ]; do
    for c in $configs; do run "$c"; done
    r=$((r + 1))
done

cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)
echo "== traversal: ${res}^3 thesis noise, V 8, $size, default scene; median of $rounds rounds"
echo "machine: $cpu, $(nproc) cores; load $(cut -d' ' -f1-3 /proc/loadavg); $(date -u +%Y-%m-%d)"
"$bin/svo-view" --headless --gpu --size 8x8 --stats "$work/probe.json" "$f" >/dev/null 2>&1 &&
    sed -n 's/.*"device": "\(.*\)".*/renderer: \1/p' "$work/probe.json"
for c in $configs; do
    grep "^$c " "$work/runs.txt" | awk -v c="$c" '{ print $2 }' | median_of >"$work/m_$c"
done
tex=$(cat "$work/m_step=0.1")
printf '%-14s %9s %8s %8s %7s %11s %9s %9s\n' config frame_ms nodes/px leaves/px ratio mean_abs_err rel_err vs_step0.1
for c in $configs; do
    ms=$(cat "$work/m_$c")
    grep "^$c " "$work/runs.txt" | tail -n 1 | awk -v ms="$ms" -v tex="$tex" '{
        split($5, e, ",")
        nl = ($3 > 0 && $4 > 0) ? sprintf("%7.2f", $3 / $4) : "      -"
        nodes = $3 == "-" ? "       -" : sprintf("%8.1f", $3)
        printf "%-14s %9.1f %s %8.2f %7s %11.3g %9.3g %9.2f\n", $1, ms, nodes, $4, nl, e[1], e[2], ms / tex }'
done
echo "ratio = nodes read / leaves integrated per pixel (goal <= 2); vs_step0.1 = frame time / texture's at step 0.1 (goal <= 1.0)"
# Equal accuracy, for each traversal: the texture step whose error first reaches the octree's.
for t in revelles hdda lattice; do
    oms=$(cat "$work/m_$t")
    oerr=$(grep "^$t " "$work/runs.txt" | tail -n 1 | awk '{ split($5, e, ","); print e[1] }')
    pick="" bound="<"
    for s in $steps; do
        serr=$(grep "^step=$s " "$work/runs.txt" | tail -n 1 | awk '{ split($5, e, ","); print e[1] }')
        pick=$s
        if awk -v a="$serr" -v b="$oerr" 'BEGIN { exit !(a <= b) }'; then bound=""; break; fi
    done
    sms=$(cat "$work/m_step=$pick")
    serr=$(grep "^step=$pick " "$work/runs.txt" | tail -n 1 | awk '{ split($5, e, ","); print e[1] }')
    awk -v t="$t" -v o="$oms" -v oe="$oerr" -v s="$pick" -v sm="$sms" -v se="$serr" -v b="$bound" 'BEGIN {
        printf "equal accuracy, %s (mean |tau err| %.3g): texture step %s (err %.3g) %.1f ms -> ratio %s%.3f (goal <= 0.5)\n",
            t, oe, s, se, sm, b, o / sm }'
done
rm -f "$work"/m_* "$work/t.pfm" "$work/s.json" "$work/log"
