#!/bin/sh
# tools/bench/bench_lod.sh BUILD_DIR [--quick] [--cpu] - level of detail (`tools/dev bench lod`).
#
# svo-view --lod F (issue 16) against the exact image, on the thesis's noise at 256^3 and
# 512^3 (--quick: 128^3 and 256^3), 512x384, absorb lighting, no shadows, with the camera at
# 1x, 4x and 16x the default distance (moved back along its own line). For each distance:
# the exact image (--lod 0) and F = 0.5, 1, 2, 4, then the exact image again (the machine's
# drift between the two), on the GPU and with --cpu, 5 frames after 1 warm-up each; and the
# frame with the camera turned away from the volume (nothing but background: the floor every
# frame pays). Errors of the optical depth against svo-accuracy's exact references in
# double: the mean of 4 x 4 rays per pixel (what the pixel covers) and one ray per pixel.
# One CSV row per render, BUILD_DIR/bench-lod/lod.csv, and a plot per asset and device
# (lod_ASSET_DEVICE.png, gnuplot):
#   asset,distance,device,lod,frame_ms,nodes_mean,err4_mean,err4_max,psnr4,err1_mean
# Then the lit smoke at 256^3 (lod_lit.csv): asset,distance,device,lod,frame_ms,cache_ms,
#   mean_abs,max_abs,psnr8 against svo-accuracy lit --supersample 4.
set -eu
if [ $# -lt 1 ]; then sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
build=$1
shift
assets="256 512" devices="--gpu --cpu"
for a in "$@"; do
    case "$a" in
    --quick) assets="128 256" ;;
    --cpu) devices=--cpu ;;
    --full) ;;
    *) echo "bench_lod.sh: unknown option $a (allowed: --quick, --cpu)" >&2; exit 2 ;;
    esac
done
bin="$build/bin"
for t in svo-gen svo-pack svo-view svo-accuracy; do
    [ -x "$bin/$t" ] || { echo "bench_lod.sh: $bin/$t is missing: build first" >&2; exit 1; }
done
work="${SVO_BENCH_DIR:-$build/bench-lod}"
mkdir -p "$work"
size=512x384
base="--headless --lighting absorb --no-shadows --size $size"
csv="$work/lod.csv"
echo "asset,distance,device,lod,frame_ms,nodes_mean,err4_mean,err4_max,psnr4,err1_mean" >"$csv"
jget() { sed -n "s/.*\"$1\": *\([^,}]*\).*/\1/p" | head -n 1; }
# default_camera FILE.svo: camera (eye x y z, target x y z) and target (X,Y,Z), svo-view's
# default camera for it; along K: the point K times the eye's distance from the target
# along their line.
default_camera() {
    "$bin/svo-view" $base --cpu --size 8x6 --json "$1" >"$work/d.json" 2>/dev/null
    camera=$(sed -n 's/.*"eye": \[\([^]]*\)\], "target": \[\([^]]*\)\].*/\1 \2/p' "$work/d.json" | tr -d ,)
    target=$(echo "$camera" | awk '{ printf "%s,%s,%s", $4, $5, $6 }')
}
along() {
    echo "$camera" | awk -v k="$1" '{ printf "%.17g,%.17g,%.17g", $4 + k * ($1 - $4), $5 + k * ($2 - $5), $6 + k * ($3 - $6) }'
}

echo "== lod: svo-view --lod F against exact, $size, absorb, no shadows; machine $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg)"
printf '%-9s %4s %5s %5s | %9s %10s | %10s %10s %7s | %10s\n' asset dist dev lod frame_ms nodes/px \
    err4_mean err4_max psnr4 err1_mean
for n in $assets; do
    f="$work/noise$n.svo"
    if [ ! -f "$f" ]; then
        "$bin/svo-gen" --res "$n" -o "$work/noise$n.svol" -q
        "$bin/svo-pack" "$work/noise$n.svol" -o "$f" -q >/dev/null
        rm -f "$work/noise$n.svol"
    fi
    default_camera "$f"
    for k in 1 4 16; do
        eye=$(along $k)
        away=$(along $((k + 1)))
        cam="--eye $eye --target $target"
        "$bin/svo-accuracy" ref "$f" --size $size $cam --supersample 4 -o "$work/r4.pfm"
        "$bin/svo-accuracy" ref "$f" --size $size $cam -o "$work/r1.pfm"
        "$bin/svo-view" $base --cpu $cam --sigma-scale 1e-30 --screenshot "$work/behind.png" "$f" 2>/dev/null
        for dev in $devices; do
            d=${dev#--}
            # The floor: the same camera looking away from the volume.
            "$bin/svo-view" $base $dev --eye "$eye" --target "$away" --frames 5 --stats "$work/p.json" "$f" >/dev/null 2>&1 &&
                printf '%-9s %4s %5s %5s | %9.2f\n' "noise$n" "${k}x" "$d" floor "$(jget median <"$work/p.json")"
            for l in 0 0.5 1 2 4 0; do
                if ! "$bin/svo-view" $base $dev $cam --lod $l --frames 5 --stats "$work/p.json" \
                    --optical-depth "$work/p.pfm" "$f" >"$work/p.log" 2>&1; then
                    echo "  skipped noise$n ${k}x $d lod $l: $(tail -n 1 "$work/p.log")" >&2
                    continue
                fi
                ms=$(jget median <"$work/p.json")
                nodes=$(sed -n 's/.*"nodes_visited": {"mean": \([^,]*\),.*/\1/p' "$work/p.json")
                e4=$("$bin/svo-accuracy" compare "$work/r4.pfm" "$work/p.pfm" "$work/behind.png")
                e1=$("$bin/svo-accuracy" compare "$work/r1.pfm" "$work/p.pfm" "$work/behind.png" | cut -d, -f1)
                em=$(echo "$e4" | cut -d, -f1) ex=$(echo "$e4" | cut -d, -f2) ps=$(echo "$e4" | cut -d, -f5)
                echo "noise$n,$k,$d,$l,$ms,$nodes,$em,$ex,$ps,$e1" >>"$csv"
                printf '%-9s %4s %5s %5s | %9.2f %10.3f | %10.3g %10.3g %7.2f | %10.3g\n' "noise$n" "${k}x" "$d" "$l" \
                    "$ms" "$nodes" "$em" "$ex" "$ps" "$e1"
            done
        done
    done
done
# One plot per asset and device: error against the 4x4 reference over frame time, a line
# per camera distance from exact (ringed) through F = 0.5 .. 4.
if command -v gnuplot >/dev/null 2>&1; then
    for n in $assets; do
        for dev in $devices; do
            d=${dev#--}
            grep "^noise$n,[0-9]*,$d," "$csv" >"$work/p.csv" || continue
            gnuplot <<EOF
set terminal pngcairo size 900,620 noenhanced font ",10"
set output "$work/lod_noise${n}_$d.png"
set datafile separator ","
set logscale xy
set xlabel "frame ms (median of 5, $size, $d; shared 2-core machine)"
set ylabel "mean |tau error| vs 4x4 rays per pixel"
set title "noise $n^3, --lod F: error against frame time (F = 0.5, 1, 2, 4 along each line)"
set key outside right top box opaque
set grid
exact(k, t) = \$2 == k && \$4 == 0 ? t : 1/0
lod(k, t) = \$2 == k && \$4 > 0 ? t : 1/0
ks = "1 4 16"
colours = "#d95f02 #1f5fbf #1b9e77"
plot for [i = 1:3] "$work/p.csv" using (exact(word(ks, i) + 0, \$5)):7 with points pt 6 ps 3 lw 2 lc rgb "black" \
         title (i == 1 ? "exact (--lod 0), ringed" : ""), \
     for [i = 1:3] "$work/p.csv" using (lod(word(ks, i) + 0, \$5)):7 with linespoints pt 7 lc rgb word(colours, i) \
         title "camera ".word(ks, i)."x the default distance"
EOF
            echo "plot: $work/lod_noise${n}_$d.png"
        done
    done
fi
# The lit smoke (scatter, its default cache, --volume-only --no-ray-stop as svo-accuracy lit
# has it) on the 256^3 noise (--quick: 128^3) from 4x and 16x: mean |colour error| against
# the mean radiance of 4 x 4 rays per pixel (svo-accuracy lit --supersample 4; minutes).
lcsv="$work/lod_lit.csv"
echo "asset,distance,device,lod,frame_ms,cache_ms,mean_abs,max_abs,psnr8" >"$lcsv"
n=256
[ "$assets" = "128 256" ] && n=128
f="$work/noise$n.svo"
if [ -f "$f" ]; then
    echo "== lod, lit: scatter with its cache, volume only, whole rays, noise $n^3"
    printf '%-9s %4s %5s %5s | %9s %9s | %10s %10s %7s\n' asset dist dev lod frame_ms cache_ms mean_abs max_abs psnr8
    default_camera "$f"
    for k in 4 16; do
        cam="--eye $(along $k) --target $target"
        "$bin/svo-accuracy" lit "$f" --size $size $cam --supersample 4 -o "$work/l4.pfm"
        for dev in $devices; do
            d=${dev#--}
            for l in 0 1 2 0; do
                "$bin/svo-view" --headless --volume-only --no-ray-stop --size $size $dev $cam --lod $l --frames 5 \
                    --stats "$work/p.json" --radiance "$work/p.pfm" "$f" >"$work/p.log" 2>&1 || continue
                ms=$(jget median <"$work/p.json")
                cms=$(jget cache_ms <"$work/p.json")
                e=$("$bin/svo-accuracy" lit-compare "$work/l4.pfm" "$work/p.pfm")
                em=$(echo "$e" | cut -d, -f1) ex=$(echo "$e" | cut -d, -f2) ps=$(echo "$e" | cut -d, -f5)
                echo "noise$n,$k,$d,$l,$ms,$cms,$em,$ex,$ps" >>"$lcsv"
                printf '%-9s %4s %5s %5s | %9.2f %9.1f | %10.3g %10.3g %7.2f\n' "noise$n" "${k}x" "$d" "$l" "$ms" "$cms" \
                    "$em" "$ex" "$ps"
            done
        done
    done
fi
echo "csv: $csv $lcsv"
