#!/bin/sh
# tools/bench/bench_accuracy.sh BUILD_DIR [--full] [--cpu] - speed against accuracy (`tools/dev bench accuracy`).
#
# For each asset (the thesis's noise at 64, 128 and 256^3; 512^3 with --full; the shared
# smoke_000002.vdb through svo-pack when ../shared/testdata/vdb has it) and each setting
# (octree: svo-pack --tolerance 0 and fractions of the value range, --max-depth one and two
# levels coarser; texture: --step 0.4 .. 0.0125 and one voxel, --filter nearest|linear,
# R32F and --half), renders 256x192 headless (--no-shadows) and writes one CSV row:
#   asset,mode,filter,format,step,tolerance,max_depth,frame_ms,array_bytes,
#   tau_mean_abs,tau_max_abs,tau_rel,pix_differ,psnr
# frame_ms: median of 5 frames after 1 warm-up (svo-view --stats); array_bytes: the octree's
# int array or the texture's texels. Errors are against svo-accuracy's exact reference of
# the full-resolution asset: the voxel integral for octree and nearest, the trilinear
# integral for linear. Output: BUILD_DIR/bench-accuracy/accuracy.csv and one PNG plot per
# asset (error against frame time, gnuplot), accuracy_ASSET.png.
# The lit smoke (issue 15) the same way, lit.csv and lit_ASSET.png: --lighting scatter
# --volume-only --no-ray-stop, octree with --shadows ray, cache (its default level) and
# cache one and two levels coarser, texture (nearest, R32F) at --step 0.4 .. one voxel with
# ray and cache; errors (mean and max |colour error|, the same of the 8-bit images, their
# PSNR) against svo-accuracy lit (double, 16 sub-intervals per voxel):
#   asset,mode,shadows,shadow_depth,step,frame_ms,cache_ms,mean_abs,max_abs,mean_abs8,max_abs8,psnr8
set -eu
if [ $# -lt 1 ]; then sed -n '2,22p' "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
build=$1
shift
full=0 device=--gpu
for a in "$@"; do
    case "$a" in
    --full) full=1 ;;
    --cpu) device=--cpu ;;
    --quick) ;;
    *) echo "bench_accuracy.sh: unknown option $a (allowed: --full, --cpu)" >&2; exit 2 ;;
    esac
done
bin="$build/bin"
for t in svo-gen svo-pack svo-view svo-accuracy; do
    [ -x "$bin/$t" ] || { echo "bench_accuracy.sh: $bin/$t is missing: build first" >&2; exit 1; }
done
work="${SVO_BENCH_DIR:-$build/bench-accuracy}"
mkdir -p "$work"
size=256x192
csv="$work/accuracy.csv"
echo "asset,mode,filter,format,step,tolerance,max_depth,frame_ms,array_bytes,tau_mean_abs,tau_max_abs,tau_rel,pix_differ,psnr" >"$csv"
lcsv="$work/lit.csv"
echo "asset,mode,shadows,shadow_depth,step,frame_ms,cache_ms,mean_abs,max_abs,mean_abs8,max_abs8,psnr8" >"$lcsv"

jget() { sed -n "s/.*\"$1\": *\([^,}]*\).*/\1/p" | head -n 1; }

assets="noise64 noise128 noise256"
[ $full = 1 ] && assets="$assets noise512"
vdb="$(dirname "$0")/../../../shared/testdata/vdb/smoke_000002.vdb"
[ -f "$vdb" ] && assets="$assets smoke2"

make_asset() { # NAME -> $work/NAME.svo
    f="$work/$1.svo"
    [ -f "$f" ] && return 0
    case $1 in
    noise*) n=${1#noise}
        "$bin/svo-gen" --res "$n" -o "$work/$1.svol" -q
        "$bin/svo-pack" "$work/$1.svol" -o "$f" -q >/dev/null
        rm -f "$work/$1.svol" ;;
    smoke2) "$bin/svo-pack" "$vdb" -o "$f" -q >/dev/null ;;
    esac
}

# point ASSET FILE.svo MODE FILTER FORMAT STEP TOL MAXDEPTH [svo-view options...]
point() {
    asset=$1 file=$2 mode=$3 filter=$4 format=$5 step=$6 tol=$7 md=$8
    shift 8
    rm -f "$work/p.json" "$work/p.pfm" "$work/p.png"
    if ! "$bin/svo-view" --headless --lighting absorb $device --size $size --no-shadows --frames 5 \
        --stats "$work/p.json" --optical-depth "$work/p.pfm" --screenshot "$work/p.png" \
        --mode "$mode" --filter "$filter" "$@" "$file" >"$work/p.log" 2>&1; then
        echo "  skipped $asset $mode $filter $format $step: $(tail -n 1 "$work/p.log")" >&2
        return 0
    fi
    ms=$(jget median <"$work/p.json")
    ref="$work/$asset.ref.pfm"
    [ "$filter" = linear ] && ref="$work/$asset.refl.pfm"
    err=$("$bin/svo-accuracy" compare "$ref" "$work/p.pfm" "$work/$asset.behind.png")
    echo "$asset,$mode,$filter,$format,$step,$tol,$md,$ms,$bytes,$err" >>"$csv"
    echo "  $asset $mode $filter $format step=$step tol=$tol depth=$md: $ms ms, $err"
}

# lit_point ASSET FILE.svo MODE SHADOWS DEPTH STEP [svo-view options...]: one row of lit.csv.
lit_point() {
    asset=$1 file=$2 mode=$3 shadows=$4 sd=$5 step=$6
    shift 6
    rm -f "$work/l.json" "$work/l.pfm"
    if ! "$bin/svo-view" --headless --lighting scatter --volume-only --no-ray-stop $device \
        --size $size --frames 3 --stats "$work/l.json" --radiance "$work/l.pfm" --mode "$mode" \
        --shadows "$shadows" "$@" "$file" >"$work/l.log" 2>&1; then
        echo "  skipped lit $asset $mode $shadows $sd $step: $(tail -n 1 "$work/l.log")" >&2
        return 0
    fi
    ms=$(jget median <"$work/l.json")
    cache=$(jget cache_ms <"$work/l.json")
    [ "$sd" = default ] && sd=$(jget shadow_depth <"$work/l.json")
    err=$("$bin/svo-accuracy" lit-compare "$work/$asset.lit.pfm" "$work/l.pfm" | cut -d, -f1-5)
    echo "$asset,$mode,$shadows,$sd,$step,$ms,${cache:--},$err" >>"$lcsv"
    echo "  lit $asset $mode $shadows depth=$sd step=$step: $ms ms, cache ${cache:--} ms, $err"
}

# The lit sweep of one asset (its default sigma, the tree's depth, the voxel's step).
lit_sweep() {
    a=$1 f=$2 sigma=$3 depth=$4 voxel=$5
    "$bin/svo-accuracy" lit "$f" --size $size --sigma-scale "$sigma" -o "$work/$a.lit.pfm"
    lit_point "$a" "$f" octree ray "$depth" 0 --sigma-scale "$sigma"
    sd=""
    lit_point "$a" "$f" octree cache default 0 --sigma-scale "$sigma"
    # One and two levels coarser than the default level (lit_point left it in sd).
    dl=$sd
    case $dl in ''|*[!0-9]*) dl=$depth ;; esac
    for dd in 1 2; do
        [ $((dl - dd)) -ge 1 ] &&
            lit_point "$a" "$f" octree cache $((dl - dd)) 0 --sigma-scale "$sigma" --shadow-depth $((dl - dd))
    done
    for step in 0.4 0.1 0.025 "$voxel"; do
        for sh in ray cache; do
            lit_point "$a" "$f" texture $sh - "$step" --step "$step" --sigma-scale "$sigma"
        done
    done
}

echo "speed against accuracy: $size, device $device, machine $(nproc) cores (loaded: shared)"
for a in $assets; do
    make_asset "$a"
    f="$work/$a.svo"
    info=$("$bin/svo-pack" "$f" -o "$work/tmp.svo" --json -q 2>/dev/null || true)
    "$bin/svo-accuracy" ref "$f" --size $size -o "$work/$a.ref.pfm"
    "$bin/svo-accuracy" ref "$f" --size $size --linear -o "$work/$a.refl.pfm"
    "$bin/svo-view" --headless --lighting absorb $device --size $size --no-shadows --sigma-scale 1e-30 \
        --screenshot "$work/$a.behind.png" "$f" >/dev/null 2>&1
    # The default sigma is the full asset's: keep it for the coarser variants.
    "$bin/svo-view" --headless $device --size 8x8 --stats "$work/s.json" "$f" >/dev/null 2>&1
    sigma=$(jget sigma_scale <"$work/s.json")
    depth=$(echo "$info" | jget depth)
    ints=$(echo "$info" | jget ints)
    vmax=$("$bin/svo-accuracy" range "$f")
    dims=$(echo "$info" | sed -n 's/.*"dims": *\[\([0-9]*\), *\([0-9]*\), *\([0-9]*\)\].*/\1 \2 \3/p')
    longest=$(echo $dims | tr ' ' '\n' | sort -n | tail -n 1)
    texels=$(echo $dims | awk '{print $1 * $2 * $3}')
    bytes=$((ints * 4))
    point "$a" "$f" octree nearest int32 0 0 "$depth" --sigma-scale "$sigma"
    for frac in 0.01 0.05 0.2; do
        tol=$(awk -v m="${vmax:-1}" -v f=$frac 'BEGIN { print m * f }')
        "$bin/svo-pack" "$f" -o "$work/t.svo" --tolerance "$tol" -q >/dev/null
        bytes=$(( $("$bin/svo-pack" "$work/t.svo" -o "$work/tmp.svo" --json -q | jget ints) * 4 ))
        point "$a" "$work/t.svo" octree nearest int32 0 "$frac" "$depth" --sigma-scale "$sigma"
    done
    for dd in 1 2; do
        md=$((depth - dd))
        "$bin/svo-pack" "$f" -o "$work/t.svo" --max-depth "$md" -q >/dev/null
        bytes=$(( $("$bin/svo-pack" "$work/t.svo" -o "$work/tmp.svo" --json -q | jget ints) * 4 ))
        point "$a" "$work/t.svo" octree nearest int32 0 0 "$md" --sigma-scale "$sigma"
    done
    voxel=$(awk -v n="$longest" 'BEGIN { printf "%.6g", 8.0 / n }')
    for filter in nearest linear; do
        for format in r32f r16f; do
            half=""
            bytes=$((texels * 4))
            [ $format = r16f ] && { half=--half; bytes=$((texels * 2)); }
            for step in 0.4 0.2 0.1 0.05 0.025 0.0125 "$voxel"; do
                point "$a" "$f" texture $filter $format "$step" 0 "$depth" --step "$step" $half \
                    --sigma-scale "$sigma"
            done
        done
    done
    lit_sweep "$a" "$f" "$sigma" "$depth" "$voxel"
done
rm -f "$work/t.svo" "$work/tmp.svo"

# plot_axes PNG FRAMES YLABEL TITLE KEY: the gnuplot set-up both plots share (log-log, error
# against the frame time over FRAMES frames).
plot_axes() {
    cat <<EOF
set terminal pngcairo size 900,620 noenhanced font ",10"
set output "$1"
set datafile separator ","
set logscale xy
set xlabel "frame ms (median of $2, $size, $device; shared, loaded 2-core machine)"
set ylabel "$3"
set title "$4"
set key $5 box opaque
set grid
EOF
}

if command -v gnuplot >/dev/null 2>&1; then
    for a in $assets; do
        grep "^$a," "$csv" >"$work/$a.csv" || continue
        # The exact octree: the asset's first row (tolerance 0, the tree's own depth).
        head -n 1 "$work/$a.csv" >"$work/$a.exact.csv"
        { plot_axes "$work/accuracy_$a.png" 5 "mean |tau error| vs the exact reference" \
              "$a: error against frame time" "outside right top"
          cat <<EOF
oct(t, m) = strcol(2) eq "octree" && (m == 0 ? \$6 == 0 : \$6 > 0) ? t : 1/0
tex(f, r, t) = strcol(2) eq "texture" && strcol(3) eq f && strcol(4) eq r ? t : 1/0
clip(e) = e > 1e-9 ? e : 1e-9
plot "$work/$a.exact.csv" using 8:(clip(\$10)) with points pt 6 ps 3.5 lw 2 lc rgb "black" title "exact octree (tolerance 0, full depth)", \
     "$work/$a.csv" using (oct(\$8, 0)):(clip(\$10)) with points pt 7 ps 1.5 lc rgb "#1f5fbf" title "octree, tolerance 0 (full, coarser --max-depth)", \
     "$work/$a.csv" using (oct(\$8, 1)):10 with points pt 5 ps 1.2 lc rgb "#1f5fbf" title "octree, --tolerance 1%, 5%, 20%", \
     "$work/$a.csv" using (tex("nearest", "r32f", \$8)):10 with linespoints pt 9 lc rgb "#d95f02" title "texture nearest R32F (--step)", \
     "$work/$a.csv" using (tex("nearest", "r16f", \$8)):10 with points pt 8 lc rgb "#d95f02" title "texture nearest R16F", \
     "$work/$a.csv" using (tex("linear", "r32f", \$8)):10 with linespoints pt 11 lc rgb "#1b9e77" title "texture linear R32F (vs trilinear)", \
     "$work/$a.csv" using (tex("linear", "r16f", \$8)):10 with points pt 10 lc rgb "#1b9e77" title "texture linear R16F (vs trilinear)"
EOF
        } | gnuplot
        echo "plot: $work/accuracy_$a.png"
        grep "^$a," "$lcsv" >"$work/$a.lit.csv" || continue
        { plot_axes "$work/lit_$a.png" 3 "mean |colour error| vs svo-accuracy lit" \
              "$a, lit (scatter, volume only): error against frame time" "outside right top"
          cat <<EOF
pick(m, sh, t) = strcol(2) eq m && strcol(3) eq sh ? t : 1/0
plot "$work/$a.lit.csv" using (pick("octree", "ray", \$6)):(\$8 > 1e-9 ? \$8 : 1e-9) with points pt 6 ps 3 lw 2 lc rgb "black" title "octree, shadow rays (the accuracy anchor)", \
     "$work/$a.lit.csv" using (pick("octree", "cache", \$6)):8 with linespoints pt 5 lc rgb "#1f5fbf" title "octree, cache (default, -1, -2 levels)", \
     "$work/$a.lit.csv" using (pick("texture", "ray", \$6)):8 with points pt 9 lc rgb "#d95f02" title "texture, shadow rays (--step)", \
     "$work/$a.lit.csv" using (pick("texture", "cache", \$6)):8 with linespoints pt 11 lc rgb "#1b9e77" title "texture, cache (--step)"
EOF
        } | gnuplot
        echo "plot: $work/lit_$a.png"
    done
else
    echo "bench_accuracy.sh: gnuplot not found (tools/dev setup bench installs gnuplot-nox): CSV only" >&2
fi
echo "csv: $csv $lcsv"
