#!/bin/sh
# tools/pictures.sh BUILD_DIR [OUT_DIR] - the README's lighting pictures (issue 15): three
# volumes, each in svo-view's absorb and scatter lighting under two directional lights, and
# OpenVDB's vdb_render of the same .vdb under the same lights, camera and coefficients
# (docs/lighting.md, "Pictures beside vdb_render", says how they were matched). Everything is
# made from scratch in a temporary directory; the PNGs (320x240) go to OUT_DIR (default
# docs/view/lit). A volume whose file is absent is skipped with a message.
#
# Needs BUILD_DIR/bin/svo-gen, svo-pack, svo-view, vdb_render on PATH (or $VDB_RENDER), dd,
# gzip, awk. SVO_TESTDATA: the folder of the real-world files (default ../shared/testdata/vdb
# beside the repository). SVO_PICTURES_CPUS: vdb_render's threads (default 2).
set -eu

me=pictures.sh
usage() {
    echo "usage: tools/pictures.sh BUILD_DIR [OUT_DIR]" >&2
    echo "  BUILD_DIR  a build with bin/svo-gen, bin/svo-pack and bin/svo-view" >&2
    echo "  OUT_DIR    where the PNGs go (default docs/view/lit in the repository)" >&2
    exit 2
}
die() {
    echo "$me: $*" >&2
    exit 1
}

if [ $# -lt 1 ] || [ $# -gt 2 ]; then usage; fi
case $1 in -*) usage ;; esac
root=$(cd "$(dirname "$0")/.." && pwd)
bin=$1/bin
out=${2:-$root/docs/view/lit}
data=${SVO_TESTDATA:-$root/../shared/testdata/vdb}
vdb_render=${VDB_RENDER:-vdb_render}
cpus=${SVO_PICTURES_CPUS:-2}
for t in svo-gen svo-pack svo-view; do
    [ -x "$bin/$t" ] || die "$bin/$t: not found or not executable (build it first)"
done
command -v "$vdb_render" >/dev/null 2>&1 || die "$vdb_render: not found (OpenVDB's tools)"
mkdir -p "$out" || die "$out: cannot create the output directory"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/pictures.XXXXXX") || die "mktemp failed"
trap 'rm -rf "$tmp"' EXIT
trap 'exit 1' HUP INT TERM

# run NAME CMD...: runs CMD, its output in the temporary directory; on failure one line
# naming what failed and the last line it printed.
run() {
    what=$1
    shift
    rc=0
    "$@" >"$tmp/log" 2>&1 || rc=$?
    if [ "$rc" -ne 0 ]; then
        last=$(tail -n 1 "$tmp/log")
        die "$what failed (exit $rc)${last:+: $last}"
    fi
}

# The picture: 320x240, svo-view's vertical fov 40; vdb_render's -fov is the horizontal
# one (its aperture is the frame's width), 2 atan(tan(20 deg) 320/240).
W=320 H=240 VFOV=40
HFOV=$(awk -v v=$VFOV -v w=$W -v h=$H 'BEGIN { r = atan2(0, -1) / 180;
    t = sin(v / 2 * r) / cos(v / 2 * r) * w / h; printf "%.6f", 2 * atan2(t, 1) / r }')
ALBEDO=0.9

# to_scene UP X,Y,Z: the file's world point or direction in svo-view's --world-units scene
# (scene = R world; R for --up +z is (x, z, -y), runtime/view_scene.c).
to_scene() {
    echo "$2" | awk -F, -v up="$1" '{
        if (up == "+z") printf "%.9g,%.9g,%.9g", $1, $3, -$2;
        else printf "%.9g,%.9g,%.9g", $1, $2, $3 }'
}
# eye UP TARGET D: the point D from TARGET along svo-view's default view direction (1.45,
# 0.65, 2.6) in the scene, as a world point.
eye() {
    echo "$2" | awk -F, -v up="$1" -v d="$3" '{
        n = sqrt(1.45 * 1.45 + 0.65 * 0.65 + 2.6 * 2.6);
        sx = 1.45 * d / n; sy = 0.65 * d / n; sz = 2.6 * d / n;
        if (up == "+z") printf "%.9g,%.9g,%.9g", $1 + sx, $2 - sz, $3 + sy;
        else printf "%.9g,%.9g,%.9g", $1 + sx, $2 + sy, $3 + sz }'
}

# uniform IN.svol OUT.svol: the same voxels with every voxel edge made the first axis's
# (A[1][1] and A[2][2] := A[0][0], bytes 40..47 of the header copied to 80 and 120;
# formats/FORMAT.md), the header's CRC-32 (bytes 188..191) recomputed: gzip's trailer holds
# the same CRC-32, little-endian. vdb_render's ray intersector refuses grids whose voxels are
# not cubes ("VolumeRayIntersector only supports uniform voxels!").
uniform() {
    cp "$1" "$2" || die "cp $1 failed"
    dd if="$1" of="$2" bs=1 skip=40 seek=80 count=8 conv=notrunc 2>/dev/null || die "dd $2 failed"
    dd if="$1" of="$2" bs=1 skip=40 seek=120 count=8 conv=notrunc 2>/dev/null || die "dd $2 failed"
    head -c 188 "$2" | gzip -c | tail -c 8 | head -c 4 >"$tmp/crc" || die "gzip (CRC of $2) failed"
    dd if="$tmp/crc" of="$2" bs=1 seek=188 count=4 conv=notrunc 2>/dev/null || die "dd $2 failed"
}

# pictures NAME FILE.vdb UP VOXEL SIGMA_VOXEL TARGET DIST LIGHT_A LIGHT_B
#   UP: the file's up axis (svo-view --up; vdb_render -up the same world axis); VOXEL: its
#   voxel edge in world units; SIGMA_VOXEL: sigma_t per unit density per voxel length
#   (vdb_render's -absorb + -scatter; svo-view's --sigma-scale is that over VOXEL); TARGET,
#   LIGHT_A, LIGHT_B (directions toward the light) in the file's world coordinates.
pictures() {
    name=$1 vdb=$2 up=$3 h=$4 st=$5 target=$6 dist=$7 la=$8 lb=$9
    eyew=$(eye "$up" "$target" "$dist")
    case $up in
    +z) upw=0,0,1 ;;
    *) upw=0,1,0 ;;
    esac
    sigma=$(awk -v s="$st" -v h="$h" 'BEGIN { printf "%.9g", s / h }')
    absorb=$(awk -v s="$st" -v a=$ALBEDO 'BEGIN { printf "%.9g", s * (1 - a) }')
    scatter=$(awk -v s="$st" -v a=$ALBEDO 'BEGIN { printf "%.9g", s * a }')
    run "svo-pack $vdb" "$bin/svo-pack" "$vdb" -o "$tmp/$name.svo"
    sv="--headless --size ${W}x$H --world-units --up $up --eye $(to_scene "$up" "$eyew")
        --target $(to_scene "$up" "$target") --fov $VFOV --volume-only --background 0,0,0
        --sigma-scale $sigma"
    lit="--lighting scatter --shadows ray --albedo $ALBEDO --phase-g 0 --ambient 0,0,0
         --light-color 1,1,1"
    vr="-res ${W}x$H -cpus $cpus -translate $eyew -lookat $target -up $upw -fov $HFOV
        -absorb $absorb,$absorb,$absorb -scatter $scatter,$scatter,$scatter -gain 0
        -cutoff 1e-6 -step 0.25 -shadowstep 0.5"
    # shellcheck disable=SC2086 # the option lists are split on purpose
    run "svo-view --lighting absorb ($name)" "$bin/svo-view" $sv --lighting absorb \
        --screenshot "$tmp/$name-absorb.png" "$tmp/$name.svo"
    for l in a b; do
        if [ $l = a ]; then dir=$la; else dir=$lb; fi
        # shellcheck disable=SC2086
        run "svo-view --lighting scatter light $l ($name)" "$bin/svo-view" $sv $lit \
            --light-dir "$(to_scene "$up" "$dir")" --screenshot "$tmp/$name-scatter-$l.png" \
            "$tmp/$name.svo"
        # shellcheck disable=SC2086
        run "vdb_render light $l ($name)" "$vdb_render" "$vdb" "$tmp/$name-vdb-$l.png" $vr \
            -light "$dir,1,1,1"
    done
    for p in absorb scatter-a vdb-a scatter-b vdb-b; do
        cp "$tmp/$name-$p.png" "$out/$name-$p.png" || die "cp $out/$name-$p.png failed"
    done
    echo "$me: $name: $out/$name-{absorb,scatter-a,vdb-a,scatter-b,vdb-b}.png"
}

# The lights, in each file's world: A above, to the camera's left and a little toward it;
# B from the right, behind the smoke and a little above (y-up: x, y, z; z-up: x, -z, y of
# the scene's).
LA_Y=-0.5,0.8,0.6 LB_Y=0.7,0.3,-0.6
LA_Z=-0.5,-0.6,0.8 LB_Z=0.7,0.6,0.3

# 1. Thesis noise 128^3, normalised to max 1 (svo-gen --normalize, for vdb_render's
#    coefficients per unit density); voxel 1, world box 0..128, y up.
run "svo-gen --res 128" "$bin/svo-gen" --res 128 --normalize -q -o "$tmp/noise128.vdb"
pictures noise128 "$tmp/noise128.vdb" +y 1 0.05 64,64,64 300 $LA_Y $LB_Y

# 2. and 3. Real-world files, made uniform (see uniform) through .svol and back to .vdb;
# both renderers read that copy.
# real NAME FILE UP REST...: the uniform copy of FILE, then pictures NAME COPY UP VOXEL
# REST..., VOXEL the copy's voxel edge (the first axis's, read from the .svol's header).
real() {
    name=$1 src=$2
    shift 2
    if [ ! -f "$src" ]; then
        echo "$me: $src: absent, $name skipped"
        return 0
    fi
    run "svo-gen --import $src" "$bin/svo-gen" --import "$src" -q -o "$tmp/$name-orig.svol"
    uniform "$tmp/$name-orig.svol" "$tmp/$name.svol"
    h=$(od -A n -t f8 -j 40 -N 8 "$tmp/$name.svol" | awk '{ print $1 }')
    run "svo-gen --import $name.svol" "$bin/svo-gen" --import "$tmp/$name.svol" -q \
        -o "$tmp/$name.vdb"
    up=$1
    shift
    pictures "$name" "$tmp/$name.vdb" "$up" "$h" "$@"
}

# Blender smoke (z up), voxel 0.132601 x 0.132903 x 0.131697 -> 0.132601.
real blender-smoke "$data/smoke_000002.vdb" +z 0.25 0,0,4.06 19 $LA_Z $LB_Z
# OpenUSD's density+heat pyro-style plume (density grid; z up), voxel 0.703 x 0.703 x
# 0.716 -> 0.703.
real plume "$data/densityAndHeat.vdb" +z 1 0,0,10.5 45 $LA_Z $LB_Z
